"""MPEG-4 FAPs: the encoder against the synthetic truth, .fap files, decoding onto other faces."""

import json

import numpy as np
import pytest
import zarr

from dcsflow.engine import cli
from dcsflow.face import fap, fapfile, landmarks, mpeg4
from conftest import REPO_DATA, write_graph

FAP_FILES = REPO_DATA / "fap-files"

TAKE = """\
dcsflow: 1
nodes:
  - id: a
    type: synthetic.performance
    params: {{frames: {frames}, identity_seed: 3, expression_seed: 1}}
  - id: b
    type: synthetic.performance
    params: {{frames: 2, identity_seed: 11, identity_sigma: 1.2}}
  - id: encode
    type: fap.encode
    inputs: {{landmarks: a.landmarks}}
    truth: [landmarks]
  - id: fapfile
    type: export.fap
    inputs: {{faps: encode.faps, fapu: encode.fapu}}
  - id: on_a
    type: fap.decode
    inputs: {{faps: encode.faps, face: a.fapu}}
  - id: on_b
    type: fap.decode
    inputs: {{faps: encode.faps, face: b.fapu}}
"""


@pytest.fixture(scope="module")
def fap_take(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("fap")
    g = write_graph(tmp, TAKE.format(frames=250))
    assert cli.main(["run", str(g), "--store", str(tmp / "t.dcs"), "--out", str(tmp / "out")]) == 0
    return tmp, zarr.open_group(str(tmp / "t.dcs"), mode="r")


def translational(mask):
    m = np.asarray(mask, bool).copy()
    m[47:50] = False
    return m


def test_true_landmarks_give_the_reference_faps(fap_take):
    _, root = fap_take
    mask = np.array(root["nodes/encode/fapu"].attrs["value"]["mask"], bool)
    got, ref = root["nodes/encode/faps"][...], root["nodes/a/faps"][...]
    m = translational(mask)
    within = np.abs(got[:, m] - ref[:, m]) <= 1
    assert within.mean() >= 0.99, within.mean()
    rot_err_deg = np.rad2deg(np.abs(got[:, 47:50] - ref[:, 47:50]) * mpeg4.ANGLE_UNIT)
    assert rot_err_deg.max() <= 0.05
    # the take moves: the test would be empty if every FAP stayed 0
    assert np.abs(ref[:, 2]).max() > 300 and np.abs(ref[:, 47:50]).max() > np.deg2rad(5) / 1e-5
    # the estimated head pose is the true one
    assert np.abs(root["nodes/encode/pose"][...] - root["nodes/a/pose"][...]).max() < 1e-3


def test_the_mask_is_what_the_landmark_set_supports(fap_take):
    _, root = fap_take
    numbers = root["nodes/encode/fapu"].attrs["value"]["fap_numbers"]
    assert set(numbers) == set(range(3, 23)) | set(range(31, 39)) | {48, 49, 50} | set(range(51, 69))
    faps = root["nodes/encode/faps"][...]
    off = np.ones(68, bool)
    off[np.array(numbers) - 1] = False
    assert not faps[:, off].any()  # masked-off FAPs are never filled


def test_fapu_are_measured_on_the_neutral_frame(fap_take):
    _, root = fap_take
    units = root["nodes/encode/fapu"].attrs["value"]["fapu"]
    # plausible adult face, mm / 1024
    assert 20 < units["MW"] * 1024 < 70 and 50 < units["ES"] * 1024 < 75 and 12 < units["MNS"] * 1024 < 30
    assert 30 < units["ENS"] * 1024 < 60 and 5 < units["IRISD"] * 1024 < 15 and units["AU"] == 1e-5


def test_export_fap_reads_back_identically(fap_take):
    tmp, root = fap_take
    stream = fapfile.read(tmp / "out" / "fapfile.fap")
    assert len(stream) == 250 and stream.fps == 25.0
    assert np.array_equal(stream.faps, root["nodes/encode/faps"][...])
    assert np.array_equal(stream.mask[0], np.array(root["nodes/encode/fapu"].attrs["value"]["mask"], bool))


def _local(root, node, pose_node):
    """Landmarks with the head pose removed: [F, L, 3] in the neutral face's head frame."""
    face = root[f"nodes/{pose_node}/fapu"].attrs["value"]
    lm = root[f"nodes/{node}/landmarks"][...].astype(np.float64)
    pose = root[f"nodes/{node}/pose"][...]
    back = np.einsum("fji,flj->fli", pose[:, :3, :3], lm - pose[:, None, :3, 3])
    return (back - np.array(face["pivot"])) @ np.array(face["axes"]).T, face


def test_decoding_onto_the_same_face_gives_its_motion_back(fap_take):
    _, root = fap_take
    truth, face = _local(root, "a", "a")
    decoded, _ = _local(root, "on_a", "a")
    lmset = landmarks.LandmarkSet.from_ids(face["labels"])
    checked = 0
    for f in mpeg4.faps():
        if not face["mask"][f.number - 1] or not f.translational:
            continue
        i, ax = lmset.index(f.feature_point), f.axis_index
        want = truth[:, i, ax] - face["local"][i][ax]
        if not f.bidirectional:  # a unidirectional FAP holds only motion its positive way
            want = f.sign * np.maximum(f.sign * want, 0.0)
        err = np.abs(decoded[:, i, ax] - face["local"][i][ax] - want)
        assert err.max() <= 0.5 * face["fapu"][f.fapu] + 1e-3, f.name
        checked += 1
    assert checked == 46


def test_decoding_onto_another_face_scales_by_its_units(fap_take):
    _, root = fap_take
    a_local, a_face = _local(root, "a", "a")
    b_local, b_face = _local(root, "on_b", "b")
    assert not np.allclose(a_face["fapu"]["MW"], b_face["fapu"]["MW"], rtol=0.02)  # a different face
    lmset = landmarks.LandmarkSet.from_ids(a_face["labels"])
    a0, b0 = np.array(a_face["local"]), np.array(b_face["local"])
    for f in mpeg4.faps():
        if not a_face["mask"][f.number - 1] or not f.translational:
            continue
        i, ax = lmset.index(f.feature_point), f.axis_index
        ratio = b_face["fapu"][f.fapu] / a_face["fapu"][f.fapu]
        want = a_local[:, i, ax] - a0[i, ax]
        if not f.bidirectional:
            want = f.sign * np.maximum(f.sign * want, 0.0)
        want = want * ratio
        got = b_local[:, i, ax] - b0[i, ax]
        assert np.abs(got - want).max() <= 0.5 * b_face["fapu"][f.fapu] + 1e-3, f.name
    # the head turns the same way on both faces, in each face's own head frame
    turn = {}
    for node, face in (("on_a", a_face), ("on_b", b_face)):
        axes = np.array(face["axes"])
        turn[node] = axes @ root[f"nodes/{node}/pose"][:, :3, :3] @ axes.T
    assert np.allclose(turn["on_a"], turn["on_b"], atol=1e-9)


# ------------------------------------------------------------------------------ .fap files

FILES = {  # frames, FAPs set in the first frame's mask, version, fps
    "xface_joy.fap": (108, 42, "2.1", 25.0), "xface_anger.fap": (108, 48, "2.1", 25.0),
    "xface_fear.fap": (107, 50, "2.1", 25.0), "brows_69_entry_masks.fap": (13, 6, "2.1", 25.0),
    "viseme_as_one_integer.fap": (5, 1, "2.1", 25.0), "head_turn_tabs_v2.fap": (40, 66, "2.0", 5.0),
    "smile_10fps.fap": (20, 18, "2.1", 10.0), "blink_frames_from_1.fap": (12, 8, "2.0", 2.0),
}


@pytest.mark.parametrize("name", sorted(FILES))
def test_every_fap_file_parses(name, tmp_path):
    path = FAP_FILES / name
    frames, first_mask, version, fps = FILES[name]
    s = fapfile.read(path)
    assert len(s) == frames == s.declared_frames
    assert int(s.mask[0].sum()) == first_mask and s.version == version and s.fps == fps
    # round trip: what the writer writes reads back the same (FAPs 1 and 2 are not written)
    back = fapfile.read(fapfile.write(tmp_path / "x.fap", s))
    low = s.mask.copy()
    low[:, :2] = False
    assert np.array_equal(back.mask, low) and np.array_equal(back.faps, np.where(low, s.faps, 0))


def test_fap_file_dialects():
    tabs = fapfile.read(FAP_FILES / "head_turn_tabs_v2.fap")  # VREng's: tab separated, CRLF, version 2.0
    assert tabs.faps[0, 3] == 13 and tabs.faps[0, 47] == 3835 and tabs.faps[10, 48] == 20000
    assert tabs.name == "head turn"
    eyes = fapfile.read(FAP_FILES / "blink_frames_from_1.fap")
    assert list(eyes.frame_numbers[:3]) == [1, 2, 3] and list(eyes.faps[3, 18:22]) == [1000, 1000, 250, 250]
    brows = fapfile.read(FAP_FILES / "brows_69_entry_masks.fap")  # Greta's: 69-entry masks
    assert list(brows.faps[6, 30:36]) == [220, 220, 160, 160, 90, 90] and brows.name == "raised brows"
    visemes = fapfile.read(FAP_FILES / "viseme_as_one_integer.fap")  # Greta's: the viseme as one integer
    assert [visemes.high_level[f] for f in range(5)] == [{1: [v]} for v in (0, 1, 4, 9, 0)]
    assert not visemes.faps.any()
    xface = fapfile.read(FAP_FILES / "xface_joy.fap")
    assert xface.name.startswith("C:\\Users")  # a name with a path in it


@pytest.mark.parametrize("text, line, words", [
    ("2.1 x 25 1\n" + "1 " * 67 + "\n0" + " 1" * 65 + "\n", 2, "68 entries"),
    ("2.1 x 25 1\n" + "0 0 " + "1 " * 66 + "\n0 1 2 3\n", 3, "4 values"),
    ("2.1 x 25 1\n" + "0 0 " + "2 " * 66 + "\n0\n", 2, "other values"),
    ("2.1 x 25 1\n" + "0 0 1" + " 0" * 65 + "\n0 abc\n", 3, "not a number"),
    ("2.1 x 25 1\n" + "0 0 1" + " 0" * 65 + "\n", 2, "without its value line"),
    ("2.1 x 25 1\n" + "0 0 1" + " 0" * 65 + "\n0 inf\n", 3, "'inf' is not a finite number"),
    ("2.1 x 25 1\n" + "0 0 1" + " 0" * 65 + "\n0 1e20\n", 3, "value 1e20 is out of range"),
    ("2.1 x 25 1\n" + "0 0 1" + " 0" * 65 + "\n-3 12\n", 3, "the frame number -3 is negative"),
    ("2.1 x nan 1\n" + "0 0 1" + " 0" * 65 + "\n0 12\n", 1, "the frame rate: 'nan' is not a finite number"),
    ("2.1 x -25 1\n" + "0 0 1" + " 0" * 65 + "\n0 12\n", 1, "the frame rate -25 must be above 0"),
    ("2.1 x 25 -4\n" + "0 0 1" + " 0" * 65 + "\n0 12\n", 1, "the frame count -4 is negative"),
])
def test_a_bad_fap_file_names_its_line(tmp_path, text, line, words):
    p = tmp_path / "bad.fap"
    p.write_text(text)
    with pytest.raises(fapfile.FapFileError, match=rf"bad.fap:{line}: .*{words}"):
        fapfile.read(p)


# ------------------------------------------------------------------------------ bad landmarks

def _neutral_landmarks():
    from dcsflow.face import ict
    lmset = landmarks.load_set()
    return landmarks.load_placement().positions(lmset, ict.load().neutral), lmset


def test_nan_on_the_neutral_frame_names_the_frame_and_points():
    x, lmset = _neutral_landmarks()
    x[lmset.index("10.9")] = np.nan
    with pytest.raises(fap.FapError, match=r"frame 0: landmarks \['10.9'\] are missing"):
        fap.neutral_face(x, lmset)
    x, _ = _neutral_landmarks()
    x[lmset.index("8.3")] = np.nan
    with pytest.raises(fap.FapError, match=r"frame 0: landmarks \['8.3'\]"):
        fap.neutral_face(x, lmset)


def test_collinear_rigid_landmarks_are_refused():
    x, lmset = _neutral_landmarks()
    rigid = lmset.indices(fap.RIGID)
    t = np.linspace(0, 1, len(rigid))[:, None]
    x[rigid] = x[rigid[0]] + t * [100.0, 0.0, 0.0]
    with pytest.raises(fap.FapError, match="collinear"):
        fap.neutral_face(x, lmset)


def test_a_frame_losing_its_ear_points_is_named():
    x, lmset = _neutral_landmarks()
    neutral = fap.neutral_face(x, lmset)
    frames = np.repeat(x[None], 5, axis=0)
    frames[3, lmset.index("10.4")] = np.nan
    with pytest.raises(fap.FapError, match=r"frame 13: landmarks \['10.4'\] are missing"):
        fap.encode(frames, neutral, lmset, first_frame=10)


def test_landmarks_without_ears_are_refused_before_running(tmp_path, capsys):
    from dcs_fap.encode import Encode
    from dcsflow import FrameSpec, SpecError
    ids = ("3.7", "3.8", "3.11", "3.12", "8.3", "8.4")
    with pytest.raises(SpecError, match=r"no \['10.1', '10.3'"):
        Encode().specs({"neutral_frame": 0, "landmark_set": None},
                       {"landmarks": FrameSpec(10, (6, 3), "float32", labels=ids)}, None)
    (tmp_path / "set.yaml").write_text(json.dumps({"name": "no-ears", "points": [{"id": i} for i in ids]}))
    bad = write_graph(tmp_path, """\
dcsflow: 1
nodes:
  - id: p
    type: synthetic.performance
    params: {frames: 2, landmark_set: set.yaml, landmark_placement: place.yaml}
""", "bad.yaml")
    (tmp_path / "place.yaml").write_text(json.dumps({"vertices": {"3.7": 1, "3.8": 2, "3.11": 3, "3.12": 4,
                                                                  "8.3": 5, "8.4": 6}}))
    assert cli.main(["validate", str(bad)]) == 2
    assert "ear points" in capsys.readouterr().err


# ------------------------------------------------------------------------------ rate and mask kept

def test_a_files_rate_and_mask_reach_every_exporter(tmp_path):
    """A 5 fps file with 66 FAPs: written again directly, and decoded onto a face and encoded
    again, both files keep 5 fps and the 66 FAPs; the landmarks' JSON says 5 fps; param fps still
    overrides."""
    src = FAP_FILES / "head_turn_tabs_v2.fap"
    g = write_graph(tmp_path, f"""\
dcsflow: 1
nodes:
  - {{id: read, type: fap.read, params: {{path: {src}}}}}
  - {{id: face, type: synthetic.performance, params: {{frames: 2}}}}
  - {{id: again, type: export.fap, inputs: {{faps: read.faps, mask: read.mask}}}}
  - {{id: decoded, type: fap.decode, inputs: {{faps: read.faps, face: face.fapu}}}}
  - {{id: table, type: export.landmarks, inputs: {{landmarks: decoded.landmarks}}}}
  - {{id: encoded, type: fap.encode, inputs: {{landmarks: decoded.landmarks}}}}
  - {{id: round_trip, type: export.fap, inputs: {{faps: encoded.faps, fapu: encoded.fapu, mask: read.mask}}}}
  - {{id: at_ten, type: export.fap, inputs: {{faps: read.faps}}, params: {{fps: 10}}}}
""")
    assert cli.main(["run", str(g), "--store", str(tmp_path / "r.dcs"), "--out", str(tmp_path / "o")]) == 0
    original = fapfile.read(src)
    for name in ("again", "round_trip"):
        got = fapfile.read(tmp_path / "o" / f"{name}.fap")
        assert got.fps == 5.0 and got.mask.any(axis=0).sum() == 66, name
        assert np.array_equal(got.mask.any(axis=0), original.mask.any(axis=0)), name
    assert json.loads((tmp_path / "o" / "table.json").read_text())["fps"] == 5.0
    assert fapfile.read(tmp_path / "o" / "at_ten.fap").fps == 10.0


# ------------------------------------------------------------------------------ editing FAPs

EDIT = """\
dcsflow: 1
nodes:
  - id: src
    type: fap.read
    params: {{path: {path}}}
  - id: edit
    type: {type}
    params: {params}
    inputs: {{faps: src.faps}}
"""


def _edit(tmp_path, type_, params):
    src = FAP_FILES / "xface_joy.fap"
    g = write_graph(tmp_path, EDIT.format(path=src, type=type_, params=json.dumps(params)))
    assert cli.main(["run", str(g), "--store", str(tmp_path / "e.dcs"), "--out", str(tmp_path / "o")]) == 0
    root = zarr.open_group(str(tmp_path / "e.dcs"), mode="r")
    return root["nodes/src/faps"][...].astype(np.int64), root["nodes/edit/faps"][...].astype(np.int64)


def test_exaggerate_by_group_and_by_fap(tmp_path):
    src, out = _edit(tmp_path, "fap.exaggerate", {"gain": 1.0, "groups": {"eyebrows": 2.0}, "faps": {"open_jaw": 0.5}})
    assert src[:, 2].min() < 0  # Xface writes a slightly closed jaw: the gain keeps it
    brows = slice(30, 38)
    assert np.array_equal(out[:, brows], 2 * src[:, brows])
    assert np.array_equal(out[:, 2], np.rint(0.5 * src[:, 2]))
    others = np.ones(68, bool)
    others[30:38] = others[2] = False
    assert np.array_equal(out[:, others], src[:, others])


def test_retime_speed_and_warp(tmp_path):
    src, out = _edit(tmp_path, "fap.retime", {"speed": 2.0})
    assert len(out) == 54 and np.array_equal(out, src[::2])
    src, out = _edit(tmp_path, "fap.retime", {"keys": [[0, 0], [200, 107]]})  # slowed to 201 frames
    assert len(out) == 201 and np.array_equal(out[0], src[0]) and np.array_equal(out[-1], src[-1])
    t = 100 * 107 / 200
    want = np.rint(src[int(t)] * (1 - (t % 1)) + src[int(t) + 1] * (t % 1))
    assert np.array_equal(out[100], want)


# ------------------------------------------------------------------------------ the preview

@pytest.mark.parametrize("name", sorted(FILES))
def test_preview_plays_every_file(name, tmp_path, capsys):
    import cv2
    path = FAP_FILES / name
    assert cli.main(["preview", str(path), "-o", str(tmp_path / "frames")]) == 0
    frames = sorted((tmp_path / "frames").glob("*.png"))
    assert len(frames) == FILES[name][0]
    img = cv2.imread(str(frames[-1]))
    assert img.shape == (360, 720, 3) and (img > 100).mean() > 0.005  # outlines drawn


def test_preview_writes_mp4_and_gif_and_moves(tmp_path):
    import cv2
    path = FAP_FILES / "xface_joy.fap"
    assert cli.main(["preview", str(path), "-o", str(tmp_path / "joy.mp4")]) == 0
    video = cv2.VideoCapture(str(tmp_path / "joy.mp4"))
    assert int(video.get(cv2.CAP_PROP_FRAME_COUNT)) == 108
    assert cli.main(["preview", str(path), "-o", str(tmp_path / "joy.gif"), "--fps", "10"]) == 0
    assert (tmp_path / "joy.gif").stat().st_size > 10_000
    frames = tmp_path / "png"
    assert cli.main(["preview", str(path), "-o", str(frames)]) == 0
    first, middle = cv2.imread(str(frames / "000000.png")), cv2.imread(str(frames / "000060.png"))
    assert np.abs(first.astype(int) - middle.astype(int)).sum() > 0  # the face moves


@pytest.mark.parametrize("turn", [(49, 1.2), (49, -1.2), (48, 0.6), (50, 0.9)])
def test_preview_keeps_a_turning_head_in_every_view(tmp_path, turn):
    """The head turns from rest to a large yaw (either way), pitch or roll over 20 frames: in every
    frame both views show the whole face, inside the panel, at the take's one scale."""
    import cv2
    from dcs_fap import preview
    number, radians = turn
    faps = np.zeros((20, 68))
    faps[:, number - 1] = np.linspace(0.0, radians, 20) / 1e-5  # head rotation FAPs are in 1e-5 rad
    lmset, neutral = preview.ict_face()
    neutral.mask[number - 1] = True
    out = preview.render(faps, tmp_path / "frames", face=(lmset, neutral))
    for f in (0, 10, 19):
        img = cv2.imread(str(out / f"{f:06d}.png"))
        for k in range(2):
            panel = img[30:330, k * 360:(k + 1) * 360]  # caption and view label aside
            ys, xs = np.nonzero(panel.max(axis=2) > 100)
            assert len(xs) > 300, (turn, f, k)
            assert xs.min() > 4 and xs.max() < 355 and ys.min() > 2 and ys.max() < 297, (turn, f, k)


@pytest.mark.parametrize("text, line", [("2.1 x 25 1\n1 1 1\n0 1\n", 2),
                                        ("2.1 x nan 1\n" + "0 0 1" + " 0" * 65 + "\n0 12\n", 1),
                                        ("2.1 x 25 1\n" + "0 0 1" + " 0" * 65 + "\n0 1e20\n", 3)])
def test_preview_of_a_bad_file_is_exit_2(tmp_path, capsys, text, line):
    bad = tmp_path / "bad.fap"
    bad.write_text(text)
    assert cli.main(["preview", str(bad), "-o", str(tmp_path / "x.gif")]) == 2
    err = capsys.readouterr().err
    assert f"bad.fap:{line}" in err and "Traceback" not in err


@pytest.mark.parametrize("fps", ["nan", "-25", "0"])
def test_preview_refuses_a_frame_rate_that_is_not_one(tmp_path, capsys, fps):
    path = FAP_FILES / "xface_joy.fap"
    assert cli.main(["preview", str(path), "-o", str(tmp_path / "x.gif"), "--fps", fps]) == 2
    assert "--fps" in capsys.readouterr().err
