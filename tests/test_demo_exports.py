"""The demo graph's exported files, each read back by a reader that shares no code with its
exporter and compared with the store arrays it was written from, within stated tolerances: the
check holds on any machine (no machine-specific record, nothing skipped).

One run of tests/data/graphs/demo_short.yaml (graphs/capture.yaml on a synthetic take) fills the
store and the output folder. Every file in the folder must be claimed by one check of CHECKS (a new
exporter's file, unclaimed, fails the test): ``problems(path, store) -> list[str]``, each problem
naming the file. FBX and USD are read by ufbx and pxr (plugins/dcs_export/readback.py); PC2, VRML,
PNG (Pillow), CSV, JSON, .fap and the CreaToon channel table by small readers written here from the
formats' own descriptions, not by dcsflow's readers.

Bytes are the contract only where integers go in and integers come out: a .fap file read and
written again (tests/data/golden/fap_bytes.yaml) against a recorded digest. The CreaToon table is
checked by meaning only: its header carries the FAP units in mm, floats measured from the face,
whose last digits may differ between machines.
"""

from __future__ import annotations

import csv
import fnmatch
import hashlib
import io
import json
import os
import re
import shutil
import struct
from collections import namedtuple
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).parent
GRAPH = HERE / "data" / "graphs" / "demo_short.yaml"
GOLDEN = HERE / "data" / "golden"
FPS = 25.0  # the synthetic take's frame rate, which every exporter writes

#: float32 keeps 24 bits: 1e-5 mm on a face within 200 mm of the origin; written in cm (FBX, USD)
#: and read back as float64, a point is within this of the store's mm
FLOAT32_MM = 1e-3
#: the FBX rigs key their channels with float32 curves (degrees, cm, percent), and ufbx evaluates
#: them in float64: the played points are within this of our own evaluation
FBX_KEYS_MM = 1e-3
#: the skinned rig approximates the mesh (a least-squares fit of the landmark joints' motion):
#: docs/exports.md gives about 2 mm RMS on a speaking face, and at its first frame it is at rest
SKIN_RMS_MM = 2.0
#: weights are written with 6 decimals (Live Link), landmarks and confidence with 4
SIX_DECIMALS = 0.5e-6 + 1e-12
FOUR_DECIMALS = 0.5e-4 + 1e-9
#: the skin's weights are doubles: a vertex's sum to 1 within this
WEIGHT_SUM = 1e-9
#: VRML coordinates have 9 significant digits, which give float32 back exactly; its colours are
#: 0-255 written as c / 255 with 6 decimals, which times 255 and rounded give the bytes back
VRML_EXACT = 0
CM_PER_MM = 0.1  # the FBX files' unit


# ------------------------------------------------------------------ the store, as the checks read it

RaggedField = namedtuple("RaggedField", "name dtype shape")


def frames(store, node: str, port: str) -> np.ndarray:
    """A per-frame output over the whole take, float64 where it is float."""
    n = store.root[f"nodes/{node}/{port}"].shape[0]
    a = store.read_frames(node, port, range(n))
    return a.astype(np.float64) if a.dtype.kind == "f" else a


def ragged(store, node: str, port: str, frame: int, fields: tuple[RaggedField, ...]) -> dict:
    """One frame of a ragged output (a mesh per frame)."""
    return store.read_ragged(node, port, range(frame, frame + 1), fields)[0]


SCAN_FIELDS = (RaggedField("vertices", "float32", (3,)), RaggedField("faces", "int32", (3,)),
               RaggedField("rgb", "uint8", (3,)))
COLOUR_FIELDS = (RaggedField("rgb", "uint8", (3,)),)


def posed(local: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """Points [F, V, 3] in the head's frame moved by the head poses [F, 4, 4]."""
    return np.einsum("fij,fvj->fvi", poses[:, :3, :3], local) + poses[:, None, :3, 3]


def remade(store) -> np.ndarray:
    """The solve's rig played: its neutral plus the weighted shapes, posed, per frame (mm)."""
    shapes = store.read_static("solve", "shapes")
    w = frames(store, "solve", "weights")
    local = shapes["neutral"].astype(np.float64)[None] + np.tensordot(w, shapes["deltas"].astype(np.float64), axes=1)
    return posed(local, frames(store, "solve", "pose"))


def gaps(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """|a - b|, 0 where both are NaN (no value in the file where the store has none), NaN where one is."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    return np.where(np.isnan(a) & np.isnan(b), 0.0, np.abs(a - b))


def worst(a: np.ndarray, b: np.ndarray) -> float:
    """The largest gap; NaN where one side has a value the other has not."""
    return float(gaps(a, b).max())


def differs(path: Path, what: str, got, want, tolerance: float) -> list[str]:
    """A problem naming the file where ``got`` and ``want`` differ in shape or by more than the tolerance."""
    got, want = np.asarray(got, np.float64), np.asarray(want, np.float64)
    if got.shape != want.shape:
        return [f"{path}: {what}: shape {got.shape}, the store's {want.shape}"]
    if got.size and not worst(got, want) <= tolerance:  # a NaN read back is no match either
        at = np.unravel_index(np.argmax(np.nan_to_num(gaps(got, want), nan=np.inf)), got.shape)
        return [f"{path}: {what}: {worst(got, want):.3g} from the store at {tuple(int(i) for i in at)} "
                f"(tolerance {tolerance:g})"]
    return []


def unequal(path: Path, what: str, got, want) -> list[str]:
    return [] if got == want else [f"{path}: {what}: {got!r}, expected {want!r}"]


# ------------------------------------------------------------------ FBX (ufbx)

def fbx_surface(path: Path, store) -> list[str]:
    """Triangles and per-corner UVs as ufbx reads them, against conform.topology."""
    from dcs_export import readback
    topo = store.read_static("conform", "topology")
    got = readback.ufbx_mesh(path)
    out = differs(path, "triangles", got["faces"], topo["faces"], 0)
    if got["uv"] is None:
        return out + [f"{path}: no UVs"]
    return out + differs(path, "UVs", got["uv"], topo["uv"][topo["faces_uv"]], 1e-6)


def skinned_fbx(path: Path, store) -> list[str]:
    """The skinned rig (fbx): played by ufbx at several frames against smooth.output, at rest at
    the first frame; every vertex's skin weights sum to 1; its textures are the files of textures/
    (the export.texture node's folder, shared with usd), one a tile, the first frame's."""
    from dcs_export import readback
    mesh = frames(store, "smooth", "output")
    pick = [0, len(mesh) // 2, len(mesh) - 1]
    info, got = readback.ufbx_positions(path, [f / FPS for f in pick])
    out = unequal(path, "frame rate", info["fps"], FPS) + unequal(path, "metres a unit", info["unit_m"], 0.01)
    out += unequal(path, "skin deformers", len(info["skins"]), 1)
    got_mm = got / CM_PER_MM
    out += differs(path, "the rest frame's points", got_mm[0], mesh[0], FBX_KEYS_MM)
    for k, f in enumerate(pick):
        rms = float(np.sqrt(np.mean(np.sum((got_mm[k] - mesh[f]) ** 2, axis=1))))
        if rms > SKIN_RMS_MM:
            out.append(f"{path}: frame {f}: the skin plays {rms:.2f} mm RMS from the mesh (tolerance {SKIN_RMS_MM})")
    total = np.zeros(len(mesh[0]))
    for vertices, weights in readback.ufbx_skin_weights(path).values():
        np.add.at(total, vertices, weights)
    out += differs(path, "each vertex's skin weights' sum", total, np.ones_like(total), WEIGHT_SUM)
    tiles = store.read_static("texture", "info")["tiles"]
    named = [material["diffuse"] for material in readback.ufbx_materials(path)]
    out += unequal(path, "textures named", named, [f"textures/texture.{t}.000000.png" for t in tiles])
    out += [f"{path}: names texture {t}, which is not a file" for t in named if not (path.parent / t).is_file()]
    return out + fbx_surface(path, store)


def blendshape_fbx(path: Path, store) -> list[str]:
    """The blend-shape rig (rig_fbx): a channel per solved shape, named by it, and played by ufbx at
    several frames: the solve's neutral plus weights times shapes, posed by the solve's pose."""
    from dcs_export import readback
    want = remade(store)
    pick = [0, len(want) // 2, len(want) - 1]
    info, got = readback.ufbx_positions(path, [f / FPS for f in pick])
    names = readback.ufbx_mesh(path)["channels"]
    out = unequal(path, "channels", names, list(store.labels("solve", "weights")))
    out += unequal(path, "frame rate", info["fps"], FPS)
    return out + differs(path, "the played points", got / CM_PER_MM, want[pick], FBX_KEYS_MM) + fbx_surface(path, store)


# ------------------------------------------------------------------ USD (pxr)

def usd_mesh(path: Path, store) -> list[str]:
    """The mesh sequence (usd): points at every frame against smooth.output in the stage's units,
    triangles and UVs against conform.topology, and the texture files it names those of textures/
    (each tile's every frame), on disk."""
    from dcs_export import readback
    mesh = frames(store, "smooth", "output")
    info, points = readback.usd_points(path, "/dcsflow/usd", list(range(len(mesh))))
    out = unequal(path, "frame rate", info["fps"], FPS) + unequal(path, "time range", info["range"], (0.0, len(mesh) - 1.0))
    mm = points * info["meters_per_unit"] * 1000.0
    out += differs(path, "points", mm, mesh, FLOAT32_MM)
    surface = readback.usd_surface(path, "/dcsflow/usd")
    topo = store.read_static("conform", "topology")
    out += differs(path, "triangles", surface["faces"], topo["faces"], 0)
    out += differs(path, "UVs", surface["uv"], topo["uv"][topo["faces_uv"]], 1e-6)
    tiles = store.read_static("texture", "info")["tiles"]
    out += unequal(path, "texture files named", sorted(Path(os.path.relpath(t, path.parent)).as_posix() for t in surface["textures"]),
                   sorted(f"textures/texture.{t}.{f:06d}.png" for t in tiles for f in range(len(mesh))))
    return out + [f"{path}: names texture {t}, which is not a file" for t in surface["textures"] if not t.is_file()]


def usdskel_rig(path: Path, store) -> list[str]:
    """The UsdSkel rig (rig_usd): blend shapes named by the solved shapes, their offsets and the
    rest points against solve.shapes, the weights' animation against solve.weights and the joint's
    against solve.pose, all in the stage's units."""
    from dcs_export import readback
    rig = readback.usdskel_rig(path)
    shapes = store.read_static("solve", "shapes")
    weights, poses = frames(store, "solve", "weights"), frames(store, "solve", "pose")
    names = list(store.labels("solve", "weights"))
    mm = rig["meters_per_unit"] * 1000.0
    out = unequal(path, "blend shapes", rig["names"], names) + unequal(path, "animated shapes", rig["order"], names)
    out += unequal(path, "frame rate", rig["fps"], FPS)
    out += unequal(path, "weight samples", rig["times"], [float(f) for f in range(len(weights))])
    out += differs(path, "rest points", rig["rest"] * mm, shapes["neutral"], FLOAT32_MM)
    out += differs(path, "shape offsets", rig["offsets"] * mm, shapes["deltas"], FLOAT32_MM)
    out += differs(path, "weights", rig["weights"], weights, 1e-7)
    joint = np.transpose(rig["joints"], (0, 2, 1))  # Gf's row-vector matrices as column-vector ones
    out += differs(path, "the head joint's rotation", joint[:, :3, :3], poses[:, :3, :3], 1e-6)
    return out + differs(path, "the head joint's translation", joint[:, :3, 3] * mm, poses[:, :3, 3], FLOAT32_MM)


# ------------------------------------------------------------------ PC2 (3ds Max point cache 2)

def read_pc2(path: Path) -> tuple[tuple, np.ndarray]:
    """Header (magic, version, points, first frame, frames between samples, samples) and samples
    [S, P, 3], from the published layout: a 32-byte little-endian header, then float32 x, y, z."""
    data = path.read_bytes()
    header = struct.unpack("<12siiffi", data[:32])
    samples, points = header[5], header[2]
    if len(data) != 32 + 12 * samples * points:
        return header, np.zeros((0, points, 3))
    return header, np.frombuffer(data, "<f4", offset=32).reshape(samples, points, 3)


def point_cache(path: Path, store) -> list[str]:
    """point_cache: every frame of smooth.output, in mm (the format records no unit)."""
    mesh = frames(store, "smooth", "output")
    header, samples = read_pc2(path)
    out = unequal(path, "header", header, (b"POINTCACHE2\0", 1, mesh.shape[1], 0.0, 1.0, len(mesh)))
    return out + differs(path, "points", samples, mesh, FLOAT32_MM)


# ------------------------------------------------------------------ VRML 2.0

def vrml_lists(text: str, field: str) -> list[np.ndarray]:
    """The numbers of each ``<field> [ ... ]`` list of a VRML file, in file order."""
    out, at = [], text.find(field)
    while at >= 0:
        end = at + len(field)
        after = text[end:end + 100]
        opening = end + len(after) - len(after.lstrip())  # the first character after the name's white space
        if (at == 0 or not text[at - 1].isalnum()) and text.startswith("[", opening):
            body = text[opening + 1:text.index("]", opening)]
            out.append(np.fromstring(body.replace(",", " "), sep=" "))
        at = text.find(field, end)
    return out


def vrml_model(path: Path, store) -> list[str]:
    """models/<frame>.wrl: the scan's vertices and triangles (scan.scan) and colour per vertex
    (coloured.colours, 0-255 as 0-1)."""
    frame = int(path.stem)
    scan = ragged(store, "scan", "scan", frame, SCAN_FIELDS)
    rgb = ragged(store, "coloured", "colours", frame, COLOUR_FIELDS)["rgb"]
    text = path.read_text()
    points, colours, index = vrml_lists(text, "point"), vrml_lists(text, "color"), vrml_lists(text, "coordIndex")
    if len(points) != 1 or len(colours) != 1 or len(index) != 1:
        return [f"{path}: {len(points)} point, {len(colours)} color and {len(index)} coordIndex lists, expected one each"]
    faces = index[0].reshape(-1, 4)
    out = differs(path, "face ends", faces[:, 3], np.full(len(faces), -1.0), 0)
    out += differs(path, "vertices", points[0].reshape(-1, 3).astype(np.float32), scan["vertices"], VRML_EXACT)
    out += differs(path, "faces", faces[:, :3], scan["faces"], 0)
    return out + differs(path, "colours", np.rint(colours[0].reshape(-1, 3) * 255.0), rgb, VRML_EXACT)


# ------------------------------------------------------------------ texture PNGs (Pillow)

def texture_png(path: Path, store) -> list[str]:
    """textures/texture.<tile>.<frame>.png (the export.texture node's, which fbx and usd name):
    that tile of that frame of texture.texture, pixel for pixel (PNG is lossless)."""
    from PIL import Image
    _, tile, frame, _ = path.name.split(".")
    tiles = store.read_static("texture", "info")["tiles"]
    want = store.read_frames("texture", "texture", range(int(frame), int(frame) + 1))[0][tiles.index(int(tile))]
    with Image.open(path) as image:
        got = np.asarray(image.convert("RGB"))
    return differs(path, "pixels", got, want, 0)


def texture_folder(path: Path, store) -> list[str]:
    """textures/texture.json: texture.info's tiles, size and colour space, and how the folder's
    files are named (the names the texture_png check reads)."""
    got, info = json.loads(path.read_text()), store.read_static("texture", "info")
    out = unequal(path, "tiles, size, colour space", [got.get(k) for k in ("tiles", "size", "colour_space")],
                  [info[k] for k in ("tiles", "size", "colour_space")])
    return out + unequal(path, "names", [got.get(k) for k in ("folder", "texture", "frame_digits", "mask")],
                         ["textures", "texture.<tile>.<frame>.png", 6, None])


# ------------------------------------------------------------------ landmarks, CSV and JSON

def landmark_values(store) -> tuple[list[str], np.ndarray, np.ndarray]:
    return (list(store.labels("landmarks", "landmarks")), frames(store, "landmarks", "landmarks"),
            frames(store, "landmarks", "confidence"))


def landmark_csv(path: Path, store) -> list[str]:
    """landmark_table.csv: a row per frame and landmark (frame, id, x, y, z in mm, confidence),
    against landmarks.landmarks and landmarks.confidence."""
    labels, xyz, conf = landmark_values(store)
    rows = list(csv.reader(io.StringIO(path.read_text())))
    out = unequal(path, "header", rows[0], ["frame", "landmark", "x_mm", "y_mm", "z_mm", "confidence"])
    body = rows[1:]
    want_keys = [[str(f), lab] for f in range(len(xyz)) for lab in labels]
    out += unequal(path, "frames and landmarks", [r[:2] for r in body], want_keys)
    if out:
        return out
    got = np.array([[float(c) if c else np.nan for c in r[2:]] for r in body]).reshape(len(xyz), len(labels), 4)
    out += unequal(path, "unknown positions", np.isnan(got[..., :3]).tolist(), np.isnan(xyz).tolist())
    out += differs(path, "positions", np.nan_to_num(got[..., :3]), np.nan_to_num(xyz), FOUR_DECIMALS)
    return out + differs(path, "confidence", got[..., 3], conf, FOUR_DECIMALS)


def landmark_json(path: Path, store) -> list[str]:
    """landmark_table.json: {labels, units, fps, frames, confidence}, against the same."""
    labels, xyz, conf = landmark_values(store)
    doc = json.loads(path.read_text())
    out = unequal(path, "labels", doc["labels"], labels) + unequal(path, "units", doc["units"], "mm")
    out += unequal(path, "fps", doc["fps"], FPS)
    got = np.array([[p if p is not None else [np.nan] * 3 for p in fr] for fr in doc["frames"]], np.float64)
    out += differs(path, "positions", np.nan_to_num(got), np.nan_to_num(xyz), FOUR_DECIMALS)
    return out + differs(path, "confidence", doc["confidence"], conf, FOUR_DECIMALS)


# ------------------------------------------------------------------ Live Link Face CSV

#: ARKit's 52 in Live Link Face's column order, as Epic publishes it, then the head's and eyes' angles
LIVE_LINK_SHAPES = """EyeBlinkLeft EyeLookDownLeft EyeLookInLeft EyeLookOutLeft EyeLookUpLeft EyeSquintLeft
    EyeWideLeft EyeBlinkRight EyeLookDownRight EyeLookInRight EyeLookOutRight EyeLookUpRight EyeSquintRight
    EyeWideRight JawForward JawRight JawLeft JawOpen MouthClose MouthFunnel MouthPucker MouthRight MouthLeft
    MouthSmileLeft MouthSmileRight MouthFrownLeft MouthFrownRight MouthDimpleLeft MouthDimpleRight
    MouthStretchLeft MouthStretchRight MouthRollLower MouthRollUpper MouthShrugLower MouthShrugUpper
    MouthPressLeft MouthPressRight MouthLowerDownLeft MouthLowerDownRight MouthUpperUpLeft MouthUpperUpRight
    BrowDownLeft BrowDownRight BrowInnerUp BrowOuterUpLeft BrowOuterUpRight CheekPuff CheekSquintLeft
    CheekSquintRight NoseSneerLeft NoseSneerRight TongueOut""".split()
LIVE_LINK_ANGLES = ["HeadYaw", "HeadPitch", "HeadRoll", "LeftEyeYaw", "LeftEyePitch", "LeftEyeRoll",
                    "RightEyeYaw", "RightEyePitch", "RightEyeRoll"]


def arkit_weights(names: list[str], w: np.ndarray) -> np.ndarray:
    """[F, 52] ARKit weights from the solved shapes', as docs/blendshapes.md maps them: names equal
    ignoring case and separators, ``_L``/``_R`` read as Left/Right; an ARKit shape split in two
    halves takes their mean; one no shape names is 0."""
    def key(name: str) -> str:
        return re.sub(r"_([LR])$", lambda m: "left" if m[1] == "L" else "right", name).lower().replace("_", "")
    column = {key(n): k for k, n in enumerate(names)}
    out = np.zeros((len(w), len(LIVE_LINK_SHAPES)))
    for j, name in enumerate(LIVE_LINK_SHAPES):
        k = key(name)
        if k in column:
            out[:, j] = w[:, column[k]]
        elif k + "left" in column and k + "right" in column:
            out[:, j] = 0.5 * (w[:, column[k + "left"]] + w[:, column[k + "right"]])
    return np.clip(out, 0.0, 1.0)


def live_link(path: Path, store) -> list[str]:
    """live_link.csv: Timecode (HH:MM:SS:FF.mmm from 00:00:00:00 at 25 fps), BlendShapeCount 61, the
    52 ARKit weights from solve.weights and the head's yaw, pitch, roll (radians) from solve.pose,
    R = Rz(roll) Ry(yaw) Rx(pitch); the eyes 0."""
    from scipy.spatial.transform import Rotation
    rows = list(csv.reader(io.StringIO(path.read_text())))
    w = frames(store, "solve", "weights")
    out = unequal(path, "header", rows[0], ["Timecode", "BlendShapeCount", *LIVE_LINK_SHAPES, *LIVE_LINK_ANGLES])
    out += unequal(path, "rows", len(rows) - 1, len(w))
    if out:
        return out
    body = rows[1:]
    out += unequal(path, "timecodes", [r[0] for r in body], [f"00:00:00:{f:02d}.000" for f in range(len(w))])
    out += unequal(path, "BlendShapeCount", {r[1] for r in body}, {"61"})
    values = np.array([r[2:] for r in body], np.float64)
    out += differs(path, "ARKit weights", values[:, :52], arkit_weights(list(store.labels("solve", "weights")), w),
                   SIX_DECIMALS)
    roll, yaw, pitch = Rotation.from_matrix(frames(store, "solve", "pose")[:, :3, :3]).as_euler("ZYX").T
    out += differs(path, "head yaw, pitch, roll", values[:, 52:55], np.stack([yaw, pitch, roll], 1), SIX_DECIMALS + 1e-9)
    return out + differs(path, "eye angles", values[:, 55:], np.zeros((len(w), 6)), 0)


# ------------------------------------------------------------------ FAPs: .fap file and CreaToon table

def read_fap(path: Path) -> tuple[list[str], np.ndarray, np.ndarray, list[int]]:
    """An ASCII .fap file as the MPEG-4 FAP players read it: the header's tokens (version, name, fps,
    frames), then per frame a line of 68 mask bits and a line of the frame number and the masked
    FAPs' values (this writer never sets FAPs 1 and 2): masks [F, 68], values [F, 68] (0 off the
    mask), frame numbers."""
    lines = [line.split() for line in path.read_text().splitlines() if line.strip() and not line.startswith("#")]
    masks, values, numbers = [], [], []
    for bits, row in zip(lines[1::2], lines[2::2]):
        mask = np.array([b == "1" for b in bits])
        frame = np.zeros(68, np.int64)
        frame[mask] = [int(v) for v in row[1:]] if len(row) - 1 == mask.sum() else -999_999
        masks.append(mask)
        values.append(frame)
        numbers.append(int(row[0]))
    return lines[0], np.array(masks), np.array(values), numbers


def fap_file(path: Path, store) -> list[str]:
    """fap_file.fap: version 2.1, 25 fps, a frame each of faps.faps, the encoder's mask (faps.fapu)
    on every frame, the values exactly."""
    faps = store.read_frames("faps", "faps", range(store.root["nodes/faps/faps"].shape[0]))
    mask = np.array(store.read_static("faps", "fapu")["mask"], bool)
    header, masks, values, numbers = read_fap(path)
    out = unequal(path, "header", [header[0], header[-2], header[-1]], ["2.1", "25", str(len(faps))])
    out += unequal(path, "frame numbers", numbers, list(range(len(faps))))
    out += unequal(path, "masks", masks.tolist(), np.broadcast_to(mask, faps.shape).tolist())
    return out + differs(path, "FAP values", values, np.where(mask, faps, 0), 0)


def creatoon_table(path: Path, store) -> list[str]:
    """creatoon.channels.csv: the JSON header (fps, frames, first frame, the FAP units in mm of
    faps.fapu, each channel's FAP, range), then per frame its number, time and each masked FAP's
    value of faps.faps exactly, and the head rotations (FAPs 48-50, 1e-5 rad) in degrees."""
    faps = store.read_frames("faps", "faps", range(store.root["nodes/faps/faps"].shape[0])).astype(np.int64)
    fapu = store.read_static("faps", "fapu")
    lines = path.read_text().splitlines()
    out = unequal(path, "first line", lines[0], "# dcsflow channel table 1")
    header = json.loads(lines[1][2:])
    out += unequal(path, "header", [header["fps"], header["frames"], header["first_frame"], header["fapu_mm"]],
                   [FPS, len(faps), 0, fapu["fapu"]])
    numbers = fapu["fap_numbers"]
    rotations = [n for n in (48, 49, 50) if n in numbers]
    channels = header["channels"]
    out += unequal(path, "channels' FAPs", [c["fap"] for c in channels], numbers + rotations)
    out += unequal(path, "channels' ranges", [(c["min"], c["max"]) for c in channels[:len(numbers)]],
                   [(int(faps[:, n - 1].min()), int(faps[:, n - 1].max())) for n in numbers])
    rows = list(csv.reader(io.StringIO("\n".join(lines[2:]))))
    out += unequal(path, "columns", rows[0], ["frame", "time_s"] + [c["name"] for c in channels])
    body = np.array(rows[1:], np.float64)
    out += unequal(path, "frame numbers", body[:, 0].tolist(), list(range(len(faps))))
    out += differs(path, "times", body[:, 1], np.arange(len(faps)) / FPS, 0.5e-6)
    out += differs(path, "FAP values", body[:, 2:2 + len(numbers)], faps[:, [n - 1 for n in numbers]], 0)
    degrees = np.rad2deg(faps[:, [n - 1 for n in rotations]] * 1e-5)
    return out + differs(path, "head rotations in degrees", body[:, 2 + len(numbers):], degrees, 0.5e-5 + 1e-9)


#: every file the demo exports, by its path in the output folder, and the check that claims it
CHECKS = {
    "fbx.fbx": skinned_fbx,
    "rig_fbx.fbx": blendshape_fbx,
    "usd.usdc": usd_mesh,
    "rig_usd.usdc": usdskel_rig,
    "point_cache.pc2": point_cache,
    "models/*.wrl": vrml_model,
    "textures/texture.*.png": texture_png,
    "textures/texture.json": texture_folder,
    "landmark_table.csv": landmark_csv,
    "landmark_table.json": landmark_json,
    "live_link.csv": live_link,
    "fap_file.fap": fap_file,
    "creatoon.channels.csv": creatoon_table,
}


def claims(name: str) -> list[str]:
    """The patterns of CHECKS that claim a file (by its path in the output folder)."""
    return [pattern for pattern in CHECKS if fnmatch.fnmatchcase(name, pattern)]


# ------------------------------------------------------------------ the demo's run

def run_demo(tmp: Path, options: list[str] = ()) -> Path:
    """The demo graph run into <tmp>/demo.dcs and <tmp>/out (with ``options``): the output folder."""
    from dcsflow import main
    assert main(["run", str(GRAPH), "--store", str(tmp / "demo.dcs"), "--out", str(tmp / "out"), *options]) == 0
    return tmp / "out"


def exported_bytes(out: Path) -> dict[str, str]:
    """sha256 of every file of an output folder, by its path in it."""
    return {str(p.relative_to(out)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(out.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory):
    """(tmp folder, output folder, the store opened read-only) of one run of the demo graph."""
    from dcsflow import Store
    tmp = tmp_path_factory.mktemp("demo")
    out = run_demo(tmp)
    return tmp, out, Store.open(str(tmp / "demo.dcs"), "r")


def test_every_exported_file_is_claimed_by_one_check(demo_run):
    """A file no check claims (a new exporter's) fails: each export gets a check of its meaning."""
    _, out, _ = demo_run
    names = [str(p.relative_to(out)) for p in sorted(out.rglob("*")) if p.is_file()]
    assert len(names) > 25
    assert [n for n in names if "_textures/" in n] == []  # fbx and usd name textures/, writing no PNGs of their own
    assert [(n, claims(n)) for n in names if len(claims(n)) != 1] == []
    assert [pattern for pattern in CHECKS if not any(fnmatch.fnmatchcase(n, pattern) for n in names)] == []


@pytest.mark.parametrize("pattern", list(CHECKS))
def test_each_export_holds_what_the_store_holds(demo_run, pattern):
    """Every file the pattern claims, read back independently, against the store arrays it was
    written from, within the tolerances stated above."""
    _, out, store = demo_run
    files = [p for p in sorted(out.rglob("*")) if p.is_file() and fnmatch.fnmatchcase(str(p.relative_to(out)), pattern)]
    assert files
    assert [problem for path in files for problem in CHECKS[pattern](path, store)] == []


def moved_pc2_vertex(copy: Path) -> None:
    """Vertex 100's x at the third sample, 10 times the tolerance further."""
    data = copy.read_bytes()
    points = struct.unpack("<i", data[16:20])[0]
    at = 32 + 12 * (2 * points + 100)
    (x,) = struct.unpack("<f", data[at:at + 4])
    copy.write_bytes(data[:at] + struct.pack("<f", x + 10 * FLOAT32_MM) + data[at + 4:])


def changed_live_link_weight(copy: Path) -> None:
    """JawOpen at the fourth frame 10 times the tolerance higher."""
    rows = list(csv.reader(io.StringIO(copy.read_text())))
    column = rows[0].index("JawOpen")
    rows[4][column] = f"{float(rows[4][column]) + 10 * SIX_DECIMALS:.6f}"
    text = io.StringIO()
    csv.writer(text, lineterminator="\n").writerows(rows)
    copy.write_text(text.getvalue())


def changed_fap_value(copy: Path) -> None:
    """The last value of the second frame one FAP unit off (FAPs are integers: the tolerance is 0)."""
    lines = copy.read_text().split("\n")
    row = lines[4].split()
    row[-1] = str(int(row[-1]) + 1)
    lines[4] = " ".join(row)
    copy.write_text("\n".join(lines))


def moved_usd_point(copy: Path) -> None:
    """Point 100 of frame 3 moved along x by 10 times the tolerance, in the stage's units."""
    from pxr import Usd, UsdGeom, Vt
    stage = Usd.Stage.Open(str(copy))
    attr = UsdGeom.Mesh(stage.GetPrimAtPath("/dcsflow/usd")).GetPointsAttr()
    points = np.array(attr.Get(3.0))
    points[100, 0] += 10 * FLOAT32_MM / (UsdGeom.GetStageMetersPerUnit(stage) * 1000.0)
    attr.Set(Vt.Vec3fArray.FromNumpy(points.astype(np.float32)), 3.0)
    stage.GetRootLayer().Save()


def changed_landmark(copy: Path) -> None:
    """The first landmark's x at frame 0, 10 times the tolerance off."""
    lines = copy.read_text().split("\n")
    cells = lines[1].split(",")
    cells[2] = f"{float(cells[2]) + 10 * FOUR_DECIMALS:.4f}"
    lines[1] = ",".join(cells)
    copy.write_text("\n".join(lines))


def tampered_copy(out: Path, name: str, tmp: Path, change) -> Path:
    """A copy in ``tmp`` of an export of the output folder's top level (and of the textures it
    names, textures/), changed in place by ``change(copy)``."""
    copy = tmp / name
    shutil.copyfile(out / name, copy)
    if not (tmp / "textures").is_dir():
        shutil.copytree(out / "textures", tmp / "textures")
    change(copy)
    return copy


@pytest.mark.parametrize("name, change", [("point_cache.pc2", moved_pc2_vertex),
                                          ("usd.usdc", moved_usd_point),
                                          ("live_link.csv", changed_live_link_weight),
                                          ("fap_file.fap", changed_fap_value),
                                          ("landmark_table.csv", changed_landmark)])
def test_an_export_changed_beyond_its_tolerance_fails_its_check(demo_run, tmp_path, name, change):
    _, out, store = demo_run
    (pattern,) = claims(name)
    assert CHECKS[pattern](out / name, store) == []
    copy = tampered_copy(out, name, tmp_path, change)
    problems = CHECKS[pattern](copy, store)
    assert problems and all(str(copy) in p for p in problems), problems


def fap_file_bytes(tmp: Path) -> dict[str, str]:
    """The digests of what tests/data/golden/fap_bytes.yaml exports, run in ``tmp``."""
    from dcsflow import main
    graph = GOLDEN / "fap_bytes.yaml"
    assert main(["run", str(graph), "--store", str(tmp / "fap.dcs"), "--out", str(tmp / "out")]) == 0
    return exported_bytes(tmp / "out")


def test_the_fap_file_written_again_is_the_recorded_bytes(tmp_path):
    """Integers in, integers out: a .fap file read (fap.read) and written (export.fap) gives the
    same bytes on every machine, recorded in tests/data/golden/fap_bytes.json (a change meant to
    alter them records them anew: ``python tests/test_demo_exports.py``)."""
    assert fap_file_bytes(tmp_path) == json.loads((GOLDEN / "fap_bytes.json").read_text())


def test_plot_trajectory_of_the_demo(demo_run, capsys):
    """`dcsflow plot trajectory` on the demo's filter: a PNG, and a clear error for a vertex it has not."""
    from dcsflow import main
    tmp, _, _ = demo_run
    out = tmp / "lip.png"
    assert main(["plot", "trajectory", str(tmp / "demo.dcs"), "--node", "smooth", "--vertex", "5523", "-o", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 5_000
    assert main(["plot", "trajectory", str(tmp / "demo.dcs"), "--node", "smooth", "--vertex", "99999"]) == 2
    assert "99999" in capsys.readouterr().err



@pytest.mark.slow
def test_the_demo_on_dask_gives_the_serial_runs_bytes(demo_run):
    """The demo graph on two Dask workers: the serial run's store, array for array, and its
    exports, file for file."""
    from conftest import store_arrays
    tmp, out, _ = demo_run
    assert exported_bytes(run_demo(tmp / "dask", ["--executor", "dask", "--workers", "2"])) == exported_bytes(out)
    a, b = store_arrays(tmp / "demo.dcs"), store_arrays(tmp / "dask" / "demo.dcs")
    assert a.keys() == b.keys() and len(a) > 10
    assert [k for k in a if not np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind == "f")] == []


@pytest.mark.slow
def test_an_edit_rerun_gives_what_a_clean_run_gives(demo_run, capsys):
    """A touch-up at frame 3, run on the demo's store (landmarks.retrack re-tracks a few frames,
    the conformer, texture, filter and solve compute only the frames that changed), gives the
    store and the exports, byte for byte, of a clean run of a store whose journal holds the same
    edit: computing some frames of an item gives what computing all of them gives."""
    from conftest import store_arrays
    from dcsflow import Journal, Store, main
    tmp, _, _ = demo_run
    shutil.copytree(tmp / "demo.dcs", tmp / "inc.dcs")
    shutil.copytree(tmp / "out", tmp / "inc")
    st = Store.open(str(tmp / "inc.dcs"), "r")
    i = list(st.labels("landmarks", "landmarks")).index("2.1")
    xyz = st.read_frames("landmarks", "landmarks", range(3, 4))[0][i].astype(float) + [0.3, 0.0, 0.0]
    for store in ("inc.dcs", "clean.dcs"):
        Journal(Store.create_or_open(str(tmp / store), 25).engine_dir).set("landmarks", 3, "2.1", xyz.tolist())
    capsys.readouterr()
    pngs = {p: p.stat().st_mtime_ns for p in (tmp / "inc").rglob("texture.*.png")}
    assert main(["run", str(GRAPH), "--store", str(tmp / "inc.dcs"), "--out", str(tmp / "inc"), "--json"]) == 0
    partial = {n: s["partial"] for n, s in json.loads(capsys.readouterr().out)["nodes"].items() if s.get("partial")}
    assert {"faps", "conform", "texture"} <= set(partial), partial  # the filter's halo reaches all 6 frames
    assert main(["run", str(GRAPH), "--store", str(tmp / "clean.dcs"), "--out", str(tmp / "clean")]) == 0
    inc, clean = store_arrays(tmp / "inc.dcs"), store_arrays(tmp / "clean.dcs")
    assert inc.keys() == clean.keys()
    differ = [k for k in inc if not np.array_equal(inc[k], clean[k], equal_nan=inc[k].dtype.kind == "f")]
    assert not differ, differ
    files = {d: {str(p.relative_to(tmp / d)): p.read_bytes() for p in (tmp / d).rglob("*") if p.is_file()}
             for d in ("inc", "clean")}
    assert files["inc"].keys() == files["clean"].keys()
    assert [n for n in files["inc"] if files["inc"][n] != files["clean"][n]] == []
    before = store_arrays(tmp / "demo.dcs")
    assert not np.array_equal(inc["nodes/landmarks/landmarks"], before["nodes/landmarks/landmarks"])
    # the exporters wrote again only the texture PNGs of the frames whose texture changed
    changed = {f for f in range(len(inc["nodes/texture/texture"]))
               if not np.array_equal(inc["nodes/texture/texture"][f], before["nodes/texture/texture"][f])}
    assert changed and len(changed) < len(inc["nodes/texture/texture"]) and pngs, changed
    for png, mtime in pngs.items():
        assert (png.stat().st_mtime_ns == mtime) == (int(png.name.split(".")[2]) not in changed), png


if __name__ == "__main__":
    import tempfile
    with tempfile.TemporaryDirectory() as tmp:
        (GOLDEN / "fap_bytes.json").write_text(json.dumps(fap_file_bytes(Path(tmp)), indent=1, sort_keys=True) + "\n")
    print(f"wrote {GOLDEN / 'fap_bytes.json'}")


def test_a_value_read_back_as_nan_is_no_match():
    """NaN where the store has a number fails any tolerance; NaN where the store has none too matches."""
    path = Path("x.pc2")
    assert differs(path, "points", [np.nan, 1.0], [0.0, 1.0], 1e-3)
    assert differs(path, "points", [0.0, 1.0], [np.nan, 1.0], 1e-3)
    assert not differs(path, "points", [np.nan, 1.0], [np.nan, 1.0], 1e-3)
