"""``landmarks.retrack``: landmarks.track's landmarks with the manual edits, re-tracked from each
edited frame only until they agree with the automatic track again.

At an edited frame the generic head is fitted to the scan meeting the edits (from the automatic
fit there). Then frame by frame away from the neutral frame (param 'neutral_frame', the track's
own, ``dcsflow.Outward``): after an edit after it, before an edit before it:

- a touch-up (every edited landmark within ``touch_up_mm`` of the track) is lifted from the
  track's own 2D tracks of the frame (``landmarks.track``'s output ``tracks``), from the corrected
  fit of the frame before it in that order: the same observations, another start, so it settles back onto the
  track within a few frames;
- a correction (an edit further off: the track followed the wrong thing) is tracked anew, by
  optical flow from the edited frame, as the tracker does from a keyframe.

A re-tracked frame whose landmarks all lie within ``rejoin_mm`` of the track's is given as the
track's own (its landmarks, confidence, fit and head), so what reads it sees no change there; the
re-track goes on from its own landmarks. Once it has stayed that close for ``rejoin_frames``
frames in a row, the frames beyond it are the track's own; after the neutral frame the node ends
its segment there (``ctx.end_segment``): the items after it are not run again. Before it an item
reads the frames up to the next edit (or the neutral frame) and walks down from there, so an edit
at frame k reruns the items from k towards frame 0, none between k and the neutral frame; their
frames past the rejoin come out as the track's, and what reads them is not run again. With param
'segment_frames' (the track's restarts, graphs/farm.yaml) a re-track also ends at a restart: the
track starts afresh there from the neutral frame's fit, so what the edit corrected does not reach
past it.
"""

from __future__ import annotations

import numpy as np

from dcsflow import FrameSpec, Node, Outward, Param, Port, SpecError
from dcsflow.face.camera import cameras_of
from dcsflow.face.fit import FitState

from .common import NEUTRAL_FRAME, check_neutral_frame, edited_frames, fitter, frame_edits, landmark_set
from .track import SEGMENT_FRAMES, Keyframe, Outputs, Tracker, frame_data, restarts

COPY, TOUCH_UP, CORRECTION = 0, 1, 2
STATUS = ("mode", "offset_mm", "agreeing")


class Retrack(Node):
    type = "landmarks.retrack"
    version = 4
    doc = ("landmarks.track's output with the manual edits (dcsflow landmarks edit, the mark-up page): each edited "
           "frame is fitted to meet its edits, and the frames after it are tracked again until they agree with the "
           "automatic track (param 'rejoin_mm' for 'rejoin_frames' frames); from there on they are the track's, as is "
           "every re-tracked frame within 'rejoin_mm' of it. Edits before param 'neutral_frame' (the track's) are "
           "re-tracked backwards, towards frame 0. A re-track ends at the track's restarts (param 'segment_frames', "
           "the track's). An "
           "edit within 'touch_up_mm' of the track is lifted from the track's own 2D tracks; one further off is "
           "tracked anew by optical flow from the edited frame. Edits are source data kept in the store's journal; "
           "undo them with dcsflow landmarks undo.")
    inputs = (Port("colour", "images.colour", "the colour cameras (landmarks.track's)"),
              Port("calibration", "calibration"),
              Port("scan", "scan", "the scan mesh of each frame (landmarks.track's)"),
              Port("landmarks", "landmarks", "landmarks.track's landmarks"),
              Port("confidence", "landmarks.confidence", "landmarks.track's confidence"),
              Port("fit", "series", "landmarks.track's fit of the head per frame"),
              Port("tracks", "landmarks.tracks", "landmarks.track's 2D tracks per frame"),
              Port("head", "mesh.sequence", "landmarks.track's fitted head per frame"),
              Port("subject", "table", "landmarks.track's subject: its identity and tracking params"))
    outputs = (Port("landmarks", "landmarks", "landmarks per frame with the edits, mm"),
               Port("confidence", "landmarks.confidence", "per landmark and frame; 1 on edited frames"),
               Port("fit", "series", "the head's fit per frame"),
               Port("head", "mesh.sequence", "the fitted head per frame, mm (conform.nicp's input 'start')"),
               Port("status", "series", "per frame: 0 the track's own, 1 a touch-up, 2 a correction tracked anew; the "
                    "largest distance of a landmark from the track (mm); frames in a row within 'rejoin_mm'"))
    params = (
        Param("edit_sigma_mm", "float", 0.2, "how closely the fit at an edited frame meets the edits", min=0.01,
              max=10.0, units="mm"),
        Param("touch_up_mm", "float", 1.0, "an edit whose landmarks all lie within this of the track is a touch-up, "
              "lifted from the track's own 2D tracks; further, the frames after it are tracked anew from it",
              min=0.0, max=1000.0, units="mm"),
        Param("rejoin_mm", "float", 0.05, "the re-track has rejoined the track when every landmark is this close",
              min=0.0, max=100.0, units="mm"),
        Param("rejoin_frames", "int", 3, "for this many frames in a row", min=1, max=10_000),
        NEUTRAL_FRAME,
        SEGMENT_FRAMES,
    )
    journal = "landmarks"

    def footprint(self, params):
        return Outward(params["neutral_frame"])

    def keyframes(self, params):
        return restarts(params, [])  # the track's restarts; the edited frames, the engine adds

    def specs(self, params, inputs, types):
        lm = inputs["landmarks"]
        if not lm.labels:
            raise SpecError("input 'landmarks' does not name its landmarks: edits need landmark ids")
        n = lm.n_frames
        check_neutral_frame(params, n)
        for port in ("colour", "scan", "confidence", "fit", "tracks", "head"):
            if inputs[port].n_frames != n:
                raise SpecError(f"input '{port}' has {inputs[port].n_frames} frames, 'landmarks' {n}")
        if inputs["tracks"].frame_shape[1] != lm.frame_shape[0]:
            raise SpecError(f"input 'tracks' has {inputs['tracks'].frame_shape[1]} landmarks, 'landmarks' "
                            f"{lm.frame_shape[0]}")
        return {"landmarks": lm, "confidence": inputs["confidence"], "fit": inputs["fit"], "head": inputs["head"],
                "status": FrameSpec(n, (len(STATUS),), "float64", labels=STATUS)}

    def compute(self, ctx):
        p = ctx.params
        tp = ctx.static("subject")["tracking"]
        lmset, vertex_ids = landmark_set(tp)
        fit = fitter(weight_sigma=tp["expression_sigma"])
        n_id = len(fit.model.identities)
        tracker = Tracker(tp, cameras_of(ctx.static("calibration"), "colour"), vertex_ids)
        fp, edited = self.footprint(p), edited_frames(ctx)
        track_restarts = set(restarts(p, [], ctx.n_frames))  # the track starts afresh there: so does the re-track
        keyframes = restarts(p, edited, ctx.n_frames)
        walks = fp.walks(ctx.frames.start, ctx.frames.stop, keyframes)
        a = ctx.frames.start
        span = range(a, max([ctx.frames.stop] + [w.start + 1 for w in walks if w.step == -1]))
        auto = {port: ctx.read(port, span) for port in ("landmarks", "confidence", "fit", "tracks", "head")}
        n, L = len(ctx.frames), len(vertex_ids)
        out = Outputs.empty(n, L, len(tracker.cams), FitState.size(fit.model))
        head = auto["head"][:n].copy()
        status = np.zeros((n, len(STATUS)))

        def edited_frame(f: int, edits: dict) -> tuple[int, Keyframe]:
            """The fit at an edited frame, from the track's, meeting the edits; touch-up or correction."""
            surface, imgs = frame_data(ctx, f)
            if surface.empty:
                raise ValueError(f"frame {f}: an edited frame with an empty scan: nothing to fit the edits to")
            track_fit, track_lm = ((auto["fit"][f - a], auto["landmarks"][f - a]) if f in span else
                                   (ctx.read("fit", range(f, f + 1))[0], ctx.read("landmarks", range(f, f + 1))[0]))
            state = tracker.keyframe(surface, edits, FitState.from_vector(track_fit, n_id), p["edit_sigma_mm"])
            points = fit.world(state, vertex_ids)
            for k, xyz in edits.items():
                points[k] = xyz
            far = max(float(np.linalg.norm(xyz - track_lm[k])) for k, xyz in edits.items())
            return (TOUCH_UP if far <= p["touch_up_mm"] else CORRECTION), tracker.keyframe_of(f, imgs, points,
                                                                                          surface, state)

        ended = None
        for walk in walks:
            mode, agreeing, key = COPY, 0, None
            prev_points = prev_state = prev_imgs = None
            carried = walk.step == 1 and walk.start == a and fp.carries_state(a, keyframes)
            prev = ctx.state("status") if carried else None  # the frame before: re-tracked, not yet handed back?
            if prev is not None and prev[0] != COPY and prev[2] < p["rejoin_frames"]:
                mode, agreeing = int(prev[0]), int(prev[2])
                e = fp.segment_start(a, keyframes)  # the edited frame: the confidence's reference, a correction's start
                _, key = edited_frame(e, frame_edits(ctx, lmset, e))
            if carried:
                prev_points, prev_state = ctx.state("landmarks").astype(np.float64), ctx.state("fit")
                prev_state = FitState.from_vector(prev_state, n_id)
            if walk.step == 1:
                ended = walk.start if mode == COPY else None
            for f in walk:
                i = f - a
                edits = frame_edits(ctx, lmset, f)
                tracks = auto["tracks"][i]
                if f in track_restarts and mode != COPY and not edits:
                    mode, agreeing, key = COPY, 0, None
                    if walk.step == 1:
                        ended = f
                if edits:
                    mode, key = edited_frame(f, edits)
                    points, conf, state, imgs, agreeing = key.points, np.ones(L), key.state, key.images, 0
                    ended = None
                elif mode == COPY:
                    points, conf, imgs = auto["landmarks"][i], auto["confidence"][i], None
                    state = FitState.from_vector(auto["fit"][i], n_id)
                else:
                    surface, imgs = frame_data(ctx, f)
                    if surface.empty:
                        ctx.warn("the scan is empty: landmarks held from the neighbouring frame, confidence 0", f)
                        points, conf, state = prev_points, np.zeros(L), prev_state
                    else:
                        if mode == CORRECTION:
                            tracks = tracker.observe(key, prev_imgs, prev_points, imgs)
                        points, conf, state = tracker.lift(tracks, surface, prev_state, key)
                offset = float(np.linalg.norm(np.asarray(points) - auto["landmarks"][i], axis=1).max())
                if mode != COPY and not edits:
                    agreeing = agreeing + 1 if offset <= p["rejoin_mm"] else 0
                if f in ctx.frames:
                    status[i] = (mode, offset, agreeing)
                    if agreeing:  # within rejoin_mm of the track: the frame is the track's; downstream sees no change
                        out.put(i, auto["landmarks"][i], auto["confidence"][i],
                                FitState.from_vector(auto["fit"][i], n_id), auto["tracks"][i])
                    else:
                        out.put(i, points, conf, state, tracks)
                        if mode != COPY:
                            head[i] = fit.world(state)
                if mode != COPY and agreeing >= p["rejoin_frames"]:
                    mode, agreeing, key = COPY, 0, None
                    if walk.step == 1:
                        ended = f + 1
                prev_points, prev_state, prev_imgs = np.asarray(points, np.float64), state, imgs
        if ended is not None:
            ctx.end_segment(ended)
        return {"landmarks": out.landmarks, "confidence": out.confidence, "fit": out.fit, "head": head,
                "status": status}
