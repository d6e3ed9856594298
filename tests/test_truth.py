"""The synthetic truth is a property of the ports that give it: a graph that feeds it to a measuring
node does not validate unless it says so for that input; exporters and the simulator may read it."""

import json
import time

from dcsflow.engine import cli
from conftest import write_graph

TAKE = """\
dcsflow: 1
nodes:
  - {id: performance, type: synthetic.performance, params: {frames: 2}}
  - {id: rig, type: synthetic.rig, inputs: {mesh: performance.mesh, topology: performance.topology}}
  - {id: stereo, type: stereo.sgbm, inputs: {mono: rig.mono, colour: rig.colour, calibration: rig.calibration}}
  - {id: scan, type: mesh.tsdf, inputs: {points: stereo.points, depth: DEPTH, calibration: rig.calibration}EXTRA}
"""


def _validate(tmp_path, capsys, depth, extra=""):
    g = write_graph(tmp_path, TAKE.replace("DEPTH", depth).replace("EXTRA", extra))
    t0 = time.perf_counter()
    code = cli.main(["validate", str(g)])
    return code, capsys.readouterr().err, time.perf_counter() - t0


def test_true_depth_into_a_mesher_is_refused(tmp_path, capsys):
    code, err, seconds = _validate(tmp_path, capsys, "rig.depth")
    assert code == 2 and seconds < 2.0
    assert "g.yaml:6" in err and "'scan'" in err and "input 'depth' reads rig.depth, the synthetic truth" in err
    assert "truth: [depth]" in err  # it says how to mean it


def test_a_graph_that_says_so_may_and_the_measured_depth_always_may(tmp_path, capsys):
    assert _validate(tmp_path, capsys, "rig.depth", ", truth: [depth]")[0] == 0
    assert _validate(tmp_path, capsys, "stereo.depth")[0] == 0


def test_truth_must_name_a_connected_input(tmp_path, capsys):
    code, err, _ = _validate(tmp_path, capsys, "rig.depth", ", truth: [dpeth]")
    assert code == 2 and "'dpeth'" in err and "not a connected input" in err
    code, err, _ = _validate(tmp_path, capsys, "stereo.depth", ", truth: depth")
    assert code == 2 and "'truth' must list input names" in err


def test_an_overlay_can_say_so_too(tmp_path, capsys):
    write_graph(tmp_path, TAKE.replace("DEPTH", "rig.depth").replace("EXTRA", ""), "base.yaml")
    g = write_graph(tmp_path, "dcsflow: 1\nextends: base.yaml\noverride:\n  scan: {truth: [depth]}\n", "over.yaml")
    assert cli.main(["validate", str(g)]) == 0


def test_plugins_say_which_outputs_are_truth(capsys):
    assert cli.main(["plugins", "--json"]) == 0
    nodes = {n["type"]: n for n in json.loads(capsys.readouterr().out)["nodes"]}
    truth = lambda t: {p["name"] for p in nodes[t]["outputs"] if p.get("truth")}
    assert truth("synthetic.performance") == {"mesh", "landmarks", "pose", "weights", "shapes", "faps", "wrinkles"}
    assert truth("synthetic.rig") == {"depth"}
    assert truth("stereo.sgbm") == set()
