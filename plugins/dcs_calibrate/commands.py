"""``dcsflow calibrate TAKE -o OUT``: a real rig's board take calibrated; and ``dcsflow calibration
show|convert``: calibration files of other tools read, shown and written (docs/calibration.md)."""

from __future__ import annotations

import json
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import cv2

from dcsflow import Command, RefusedPath, UserError, check_regular_file, float_arg, int_arg, read_regular_file
from dcsflow.face import calibfiles
from dcsflow.face.board import Board, BoardError
from dcsflow.face.camera import CalibrationError, cameras_of, shared_form

from dcs_capture import imagefile
from dcs_capture.images import frame_files
from dcs_capture.video import VIDEO_SUFFIXES

from . import node
from .inputs import CameraInfo, Views

FORMATS = ("json", "opencv", "colmap")
ROLE_ORDER = {"left": 0, "right": 1, "colour": 2}
#: the largest pods file read: a rig of a thousand pods takes under 100 kB
MAX_PODS_BYTES = 1 << 20


def _option(p) -> str:
    return "--" + p.name.replace("_", "-")


def _format_of(path: Path, given: str | None) -> str:
    if given:
        return given
    if path.suffix == ".json":
        return "json"
    if path.suffix in (".yaml", ".yml", ".xml"):
        return "opencv"
    if path.suffix == "":
        return "colmap"
    raise UserError(f"{path}: cannot tell the format from the suffix: give --format ({', '.join(FORMATS)})")


def write(calibration: dict, path: Path, fmt: str) -> Path:
    """A calibration written in one of FORMATS (the rig's cameras once each where they serve
    several pods: ``camera.shared_form``)."""
    if fmt == "json":
        path.write_text(json.dumps(shared_form(calibration), indent=1))
        return path
    if fmt == "opencv":
        return calibfiles.write_opencv(calibration, path)
    return calibfiles.write_colmap(calibration, path)


# ---------------------------------------------------------------------------- the take folder

def read_pods(take: Path, given: str | None) -> dict | None:
    """The take's pods where its cameras are not named by pod and role (a camera serving several
    pods): {file, pods} of ``--pods FILE``, else of TAKE/pods.json where there is one (a
    calibration in the shared form serves too); None where there is none. ``_sources`` checks the
    pods against the take's cameras."""
    path = Path(given) if given else take / "pods.json"
    if not given and not path.exists():
        return None
    try:
        data = json.loads(read_regular_file(path, MAX_PODS_BYTES, "a pods file"))
    except FileNotFoundError:
        raise UserError(f"{path}: no pods file") from None
    except RefusedPath as e:
        raise UserError(str(e)) from None
    except ValueError as e:
        raise UserError(f"{path}: not readable JSON: {e}") from None
    if not isinstance(data, dict) or "pods" not in data:
        raise UserError(f"{path}: no 'pods' (a list of pods, each a map of left, right, colour to a camera's "
                        "folder: docs/calibration.md)")
    return {"file": str(path), "pods": data["pods"]}


def _sources(take: Path, pods: dict | None = None) -> tuple[dict[str, Path], list[dict[str, str]] | None]:
    """(camera name -> its image folder or video, the pods checked against them): in pod and role
    order as the names say, or with ``pods`` (``read_pods``) as the pods first name them."""
    if not take.is_dir():
        raise UserError(f"{take}: not a take folder")
    try:
        found = {p.name: p for p in take.iterdir() if p.is_dir() and frame_files(take, p.name)}
        videos = {p.stem: p for p in take.iterdir() if p.suffix.lower() in VIDEO_SUFFIXES and p.stem not in found}
        for video in videos.values():
            check_regular_file(video)  # OpenCV would wait on a FIFO for ever
    except RefusedPath as e:
        raise UserError(str(e)) from None
    found.update(videos)
    if pods is not None:
        try:
            checked = calibfiles.check_pods(pods["pods"], pods["file"], sorted(found))
        except CalibrationError as e:
            raise UserError(f"{e} (the take's camera folders and videos)") from None
        order = list(dict.fromkeys(name for pod in checked for name in pod.values()))
        return {name: found[name] for name in order}, checked
    nameless = [n for n in found if not calibfiles.role_of(n)]
    if nameless:
        raise UserError(f"{take}: camera folders {sorted(nameless)} are not named <pod>.left, <pod>.right or "
                        "<pod>.colour")
    if not found:
        raise UserError(f"{take}: no camera folders of images (<pod>.left/000000.png ...) or videos")
    return dict(sorted(found.items(), key=lambda kv: (calibfiles.pod_of(kv[0]),
                                                      ROLE_ORDER[calibfiles.role_of(kv[0])]))), None


def _frames(source: Path):
    """(frame, grey image, where) of a camera's folder or video, in order."""
    if source.is_dir():
        for i, path in enumerate(frame_files(source.parent, source.name)):
            try:
                img = imagefile.read_image(path)
            except imagefile.ImageFileError as e:
                raise UserError(f"{path}: cannot read this image: {e.why}") from None
            yield i, img if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_BGR2GRAY), path
        return
    cap = cv2.VideoCapture(str(source))
    if not cap.isOpened():
        raise UserError(f"{source}: cannot read this video")
    try:
        i = 0
        while True:
            ok, img = cap.read()
            if not ok:
                return
            yield i, cv2.cvtColor(img, cv2.COLOR_BGR2GRAY), f"{source} frame {i}"
            i += 1
    finally:
        cap.release()


def read_take(take: Path, board: Board, min_corners: int,
              pods: dict | None = None) -> tuple[Views, list[dict[str, str]] | None]:
    """(every camera's views of the board in a take folder, found two images at a time; the
    take's pods, with ``pods`` from ``read_pods``): each camera of the rig once, however many
    pods it serves."""
    sources, checked = _sources(take, pods)
    first_use: dict[str, tuple[int, str]] = {}   # camera -> (pod, role) where a pod first names it
    for i, pod in enumerate(checked or []):
        for role, name in pod.items():
            first_use.setdefault(name, (i, role))
    infos, views = [], Views([])
    with ThreadPoolExecutor(2) as pool:
        for k, (name, source) in enumerate(sources.items()):
            jobs, size = [], None
            for frame, img, where in _frames(source):
                if size is not None and img.shape != size:
                    raise UserError(f"{where}: {img.shape[1]}x{img.shape[0]}, camera {name}'s first image is "
                                    f"{size[1]}x{size[0]}")
                size = img.shape
                jobs.append((frame, k, img))
            pod, role = first_use.get(name, (calibfiles.pod_of(name), calibfiles.role_of(name)))
            infos.append(CameraInfo(name, size[1], size[0], pod, role))
            node.detect_into(views, board, jobs, min_corners, pool)
            print(f"  {name}: the board in {len(views.frames_of(k))} of {len(jobs)} frames", flush=True)
    views.cameras = infos
    return views, checked


def _board(take: Path, given: str | None) -> Board:
    path = Path(given) if given else take / "board.json"
    try:
        check_regular_file(path)
    except FileNotFoundError:
        raise UserError(f"{path}: no board file: give --board FILE (JSON: kind, squares, square_mm, marker_mm, "
                        "dictionary; docs/calibration.md)") from None
    except RefusedPath as e:  # a FIFO would keep the reader waiting
        raise UserError(str(e)) from None
    try:
        return Board.read(path)
    except BoardError as e:
        raise UserError(str(e)) from None


def _calibrate_arguments(parser) -> None:
    parser.add_argument("take", help="the take folder: a folder of images (or a video) per camera, named "
                        "<pod>.left, <pod>.right, <pod>.colour")
    parser.add_argument("-o", "--output", required=True, help="the calibration to write: .json (dcsflow's), "
                        ".yaml / .xml (OpenCV), or a folder (COLMAP text)")
    parser.add_argument("--format", choices=FORMATS, help="the output's format (default: from its suffix)")
    parser.add_argument("--board", help="the board's JSON file (default: TAKE/board.json)")
    parser.add_argument("--pods", help="the rig's pods where a camera serves several, JSON {\"pods\": [{\"left\": "
                        "FOLDER, \"right\": FOLDER, \"colour\": FOLDER}, ...]} (default: TAKE/pods.json where "
                        "there is one, else the folders' names say the pods)")
    parser.add_argument("--report", help="folder for report.json and coverage.png (default: beside the output)")
    for p in node.PARAMS:
        kind = {"int": int_arg, "float": float_arg, "str": str}[p.kind]
        parser.add_argument(_option(p), dest=p.name, type=kind, default=p.default, choices=p.choices,
                            help=f"{p.doc} (default {p.default})")


def _calibrate(args) -> int:
    take, out = Path(args.take), Path(args.output)
    fmt = _format_of(out, args.format)
    params = {}
    for p in node.PARAMS:
        try:
            params[p.name] = p.check(getattr(args, p.name), None)
        except ValueError as e:
            raise UserError(str(e).replace(f"param '{p.name}'", _option(p))) from None
    board = _board(take, args.board)
    pods = read_pods(take, args.pods)
    t0 = time.perf_counter()
    print(f"finding the board in {take}:", flush=True)
    views, checked = read_take(take, board, params["min_corners"], pods)
    print("solving ...", flush=True)
    from . import picture
    from .solve import CalibrationFailed
    try:
        calibration, report = node.run(board, views, params, checked)
    except CalibrationFailed as e:
        raise UserError(f"{take}: {e}") from None
    out.parent.mkdir(parents=True, exist_ok=True)
    write(calibration, out, fmt)
    report_dir = Path(args.report) if args.report else (out if fmt == "colmap" else out.parent)
    report_dir.mkdir(parents=True, exist_ok=True)
    stem = "" if fmt == "colmap" or args.report else out.stem + "."
    (report_dir / f"{stem}report.json").write_text(json.dumps(report, indent=1))
    picture.coverage(views, report, report_dir / f"{stem}coverage.png")
    for cam in report["cameras"]:
        print(f"  {cam['name']:>14}: RMS {cam['rms_px']:.3f} px, {len(cam['frames_used'])} frames "
              f"({len(cam['frames_dropped'])} dropped), coverage {100 * cam['coverage']:.0f} %")
        for w in cam["warnings"]:
            print(f"warning: {w}")
    for pod in report["pods"]:
        print(f"  pod {pod['pod']}: stereo baseline {pod['baseline_mm']:.2f} mm, axes converging by "
              f"{pod['convergence_deg']:.2f} degrees")
    print(f"wrote {out} ({len(report['cameras'])} cameras, RMS {report['rms_px']:.3f} px, "
          f"{time.perf_counter() - t0:.1f} s) and {report_dir / (stem + 'report.json')}, "
          f"{report_dir / (stem + 'coverage.png')}")
    return 0


CALIBRATE = Command("calibrate", "a rig's calibration from a take of a calibration board", _calibrate_arguments,
                    _calibrate)


# ---------------------------------------------------------------------------- calibration files

def _files_arguments(parser) -> None:
    parser.add_argument("action", choices=("show", "convert", "board"))
    parser.add_argument("input", help="a calibration: dcsflow JSON, OpenCV YAML/XML (file or folder), COLMAP "
                        "text (folder), Metashape XML; board: a board's JSON file")
    parser.add_argument("output", nargs="?", help="convert: where to write it; board: the PNG to print")
    parser.add_argument("--px-per-mm", type=float_arg, default=12.0, help="board: the PNG's resolution (default 12, "
                        "about 300 dpi)")
    parser.add_argument("--format", choices=FORMATS, help="convert: the output's format (default: from its suffix)")
    parser.add_argument("--units", choices=tuple(calibfiles.UNITS_MM), help="the input's length unit where its "
                        "format does not fix it (COLMAP: mm by default; Metashape: m)")


def _print_board(args) -> int:
    if not args.output:
        raise UserError("calibration board needs OUTPUT (a .png)")
    try:
        board = Board.read(args.input)
    except BoardError as e:
        raise UserError(str(e)) from None
    if not 1.0 <= args.px_per_mm <= 100.0:
        raise UserError(f"--px-per-mm {args.px_per_mm}: give 1 to 100")
    img = board.printed(args.px_per_mm)
    cv2.imwrite(args.output, img)
    w, h = board.size_mm
    print(f"wrote {args.output}: {img.shape[1]}x{img.shape[0]} px; print it at {args.px_per_mm:g} px/mm "
          f"({25.4 * args.px_per_mm:.0f} dpi) so that the squares are {board.square_mm:g} mm "
          f"({w:g} x {h:g} mm inside a white margin of half a square): measure a printed square and give its "
          "size as square_mm")
    return 0


def _files(args) -> int:
    if args.action == "board":
        return _print_board(args)
    try:
        calibration = calibfiles.read_calibration(args.input, args.units)
    except CalibrationError as e:
        raise UserError(str(e)) from None
    if args.action == "show":
        for c in cameras_of(calibration):
            x, y, z = c.centre
            shared = f", camera {c.rig_camera}" if c.rig_camera != c.name else ""
            print(f"{c.name:>14} ({c.role or 'no role'}, pod {c.pod}{shared}): {c.width}x{c.height}, f {c.K[0, 0]:.2f} "
                  f"{c.K[1, 1]:.2f} px, principal point {c.K[0, 2]:.2f} {c.K[1, 2]:.2f}, at {x:.1f} {y:.1f} {z:.1f} mm")
        return 0
    if not args.output:
        raise UserError("calibration convert needs OUTPUT")
    out = Path(args.output)
    write(calibration, out, _format_of(out, args.format))
    print(f"wrote {out} ({len(calibration['cameras'])} cameras)")
    return 0


CALIBRATION = Command("calibration", "show a calibration file, convert it between dcsflow, OpenCV and COLMAP, "
                      "or print a board",
                      _files_arguments, _files)
