"""Benchmark of the README's test commands, timed as a developer waits for them: the fast tier and
the full suite, none of their tests failed, in error or skipped."""

from __future__ import annotations

import re
import time
from pathlib import Path

from dcsflow import Benchmark, Figure, at_most

from .benchlib import DEMO


#: the README's two test commands: the fast tier for the developer's loop, and the full suite CI runs
TEST_TIERS = (("the fast tier", ["-m", "not slow"], 3.0), ("the full suite", [], 10.0))


_PYTEST_COUNT = re.compile(r"(\d+) (passed|failed|errors?|skipped|xfailed|xpassed)")


def pytest_counts(summary: str) -> dict[str, int]:
    """The counts in pytest's last line ("3 failed, 590 passed, 2 skipped, 1 error in 231.05s"), by
    kind: {"failed": 3, "passed": 590, "skipped": 2, "error": 1}; {} for a line that has none."""
    return {("error" if kind.startswith("error") else kind): int(n) for n, kind in _PYTEST_COUNT.findall(summary)}


def _pytest(checkout: Path, args: list[str]) -> tuple[float, dict[str, int], list[str]]:
    """``python -m pytest -q -n 2 ARGS`` in the checkout: its wall seconds, the counts of its
    summary line ({"passed": 595, "skipped": 2}) and the tests that failed or erred (their reasons
    printed to stderr); RuntimeError when pytest gives no summary."""
    import subprocess
    import sys
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-n", "2", "-p", "no:cacheprovider", *args],
                          cwd=checkout, capture_output=True, text=True, check=False)
    seconds = time.perf_counter() - t0
    counts = pytest_counts(done.stdout.strip().splitlines()[-1] if done.stdout.strip() else "")
    if not counts:
        raise RuntimeError(f"pytest {' '.join(args)} in {checkout} gave no summary (exit {done.returncode}): "
                           f"{(done.stdout + done.stderr)[-2000:]}")
    lines = [line for line in done.stdout.splitlines() if line.startswith(("FAILED ", "ERROR "))]
    for line in lines:  # pytest's own one-line reason, for whoever reruns the test
        print(f"  pytest {' '.join(args)}: {line}", file=sys.stderr)
    return seconds, counts, [line.split()[1] for line in lines]


def suite_times(quick: bool):
    """The README's test commands in the source checkout dcsflow is installed from, timed from start
    to exit as a developer waits for them (the fast tier only when quick: the full suite takes
    minutes): skipped where there is no checkout."""
    checkout = DEMO.parents[1]
    if not (checkout / "tests").is_dir():
        return [Figure(f"no tests folder in {checkout} (a source checkout has it)", 0, "", "skipped", False)]
    figures = []
    for name, args, minutes in TEST_TIERS[:1] if quick else TEST_TIERS:
        seconds, counts, failed = _pytest(checkout, args)
        command = " ".join(["python -m pytest -q -n 2", *(f'"{a}"' if " " in a else a for a in args)])
        figures += tier_figures(f"{name}: {command}", seconds, minutes, counts, failed)
    return figures


def tier_figures(name: str, seconds: float, minutes: float, counts: dict[str, int], failed: list[str]) -> list[Figure]:
    """A test tier's figures: its time against ``minutes``, and none of its tests failed, in error
    or skipped (a test that skips checks nothing)."""
    total = sum(counts.values())
    failing = counts.get("failed", 0) + counts.get("error", 0)
    skipped = counts.get("skipped", 0)
    return [at_most(f"{name}, {total} tests", seconds / 60, minutes, "min"),
            Figure("  of them failed or in error" + (f" ({', '.join(failed)})" if failed else ""), failing, "tests",
                   "== 0", failing == 0),
            Figure("  skipped (a test that skips checks nothing)", skipped, "tests", "== 0", skipped == 0)]


BENCHMARKS = [
    Benchmark("engine.test_suite", "the README's test commands, timed: the fast tier and the full suite", suite_times,
              covers=("dcsflow", "dcs_capture", "dcs_synthetic", "dcs_stereo", "dcs_mesh", "dcs_texture",
                      "dcs_landmarks", "dcs_fap", "dcs_conform", "dcs_filter", "dcs_blendshapes", "dcs_export",
                      "dcs_markup")),
]
