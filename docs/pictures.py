"""Redraws the pictures in docs/img, each from commands in the repo, and writes docs/pictures.md:
for each picture, the command behind it and the date, machine and commit it was drawn at.

    python docs/pictures.py [NAME ...] [--work DIR] [--img DIR]

NAME: the pictures to redraw, by file name with or without its suffix (default: all of them).
--work: where the takes it runs are kept (default: dcsflow-pictures in the system's temporary
folder), so a second run reuses them: `dcsflow run` then computes nothing again.
--img: where the pictures go (default docs/img beside this file).

The takes: the README's demo graph with its stereo kept (graphs/demo.yaml reads it only to make
the scans, and drops it) and graphs/displaced.yaml on its store, docs/examples/james.yaml,
docs/examples/board_take.yaml, and a FAP file of data/fap-files. The pictures that compare with
the truth read the synthetic performance's true arrays from the store: drawing a picture is a
measurement, not a node. Nothing here is run by dcsflow itself.
"""

from __future__ import annotations

import argparse
import datetime
import functools
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
FAP_FILES = ROOT / "data" / "fap-files"
DOCS = ROOT / "docs"
FRAME = 20             # the demo frame the scan, mark-up and landmark pictures show
CAMERA_VIEW = 1        # the pod whose colour camera they are seen through
FONT = cv2.FONT_HERSHEY_SIMPLEX
POD_TINTS = ((90, 160, 230), (130, 190, 120), (200, 140, 210), (120, 160, 220), (160, 200, 200),
             (210, 180, 120), (150, 150, 230), (200, 200, 140))  # BGR, one per pod


class Work:
    """The takes the pictures are drawn from, run on first use and kept under ``folder``."""

    def __init__(self, folder: Path):
        self.folder = folder
        folder.mkdir(parents=True, exist_ok=True)

    def _stereo_kept(self, name: str) -> Path:
        """graphs/NAME.yaml with its stereo kept, as an overlay in the work folder: a run of it on the
        demo's store leaves there the stereo that the stereo pictures read."""
        graph = self.folder / f"{name}.yaml"
        graph.write_text(f"# graphs/{name}.yaml with its stereo kept, for docs/pictures.py\ndcsflow: 1\n"
                         f"extends: {ROOT / 'graphs' / f'{name}.yaml'}\noverride:\n  stereo: {{keep: true}}\n")
        return graph

    @functools.cached_property
    def demo(self) -> tuple[Path, Path]:
        """The demo take: its store and its output folder."""
        store, out = self.folder / "demo.dcs", self.folder / "demo-out"
        dcsflow("run", self._stereo_kept("demo"), "--store", store, "--out", out)
        return store, out

    @functools.cached_property
    def displaced(self) -> Path:
        """The demo's output folder after graphs/displaced.yaml ran on its store: the displacement
        maps, and the USD and FBX displaced by them (only those nodes run)."""
        store, out = self.demo
        dcsflow("run", self._stereo_kept("displaced"), "--store", store, "--out", out)
        return out

    @functools.cached_property
    def james(self) -> Path:
        store = self.folder / "james.dcs"
        dcsflow("run", DOCS / "examples" / "james.yaml", "--store", store, "--out", self.folder / "james-out")
        return store

    @functools.cached_property
    def board(self) -> Path:
        """The calibration picture of the board take, as `dcsflow calibrate` draws it."""
        out = self.folder / "board-out"
        dcsflow("run", DOCS / "examples" / "board_take.yaml", "--store", self.folder / "board.dcs", "--out", out)
        dcsflow("calibrate", out / "take", "-o", self.folder / "cal" / "calibration.json")
        return self.folder / "cal" / "calibration.coverage.png"


def dcsflow(*args) -> None:
    """One dcsflow command, as a user runs it; its output shows as it goes."""
    command = [sys.executable, "-m", "dcsflow", *map(str, args)]
    print("$ dcsflow", " ".join(map(str, args)), flush=True)
    subprocess.run(command, check=True, cwd=ROOT)


def _store(location: Path):
    from dcsflow import Store
    return Store.open(str(location), mode="r")


def _colour_camera(store, pod: int):
    from dcsflow.face.camera import cameras_of
    return next(c for c in cameras_of(store.read_static("rig", "calibration"), "colour") if c.pod == pod)


def _to_srgb(linear: np.ndarray) -> np.ndarray:
    """The synthetic rig's colour cameras record linear light: encoded for a screen (sRGB, 8 bits)."""
    x = np.clip(linear.astype(np.float64) / 255.0, 0.0, 1.0)
    return np.round(255 * np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055)).astype(np.uint8)


def _caption(img: np.ndarray, text: str) -> np.ndarray:
    """``text`` in white on a darkened band along the picture's top."""
    img = np.array(img, np.uint8)
    img[:28] = img[:28] // 3
    cv2.putText(img, text, (8, 19), FONT, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
    return img


def _half(img: np.ndarray) -> np.ndarray:
    return cv2.resize(img, (img.shape[1] // 2, img.shape[0] // 2), interpolation=cv2.INTER_AREA)


def _near_bright(depth: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Depth (mm, 0 unknown) as grey: near bright, far dark, unknown black."""
    grey = np.clip((hi - depth) / max(hi - lo, 1e-6), 0.0, 1.0) * 215 + 40
    return np.where(depth > 0, grey, 0).astype(np.uint8)


def _depth_range(*maps: np.ndarray) -> tuple[float, float]:
    known = np.concatenate([m[m > 0] for m in maps])
    return float(np.percentile(known, 1)), float(np.percentile(known, 99))


def _camera_rays(cam) -> tuple[np.ndarray, np.ndarray]:
    rays = cam.rays(cam.pixel_grid())
    return np.broadcast_to(cam.centre, rays.shape), rays


def _seen(cam, vertices: np.ndarray, faces: np.ndarray, colours: np.ndarray) -> np.ndarray:
    """A mesh as a camera of the rig sees it (perspective, its lens undone), on black."""
    from dcs_conform.plot import shade
    origins, rays = _camera_rays(cam)
    hit, colour = shade(vertices, faces, colours, origins, rays)
    img = np.zeros((cam.height * cam.width, 3), np.uint8)
    img[hit] = colour
    return img.reshape(cam.height, cam.width, 3)


def _scan(store, port: str, frame: int) -> dict:
    """Frame ``frame`` of the demo's scan node's output ``port`` ("scan" or "overlap")."""
    from dcsflow.face.porttypes import named
    return store.read_ragged("scan", port, range(frame, frame + 1), named("scan").fields)[0]


# --- the pictures: each takes the Work and writes its file ----------------------------------------------------------

def rig_mono_pair(work: Work, path: Path) -> str:
    store = _store(work.demo[0])
    mono = store.root["nodes/rig/mono"][0]
    pair = [_caption(cv2.cvtColor(_half(mono[k]), cv2.COLOR_GRAY2BGR), f"pod 0, {side} mono camera, frame 0")
            for k, side in enumerate(("left", "right"))]
    cv2.imwrite(str(path), np.concatenate(pair, axis=1))
    return "dcsflow run graphs/demo.yaml; nodes/rig/mono, frame 0, cameras 0 and 1, half size"


def rig_mono_detail(work: Work, path: Path) -> str:
    store = _store(work.demo[0])
    mono = store.root["nodes/rig/mono"][0, 0]
    h, w = mono.shape
    crop = mono[h // 2 - 90:h // 2 + 90, w // 2 - 120:w // 2 + 120]
    big = cv2.resize(crop, (crop.shape[1] * 2, crop.shape[0] * 2), interpolation=cv2.INTER_NEAREST)
    cv2.imwrite(str(path), _caption(cv2.cvtColor(big, cv2.COLOR_GRAY2BGR), "pod 0 left, the image's centre, doubled"))
    return "dcsflow run graphs/demo.yaml; nodes/rig/mono, frame 0, camera 0, its centre 240 x 180 pixels doubled"


def rig_colour(work: Work, path: Path) -> str:
    store = _store(work.demo[0])
    colour = store.root["nodes/rig/colour"][0]
    views = [_caption(cv2.cvtColor(_to_srgb(_half(c)), cv2.COLOR_RGB2BGR), f"pod {k}, colour")
             for k, c in enumerate(colour)]
    cv2.imwrite(str(path), np.concatenate(views, axis=1))
    return "dcsflow run graphs/demo.yaml; nodes/rig/colour, frame 0, every pod, half size, linear light to sRGB"


def rig_depth(work: Work, path: Path) -> str:
    store = _store(work.demo[0])
    depth = store.root["nodes/rig/depth"][0, 0]
    cv2.imwrite(str(path), _caption(cv2.cvtColor(_half(_near_bright(depth, *_depth_range(depth))),
                                                 cv2.COLOR_GRAY2BGR), "pod 0 left, true depth, frame 0"))
    return "dcsflow run graphs/demo.yaml; nodes/rig/depth (the truth), frame 0, camera 0"


def stereo_depth(work: Work, path: Path) -> str:
    store = _store(work.demo[0])
    got, truth = store.root["nodes/stereo/depth"][FRAME, 0], store.root["nodes/rig/depth"][FRAME, 0]
    lo, hi = _depth_range(got, truth)
    panels = [_caption(cv2.cvtColor(_half(_near_bright(d, lo, hi)), cv2.COLOR_GRAY2BGR), text)
              for d, text in ((got, f"stereo.sgbm, pod 0, frame {FRAME}"), (truth, "the true depth"))]
    cv2.imwrite(str(path), np.concatenate(panels, axis=1))
    return f"dcsflow run graphs/demo.yaml (stereo kept); nodes/stereo/depth against nodes/rig/depth, frame {FRAME}, pod 0"


def _curve_panel(img: np.ndarray, y0: int, x_range, y_range, curves, text: str) -> None:
    """A panel of ``img`` from row ``y0``: each of ``curves`` (rows of x, y; BGR colour; dots or not)
    over the chart's axes, ``text`` in its corner."""
    from dcs_filter.plot import axes, label
    px = axes(img, y0, x_range, y_range, x_text=lambda x: f"{x:g}", y_text=lambda y: f"{y:g}")
    for rows, colour, dots in curves:
        pts = np.array([px(x, y) for x, y in rows if x_range[0] <= x <= x_range[1]])
        cv2.polylines(img, [np.round(pts * 16).astype(np.int32)], False, colour, 2, cv2.LINE_AA, shift=4)
        for x, y in pts if dots else ():
            cv2.circle(img, (int(x), int(y)), 4, colour, -1, cv2.LINE_AA)
    label(img, y0, text)


def stereo_density(work: Work, path: Path) -> str:
    """Middlebury's motorcycle pair: what share of the reported pixels is wrong against how many
    are reported, stereo.sgbm (filled, cut at its confidence) and plain SGBM (its uniqueness ratio)."""
    from dcs_filter.plot import PANEL
    from dcs_stereo.bench import UNIQUENESS, density_curves
    ours_colour, plain_colour = (180, 110, 30), (40, 130, 230)
    img = np.full((2 * PANEL + 110, 1000, 3), 255, np.uint8)
    cv2.putText(img, "Middlebury motorcycle, disparities 0-96: % of the pixels reported that are wrong, against the % "
                "reported", (90, 30), FONT, 0.55, (40, 40, 40), 1, cv2.LINE_AA)
    for k, px in enumerate((1.0, 2.0)):
        ours, plain = density_curves(96, px)
        top = float(np.ceil(max(ours[:, 1].max(), plain[:, 1].max()) / 2) * 2)
        _curve_panel(img, 50 + k * PANEL, (40.0, 100.0), (0.0, top), ((ours, ours_colour, False),
                                                                     (plain, plain_colour, True)), f"bad-{px:.1f}")
    y = 2 * PANEL + 75
    cv2.putText(img, "stereo.sgbm, fill on, cut at its confidence", (90, y), FONT, 0.5, ours_colour, 1, cv2.LINE_AA)
    cv2.putText(img, f"plain cv2.StereoSGBM, uniqueness {', '.join(map(str, UNIQUENESS))} %", (470, y), FONT, 0.5,
                plain_colour, 1, cv2.LINE_AA)
    cv2.putText(img, "% of the pixels with a true disparity that have one", (350, y + 25), FONT, 0.5, (40, 40, 40), 1,
                cv2.LINE_AA)
    cv2.imwrite(str(path), img)
    return ("dcs_stereo.bench.density_curves(96, 1.0) and (96, 2.0): scikit-image's Middlebury motorcycle pair, "
            "stereo.sgbm and plain cv2.StereoSGBM")


def stereo_cloud(work: Work, path: Path) -> str:
    """The frame's fused points, tinted by pod, splatted into a colour camera (nearest point wins)."""
    from dcsflow.face.porttypes import named
    store = _store(work.demo[0])
    cloud = store.read_ragged("stereo", "points", range(FRAME, FRAME + 1), named("pointcloud").fields)[0]
    cam = _colour_camera(store, CAMERA_VIEW)
    xyz = cloud["xyz"].astype(np.float64)
    px = np.round(cam.project(xyz)).astype(np.int64)
    depth = cam.depth_of(xyz)
    inside = (px[:, 0] >= 0) & (px[:, 0] < cam.width) & (px[:, 1] >= 0) & (px[:, 1] < cam.height) & (depth > 0)
    order = np.argsort(-depth[inside])  # far first: the nearest is written last
    idx = np.flatnonzero(inside)[order]
    normal = cloud["normal"].astype(np.float64)[idx]
    view = cam.centre - xyz[idx]
    light = np.abs(np.sum(normal * view, axis=1)) / np.linalg.norm(view, axis=1)
    tint = np.asarray(POD_TINTS, np.float64)[cloud["pod"][idx] % len(POD_TINTS)]
    img = np.zeros((cam.height, cam.width, 3), np.uint8)
    img[px[idx, 1], px[idx, 0]] = np.clip(tint * (0.35 + 0.65 * light[:, None]), 0, 255).astype(np.uint8)
    cv2.imwrite(str(path), _caption(img, f"stereo points of frame {FRAME}, by pod, seen from pod {CAMERA_VIEW}'s colour "
                                         "camera"))
    return f"dcsflow run graphs/demo.yaml (stereo kept); nodes/stereo/points, frame {FRAME}"


def scan_tsdf(work: Work, path: Path) -> str:
    from dcsflow.face.porttypes import named
    store = _store(work.demo[0])
    scan = _scan(store, "scan", FRAME)
    rgb = store.read_ragged("coloured", "colours", range(FRAME, FRAME + 1), named("scan.colours").fields)[0]["rgb"]
    cam = _colour_camera(store, CAMERA_VIEW)
    bgr = rgb[:, ::-1].astype(np.float64)
    img = _seen(cam, scan["vertices"], scan["faces"], bgr)
    cv2.imwrite(str(path), _caption(img, f"mesh.tsdf scan of frame {FRAME}, coloured by texture.scan"))
    return (f"dcsflow run graphs/demo.yaml; nodes/scan/scan in the colours of nodes/coloured/colours, frame {FRAME}, "
            f"ray cast from pod {CAMERA_VIEW}'s colour camera")


def landmarks_on_scan(work: Work, path: Path) -> str:
    """The tracked landmarks over the scan they were tracked on: crosses (blue confident, red
    flagged), and green circles where the truth is."""
    from dcsflow.face import landmarks
    store = _store(work.demo[0])
    scan = _scan(store, "overlap", FRAME)
    cam = _colour_camera(store, CAMERA_VIEW)
    img = _seen(cam, scan["vertices"], scan["faces"], np.full((len(scan["vertices"]), 3), 210.0))
    got = store.root["nodes/landmarks/landmarks"][FRAME].astype(np.float64)
    confidence = store.root["nodes/landmarks/confidence"][FRAME]
    truth = store.root["nodes/performance/landmarks"][FRAME].astype(np.float64)
    for p in np.round(cam.project(truth)).astype(int):
        cv2.circle(img, (int(p[0]), int(p[1])), 5, (60, 200, 60), 1, cv2.LINE_AA)
    for p, c in zip(np.round(cam.project(got)).astype(int), confidence):
        colour = (230, 120, 30) if c >= landmarks.LOW_CONFIDENCE else (40, 40, 230)
        cv2.drawMarker(img, (int(p[0]), int(p[1])), colour, cv2.MARKER_CROSS, 8, 1, cv2.LINE_AA)
    cv2.imwrite(str(path), _caption(img, f"frame {FRAME}: tracked (blue; red if flagged) and true (green) landmarks"))
    return f"dcsflow run graphs/demo.yaml; nodes/landmarks against nodes/performance/landmarks (the truth), frame {FRAME}"


def landmark_error(work: Work, path: Path) -> str:
    """Per frame, the RMSE and 95th percentile of the tracked landmarks against the truth."""
    from dcs_filter.plot import MARGIN_L, PANEL, panel
    store = _store(work.demo[0])
    got = store.root["nodes/landmarks/landmarks"][...].astype(np.float64)
    truth = store.root["nodes/performance/landmarks"][...].astype(np.float64)
    err = np.linalg.norm(got - truth, axis=-1)
    rmse, p95 = np.sqrt(np.mean(err ** 2, axis=1)), np.percentile(err, 95, axis=1)
    t = np.arange(len(err), dtype=np.float64)
    img = np.full((PANEL + 70, 1000, 3), 255, np.uint8)
    cv2.putText(img, "the demo's tracked landmarks against the truth, mm per frame: RMSE (thick), 95th percentile "
                "(thin)", (MARGIN_L, 30), FONT, 0.55, (40, 40, 40), 1, cv2.LINE_AA)
    panel(img, 50, t, ((rmse, (180, 110, 30), 2), (p95, (180, 110, 30), 1)), "landmarks.retrack", 0.0,
          float(max(2.0, np.ceil(p95.max()))))
    cv2.putText(img, "frame (25 fps)", (img.shape[1] // 2 - 50, img.shape[0] - 8), FONT, 0.5, (40, 40, 40), 1,
                cv2.LINE_AA)
    cv2.imwrite(str(path), img)
    return "dcsflow run graphs/demo.yaml; nodes/landmarks/landmarks against nodes/performance/landmarks (the truth)"


def trajectory(work: Work, path: Path) -> str:
    dcsflow("plot", "trajectory", work.demo[0], "--node", "smooth", "--vertex", 5523, "-o", path)
    return "dcsflow run graphs/demo.yaml; dcsflow plot trajectory demo.dcs --node smooth --vertex 5523"


def conform_james(work: Work, path: Path) -> str:
    dcsflow("plot", "fit", work.james, "--node", "conform", "-o", path)
    return "dcsflow run docs/examples/james.yaml --store james.dcs; dcsflow plot fit james.dcs --node conform"


def calibration_coverage(work: Work, path: Path) -> str:
    shutil.copyfile(work.board, path)
    return ("dcsflow run docs/examples/board_take.yaml; dcsflow calibrate board_take-out/take -o cal/calibration.json "
            "(its cal/calibration.coverage.png)")


def fap_preview(work: Work, path: Path) -> str:
    fap = FAP_FILES / "xface_joy.fap"
    frames = work.folder / "fap-frames"
    shutil.rmtree(frames, ignore_errors=True)
    dcsflow("preview", fap, "-o", frames)
    pngs = sorted(frames.glob("*.png"))
    shutil.copyfile(pngs[len(pngs) // 2], path)
    return f"dcsflow preview data/fap-files/xface_joy.fap -o frames/ (its middle frame, {pngs[len(pngs) // 2].name})"


def texture_in_blender(work: Work, path: Path) -> str:
    blender = ROOT / ".venv-blender" / "bin" / "python"
    subprocess.run([str(blender), str(ROOT / "tests" / "blender" / "render_texture.py"), "--picture",
                    str(work.demo[1]), str(path)], check=True, cwd=ROOT)
    return ("dcsflow run graphs/demo.yaml; .venv-blender/bin/python tests/blender/render_texture.py --picture "
            "demo-out")


def displacement_in_blender(work: Work, path: Path) -> str:
    blender = ROOT / ".venv-blender" / "bin" / "python"
    subprocess.run([str(blender), str(ROOT / "tests" / "blender" / "render_texture.py"), "--displaced",
                    str(work.displaced), str(path)], check=True, cwd=ROOT)
    return ("dcsflow run graphs/demo.yaml; dcsflow run graphs/displaced.yaml --store demo.dcs --out demo-out; "
            ".venv-blender/bin/python tests/blender/render_texture.py --displaced demo-out")


def demo_graph(work: Work, path: Path) -> str:
    graph, store = ROOT / "tests" / "data" / "graphs" / "demo_short.yaml", work.folder / "demo_short.dcs"
    dcsflow("run", graph, "--store", store, "--out", work.folder / "demo_short-out")
    dcsflow("graph", graph, "--store", store, "-o", path)
    return ("dcsflow run tests/data/graphs/demo_short.yaml --store demo_short.dcs; dcsflow graph "
            "tests/data/graphs/demo_short.yaml --store demo_short.dcs")


def architecture(work: Work, path: Path) -> str:
    subprocess.run([sys.executable, str(DOCS / "architecture.py"), "-o", str(path)], check=True, cwd=ROOT)
    return "python docs/architecture.py"


def _markup_page(store: Path, path: Path, size: tuple[int, int], steps) -> None:
    """A screenshot of the mark-up page served on ``store`` after ``steps(page)``."""
    from dcs_markup import browser
    from dcs_markup.server import MarkupServer
    from dcs_markup.take import MarkupTake
    here = Path.cwd()
    os.chdir(store.parent)  # the page shows the store as it was given: its name alone
    server = MarkupServer(MarkupTake(store.name), port=0)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        with browser.page(server.url, *size) as pg:
            pg.evaluate(f"window.markup.goto({FRAME}, false)")
            browser.wait_loaded(pg, FRAME)
            steps(pg)
            pg.wait_for_timeout(500)
            pg.screenshot(path=str(path))
    finally:
        server.shutdown()
        server.server_close()
        os.chdir(here)


def markup(work: Work, path: Path) -> str:
    _markup_page(work.demo[0], path, (1400, 850), lambda pg: None)
    return f"dcsflow run graphs/demo.yaml; dcsflow markup demo.dcs, frame {FRAME} (Chromium, headless)"


def markup_wireframe(work: Work, path: Path) -> str:
    _markup_page(work.demo[0], path, (1200, 760), lambda pg: pg.keyboard.press("w"))
    return f"dcsflow run graphs/demo.yaml; dcsflow markup demo.dcs, frame {FRAME}, W pressed (Chromium, headless)"


def markup_next(work: Work, path: Path) -> str:
    """Frame FRAME + 1 with frame FRAME's landmarks projected onto it, one of them dragged: on a
    copy of the demo's store, since the drag is journaled."""
    from dcs_markup import browser
    copy = work.folder / "edited" / "demo.dcs"
    shutil.rmtree(copy.parent, ignore_errors=True)
    shutil.copytree(work.demo[0], copy)

    def steps(pg):
        pg.keyboard.press("ArrowRight")
        browser.wait_loaded(pg, FRAME + 1)
        s = pg.evaluate("window.markup.screenOf('8.4')")
        pg.mouse.move(s["x"], s["y"])
        pg.mouse.down()
        pg.mouse.move(s["x"] + 10, s["y"] + 6, steps=6)
        pg.mouse.up()
        pg.wait_for_function("document.getElementById('status').textContent.startsWith('saved')")
    try:
        _markup_page(copy, path, (1400, 850), steps)
    finally:
        shutil.rmtree(copy.parent, ignore_errors=True)
    return (f"dcsflow run graphs/demo.yaml; dcsflow markup on a copy of demo.dcs: frame {FRAME}, then the next, "
            "landmark 8.4 dragged (Chromium, headless)")


PICTURES = {f.__name__ + suffix: f for f, suffix in (
    (architecture, ".svg"), (demo_graph, ".svg"), (rig_mono_pair, ".png"), (rig_mono_detail, ".png"),
    (rig_colour, ".png"), (rig_depth, ".png"), (stereo_depth, ".png"), (stereo_density, ".png"), (stereo_cloud, ".png"), (scan_tsdf, ".png"),
    (landmarks_on_scan, ".png"), (landmark_error, ".png"), (trajectory, ".png"), (conform_james, ".png"),
    (calibration_coverage, ".png"), (fap_preview, ".png"), (markup, ".png"), (markup_wireframe, ".png"),
    (markup_next, ".png"), (texture_in_blender, ".png"), (displacement_in_blender, ".png"))}


def _machine() -> str:
    cpu = next((line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text().splitlines()
                if line.startswith("model name")), platform.processor() or platform.machine())
    memory = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2 ** 30
    return f"{cpu}, {os.cpu_count()} cores, {memory:.1f} GiB"


def _commit() -> str:
    head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    dirty = subprocess.run(["git", "status", "--porcelain", "--", "dcsflow", "plugins", "graphs", "docs/examples",
                            "docs/pictures.py", "docs/architecture.py", "tests/blender", "tests/data/graphs"],
                           cwd=ROOT, capture_output=True, text=True).stdout.strip()
    return head + (" (with uncommitted changes)" if dirty else "")


def _record(rows: dict[str, dict], record: Path) -> None:
    """docs/pictures.md: every picture's command and when, where and at what commit it was drawn."""
    lines = ["# Pictures", "", "Every picture in docs/img, the commands that draw it, and the date, machine and commit",
             "it was drawn at. `python docs/pictures.py NAME` redraws one (docs/pictures.py says how) and",
             "rewrites its row here.", "", "| picture | drawn from | date | machine | commit |",
             "| --- | --- | --- | --- | --- |"]
    lines += [f"| {name} | {r['command']} | {r['date']} | {r['machine']} | {r['commit']} |"
              for name, r in sorted(rows.items())]
    record.write_text("\n".join(lines) + "\n")


def _recorded(record: Path) -> dict[str, dict]:
    rows = {}
    if record.exists():
        for line in record.read_text().splitlines():
            cells = [c.strip() for c in line.strip("|").split("|")]
            if len(cells) == 5 and cells[0] in PICTURES:
                rows[cells[0]] = dict(zip(("command", "date", "machine", "commit"), cells[1:]))
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("names", nargs="*", help="pictures to redraw (default: all)")
    ap.add_argument("--work", type=Path, default=Path(tempfile.gettempdir()) / "dcsflow-pictures")
    ap.add_argument("--img", type=Path, default=DOCS / "img")
    args = ap.parse_args(argv)
    by_stem = {Path(n).stem: n for n in PICTURES}
    unknown = [n for n in args.names if n not in PICTURES and n not in by_stem]
    if unknown:
        ap.error(f"no picture {', '.join(unknown)}; the pictures: {', '.join(sorted(PICTURES))}")
    names = [n if n in PICTURES else by_stem[n] for n in args.names] or list(PICTURES)
    work, record = Work(args.work), args.img.parent / "pictures.md"
    rows = _recorded(record)
    machine, commit = _machine(), _commit()
    for name in names:
        print(f"--- {name}", flush=True)
        command = PICTURES[name](work, args.img / name)
        rows[name] = {"command": command, "date": datetime.date.today().isoformat(), "machine": machine,
                      "commit": commit}
        _record(rows, record)
    return 0


if __name__ == "__main__":
    sys.exit(main())
