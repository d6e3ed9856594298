"""``dcsflow run --repair``: every stored output of every completed item is read back and checked
against the digests the manifest recorded when the item wrote it.

What does not match is forgotten before the run, so the run recomputes it: a chunk that fails
its checksum, bytes that decode but differ, a missing chunk, an output file changed or gone.
Downstream items stay cached where the recomputed output is the same as before, and it is, for
the deterministic nodes dcsflow requires.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from . import digest, retention
from . import plan as plan_mod
from .errors import StoreError
from .manifest import STATIC, ItemRecord, Manifest
from .node import FrameSpec, RaggedSpec, StaticSpec
from .store import Store, static_digest


@dataclass(frozen=True)
class Damage:
    node: str
    chunk: int
    frames: tuple[int, int]
    why: str

    def label(self) -> str:
        where = "static output" if self.chunk == STATIC else f"frames {self.frames[0]}-{self.frames[1] - 1}"
        return f"{self.node} {where}: {self.why}"


def check(plan: plan_mod.Plan, store: Store, manifest: Manifest, out_dir: Path, progress=None) -> list[Damage]:
    """The completed items of the plan's nodes whose stored outputs are not what they wrote."""
    types = plan.graph.registry.types
    damaged = []
    for node_id, np_ in plan.nodes.items():
        st = manifest.node(node_id)
        for chunk, rec in sorted(st.items.items()):
            # frames dropped on purpose (keep: false) are not damage: a run that needs them computes them again
            dropped = chunk != STATIC and retention.frames_dropped(store, plan, node_id, rec.frames)
            why = None if dropped else _item(store, node_id, np_.node, types, st, chunk, rec, out_dir)
            if why:
                damaged.append(Damage(node_id, chunk, rec.frames, why))
            if progress is not None:
                progress(node_id)
    return damaged


def _item(store, node_id, bound, types, st, chunk, rec: ItemRecord, out_dir: Path) -> str | None:
    frames = range(*rec.frames)
    for p in bound.cls.outputs:
        spec = bound.specs.get(p.name)
        try:
            if chunk == STATIC and isinstance(spec, StaticSpec):
                if static_digest(store.read_static(node_id, p.name)) != st.statics.get(p.name):
                    return f"output '{p.name}' differs from what was written"
            elif chunk != STATIC and isinstance(spec, FrameSpec):
                data = store.read_frames(node_id, p.name, frames)
                got = b"".join(digest.of_array(f) for f in data)
                if got != st.frame_digests(p.name, frames):
                    return f"output '{p.name}' differs from what was written"
            elif chunk != STATIC and isinstance(spec, RaggedSpec):
                rows = store.read_ragged(node_id, p.name, frames, types.get(p.type).fields)
                got = b"".join(digest.of_record(r) for r in rows)
                if got != st.frame_digests(p.name, frames):
                    return f"output '{p.name}' differs from what was written"
        except StoreError as e:
            return str(e.__cause__ or e)
        except KeyError:
            return f"output '{p.name}' is missing from the store"
    for name, (hexd, _, _) in rec.files.items():
        path = out_dir / name
        if not path.exists():
            return f"output file {name} is gone"
        if digest.of_file(path).hex() != hexd:
            return f"output file {name} differs from what was written"
    return None
