"""``landmarks.track``: the automatic tracker the paper's conclusion asks for.

Per segment (from a keyframe to the next) and per frame:

1. optical flow in each colour camera, from the keyframe's image straight to this frame's
   (temporally disjoint pairs: errors do not add up along the take), started where the previous
   frame's landmarks project; pyramidal Lucas-Kanade, checked forward-backward and by patch
   correlation. Where the keyframe's appearance is too far gone, flow chained from the previous
   frame takes over;
2. the tracks lifted to 3D by fitting the generic head (ICT: pose and expression, the subject's
   identity fixed once per take) to this frame's scan and to every good track in every camera at
   once: the cameras triangulate, the scan holds the surface;
3. each landmark is its vertex of the fitted head (held to the scan by the fit: the nearest scan
   point itself slides at the scan's edges).

Each landmark gets a confidence in [0, 1] from how much worse the fitted head meets the scan around
it than at the segment's keyframe (a misfit that grew there is what puts a landmark off; the misfit
the keyframe already had, the subject's and the scan's own, is not held against it), and 0 throughout
when the placement it starts from has confidence 0 (common.start_trust). Keyframes: the neutral
frame (param 'neutral_frame', where ``landmarks.place`` put the set) and the frames of param
'keyframes', and with param 'segment_frames' every that many frames from the neutral frame both ways
(a farm's take tracked in parallel segments, graphs/farm.yaml); the track runs outward from the
neutral frame (``dcsflow.Outward``): forwards to the end, backwards to frame 0, the flow of a frame
before it started where the frame after it projects. Every segment starts from the neutral frame's
fit, fitted onto its keyframe's scan (``Tracker.keyframe``). Manual edits are not
this node's: ``landmarks.retrack`` corrects its track from each edited frame until the two agree.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from dcsflow import FrameSpec, Param, Port, SpecError, StaticSpec
from dcsflow.face.camera import Camera, cameras_of
from dcsflow.face import align, ict
from dcsflow.face.fit import FitState, Observation
from dcsflow.face.surface import Surface, vertex_normals

from .common import (NEUTRAL_FRAME, SET_PARAMS, UNTRUSTED_KEYFRAME, SegmentedTracker, check_neutral_frame, fitter,
                     landmark_set, start_trust)

#: the longest take a frame param allows (NEUTRAL_FRAME's bound): restarts are given up to it
LAST_FRAME = 10_000_000

SEGMENT_FRAMES = Param(
    "segment_frames", "int", 0, "restart the track every this many frames from the neutral frame, both ways, so "
    "that a farm tracks the take's segments in parallel; 0: no restarts but the neutral frame and param "
    "'keyframes'; one value for landmarks.track and landmarks.retrack (a YAML anchor, graphs/farm.yaml)",
    min=0, max=LAST_FRAME, units="frames")


def restarts(params, others, stop: int = LAST_FRAME) -> list[int]:
    """The frames in [0, stop) that the track restarts at, sorted: ``others`` (the neutral frame,
    param 'keyframes', edited frames) and, with param 'segment_frames', the neutral frame plus and
    minus every multiple of it (a lattice of up to LAST_FRAME / segment_frames frames, merged
    without hashing it)."""
    every, neutral = params["segment_frames"], params["neutral_frame"]
    others = {k for k in others if k < stop}
    if not every:
        return sorted(others)
    off_lattice = [k for k in others if (k - neutral) % every]
    return sorted(off_lattice + list(range(neutral % every, stop, every)))


LK = dict(winSize=(21, 21), maxLevel=3, criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 30, 0.01))


def _grey(img: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)


def _ncc(a: np.ndarray, b: np.ndarray, pa: np.ndarray, pb: np.ndarray, size: int = 11) -> np.ndarray:
    """Normalised cross-correlation of size x size patches around pa in a and pb in b."""
    out = np.zeros(len(pa))
    for i, (p, q) in enumerate(zip(pa, pb)):
        x = cv2.getRectSubPix(a, (size, size), (float(p[0]), float(p[1]))).astype(np.float64).ravel()
        y = cv2.getRectSubPix(b, (size, size), (float(q[0]), float(q[1]))).astype(np.float64).ravel()
        x -= x.mean()
        y -= y.mean()
        den = np.sqrt((x * x).sum() * (y * y).sum())
        out[i] = (x * y).sum() / den if den > 1e-6 else 0.0
    return out


def _lk(a: np.ndarray, b: np.ndarray, pa: np.ndarray, guess: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points pa of image a found in image b (starting at guess), and their forward-backward error (px)."""
    pa = pa.astype(np.float32).reshape(-1, 1, 2)
    pb, ok, _ = cv2.calcOpticalFlowPyrLK(a, b, pa, guess.astype(np.float32).reshape(-1, 1, 2).copy(),
                                         flags=cv2.OPTFLOW_USE_INITIAL_FLOW, **LK)
    back, ok2, _ = cv2.calcOpticalFlowPyrLK(b, a, pb, pa.copy(), flags=cv2.OPTFLOW_USE_INITIAL_FLOW, **LK)
    fb = np.linalg.norm((back - pa).reshape(-1, 2), axis=1)
    fb[(ok.ravel() == 0) | (ok2.ravel() == 0)] = np.inf
    return pb.reshape(-1, 2), fb


@dataclass(frozen=True)
class Keyframe:
    frame: int
    images: list[np.ndarray]   # grey, per colour camera
    points: np.ndarray         # [L, 3] its landmarks
    seen: list[np.ndarray]     # per camera: [L] bool, the landmarks it sees
    state: FitState
    residual: np.ndarray       # [L] the fit's local residual there (Tracker.local_residual), mm


class Tracker:
    """The state of one work item: the keyframe's images and landmarks, and the fitting."""

    def __init__(self, params, cams: list[Camera], vertex_ids: np.ndarray):
        self.p = params
        self.cams = cams
        self.vid = vertex_ids
        self.fit = fitter(weight_sigma=params["expression_sigma"])
        neutral = self.fit.model.neutral
        self.neighbours = [np.flatnonzero(np.linalg.norm(neutral[self.fit.samples] - neutral[v], axis=1) < 8.0)
                           for v in vertex_ids]

    # ------------------------------------------------------------------ keyframes

    def keyframe(self, surface: Surface, targets: dict[int, np.ndarray], start: FitState, sigma: float) -> FitState:
        """The fit at a keyframe: from the take's start (the fit at the neutral frame) onto the scan, meeting
        the targets (landmark index -> xyz) there."""
        f = self.fit
        tgt = self._targets(targets, sigma)
        state, _ = f.fit(surface, start, expression=False, iterations=6, max_distance=8.0, targets=tgt)
        state, _ = f.fit(surface, state, expression=True, iterations=12, max_distance=4.0, targets=tgt)
        return state

    def keyframe_of(self, frame: int, images: list[np.ndarray], points: np.ndarray, surface: Surface,
                    state: FitState) -> Keyframe:
        """The keyframe a segment is tracked from: its images, landmarks and fit onto ``surface``."""
        return Keyframe(frame, images, points, self.visible(state), state, self.local_residual(surface, state))

    def _targets(self, targets: dict[int, np.ndarray], sigma: float):
        if not targets:
            return None
        idx = np.array(sorted(targets))
        return self.vid[idx], np.array([targets[i] for i in idx], float), sigma

    def visible(self, state: FitState) -> list[np.ndarray]:
        """Per camera, the landmarks it sees on the fitted head (facing it, not hidden)."""
        verts = self.fit.world(state)
        normals = vertex_normals(verts, self.fit.model.faces)
        head = Surface(verts, self.fit.model.faces)
        pts, nrm = verts[self.vid], normals[self.vid]
        out = []
        for c in self.cams:
            to = c.centre - pts
            dist = np.linalg.norm(to, axis=1)
            to /= dist[:, None]
            facing = np.einsum("ij,ij->i", to, nrm) > self.p["min_view_cos"]
            hit = head.hit(pts + 0.5 * to, to)
            px = c.project(pts)
            inside = (px[:, 0] > 12) & (px[:, 0] < c.width - 12) & (px[:, 1] > 12) & (px[:, 1] < c.height - 12)
            out.append(facing & inside & (hit > dist - 1.0))
        return out

    # ------------------------------------------------------------------ one frame

    def observe(self, key: "Keyframe", prev_imgs, prev_points, imgs) -> np.ndarray:
        """Each landmark followed by optical flow from the keyframe into this frame's images,
        started where the previous frame's landmarks project: [cameras, L, 4] of pixel (x, y), its
        uncertainty (px) and its quality in [0, 1] (patch correlation and forward-backward error),
        NaN where a camera has no good track of it."""
        p = self.p
        out = np.full((len(self.cams), len(self.vid), 4), np.nan, np.float32)
        for c, cam in enumerate(self.cams if p["flow"] else ()):
            idx = np.flatnonzero(key.seen[c])
            if not len(idx):
                continue
            ref = cam.project(key.points[idx])
            guess = cam.project(prev_points[idx])
            got, fb = _lk(key.images[c], imgs[c], ref, guess)
            ncc = _ncc(key.images[c], imgs[c], ref, got)
            weak = (fb > p["fb_max_px"]) | (ncc < p["min_correlation"])
            if prev_imgs is not None and weak.any():
                chained, fb2 = _lk(prev_imgs[c], imgs[c], guess[weak], guess[weak])
                ncc2 = _ncc(prev_imgs[c], imgs[c], guess[weak], chained)
                better = (fb2 <= p["fb_max_px"]) & (ncc2 >= p["min_correlation"])
                w = np.flatnonzero(weak)[better]
                got[w], fb[w], ncc[w] = chained[better], fb2[better] + p["chain_penalty_px"], ncc2[better]
            good = (fb <= p["fb_max_px"] + p["chain_penalty_px"]) & (ncc >= p["min_correlation"])
            i = idx[good]
            out[c, i, :2] = got[good]
            out[c, i, 2] = p["flow_sigma_px"] + fb[good]
            out[c, i, 3] = np.clip(ncc[good], 0, 1) * np.exp(-(fb[good] / p["fb_max_px"]) ** 2)
        return out

    def lift(self, tracks: np.ndarray, surface: Surface, state: FitState, key: Keyframe):
        """Landmarks [L, 3], confidence [L] and the fit of one frame: the head fitted from ``state``
        to the scan and to every track (``observe``) at once; the confidence against ``key``'s
        residual (``confidence``)."""
        p = self.p
        good = np.isfinite(tracks[..., 0])
        obs = [Observation(self.cams[c], int(self.vid[i]), tracks[c, i, :2].astype(np.float64), float(tracks[c, i, 2]))
               for c, i in zip(*np.nonzero(good))]
        state, _ = self.fit.fit(surface, state, expression=True, iterations=p["iterations"], max_distance=4.0,
                                observations=obs)
        return self.fit.world(state, self.vid), self.confidence(self.local_residual(surface, state), key), state

    def confidence(self, residual: np.ndarray, key: Keyframe) -> np.ndarray:
        """[L] in [0, 1]: 0.5 ** ((rise / residual_rise_mm) ** 2), the rise being how much the local
        residual (mm) grew over the keyframe's (over 0 where the keyframe's head met no scan there;
        none where it shrank); 0 where the head meets no scan around the landmark.

        The rise alone, because on the synthetic rig it is the one feature the tracker has that
        tells the landmarks off by more than 2 mm: the local residual itself also holds the
        subject's misfit and the scan's noise, which the keyframe has as well (on a real passive take
        they are larger throughout), and the tracks' own quality (forward-backward error, patch
        correlation, residual after the fit, the cameras that track it) tells the off landmarks from
        the good ones no better than chance."""
        base = np.where(np.isfinite(key.residual), key.residual, 0.0)
        rise = np.maximum(residual - base, 0.0)  # inf where the head meets no scan: confidence 0
        return 0.5 ** ((rise / self.p["residual_rise_mm"]) ** 2)

    def local_residual(self, surface: Surface, state: FitState) -> np.ndarray:
        """[L] mean distance (mm) from the scan of the head's sample vertices within 8 mm of each
        landmark (inf where none of them meets the scan)."""
        k, s, n = self.fit.pairs(surface, state, 4.0)
        dist = np.full(len(self.fit.samples), np.nan)
        dist[k] = np.abs(np.einsum("ij,ij->i", self.fit.world(state, self.fit.samples[k]) - s, n))
        out = np.full(len(self.vid), np.inf)
        for i, nb in enumerate(self.neighbours):
            d = dist[nb]
            d = d[np.isfinite(d)]
            if len(d):
                out[i] = d.mean()
        return out


#: the params of the tracking itself, which landmarks.retrack continues with (from the subject table)
TRACKING = ("fb_max_px", "min_correlation", "chain_penalty_px", "flow_sigma_px", "min_view_cos", "residual_rise_mm",
            "iterations", "flow", "expression_sigma", "landmark_set", "ict_landmarks")


class Track(SegmentedTracker):
    type = "landmarks.track"
    version = 6
    doc = ("Tracks the landmark set through a take: optical flow in the colour cameras from the keyframe to each "
           "frame (chained flow where that fails), lifted to 3D by fitting the generic head to the frame's scan and "
           "to every track at once, then onto the scan. A confidence per landmark and frame. Starts at param "
           "'neutral_frame' and runs forwards to the end and backwards to frame 0, restarting at param 'keyframes' and every param 'segment_frames'. Landmarks placed with confidence 0 give every frame tracked from them confidence "
           "0, or fail (param 'untrusted_keyframe'). Manual edits are landmarks.retrack's: it corrects this track "
           "from each edit until the two agree again.")
    inputs = (Port("colour", "images.colour", "the colour cameras"),
              Port("calibration", "calibration"),
              Port("scan", "scan", "the scan mesh of each frame"),
              Port("start", "landmarks.frame", "the landmarks placed on the neutral frame (landmarks.place)"))
    outputs = (Port("landmarks", "landmarks", "landmarks per frame, mm"),
               Port("confidence", "landmarks.confidence", "per landmark and frame"),
               Port("fit", "series", "the generic head's fit per frame: rotation, translation, identity, weights"),
               Port("tracks", "landmarks.tracks", "per colour camera and landmark, the flow's pixel (x, y), its uncertainty "
                    "(px) and quality, NaN where the camera has no good track: what the fit was given"),
               Port("subject", "table", "the subject's identity weights, fitted once on the neutral frame, and the "
                    "tracking params"),
               Port("head", "mesh.sequence", "the fitted generic head (ICT topology) per frame, mm: a conformer's "
                    "first guess (conform.nicp's input 'start')"))
    journal = None
    params = (
        NEUTRAL_FRAME,
        Param("keyframes", "list", [], "extra frames to restart at (the neutral frame always is)",
              item_kind="int", min=0, max=10_000_000),
        SEGMENT_FRAMES,
        Param("fb_max_px", "float", 1.0, "largest forward-backward flow error of a good track", min=0.05, max=20.0,
              units="px"),
        Param("min_correlation", "float", 0.7, "least patch correlation of a good track", min=-1.0, max=1.0),
        Param("chain_penalty_px", "float", 0.3, "extra uncertainty of chained flow", min=0.0, max=10.0, units="px"),
        Param("flow_sigma_px", "float", 0.7, "uncertainty of a good track", min=0.05, max=20.0, units="px"),
        Param("min_view_cos", "float", 0.3, "a camera sees a landmark when it faces it at least this much",
              min=0.0, max=1.0),
        Param("residual_rise_mm", "float", 0.3, "confidence is 0.5 where the head meets the scan around a "
              "landmark this much worse (mean distance) than at the keyframe; below 0.5 the landmark is flagged",
              min=0.01, max=20.0, units="mm"),
        Param("iterations", "int", 6, "fitting iterations per frame", min=1, max=100),
        Param("flow", "bool", True, "track the landmarks by optical flow in the colour cameras; off, the head is "
              "fitted to each frame's scan alone (the baseline the flow is measured against)"),
        Param("expression_sigma", "float", 0.05, "prior spread of the head's expression weights: smaller keeps "
              "the fit from explaining scan noise with expressions", min=0.01, max=10.0),
        UNTRUSTED_KEYFRAME,
    ) + SET_PARAMS

    def static_frames(self, params):
        return [params["neutral_frame"]]

    def keyframes(self, params):
        return restarts(params, super().keyframes(params))

    def specs(self, params, inputs, types):
        lmset, _ = landmark_set(params)
        self.check_start(inputs, lmset)
        n = inputs["scan"].n_frames
        check_neutral_frame(params, n)
        if inputs["colour"].n_frames != n:
            raise SpecError(f"input 'colour' has {inputs['colour'].n_frames} frames, 'scan' {n}")
        size = FitState.length(ict.identity_count(), len(ict.outline()[1]))  # the head not loaded
        cams = inputs["colour"].frame_shape[0]
        return {"landmarks": FrameSpec(n, (len(lmset.ids), 3), "float32", labels=lmset.ids),
                "confidence": FrameSpec(n, (len(lmset.ids),), "float32", labels=lmset.ids),
                "fit": FrameSpec(n, (size,), "float64"), "tracks": FrameSpec(n, (cams, len(lmset.ids), 4), "float32"),
                "subject": StaticSpec(n), "head": FrameSpec(n, (ict.outline()[0], 3), "float32")}

    def compute_static(self, ctx):
        """The subject's identity: landmarks.place's fit of the head where the start holds it, else the
        head fitted to the neutral frame's scan through the given landmarks."""
        start = ctx.static("start")
        _, vertex_ids = landmark_set(ctx.params)
        f = ctx.params["neutral_frame"]
        self.check_start_frame(start, f)
        scan = ctx.read("scan", range(f, f + 1))[0]
        if not len(scan["faces"]):
            raise ValueError(f"frame {f}: the scan is empty: the tracker cannot start")
        surface = Surface(scan["vertices"], scan["faces"])
        fit = fitter()
        if len(start.get("fit", ())) == FitState.size(fit.model):
            # landmarks.place's own fit of the head: refitting it through its own landmarks only moves it
            # off (on the synthetic rig, frame 0: the forehead and temples 0.77 -> 1.17 mm)
            state = FitState.from_vector(start["fit"], len(fit.model.identities))
        else:
            placed = np.array(start["xyz"], float)
            ok = np.isfinite(placed).all(1)
            state, _ = fit.fit(surface, align.landmark_start(fit, vertex_ids, placed), identity=True,
                               expression=False, iterations=15, max_distance=5.0,
                               targets=(vertex_ids[ok], placed[ok], 1.0))
        return {"subject": {"identity": state.identity.tolist(), "start": state.vector().tolist(),
                            "tracking": {k: ctx.params[k] for k in TRACKING}}}

    def compute(self, ctx):
        p = ctx.params
        _, vertex_ids = landmark_set(p)
        subject = ctx.static("subject")
        fit = fitter(weight_sigma=p["expression_sigma"])
        n_id = len(fit.model.identities)
        tracker = Tracker(p, cameras_of(ctx.static("calibration"), "colour"), vertex_ids)
        placed = np.array(ctx.static("start")["xyz"], float)
        fp = self.footprint(p)
        keyframes = restarts(p, super().keyframes(p), ctx.n_frames)
        keys = set(fp.keys(keyframes))
        trust = start_trust(ctx, ctx.frames)

        def start_segment(k: int) -> Keyframe:
            """A keyframe, as every item of its segment recomputes it (a pure function of its inputs)."""
            surface, imgs = frame_data(ctx, k)
            if surface.empty:
                raise ValueError(f"frame {k}: keyframe with an empty scan: nothing to start tracking from")
            # the neutral frame: the placed landmarks guide the fit; its own landmarks are the fitted
            # head's, as on every other frame, so that it and the rest agree (FAP units are measured on
            # it: a jump there would scale every FAP)
            targets = {i: placed[i] for i in range(len(placed)) if np.isfinite(placed[i]).all()} \
                if k == p["neutral_frame"] else {}
            state = tracker.keyframe(surface, targets, FitState.from_vector(subject["start"], n_id), 1.0)
            return tracker.keyframe_of(k, imgs, fit.world(state, vertex_ids), surface, state)

        a = ctx.frames.start
        out = Outputs.empty(len(ctx.frames), len(vertex_ids), len(tracker.cams), FitState.size(fit.model))
        for walk in fp.walks(a, ctx.frames.stop, keyframes):
            key, prev_state, prev_points, prev_imgs = None, None, None, None
            if walk.step == 1 and walk.start == a and fp.carries_state(a, keyframes):
                key = start_segment(fp.segment_start(a, keyframes))
                prev_state = FitState.from_vector(ctx.state("fit"), n_id)
                prev_points = ctx.state("landmarks").astype(np.float64)
            for f in walk:
                if f in keys:
                    key = start_segment(f)
                tracks = np.full(out.tracks.shape[1:], np.nan, np.float32)
                if f == key.frame:
                    points, conf, state, imgs = key.points, np.ones(len(vertex_ids)), key.state, key.images
                else:
                    surface, imgs = frame_data(ctx, f)
                    if surface.empty:
                        ctx.warn("the scan is empty: landmarks held from the neighbouring frame, confidence 0", f)
                        points, conf, state = prev_points, np.zeros(len(vertex_ids)), prev_state
                    else:
                        tracks = tracker.observe(key, prev_imgs, prev_points, imgs)
                        points, conf, state = tracker.lift(tracks, surface, prev_state, key)
                if f in ctx.frames:
                    out.put(f - a, points, trust * np.asarray(conf), state, tracks)
                prev_points, prev_state, prev_imgs = np.asarray(points, np.float64), state, imgs
        return out.as_dict(fit, n_id)


def frame_data(ctx, f: int) -> tuple[Surface, list[np.ndarray]]:
    """A frame's scan and its colour images in grey."""
    scan = ctx.read("scan", range(f, f + 1))[0]
    imgs = [_grey(im) for im in ctx.read("colour", range(f, f + 1))[0]]
    return Surface(scan["vertices"], scan["faces"]), imgs


@dataclass
class Outputs:
    """A tracker item's per-frame outputs as they fill."""

    landmarks: np.ndarray
    confidence: np.ndarray
    fit: np.ndarray
    tracks: np.ndarray

    @classmethod
    def empty(cls, n: int, n_landmarks: int, n_cams: int, fit_size: int) -> "Outputs":
        return cls(np.zeros((n, n_landmarks, 3), np.float32), np.zeros((n, n_landmarks), np.float32),
                   np.zeros((n, fit_size)), np.full((n, n_cams, n_landmarks, 4), np.nan, np.float32))

    def put(self, i: int, points, confidence, state: FitState, tracks) -> None:
        self.landmarks[i], self.confidence[i], self.fit[i], self.tracks[i] = points, confidence, state.vector(), tracks

    def as_dict(self, fit, n_id: int) -> dict:
        head = np.stack([fit.world(FitState.from_vector(v, n_id)) for v in self.fit]).astype(np.float32)
        return {"landmarks": self.landmarks, "confidence": self.confidence, "fit": self.fit, "tracks": self.tracks,
                "head": head}
