"""Benchmark of the commands a TD types, each in a fresh process: validating the demo graph,
listing the plugins, refusing the tests' malformed graphs."""

from __future__ import annotations

import os
import time

from dcsflow import Benchmark, Figure, at_most

from .benchlib import DEMO


#: the malformed graphs the tests refuse (a source checkout has them)
BAD_GRAPHS = DEMO.parents[1] / "tests" / "data" / "bad_graphs"


def _command(args: list[str], runs: int) -> tuple[float, set[int]]:
    """``dcsflow ARGS`` in fresh processes ``runs`` times: the median wall seconds and the exit codes.
    Python may cache its bytecode, as in an installed package (a test environment may have set
    PYTHONDONTWRITEBYTECODE, which makes every start compile every module)."""
    import subprocess
    import sys
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    seconds, codes = [], set()
    for _ in range(runs):
        t0 = time.perf_counter()
        codes.add(subprocess.run([sys.executable, "-m", "dcsflow", *args], capture_output=True, check=False,
                                 env=env).returncode)
        seconds.append(time.perf_counter() - t0)
    return sorted(seconds)[len(seconds) // 2], codes


def commands(quick: bool):
    """How long the commands a TD types take in a fresh process: validating the demo graph, listing
    the plugins, and refusing each of the malformed graphs of the tests."""
    bad_graphs = sorted(BAD_GRAPHS.glob("*.yaml"))
    if not DEMO.exists() or not bad_graphs:
        raise RuntimeError(f"{DEMO.parent} or {BAD_GRAPHS}: the graphs are not there (a source checkout has them)")
    runs = 3 if quick else 7
    validate, validate_codes = _command(["validate", str(DEMO)], runs)
    plugins, plugins_codes = _command(["plugins"], runs)
    bad = {p.stem: _command(["validate", str(p)], 1) for p in (bad_graphs[:5] if quick else bad_graphs)}
    slowest = max(bad, key=lambda name: bad[name][0])
    refused = sum(codes == {2} for _, codes in bad.values())
    return [
        at_most(f"dcsflow validate graphs/demo.yaml, median of {runs} fresh processes", validate, 0.5, "s"),
        Figure("  its exit status", ", ".join(map(str, sorted(validate_codes))), "", "== 0", validate_codes == {0}),
        at_most(f"dcsflow plugins, median of {runs}", plugins, 0.5, "s"),
        Figure("  its exit status", ", ".join(map(str, sorted(plugins_codes))), "", "== 0", plugins_codes == {0}),
        at_most(f"a malformed graph refused by dcsflow validate: the slowest of {len(bad)} "
                f"(tests/data/bad_graphs/{slowest}.yaml)", bad[slowest][0], 2.0, "s"),
        Figure("  of them refused with exit status 2", f"{refused} of {len(bad)}", "", "all", refused == len(bad)),
    ]


BENCHMARKS = [
    Benchmark("engine.commands", "the commands a TD types: validate, plugins, a malformed graph refused", commands,
              covers=("dcsflow.engine",)),
]
