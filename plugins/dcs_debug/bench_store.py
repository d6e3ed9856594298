"""Benchmark of a store at a URL: the demo on an S3 store (moto's server in this process) against a
local store, serially and on Dask workers: the same bytes."""

from __future__ import annotations

import tempfile
from pathlib import Path

from dcsflow import Benchmark, Figure, run_measured

from .benchlib import DEMO, KEEPING_DEMO, environment, same_arrays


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
        with tempfile.TemporaryDirectory() as d, environment(server.env):
            graph = Path(d) / "demo.yaml"
            graph.write_text(KEEPING_DEMO.format(demo=DEMO, frames=frames, keep=""))
            stores = {"local": Path(d) / "local.dcs", "S3": server.url("demo.dcs"),
                      "S3, 2 Dask workers": server.url("demo.dcs")}
            options = {"S3, 2 Dask workers": {"executor": "dask", "workers": 2}}
            seconds = {name: run_measured(graph, store, Path(d) / f"out{i}", **options.get(name, {})).summary.seconds
                       for i, (name, store) in enumerate(stores.items())}
            same = {name: same_arrays(stores["local"], stores[name]) and _same_files(Path(d) / "out0",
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


BENCHMARKS = [
    Benchmark("engine.url_store", "the demo on an S3 store (moto's server) against a local one: the same bytes",
              url_store,
              covers=("dcsflow", "dcs_capture", "dcs_synthetic", "dcs_stereo", "dcs_mesh", "dcs_texture",
                      "dcs_landmarks", "dcs_fap", "dcs_conform", "dcs_filter", "dcs_blendshapes", "dcs_export",
                      "dcs_markup")),
]
