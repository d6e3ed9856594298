"""The FAP encoder against a reference of the test's own: the paper's section 5 written out plainly here
from its text and from the MPEG-4 table as data/mpeg4/fap_table.csv gives it (per FAP: the
feature point, the axis, the sign, the unit), on the synthetic truth with the true head pose taken
out by hand. Nothing of dcsflow.face.fap or dcsflow.face.mpeg4 is used to make the reference.
And signs pinned on expressions whose meaning is known."""

import csv

import numpy as np
import pytest
import zarr

from dcsflow.engine import cli
from dcsflow.face import fap, ict, landmarks
from conftest import REPO_DATA, write_graph

EARS_L = ("10.1", "10.3", "10.5", "10.7", "10.9")
EARS_R = ("10.2", "10.4", "10.6", "10.8", "10.10")


def _table():
    """Translational FAPs from data/mpeg4/fap_table.csv: number -> (feature point, axis, sign, unit, both ways)."""
    rows = {}
    with open(REPO_DATA / "mpeg4" / "fap_table.csv", newline="") as f:
        for r in csv.DictReader(f):
            if r["direction_axis"] in ("x", "y", "z") and r["axis_sign"] in ("+1", "-1"):
                rows[int(r["fap"])] = (r["feature_point"], "xyz".index(r["direction_axis"]), int(r["axis_sign"]),
                                       r["fapu"], r["bidirectional"] == "1")
    return rows


def _unit(v):
    return v / np.linalg.norm(v)


def _reference(marks, ids, poses):
    """FAPs [F, 68] of landmarks [F, L, 3] with the true head poses [F, 4, 4] (neutral head to rig):
    the pose undone, then the paper's section 5.2 (pivot at the ears, axes from ear and eye vectors) and each FAP
    as the point's displacement along its axis over its unit, in the neutral frame (frame 0)."""
    at = {k: i for i, k in enumerate(ids)}
    local_rig = np.einsum("fji,flj->fli", poses[:, :3, :3], marks - poses[:, None, :3, 3])  # R^T (x - t)
    n = local_rig[0]
    p = lambda k: n[at[k]]
    ear_l = np.mean([p(k) for k in EARS_L], axis=0)
    ear_r = np.mean([p(k) for k in EARS_R], axis=0)
    pivot = (ear_l + ear_r) / 2
    x_dir = _unit(_unit(ear_l - ear_r) + _unit(p("3.11") - p("3.8")))
    z_dir = _unit(_unit(p("3.7") - p("10.9")) + _unit(p("3.12") - p("10.10")))
    down = _unit(np.cross(x_dir, z_dir))
    up = -down
    z_dir = np.cross(x_dir, up)
    axes = np.stack([x_dir, up, z_dir])
    local = (local_rig - pivot) @ axes.T
    q = lambda k: local[0, at[k]]
    pupil_l, pupil_r = (q("3.7") + q("3.11")) / 2, (q("3.8") + q("3.12")) / 2
    units = {"IRISD": (abs(q("3.1")[1] - q("3.3")[1]) + abs(q("3.2")[1] - q("3.4")[1])) / 2 / 1024,
             "ES": abs(pupil_l[0] - pupil_r[0]) / 1024,
             "ENS": abs((pupil_l[1] + pupil_r[1]) / 2 - q("9.15")[1]) / 1024,
             "MNS": abs(q("9.15")[1] - q("2.2")[1]) / 1024,
             "MW": abs(q("8.3")[0] - q("8.4")[0]) / 1024}
    out = np.zeros((len(marks), 68))
    for number, (point, axis, sign, unit, both) in _table().items():
        if point not in at or unit not in units:
            continue
        v = np.rint(sign * (local[:, at[point], axis] - local[0, at[point], axis]) / units[unit])
        out[:, number - 1] = v if both else np.maximum(v, 0)
    return out


@pytest.fixture(scope="module")
def take(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("reference")
    g = write_graph(tmp, """\
dcsflow: 1
nodes:
  - {id: a, type: synthetic.performance, params: {frames: 200, identity_seed: 7, expression_seed: 5}}
  - {id: encode, type: fap.encode, inputs: {landmarks: a.landmarks}, truth: [landmarks]}
""")
    assert cli.main(["run", str(g), "--store", str(tmp / "t.dcs"), "--out", str(tmp / "out")]) == 0
    return zarr.open_group(str(tmp / "t.dcs"), mode="r")


def test_the_encoder_gives_the_tests_own_reference(take):
    marks = take["nodes/a/landmarks"][...].astype(np.float64)
    ids = tuple(take["nodes/a/landmarks"].attrs["labels"])
    ref = _reference(marks, ids, take["nodes/a/pose"][...])
    got = take["nodes/encode/faps"][...]
    mask = np.array(take["nodes/encode/fapu"].attrs["value"]["mask"], bool)
    mask[47:50] = False  # the head angles: the pose, checked by the encoder's own tests
    compared = mask & (ref != 0).any(axis=0)
    assert compared.sum() >= 25  # the take moves most FAPs
    within = np.abs(got[:, compared] - ref[:, compared]) <= 1
    assert within.mean() >= 0.99, within.mean()
    # and it can fail: a reference with one sign flipped differs
    flipped = ref.copy()
    flipped[:, 2] *= -1
    assert (np.abs(got[:, 2] - flipped[:, 2]) > 1).mean() > 0.3


def _encode_expression(**weights) -> dict[str, int]:
    """The FAPs, by name, of the ICT generic head in one expression (weights by ICT name) against
    its neutral, both facing the cameras."""
    model = ict.load()
    lmset = landmarks.load_set()
    vids = landmarks.load_placement().vertex_ids(lmset)
    w = np.zeros((2, len(model.expression_names)))
    for name, value in weights.items():
        w[1, model.expression(name)] = value
    frames = model.pose(model.neutral, w)[:, vids].astype(np.float64)
    neutral = fap.neutral_face(frames[0], lmset)
    faps = fap.encode(frames, neutral, lmset).faps[1]
    names = {}
    with open(REPO_DATA / "mpeg4" / "fap_table.csv", newline="") as f:
        for r in csv.DictReader(f):
            names[r["name"]] = int(faps[int(r["fap"]) - 1])
    return names


def test_signs_of_expressions_whose_meaning_is_known():
    jaw = _encode_expression(jawOpen=1.0)
    assert jaw["open_jaw"] > 100                    # the jaw drops: open_jaw is positive (down)
    smile = _encode_expression(mouthSmile_L=1.0, mouthSmile_R=1.0)
    assert smile["stretch_l_cornerlip"] > 20 and smile["stretch_r_cornerlip"] > 20  # both corners outward
    assert smile["raise_l_cornerlip"] > 0 and smile["raise_r_cornerlip"] > 0        # and up
    brows = _encode_expression(browInnerUp_L=1.0, browInnerUp_R=1.0, browOuterUp_L=1.0, browOuterUp_R=1.0)
    for side in "lr":
        assert brows[f"raise_{side}_i_eyebrow"] > 20 and brows[f"raise_{side}_o_eyebrow"] > 20
    blink = _encode_expression(eyeBlink_L=1.0)
    assert blink["close_t_l_eyelid"] > 100 and abs(blink["close_t_r_eyelid"]) < 0.05 * blink["close_t_l_eyelid"]
    left = _encode_expression(jawLeft=1.0)
    assert left["shift_jaw"] < -20                  # shift_jaw is positive to the right: to the left is negative
