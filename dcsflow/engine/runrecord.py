"""Which graph last ran on a store, and where it wrote its files: ``_dcsflow/last_run.json``.

The store holds data, not the graph that made it. Commands that only get a store (the mark-up
page) read this record to say what an edit will rerun and to rerun it.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from . import atomicfile

NAME = "last_run.json"


@dataclass(frozen=True)
class RunRecord:
    graph: Path
    out: Path


def write(engine_dir: Path, graph: Path, out: Path) -> None:
    atomicfile.write_text(engine_dir / NAME, json.dumps({"graph": str(Path(graph).resolve()),
                                                          "out": str(Path(out).resolve())}))


def read(engine_dir: Path) -> RunRecord | None:
    """The record, or None where no graph ran on this store yet (or the record is unreadable)."""
    try:
        doc = json.loads((engine_dir / NAME).read_text())
        return RunRecord(Path(doc["graph"]), Path(doc["out"]))
    except (OSError, ValueError, KeyError, TypeError):
        return None
