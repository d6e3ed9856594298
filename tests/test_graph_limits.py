"""Graph files that could hang the reader or exhaust the machine (alias bombs, deep nesting, huge
files, symlink loops, rings of nodes): each is refused within two seconds, exit 2, naming the file
and line, and a YAML merge key, which is valid YAML, is read as YAML says."""

from __future__ import annotations

import io
import os
import time
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings, strategies as st

from dcsflow.engine import cli
from dcsflow.engine import yamlsource
from conftest import DATA, write_graph

LIMIT_S = 2.0
HEAD = "dcsflow: 1\nnodes:\n  - {id: src, type: debug.ramp}\n  - id: csv\n    type: debug.summary\n"


@pytest.fixture(autouse=True, scope="module")
def _plugins_loaded(tmp_path_factory):
    """Load the plugins once before any timing: the limit is on reading a bad graph, not on a
    process's first imports (which `dcsflow bench` times on their own, docs/performance.md)."""
    _validate(write_graph(tmp_path_factory.mktemp("warm"), HEAD))


def _validate(path: Path) -> tuple[int, str, float]:
    # this thread's CPU time: neither the suite's other worker nor a thread pool left spinning by
    # an earlier test in this process counts against the reader
    err = io.StringIO()
    t0 = time.thread_time()
    with redirect_stdout(io.StringIO()), redirect_stderr(err):
        code = cli.main(["validate", str(path)])
    return code, err.getvalue(), time.thread_time() - t0


def _bomb(levels: int, fan: int, mapping: bool) -> str:
    """A param value that expands to fan**levels strings through aliases."""
    rows = ["        a0: &a0 lol"]
    for i in range(1, levels + 1):
        items = [f"k{j}: *a{i - 1}" for j in range(fan)] if mapping else [f"*a{i - 1}"] * fan
        rows.append(f"        a{i}: &a{i} " + ("{" + ", ".join(items) + "}" if mapping else "[" + ", ".join(items) + "]"))
    return "    params:\n      filename:\n" + "\n".join(rows) + "\n"


def _expanded_and_depth(text: str) -> tuple[int, int]:
    """Values with aliases expanded and nesting depth, counted on PyYAML's composed node graph
    (shared nodes counted once per use): a count independent of the reader's event pass."""
    memo: dict[int, tuple[int, int]] = {}

    def walk(node) -> tuple[int, int]:
        if id(node) not in memo:
            if isinstance(node, yaml.ScalarNode):
                memo[id(node)] = (1, 0)
            else:
                kids = [k for pair in node.value for k in pair] if isinstance(node, yaml.MappingNode) else node.value
                counts = [walk(k) for k in kids]
                memo[id(node)] = (1 + sum(c for c, _ in counts), 1 + max((d for _, d in counts), default=0))
        return memo[id(node)]
    return walk(yaml.compose(text, Loader=yaml.CSafeLoader))


@settings(max_examples=25, deadline=None, suppress_health_check=list(HealthCheck))
@given(depth=st.integers(0, 400), levels=st.integers(0, 9), fan=st.integers(1, 12), mapping=st.booleans(),
       flat=st.sampled_from([0, 10, 5_000, 60_000, 250_000]))
def test_random_nesting_aliases_and_sizes(tmp_path_factory, depth, levels, fan, mapping, flat):
    tmp = tmp_path_factory.mktemp("limits")
    nested = "[" * depth + "1" + "]" * depth
    text = HEAD + (_bomb(levels, fan, mapping).replace("filename:\n", f"filename:\n        deep: {nested}\n", 1)
                   if levels else f"    params: {{filename: {nested}}}\n")
    text += "  - id: big\n    type: debug.fail\n    params: {fail_at: [" + ", ".join(["7"] * flat) + "]}\n"
    path = write_graph(tmp, text)
    code, err, seconds = _validate(path)
    assert seconds < LIMIT_S, (seconds, depth, levels, fan, flat)
    assert code == 2 and err.startswith(f"error: {path}:") and "Traceback" not in err, err
    values, nesting = _expanded_and_depth(text)
    over = nesting > yamlsource.MAX_DEPTH or values > yamlsource.MAX_VALUES
    said = "nested more than" in err or "aliases are expanded" in err
    assert said == over, (err, nesting, values)


def test_a_graph_file_past_the_size_limit(tmp_path):
    path = write_graph(tmp_path, HEAD + "    params: {filename: '" + "x" * (yamlsource.MAX_FILE_BYTES + 10) + "'}\n")
    code, err, seconds = _validate(path)
    assert code == 2 and seconds < LIMIT_S and "a graph file is at most 1,048,576 bytes" in err, err


def test_a_graph_file_that_is_a_symlink_loop(tmp_path):
    loop = tmp_path / "loop.yaml"
    os.symlink(loop, loop)
    code, err, seconds = _validate(loop)
    assert code == 2 and seconds < LIMIT_S and "Traceback" not in err
    assert "loop.yaml: cannot read graph file" in err and "symbolic links" in err, err


def test_a_merge_key_is_read_as_yaml_says(tmp_path):
    path = write_graph(tmp_path, """\
dcsflow: 1
nodes:
  - {id: src, type: debug.ramp, params: &base {frames: 30, width: 2}}
  - id: other
    type: debug.ramp
    params:
      <<: *base
      width: 5
""")
    from dcsflow.engine import graph
    g = graph.load(path)
    assert g.nodes["other"].params["frames"] == 30 and g.nodes["other"].params["width"] == 5


def test_a_ring_of_nodes_names_one_cycle_at_once():
    path = DATA / "bad_graphs" / "ring_of_forty.yaml"
    code, err, seconds = _validate(path)
    assert code == 2 and seconds < LIMIT_S
    assert len(err.splitlines()) == 1 and err.count("cycle") == 1, err
