"""``dcsflow bench``: the benchmark suite. Plugins contribute benchmarks through a hook.

A benchmark measures its figures against a baseline run in the same process, so the result is a
ratio or a budget on this machine, and states its target. ``--quick`` runs smaller sizes (for CI).
"""

from __future__ import annotations

import numbers
import os
import pickle
import platform
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Callable

if TYPE_CHECKING:
    from .driver import RunSummary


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
    #: the packages and modules (dotted names) whose code its figures depend on besides the package
    #: defining ``run``: a change to one makes its table in the docs stale (dcsflow.engine.staleness)
    covers: tuple[str, ...] = ()

    def covered(self) -> tuple[str, ...]:
        """What its figures depend on: the package defining ``run``, and ``covers``."""
        return tuple(dict.fromkeys((self.run.__module__.rsplit(".", 1)[0], *self.covers)))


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


def run_graph(graph: Path | str, store: Path | str, out: Path | str | None = None, **options) -> RunSummary:
    """Run a graph in this process, as ``dcsflow run GRAPH --store STORE`` does, its outputs in
    ``out`` (by default ``out`` beside the store): the driver's summary. ``options`` are the
    driver's (``dcsflow.run``): ``until``, ``force``, ``frames``, ``executor``, ``scheduler``,
    ``workers``... A graph or a store that is not right raises as the driver raises it
    (GraphErrors, UserError, StoreError); RuntimeError if a work item fails."""
    from . import driver
    from . import graph as graph_mod
    summary = driver.run(graph_mod.load(graph), str(store), str(out or Path(store).parent / "out"),
                         progress=False, warn=_warn, **options)
    if summary.failed:
        raise RuntimeError(f"the benchmark's graph {Path(graph).name} failed: {'; '.join(summary.failures)}")
    return summary


def _warn(line: str) -> None:
    print(f"warning: {line}", file=sys.stderr)


@dataclass
class MeasuredRun:
    """A graph run in a process of its own (``run_measured``)."""

    summary: RunSummary  # the driver's summary of the run
    peak_mb: float  # the process's peak resident memory, MB
    cpu_seconds: float = 0.0  # the CPU time the process spent, all its threads (the driver's own work)


# the fresh interpreter of run_measured: it reads the call from, and writes its MeasuredRun to, the
# folder it is given
_MEASURED = "import sys; from dcsflow.engine.bench import _measure_here; _measure_here(sys.argv[1])"


def run_measured(graph: Path | str, store: Path | str, out: Path | str | None = None, **options) -> MeasuredRun:
    """``run_graph(graph, store, out, **options)`` in a fresh process, so that its peak resident
    memory is its own: the driver's summary and that peak. RuntimeError if the run fails (with the
    end of what the process printed on stderr)."""
    with tempfile.TemporaryDirectory() as folder:
        (Path(folder) / "call.pickle").write_bytes(pickle.dumps((graph, store, out, options)))
        done = subprocess.run([sys.executable, "-c", _MEASURED, folder], capture_output=True, text=True, check=False)
        if done.returncode != 0:
            raise RuntimeError(f"the benchmark's graph {Path(graph).name} failed: {done.stderr[-2000:]}")
        return pickle.loads((Path(folder) / "run.pickle").read_bytes())


def _measure_here(folder: str) -> None:
    """The fresh process of ``run_measured``: the run, then the process's peak resident memory
    (VmHWM: ru_maxrss would carry the parent's peak across fork and exec)."""
    graph, store, out, options = pickle.loads((Path(folder) / "call.pickle").read_bytes())
    summary = run_graph(graph, store, out, **options)
    cpu = time.process_time()
    try:
        with open("/proc/self/status") as f:
            kib = next(int(line.split()[1]) for line in f if line.startswith("VmHWM:"))
    except (OSError, StopIteration):
        import resource
        kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    (Path(folder) / "run.pickle").write_bytes(pickle.dumps(MeasuredRun(summary, kib / 1024, cpu)))
