"""Calibration files of other tools, read into dcsflow's calibration and written from it
(docs/calibration.md states each one's units, axes and distortion model).

- OpenCV ``FileStorage`` (YAML, XML, JSON), as ``stereoCalibrate`` users write them: one file with a
  sequence ``cameras``, one top-level map per camera, or a folder with a file per camera. Read
  and written, with a sequence ``pods`` beside ``cameras`` where a camera serves several pods
  (dcsflow's shared form, ``camera.shared_form``). OpenCV's conventions are dcsflow's: nothing is
  converted.
- COLMAP's text model (``cameras.txt`` and ``images.txt`` in a folder). Read and written. COLMAP
  puts the centre of the top-left pixel at (0.5, 0.5), OpenCV at (0, 0): principal points move
  by half a pixel. Its poses are world to camera as quaternion (w, x, y, z) and translation.
- Agisoft Metashape's camera XML (``document/chunk/sensors`` and ``cameras``). Read. Its principal
  point is an offset from the image centre in a frame whose top-left pixel's centre is (0.5, 0.5);
  its tangential terms P1 and P2 are OpenCV's p2 and p1; ``f + b1`` and ``b2`` are fx and the skew;
  its camera transforms are camera to chunk, and the chunk's transform (rotation, translation,
  scale) goes on to the world.
"""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import cv2
import numpy as np

from dcsflow import RefusedPath, parse_float, parse_int, parsed, read_regular_file

from .camera import POD_ROLES, CalibrationError, Camera, calibration_json, check_camera, pod_cameras, shared_form

UNITS_MM = {"mm": 1.0, "cm": 10.0, "m": 1000.0}
#: the largest calibration file read: a rig of a thousand cameras takes a few MB
MAX_CALIBRATION_BYTES = 64 << 20


def _bytes(path: Path) -> bytes:
    """A calibration file's bytes; CalibrationError naming it where it is not a regular file (a
    FIFO, a device), is too large or cannot be read."""
    try:
        return read_regular_file(path, MAX_CALIBRATION_BYTES, "a calibration file")
    except RefusedPath as e:
        raise CalibrationError(str(e)) from None
    except FileNotFoundError:
        raise CalibrationError(f"{path}: calibration file not found") from None
    except OSError as e:
        raise CalibrationError(f"{path}: cannot be read ({e.strerror or e})") from None


def _storage(path: Path) -> cv2.FileStorage:
    """An OpenCV FileStorage over a file's bytes, read as ``_bytes`` reads them."""
    text = _bytes(path).decode("utf-8", "replace")
    try:
        return cv2.FileStorage(text, cv2.FILE_STORAGE_READ | cv2.FILE_STORAGE_MEMORY)
    except (cv2.error, SystemError) as e:  # OpenCV's Python binding reports some parse errors as SystemError
        raise CalibrationError(f"{path}: not an OpenCV calibration file: {e}") from None


def role_of(name: str) -> str:
    """A camera's role from its name: <pod>.left, <pod>.right, <pod>.colour (or _left, ...)."""
    for role in ("left", "right", "colour"):
        if name.endswith("." + role) or name.endswith("_" + role):
            return role
    if name.endswith("color"):
        return "colour"
    return ""


def pod_of(name: str) -> int:
    """A camera's pod from its name: the ASCII digits of its first part."""
    digits = "".join(ch for ch in name.split(".")[0].split("_")[0] if ch in "0123456789")
    return int(digits) if digits else 0


def _camera(name, width, height, K, R, t, dist) -> Camera:
    return Camera(name, int(width), int(height), np.asarray(K, float), np.asarray(R, float).reshape(3, 3),
                  np.asarray(t, float).reshape(3), np.asarray(dist, float).ravel(), pod_of(name), role_of(name))


def _numbers(tokens, names, where: str, parse) -> list:
    """Each token read by ``parse`` (``parse_int`` or ``parse_float``: plain ASCII digits);
    CalibrationError naming ``where`` and the token's name where one is not a number."""
    out = []
    for token, name in zip(tokens, names):
        out.append(parsed(parse, token, CalibrationError, f"{where}: {name}"))
    return out


def _checked(cams: list[Camera], path, projectors: list[Camera] = (), pods=None) -> dict:
    """The calibration of checked cameras; with ``pods`` (a file's shared form: ``cams`` are the
    rig's, each once), every pod's cameras (``check_pods``, ``camera.pod_cameras``)."""
    for cam in [*cams, *projectors]:
        check_camera(cam, str(path))
    names = [c.name for c in cams]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise CalibrationError(f"{path}: camera(s) {twice} appear more than once")
    if pods is not None:
        cams = pod_cameras({c.name: c for c in cams}, check_pods(pods, str(path), names))
    return calibration_json(cams, projectors)


def check_pods(pods, where: str, names: list[str]) -> list[dict[str, str]]:
    """A ``pods`` section (a list of maps of role to camera name) as plain data, each pod's roles
    in POD_ROLES order; CalibrationError naming ``where``, the field and the camera where it is
    not a list of pods, a pod names a role that is not one of POD_ROLES, a camera not in
    ``names``, a stereo pair without both its cameras or pairing a camera with itself, or names
    no camera, or where a camera of ``names`` is in no pod."""
    if not isinstance(pods, list) or not pods:
        raise CalibrationError(f"{where}: 'pods' is {pods!r}, not a list of pods (maps of left, right, colour "
                               "to a camera's name)")
    out = []
    for i, pod in enumerate(pods):
        at = f"{where}: pods[{i}]"
        if not isinstance(pod, dict) or not pod:
            raise CalibrationError(f"{at}: {pod!r} is not a pod (a map of left, right, colour to a camera's name)")
        odd = sorted(set(pod) - set(POD_ROLES))
        if odd:
            raise CalibrationError(f"{at}: {odd} are not roles of a pod's cameras ({', '.join(POD_ROLES)})")
        for role, name in pod.items():
            if not isinstance(name, str):
                raise CalibrationError(f"{at}.{role}: {name!r} is not a camera's name")
            if name not in names:
                raise CalibrationError(f"{at}.{role}: camera '{name}' is not one of the rig's cameras "
                                       f"({', '.join(names)})")
        pair = [r for r in ("left", "right") if r in pod]
        if len(pair) == 1:
            raise CalibrationError(f"{at}: camera '{pod[pair[0]]}' is {pair[0]} of a stereo pair that has no "
                                   f"{'right' if pair[0] == 'left' else 'left'} camera")
        if pair and pod["left"] == pod["right"]:
            raise CalibrationError(f"{at}: camera '{pod['left']}' is both left and right: a stereo pair is two "
                                   "cameras")
        out.append({role: pod[role] for role in POD_ROLES if role in pod})
    unused = [n for n in names if not any(n in pod.values() for pod in out)]
    if unused:
        raise CalibrationError(f"{where}: camera(s) {unused} are in no pod")
    return out


# ------------------------------------------------------------------------------------ OpenCV

def _from_opencv_node(name: str, node, where: str) -> Camera:
    """One camera from an OpenCV FileStorage map: camera_matrix (or K), distortion_coefficients (or
    D, dist), image_width / image_height, and R (3x3, or a 3x1 Rodrigues rvec) with T (or tvec)."""
    def mat(*keys, required=True):
        for k in keys:
            n = node.getNode(k)
            if not n.empty():
                m = n.mat()
                if m is None:
                    m = np.array([n.at(i).real() for i in range(n.size())]) if n.isSeq() else np.array([n.real()])
                return np.asarray(m, float)
        if required:
            raise CalibrationError(f"{where}: camera '{name}' has no {' or '.join(keys)}")
        return None

    K = mat("camera_matrix", "K", "M").reshape(3, 3)
    dist = mat("distortion_coefficients", "D", "dist", required=False)
    dist = np.zeros(5) if dist is None else np.pad(dist.ravel(), (0, max(0, 5 - dist.size)))[:max(5, dist.size)]
    R = mat("R", "rotation", "rvec", required=False)
    if R is None:
        R = np.eye(3)
    elif R.size == 3:
        R = cv2.Rodrigues(R.reshape(3, 1))[0]
    t = mat("T", "translation", "tvec", required=False)
    t = np.zeros(3) if t is None else t.reshape(3)
    w, h = node.getNode("image_width"), node.getNode("image_height")
    if w.empty() or h.empty():
        raise CalibrationError(f"{where}: camera '{name}' has no image_width / image_height")
    return _camera(name, w.real(), h.real(), K, R, t, dist)


def read_opencv(path: Path) -> dict:
    """An OpenCV FileStorage file, or a folder of one file per camera (named by it)."""
    if path.is_dir():
        cams = []
        for f in sorted(path.glob("*.y*ml")) + sorted(path.glob("*.xml")):
            fs = _storage(f)
            cams.append(_from_opencv_node(f.stem, fs.root(), str(f)))
            fs.release()
        if not cams:
            raise CalibrationError(f"{path}: no camera files (*.yaml, *.xml) in this folder")
        return _checked(cams, path)
    fs = _storage(path)
    if not fs.isOpened():
        raise CalibrationError(f"{path}: cannot open as an OpenCV calibration file")
    root, cams = fs.root(), []
    seq, pods = root.getNode("cameras"), root.getNode("pods")
    if not seq.empty() and seq.isSeq():
        for i in range(seq.size()):
            node = seq.at(i)
            name = node.getNode("name").string() or f"camera{i}"
            cams.append(_from_opencv_node(name, node, str(path)))
    else:
        for name in root.keys():
            if root.getNode(name).isMap() and name != "pods":
                cams.append(_from_opencv_node(name, root.getNode(name), str(path)))
    pods = None if pods.empty() else _opencv_pods(pods)
    fs.release()
    if not cams:
        raise CalibrationError(f"{path}: no cameras found")
    if pods is not None:  # the shared form: the pods give each camera's role and pod, not its name
        cams = [Camera(c.name, c.width, c.height, c.K, c.R, c.t, c.dist) for c in cams]
    return _checked(cams, path, pods=pods)


def _opencv_pods(node) -> list | str:
    """A FileStorage ``pods`` sequence as plain data (each pod a map of role to text), for
    ``check_pods`` to judge; what is not a sequence of maps stays as text saying what it is."""
    if not node.isSeq():
        return "not a sequence"
    out = []
    for i in range(node.size()):
        pod = node.at(i)
        out.append({k: pod.getNode(k).string() if pod.getNode(k).isString() else pod.getNode(k).real()
                    for k in pod.keys()} if pod.isMap() else f"entry {i}, not a map")
    return out


def write_opencv(calibration: dict, path) -> Path:
    """dcsflow's calibration as one OpenCV FileStorage file (YAML or XML by the suffix): a
    sequence ``cameras`` of maps with name, image_width, image_height, camera_matrix,
    distortion_coefficients, R and T (mm); where the rig's cameras serve several pods, each once
    and a sequence ``pods`` of maps of role to camera name (``camera.shared_form``)."""
    path = Path(path)
    calibration = shared_form(calibration)
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    fs.write("units", calibration.get("units", "mm"))
    fs.startWriteStruct("cameras", cv2.FileNode_SEQ)
    for c in calibration["cameras"]:
        fs.startWriteStruct("", cv2.FileNode_MAP)
        fs.write("name", c["name"])
        fs.write("image_width", int(c["width"]))
        fs.write("image_height", int(c["height"]))
        fs.write("camera_matrix", np.asarray(c["K"], float))
        fs.write("distortion_coefficients", np.asarray(c["dist"], float).reshape(1, -1))
        fs.write("R", np.asarray(c["R"], float))
        fs.write("T", np.asarray(c["t"], float).reshape(3, 1))
        fs.endWriteStruct()
    fs.endWriteStruct()
    if "pods" in calibration:
        fs.startWriteStruct("pods", cv2.FileNode_SEQ)
        for pod in calibration["pods"]:
            fs.startWriteStruct("", cv2.FileNode_MAP)
            for role, name in pod.items():
                fs.write(role, name)
            fs.endWriteStruct()
        fs.endWriteStruct()
    fs.release()
    return path


# ------------------------------------------------------------------------------------ COLMAP

#: COLMAP's camera models dcsflow reads: the names of their parameters, in order
COLMAP_MODELS = {
    "SIMPLE_PINHOLE": ("f", "cx", "cy"),
    "PINHOLE": ("fx", "fy", "cx", "cy"),
    "SIMPLE_RADIAL": ("f", "cx", "cy", "k1"),
    "RADIAL": ("f", "cx", "cy", "k1", "k2"),
    "OPENCV": ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2"),
    "FULL_OPENCV": ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6"),
}
_DIST_ORDER = ("k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6")


def _records(path: Path, keep_empty: bool = False) -> list[tuple[int, list[str]]]:
    """The non-comment lines of a COLMAP text file with their line numbers (the empty ones too
    with ``keep_empty``)."""
    if not path.exists():
        raise CalibrationError(f"{path}: not found (a COLMAP text model has cameras.txt and images.txt)")
    try:
        text = _bytes(path).decode()
    except UnicodeDecodeError as e:
        raise CalibrationError(f"{path}: byte {e.start} is not UTF-8 text (a COLMAP text model is text)") from None
    return [(i, line.split()) for i, line in enumerate(text.splitlines(), 1)
            if (keep_empty or line.strip()) and not line.lstrip().startswith("#")]


def _colmap_intrinsics(path: Path) -> dict[int, tuple]:
    """CAMERA_ID -> (width, height, K, dist) from cameras.txt."""
    out = {}
    for line, f in _records(path):
        where = f"{path}: line {line}"
        if len(f) < 4 or f[1] not in COLMAP_MODELS:
            raise CalibrationError(f"{where}: expected 'CAMERA_ID MODEL WIDTH HEIGHT PARAMS[]' with MODEL one of "
                                   f"{', '.join(COLMAP_MODELS)}")
        names = COLMAP_MODELS[f[1]]
        if len(f) != 4 + len(names):
            raise CalibrationError(f"{where}: {f[1]} has {len(names)} parameters ({' '.join(names)}), "
                                   f"the line gives {len(f) - 4}")
        v = dict(zip(names, _numbers(f[4:], names, where, parse_float)))
        cam_id, width, height = _numbers([f[0], f[2], f[3]], ("CAMERA_ID", "WIDTH", "HEIGHT"), where, parse_int)
        fx, fy = v.get("fx", v.get("f")), v.get("fy", v.get("f"))
        K = np.array([[fx, 0.0, v["cx"] - 0.5], [0.0, fy, v["cy"] - 0.5], [0.0, 0.0, 1.0]])
        n_dist = 8 if f[1] == "FULL_OPENCV" else 5
        out[cam_id] = (width, height, K, np.array([v.get(k, 0.0) for k in _DIST_ORDER[:n_dist]]))
    return out


def read_colmap(folder: Path, units: str = "mm") -> dict:
    """A COLMAP text model. Each image is a camera, named after the folder its file is in (a take
    folder's layout: ``pod0.left/000000.png``) or, at the top level, its file name's stem; where a
    camera has several images, the first by name. Positions in ``units``."""
    intrinsics = _colmap_intrinsics(folder / "cameras.txt")
    # each image takes two lines: its pose, then its 2D points (an empty line where it has none)
    images = _records(folder / "images.txt", keep_empty=True)[0::2]
    seen: dict[str, Camera] = {}
    for line, f in sorted(images, key=lambda r: r[1][9] if len(r[1]) > 9 else ""):
        where = f"{folder / 'images.txt'}: line {line}"
        if len(f) < 10:
            raise CalibrationError(f"{where}: expected 'IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME', then a line "
                                   "of its 2D points")
        qw, qx, qy, qz, tx, ty, tz = _numbers(f[1:8], ("QW", "QX", "QY", "QZ", "TX", "TY", "TZ"), where, parse_float)
        [cam_id] = _numbers(f[8:9], ("CAMERA_ID",), where, parse_int)
        if cam_id not in intrinsics:
            raise CalibrationError(f"{where}: CAMERA_ID {cam_id} is not in cameras.txt")
        name = Path(f[9]).parent.name or Path(f[9]).stem
        if name in seen:
            continue
        if np.linalg.norm([qw, qx, qy, qz]) < 1e-6:
            raise CalibrationError(f"{where}: the quaternion QW QX QY QZ is zero: it gives no rotation")
        width, height, K, dist = intrinsics[cam_id]
        from scipy.spatial.transform import Rotation  # here: scipy.spatial takes a quarter second to import
        R = Rotation.from_quat([qx, qy, qz, qw]).as_matrix()
        seen[name] = _camera(name, width, height, K, R, np.array([tx, ty, tz]) * UNITS_MM[units], dist)
    if not seen:
        raise CalibrationError(f"{folder / 'images.txt'}: no images")
    return _checked(list(seen.values()), folder)


def write_colmap(calibration: dict, folder) -> Path:
    """dcsflow's calibration as a COLMAP text model in ``folder``: a camera and an image per camera
    (the image named ``<camera>/000000.png``, as in a take folder), model OPENCV, or FULL_OPENCV
    where k3 or the rational terms are not zero; positions in mm; an empty points3D.txt. A camera
    that serves several pods is written once, under its own name (COLMAP has no pods)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    cams = ["# CAMERA_ID MODEL WIDTH HEIGHT PARAMS[]"]
    imgs = ["# IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME", "# POINTS2D[] as (X, Y, POINT3D_ID)"]
    for i, c in enumerate(shared_form(calibration)["cameras"], 1):
        K, dist = np.asarray(c["K"], float), np.pad(np.asarray(c["dist"], float).ravel(), (0, 8))[:8]
        if abs(K[0, 1]) > 1e-12:
            raise CalibrationError(f"camera '{c['name']}': COLMAP's models have no skew (K[0][1] = {K[0, 1]:g})")
        full = bool(np.any(dist[4:] != 0))
        params = [K[0, 0], K[1, 1], K[0, 2] + 0.5, K[1, 2] + 0.5, *dist[:8 if full else 4]]
        cams.append(" ".join([str(i), "FULL_OPENCV" if full else "OPENCV", str(c["width"]), str(c["height"])]
                             + [repr(float(v)) for v in params]))
        from scipy.spatial.transform import Rotation  # here: scipy.spatial takes a quarter second to import
        qx, qy, qz, qw = Rotation.from_matrix(np.asarray(c["R"], float)).as_quat()
        pose = [qw, qx, qy, qz, *np.asarray(c["t"], float).ravel()]
        imgs += [" ".join([str(i)] + [repr(float(v)) for v in pose] + [str(i), f"{c['name']}/000000.png"]), ""]
    (folder / "cameras.txt").write_text("\n".join(cams) + "\n")
    (folder / "images.txt").write_text("\n".join(imgs) + "\n")
    (folder / "points3D.txt").write_text("# POINT3D_ID X Y Z R G B ERROR TRACK[] as (IMAGE_ID, POINT2D_IDX)\n")
    return folder


# --------------------------------------------------------------------------------- Metashape

def _floats(el, where: str, count: int) -> np.ndarray:
    """The ``count`` numbers of an element's text, split at whitespace; CalibrationError naming the
    element where they are not that many numbers."""
    tokens = (el.text or "").split()
    if len(tokens) != count:
        raise CalibrationError(f"{where}: <{el.tag}> holds {len(tokens)} values, not {count}")
    names = [f"<{el.tag}>"] if count == 1 else [f"<{el.tag}> value {i + 1}" for i in range(count)]
    return np.array(_numbers(tokens, names, where, parse_float))


def _metashape_sensor(sensor, where: str) -> tuple:
    """(width, height, K, dist) of a Metashape <sensor>: its adjusted calibration, else its initial."""
    calib = sensor.find("calibration[@class='adjusted']")
    if calib is None:
        calib = sensor.find("calibration")
    res = (calib if calib is not None and calib.find("resolution") is not None else sensor).find("resolution")
    if calib is None or res is None or calib.find("f") is None:
        raise CalibrationError(f"{where}: sensor '{sensor.get('label')}' has no calibration with a focal length f "
                               "and a resolution")
    label = f"sensor '{sensor.get('label')}'"
    w, h = _numbers([res.get("width"), res.get("height")], (f"{label} resolution width", f"{label} resolution height"),
                    where, parse_int)

    def get(tag):
        el = calib.find(tag)
        return _floats(el, f"{where}: {label}", 1)[0] if el is not None else 0.0
    if get("k4") or get("p3") or get("p4"):
        raise CalibrationError(f"{where}: sensor '{sensor.get('label')}' uses k4, p3 or p4, which OpenCV's "
                               "distortion model has no term for")
    f = get("f")
    K = np.array([[f + get("b1"), get("b2"), w / 2 + get("cx") - 0.5], [0.0, f, h / 2 + get("cy") - 0.5],
                  [0.0, 0.0, 1.0]])
    return w, h, K, np.array([get("k1"), get("k2"), get("p2"), get("p1"), get("k3")])


def _chunk_transform(chunk, where: str) -> np.ndarray:
    """The chunk's 4x4 (chunk to world, with its scale); identity where it has none."""
    m = np.eye(4)
    tr = chunk.find("transform")
    if tr is None:
        return m
    rot, trans, scale = tr.find("rotation"), tr.find("translation"), tr.find("scale")
    s = _floats(scale, where, 1)[0] if scale is not None else 1.0
    if rot is not None:
        m[:3, :3] = _floats(rot, where, 9).reshape(3, 3) * s
    else:
        m[:3, :3] *= s
    if trans is not None:
        m[:3, 3] = _floats(trans, where, 3)
    return m


def read_metashape(path: Path, units: str = "m") -> dict:
    """Agisoft Metashape's camera XML (File > Export > Export Cameras, Agisoft XML): every camera
    with a transform, named by its label (its stem where the label is a file name)."""
    try:
        root = ET.fromstring(_bytes(path))
    except ET.ParseError as e:
        raise CalibrationError(f"{path}: not readable XML: {e}") from None
    chunk = root.find("chunk") if root.tag == "document" else None
    if chunk is None:
        raise CalibrationError(f"{path}: not a Metashape camera file (no <document><chunk>)")
    sensors = {s.get("id"): _metashape_sensor(s, str(path)) for s in chunk.iter("sensor")}
    to_world = _chunk_transform(chunk, str(path))
    scale = np.cbrt(np.linalg.det(to_world[:3, :3]))
    cams = []
    for cam in chunk.iter("camera"):
        label = cam.get("label") or f"camera{cam.get('id')}"
        name = Path(label).stem if Path(label).suffix.lower() in (".png", ".jpg", ".jpeg", ".tif", ".tiff") else label
        if cam.get("sensor_id") not in sensors:
            raise CalibrationError(f"{path}: camera '{name}' names sensor {cam.get('sensor_id')}, which the file lacks")
        tr = cam.find("transform")
        if tr is None:
            raise CalibrationError(f"{path}: camera '{name}' has no transform (it was not aligned in Metashape)")
        cam_to_world = to_world @ _floats(tr, f"{path}: camera '{name}'", 16).reshape(4, 4)
        R = (cam_to_world[:3, :3] / scale).T
        t = -R @ cam_to_world[:3, 3] * UNITS_MM[units]
        w, h, K, dist = sensors[cam.get("sensor_id")]
        cams.append(_camera(name, w, h, K, R, t, dist))
    if not cams:
        raise CalibrationError(f"{path}: no cameras")
    return _checked(cams, path)


# ------------------------------------------------------------------------------------ any

def read_calibration(path, units: str | None = None) -> dict:
    """A calibration in any of the formats above, or dcsflow's JSON, as dcsflow's JSON. ``units``:
    of the file's positions where the format does not fix them (COLMAP: mm by default, Metashape:
    m). Raises CalibrationError naming the file, line or camera."""
    path = Path(path)
    if path.is_dir():
        if (path / "cameras.txt").exists():
            return read_colmap(path, units or "mm")
        return read_opencv(path)
    if not path.exists():
        raise CalibrationError(f"{path}: calibration file not found")
    if path.suffix == ".json":
        return _read_json(path)
    if path.suffix == ".xml" and b"<document" in _bytes(path)[:4096]:
        return read_metashape(path, units or "m")
    return read_opencv(path)


def _read_json(path: Path) -> dict:
    try:
        data = json.loads(_bytes(path))
    except (OSError, ValueError) as e:
        raise CalibrationError(f"{path}: not readable JSON: {e}") from None
    if isinstance(data, dict) and isinstance(data.get("cameras"), list) and data["cameras"] \
            and isinstance(data["cameras"][0], dict) and "K" in data["cameras"][0]:
        for where, c in _entries(data, path):
            _check_json_numbers(c, f"{path}: {where}")
            if "pods" in data and where.startswith("cameras"):
                _check_rig_camera(c, f"{path}: {where}")
        try:
            cams = [Camera.from_json(c) for c in data["cameras"]]
            projectors = [Camera.from_json(c) for c in data.get("projectors", [])]
        except (KeyError, ValueError, TypeError, OverflowError) as e:
            raise CalibrationError(f"{path}: a camera entry lacks or mangles a field: {e}") from None
        return _checked(cams, path, projectors, data["pods"] if "pods" in data else None)
    return read_opencv(path)


def _check_rig_camera(entry: dict, where: str) -> None:
    """CalibrationError naming the entry where a camera of a file with pods says its own pod,
    role or rig camera: the pods say them."""
    said = [k for k in ("pod", "role", "rig_camera") if k in entry]
    if said:
        raise CalibrationError(f"{where}: camera '{entry.get('name')}': {said} are for the pods to say (the file "
                               "has 'pods'): a camera of the rig is listed once, by name")


#: a calibration JSON's camera fields that hold numbers: a whole number, or a (nested) list of numbers
_JSON_WHOLE = ("width", "height", "pod")
_JSON_ARRAYS = ("K", "R", "t", "dist")


def _entries(data: dict, path: Path):
    """(``cameras[i]`` or ``projectors[i]``, entry) of a calibration JSON."""
    for key in ("cameras", "projectors"):
        entries = data.get(key, [])
        if not isinstance(entries, list):
            raise CalibrationError(f"{path}: '{key}' is a {type(entries).__name__}, not a list of cameras")
        yield from ((f"{key}[{i}]", c) for i, c in enumerate(entries))


def _check_json_numbers(entry, where: str) -> None:
    """CalibrationError naming the entry and field unless its whole-number fields are JSON whole
    numbers and its matrices JSON numbers (text such as "640" or "1_0" is no number here)."""
    if not isinstance(entry, dict):
        raise CalibrationError(f"{where}: a {type(entry).__name__}, not a camera's fields")
    name = f"camera '{entry.get('name')}'" if isinstance(entry.get("name"), str) else "a camera"
    for key in _JSON_WHOLE:
        v = entry.get(key, 0)
        if isinstance(v, bool) or not isinstance(v, int):
            raise CalibrationError(f"{where}: {name}: {key} {v!r} is not a whole number")
    for key in _JSON_ARRAYS:
        odd = next((v for v in _leaves(entry.get(key, [])) if isinstance(v, bool) or not isinstance(v, (int, float))),
                   None)
        if odd is not None:
            raise CalibrationError(f"{where}: {name}: {key} holds {odd!r}, which is not a number")


def _leaves(value):
    """The non-list values of a nested list."""
    if isinstance(value, list):
        for v in value:
            yield from _leaves(v)
    else:
        yield value
