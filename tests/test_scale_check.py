"""A face far from human size says the capture's scale is suspect: the eye separation against the
adult interpupillary distance (dcsflow.face.norms), from landmarks.place."""

from __future__ import annotations

import numpy as np
import pytest

from dcsflow.face import landmarks, meshio, norms
from conftest import REPO_DATA, run, write_graph

LMSET = landmarks.load_set()


def _eyes(separation_mm: float) -> np.ndarray:
    """The default set's landmarks, all at the origin but the eye corners: each eye's corners
    15 mm either side of its middle, the middles ``separation_mm`` apart."""
    x = np.zeros((len(LMSET.ids), 3))
    for eye, side in (((("3.7", -1), ("3.11", 1)), 1), ((("3.12", -1), ("3.8", 1)), -1)):
        for lid, offset in eye:
            x[LMSET.index(lid)] = [side * separation_mm / 2 + 15.0 * offset, 0.0, 0.0]
    return x


def test_eye_separation_is_measured_between_the_eyes_middles():
    assert norms.eye_separation(_eyes(61.0), LMSET) == pytest.approx(61.0)
    assert norms.eye_separation(_eyes(61.0), landmarks.LandmarkSet.from_ids(["9.3", "2.1"])) is None


@pytest.mark.parametrize("separation, warned", [(63.0, None), (57.0, None), (70.0, None), (74.0, "large"),
                                                (52.0, "small")])
def test_a_face_beyond_two_deviations_is_warned_about(separation, warned):
    got = norms.scale_warning(_eyes(separation), LMSET)
    if warned is None:
        assert got is None
    else:
        text, values = got
        assert f"too {warned}" in text and "square size" in text
        assert values["eye_separation_mm"] == pytest.approx(separation)


@pytest.mark.parametrize("scale, warned", [(1.0, False), pytest.param(1.2, True, marks=pytest.mark.slow), (0.8, True)])
def test_placement_on_a_scan_at_the_wrong_scale_warns(tmp_path, capsys, scale, warned):
    """james, as given and scaled as a board with the wrong square size would scale him: too small,
    the fitted face's eye separation is; too large, no face of the model fits it (its checks fail)
    but it fits once scaled down."""
    scan = meshio.read(REPO_DATA / "menpo3d-james" / "james.obj")
    (tmp_path / "models").mkdir()
    meshio.write_vrml(tmp_path / "models" / "000000.wrl", scan.vertices * scale, scan.faces)
    g = write_graph(tmp_path, """\
dcsflow: 1
nodes:
  - {id: source, type: capture.models, params: {folder: models, }}
  - {id: place, type: landmarks.place, params: {units: mm}, inputs: {scan: source.scan}}
""")
    assert run(g, tmp_path / "p.dcs", tmp_path / "out") == 0
    err = capsys.readouterr().err
    assert ("scale is suspect" in err or "scale may be" in err) == warned, err
    if scale > 1:
        assert "scaled by 0.8 the scan is placed with every check passing" in err, err
