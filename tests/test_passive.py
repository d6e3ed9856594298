"""The passive preset (graphs/passive.yaml) on a synthetic take filmed without a pattern
(tests/data/graphs/passive_synthetic.yaml): its scans against the synthetic truth, and against
the same take run with capture.yaml's defaults.

One store holds both runs: the take is rendered once, and stereo, the meshers and the conformer run
first with the defaults, then with the preset. The figures (printed with ``-s``) are those
docs/sources.md gives, "A real passive rig, step by step"; the bounds below leave a margin under
them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
import yaml

from conftest import ROOT, run, write_graph

PRESET = ROOT / "graphs" / "passive.yaml"
TAKE = ROOT / "tests" / "data" / "graphs" / "passive_synthetic.yaml"
FRAMES = 6        # the take's, passive_synthetic.yaml
NEAR_MM = 2.0     # a true face vertex this close to a scan is covered by it


@dataclass(frozen=True)
class Figures:
    covered: float       # % of the true face's vertices within NEAR_MM of the scan, over the frames
    two_pods: float      # the same of the surface two pods see (mesh.tsdf's 'overlap')
    median_mm: float     # the scan's vertices' distance to the true surface
    p95_mm: float
    snapped: float       # % of conform.nicp's snappable vertices it matched to the overlap surface

    def row(self, label: str) -> str:
        return (f"{label:9} {self.covered:5.1f} % {self.two_pods:5.1f} % {self.median_mm:5.2f} mm "
                f"{self.p95_mm:5.2f} mm {self.snapped:5.1f} %")


def preset_params() -> dict[str, dict]:
    """The params the preset sets, by node id."""
    return {node: o["params"] for node, o in yaml.safe_load(PRESET.read_text())["override"].items()}


def defaults_overlay(tmp_path):
    """The passive take with the preset's params set back to their node types' defaults."""
    from dcs_mesh import TSDF
    from dcs_stereo import SGBM
    types = {"stereo": SGBM, "scan": TSDF}
    lines = ["dcsflow: 1", f"extends: {TAKE}", "override:"]
    for node, params in preset_params().items():
        defaults = {p.name: p.default for p in types[node].params}
        lines.append(f"  {node}: {{params: {{{', '.join(f'{k}: {defaults[k]}' for k in params)}}}}}")
    return write_graph(tmp_path, "\n".join(lines) + "\n", "defaults.yaml")


def measure(store_path) -> Figures:
    """The scans and the conformer's fit in the store against the synthetic truth (read here only)."""
    from dcsflow import Store
    from dcsflow.face import ict
    from dcsflow.face.porttypes import named
    from dcsflow.face.surface import Surface
    store = Store.open(str(store_path))
    frames = range(0, FRAMES)
    faces = store.read_static("performance", "topology")["faces"]
    meshes = store.read_frames("performance", "mesh", frames)
    scans, overlaps = (store.read_ragged("scan", port, frames, named("scan").fields) for port in ("scan", "overlap"))

    def covered(surface) -> float:
        if not len(surface["faces"]):
            return 0.0
        return float(np.mean(Surface(surface["vertices"], surface["faces"]).distance(face) < NEAR_MM))

    cover, two, distances = [], [], []
    for f in frames:
        face = meshes[f][:ict.FACE_VERTICES]
        cover.append(covered(scans[f]))
        two.append(covered(overlaps[f]))
        distances.append(Surface(meshes[f], faces).distance(scans[f]["vertices"]))
    d = np.concatenate(distances)
    fit = store.read_frames("conform", "fit", frames)
    return Figures(100 * float(np.mean(cover)), 100 * float(np.mean(two)), float(np.median(d)),
                   float(np.percentile(d, 95)), 100 * float(fit[:, 0].mean()))


def test_the_preset_validates_on_the_synthetic_passive_rig(capsys):
    from dcsflow.engine import cli
    assert cli.main(["validate", str(TAKE)]) == 0
    assert "ok:" in capsys.readouterr().out


def test_the_preset_sets_only_params_of_capture_yamls_nodes():
    doc = yaml.safe_load(PRESET.read_text())
    assert doc["extends"] == "capture.yaml" and set(doc) == {"dcsflow", "extends", "override"}
    assert all(set(o) == {"params"} for o in doc["override"].values())


@pytest.mark.slow
def test_passive_scans_cover_more_of_the_face_with_the_preset(tmp_path):
    store, out = tmp_path / "passive.dcs", tmp_path / "out"
    assert run(defaults_overlay(tmp_path), store, out, "--until", "conform") == 0
    defaults = measure(store)
    assert run(TAKE, store, out, "--until", "conform") == 0
    preset = measure(store)
    print(f"\npassive synthetic take, {FRAMES} frames: covered, two pods, median, 95th percentile, snapped\n"
          f"{defaults.row('defaults')}\n{preset.row('preset')}")
    assert preset.covered >= 69.0 and preset.two_pods >= 53.0 and preset.snapped >= 28.0
    assert preset.median_mm <= 1.3 and preset.p95_mm <= 6.5
    assert preset.covered >= defaults.covered + 2.0
    assert preset.two_pods >= defaults.two_pods + 10.0
    assert preset.snapped >= 2 * defaults.snapped
    assert preset.median_mm < defaults.median_mm
