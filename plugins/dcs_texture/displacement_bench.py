"""The benchmark of texture.displacement against the synthetic subject's true wrinkles: a short
take of the wrinkled subject (dcs_synthetic.wrinkles) through the rig, stereo, the fused scan and
the conformer, its maps baked against the conformed head and graded at the texels both cameras
of some pod see.

What the map is graded against. The map is relative to the conformed mesh; the wrinkles are
relative to the true smooth mesh, and the conformer sits 1 to 2 mm off that, smoothly. So the
truth is re-expressed relative to the conformed mesh: from each texel's point on the conformed
mesh, along its interpolated normal, a ray is cast onto the true wrinkled surface (``t_w``) and onto
the true smooth one (``t_s``). A perfect scan would give the map ``t_w``; its fine band, what the
mesh's own misfit is not, is ``t_w - t_s``: the true wrinkle as the conformed mesh's normal sees
it. The map's fine band is ``map - t_s`` (the same misfit taken out of both), so the grade is of the
wrinkles alone, neither helped nor hurt by the conformer's smooth misfit, which a map of that
misfit alone would otherwise score well on (it correlates with nothing fine). The correlation is
over the texels within the folds' reach (the true field deeper than 0.05 mm), the RMSE over those
where it is deeper than 0.3 mm. Then the surfaces themselves: the distance from texel points of
the conformed mesh to the true wrinkled surface, of the mesh alone and of the mesh moved along its
normal by the map, its 95th percentile over the same texels.

This module shares no code with the node it grades: the layout, the texel points and the normals
are its own (``accuracy`` and ``_normals``); the true surface is the one the rig films
(dcs_synthetic.wrinkles)."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from dcsflow import Benchmark, Figure, Store, at_least, at_most, run_graph
from dcsflow.face.camera import cameras_of
from dcsflow.face.porttypes import named

from dcs_synthetic.benchtakes import scanned_graph

from . import accuracy

TILES = (1001, 1002)
SIZE = 1024
SEED = 39                    # a take of TAKE_FRAMES that smiles while its brows are raised at frames 84 to 87
TAKE_FRAMES = 92
FRAMES = (84, 88)
REACH_MM = 0.05              # texels where the true field is deeper than this are the folds'
DEEP_MM = 0.3
SEEN_COS = 0.3               # a texel counts as seen when both cameras of a pod see it at least this square on


def graph(take_frames: int) -> str:
    return scanned_graph(take_frames, FRAMES[1] - FRAMES[0], f"identity_seed: 3, expression_seed: {SEED}",
                         wrinkles=True) + f"""\
  - id: conform
    type: conform.nicp
    truth: [landmarks]   # the true landmarks: the trackers are graded elsewhere, and would need the take from frame 0
    inputs: {{scan: scan.overlap, landmarks: performance.landmarks}}
  - id: detail
    type: texture.displacement
    params: {{size: {SIZE}, tiles: {list(TILES)}}}
    inputs: {{mesh: conform.mesh, topology: conform.topology, scan: scan.overlap}}
"""


def _normals(verts: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals [V, 3], unit."""
    n = np.zeros_like(verts)
    cross = np.cross(verts[faces[:, 1]] - verts[faces[:, 0]], verts[faces[:, 2]] - verts[faces[:, 0]])
    for k in range(3):
        np.add.at(n, faces[:, k], cross)
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)


def _scene(verts: np.ndarray, faces: np.ndarray):
    import open3d as o3d
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(np.ascontiguousarray(verts, np.float32)),
                        o3d.core.Tensor(np.ascontiguousarray(faces, np.uint32)))
    return scene


def _along(scene, points: np.ndarray, normals: np.ndarray, reach: float = 5.0) -> np.ndarray:
    """The signed distance [n] along each normal from the point to the first surface within
    ``reach`` behind to ``reach`` ahead (NaN for none)."""
    import open3d as o3d
    rays = np.concatenate([points - reach * normals, normals], axis=1).astype(np.float32)
    t = scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy().astype(np.float64)
    return np.where(t <= 2 * reach, t - reach, np.nan)


def _distance(scene, points: np.ndarray) -> np.ndarray:
    import open3d as o3d
    return scene.compute_distance(o3d.core.Tensor(points.astype(np.float32))).numpy().astype(np.float64)


def _seen_by_a_pod(lay, faces, verts, calibration) -> np.ndarray:
    """[n] texels on the mesh that both mono cameras of some pod see (what stereo can measure)."""
    cams = [c for c in cameras_of(calibration) if c.role in ("left", "right")]
    out = np.zeros(int(lay.on_mesh.sum()), bool)
    for pod in sorted({c.pod for c in cams}):
        pair = [c for c in cams if c.pod == pod]
        both = np.ones_like(out)
        for cam in pair:
            both &= accuracy.seen(lay, faces, verts, [cam], SEEN_COS)
        out |= both
    return out


def grade(store: Store, frames: range) -> dict[str, float]:
    """The figures over the frames, pooled: correlation and RMSE of the fine band, p95 distances
    of the mesh alone and with its map, the mask's coverage of the graded texels."""
    from dcs_synthetic import wrinkles
    from dcsflow.face import ict
    topo = store.read_static("performance", "topology")
    faces, uv, faces_uv = (np.asarray(topo[k]) for k in ("faces", "uv", "faces_uv"))
    lay = accuracy.layout(faces_uv, uv, SIZE, TILES)
    rest = accuracy.at_texels(lay, faces, ict.load().neutral.astype(np.float64))
    profiles = wrinkles.profiles(rest)
    calibration = store.read_static("rig", "calibration")
    fine, true_fine, map_fine, alone, with_map, coverage = [], [], [], [], [], []
    for f in frames:
        one = range(f, f + 1)
        true = store.read_frames("performance", "mesh", one).astype(np.float64)
        depths = store.read_frames("performance", "wrinkles", one)
        conformed = store.read_frames("conform", "mesh", one)[0].astype(np.float64)
        wrinkled, fine_topology, _ = wrinkles.film(topo, true.astype(np.float32), depths, np.zeros((true.shape[1], 3)))
        wrinkled_scene = _scene(wrinkled[0], fine_topology["faces"])
        smooth_scene = _scene(true[0], faces)
        field = np.asarray(profiles @ depths[0].astype(np.float64))
        graded = _seen_by_a_pod(lay, faces, true[0], calibration) & (field < -REACH_MM)
        points = accuracy.at_texels(lay, faces, conformed)[graded]
        normals = accuracy.at_texels(lay, faces, _normals(conformed, faces))[graded]
        normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
        t_w, t_s = _along(wrinkled_scene, points, normals), _along(smooth_scene, points, normals)
        baked = store.read_frames("detail", "displacement", one)[0][lay.on_mesh][graded].astype(np.float64)
        mask = store.read_frames("detail", "mask", one)[0][lay.on_mesh][graded]
        ok = np.isfinite(t_w) & np.isfinite(t_s)
        fine.append(field[graded][ok])
        true_fine.append((t_w - t_s)[ok])
        map_fine.append((baked - t_s)[ok])
        alone.append(_distance(wrinkled_scene, points[ok]))
        with_map.append(_distance(wrinkled_scene, points[ok] + baked[ok, None] * normals[ok]))
        coverage.append(float((mask > 0).mean()) if len(mask) else 0.0)
    field, truth, measured = (np.concatenate(v) for v in (fine, true_fine, map_fine))
    deep = field < -DEEP_MM
    return {"texels": len(truth), "deep": int(deep.sum()),
            "correlation": float(np.corrcoef(measured, truth)[0, 1]),
            "rmse": float(np.sqrt(np.mean((measured[deep] - truth[deep]) ** 2))),
            "p95_alone": float(np.percentile(np.concatenate(alone), 95)),
            "p95_map": float(np.percentile(np.concatenate(with_map), 95)),
            "coverage": float(np.mean(coverage))}


def bake_seconds(store: Store, frame: int, repeats: int = 3) -> float:
    """texture.displacement's seconds for one frame at SIZE x SIZE (the atlas laid out once before:
    what every frame after a worker's first costs), the quickest of ``repeats``."""
    from dcsflow.face.surface import Surface
    from .displacement import maps, measure
    from .node import atlas_for
    topo = store.read_static("conform", "topology")
    mesh = store.read_frames("conform", "mesh", range(frame, frame + 1))[0]
    scan = store.read_ragged("scan", "overlap", range(frame, frame + 1), named("scan").fields)[0]
    params = {"size": SIZE, "tiles": list(TILES), "gutter": 2}
    atlas = atlas_for(topo, len(mesh), params)
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        surface = Surface(scan["vertices"], scan["faces"])
        maps(atlas, measure(mesh, np.asarray(topo["faces"]), atlas.points, surface, 3.0, 0.3))
        best = min(best, time.perf_counter() - t0)
    return best


def take(tmp: Path) -> Store:
    """The wrinkled take's store in the folder ``tmp`` (its frames FRAMES run; run again: nothing reruns)."""
    g = tmp / "wrinkled.yaml"
    g.write_text(graph(TAKE_FRAMES))
    run_graph(g, tmp / "wrinkled.dcs", frames=FRAMES)
    return Store.open(str(tmp / "wrinkled.dcs"), "r")


def figures_in(tmp: Path) -> list[Figure]:
    store = take(tmp)
    r = grade(store, range(*FRAMES))
    seconds = bake_seconds(store, FRAMES[0])
    n = FRAMES[1] - FRAMES[0]
    return [
        at_least(f"the map's fine band (map - the true smooth surface's distance) against the true wrinkle along the "
                 f"conformed mesh's normals: correlation over {r['texels']} texels of {n} frames within the folds "
                 f"(true field deeper than {REACH_MM} mm) both cameras of a pod see", r["correlation"], 0.8, ""),
        at_most(f"the same: RMSE over the {r['deep']} texels where the true wrinkle is deeper than {DEEP_MM} mm",
                r["rmse"], 0.3, "mm"),
        at_most(f"p95 distance to the true wrinkled surface over those texels: the conformed mesh with its map / alone "
                f"({r['p95_map']:.3f} / {r['p95_alone']:.3f} mm)", r["p95_map"] / r["p95_alone"], 0.75, "x"),
        Figure("the mask's coverage of the graded texels (hits that counted)", round(100 * r["coverage"], 1), "%", "",
               True),
        at_most(f"bake seconds a frame at {SIZE} x {SIZE}, {len(TILES)} tiles (the atlas laid out once; the quickest "
                f"of 3)", seconds, 0.3, "s"),
    ]


def displacement(quick: bool) -> list[Figure]:
    with tempfile.TemporaryDirectory() as d:
        return figures_in(Path(d))


BENCHMARKS = [Benchmark("texture.displacement", "texture.displacement's maps against the synthetic subject's true "
                        "wrinkles (forehead lines, crow's feet, nasolabial folds) over the texels the pods see, "
                        "through the rig, stereo, the fused scan and the conformer; and the bake's speed",
                        displacement,
                        covers=("dcs_conform", "dcs_synthetic", "dcs_stereo", "dcs_mesh", "dcsflow.face"))]
