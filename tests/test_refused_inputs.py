"""Paths and stores that are refused: a FIFO, a device or a folder where a file is meant (a graph
file, an ``extends:``, a path param, a take's frames, calibration, videos and models), an image
whose header claims more than it is worth decoding, a PLY file whose body does not hold what its
header claims, a store location that holds something else, and a bucket that does not exist.
Each is bad input named in the message, at once: exit 2 (exit 1 where a node meets it while it
runs, naming the camera and frame), no traceback, and a store that was there opens as before with
its journal unchanged."""

from __future__ import annotations

import contextlib
import json
import os
import resource
import signal
import struct
import time
import zlib

import cv2
import numpy as np
import pytest

from dcsflow.engine import cli
from dcsflow.engine.folder import folder_at
from dcsflow.engine.journal import Journal
from dcsflow.engine.store import Store
from dcsflow.face import meshio
from dcs_capture import imagefile
from dcs_stereo.pair import unpaired
from conftest import write_graph

RAMP = """\
dcsflow: 1
frame_chunk: 10
nodes:
  - {id: src, type: debug.ramp, params: {frames: 20, width: 3}}
"""
W, H = 64, 48


@contextlib.contextmanager
def within(seconds: float = 2.0):
    """The block done within ``seconds`` of wall time: a block that waits longer (on a FIFO)
    fails with TimeoutError instead of hanging the suite."""
    def expired(*_):
        raise TimeoutError(f"still waiting after {seconds} s")
    old = signal.signal(signal.SIGALRM, expired)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    started = time.monotonic()
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
    assert time.monotonic() - started < seconds


def refused(capsys, *args: str, code: int = 2) -> str:
    """stderr of a CLI call that exits ``code`` within 2 s, without a traceback."""
    with within():
        got = cli.main([str(a) for a in args])
    err = capsys.readouterr().err
    assert got == code and "Traceback" not in err, err
    return err


@pytest.fixture
def fifo(tmp_path):
    def make(name: str):
        path = tmp_path / name
        path.parent.mkdir(parents=True, exist_ok=True)
        os.mkfifo(path)
        return path
    return make


@pytest.fixture
def kept_store(tmp_path, capsys):
    """A store a run made, with an edit in its journal: (location, journal bytes)."""
    location = tmp_path / "kept.dcs"
    assert cli.main(["run", str(write_graph(tmp_path, RAMP, "ramp.yaml")), "--store", str(location),
                     "--out", str(tmp_path / "o")]) == 0
    Journal(Store.open(str(location)).engine_dir).set("debug", 3, "y", [9.0, 9.0, 9.0])
    capsys.readouterr()
    return location, (location / "_dcsflow" / "journal.jsonl").read_bytes()


def assert_kept(kept_store) -> None:
    location, journal = kept_store
    assert (location / "_dcsflow" / "journal.jsonl").read_bytes() == journal
    assert Store.open(str(location), "r").frame_chunk == 10


# ---------------------------------------------------------------------------- graph files

def test_a_graph_file_that_is_a_fifo_or_a_device_is_refused_unread(fifo, tmp_path, capsys, kept_store):
    pipe = fifo("pipe.yaml")
    for graph, kind in ((pipe, "is a FIFO (named pipe), not a regular file"),
                        ("/dev/zero", "is a character device, not a regular file"),
                        (tmp_path, "is a folder, not a regular file")):
        for command in (["validate", graph], ["run", graph, "--store", kept_store[0]]):
            err = refused(capsys, *command)
            assert f"{graph}: the graph file {kind}" in err, err
    link = tmp_path / "link.yaml"
    link.symlink_to(pipe)
    assert "the graph file links to a FIFO (named pipe)" in refused(capsys, "validate", link)
    assert_kept(kept_store)


@pytest.mark.parametrize("target, kind", [("pipe.yaml", "a FIFO (named pipe)"), ("/dev/zero", "a character device"),
                                          ("sub", "a folder")])
def test_extends_naming_a_fifo_a_device_or_a_folder_names_the_overlays_line(target, kind, fifo, tmp_path, capsys,
                                                                            kept_store):
    fifo("pipe.yaml")
    (tmp_path / "sub").mkdir()
    over = write_graph(tmp_path, f"dcsflow: 1\nextends: {target}\noverride:\n  src: {{params: {{frames: 5}}}}\n",
                       "over.yaml")
    for command in (["validate", over], ["run", over, "--store", kept_store[0]], ["status", over, "--store",
                                                                                 kept_store[0]]):
        err = refused(capsys, *command)
        assert f"{over}:2: extends {tmp_path / target}, which is {kind}, not a regular file" in err, err
    assert_kept(kept_store)


# ---------------------------------------------------------------------------- a take folder

def camera(name: str, x: float) -> dict:
    return {"name": name, "pod": int(name[3]), "role": name.split(".")[1], "width": W, "height": H, "K": [[80, 0, W / 2], [0, 80, H / 2], [0, 0, 1]],
            "R": [[1, 0, 0], [0, 1, 0], [0, 0, 1]], "t": [x, 0, 0], "dist": [0, 0, 0, 0, 0]}


@pytest.fixture
def take(tmp_path):
    """A take folder of one pod, two frames a camera."""
    folder = tmp_path / "take"
    folder.mkdir()
    (folder / "calibration.json").write_text(json.dumps(
        {"units": "mm", "cameras": [camera("pod0.left", 0.0), camera("pod0.right", -60.0)]}))
    rng = np.random.default_rng(0)
    for name in ("pod0.left", "pod0.right"):
        (folder / name).mkdir()
        for f in range(2):
            cv2.imwrite(str(folder / name / f"{f:06d}.png"), rng.integers(0, 255, (H, W), np.uint8))
    return folder


def capture(tmp_path, folder, extra: str = ""):
    return write_graph(tmp_path, "dcsflow: 1\nframe_chunk: 2\nnodes:\n"
                       f"  - {{id: src, type: capture.images, params: {{folder: {folder}{extra}}}}}\n", "cap.yaml")


def test_the_take_reads_as_it_is(take, tmp_path, capsys):
    assert cli.main(["run", str(capture(tmp_path, take)), "--store", str(tmp_path / "t.dcs"),
                     "--out", str(tmp_path / "o")]) == 0, capsys.readouterr().err


def test_a_path_param_naming_a_fifo_or_a_device_names_the_line_and_param(take, fifo, tmp_path, capsys):
    pipe = fifo("calib.json")
    (tmp_path / "link.json").symlink_to(pipe)
    for extra, said in ((", calibration: calib.json", "param 'calibration' = 'calib.json': is a FIFO (named pipe), "
                                                      "not a regular file or a folder"),
                        (", calibration: link.json", "param 'calibration' = 'link.json': links to a FIFO"),
                        (", calibration: /dev/zero", "param 'calibration' = '/dev/zero': is a character device, not a "
                                                     "regular file or a folder")):
        g = capture(tmp_path, take, extra)
        for command in (["validate", g], ["run", g, "--store", tmp_path / "t.dcs"]):
            err = refused(capsys, *command)
            assert f"{g}:4: node 'src': {said}" in err, err
    assert not (tmp_path / "t.dcs").exists()


def test_a_take_whose_frame_calibration_or_video_is_a_fifo_is_refused(take, fifo, tmp_path, capsys):
    frame = take / "pod0.left" / "000002.png"
    os.mkfifo(frame)
    err = refused(capsys, "run", capture(tmp_path, take), "--store", tmp_path / "t.dcs")
    assert f"{frame}: is a FIFO (named pipe), not a regular file" in err and "node 'src'" in err, err
    frame.unlink()
    (take / "calibration.json").unlink()
    os.mkfifo(take / "calibration.json")
    err = refused(capsys, "run", capture(tmp_path, take), "--store", tmp_path / "t.dcs")
    assert f"{take / 'calibration.json'}: is a FIFO (named pipe), not a regular file" in err, err
    video = fifo("video/pod0.left.avi")
    (tmp_path / "video" / "calibration.json").write_text(json.dumps({"units": "mm", "cameras": [camera("pod0.left", 0)]}))
    g = write_graph(tmp_path, "dcsflow: 1\nnodes:\n  - {id: src, type: capture.video, params: {folder: video}}\n")
    assert f"{video}: is a FIFO (named pipe), not a regular file" in refused(capsys, "run", g, "--store",
                                                                             tmp_path / "t.dcs")
    assert not (tmp_path / "t.dcs").exists()


def test_a_take_folder_that_is_a_file_is_refused(tmp_path, capsys):
    (tmp_path / "take").write_text("not a folder")
    err = refused(capsys, "run", capture(tmp_path, tmp_path / "take"), "--store", tmp_path / "t.dcs")
    assert f"{tmp_path / 'take'}: is a regular file, not a folder" in err, err


def png_claiming(path, width: int, height: int) -> None:
    """A small PNG whose IHDR claims ``width`` x ``height`` (the CRC mended to match)."""
    cv2.imwrite(str(path), np.zeros((H, W), np.uint8))
    data = bytearray(path.read_bytes())
    data[16:24] = struct.pack(">II", width, height)
    data[29:33] = struct.pack(">I", zlib.crc32(bytes(data[12:29])))
    path.write_bytes(bytes(data) + b"\0" * 900_000)


def test_a_png_claiming_30000_by_30000_is_refused_before_decoding(take, tmp_path, capsys):
    png_claiming(take / "pod0.right" / "000001.png", 30000, 30000)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    err = refused(capsys, "run", capture(tmp_path, take), "--store", tmp_path / "t.dcs", code=1)
    assert (f"camera pod0.right frame 1: cannot read {take / 'pod0.right' / '000001.png'}: its header says "
            "30000x30000 pixels; an image is 1 to 134,217,728 pixels") in err, err
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - peak < 200_000  # kB: nothing near 900 MB decoded
    png_claiming(take / "pod0.right" / "000001.png", 640, 480)  # a size within the limit, not the calibration's
    err = refused(capsys, "run", capture(tmp_path, take), "--store", tmp_path / "t.dcs", code=1)
    assert "camera pod0.right frame 1:" in err and "000001.png is 640x480, the calibration says 64x48" in err, err
    assert cli.main(["status", str(capture(tmp_path, take)), "--store", str(tmp_path / "t.dcs"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["src"]["stale"] == 1  # the failed chunk is not complete


def test_a_cameras_first_image_that_cannot_run_is_refused_before_the_run(take, tmp_path, capsys):
    """Frame 0's header is read when the graph is planned: a take whose camera cannot run is bad
    input (exit 2), refused within a second or two, and no store is made."""
    png_claiming(take / "pod0.right" / "000000.png", 30000, 30000)
    err = refused(capsys, "validate", capture(tmp_path, take))
    assert (f"camera pod0.right frame 0: cannot read {take / 'pod0.right' / '000000.png'}: its header says "
            "30000x30000 pixels") in err, err
    png_claiming(take / "pod0.right" / "000000.png", 640, 480)
    err = refused(capsys, "run", capture(tmp_path, take), "--store", tmp_path / "t.dcs")
    assert "camera pod0.right frame 0:" in err and "000000.png is 640x480, the calibration says 64x48" in err, err
    assert not (tmp_path / "t.dcs").exists()


@pytest.mark.parametrize("suffix, shape", [(s, (H, W)) for s in (".png", ".jpg", ".bmp", ".pgm", ".pbm", ".tif", ".pam")]
                         + [(s, (300, 1001, 3)) for s in (".png", ".jpg", ".bmp", ".ppm", ".tif", ".pam")])
def test_every_format_read_says_its_size_from_the_header(suffix, shape, tmp_path):
    path = tmp_path / f"i{suffix}"
    assert cv2.imwrite(str(path), np.random.default_rng(1).integers(0, 255, shape, np.uint8))
    data, size = imagefile.read_checked(path)
    assert size == (shape[1], shape[0])
    assert np.array_equal(imagefile.decode(data, path), cv2.imread(str(path), cv2.IMREAD_UNCHANGED))


def test_an_image_without_a_readable_header_or_past_the_limit_is_refused(tmp_path, fifo):
    (tmp_path / "x.png").write_bytes(b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR")  # cut short
    (tmp_path / "y.jpg").write_bytes(b"\xff\xd8\xff\xd9")  # no frame header
    for path, why in ((tmp_path / "x.png", "not an image whose size can be read"),
                      (tmp_path / "y.jpg", "not an image whose size can be read"),
                      (fifo("z.png"), "is a FIFO (named pipe), not a regular file")):
        with within(), pytest.raises(imagefile.ImageFileError) as e:
            imagefile.read_image(path)
        assert str(e.value).startswith(f"{path}: ") and why in e.value.why
    big = tmp_path / "big.bmp"
    cv2.imwrite(str(big), np.zeros((4, 4), np.uint8))
    data = bytearray(big.read_bytes())
    data[18:26] = struct.pack("<ii", 20000, -20000)
    big.write_bytes(bytes(data))
    with pytest.raises(imagefile.ImageFileError, match="its header says 20000x20000 pixels"):
        imagefile.read_image(big)


def test_calibrate_refuses_a_fifo_frame_and_a_fifo_board(take, tmp_path, capsys):
    (take / "board.json").write_text(json.dumps({"squares": [8, 6]}))
    os.mkfifo(take / "pod0.left" / "000002.png")
    err = refused(capsys, "calibrate", take, "-o", tmp_path / "c.json")
    assert f"{take / 'pod0.left' / '000002.png'}: is a FIFO (named pipe), not a regular file" in err, err
    (take / "pod0.left" / "000002.png").unlink()
    os.mkfifo(tmp_path / "board.json")
    err = refused(capsys, "calibrate", take, "-o", tmp_path / "c.json", "--board", tmp_path / "board.json")
    assert f"{tmp_path / 'board.json'}: is a FIFO (named pipe), not a regular file" in err, err
    assert not (tmp_path / "c.json").exists()


def test_a_pod_without_its_right_camera_is_named_in_the_stereo_warning():
    calib = {"cameras": [camera("pod0.left", 0), camera("pod0.right", -60), camera("pod1.left", 100)]}
    assert unpaired(calib) == ["pod 1 has a left camera and no right one"]


# ---------------------------------------------------------------------------- models

PLY = "ply\nformat ascii 1.0\nelement vertex {v}\nproperty float x\nproperty float y\nproperty float z\n" \
      "element face {f}\nproperty list uchar int vertex_indices\nend_header\n"
BODY = "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"


@pytest.mark.parametrize("v, f, said", [(4, 1, "the header claims 4 'vertex' (line 3), 1 'face' (line 7): 5 lines "
                                                "of records, and the body after end_header holds 4"),
                                        (2, 1, "the header claims 2 'vertex' (line 3), 1 'face' (line 7): 3 lines "
                                               "of records, and the body after end_header holds 4")])
def test_a_ply_whose_body_does_not_hold_what_its_header_claims_names_the_line(v, f, said, tmp_path):
    path = tmp_path / "m.ply"
    path.write_text(PLY.format(v=v, f=f) + BODY)
    with pytest.raises(meshio.MeshReadError) as e:
        meshio.read(path)
    assert str(e.value) == f"{path}:3: {said}"


def test_a_binary_ply_cut_short_or_with_bytes_after_names_the_element(tmp_path):
    head = PLY.replace("ascii", "binary_little_endian").format(v=3, f=1).encode()
    body = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], "<f4").tobytes() + bytes([3]) + np.array([0, 1, 2], "<i4").tobytes()
    path = tmp_path / "b.ply"
    path.write_bytes(head + body[:-4])
    with pytest.raises(meshio.MeshReadError, match=r"b\.ply:7: the header claims 1 'face' records, and the body ends"):
        meshio.read(path)
    path.write_bytes(head + body + b"\0" * 12)
    with pytest.raises(meshio.MeshReadError, match=r"b\.ply:7: .* and 12 bytes follow the last of them"):
        meshio.read(path)


def test_a_model_that_is_a_fifo_or_a_device_is_refused(fifo, tmp_path, capsys):
    pipe = fifo("models/000000.ply")
    with within(), pytest.raises(meshio.MeshReadError, match="is a FIFO"):
        meshio.read(pipe)
    with within(), pytest.raises(meshio.MeshReadError, match="/dev/zero: is a character device"):
        meshio.read("/dev/zero")
    g = write_graph(tmp_path, "dcsflow: 1\nnodes:\n  - {id: scan, type: capture.models, params: {folder: models}}\n")
    assert f"{pipe}: is a FIFO (named pipe), not a regular file" in refused(capsys, "run", g, "--store",
                                                                            tmp_path / "t.dcs")


# ---------------------------------------------------------------------------- stores

def test_a_store_path_that_is_a_file_is_refused_by_run_status_and_gc(fifo, tmp_path, capsys):
    g = write_graph(tmp_path, RAMP)
    for location, said in ((tmp_path / "afile", "is a regular file, not a store folder"),
                           (tmp_path / "afile" / "x.dcs", "cannot use this path (Not a directory)"),
                           (fifo("pipe.dcs"), "is a FIFO (named pipe), not a store folder"),
                           ("/dev/zero", "is a character device, not a store folder")):
        (tmp_path / "afile").write_text("a production's notes")
        for command in (["run", g, "--store", location, "--out", tmp_path / "o"], ["status", g, "--store", location],
                        ["gc", location]):
            err = refused(capsys, *command)
            assert f"store {location}: {said}" in err, err
        assert (tmp_path / "afile").read_text() == "a production's notes"
    assert not (tmp_path / "o").exists()


def test_a_missing_bucket_is_refused_by_run_status_and_gc(s3, tmp_path, capsys):
    g = write_graph(tmp_path, RAMP)
    folder_at(s3.url("warm")).names()  # the object store's client imported and connected, as a CLI call's own
    url = "s3://no-such-bucket/take.dcs"
    for command in (["run", g, "--store", url, "--out", tmp_path / "o"], ["status", g, "--store", url], ["gc", url]):
        err = refused(capsys, *command)
        assert f"store {url}: the bucket 'no-such-bucket' does not exist" in err, err
    obj = s3.url("afile.dcs")  # an object where the store would be
    parent, name = obj.rsplit("/", 1)
    folder_at(parent).write(name, b"an object")
    for command in (["run", g, "--store", obj, "--out", tmp_path / "o"], ["status", g, "--store", obj], ["gc", obj]):
        assert f"store {obj}: is a file, not a store folder" in refused(capsys, *command)
    assert folder_at(parent).read(name) == b"an object"


def test_a_broken_link_among_a_folders_frames_is_refused_naming_it(tmp_path):
    from dcsflow import RefusedPath, regular_files
    (tmp_path / "000000.png").write_bytes(b"")
    (tmp_path / "000001.png").symlink_to(tmp_path / "gone.png")
    with pytest.raises(RefusedPath, match="000001.png: is a symlink to nothing"):
        regular_files(tmp_path, (".png",))
