"""A file that says how many things it holds is read only where its body holds that many: a .fap
header's frame count, a Live Link row's BlendShapeCount. The refusal names the file and line, the
command exits 2 in well under two seconds, and a store the file feeds still opens with its
journal unchanged."""

from __future__ import annotations

import time

import numpy as np
import pytest

from dcsflow.engine import cli
from dcsflow.engine.journal import Journal
from dcsflow.engine.store import Store
from dcsflow.face import fapfile, weightsfile
from conftest import write_graph

MASK = " ".join(["0", "0", "1"] + ["0"] * 65)     # FAP 3 (open_jaw) set


def _fap(path, declared: int, frames: int):
    path.write_text(f"2.1 test 25 {declared:d}\n" + "".join(f"{MASK}\n{f} {10 * f}\n" for f in range(frames)))
    return path


@pytest.mark.parametrize("declared, frames, said", [(1_000_000, 1, "says 1,000,000 frames, the file holds 1"),
                                                    (2, 3, "says 2 frames, the file holds 3"),
                                                    (5, 4, "says 5 frames, the file holds 4")])
def test_a_fap_header_that_miscounts_its_frames_is_refused_naming_it(tmp_path, capsys, declared, frames, said):
    bad = _fap(tmp_path / "bad.fap", declared, frames)
    with pytest.raises(fapfile.FapFileError, match="bad.fap:1: the header " + said):
        fapfile.read(bad)
    t0 = time.perf_counter()
    assert cli.main(["preview", str(bad), "-o", str(tmp_path / "x.gif")]) == 2
    err = capsys.readouterr().err
    assert time.perf_counter() - t0 < 2.0 and "bad.fap:1:" in err and "Traceback" not in err, err
    assert not (tmp_path / "x.gif").exists()


def test_a_fap_whose_count_matches_reads_every_frame(tmp_path):
    stream = fapfile.read(_fap(tmp_path / "ok.fap", 3, 3))
    assert len(stream) == 3 and stream.declared_frames == 3 and stream.faps[:, 2].tolist() == [0, 10, 20]


def test_a_run_over_a_fap_file_that_now_miscounts_leaves_the_store_as_it_was(tmp_path, capsys):
    src = _fap(tmp_path / "take.fap", 3, 3)
    g = write_graph(tmp_path, f"dcsflow: 1\nnodes:\n  - {{id: read, type: fap.read, params: {{path: {src}}}}}\n")
    store = tmp_path / "t.dcs"
    run = ["run", str(g), "--store", str(store), "--out", str(tmp_path / "out")]
    assert cli.main(run) == 0, capsys.readouterr().err
    before = Journal(store / "_dcsflow").entries
    _fap(src, 1_000_000, 3)
    capsys.readouterr()
    t0 = time.perf_counter()
    assert cli.main(run) == 2
    err = capsys.readouterr().err
    assert time.perf_counter() - t0 < 2.0 and "take.fap:1: the header says 1,000,000 frames" in err, err
    assert "Traceback" not in err
    assert Journal(store / "_dcsflow").entries == before
    assert Store.open(str(store), "r").read_frames("read", "faps", range(3))[:, 2].tolist() == [0, 10, 20]


def _live_link(path, count_cell: str):
    header = ",".join(weightsfile.LIVE_LINK_HEADER)
    values = ",".join(["0.5"] * (len(weightsfile.LIVE_LINK_HEADER) - 2))
    path.write_text(f"{header}\n00:00:00:00.000,61,{values}\n00:00:00:01.000,{count_cell},{values}\n")
    return path


def test_a_live_link_row_whose_count_is_not_its_values_is_named(tmp_path):
    assert len(weightsfile.LIVE_LINK_HEADER) - 2 == 61
    assert weightsfile.read(_live_link(tmp_path / "ok.csv", "61")).values.shape == (2, 52)
    with pytest.raises(weightsfile.WeightsFileError, match=r"bad.csv, line 3: BlendShapeCount says 60 values, "
                                                         r"the row holds 61"):
        weightsfile.read(_live_link(tmp_path / "bad.csv", "60"))
    with pytest.raises(weightsfile.WeightsFileError, match=r"line 3: BlendShapeCount: '６1'"):
        weightsfile.read(_live_link(tmp_path / "bad.csv", "６1"))


def test_a_written_live_link_file_reads_back(tmp_path):
    arkit = np.linspace(0, 1, 2 * 52).reshape(2, 52)
    weightsfile.write_live_link(tmp_path / "w.csv", arkit, np.zeros((2, 3)), 30.0)
    assert np.allclose(weightsfile.read(tmp_path / "w.csv").values, arkit, atol=1e-6)
