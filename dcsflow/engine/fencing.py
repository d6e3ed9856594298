"""Generations: which driver wrote an engine file, and whose writes count.

One driver at a time holds a store (dcsflow.engine.lock), and each driver that takes it gets the
next generation: one more than any generation the store has recorded. Everything a driver records
is named with its generation: the manifest's segments (``seg-g<generation>-<seq>.jsonl``) and the
run record (``last_run-g<generation>.json``). A driver whose lease another took may go on writing
for up to a third of a lease before it notices; those late files carry its old generation, under
names no newer driver uses, so they overwrite nothing.

The rule is the reader's, so that it holds on every store, an object store without conditional
writes included: a reader takes only what the newest generation wrote, and ignores every older
generation's files. (The manifest's newest generation starts with a snapshot of the state it took
over, so nothing it stands on is in an older generation's files; dcsflow.engine.manifest.) Files
of a store from before generations (``seg-<seq>.jsonl``, ``last_run.json``) are generation 0:
every segment replays, with no snapshot.

The journal needs no fence: it holds the users' edits, and a driver only reads it.
"""

from __future__ import annotations

import re

_GENERATION = re.compile(r"-g(\d+)[-.]")
_SEQ = re.compile(r"-(\d+)\.jsonl$")


def segment_name(generation: int, seq: int) -> str:
    """A manifest segment's file name (generation 0: the name before generations)."""
    return f"seg-g{generation:06d}-{seq:08d}.jsonl" if generation else f"seg-{seq:08d}.jsonl"


def record_name(stem: str, generation: int) -> str:
    """A whole record's file name (``last_run-g000003.json``; generation 0: ``last_run.json``)."""
    return f"{stem}-g{generation:06d}.json" if generation else f"{stem}.json"


def generation(name: str) -> int:
    """The generation a name made by segment_name or record_name carries."""
    m = _GENERATION.search(name)
    return int(m[1]) if m else 0


def seq(name: str) -> int:
    """A segment's number within its generation."""
    return int(_SEQ.search(name)[1])


def newest(names: list[str]) -> int:
    """The newest generation among names (0 where none carries one)."""
    return max((generation(n) for n in names), default=0)


def of_newest(names: list[str]) -> list[str]:
    """The names of the newest generation, in the order they were written (by seq)."""
    top = newest(names)
    return sorted((n for n in names if generation(n) == top), key=seq)


def next_generation(engine_folder, floor: int = 0) -> int:
    """The generation a driver taking the store gets: one more than ``floor`` (the lease's own
    count) and than any the manifest recorded. The caller holds, or is taking, the store."""
    return max(floor, newest(engine_folder.child("manifest").names())) + 1
