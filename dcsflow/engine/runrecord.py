"""Which graph last ran on a store, and where it wrote its files: ``_dcsflow/last_run.json``.

The store holds data, not the graph that made it. Commands that only get a store (the mark-up
page) read this record to say what an edit will rerun and to rerun it.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from .folder import as_folder

NAME = "last_run.json"


@dataclass(frozen=True)
class RunRecord:
    graph: Path
    out: Path


def write(engine_dir, graph: Path, out: Path) -> None:
    """Record the run in a store's engine folder (dcsflow.engine.folder)."""
    as_folder(engine_dir).write(NAME, json.dumps({"graph": str(Path(graph).resolve()), "out": str(Path(out).resolve())}).encode())


def read(engine_dir) -> RunRecord | None:
    """The record, or None where no graph ran on this store yet (or the record is unreadable)."""
    try:
        doc = json.loads(as_folder(engine_dir).read(NAME))
        return RunRecord(Path(doc["graph"]), Path(doc["out"]))
    except (OSError, ValueError, KeyError, TypeError):
        return None
