"""Benchmarks of the texture baker on the synthetic rig, against the subject's true
albedo in the same UV layout: a take of a subject outside the fitters' basis through the capture
pipeline to the conformed head, baked from the colour cameras; the same frames baked onto the
true mesh (the best case); Open3D's ``project_images_to_albedo`` on the same mesh and images as its
docs run it; and a still take filmed twice with different sensor noise, for flicker."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from dcsflow import Benchmark, Figure, Store, at_least, at_most, run_graph, run_measured
from dcsflow.face.camera import cameras_of

from . import accuracy, displacement_bench

TILES = (1001, 1002)
FACE_TILE = 0            # tile 1001 holds the ICT head's face, ears and front of the neck
MIN_COS = 0.2            # a texel counts as seen when a camera sees it at least this square on
STILL = "speech: false, max_rotation_deg: 0.0, max_translation_mm: 0.0"


def _graph(frames: int, subject: str, still: bool) -> str:
    from dcs_synthetic.benchtakes import take_graph
    bake = "{tiles: [1001, 1002], camera_colour_space: linear}"
    out = take_graph(frames, frame_chunk=frames, subject=subject) + f"""\
  - id: conform
    type: conform.nicp
    inputs: {{scan: scan.overlap, landmarks: edited.landmarks, start: edited.head}}
  - id: texture
    type: texture.bake
    params: {bake}
    inputs: {{mesh: conform.mesh, topology: conform.topology, colour: rig.colour, calibration: rig.calibration}}
"""
    if still:  # the same frames filmed again with other sensor noise, baked onto the same meshes
        return out + f"""\
  - id: rig_again
    type: synthetic.rig
    params: {{noise_seed: 1}}
    inputs: {{mesh: performance.mesh, topology: performance.topology, albedo: performance.albedo}}
  - id: texture_again
    type: texture.bake
    params: {bake}
    inputs: {{mesh: conform.mesh, topology: conform.topology, colour: rig_again.colour, calibration: rig.calibration}}
"""
    return out + f"""\
  - id: texture_true
    type: texture.bake
    params: {bake}
    truth: [mesh]
    inputs: {{mesh: performance.mesh, topology: performance.topology, colour: rig.colour, calibration: rig.calibration}}
"""


def _run(frames: int, subject: str, still: bool, tmp: Path) -> Store:
    graph = tmp / ("still.yaml" if still else "take.yaml")
    graph.write_text(_graph(frames, subject, still))
    store = tmp / (graph.stem + ".dcs")
    run_graph(graph, store)
    return Store.open(str(store), "r")


class _Truth:
    """The take's truth in the atlas: the layout, the albedo at each texel, and what is seen."""

    def __init__(self, store: Store, size: int):
        topo = store.read_static("performance", "topology")
        self.faces, self.uv, self.faces_uv = topo["faces"], topo["uv"], topo["faces_uv"]
        self.layout = accuracy.layout(self.faces_uv, self.uv, size, TILES)
        self.on = self.layout.on_mesh
        # the rig's colour cameras see the albedo as linear light; the texture is sRGB
        self.albedo = accuracy.srgb_codes(accuracy.at_texels(self.layout, self.faces,
                                                             store.read_static("performance", "albedo")))
        self.cams = cameras_of(store.read_static("rig", "calibration"), "colour")
        self.store = store

    def seen(self, frame: int) -> np.ndarray:
        verts = self.store.read_frames("performance", "mesh", range(frame, frame + 1))[0].astype(np.float64)
        return accuracy.seen(self.layout, self.faces, verts, self.cams, MIN_COS)

    def texels(self, image: np.ndarray) -> np.ndarray:
        """An image [T, S, S, ...] at the texels on the mesh [n, ...]."""
        return image[self.on]


def _peer(store: Store, truth: _Truth, frame: int, size: int) -> tuple[np.ndarray, float]:
    """Open3D's ``project_images_to_albedo`` on the face tile's triangles of the true mesh, from the
    colour images undistorted to its pinhole model: the albedo [S, S, 3] in the atlas's
    orientation, and its seconds."""
    import open3d as o3d
    verts = store.read_frames("performance", "mesh", range(frame, frame + 1))[0]
    images = store.read_frames("rig", "colour", range(frame, frame + 1))[0]
    tile = np.flatnonzero(truth.uv[truth.faces_uv][..., 0].mean(1) < 1.0)
    mesh = o3d.t.geometry.TriangleMesh()
    mesh.vertex.positions = o3d.core.Tensor(verts.astype(np.float32))
    mesh.triangle.indices = o3d.core.Tensor(truth.faces[tile].astype(np.int64))
    mesh.triangle.texture_uvs = o3d.core.Tensor(truth.uv[truth.faces_uv[tile]].astype(np.float32))
    ims, ks, ts = [], [], []
    for cam, image in zip(truth.cams, images):
        ims.append(o3d.t.geometry.Image(np.ascontiguousarray(cv2.undistort(image, cam.K, cam.dist))))
        ks.append(o3d.core.Tensor(cam.K.astype(np.float64)))
        ext = np.eye(4)
        ext[:3, :3], ext[:3, 3] = cam.R, cam.t
        ts.append(o3d.core.Tensor(ext))
    t0 = time.perf_counter()
    albedo = mesh.project_images_to_albedo(ims, ks, ts, size, False)
    seconds = time.perf_counter() - t0
    return np.asarray(albedo.as_tensor().numpy())[:, :, :3], seconds   # rows from v = 1 down, as the atlas


def _seams(truth: _Truth, store: Store, node: str, frame: int, seen: np.ndarray) -> np.ndarray:
    """[2, 2]: the texture's colour jump across view boundaries over its jump beside them, and
    across UV-island borders over across the other edges (a seam makes it more than 1); and the
    true albedo's at the same texels (how much of it is the skin's own)."""
    verts = store.read_frames("performance", "mesh", range(frame, frame + 1))[0].astype(np.float64)
    shape = truth.on.shape

    def image(values: np.ndarray, width: int = 3) -> np.ndarray:
        out = np.zeros((*shape, width))
        out[truth.on] = values
        return out
    points = image(accuracy.at_texels(truth.layout, truth.faces, verts))
    mask = np.zeros(shape, bool)
    mask[truth.on] = seen
    tex = image(truth.texels(store.read_frames(node, "texture", range(frame, frame + 1))[0]).astype(np.float64))
    true = image(truth.albedo)
    source = store.read_frames(node, "source", range(frame, frame + 1))[0]
    out = np.zeros((2, 2))
    for k, im in enumerate((tex, true)):
        across, rest = accuracy.view_seams(im, source, mask, points)
        out[0, k] = across / rest
        across, rest = accuracy.island_seams(im, truth.faces, truth.faces_uv, truth.uv, mask, TILES)
        out[1, k] = across / rest
    return out


#: what a bake may add to the skin's own colour jump at a seam: the texture's jump ratio at most this
#: many times the true albedo's at the same texels (the albedo has edges of its own there too)
SEAM_ADDED = 1.05


def seam_added(name: str, texture: float, albedo: float) -> Figure:
    """The seam figure: the texture's jump ratio across a seam (jump across / beside) against the
    true albedo's at the same texels, gated on what the bake adds over the skin's own."""
    added = texture / albedo if albedo > 0 else float("inf")  # no jump of the skin's own: any jump is the bake's
    return at_most(f"{name}: the texture's / the true albedo's at the same texels ({texture:.3f} / {albedo:.3f})",
                   added, SEAM_ADDED, "x")


def _bake_figures(store: Store, truth: _Truth, frames: list[int]) -> list[Figure]:
    psnr, psnr_true, coverage, seams, peer_psnr, own_face_psnr, peer_seconds = ([] for _ in range(7))
    face = np.zeros(truth.on.shape, bool)
    face[FACE_TILE] = True
    face_on = face[truth.on]
    for f in frames:
        seen = truth.seen(f)
        tex = truth.texels(store.read_frames("texture", "texture", range(f, f + 1))[0]).astype(np.float64)
        best = truth.texels(store.read_frames("texture_true", "texture", range(f, f + 1))[0]).astype(np.float64)
        source = store.read_frames("texture", "source", range(f, f + 1))[0]
        psnr.append(accuracy.psnr(tex[seen], truth.albedo[seen]))
        psnr_true.append(accuracy.psnr(best[seen], truth.albedo[seen]))
        coverage.append(float((truth.texels(source)[seen & face_on] > 0).mean()))
        seams.append(_seams(truth, store, "texture_true", f, seen))
        peer, seconds = _peer(store, truth, f, truth.layout.triangle.shape[1])
        peer_texels = accuracy.srgb_codes(peer[truth.layout.on_mesh[FACE_TILE]])
        in_face = seen[face_on]
        peer_psnr.append(accuracy.psnr(peer_texels[in_face], truth.albedo[face_on][in_face]))
        own_face_psnr.append(accuracy.psnr(best[face_on][in_face], truth.albedo[face_on][in_face]))
        peer_seconds.append(seconds)
    seam = np.mean(seams, axis=0)
    return [
        at_least("the baker on the true mesh: PSNR against the true albedo (sRGB codes) over the texels a colour "
                 "camera sees, after one gain per channel", float(np.mean(psnr_true)), 30.0, "dB"),
        seam_added("the baker on the true mesh: colour jump across view boundaries / beside them", *seam[0]),
        seam_added("the baker on the true mesh: colour jump across UV-island borders / across the other edges",
                   *seam[1]),
        Figure("the face tile on the true mesh: texture.bake / Open3D project_images_to_albedo (its docs' call on "
               "undistorted images, sRGB-encoded here)", f"{np.mean(own_face_psnr):.2f} / {np.mean(peer_psnr):.2f}",
               "dB", "", True),
        Figure("the pipeline: PSNR of the conformed head's texture (the out-of-basis subject; the conformer's "
               "misregistration included)", round(float(np.mean(psnr)), 2), "dB", "", True),
        at_least("the pipeline: seen texels of the face tile filled from a camera (not from neighbours)",
                 100 * float(np.mean(coverage)), 95.0, "%"),
    ]


def _flicker(store: Store, truth: _Truth, frames: int) -> list[Figure]:
    """On skin whose true point moves less than 0.05 mm from frame to frame (the forehead of a still
    take): the RMS texel difference from one frame to the next, against the RMS difference between
    the same frame filmed twice with other sensor noise."""
    verts = store.read_frames("performance", "mesh", range(frames)).astype(np.float64)
    points = [accuracy.at_texels(truth.layout, truth.faces, v) for v in verts]

    def baked(node: str, frame: int) -> np.ndarray:
        return truth.texels(store.read_frames(node, "texture", range(frame, frame + 1))[0]).astype(np.float64)

    seen = truth.seen(0)
    upper = points[0][:, 1] > np.percentile(points[0][seen, 1], 80)        # the top fifth of the seen face
    steps, noise = [], []
    for f in range(frames - 1):
        still = seen & upper & (np.linalg.norm(points[f + 1] - points[f], axis=1) < 0.05)
        if still.sum() < 1000:
            continue
        now = baked("texture", f)
        steps.append(np.sqrt(((baked("texture", f + 1)[still] - now[still]) ** 2).mean()))
        noise.append(np.sqrt(((baked("texture_again", f)[still] - now[still]) ** 2).mean()))
    if not steps:
        return [Figure("flicker: no still skin in the take", "none", "", "a still forehead", False)]
    ratio = float(np.mean(steps) / np.mean(noise))
    return [at_most(f"flicker on still skin: RMS frame-to-frame difference ({np.mean(steps):.2f} DN) / the sensor "
                    f"noise's ({np.mean(noise):.2f} DN)", ratio, 2.0, "x")]


def _speed_and_memory(tmp: Path, quick: bool) -> list[Figure]:
    """texture.bake alone on the true mesh for one and three chunks of frames (the default 25
    frames, as graphs/capture.yaml runs; 4 when quick), each in a fresh process, twice: its
    seconds a frame beyond the first chunk (what a long take costs a frame, the atlas's rasterization
    once per process left out), from each size's quicker run (this machine's speed wanders by a
    quarter from one minute to the next), and the ratio of the peak memories (each size's smaller:
    the peak of one size differs by several per cent from run to run, and memory that grew with
    the take would show in both of its runs)."""
    chunk = 4 if quick else 25
    sizes = (chunk, 3 * chunk)
    for frames in sizes:
        (tmp / f"bake{frames}.yaml").write_text(f"""\
dcsflow: 1
frame_chunk: {chunk}
nodes:
  - {{id: performance, type: synthetic.performance, params: {{frames: {frames}}}}}
  - {{id: rig, type: synthetic.rig, inputs: {{mesh: performance.mesh, topology: performance.topology, albedo: performance.albedo}}}}
  - {{id: texture, type: texture.bake, params: {{tiles: [1001, 1002], camera_colour_space: linear}}, truth: [mesh],
     inputs: {{mesh: performance.mesh, topology: performance.topology, colour: rig.colour, calibration: rig.calibration}}}}
""")
    seconds, peaks = {n: [] for n in sizes}, {n: [] for n in sizes}
    for attempt in range(2):
        for frames in sizes:
            run = run_measured(tmp / f"bake{frames}.yaml", tmp / f"bake{frames}-{attempt}.dcs")
            seconds[frames].append(run.summary.nodes["texture"].seconds)
            peaks[frames].append(run.peak_mb)
    a, b = sizes
    per_frame = (min(seconds[b]) - min(seconds[a])) / (b - a)
    return [at_most(f"texture.bake seconds a frame (1024 x 1024, 2 UDIM tiles, 4 pods; {a} to {b} frames in chunks of {chunk}, "
                    f"{min(seconds[a]):.1f} and {min(seconds[b]):.1f} s, the quicker of two runs each)", per_frame, 0.5, "s"),
            at_most(f"texture.bake peak memory, {b} frames / {a} frames ({min(peaks[b]):.0f} / {min(peaks[a]):.0f} MB, the "
                    f"smaller of two runs each; the larger {max(peaks[b]):.0f} / {max(peaks[a]):.0f} MB)",
                    min(peaks[b]) / min(peaks[a]), 1.1, "x")]


def figures_in(tmp: Path, quick: bool) -> list[Figure]:
    """The benchmark's figures, its takes made in the folder ``tmp``."""
    from dcs_synthetic.subject import out_of_basis
    frames = 4 if quick else 10
    store = _run(frames, out_of_basis(), False, tmp)
    figures = _bake_figures(store, _Truth(store, 1024), [0, frames - 1] if quick else [0, frames // 2, frames - 1])
    still = _run(frames, out_of_basis() + ", " + STILL, True, tmp)
    figures += _flicker(still, _Truth(still, 1024), frames)
    return figures + _speed_and_memory(tmp, quick)


def texture(quick: bool) -> list[Figure]:
    with tempfile.TemporaryDirectory() as d:
        return figures_in(Path(d), quick)


BENCHMARKS = [Benchmark("texture", "texture.bake against the true albedo on the synthetic rig (a subject outside the "
                        "fitters' basis, the conformed head): PSNR, coverage, seams, flicker, speed and memory, beside "
                        "Open3D's project_images_to_albedo", texture,
              covers=("dcs_conform", "dcs_synthetic", "dcs_stereo", "dcs_mesh", "dcs_landmarks", "dcsflow.face"))]
BENCHMARKS += displacement_bench.BENCHMARKS
