"""Which graph last ran on a store, and where it wrote its files: ``_dcsflow/last_run-g<generation>.json``.

The store holds data, not the graph that made it. Commands that only get a store (the mark-up
page) read this record to say what an edit will rerun and to rerun it.

Each run writes the record named with its generation (dcsflow.engine.fencing) and removes older
generations' records; a reader takes the newest generation's, so a late write by a run that lost
its lease is ignored. A store from before generations has ``last_run.json`` (generation 0).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from . import fencing
from .folder import as_folder

STEM = "last_run"


@dataclass(frozen=True)
class RunRecord:
    graph: Path
    out: Path


def _records(folder) -> list[str]:
    return [n for n in folder.names() if n == fencing.record_name(STEM, 0) or n.startswith(f"{STEM}-g")]


def write(engine_dir, graph: Path, out: Path, generation: int | None = None) -> None:
    """Record the run in a store's engine folder (dcsflow.engine.folder), as the store lock's
    ``generation`` (None: the newest the store's records carry)."""
    folder = as_folder(engine_dir)
    old = _records(folder)
    generation = fencing.newest(old) if generation is None else generation
    doc = {"graph": str(Path(graph).resolve()), "out": str(Path(out).resolve())}
    folder.write(fencing.record_name(STEM, generation), json.dumps(doc).encode())
    for name in old:
        if fencing.generation(name) < generation:
            folder.remove(name)


def read(engine_dir) -> RunRecord | None:
    """The newest generation's record, or None where no graph ran on this store yet (or the
    record is unreadable)."""
    folder = as_folder(engine_dir)
    try:
        doc = json.loads(folder.read(fencing.record_name(STEM, fencing.newest(_records(folder)))))
        return RunRecord(Path(doc["graph"]), Path(doc["out"]))
    except (OSError, ValueError, KeyError, TypeError):
        return None
