"""Intermediates: the nodes a graph marks ``keep: false``, whose per-frame outputs leave the store
once everything that reads them is done.

A dropped item stays complete in the manifest, with its cache key and digests: what reads it stays
cached, and a rerun that computes it again and gets the same digests stops there. Only its
per-frame data goes (its static outputs and files stay). The store marks the dropped frames
(``Store.drop_frames``), so a read of them is an error, never zeros. When a run must rerun an item
that reads dropped frames, the driver computes the dropped items again first (``Loop``).
"""

from __future__ import annotations

from .manifest import STATIC, Manifest
from .node import FrameSpec, RaggedSpec
from .plan import ItemId, Plan, PlannedItem
from .store import Store


def per_frame_ports(plan: Plan, node: str) -> list[str]:
    """The node's outputs that are stored frame by frame (dense or ragged)."""
    specs = plan.nodes[node].node.specs
    return [p for p, s in specs.items() if isinstance(s, (FrameSpec, RaggedSpec))]


def is_dropped(store: Store, plan: Plan, item: PlannedItem) -> bool:
    """Some of the item's per-frame outputs were dropped from the store."""
    return item.chunk != STATIC and frames_dropped(store, plan, item.node, item.frames)


def frames_dropped(store: Store, plan: Plan, node: str, frames: tuple[int, int]) -> bool:
    """Some of the node's per-frame outputs were dropped from the store in frames [a, b)."""
    a, b = frames
    return any(x < b and a < y for port in per_frame_ports(plan, node) for x, y in store.dropped(node, port))


def _readers(plan: Plan, node: str) -> list[str]:
    """The graph's nodes that read some output of ``node``."""
    return [n for n, b in plan.graph.nodes.items() if any(ref.split(".")[0] == node for ref in b.decl.inputs.values())]


def droppable(plan: Plan, manifest: Manifest, store: Store) -> list[ItemId]:
    """The items of ``keep: false`` nodes that are done, not yet dropped, and whose every reader
    in the plan is done; none of a node some of whose readers this plan leaves out (``--until``)."""
    dependents: dict[ItemId, list[ItemId]] = {}
    for i, it in plan.items.items():
        for d in it.deps:
            dependents.setdefault(d, []).append(i)
    out = []
    for node, np_ in plan.nodes.items():
        if np_.node.decl.keep or not all(r in plan.nodes for r in _readers(plan, node)):
            continue
        done = manifest.node(node).items
        for i, it in plan.items.items():
            if i[0] != node or it.chunk == STATIC or it.chunk not in done or is_dropped(store, plan, it):
                continue
            if all(j[1] in manifest.node(j[0]).items for j in dependents.get(i, ())):
                out.append(i)
    return out


def drop(plan: Plan, manifest: Manifest, store: Store) -> list[ItemId]:
    """Drop what may go (``droppable``): the items dropped."""
    items = droppable(plan, manifest, store)
    for node, chunk in items:
        a, b = plan.items[(node, chunk)].frames
        for port in per_frame_ports(plan, node):
            store.drop_frames(node, port, a, b)
    return items


def restored(store: Store, plan: Plan, item: PlannedItem) -> None:
    """A dropped item was computed again: its frames are in the store once more."""
    for port in per_frame_ports(plan, item.node):
        store.restored(item.node, port, *item.frames)
