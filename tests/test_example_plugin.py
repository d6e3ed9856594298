"""The worked example plugin of docs/plugins.md, packaged on its own, works like a built-in:
installed, it is found through its entry point; or a graph names it in plugins:."""

import json
import os
import subprocess
import sys

import numpy as np
import zarr

from dcsflow.engine import cli
from conftest import ROOT, write_graph

EXAMPLE = ROOT / "docs" / "examples" / "studio_nodes"


def test_installed_package_is_found_by_its_entry_point(tmp_path):
    target = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps",
                    "--target", str(target), str(EXAMPLE)], check=True, capture_output=True)
    env = dict(os.environ, PYTHONPATH=str(target) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    listing = subprocess.run([sys.executable, "-m", "dcsflow", "plugins", "--json"], env=env,
                             capture_output=True, text=True, check=True)
    nodes = {n["type"]: n for n in json.loads(listing.stdout)["nodes"]}
    assert nodes["studio.deadband"]["plugin"] == "studio = studio_nodes"
    assert nodes["studio.deadband"]["params"][0]["allowed"] == "float in [0.0, 1000000000.0]"
    store = tmp_path / "take.dcs"
    run = subprocess.run([sys.executable, "-m", "dcsflow", "run", str(EXAMPLE / "take.yaml"), "--store",
                          str(store), "--out", str(tmp_path / "out"), "--json"], env=env, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert json.loads(run.stdout)["nodes"]["gated"]["ran"] == 3
    root = zarr.open_group(str(store), mode="r")
    x, y = root["nodes/channels/y"][...], root["nodes/gated/y"][...]
    assert np.array_equal(y, np.where(np.abs(x) < 0.5, 0.0, x))


def test_graph_plugins_list_loads_a_path(tmp_path, capsys):
    g = write_graph(tmp_path, f"""\
dcsflow: 1
plugins: [{EXAMPLE / 'studio_nodes'}]
nodes:
  - {{id: channels, type: debug.ramp, params: {{frames: 30, width: 2}}}}
  - {{id: gated, type: studio.deadband, inputs: {{x: channels.y}}}}
""")
    assert cli.main(["run", str(g), "--store", str(tmp_path / "t.dcs"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["nodes"]["gated"]["ran"] == 2
