"""What the page's edits will rerun, and rerunning it: the graph that last ran on the store (its
run record), asked for its status, and run again as a ``dcsflow run`` of its own process."""

from __future__ import annotations

import hashlib
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

import dcsflow
from dcsflow import GraphErrors, StoreError, UserError

from .take import MarkupError

LOG = "markup-rerun.log"
#: how the line `dcsflow run` prints when every item holding an edited frame has finished begins
EDITED_DONE = f"{dcsflow.EDITED_FRAMES_DONE}:"


class Rerun:
    def __init__(self, location: str, engine_dir):
        self.location = location
        self.engine_dir = engine_dir
        self.log = _log_path(location, engine_dir)
        self._graph = None
        self._graph_stamp = None
        self._proc: subprocess.Popen | None = None
        self._lock = threading.Lock()

    def _load(self):
        record = dcsflow.last_run(self.engine_dir)
        if record is None:
            raise StoreError("no graph has run on this store yet: run it with `dcsflow run GRAPH --store STORE`")
        try:
            stamp = (record.graph, record.graph.stat().st_mtime_ns)
        except OSError:
            raise StoreError(f"{record.graph}: the graph that last ran on this store is gone") from None
        if stamp != self._graph_stamp:
            self._graph, self._graph_stamp = dcsflow.load_graph(record.graph), stamp
        return record, self._graph

    def pending(self) -> dict:
        """Per node the items a run would redo now, with the first reasons; or why it is not known."""
        with self._lock:
            running = self._proc is not None and self._proc.poll() is None
            try:
                record, graph = self._load()
                result = dcsflow.status(graph, self.location, str(record.out))
            except GraphErrors as e:
                return {"known": False, "why": "; ".join(str(x) for x in e.errors), "running": running}
            except (StoreError, UserError, OSError) as e:
                return {"known": False, "why": str(e), "running": running}
        nodes = {n: {"stale": s.stale, "fresh": s.fresh, "reasons": s.reasons[:3]} for n, s in result.items()
                 if s.stale}
        return {"known": True, "graph": str(record.graph), "nodes": nodes, "running": running}

    def drawing(self) -> str:
        """The graph that last ran, drawn as an HTML page, coloured by what a run would redo now;
        MarkupError (409) when there is none to draw."""
        with self._lock:
            try:
                record, graph = self._load()
                statuses = dcsflow.status(graph, self.location, str(record.out))
                return dcsflow.draw_graph(graph, statuses, str(record.graph))
            except GraphErrors as e:
                raise MarkupError(409, "; ".join(str(x) for x in e.errors)) from None
            except (StoreError, UserError, OSError) as e:
                raise MarkupError(409, str(e)) from None

    def start(self) -> dict:
        with self._lock:
            if self._proc is not None and self._proc.poll() is None:
                return self._state()
            record, _ = self._load()
            log = open(self.log, "w")
            self._proc = subprocess.Popen(
                [sys.executable, "-m", "dcsflow", "run", str(record.graph), "--store", self.location,
                 "--out", str(record.out)], stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
            log.close()
            return self._state()

    def state(self) -> dict:
        with self._lock:
            return self._state()

    def _state(self) -> dict:
        """Whether the rerun goes on, its exit status, its last lines, and ``edited_done``: the
        line `dcsflow run` prints once the edited frames' outputs are complete (None until then)."""
        if self._proc is None:
            return {"running": False, "returncode": None, "log": "", "edited_done": None}
        code = self._proc.poll()
        try:
            lines = self.log.read_text(errors="replace").replace("\r", "\n").splitlines()
        except OSError:
            lines = []
        done = next((line for line in lines if line.startswith(EDITED_DONE)), None)
        return {"running": code is None, "returncode": code, "log": "\n".join(lines[-12:]), "edited_done": done}


def _log_path(location: str, engine_dir) -> Path:
    """Where the rerun's output goes: in a local store's engine folder, else (a store at a URL)
    in this machine's temporary folder, one file per store."""
    if engine_dir.local is not None:
        return engine_dir.local / LOG
    return Path(tempfile.gettempdir()) / f"dcsflow-{hashlib.sha1(location.encode()).hexdigest()[:12]}-{LOG}"
