"""The edited frames first: after an edit, each node's output at the edited frames computed alone
(an item of one frame, ``plan.frame_item``) before the rest of the items that hold them.

Whoever moved a landmark waits for that frame, not for the item of a frame chunk that holds it,
nor for the take. So a run whose journal edits changed (the edited frames, ``plan.edited_frames``)
first walks its plan in order (an item's upstream before it) and, for each per-frame item holding
an edited frame, computes that frame alone when doing so is exact and will not be undone:

- the item is stale, has a record and can keep the rest of its frames as stored: it writes no
  files, its node is not forced and its outputs are not dropped (what ``Loop.partial`` asks);
- its footprint computes the frame alone (``Footprint.alone``: any frame of a separable footprint,
  the first frame of a segment of a sequential one; an edited frame is a keyframe of the nodes
  that read the edits);
- every input frame it reads is *final*: as the run will leave it (below), and in the store (not
  dropped); its static inputs and own static outputs are final.

An output frame is final when its item is fresh (its key is its record's) and what it read is
final; or when its item is stale but keeps the frame as stored (``plan.partial``, a separable
footprint) and what the frame reads is final; or when this walk computed it alone. A static
output is final when its item is fresh and what it reads is final. Whole-take items are taken
as not final (nothing per-frame is computed alone from them). A frame whose inputs are not all
final waits for the run: a window's frame whose neighbours change would be computed again.

The frame is written into the store, and the item's record becomes one no run's key matches
(``first_key``) that keeps the reads of its last whole run, the new digests of the frames
computed and, per frame computed alone, the key it was computed under (``plan.FRONT``). The item
stays stale until the run computes the rest of it, which ``plan.partial`` limits to the frames
whose reads changed, less those computed alone from what they read now. A crash in between
leaves the store consistent: the record was dropped before the frame was written, so the item
runs whole.
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterator

from . import digest, retention
from . import plan as plan_mod
from .manifest import STATIC, ItemRecord, Manifest
from .plan import InputRead, PlannedItem, Plan
from .store import Store

#: how the key of a record holding frames computed alone begins: no cache key does
FIRST_PREFIX = "first:"


class Finality:
    """Which output frames (and static outputs) of the plan's nodes are final so far."""

    def __init__(self, plan: Plan, store: Store):
        self.plan, self.store = plan, store
        self.frames: dict[str, set[int]] = {n: set() for n in plan.nodes}
        self.statics: set[str] = set()

    def reads_final(self, reads: tuple[InputRead, ...]) -> bool:
        return all(g in self.frames[r.node] for r in reads for a, b in r.ranges for g in range(a, b))

    def readable(self, reads: tuple[InputRead, ...]) -> bool:
        """None of the frames read was dropped from the store (``keep: false``)."""
        return not any(retention.frames_dropped(self.store, self.plan, r.node, ab) for r in reads for ab in r.ranges)

    def computable(self, item: PlannedItem) -> bool:
        """Every frame an item reads is final and in the store."""
        return self.reads_final(item.reads) and self.readable(item.reads)

    def statics_final(self, item: PlannedItem) -> bool:
        return all(d[0] in self.statics for d in item.deps if d[1] == STATIC)


def steps(plan: Plan, chain: set, manifest: Manifest, store: Store, out_dir: Path, force: set,
          edited: list[int]) -> Iterator[tuple[PlannedItem, list[int]]]:
    """The items (as they run now, ``plan.as_run``) and their edited frames to compute alone, in
    plan order, of ``chain``: the items holding an edited frame and every item they need (what
    a frame computed alone can read lies there). The caller computes and records each
    (``first_reads``, ``first_key``) before it asks for the next: what is final downstream follows
    from the manifest as it then stands."""
    final = Finality(plan, store)
    edited_set = set(edited)
    for i, planned in plan.items.items():
        if i not in chain:
            continue
        it = plan_mod.as_run(planned, manifest)
        rec = manifest.node(it.node).items.get(it.chunk)
        key, reads = plan_mod.item_key(plan, it, manifest)
        fresh = rec is not None and rec.key == key and it.node not in force and rec.files_intact(out_dir)
        if it.chunk == STATIC:
            if fresh and final.statics_final(it) and final.reads_final(it.reads):
                final.statics.add(it.node)
            continue
        fp = plan.nodes[it.node].node.footprint
        if fp.whole:
            continue
        final.frames[it.node] |= _final_frames(plan, it, rec, fresh, reads, manifest, final)
        usable = (rec is not None and not fresh and not rec.files and it.node not in force
                  and not retention.is_dropped(store, plan, it) and final.statics_final(it))
        frames = range(*it.frames)
        wanted = sorted(f for f in edited_set & set(frames) if f not in final.frames[it.node])
        if not usable or not wanted:
            continue
        alone = [f for f in wanted
                 if fp.alone(f, list(it.keyframes)) and final.computable(plan_mod.frame_item(plan, it, f))]
        if alone and len(alone) < len(frames):
            yield it, alone
            final.frames[it.node] |= set(alone)


def _final_frames(plan: Plan, it: PlannedItem, rec: ItemRecord | None, fresh: bool, reads: dict,
                  manifest: Manifest, final: Finality) -> set[int]:
    """The final frames of a per-frame item, from its record and what it reads now."""
    fp = plan.nodes[it.node].node.footprint
    frames = range(*it.frames)
    if rec is None or not final.statics_final(it):
        return set()
    if fresh and not fp.separable:
        state = not it.state or it.frames[0] - 1 in final.frames[it.node]
        return set(frames) if state and final.reads_final(it.reads) else set()
    if fresh:
        kept = set(frames)
    elif fp.separable:
        parts = plan_mod.partial(plan, it, rec.reads, reads, manifest)
        kept = set() if parts is None else set(frames) - {f for a, b in parts for f in range(a, b)}
    else:  # computed whole again: only its frames computed alone from what they read now stand
        alone = rec.reads.get(plan_mod.FRONT, {})
        kept = {int(f) for f, key in alone.items()
                if int(f) in frames and key == plan_mod.frame_key(plan, it, int(f), manifest)}
    if final.reads_final(it.reads):  # all the item reads: so all each of its frames reads
        return kept
    return {f for f in kept if final.reads_final(plan_mod.frame_item(plan, it, f).reads)}


def first_reads(plan: Plan, it: PlannedItem, rec: ItemRecord, frames: list[int], manifest: Manifest) -> dict:
    """The reads an item's record keeps once ``frames`` were computed alone: those of its last
    run, with each frame's own key (``plan.FRONT``) from the digests its inputs have now."""
    alone = dict(rec.reads.get(plan_mod.FRONT, {}))
    alone.update({str(f): plan_mod.frame_key(plan, it, f, manifest) for f in frames})
    return {**rec.reads, plan_mod.FRONT: alone}


def first_key(reads: dict) -> str:
    """The key of a record holding frames computed alone: one no run gives, so that the item
    stays stale until the run computes the rest of it."""
    return FIRST_PREFIX + digest.of_json(reads).hex()
