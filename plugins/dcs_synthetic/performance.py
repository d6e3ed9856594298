"""``synthetic.performance``: a facial performance of the ICT head whose truth is known."""

from __future__ import annotations

import numpy as np

from dcsflow import FrameSpec, Node, Param, Port, StaticSpec
from dcsflow.face import ict

from . import script


def _identity(params) -> np.ndarray:
    model = ict.load()
    n = len(model.identities)
    if params["identity_weights"]:
        w = np.zeros(n, np.float32)
        given = np.asarray(params["identity_weights"], np.float32)[:n]
        w[:len(given)] = given
        return w
    return np.random.default_rng(params["identity_seed"]).normal(0.0, params["identity_sigma"], n).astype(np.float32)


def albedo(neutral: np.ndarray, landmarks68: np.ndarray) -> np.ndarray:
    """A plausible skin colour per vertex [V, 3] uint8: mottled skin, redder lips, darker brows and hair."""
    lm = neutral[landmarks68]
    x, y, z = neutral.T
    mottle = 1.0 + 0.05 * np.sin(x / 9.0) * np.cos(y / 11.0) + 0.03 * np.sin((y + z) / 5.0)
    rgb = np.array([205.0, 160.0, 135.0])[None] * mottle[:, None]

    def near(points, radius):
        d = np.linalg.norm(neutral[:, None] - points[None], axis=2).min(1)
        return np.clip(1.0 - d / radius, 0.0, 1.0)[:, None]

    def polyline(points, steps=8):
        a, b = points[:-1], points[1:]
        return (a[:, None] + (b - a)[:, None] * np.linspace(0, 1, steps)[None, :, None]).reshape(-1, 3)

    lips = near(lm[48:68], 7.0)
    brows = near(np.concatenate([polyline(lm[17:22]), polyline(lm[22:27])]), 5.0)
    hair = np.clip((y - 95.0) / 30.0, 0.0, 1.0)[:, None] * (z < 90.0)[:, None]
    rgb = rgb * (1 - lips) + np.array([175.0, 95.0, 95.0]) * lips
    rgb = rgb * (1 - brows) + np.array([95.0, 72.0, 60.0]) * brows
    rgb = rgb * (1 - hair) + np.array([85.0, 62.0, 50.0]) * hair
    return np.clip(rgb, 0, 255).astype(np.uint8)


def pivot(neutral: np.ndarray, landmarks68: np.ndarray) -> np.ndarray:
    """The head's rotation centre: the midpoint of the two jaw-line points by the ears (iBUG 0 and 16)."""
    return 0.5 * (neutral[landmarks68[0]] + neutral[landmarks68[16]])


class Performance(Node):
    type = "synthetic.performance"
    version = 1
    doc = ("A seeded performance of the ICT head (speech, blinks, brow raises, smiles, rigid head motion) "
           "with its truth: meshes, landmarks, head pose and expression weights per frame. Frame 0 is "
           "neutral and faces forward (+z).")
    outputs = (
        Port("mesh", "mesh.sequence", "true vertex positions, mm"),
        Port("topology", "mesh.topology", "faces of the mesh"),
        Port("albedo", "mesh.colours", "skin colour per vertex"),
        Port("landmarks", "landmarks", "true landmark positions (iBUG 68 points for now), mm"),
        Port("pose", "pose", "true rigid head pose: neutral head to this frame"),
        Port("weights", "series", "true expression weights [57] in [0, 1], in the head model's order"),
    )
    params = (
        Param("frames", "int", 50, "frames in the take", min=1, max=1_000_000),
        Param("fps", "float", 25.0, "frame rate", min=1.0, max=1000.0, units="Hz"),
        Param("identity_seed", "int", 3, "seed of the identity weights", min=0, max=2**31),
        Param("identity_sigma", "float", 0.6, "spread of the seeded identity weights", min=0.0, max=3.0),
        Param("identity_weights", "list", [], "explicit identity weights (first ones of 30); overrides the seed",
              item_kind="float", min=-5.0, max=5.0),
        Param("expression_seed", "int", 0, "seed of the performance", min=0, max=2**31),
        Param("speech", "bool", True, "perform speech-like jaw and lip motion"),
        Param("max_rotation_deg", "float", 15.0, "bound of head rotation about each axis", min=0.0, max=45.0,
              units="deg"),
        Param("max_translation_mm", "float", 20.0, "bound of head translation along each axis", min=0.0,
              max=200.0, units="mm"),
    )

    def specs(self, params, inputs, types):
        model = ict.load()
        n, v = params["frames"], len(model.neutral)
        return {"mesh": FrameSpec(n, (v, 3), "float32"), "topology": StaticSpec(n), "albedo": StaticSpec(n),
                "landmarks": FrameSpec(n, (len(model.landmarks68), 3), "float32"),
                "pose": FrameSpec(n, (4, 4), "float64"),
                "weights": FrameSpec(n, (len(model.expression_names),), "float32")}

    def compute_static(self, ctx):
        model = ict.load()
        return {"topology": {"faces": model.faces}, "albedo": albedo(model.neutral, model.landmarks68)}

    def compute(self, ctx):
        p = ctx.params
        model = ict.load()
        perf = script.perform(p["expression_seed"], p["frames"] / p["fps"], p["max_rotation_deg"],
                              p["max_translation_mm"], p["speech"])
        t = np.arange(ctx.frames.start, ctx.frames.stop) / p["fps"]
        weights = perf.weights(model.expression_names, t).astype(np.float32)
        base = model.shape(_identity(p))
        local = model.pose(base, weights)
        angles, shift = perf.motion(t)
        rot = script.rotation_matrix(angles)
        c = pivot(base, model.landmarks68)
        pose = np.tile(np.eye(4), (len(t), 1, 1))
        pose[:, :3, :3] = rot
        pose[:, :3, 3] = c - rot @ c + shift
        mesh = (np.einsum("fij,fvj->fvi", rot.astype(np.float32), local)
                + pose[:, None, :3, 3].astype(np.float32)).astype(np.float32)
        return {"mesh": mesh, "landmarks": mesh[:, model.landmarks68], "pose": pose, "weights": weights}
