"""``fap.encode``: landmark motion as MPEG-4 FAPs, exactly as the paper's section 5 does it."""

from __future__ import annotations

import numpy as np

from dcsflow import FrameSpec, Node, Param, Port, SpecError, StaticSpec
from dcsflow.face import fap, landmarks, norms


def landmark_ids(params, spec) -> landmarks.LandmarkSet:
    """The ids of a landmarks input: its labels, else the node's landmark_set param."""
    if spec is not None and getattr(spec, "labels", ()):
        return landmarks.LandmarkSet.from_ids(spec.labels)
    try:
        return landmarks.load_set(params["landmark_set"] or landmarks.DEFAULT_SET)
    except landmarks.LandmarkFileError as e:
        raise SpecError(str(e)) from None


#: inner lips further apart than this share of the eye separation (ES, its pupils or eye corners) on the
#: neutral frame: its mouth is open. MPEG-4's neutral face has the lips in contact (ISO/IEC 14496-2,
#: Annex C); on the synthetic performance's faces the neutral's inner lips are 0.01 to 0.04 apart,
#: speech and open smiles 0.13 and more (jawOpen 0.18 with a smile: 0.13 to 0.17; jawOpen 0.5:
#: 0.33 to 0.39), and a tracker's 1 mm error on the two points adds up to 0.03.
LIPS_APART = 0.08


def lips_apart(xyz: np.ndarray, lmset: landmarks.LandmarkSet) -> tuple[float, float] | None:
    """The inner lips' gap (2.2 to 2.3) in mm and as a share of the eye separation
    (dcsflow.face.norms), or None where the set or the frame lacks the points."""
    if not (lmset.has("2.2") and lmset.has("2.3")):
        return None
    eyes = norms.eye_separation(xyz, lmset)
    lips = np.asarray(xyz[lmset.indices(["2.2", "2.3"])], float)
    gap = float(np.linalg.norm(lips[0] - lips[1]))
    if eyes is None or not np.isfinite(gap):
        return None
    return gap, gap / max(eyes, 1e-9)


class Encode(Node):
    type = "fap.encode"
    version = 2
    doc = ("MPEG-4 FAPs from landmarks (the paper, section 5): FAP units on the neutral frame, the pivot as the "
           "mean of the ten ear points, the head axes from the ear and eye vectors, each frame's head rotation by SVD "
           "of the six rigid landmarks, then each FAP as its point's displacement along its axis over its unit. "
           "FAPs 48-50 are the head's pitch, yaw and roll. A neutral frame whose inner lips are apart (more than "
           "0.08 of the eye separation) is warned about.")
    inputs = (Port("landmarks", "landmarks", "landmarks per frame, mm"),)
    outputs = (Port("faps", "faps", "FAP values, 0 where the mask is off"),
               Port("pose", "pose", "estimated head pose: neutral head to this frame"),
               Port("fapu", "fapu", "the neutral face: FAP units, pivot, axes, mask"))
    params = (
        Param("neutral_frame", "int", 0, "the frame whose face is neutral (FAP units and key orientation)",
              min=0, max=10_000_000),
        Param("encode_cheeks", "bool", False, "also encode FAPs 39-42 (the paper leaves cheeks out)"),
        Param("landmark_set", "path", None, "landmark set, if the landmarks input carries no ids"),
    )

    def static_frames(self, params):
        return [params["neutral_frame"]]

    def specs(self, params, inputs, types):
        spec = inputs["landmarks"]
        lmset = landmark_ids(params, spec)
        if len(lmset.ids) != spec.frame_shape[0]:
            raise SpecError(f"the landmark set has {len(lmset.ids)} points, the landmarks input {spec.frame_shape[0]}")
        if params["neutral_frame"] >= spec.n_frames:
            raise SpecError(f"param 'neutral_frame' = {params['neutral_frame']}, but the take has {spec.n_frames} frames")
        missing = [i for i in fap.EARS_LEFT + fap.EARS_RIGHT + fap.RIGID if not lmset.has(i)]
        if missing:
            raise SpecError(f"the landmarks have no {missing}: the head pose needs the ten ear points and the "
                            f"rigid landmarks {list(fap.RIGID)}")
        n = spec.n_frames
        return {"faps": FrameSpec(n, (68,), "int32"), "pose": FrameSpec(n, (4, 4), "float64"), "fapu": StaticSpec(n, labels=lmset.ids)}

    def _set(self, ctx) -> landmarks.LandmarkSet:
        labels = ctx.labels("landmarks")
        return landmarks.LandmarkSet.from_ids(labels) if labels else landmark_ids(ctx.params, None)

    def compute_static(self, ctx):
        f = ctx.params["neutral_frame"]
        lmset = self._set(ctx)
        xyz = ctx.read("landmarks", range(f, f + 1))[0]
        neutral = fap.neutral_face(xyz, lmset, f, ctx.params["encode_cheeks"])
        gap = lips_apart(xyz, lmset)
        if gap is not None and gap[1] > LIPS_APART:
            ctx.warn(f"the neutral frame is not neutral: its inner lips are {gap[0]:.1f} mm apart ({gap[1]:.2f} of the "
                     f"eye separation, a neutral face's are in contact: at most {LIPS_APART}), so every FAP is "
                     "measured from an open mouth: choose a neutral frame (param 'neutral_frame')", f,
                     {"lips_apart_mm": round(gap[0], 2), "share_of_eye_separation": round(gap[1], 3)})
        return {"fapu": neutral.to_json(lmset)}

    def compute(self, ctx):
        neutral, lmset = fap.NeutralFace.from_json(ctx.static("fapu"))
        enc = fap.encode(ctx.read("landmarks"), neutral, lmset, ctx.frames.start)
        for k in np.flatnonzero(enc.residual > 2.0):
            ctx.warn(f"the rigid landmarks move {enc.residual[k]:.1f} mm RMS against the neutral frame after the "
                     f"head rotation: check the eye corners and ear top joins", ctx.frames.start + int(k))
        return {"faps": enc.faps, "pose": enc.pose}
