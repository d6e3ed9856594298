"""What the page's edits will rerun, and rerunning it: the graph that last ran on the store (its
run record), asked for its status, and run again as a ``dcsflow run`` of its own process.

That process is started ahead, when the page first asks what will rerun (as it opens) and after
each rerun ends: it imports the engine, the plugins and the libraries their nodes load on first
use, and waits for the command line on its standard input. Rerun hands it one, so the run starts
computing at once instead of after seconds of imports (the edited frames' first items are what
the page waits for). It ends when its standard input closes: the server stopped."""

from __future__ import annotations

import hashlib
import json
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
#: and when a node's edited frames were computed alone, ahead of its items
EDITED_FIRST = f"{dcsflow.EDITED_FRAMES_FIRST}:"
#: what the nodes of a capture graph import on first use, imported ahead by the waiting process
PRELOADED = ("open3d", "scipy.spatial", "scipy.sparse.linalg", "cv2")
#: what the waiting process prints once it has imported all it imports ahead
READY = "ready"
#: the waiting process: the engine and the plugins imported (and the modules it is given), READY
#: printed, then ``{"argv": ..., "log": ...}`` read from stdin and run as a command line, its
#: output in the log
_WAITING = """\
import json, os, sys
from dcsflow.engine import cli, registry
registry.load()
for name in sys.argv[1:]:
    try:
        __import__(name)
    except ImportError:  # the node that needs it says so when it runs
        pass
print("%s", flush=True)
order = sys.stdin.readline()
if not order:
    sys.exit(0)
order = json.loads(order)
log = os.open(order["log"], os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
os.dup2(log, 1)
os.dup2(log, 2)
sys.exit(cli.main(order["argv"]))
""" % READY


class Rerun:
    def __init__(self, location: str, engine_dir):
        self.location = location
        self.engine_dir = engine_dir
        self.log = _log_path(location, engine_dir)
        self._graph = None
        self._graph_stamp = None
        self._proc: subprocess.Popen | None = None
        self._waiting: subprocess.Popen | None = None
        self._ready = threading.Event()  # the waiting process printed READY
        self._lock = threading.Lock()

    def _wait_ahead(self) -> None:
        """Start the process the next rerun will be (unless one waits already), and a thread that
        notes when it is ready (its imports done)."""
        if self._waiting is None or self._waiting.poll() is not None:
            self._waiting = subprocess.Popen([sys.executable, "-c", _WAITING, *PRELOADED], stdin=subprocess.PIPE,
                                             stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
            self._ready = ready = threading.Event()
            threading.Thread(target=_note_ready, args=(self._waiting.stdout, ready), daemon=True).start()

    def close(self) -> None:
        """Let the waiting process end (its stdin closed); a rerun going on goes on."""
        with self._lock:
            if self._waiting is not None:
                self._waiting.stdin.close()
                self._waiting.wait()
                self._waiting = None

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
        """Per node the items a run would redo now, with the first reasons, and whether the next
        rerun's process is ready (``ready``: its imports done, so that it computes at once); or why
        it is not known (while a rerun goes on it is not asked: the status would take the rerun's
        time, and change as it goes)."""
        with self._lock:
            if self._proc is not None and self._proc.poll() is None:
                return {"known": False, "why": "a rerun is going on: what is left to do is known when it ends",
                        "running": True}
            self._wait_ahead()
            try:
                record, graph = self._load()
                result = dcsflow.status(graph, self.location, str(record.out))
            except GraphErrors as e:
                return {"known": False, "why": "; ".join(str(x) for x in e.errors), "running": False}
            except (StoreError, UserError, OSError) as e:
                return {"known": False, "why": str(e), "running": False}
        nodes = {n: {"stale": s.stale, "fresh": s.fresh, "reasons": s.reasons[:3]} for n, s in result.items()
                 if s.stale}
        return {"known": True, "graph": str(record.graph), "nodes": nodes, "running": False,
                "ready": self._ready.is_set()}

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
            self._wait_ahead()
            self.log.write_text("")  # the last rerun's lines are not this one's
            order = {"argv": ["run", str(record.graph), "--store", self.location, "--out", str(record.out)],
                     "log": str(self.log)}
            self._proc, self._waiting = self._waiting, None
            self._proc.stdin.write(json.dumps(order) + "\n")
            self._proc.stdin.close()
            return self._state()

    def state(self) -> dict:
        with self._lock:
            return self._state()

    def _state(self) -> dict:
        """Whether the rerun goes on, its exit status, its last lines, ``edited_first``: the last
        line `dcsflow run` printed when a node's edited frames were computed alone ahead of its
        items, and ``edited_done``: the one once their items are complete (each None until then)."""
        if self._proc is None:
            return {"running": False, "returncode": None, "log": "", "edited_first": None, "edited_done": None}
        code = self._proc.poll()
        if code is not None:
            self._wait_ahead()
        try:
            lines = self.log.read_text(errors="replace").replace("\r", "\n").splitlines()
        except OSError:
            lines = []
        first = next((line for line in reversed(lines) if line.startswith(EDITED_FIRST)), None)
        done = next((line for line in lines if line.startswith(EDITED_DONE)), None)
        return {"running": code is None, "returncode": code, "log": "\n".join(lines[-12:]), "edited_first": first,
                "edited_done": done}


def _note_ready(stdout, ready: threading.Event) -> None:
    """Set ``ready`` once the waiting process prints READY (its imports done)."""
    if stdout.readline().strip() == READY:
        ready.set()
    stdout.close()


def _log_path(location: str, engine_dir) -> Path:
    """Where the rerun's output goes: in a local store's engine folder, else (a store at a URL)
    in this machine's temporary folder, one file per store."""
    if engine_dir.local is not None:
        return engine_dir.local / LOG
    return Path(tempfile.gettempdir()) / f"dcsflow-{hashlib.sha1(location.encode()).hexdigest()[:12]}-{LOG}"
