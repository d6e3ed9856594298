"""Engine benchmarks: no-op rerun, per-item overhead, one-frame edit (on debug nodes), and memory
on a ten-minute take (the post-capture pipeline of the built-in plugins)."""

from __future__ import annotations

import os
import re
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

import dcsflow
from dcsflow import Benchmark, Figure, at_least, at_most, run_measured
from dcsflow import Journal
from dcsflow import Store

SIX_NODES = """\
dcsflow: 1
nodes:
  - {{id: src, type: debug.ramp, params: {{frames: {frames}, width: 3}}}}
  - {{id: scaled, type: debug.scale, inputs: {{x: src.y}}}}
  - {{id: smooth, type: debug.moving_average, params: {{radius: 3}}, inputs: {{x: scaled.y}}}}
  - {{id: rel, type: debug.relative, inputs: {{x: smooth.y}}}}
  - {{id: acc, type: debug.cumulative, params: {{keyframes: {keyframes}}}, inputs: {{x: rel.y}}}}
  - {{id: both, type: debug.add, inputs: {{a: acc.y, b: scaled.y}}}}
"""


def _graph(tmp: Path, frames: int):
    path = tmp / "bench.yaml"
    # keyframes every 2 s, as a tracker segmented by a person's mark-up cadence would have
    path.write_text(SIX_NODES.format(frames=frames, keyframes=list(range(0, frames, 50))))
    return dcsflow.load_graph(path)


def _run(g, tmp: Path):
    return dcsflow.run(g, str(tmp / "bench.dcs"), str(tmp / "out"), progress=False)


def noop_rerun(quick: bool):
    frames = 2000 if quick else 10_000
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        g = _graph(tmp, frames)
        t0 = time.perf_counter()
        first = _run(g, tmp)
        full = time.perf_counter() - t0
        t0 = time.perf_counter()
        g = _graph(tmp, frames)  # a rerun starts from the file, as the CLI does
        again = _run(g, tmp)
        rerun = time.perf_counter() - t0
    assert again.ran == 0 and again.cached == first.ran
    return [at_most(f"no-op rerun, 6 nodes x {frames} frames ({first.ran} items)", rerun, 2.0, "s"),
            at_most("no-op rerun / full run", rerun / full, 1.0, "ratio")]


def overhead(quick: bool):
    frames = 2500 if quick else 10_000
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        g = _graph(tmp, frames)
        t0 = time.perf_counter()
        s = _run(g, tmp)
        wall = time.perf_counter() - t0
    per_item = (wall - s.compute_seconds) / s.ran * 1000
    return [at_most(f"engine overhead per work item ({s.ran} items, serial)", per_item, 5.0, "ms")]


#: a correction that rejoins what it corrects (debug.decay: a segmented node that ends its
#: segment), between a source and a window, as landmarks.retrack sits between a tracker and a filter
REJOINING = """\
dcsflow: 1
nodes:
  - {{id: src, type: debug.ramp, params: {{frames: {frames}, width: 3}}}}
  - {{id: scaled, type: debug.scale, params: {{factor: 2.0}}, inputs: {{x: src.y}}}}
  - {{id: corrected, type: debug.decay, inputs: {{x: scaled.y}}}}
  - {{id: smooth, type: debug.moving_average, params: {{radius: 3}}, inputs: {{x: corrected.y}}}}
  - {{id: both, type: debug.add, inputs: {{a: smooth.y, b: scaled.y}}}}
"""


def _edited_share(tmp: Path, graph_text: str, frame: int) -> tuple[float, int, int]:
    """Percent of a graph's items a journal edit at ``frame`` reruns (and the two counts)."""
    path = tmp / "bench.yaml"
    path.write_text(graph_text)
    full = _run(dcsflow.load_graph(path), tmp)
    Journal(Store.open(str(tmp / "bench.dcs")).engine_dir).set("debug", frame, "y", [9.0, 9.0, 9.0])
    again = _run(dcsflow.load_graph(path), tmp)
    return 100.0 * again.ran / full.ran, again.ran, full.ran


def edit_one_frame(quick: bool):
    frames = 1000
    with tempfile.TemporaryDirectory() as d:
        share, ran, items = _edited_share(Path(d), SIX_NODES.format(frames=frames,
                                                                   keyframes=list(range(0, frames, 50))), 510)
    with tempfile.TemporaryDirectory() as d:
        rejoin, ran2, items2 = _edited_share(Path(d), REJOINING.format(frames=frames), 100)
    return [at_most(f"items rerun after editing frame 510 of {frames} ({ran} of {items})", share, 5.0, "%"),
            at_most(f"items rerun after editing frame 100 of {frames}, the correction rejoining ({ran2} of {items2})",
                    rejoin, 5.0, "%")]

#: after capture: a mesh sequence (the synthetic performance's) as scans, landmarks placed and
#: tracked, edits, FAPs, the conformer, the filter and every exporter
POST_CAPTURE = """\
dcsflow: 1
nodes:
  - {{id: performance, type: synthetic.performance, params: {{frames: {frames}}}}}
  - {{id: scan, type: mesh.from_sequence, inputs: {{mesh: performance.mesh, topology: performance.topology,
     colours: performance.albedo}}, truth: [mesh]}}
  - {{id: place, type: landmarks.place, inputs: {{scan: scan.scan}}}}
  - {{id: track, type: landmarks.project, inputs: {{scan: scan.scan, start: place.keyframe}}}}
  - {{id: landmarks, type: landmarks.edits, inputs: {{landmarks: track.landmarks, confidence: track.confidence}}}}
  - {{id: faps, type: fap.encode, inputs: {{landmarks: landmarks.landmarks}}}}
  - {{id: conform, type: conform.rbf, inputs: {{scan: scan.scan, landmarks: landmarks.landmarks}}}}
  - {{id: smooth, type: filter.gaussian, inputs: {{input: conform.mesh}}}}
  - {{id: fap_file, type: export.fap, inputs: {{faps: faps.faps, fapu: faps.fapu}}}}
  - {{id: creatoon, type: export.creatoon, inputs: {{faps: faps.faps, fapu: faps.fapu}}}}
  - {{id: table, type: export.landmarks, inputs: {{landmarks: landmarks.landmarks, confidence: landmarks.confidence}}}}
  - {{id: fbx, type: export.fbx, inputs: {{mesh: smooth.output, topology: conform.topology,
     landmarks: landmarks.landmarks, pose: faps.pose}}}}
  - {{id: usd, type: export.usd, inputs: {{mesh: smooth.output, topology: conform.topology}}}}
  - {{id: pc2, type: export.pc2, inputs: {{mesh: smooth.output, topology: conform.topology}}}}
"""


def long_take(quick: bool):
    """The post-capture graph on a ten-minute take (15,000 frames) and on a tenth of it, each in
    a fresh process: peak resident memory, and how it grows with the take."""
    short, long = (60, 600) if quick else (1500, 15_000)
    runs, store_mb = {}, {}
    with tempfile.TemporaryDirectory() as d:
        for frames in (short, long):
            folder = Path(d) / str(frames)
            folder.mkdir()
            (folder / "take.yaml").write_text(POST_CAPTURE.format(frames=frames))
            runs[frames] = run_measured(folder / "take.yaml", folder / "take.dcs")
            store_mb[frames] = sum(_per_frame(Store.open(str(folder / "take.dcs"), "r"), frames).values())
    a, b = runs[short], runs[long]
    return [
        at_most(f"post-capture graph, {long} frames: peak resident memory", b.peak_mb, 1536.0, "MB"),
        at_most(f"peak memory on {long} frames / on {short}", b.peak_mb / a.peak_mb, 1.3, "ratio"),
        Figure(f"peak resident memory on {short} frames", round(a.peak_mb), "MB", "(for information)", True),
        Figure(f"its store on {long} frames, a frame (in all)",
               f"{store_mb[long]:.3f} ({store_mb[long] * long / 1e3:.1f} GB)", "MB", "(for information)", True),
        Figure(f"seconds a frame on {long} frames", round(b.summary.seconds / long, 3), "s",
               "(for information)", True),
    ]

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


@contextmanager
def _environment(values: dict):
    """os.environ with these values while inside (what a fresh process or a Dask worker starts with)."""
    old = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _array_paths(group, prefix: str = "") -> dict:
    """Every array under a Zarr group, by its path."""
    out = {f"{prefix}{name}": arr for name, arr in group.arrays()}
    for name, sub in group.groups():
        out |= _array_paths(sub, f"{prefix}{name}/")
    return out


def _zarr_root(location: Path | str):
    """A store's root group, read with plain zarr (through its fsspec store at a URL)."""
    import zarr
    if "://" in str(location):
        from zarr.storage import FsspecStore
        return zarr.open_group(FsspecStore.from_url(str(location), read_only=True), mode="r")
    return zarr.open_group(str(location), mode="r")


def _same_arrays(a: Path | str, b: Path | str) -> bool:
    """Whether two stores hold the same arrays, element for element (NaN equal to NaN), read one
    array at a time."""
    import numpy as np
    left, right = (_array_paths(_zarr_root(s)["nodes"]) for s in (a, b))
    return left.keys() == right.keys() and all(
        left[k].dtype == right[k].dtype
        and np.array_equal(left[k][...], right[k][...], equal_nan=left[k].dtype.kind == "f") for k in left)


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
    with tempfile.TemporaryDirectory() as d, _environment(ONE_THREAD), \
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
        same = _same_arrays(Path(d) / "serial" / "s.dcs", Path(d) / "dask" / "s.dcs")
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


def _same_files(a: Path, b: Path) -> bool:
    """Whether two output folders hold the same files, byte for byte."""
    files = [sorted(p.relative_to(top) for p in top.rglob("*") if p.is_file()) for top in (a, b)]
    return bool(files[0]) and files[0] == files[1] and all((a / f).read_bytes() == (b / f).read_bytes()
                                                           for f in files[0])


def url_store(quick: bool):
    """The README's demo, a short take, on a local store and on an S3 store (moto's S3 server on
    127.0.0.1, in this process): serially, then on 2 Dask workers. Every array of the stores
    equal, and every exported file; the seconds of each run."""
    from .s3server import S3Server
    if not DEMO.exists():
        raise RuntimeError(f"{DEMO}: the demo graph is not there (a source checkout has it)")
    frames = 4 if quick else 10
    server = S3Server()
    try:
        with tempfile.TemporaryDirectory() as d, _environment(server.env):
            graph = Path(d) / "demo.yaml"
            graph.write_text(KEEPING_DEMO.format(demo=DEMO, frames=frames, keep=""))
            stores = {"local": Path(d) / "local.dcs", "S3": server.url("demo.dcs"),
                      "S3, 2 Dask workers": server.url("demo.dcs")}
            options = {"S3, 2 Dask workers": {"executor": "dask", "workers": 2}}
            seconds = {name: run_measured(graph, store, Path(d) / f"out{i}", **options.get(name, {})).summary.seconds
                       for i, (name, store) in enumerate(stores.items())}
            same = {name: _same_arrays(stores["local"], stores[name]) and _same_files(Path(d) / "out0",
                                                                                      Path(d) / f"out{i}")
                    for i, name in enumerate(stores) if name != "local"}
    finally:
        server.stop()
    return [
        *(Figure(f"{name}: every array and every exported file equal to the local store's", int(ok), "bool", "== 1",
                 ok) for name, ok in same.items()),
        *(Figure(f"demo, {frames} frames: seconds, {name}", round(t, 1), "s", "(for information)", True)
          for name, t in seconds.items()),
    ]


#: the README's demo, taken as it stands (a shorter take when quick), with its intermediates kept
DEMO = Path(dcsflow.__file__).resolve().parents[1] / "graphs" / "demo.yaml"
KEEPING_DEMO = """\
dcsflow: 1
extends: {demo}
override:
  performance:
    params: {{frames: {frames}, identity_seed: 3, expression_seed: 0}}
{keep}"""


def _per_frame(store: Store, frames: int) -> dict[str, float]:
    """MB a frame each node's outputs take in the store."""
    nodes = {name.split("/", 1)[0] for name in store.files.below("nodes") if "/" in name}
    return {n: store.stored_bytes(n) / frames / 1e6 for n in sorted(nodes)}


def _edit_loop(graph: Path, store: Path, frames: int, frame: int, mm: float) -> dict:
    """Move landmark 2.1 by ``mm`` along x at ``frame`` (a journal edit, as dcsflow landmarks edit
    makes) and run the graph again in a fresh process: its seconds, items run, and how many frames
    after the edited one landmarks.retrack tracked again (its status: not the track's own). The
    edit is undone after, and the store run back to the track."""
    st = Store.open(str(store))
    labels = list(st.labels("landmarks", "landmarks"))
    xyz = st.read_frames("landmarks", "landmarks", range(frame, frame + 1))[0][labels.index("2.1")]
    Journal(st.engine_dir).set("landmarks", frame, "2.1", [float(xyz[0]) + mm, float(xyz[1]), float(xyz[2])])
    summary = run_measured(graph, store).summary
    status = Store.open(str(store), "r").read_frames("landmarks", "status", range(frame + 1, frames))
    Journal(st.engine_dir).undo()
    run_measured(graph, store)  # back to the track, for the next edit
    partial = sum(n.partial for n in summary.nodes.values())
    return {"frame": frame, "mm": mm, "seconds": summary.seconds, "ran": summary.ran, "partial": partial,
            "retracked": int((status[:, 0] != 0).sum())}


def demo(quick: bool):
    """The README's demo from scratch in a fresh process, its intermediates kept: its seconds, peak
    memory, the bytes its store and exports take a frame (and which nodes take the most bytes and
    the most seconds); then ``dcsflow gc`` by the demo's own graph, and the store a frame without
    its intermediates; then the edit loop: a touch-up (0.3 mm) and a correction (2 mm), each run
    again."""
    if not DEMO.exists():
        raise RuntimeError(f"{DEMO}: the demo graph is not there (a source checkout has it)")
    frames = 10 if quick else 50
    dropping = [n for n, b in dcsflow.load_graph(DEMO).nodes.items() if not b.decl.keep]
    with tempfile.TemporaryDirectory() as d:
        graph = Path(d) / "demo.yaml"
        graph.write_text(KEEPING_DEMO.format(demo=DEMO, frames=frames,
                                             keep="".join(f"  {n}:\n    keep: true\n" for n in dropping)))
        got = run_measured(graph, Path(d) / "demo.dcs")
        kept = _per_frame(Store.open(str(Path(d) / "demo.dcs"), "r"), frames)
        exports = sum(f.stat().st_size for f in (Path(d) / "out").rglob("*") if f.is_file()) / frames / 1e6
        graph.write_text(graph.read_text().replace("keep: true", "keep: false"))
        dcsflow.collect(dcsflow.load_graph(graph), str(Path(d) / "demo.dcs"))
        dropped = _per_frame(Store.open(str(Path(d) / "demo.dcs"), "r"), frames)
        touch_up = _edit_loop(graph, Path(d) / "demo.dcs", frames, min(30, frames - 5), 0.3)
        correction = _edit_loop(graph, Path(d) / "demo.dcs", frames, min(10, frames - 5), 2.0)
    largest = sorted(kept.items(), key=lambda kv: -kv[1])[:6]
    slowest = sorted(got.summary.nodes.items(), key=lambda kv: -kv[1].seconds)[:6]
    items = got.summary.ran
    return [
        at_most(f"a {touch_up['mm']} mm edit of landmark 2.1 at frame {touch_up['frame']}: the run after it",
                touch_up["seconds"], 10.0, "s"),
        at_most("  frames tracked again after the edited one", touch_up["retracked"], 5, "frames"),
        Figure(f"  items run ({touch_up['ran']} of {items}), of them computing only some frames", touch_up["partial"],
               "items", "(for information)", True),
        Figure(f"a {correction['mm']} mm correction at frame {correction['frame']}: the run after it",
               round(correction["seconds"], 1), "s", "(for information)", True),
        Figure("  frames tracked again after the edited one", correction["retracked"], "frames", "(for information)",
               True),
        at_most(f"demo, {frames} frames from scratch", got.summary.seconds, 120.0 * frames / 50, "s"),
        at_most("its store a frame, intermediates kept", sum(kept.values()), 5.0, "MB"),
        at_most(f"its store a frame, {', '.join(dropping) or 'nothing'} dropped (keep: false)", sum(dropped.values()),
                2.0, "MB"),
        Figure("its exports a frame", round(exports, 2), "MB", "(for information)", True),
        Figure("its peak resident memory", round(got.peak_mb), "MB", "(for information)", True),
        *(Figure(f"store a frame: {n}", round(mb, 2), "MB", "(for information)", True) for n, mb in largest),
        *(Figure(f"seconds a frame: {n}", round(s.seconds / frames, 3), "s", "(for information)", True)
          for n, s in slowest),
    ]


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
    Benchmark("engine.commands", "the commands a TD types: validate, plugins, a malformed graph refused", commands,
              covers=("dcsflow.engine",)),
    Benchmark("engine.noop_rerun", "a rerun with nothing changed plans and finishes quickly", noop_rerun,
              covers=("dcsflow.engine",)),
    Benchmark("engine.overhead", "engine time per work item beyond the nodes' own compute", overhead,
              covers=("dcsflow.engine",)),
    Benchmark("engine.edit_one_frame", "a one-frame journal edit reruns only what reads that frame", edit_one_frame,
              covers=("dcsflow.engine",)),
    Benchmark("engine.long_take", "memory of the post-capture graph on a ten-minute take", long_take,
              covers=("dcsflow.engine", "dcs_fap", "dcs_conform", "dcs_filter", "dcs_export")),
    Benchmark("engine.dask_speedup", "the stereo-heavy part of the demo on 2 Dask workers against serial",
              dask_speedup,
              covers=("dcsflow.engine", "dcs_synthetic", "dcs_stereo", "dcs_mesh")),
    Benchmark("engine.url_store", "the demo on an S3 store (moto's server) against a local one: the same bytes",
              url_store,
              covers=("dcsflow", "dcs_capture", "dcs_synthetic", "dcs_stereo", "dcs_mesh", "dcs_texture",
                      "dcs_landmarks", "dcs_fap", "dcs_conform", "dcs_filter", "dcs_blendshapes", "dcs_export",
                      "dcs_markup")),
    Benchmark("engine.demo", "the README's demo from scratch: its time and what its store takes a frame", demo,
              covers=("dcsflow", "dcs_capture", "dcs_synthetic", "dcs_stereo", "dcs_mesh", "dcs_texture",
                      "dcs_landmarks", "dcs_fap", "dcs_conform", "dcs_filter", "dcs_blendshapes", "dcs_export",
                      "dcs_markup")),
    Benchmark("engine.test_suite", "the README's test commands, timed: the fast tier and the full suite", suite_times,
              covers=("dcsflow", "dcs_capture", "dcs_synthetic", "dcs_stereo", "dcs_mesh", "dcs_texture",
                      "dcs_landmarks", "dcs_fap", "dcs_conform", "dcs_filter", "dcs_blendshapes", "dcs_export",
                      "dcs_markup")),
]
