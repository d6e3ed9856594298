"""export.alembic, read back two ways: by Blender's own Alembic importer (the bpy package, in its
own environment: one call for the module) and by a small reader of the Ogawa container of the
test's own (the layout as the Alembic library's AbcCoreOgawa reads it: the archive's groups, the
object and property headers, the time samplings, the samples), both against the store."""

import json
import struct
import subprocess

import numpy as np
import pytest
import zarr

from dcsflow.engine import cli
from conftest import ROOT, blender_python, run, write_graph

FRAMES, FPS = 20, 30.0
CHECK = (0, 17, 19)  # the performance is still before frame 16: two checked frames move
GRAPH = f"""\
dcsflow: 1
nodes:
  - {{id: performance, type: synthetic.performance, params: {{frames: {FRAMES}, fps: {FPS}, expression_seed: 2}}}}
  - {{id: faps, type: fap.encode, inputs: {{landmarks: performance.landmarks}}, truth: [landmarks]}}
  - id: take
    type: export.alembic
    inputs: {{mesh: performance.mesh, topology: performance.topology, pose: faps.pose}}
"""
TO_BLENDER = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], float)  # Alembic's Y up to Blender's Z up
DATA_BIT = 1 << 63


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    py = blender_python()
    tmp = tmp_path_factory.mktemp("alembic")
    assert run(write_graph(tmp, GRAPH), tmp / "a.dcs", tmp / "out") == 0
    root = zarr.open_group(str(tmp / "a.dcs"), mode="r")
    path = tmp / "out" / "take.abc"
    done = subprocess.run([str(py), str(ROOT / "tests" / "blender" / "read_alembic.py"), str(path), str(FPS),
                           ",".join(map(str, CHECK)), str(tmp / "blender.json")], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    blender = json.loads((tmp / "blender.json").read_text()), dict(np.load(tmp / "blender.npz"))
    return path, root, blender


def _smooth_normals(points: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """[V, 3] unit vertex normals: the faces' normals weighted by their angle at the vertex."""
    p = points[faces]
    face_normals = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    face_normals /= np.linalg.norm(face_normals, axis=1, keepdims=True)
    normals = np.zeros_like(points)
    for k in range(3):
        e1, e2 = p[:, (k + 1) % 3] - p[:, k], p[:, (k + 2) % 3] - p[:, k]
        cos = (e1 * e2).sum(1) / np.linalg.norm(e1, axis=1) / np.linalg.norm(e2, axis=1)
        np.add.at(normals, faces[:, k], face_normals * np.arccos(np.clip(cos, -1, 1))[:, None])
    return normals / np.linalg.norm(normals, axis=1, keepdims=True)


def test_blender_imports_the_mesh_its_uvs_normals_and_the_head_pose(exported):
    _, root, (report, arrays) = exported
    mesh = root["nodes/performance/mesh"][list(CHECK)].astype(np.float64)
    faces = root["nodes/performance/topology/faces"][...]
    assert report["vertices"] == 11248 and report["faces"] == len(faces)
    assert report["meshes"] == ["take"] and report["empties"] == ["take_head"]
    assert report["scene_range"] == [0, FRAMES - 1] and "MESH_SEQUENCE_CACHE" in report["modifiers"]
    assert len(report["uv_layers"]) == 1 and report["custom_normals"]
    # units mm (the default, as the store), Blender's axes
    assert np.abs(arrays["points"] - mesh @ TO_BLENDER.T).max() <= 1e-4
    assert np.abs(arrays["points"][2] - arrays["points"][0]).max() > 0.1  # the frames differ
    for got, points in zip(arrays["normals"], mesh):
        expect = _smooth_normals(points, faces)[arrays["corner_vertices"]] @ TO_BLENDER.T
        assert (got * expect).sum(1).min() > 0.9999
    swap = np.eye(4)
    swap[:3, :3] = TO_BLENDER
    pose = root["nodes/faps/pose"][list(CHECK)]
    assert np.abs(arrays["empties"][:, 0] - swap @ pose @ swap.T).max() <= 1e-4
    uv = root["nodes/performance/topology/uv"][...][root["nodes/performance/topology/faces_uv"][...].ravel()]
    assert min(np.abs(uv - report["uv"][0]).max(axis=1)) <= 1e-6  # the first corner's UV is one of the head's


class Ogawa:
    """Ogawa: "Ogawa", a frozen byte 0xff, a version, the root group's offset; a group is a count
    and its children's offsets (the top bit set for data), data a size and its bytes."""

    def __init__(self, raw: bytes):
        assert raw[:5] == b"Ogawa" and raw[5] == 0xFF, raw[:8]
        self.raw, self.root = raw, struct.unpack_from("<Q", raw, 8)[0]

    def children(self, ref: int) -> list[int]:
        if ref == 0:
            return []
        n = struct.unpack_from("<Q", self.raw, ref)[0]
        return list(struct.unpack_from(f"<{n}Q", self.raw, ref + 8))

    def data(self, ref: int) -> bytes:
        at = ref & ~DATA_BIT
        return b"" if at == 0 else self.raw[at + 8:at + 8 + struct.unpack_from("<Q", self.raw, at)[0]]


def _uint(buf: bytes, pos: int, hint: int) -> tuple[int, int]:
    size = (1, 2, 4)[hint]
    return int.from_bytes(buf[pos:pos + size], "little"), pos + size


def _property_headers(buf: bytes) -> list[dict]:
    """A compound's property headers: the info word's bit fields, then the sample counts, the time
    sampling and the name in the info's size hint (metadata skipped)."""
    pos, out = 0, []
    while pos < len(buf):
        info = struct.unpack_from("<I", buf, pos)[0]
        pos += 4
        head, hint = {"kind": ("compound", "scalar", "array", "array")[info & 3]}, (info >> 2) & 3
        if head["kind"] != "compound":
            head["samples"], pos = _uint(buf, pos, hint)
            if info & 0x200:
                head["first"], pos = _uint(buf, pos, hint)
                head["last"], pos = _uint(buf, pos, hint)
            elif info & 0x800:
                head["first"] = head["last"] = 0
            else:
                head["first"], head["last"] = 1, head["samples"] - 1
            head["time_sampling"] = 0
            if info & 0x100:
                head["time_sampling"], pos = _uint(buf, pos, hint)
        n, pos = _uint(buf, pos, hint)
        head["name"] = buf[pos:pos + n].decode()
        pos += n
        if (info >> 20) & 0xFF == 0xFF:
            n, pos = _uint(buf, pos, hint)
            pos += n
        out.append(head)
    return out


def _object_names(buf: bytes) -> list[str]:
    """A group's object headers (less their two trailing digests): name, metadata index or inline."""
    buf, pos, names = buf[:-32], 0, []
    while pos < len(buf):
        n = struct.unpack_from("<I", buf, pos)[0]
        names.append(buf[pos + 4:pos + 4 + n].decode())
        pos += 4 + n + 1
        if buf[pos - 1] == 0xFF:
            pos += 4 + struct.unpack_from("<I", buf, pos)[0]
    return names


def _objects(o: Ogawa, group: int, path: str = "") -> dict[str, int]:
    """Every object's path and its properties' group (an object's first child; its last, the headers)."""
    kids = o.children(group)
    out = {path or "/": kids[0]}
    for name, child in zip(_object_names(o.data(kids[-1])), kids[1:-1]):
        out |= _objects(o, child, f"{path}/{name}")
    return out


def _properties(o: Ogawa, group: int) -> dict[str, tuple[dict, int]]:
    kids = o.children(group)
    return {h["name"]: (h, kids[i]) for i, h in enumerate(_property_headers(o.data(kids[-1])))}


def _sample(o: Ogawa, head: dict, group: int, index: int, dtype: str, per_sample: int) -> np.ndarray:
    """Sample ``index`` of a property: only the changed ones are stored (the first, then first..last
    changed); a value is its 16-byte digest and the data; an array's children alternate with dims."""
    stored = 0 if index < head["first"] or head["last"] == 0 else min(index, head["last"]) - head["first"] + 1
    return np.frombuffer(o.data(o.children(group)[per_sample * stored])[16:], dtype)


def test_the_ogawa_container_holds_every_frame_at_the_take_rate(exported):
    path, root, _ = exported
    o = Ogawa(path.read_bytes())
    archive = o.children(o.root)
    samplings, buf, pos = [], o.data(archive[4]), 0
    while pos < len(buf):
        _, per_cycle, n = struct.unpack_from("<IdI", buf, pos)
        samplings.append((per_cycle, struct.unpack_from(f"<{n}d", buf, pos + 16)))
        pos += 16 + 8 * n
    objects = _objects(o, archive[2])
    assert {"/take", "/take/take", "/take_head"} <= set(objects), objects
    geom = _properties(o, _properties(o, objects["/take/take"])[".geom"][1])
    head, group = geom["P"]
    assert head["kind"] == "array" and head["samples"] == FRAMES
    per_cycle, (start,) = samplings[head["time_sampling"]]
    assert per_cycle == pytest.approx(1 / FPS, rel=1e-12) and start == 0.0
    mesh = root["nodes/performance/mesh"][...]
    faces = root["nodes/performance/topology/faces"][...]
    corners = _sample(o, *geom[".faceIndices"], 0, "<i4", 2)
    assert len(corners) == faces.size and set(corners[:3]) == set(faces[0])
    for f in (0, FRAMES - 1):  # Y up and mm, as the store: float32 written as read
        assert np.array_equal(_sample(o, head, group, f, "<f4", 2).reshape(-1, 3), mesh[f])
    normals = _sample(o, *geom["N"], FRAMES - 1, "<f4", 2).reshape(-1, 3)
    expect = _smooth_normals(mesh[-1].astype(np.float64), faces)[corners]
    assert len(normals) == faces.size and (normals * expect).sum(1).min() > 0.9999
    assert {".vals", ".indices"} <= set(_properties(o, geom["uv"][1]))
    xform = _properties(o, _properties(o, objects["/take_head"])[".xform"][1])
    matrix = _sample(o, *xform[".vals"], FRAMES - 1, "<f8", 1).reshape(4, 4)  # row vectors: the transpose
    assert np.abs(matrix.T - root["nodes/faps/pose"][FRAMES - 1]).max() <= 1e-4


def test_without_blenders_python_the_node_names_what_to_install(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("DCSFLOW_BLENDER_PYTHON", str(tmp_path / "no-such-python"))
    g = write_graph(tmp_path, GRAPH)
    capsys.readouterr()
    assert cli.main(["run", str(g), "--store", str(tmp_path / "s.dcs"), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "export.alembic" in err and "bpy" in err and "tests/blender/requirements.txt" in err, err
    assert "Traceback" not in err and not (tmp_path / "out" / "take.abc").exists()
