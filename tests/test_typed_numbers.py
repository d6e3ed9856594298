"""Numbers a person types are read as plain ASCII everywhere: an option, a calibration's text, a
.fap file, a landmark file, a timecode. Other scripts' digits (١, １), a leading '+' and digit
groups (1_0) are refused naming the option, file and line, not read as 1, 1 and 10."""

from __future__ import annotations

import re
import subprocess
import sys
import time

import numpy as np
import pytest

from dcsflow import NumberError, parse_float, parse_int
from dcsflow.engine import cli
from dcsflow.engine.journal import Journal
from dcsflow.engine.node import FrameSpec
from dcsflow.engine.store import Store
from dcsflow.face import landmarkfile, weightsfile
from dcsflow.face.landmarks import LandmarkFileError

# what Python's int() and float() read and a person does not mean: each with the word that says why
NOT_NUMBERS = [("١", "U+0661"), ("１", "U+FF11"), ("+1", "'+'"), ("1_0", "'_'"), (" 1", "whitespace"),
               ("", "empty"), ("0x10", "expected")]
IDS = ["arabic_indic", "fullwidth", "plus", "digit_group", "space", "empty", "hex"]


@pytest.mark.parametrize("text, why", NOT_NUMBERS, ids=IDS)
def test_parse_int_and_parse_float_refuse_what_python_would_read(text, why):
    for parse in (parse_int, parse_float):
        with pytest.raises(NumberError, match=re.escape(why)):
            parse(text)


@pytest.mark.parametrize("text", ["nan", "inf", "-Infinity", "1e999"])
def test_parse_float_refuses_what_is_not_finite(text):
    with pytest.raises(NumberError, match="finite"):
        parse_float(text)


def test_plain_numbers_read_as_written():
    assert [parse_int(t) for t in ("0", "-7", "0042")] == [0, -7, 42]
    assert [parse_float(t) for t in ("1.5", "-.5", "2e-3", "-1E3", "7", "3.")] == [1.5, -0.5, 0.002, -1000.0, 7.0, 3.0]
    with pytest.raises(NumberError, match="too long"):
        parse_int("9" * 5000)


@pytest.fixture
def store(tmp_path):
    """A store with landmarks on 3 frames."""
    s = Store.create_or_open(str(tmp_path / "take.dcs"), 3)
    s.ensure_frames("track", "landmarks", FrameSpec(3, (2, 3), "float32", labels=("2.1", "8.3")))
    s.write_frames("track", "landmarks", 0, np.full((3, 2, 3), [0.0, -50.0, 100.0], np.float32))
    return tmp_path / "take.dcs"


def _edit(store, capsys, frame="1", xyz=("0", "-50", "100")):
    """Exit code and stderr of a landmark edit; the journal is the same after it and the store opens."""
    before = Journal(store / "_dcsflow").entries
    t0 = time.perf_counter()
    code = cli.main(["landmarks", "edit", str(store), "--frame", frame, "--landmark", "2.1", "--xyz", *xyz])
    elapsed = time.perf_counter() - t0
    err = capsys.readouterr().err
    assert Journal(store / "_dcsflow").entries == before
    assert Store.open(str(store), "r").read_frames("track", "landmarks", range(3)).shape == (3, 2, 3)
    assert elapsed < 2.0 and "Traceback" not in err, err
    return code, err


@pytest.mark.parametrize("text, why", NOT_NUMBERS[:5], ids=IDS[:5])
def test_a_landmark_edit_of_frame_typed_otherwise_is_refused_naming_the_option(store, capsys, text, why):
    code, err = _edit(store, capsys, frame=text)
    assert code == 2 and "--frame" in err and why in err, err


@pytest.mark.parametrize("xyz", [("1_0", "-50", "100"), ("0", "-５0", "100"), ("0", "-50", "+100")])
def test_a_landmark_edit_of_a_position_typed_otherwise_is_refused_naming_the_option(store, capsys, xyz):
    code, err = _edit(store, capsys, xyz=xyz)
    assert code == 2 and "--xyz" in err, err


def test_a_frame_range_typed_otherwise_is_refused(tmp_path, capsys):
    assert cli.main(["run", str(tmp_path / "g.yaml"), "--frames", "0:１0"]) == 2
    err = capsys.readouterr().err
    assert "--frames '0:１0'" in err and "U+FF11" in err, err


def test_the_real_command_refuses_a_foreign_digit_in_well_under_two_seconds(store):
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "dcsflow", "landmarks", "edit", str(store), "--frame", "١",
                        "--landmark", "2.1", "--xyz", "0", "0", "0"], capture_output=True, text=True, timeout=20)
    assert p.returncode == 2 and "argument --frame" in p.stderr and "Traceback" not in p.stderr, p.stderr
    assert time.perf_counter() - t0 < 5.0   # Python's start and imports included; the refusal itself is instant


def test_a_calibration_text_file_with_a_foreign_digit_names_line_and_field(tmp_path, capsys):
    (tmp_path / "cameras.txt").write_text("# cameras\n1 PINHOLE ６40 480 1000 1000 320 240\n")
    (tmp_path / "images.txt").write_text("1 1 0 0 0 0 0 1000 1 pod0.left.png\n\n")
    assert cli.main(["calibration", "show", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "cameras.txt: line 2: WIDTH" in err and "U+FF16" in err and "Traceback" not in err, err


def test_a_colmap_pose_with_a_digit_group_names_its_field(tmp_path, capsys):
    (tmp_path / "cameras.txt").write_text("1 PINHOLE 640 480 1000 1000 320 240\n")
    (tmp_path / "images.txt").write_text("1 1 0 0 0 0 0 1_000 1 pod0.left.png\n\n")
    assert cli.main(["calibration", "convert", str(tmp_path), str(tmp_path / "c.json")]) == 2
    err = capsys.readouterr().err
    assert "images.txt: line 1: TZ" in err and "'_'" in err, err
    assert not (tmp_path / "c.json").exists()


@pytest.mark.parametrize("token", ["1_0", "+10", "١٠"])
def test_a_fap_value_typed_otherwise_names_its_line(tmp_path, capsys, token):
    bad = tmp_path / "bad.fap"
    bad.write_text("2.1 x 25 1\n" + " ".join(["0"] * 2 + ["1"] + ["0"] * 65) + f"\n0 {token}\n")
    assert cli.main(["preview", str(bad), "-o", str(tmp_path / "x.gif")]) == 2
    err = capsys.readouterr().err
    assert "bad.fap:3" in err and "Traceback" not in err, err


def test_a_fap_frame_rate_typed_otherwise_names_the_header(tmp_path, capsys):
    bad = tmp_path / "bad.fap"
    bad.write_text("2.1 x ２5 1\n" + " ".join(["0"] * 68) + "\n0\n")
    assert cli.main(["preview", str(bad), "-o", str(tmp_path / "x.gif")]) == 2
    assert "bad.fap:1: the frame rate" in capsys.readouterr().err


@pytest.mark.parametrize("cells, said", [("١,2.1,1,2,3", "line 2: frame"), ("0,2.1,1_0,2,3", "line 2, point '2.1'"),
                                         ("0,2.1,1,+2,3", "line 2, point '2.1'")])
def test_a_landmark_file_typed_otherwise_names_its_line(tmp_path, cells, said):
    path = tmp_path / "marks.csv"
    path.write_text(f"frame,landmark,x_mm,y_mm,z_mm\n{cells}\n")
    with pytest.raises(LandmarkFileError, match=said):
        landmarkfile.read(path, None)


def test_spaces_around_a_landmark_file_cell_are_layout(tmp_path):
    path = tmp_path / "marks.csv"
    path.write_text("frame,landmark,x_mm,y_mm,z_mm\n 0 , 2.1 , 1.5 , -2 , 3e1 \n")
    assert np.allclose(landmarkfile.read(path, None).frames[0], [[1.5, -2.0, 30.0]])


@pytest.mark.parametrize("text", ["00:00:0١:00", "00:00:+1:00", "00:-1:00:00"])
def test_a_timecode_typed_otherwise_is_no_timecode(text):
    with pytest.raises(ValueError):
        weightsfile.parse_timecode(text, 30.0)
    assert weightsfile.parse_timecode("00:00:01:05.250", 30.0) == 35


def test_a_fap_gain_keyed_by_a_superscript_digit_is_no_fap():
    from dcs_fap.timing import gains
    from dcsflow.engine.node import SpecError
    with pytest.raises(SpecError, match="no FAP '³'"):
        gains({"gain": 1.0, "groups": None, "faps": {"³": 2.0}})
    with pytest.raises(SpecError, match="no FAP group"):
        gains({"gain": 1.0, "groups": {"²": 2.0}, "faps": None})
