"""``dcsflow bench``: the benchmark suite. Plugins contribute benchmarks through a hook.

A benchmark measures its figures against a baseline run in the same process, so the result is a
ratio or a budget on this machine, and states its target. ``--quick`` runs smaller sizes (for CI).
"""

from __future__ import annotations

import io
import json
import numbers
import os
import platform
import subprocess
import sys
from contextlib import redirect_stdout
from dataclasses import dataclass
from pathlib import Path
from typing import Callable


@dataclass
class Figure:
    name: str
    value: float | str  # a number, or several in one line of text ("0.40 / 2.00 / 6.32")
    unit: str
    target: str  # e.g. "<= 2.0"
    ok: bool

    def to_json(self) -> dict:
        """Plain JSON types, whatever the benchmark computed with (a NumPy bool, int64 or float64):
        a count stays an integer."""
        if isinstance(self.value, str):
            value = self.value
        else:
            value = int(self.value) if isinstance(self.value, numbers.Integral) else float(self.value)
        return {"name": self.name, "value": value, "unit": self.unit, "target": self.target, "ok": bool(self.ok)}


def at_most(name: str, value: float, limit: float, unit: str) -> Figure:
    return Figure(name, round(value, 4), unit, f"<= {limit}", value <= limit)


def at_least(name: str, value: float, limit: float, unit: str) -> Figure:
    return Figure(name, round(value, 4), unit, f">= {limit}", value >= limit)


@dataclass
class Benchmark:
    name: str
    doc: str
    run: Callable[[bool], list[Figure]]


def _cpuinfo(key: str) -> str:
    """The first value /proc/cpuinfo gives for a key ("model name", "flags"), or ""."""
    try:
        with open("/proc/cpuinfo") as f:
            return next((line.split(":", 1)[1].strip() for line in f if line.startswith(key)), "")
    except OSError:
        return ""


def _vector_units() -> str:
    """The widest vector units the CPU has (AVX-512, AVX2), as the numeric libraries choose their
    code paths by them: two CPUs of one name may differ here, and so may their figures."""
    flags = _cpuinfo("flags").split()
    return "AVX-512" if "avx512f" in flags else "AVX2" if "avx2" in flags else ""


def machine() -> dict:
    mem = 0
    try:
        mem = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError):
        pass
    return {"cpu": _cpuinfo("model name") or platform.processor() or platform.machine(), "cores": os.cpu_count(), "memory_gib": round(mem / 2**30, 1),
            "vector_units": _vector_units(), "python": platform.python_version(), "system": platform.platform()}


def run_graph(graph: Path, store: Path, *extra: str) -> dict:
    """``dcsflow run GRAPH --store STORE --json`` (outputs beside the store, in ``out``), in this
    process: its JSON summary; RuntimeError if the run fails."""
    from . import cli
    buf = io.StringIO()
    with redirect_stdout(buf):
        code = cli.main(["run", str(graph), "--store", str(store), "--out", str(store.parent / "out"), "--json", *extra])
    if code != 0:
        raise RuntimeError(f"the benchmark's graph failed (exit {code})")
    return json.loads(buf.getvalue().strip().splitlines()[-1])


# a run in a fresh interpreter that reports its peak resident memory (VmHWM: ru_maxrss would carry
# the parent's peak across fork and exec)
_MEASURED = """
import io, json, resource, sys
from contextlib import redirect_stdout
from dcsflow.engine import cli
buf = io.StringIO()
with redirect_stdout(buf):
    code = cli.main(["run", *sys.argv[1:], "--json"])
summary = json.loads(buf.getvalue().strip().splitlines()[-1])
try:
    hwm = next(int(line.split()[1]) for line in open("/proc/self/status") if line.startswith("VmHWM:"))
except (OSError, StopIteration):
    hwm = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps({"code": code, "summary": summary, "peak_mb": hwm / 1024}))
"""


def run_measured(graph: Path, store: Path | str, *extra: str, out: Path | None = None) -> dict:
    """``dcsflow run GRAPH --store STORE`` (outputs in ``out``, by default beside a local store) in
    a fresh process: {"summary": its JSON summary, "peak_mb": its peak resident memory};
    RuntimeError if it fails."""
    out = out or Path(store).parent / "out"
    done = subprocess.run([sys.executable, "-c", _MEASURED, str(graph), "--store", str(store),
                           "--out", str(out), *extra], capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"the benchmark's graph {graph.name} failed: {done.stderr[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])
