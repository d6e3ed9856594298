"""``landmarks.read``: landmarks another tool gave (MeshLab, menpo, an iBUG-68 array, a CSV) as a
take's landmarks (dcsflow.face.landmarkfile)."""

from __future__ import annotations

import functools

import numpy as np

from dcsflow import FrameSpec, Node, Param, Port, SpecError, StaticSpec
from dcsflow.face import landmarkfile, landmarks, units
from dcsflow.face.surface import Surface


@functools.lru_cache(maxsize=4)
def _given(path: str, set_path: str | None, mm_per_unit: float, first_point: int) -> landmarkfile.Given:
    try:
        lmset = None
        if set_path is not None:
            lmset = landmarks.load_set(set_path)
        elif not path.lower().endswith((".csv", ".json", ".ljson")):
            lmset = landmarks.load_set()
        return landmarkfile.read(path, lmset, mm_per_unit, first_point)
    except landmarks.LandmarkFileError as e:
        raise SpecError(str(e)) from None


def given(p) -> landmarkfile.Given:
    if p["path"] is None:
        raise SpecError("param 'path' is required: the landmark file to read")
    return _given(str(p["path"]), p["landmark_set"] and str(p["landmark_set"]), units.MM_PER_UNIT[p["units"]],
                  p["first_point"])


class Read(Node):
    type = "landmarks.read"
    version = 1
    doc = ("Reads landmarks given in a file for one or more frames: the CSV or JSON of export.landmarks, a .npy "
           "array of a named set ([L, 3] or [F, L, 3]; a part of the set from param 'first_point'), menpo LJSON "
           "(iBUG 68) or MeshLab picked points (.pp). Frames and points the file leaves out are unknown (NaN, "
           "confidence 0). With scans connected, a point further than max_off_scan_mm from its frame's scan is "
           "warned about, naming the frame and point, and gets confidence 0. The file's units are checked by the "
           "eye separation of each frame (where the set has eye corners or pupils): off by a power of ten, the "
           "file is refused before anything runs; with scans connected, landmarks that do not fit their frame's "
           "scan (far outside it, or spanning a hundredth or three times its size) fail the frame "
           "(dcsflow.face.units).")
    inputs = (Port("scan", "scan", "the take's scans: how many frames, and the surface each point is checked "
                   "against", optional=True),)
    outputs = (Port("landmarks", "landmarks", "the given landmarks per frame, mm (NaN where not given)"),
               Port("confidence", "landmarks.confidence", "1 where given (and on the scan), else 0"),
               Port("keyframe", "landmarks.frame", "the first given frame's landmarks: a tracker's start in place "
                    "of landmarks.place"))
    params = (
        Param("path", "path", None, "the landmark file (.csv, .json, .npy, .ljson, .pp)"),
        Param("landmark_set", "path", None, "the set the file's points are of (default: the ids of a CSV or "
              "JSON file, iBUG 68 for LJSON, else the built-in MPEG-4 set)"),
        Param("first_point", "int", 0, "the set's point the first row (.npy) or the name '0' (.pp) is: 17 for "
              "iBUG 17-67", min=0, max=100_000),
        Param("units", "str", "mm", "the file's units", choices=tuple(units.MM_PER_UNIT)),
        Param("frame", "int", 0, "the take's frame the file's frame 0 is", min=0, max=10_000_000),
        Param("frames", "int", 0, "frames of the take when no scan is connected (0: up to the file's last)", min=0,
              max=10_000_000),
        Param("drop", "list", [], "points of the file to leave unknown (iBUG's jaw contour, ibug_00 to ibug_16, "
              "which annotators trace where the face's outline is in a picture)", item_kind="str"),
        Param("max_off_scan_mm", "float", 10.0, "a given point further than this from its frame's scan is off it",
              min=0.0, max=1e5, units="mm"),
    )

    def _frames(self, params) -> dict[int, np.ndarray]:
        g = given(params)
        dropped = [i for i, pid in enumerate(g.labels) if pid in set(params["drop"])]
        out = {}
        for f, xyz in g.frames.items():
            out[params["frame"] + f] = xyz.copy()
            out[params["frame"] + f][dropped] = np.nan
        return out

    def specs(self, params, inputs, types):
        g = given(params)
        unknown = [pid for pid in params["drop"] if pid not in g.labels]
        if unknown:
            raise SpecError(f"param 'drop' names {unknown}, which {params['path']} does not hold (it holds "
                            f"{', '.join(g.labels[:4])}, ...)")
        frames = self._frames(params)
        for f, xyz in frames.items():
            finding = units.landmark_units(xyz, g.labels, params["units"])
            if finding is not None and finding.error:
                raise SpecError(f"param 'path': {params['path']}: frame {f}: {finding.text}")
        scan = inputs.get("scan")
        n = scan.n_frames if scan is not None else (params["frames"] or max(frames) + 1)
        beyond = [f for f in frames if f >= n]
        if beyond:
            raise SpecError(f"param 'path': {params['path']} gives frame {beyond[0]} (param 'frame' "
                            f"{params['frame']} added), but the take has {n} frames")
        return {"landmarks": FrameSpec(n, (len(g.labels), 3), "float32", labels=g.labels),
                "confidence": FrameSpec(n, (len(g.labels),), "float32", labels=g.labels),
                "keyframe": StaticSpec(n, labels=g.labels)}

    def compute_static(self, ctx):
        g = given(ctx.params)
        first = min(self._frames(ctx.params))
        xyz = self._frames(ctx.params)[first]
        return {"keyframe": {"frame": first, "labels": list(g.labels),
                             "xyz": [[round(float(v), 6) for v in p] if np.isfinite(p).all() else [None] * 3
                                     for p in xyz]}}

    def compute(self, ctx):
        p = ctx.params
        g, frames = given(p), self._frames(p)
        out = np.full((len(ctx.frames), len(g.labels), 3), np.nan, np.float32)
        for i, f in enumerate(ctx.frames):
            if f in frames:
                out[i] = frames[f]
        conf = np.isfinite(out).all(-1).astype(np.float32)
        for i, f in enumerate(ctx.frames):
            finding = units.landmark_units(out[i], g.labels, p["units"])
            if finding is not None:  # a warning: errors were refused at plan time
                ctx.warn(f"{p['path']}: {finding.text}", f, finding.values)
        if ctx.connected("scan"):
            for i, (f, scan) in enumerate(zip(ctx.frames, ctx.read("scan"))):
                why = units.disagreement(out[i], scan["vertices"])
                if why is not None:
                    raise ValueError(f"frame {f}: {p['path']} and the frame's scan (input 'scan') are not in one "
                                     f"unit: {why} (param 'units' of this node, and of the scan's source)")
                self._check_on_scan(ctx, f, scan, out[i], conf[i], g.labels)
        return {"landmarks": out, "confidence": conf}

    @staticmethod
    def _check_on_scan(ctx, frame: int, scan: dict, xyz: np.ndarray, conf: np.ndarray, labels) -> None:
        """Confidence 0, and a warning naming the frame and points, for given points off the scan."""
        known = np.flatnonzero(conf > 0)
        if not len(known):
            return
        surface = Surface(scan["vertices"], scan["faces"])
        if surface.empty:
            ctx.warn(f"the scan is empty: the {len(known)} given landmarks cannot be checked against it", frame)
            return
        closest, _ = surface.closest(xyz[known])
        off = known[np.linalg.norm(closest - xyz[known], axis=1) > ctx.params["max_off_scan_mm"]]
        if len(off):
            conf[off] = 0.0
            names = ", ".join(f"'{labels[i]}'" for i in off[:8]) + (" ..." if len(off) > 8 else "")
            ctx.warn(f"{len(off)} given landmarks lie more than {ctx.params['max_off_scan_mm']:g} mm from the scan "
                     f"(confidence 0): {names}", frame)
