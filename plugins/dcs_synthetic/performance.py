"""``synthetic.performance``: a facial performance of the ICT head whose truth is known."""

from __future__ import annotations

import numpy as np

from dcsflow import FrameSpec, Node, Param, Port, SpecError, StaticSpec, lazy_import
from dcsflow.face import anchored, fap, headpose, ict, landmarks, topologyspec

sparse = lazy_import("scipy.sparse")

from . import script, skin, subject, wrinkles


def _identity(params) -> np.ndarray:
    n = len(subject.identity_shapes(params["identity_model"]))
    if params["identity_weights"]:
        w = np.zeros(n, np.float32)
        given = np.asarray(params["identity_weights"], np.float32)[:n]
        w[:len(given)] = given
        return w
    return np.random.default_rng(params["identity_seed"]).normal(0.0, params["identity_sigma"], n).astype(np.float32)


def _skin_grain(faces: np.ndarray, n: int, seed: int = 11) -> np.ndarray:
    """Seeded per-vertex brightness variation of skin, [n] around 1: fine grain (pores, blemishes),
    softened over each vertex's neighbours, and sparse darker freckles. At the head model's
    2-3 mm vertex spacing it is the finest texture the mesh can carry (finer: the rig's
    ``skin_detail``, dcs_synthetic.skin)."""
    rng = np.random.default_rng(seed)
    grain = rng.normal(0.0, 1.0, n)
    freckles = np.where(rng.uniform(size=n) < 0.06, -2.5, 0.0)
    i = np.concatenate([faces[:, 0], faces[:, 1], faces[:, 2], faces[:, 1], faces[:, 2], faces[:, 0]])
    j = np.concatenate([faces[:, 1], faces[:, 2], faces[:, 0], faces[:, 0], faces[:, 1], faces[:, 2]])
    adj = sparse.coo_matrix((np.ones(len(i)), (i, j)), shape=(n, n)).tocsr()
    adj.data[:] = 1.0
    degree = np.asarray(adj.sum(1)).ravel()
    soft = (grain + freckles + adj @ (grain + freckles) * 0.5 / np.maximum(degree, 1)) / 1.5
    return 1.0 + 0.06 * soft


def albedo(neutral: np.ndarray, faces: np.ndarray, landmarks68: np.ndarray) -> np.ndarray:
    """A plausible skin colour per vertex [V, 3] uint8: mottled, grainy skin with freckles, redder
    lips, darker brows and hair."""
    lm = neutral[landmarks68]
    x, y, z = neutral.T
    mottle = 1.0 + 0.05 * np.sin(x / 9.0) * np.cos(y / 11.0) + 0.03 * np.sin((y + z) / 5.0)
    rgb = skin.SKIN_RGB[None] * (mottle * _skin_grain(faces, len(neutral)))[:, None]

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


def pivot(neutral: np.ndarray, lmset: landmarks.LandmarkSet, vertex_ids: np.ndarray) -> np.ndarray:
    """The head's rotation centre: the mean of the ten ear points (the paper, section 5.2)."""
    return neutral[vertex_ids[lmset.indices(fap.EARS_LEFT + fap.EARS_RIGHT)]].mean(0)


def _landmarks(params) -> tuple[landmarks.LandmarkSet, np.ndarray]:
    """The landmark set and its vertex on the ICT head for each landmark."""
    try:
        lmset, ids = landmarks.set_on_model(params["landmark_set"] or landmarks.DEFAULT_SET,
                                            params["landmark_placement"] or landmarks.ICT_PLACEMENT,
                                            ict.outline()[0])
    except landmarks.LandmarkFileError as e:
        raise SpecError(str(e)) from None
    missing = [i for i in fap.EARS_LEFT + fap.EARS_RIGHT if not lmset.has(i)]
    if missing:
        raise SpecError(f"the landmark set {lmset.source} has no ear points {missing}: the head pivot and "
                        f"the reference FAPs need all ten")
    return lmset, ids


class Performance(Node):
    type = "synthetic.performance"
    version = 5
    doc = ("A seeded performance of the ICT head (speech, blinks, brow raises, smiles, rigid head motion) "
           "with its truth: meshes, landmarks, head pose, expression weights and reference FAPs per frame, and "
           "with 'wrinkles' the depths of the expression folds finer than the mesh (synthetic.rig films them). "
           "Frame 'neutral_frame' (0 by default) is neutral and faces forward (+z).")
    outputs = (
        Port("mesh", "mesh.sequence", "true vertex positions, mm", truth=True),
        Port("topology", "mesh.topology", "faces of the mesh"),
        Port("albedo", "mesh.colours", "skin colour per vertex"),
        Port("landmarks", "landmarks", "true positions of the landmark set, mm", truth=True),
        Port("pose", "pose", "true rigid head pose: neutral head to this frame", truth=True),
        Port("weights", "series", "true expression weights [57] in [0, 1], in the head model's order", truth=True),
        Port("shapes", "mesh.shapes", "the expression blendshapes the performance is made of (deltas, mm)",
             truth=True),
        Port("faps", "faps", "reference MPEG-4 FAPs: the true landmarks with the true head pose removed", truth=True),
        Port("fapu", "fapu", "the neutral face the reference FAPs are measured against (frame 'neutral_frame')"),
        Port("wrinkles", "series", "each expression fold's depth (mm; dcs_synthetic.wrinkles; 0 without param "
             "'wrinkles')", truth=True),
    )
    params = (
        Param("frames", "int", 50, "frames in the take", min=1, max=1_000_000),
        Param("fps", "float", 25.0, "frame rate", min=1.0, max=1000.0, units="Hz"),
        Param("neutral_frame", "int", 0, "the frame the performance starts at, neutral: the frames before it "
              "play the performance's start mirrored (frame k - j as frame k + j), so the take starts "
              "mid-expression", min=0, max=1_000_000),
        Param("identity_seed", "int", 3, "seed of the identity weights", min=0, max=2**31),
        Param("identity_sigma", "float", 0.6, "spread of the seeded identity weights", min=0.0, max=3.0),
        Param("identity_weights", "list", [], "explicit identity weights (the first ones); overrides the seed",
              item_kind="float", min=-5.0, max=5.0),
        Param("identity_model", "path", None, "an ICT-FaceKit model file whose identity shapes the subject is "
              "drawn from (with data/ict-facekit/ict_identities.npz, 100: the 70 past the shipped 30 lie outside what the fitters "
              "fit); default: the shipped 30"),
        Param("identity_mesh", "path", None, "a neutral face in the head's topology (OBJ, PLY, VRML or .npy of its "
              "11,248 vertices, mm; the head conformed to a real scan) as the subject's identity, in place of the "
              "identity weights"),
        Param("detail_mm", "float", 0.0, "RMS of seeded surface relief over the face (wavelengths 5 to 30 mm), "
              "which no basis shape has", min=0.0, max=20.0, units="mm"),
        Param("expression_warp", "float", 0.0, "bend each expression by a seeded smooth field of this fraction "
              "of its size, out of the fitted expressions' span", min=0.0, max=2.0),
        Param("wrinkles", "bool", False, "expression folds finer than the mesh (forehead lines, crow's feet, "
              "nasolabial folds, 0.5 to 1.4 mm deep; dcs_synthetic.wrinkles), for synthetic.rig to film from "
              "output 'wrinkles'"),
        Param("subject_seed", "int", 0, "seed of the relief and the expression bends", min=0, max=2**31),
        Param("expression_seed", "int", 0, "seed of the performance", min=0, max=2**31),
        Param("speech", "bool", True, "perform speech-like jaw and lip motion"),
        Param("max_rotation_deg", "float", 15.0, "bound of head rotation about each axis", min=0.0, max=45.0,
              units="deg"),
        Param("max_translation_mm", "float", 20.0, "bound of head translation along each axis", min=0.0,
              max=200.0, units="mm"),
        Param("landmark_set", "path", None, "landmark set file (default: the built-in MPEG-4 set)"),
        Param("landmark_placement", "path", None, "the set's vertex on the ICT head per landmark "
              "(default: the built-in placement)"),
    )

    def specs(self, params, inputs, types):
        v, expression_names = ict.outline()
        lmset, _ = _landmarks(params)
        if params["identity_model"]:
            subject.identity_shapes(params["identity_model"])  # a bad file fails at validation
        if params["identity_mesh"]:
            subject.identity_mesh(str(params["identity_mesh"]))
        n, fps = params["frames"], params["fps"]
        if params["neutral_frame"] >= n:
            raise SpecError(f"param 'neutral_frame' = {params['neutral_frame']}, but the take has {n} frames")
        _, faces, uv, faces_uv = ict.mesh()
        topology = StaticSpec(n, labels=topologyspec.labels({"faces": faces, "uv": uv, "faces_uv": faces_uv}))
        return {"mesh": FrameSpec(n, (v, 3), "float32", fps=fps), "topology": topology, "albedo": StaticSpec(n),
                "shapes": StaticSpec(n),
                "landmarks": FrameSpec(n, (len(lmset.ids), 3), "float32", labels=lmset.ids, fps=fps),
                "pose": FrameSpec(n, (4, 4), "float64", fps=fps),
                "weights": FrameSpec(n, (len(expression_names),), "float32", labels=expression_names, fps=fps),
                "faps": FrameSpec(n, (68,), "int32", fps=fps), "fapu": StaticSpec(n, labels=lmset.ids),
                "wrinkles": FrameSpec(n, (len(wrinkles.NAMES),), "float32", labels=wrinkles.NAMES, fps=fps)}

    def _neutral(self, params) -> tuple[landmarks.LandmarkSet, np.ndarray, np.ndarray, fap.NeutralFace]:
        model = ict.load()
        lmset, ids = _landmarks(params)
        identity = (subject.identity_mesh(str(params["identity_mesh"])) if params["identity_mesh"] else
                    model.neutral + np.tensordot(_identity(params), subject.identity_shapes(params["identity_model"]), 1))
        base = identity + subject.surface_detail(model.neutral, model.faces, params["detail_mm"], params["subject_seed"])
        return lmset, ids, base.astype(np.float32), fap.neutral_face(base[ids], lmset)

    @staticmethod
    def _expressions(params) -> np.ndarray:
        deltas = anchored.expressions(str(params["landmark_set"] or landmarks.DEFAULT_SET),
                                      str(params["landmark_placement"] or landmarks.ICT_PLACEMENT))
        return subject.warp_expressions(deltas, params["expression_warp"], params["subject_seed"] + 1)

    def compute_static(self, ctx):
        model = ict.load()
        lmset, *_, neutral = self._neutral(ctx.params)
        shapes = self._expressions(ctx.params)
        return {"topology": {"faces": model.faces, "uv": model.uv, "faces_uv": model.faces_uv},
                "shapes": {"deltas": np.asarray(shapes, np.float32)},
                "albedo": albedo(model.neutral, model.faces, model.landmarks68),
                "fapu": neutral.to_json(lmset)}

    def compute(self, ctx):
        p = ctx.params
        model = ict.load()
        lmset, ids, base, neutral = self._neutral(p)
        perf = script.perform(p["expression_seed"], max(p["neutral_frame"], p["frames"] - p["neutral_frame"]) / p["fps"],
                              p["max_rotation_deg"],
                              p["max_translation_mm"], p["speech"])
        t = np.abs(np.arange(ctx.frames.start, ctx.frames.stop) - p["neutral_frame"]) / p["fps"]
        weights = perf.weights(model.expression_names, t).astype(np.float32)
        local = model.pose(base, weights, self._expressions(p))
        angles, shift = perf.motion(t)
        rot = headpose.from_euler_xyz(angles)
        c = pivot(base, lmset, ids)
        pose = np.tile(np.eye(4), (len(t), 1, 1))
        pose[:, :3, :3] = rot
        pose[:, :3, 3] = c - rot @ c + shift
        mesh = (np.einsum("fij,fvj->fvi", rot.astype(np.float32), local)
                + pose[:, None, :3, 3].astype(np.float32)).astype(np.float32)
        # reference FAPs: the true local landmarks, in the neutral face's head frame
        head_frame = (local[:, ids].astype(np.float64) - neutral.pivot) @ neutral.axes.T
        head_rot = neutral.axes @ rot @ neutral.axes.T
        faps = fap.faps_from_local(head_frame, head_rot, neutral, lmset)
        folds = (wrinkles.depths(weights, model.expression_names) if p["wrinkles"] else
                 np.zeros((len(t), len(wrinkles.NAMES)), np.float32))
        return {"mesh": mesh, "landmarks": mesh[:, ids], "pose": pose, "weights": weights, "faps": faps,
                "wrinkles": folds}
