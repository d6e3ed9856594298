"""What a run would do, without running: per item fresh or stale, and why (``dcsflow status``)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from . import plan as plan_mod
from . import retention, warnings_record
from .graph import Graph
from .journal import Journal
from .manifest import Manifest
from .store import Store


@dataclass
class NodeStatus:
    fresh: int = 0
    stale: int = 0
    reasons: list[str] = field(default_factory=list)
    frames: int = 0          # the take's frames the node's outputs span
    stored_bytes: int = 0    # what its outputs take in the store now
    dropped: int = 0         # items whose per-frame outputs were dropped (keep: false)
    #: the warnings recorded with its items, raised when they last ran
    warnings: list[warnings_record.RecordedWarning] = field(default_factory=list)

    def to_json(self) -> dict:
        out = {"fresh": self.fresh, "stale": self.stale, "reasons": self.reasons, "frames": self.frames,
               "stored_bytes": self.stored_bytes, "dropped": self.dropped}
        return out | ({"warnings": [w.to_json() for w in self.warnings]} if self.warnings else {})


def status(graph: Graph, store_location: str, out_dir: str, frames=None, until=None,
           sizes: bool = False) -> dict[str, NodeStatus]:
    """Per node, the items that are fresh and those that would run, each with its reason, and the
    warnings recorded with its items; with ``sizes``, what its outputs take in the store (a walk
    of its files). The store is only read (a run may hold it meanwhile).

    An item whose upstream would run is reported as waiting on it: it may still turn out fresh
    when the upstream reproduces its old output.
    """
    store = Store.existing(store_location, mode="r")
    if store is not None:
        journal, manifest = Journal(store.engine_dir), Manifest(store.engine_dir, read_only=True)
    else:
        journal, manifest = None, None
    plan = plan_mod.build(graph, journal, frames, until)
    out: dict[str, NodeStatus] = {n: NodeStatus(frames=np_.n_frames,
                                                stored_bytes=store.stored_bytes(n) if sizes and manifest else 0)
                                  for n, np_ in plan.nodes.items() if np_.items}
    for w in warnings_record.of_manifest(manifest) if manifest is not None else ():
        if w.node in out:
            out[w.node].warnings.append(w)
    damaged = _damaged(plan, store) if manifest is not None else {}
    stale: set = set()
    for it in plan.order():
        ns = out[it.node]
        ns.dropped += manifest is not None and it.node not in damaged and retention.is_dropped(store, plan, it)
        up = [d for d in it.deps if d in stale]
        if manifest is None:
            reason = "never run (no store yet)"
        elif it.node in damaged:
            reason = f"{damaged[it.node]}: `dcsflow run --repair` recomputes it"
        elif manifest.node(it.node).items.get(it.chunk) is None:
            whole = plan.nodes[it.node].node.footprint.whole
            reason = "never run (or its output was lost)" + ("; it writes the whole take, which a run with --frames "
                                                             "leaves out" if whole else "")
        elif up:
            names = sorted({d[0] for d in up})
            reason = f"after upstream {', '.join(names)} (may stay fresh if its output does not change)"
        else:
            it = plan_mod.as_run(it, manifest)
            key, reads = plan_mod.item_key(plan, it, manifest)
            rec = manifest.node(it.node).items.get(it.chunk)
            if rec is not None and rec.key == key:
                if rec.files_intact(Path(out_dir).resolve()):
                    ns.fresh += 1
                    continue
                reason = "an output file is missing or was changed"
            else:
                reason = plan_mod.why_stale(plan, it, manifest, reads)
        stale.add(it.id)
        ns.stale += 1
        ns.reasons.append(f"{it.label()}: {reason}")
    return out


def _damaged(plan: plan_mod.Plan, store: Store) -> dict[str, str]:
    """node -> why one of its outputs' metadata is damaged, for the nodes that have such."""
    out = {}
    for node_id, np_ in plan.nodes.items():
        for p in np_.node.cls.outputs:
            why = store.damaged_metadata(node_id, p.name) if np_.items else None
            if why:
                out[node_id] = f"output '{p.name}': {why}"
                break
    return out
