"""Malformed graph files: each is exit 2, one clear message with file:line, no traceback, and a
store that is not touched."""

import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

from dcsflow.engine import cli
from conftest import DATA, tree_state

BAD = sorted((DATA / "bad_graphs").glob("*.yaml"))


def expectation(path: Path) -> tuple[str, int]:
    lines = path.read_text().splitlines()
    expect = lines[0].removeprefix("# expect: ")
    line = int(lines[1].removeprefix("# line: "))
    return expect, line


def test_there_are_at_least_twenty():
    assert len(BAD) >= 20


@pytest.fixture(scope="module")
def good_store(tmp_path_factory):
    """A store made by a good run, to show a bad graph's run does not touch it."""
    tmp = tmp_path_factory.mktemp("store")
    store = tmp / "take.dcs"
    assert cli.main(["run", str(DATA / "graphs" / "small.yaml"), "--store", str(store), "--out", str(tmp / "out")]) == 0
    return store


@pytest.mark.parametrize("path", BAD, ids=[p.stem for p in BAD])
def test_bad_graph(path, capsys, good_store, tmp_path):
    expect, line = expectation(path)
    t0 = time.perf_counter()
    assert cli.main(["validate", str(path)]) == 2
    assert time.perf_counter() - t0 < 2.0  # the plugins are loaded already: this is the graph's reading
    err = capsys.readouterr().err
    assert "Traceback" not in err
    first = err.splitlines()[0]
    assert first.startswith("error: ")
    assert expect in err, err
    if line:
        assert re.search(rf"{re.escape(path.name)}:{line}: ", first), first

    before = tree_state(good_store)
    assert cli.main(["run", str(path), "--store", str(good_store)]) == 2
    err = capsys.readouterr().err
    assert expect in err and "Traceback" not in err
    assert tree_state(good_store) == before

    fresh = tmp_path / "never.dcs"
    assert cli.main(["run", str(path), "--store", str(fresh)]) == 2
    assert not fresh.exists()


@pytest.mark.parametrize("name", ["broken_plugin", "cycle", "yaml_syntax"])
def test_bad_graph_as_a_process(name):
    """The real command: exit status 2 and no traceback on stderr."""
    path = DATA / "bad_graphs" / f"{name}.yaml"
    p = subprocess.run([sys.executable, "-m", "dcsflow", "validate", str(path)], capture_output=True, text=True)
    assert p.returncode == 2
    assert p.stderr.startswith("error: ") and "Traceback" not in p.stderr
    assert expectation(path)[0] in p.stderr


def test_bad_cli_arguments(capsys, tmp_path):
    g = DATA / "graphs" / "small.yaml"
    for args in (["run", str(g), "--frames", "9:3"], ["run", str(g), "--frames", "100:200"],
                 ["run", str(g), "--frames", "45:"], ["run", str(g), "--until", "nosuch"],
                 ["run", str(g), "--force", "nosuch"], ["run", str(g), "--workers", "0"],
                 ["run", str(g), "--executor", "cluster"], ["validate", str(tmp_path / "missing.yaml")]):
        with pytest.raises(SystemExit) as e:
            raise SystemExit(cli.main(args + ["--store", str(tmp_path / "s.dcs")] if args[0] == "run" else args))
        assert e.value.code == 2, args
        err = capsys.readouterr().err
        assert "error:" in err and "Traceback" not in err
    assert not (tmp_path / "s.dcs").exists()
