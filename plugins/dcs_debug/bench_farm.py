"""Benchmark of a farm: the stereo-heavy part of the demo on 2 Dask workers against serial."""

from __future__ import annotations

import tempfile
from pathlib import Path

from dcsflow import Benchmark, Figure, at_least, run_measured

from .benchlib import environment, same_arrays


#: the stereo-heavy part of the demo: the performance, the 4-pod rig and stereo from every pod
STEREO_PART = """\
dcsflow: 1
frame_chunk: {chunk}
nodes:
  - {{id: performance, type: synthetic.performance, params: {{frames: {frames}, identity_seed: 3}}}}
  - {{id: rig, type: synthetic.rig, inputs: {{mesh: performance.mesh, topology: performance.topology,
     albedo: performance.albedo}}}}
  - {{id: stereo, type: stereo.sgbm, inputs: {{mono: rig.mono, colour: rig.colour, calibration: rig.calibration}}}}
"""


#: every thread pool held to one thread: BLAS, OpenMP (Open3D), OpenCV and the plugins' own
ONE_THREAD = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "DCSFLOW_THREADS": "1"}


def _two_at_once(graph: Path, folder: Path) -> float:
    """The graph run serially in two fresh processes at once, each on a store of its own: the
    slower's seconds. Against one run alone, what the machine itself loses to two busy processes
    (shared caches, memory bandwidth), which no scheduler can win back."""
    from concurrent.futures import ThreadPoolExecutor

    def one(name: str) -> float:
        (folder / name).mkdir()
        return run_measured(graph, folder / name / "s.dcs").summary.seconds
    with ThreadPoolExecutor(2) as pool:
        return max(pool.map(one, ("together_a", "together_b")))


def dask_speedup(quick: bool):
    """The stereo-heavy part of the demo, serial and then on 2 Dask workers, each process held to
    one thread, so that the ratio measures scheduling and I/O, not threads contending for cores.
    The workers are a LocalCluster started before the run, as a farm's are. Both stores must hold
    the same arrays, element for element. Between them, two serial runs at once: what the machine
    gives two busy processes, the ceiling of the ratio here."""
    import dask
    from dask.distributed import LocalCluster

    from dcsflow import DASK_WORKER_ENVIRON
    frames, chunk = (8, 2) if quick else (40, 5)
    with tempfile.TemporaryDirectory() as d, environment(ONE_THREAD), \
            dask.config.set({"distributed.nanny.pre-spawn-environ": dict.fromkeys(DASK_WORKER_ENVIRON)}):
        graph_path = Path(d) / "stereo.yaml"
        graph_path.write_text(STEREO_PART.format(frames=frames, chunk=chunk))
        (Path(d) / "serial").mkdir()
        serial = run_measured(graph_path, Path(d) / "serial" / "s.dcs").summary
        together = _two_at_once(graph_path, Path(d))
        (Path(d) / "dask").mkdir()
        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
            farm = run_measured(graph_path, Path(d) / "dask" / "s.dcs", executor="dask",
                                scheduler=cluster.scheduler_address).summary
        same = same_arrays(Path(d) / "serial" / "s.dcs", Path(d) / "dask" / "s.dcs")
    items = serial.ran
    overhead_ms = (2 * farm.seconds - serial.seconds) / items * 1000
    slowdown = together / serial.seconds
    busy = {name: sum(n.seconds for n in s.nodes.values()) for name, s in (("serial", serial), ("farm", farm))}
    return [
        at_least(f"stereo-heavy part, {frames} frames, one thread a process: serial / 2 Dask workers",
                 serial.seconds / farm.seconds, 1.8, "ratio"),
        Figure(f"Dask's cost a work item beyond serial ({items} items: 2 x workers' seconds - serial's)",
               round(overhead_ms), "ms", "(for information)", True),
        Figure("  of it, the items' own time on the workers beyond serial's, a work item",
               round((busy["farm"] - busy["serial"]) / items * 1000), "ms", "(for information)", True),
        Figure("  of it, the workers idle (waiting on the scheduler, the driver or what an item needs), a work "
               "item", round((2 * farm.seconds - busy["farm"]) / items * 1000), "ms", "(for information)", True),
        Figure("  less the serial run's own time outside its items (planning, the manifest), a work item",
               round((serial.seconds - busy["serial"]) / items * 1000), "ms", "(for information)", True),
        Figure("two serial runs at once, one thread each: the slower's seconds / one run alone", round(slowdown, 3),
               "ratio", "(for information)", True),
        Figure("  so the most 2 workers can give on this machine: 2 / that", round(2 / slowdown, 3), "ratio",
               "(for information)", True),
        Figure("serial seconds, one thread", round(serial.seconds, 1), "s", "(for information)", True),
        Figure("2 Dask workers seconds, one thread each", round(farm.seconds, 1), "s", "(for information)", True),
        Figure("every array of the two stores equal", int(same), "bool", "== 1", same),
    ]


BENCHMARKS = [
    Benchmark("engine.dask_speedup", "the stereo-heavy part of the demo on 2 Dask workers against serial",
              dask_speedup,
              covers=("dcsflow.engine", "dcs_synthetic", "dcs_stereo", "dcs_mesh")),
]
