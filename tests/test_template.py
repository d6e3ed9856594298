"""``dcsflow new NAME``: a production's plugin package that installs and runs as it is, and is what
docs/examples/studio_nodes holds (the example is the template's output for the name studio)."""

import json
import os
import subprocess
import sys

import pytest

from dcsflow.engine import cli
from conftest import ROOT

EXAMPLE = ROOT / "docs" / "examples" / "studio_nodes"
DEMO = ROOT / "graphs" / "demo.yaml"


def _tree(folder):
    return {str(p.relative_to(folder)): p.read_text() for p in sorted(folder.rglob("*"))
            if p.is_file() and "egg-info" not in str(p) and "__pycache__" not in str(p) and "build" not in p.parts}


def test_the_example_is_the_templates_output(tmp_path):
    assert cli.main(["new", "studio", "--dir", str(tmp_path), "--demo", str(DEMO)]) == 0
    made, example = _tree(tmp_path / "studio_nodes"), _tree(EXAMPLE)
    assert sorted(made) == sorted(example)
    for name in made:
        strip = lambda text: [line for line in text.splitlines() if not line.startswith("extends:")]
        assert strip(made[name]) == strip(example[name]), name


def test_a_new_plugin_installs_and_runs(tmp_path):
    assert cli.main(["new", "acme", "--dir", str(tmp_path), "--demo", str(DEMO)]) == 0
    package = tmp_path / "acme_nodes"
    target = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--target", str(target),
                    str(package)], check=True, capture_output=True)
    env = dict(os.environ, PYTHONPATH=str(target) + os.pathsep + os.environ.get("PYTHONPATH", ""))

    def dcsflow(*args):
        return subprocess.run([sys.executable, "-m", "dcsflow", *args], env=env, capture_output=True, text=True)

    nodes = {n["type"]: n for n in json.loads(dcsflow("plugins", "--json").stdout)["nodes"]}
    assert nodes["acme.deadband"]["plugin"] == "acme = acme_nodes"
    done = dcsflow("run", str(package / "take.yaml"), "--store", str(tmp_path / "t.dcs"), "--json")
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["nodes"]["gated"]["ran"] >= 1
    checked = dcsflow("validate", str(package / "demo_overlay.yaml"))
    assert checked.returncode == 0, checked.stderr


@pytest.mark.parametrize("case", ["bad_name", "exists", "no_demo"])
def test_new_refuses_bad_input(tmp_path, capsys, case):
    args = {"bad_name": ["new", "Acme-1", "--dir", str(tmp_path), "--demo", str(DEMO)],
            "exists": ["new", "acme", "--dir", str(tmp_path), "--demo", str(DEMO)],
            "no_demo": ["new", "acme", "--dir", str(tmp_path), "--demo", str(tmp_path / "none.yaml")]}[case]
    if case == "exists":
        (tmp_path / "acme_nodes").mkdir()
    assert cli.main(args) == 2
    err = capsys.readouterr().err
    assert {"bad_name": "Acme-1", "exists": "exists", "no_demo": "none.yaml"}[case] in err
    assert case == "exists" or not (tmp_path / "acme_nodes").exists()
