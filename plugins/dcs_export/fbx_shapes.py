"""``export.fbx`` rig ``blendshapes``: the graph's shapes (inputs shapes, weights) and one shape per
FAP (inputs faps, fapu) as blend-shape channels keyed every frame."""

from __future__ import annotations

import numpy as np

from dcsflow.face import fap, landmarks

from . import fbxbinary as fb
from . import rigs
from .rate import fap_mask
from .fbxscene import Scene, name_of, p70

def add_blendshapes(ctx, scene: Scene, geom_id: int, rest: np.ndarray, topo: dict, scale: float) -> None:
    """Channels for the graph's shapes (inputs shapes, weights) and for the FAPs (faps, fapu)."""
    channels = []  # (name, displacement [V, 3] mm, percent per frame [F])
    if ctx.connected("shapes"):
        deltas = np.asarray(ctx.static("shapes")["deltas"], np.float64)
        weights = ctx.read("weights").astype(np.float64)
        names = list(ctx.labels("weights")) or [f"shape{k:03d}" for k in range(weights.shape[1])]
        if deltas.shape[1:] != rest.shape or weights.shape[1] != len(deltas):
            raise ValueError(f"input 'shapes' holds deltas of shape {deltas.shape} and 'weights' {weights.shape[1]} "
                             f"a frame, for a mesh of {len(rest)} vertices")
        channels += [(name, deltas[k], 100.0 * weights[:, k]) for k, name in enumerate(names)]
    if ctx.connected("faps"):
        channels += fap_channels(ctx, rest, topo)
    blend_id = scene.ids()
    blend = fb.Record("Deformer", [fb.i64(blend_id), name_of(f"{ctx.node}_shapes", "Deformer"),
                                   fb.string("BlendShape")])
    blend.add("Version", fb.i32(100))
    scene.add(blend)
    scene.oo(blend_id, geom_id)
    for name, delta_mm, percent in channels:
        delta = delta_mm * scale
        nz = np.flatnonzero(np.abs(delta).max(1) > 1e-6)
        shape_id, channel_id = scene.ids(), scene.ids()
        shape = fb.Record("Geometry", [fb.i64(shape_id), name_of(name, "Geometry"), fb.string("Shape")])
        shape.add("Version", fb.i32(100))
        shape.add("Indexes", fb.array("i", nz))
        shape.add("Vertices", fb.array("d", delta[nz]))
        shape.add("Normals", fb.array("d", np.zeros((len(nz), 3))))
        channel = fb.Record("Deformer", [fb.i64(channel_id), name_of(name, "SubDeformer"),
                                         fb.string("BlendShapeChannel")])
        channel.add("Version", fb.i32(100))
        channel.add("DeformPercent", fb.f64(0.0))
        channel.add("FullWeights", fb.array("d", [100.0]))
        channel.children.append(p70(("DeformPercent", "Number", "", "A", 0.0)))
        scene.add(shape)
        scene.add(channel)
        scene.oo(channel_id, blend_id)
        scene.oo(shape_id, channel_id)
        scene.animate(channel_id, "DeformPercent", ["DeformPercent"], percent[:, None])

def fap_channels(ctx, rest: np.ndarray, topo: dict) -> list:
    """One channel per FAP of the encoder's mask: its shape on the neutral mesh and its percent
    per frame."""
    fapu = ctx.static("fapu")
    try:
        _, lmset = fap.NeutralFace.from_json(fapu)
        placement = landmarks.load_placement(ctx.params["mesh_landmarks"] or landmarks.ICT_PLACEMENT,
                                             len(rest))
        vids = placement.vertex_ids(lmset)
    except (landmarks.LandmarkFileError, KeyError, fap.FapError) as e:
        raise ValueError(f"the mesh's landmarks for the FAP shapes: {e}") from None
    amount = ctx.params["shape_units"]
    shapes = rigs.fap_shapes(rest, np.asarray(topo["faces"]), lmset, vids, fap_mask(ctx), amount)
    faps = ctx.read("faps").astype(np.float64)
    return [(f"fap{number:02d}", delta, 100.0 * faps[:, number - 1] / amount) for number, delta in shapes.items()]
