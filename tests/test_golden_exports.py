"""The demo graph's exported files, byte for byte, against the digests recorded in
tests/data/golden/demo_short.json: a refactoring that changes no output changes no byte.

The bytes depend on the machine as well as the code: OpenCV, Open3D and BLAS take other code paths
on other CPUs (AVX-512 or not) and round differently. So the file holds one record per machine
(its CPU's vector units and the numeric libraries' versions), and the test compares with this
machine's. A change meant to alter the outputs records them anew, dropping the other machines'
records, which no longer hold (and says so in its commit):

    python tests/test_golden_exports.py --write

On a machine with no record yet, the test is skipped, saying so; at a commit whose outputs the
other records hold, this adds the machine's own:

    python tests/test_golden_exports.py --add
"""

from __future__ import annotations

import hashlib
import json
import sys
import tempfile
from pathlib import Path

import pytest

HERE = Path(__file__).parent
GRAPH = HERE / "data" / "graphs" / "demo_short.yaml"
GOLDEN = HERE / "data" / "golden" / "demo_short.json"


def environment() -> dict[str, str]:
    """What the exported bytes depend on besides the code: the CPU's vector units and the numeric
    libraries' versions."""
    import platform
    from importlib.metadata import version
    flags = next((line.split(":", 1)[1].split() for line in open("/proc/cpuinfo") if line.startswith("flags")), [])
    vector = [f for f in ("avx2", "avx512f", "amx_tile") if f in flags]
    return {"machine": platform.machine(), "vector units": " ".join(vector) or "none",
            **{name: version(name) for name in ("numpy", "scipy", "opencv-contrib-python-headless", "open3d")}}


def exported_digests(tmp: Path, options: list[str] = ()) -> dict[str, str]:
    """sha256 of every file the demo graph exports (run with ``options``), by path in the output
    folder."""
    from dcsflow import main
    out = tmp / "out"
    assert main(["run", str(GRAPH), "--store", str(tmp / "demo.dcs"), "--out", str(out), *options]) == 0
    return {str(p.relative_to(out)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(out.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory) -> tuple[Path, dict[str, str]]:
    tmp = tmp_path_factory.mktemp("demo")
    return tmp, exported_digests(tmp)


def records() -> list[dict]:
    """The recorded machines: [{"environment": ..., "digests": {path: sha256}}]."""
    return json.loads(GOLDEN.read_text())["records"]


def test_the_demo_exports_the_same_bytes(demo_run):
    """In the fast tier: it runs every node of the demo graph (about 40 s)."""
    here = environment()
    want = next((r["digests"] for r in records() if r["environment"] == here), None)
    if want is None:
        pytest.skip(f"no digests recorded on this machine ({here}): at a commit whose exports the recorded "
                    f"machines' digests hold, `python tests/test_golden_exports.py --add` records them")
    got = demo_run[1]
    assert sorted(got) == sorted(want)
    changed = [name for name in want if got[name] != want[name]]
    assert not changed, f"exports changed: {changed}"


def test_plot_trajectory_of_the_demo(demo_run, capsys):
    """`dcsflow plot trajectory` on the demo's filter: a PNG, and a clear error for a vertex it has not."""
    from dcsflow import main
    tmp, _ = demo_run
    out = tmp / "lip.png"
    assert main(["plot", "trajectory", str(tmp / "demo.dcs"), "--node", "smooth", "--vertex", "5523", "-o", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 5_000
    assert main(["plot", "trajectory", str(tmp / "demo.dcs"), "--node", "smooth", "--vertex", "99999"]) == 2
    assert "99999" in capsys.readouterr().err


@pytest.mark.slow
def test_the_demo_on_dask_gives_the_serial_runs_bytes(demo_run):
    """The demo graph on two Dask workers: the serial run's store, array for array, and its
    exports, file for file."""
    import numpy as np
    from conftest import store_arrays
    tmp, serial = demo_run
    assert exported_digests(tmp / "dask", ["--executor", "dask", "--workers", "2"]) == serial
    a, b = store_arrays(tmp / "demo.dcs"), store_arrays(tmp / "dask" / "demo.dcs")
    assert a.keys() == b.keys() and len(a) > 10
    assert [k for k in a if not np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind == "f")] == []


@pytest.mark.slow
def test_an_edit_rerun_gives_what_a_clean_run_gives(demo_run, capsys):
    """A touch-up at frame 3, run on the demo's store (landmarks.retrack re-tracks a few frames,
    the conformer, texture, filter and solve compute only the frames that changed), gives the
    store and the exports, byte for byte, of a clean run of a store whose journal holds the same
    edit: computing some frames of an item gives what computing all of them gives."""
    import shutil

    import numpy as np
    from conftest import store_arrays
    from dcsflow import Journal, Store, main
    tmp, _ = demo_run
    shutil.copytree(tmp / "demo.dcs", tmp / "inc.dcs")
    shutil.copytree(tmp / "out", tmp / "inc")
    st = Store.open(str(tmp / "inc.dcs"), "r")
    i = list(st.labels("landmarks", "landmarks")).index("2.1")
    xyz = st.read_frames("landmarks", "landmarks", range(3, 4))[0][i].astype(float) + [0.3, 0.0, 0.0]
    for store in ("inc.dcs", "clean.dcs"):
        Journal(Store.create_or_open(str(tmp / store), 25).engine_dir).set("landmarks", 3, "2.1", xyz.tolist())
    capsys.readouterr()
    pngs = {p: p.stat().st_mtime_ns for p in (tmp / "inc").rglob("texture.*.png")}
    assert main(["run", str(GRAPH), "--store", str(tmp / "inc.dcs"), "--out", str(tmp / "inc"), "--json"]) == 0
    partial = {n: s["partial"] for n, s in json.loads(capsys.readouterr().out)["nodes"].items() if s.get("partial")}
    assert {"faps", "conform", "texture"} <= set(partial), partial  # the filter's halo reaches all 6 frames
    assert main(["run", str(GRAPH), "--store", str(tmp / "clean.dcs"), "--out", str(tmp / "clean")]) == 0
    inc, clean = store_arrays(tmp / "inc.dcs"), store_arrays(tmp / "clean.dcs")
    assert inc.keys() == clean.keys()
    differ = [k for k in inc if not np.array_equal(inc[k], clean[k], equal_nan=inc[k].dtype.kind == "f")]
    assert not differ, differ
    files = {d: {str(p.relative_to(tmp / d)): p.read_bytes() for p in (tmp / d).rglob("*") if p.is_file()}
             for d in ("inc", "clean")}
    assert files["inc"].keys() == files["clean"].keys()
    assert [n for n in files["inc"] if files["inc"][n] != files["clean"][n]] == []
    before = store_arrays(tmp / "demo.dcs")
    assert not np.array_equal(inc["nodes/landmarks/landmarks"], before["nodes/landmarks/landmarks"])
    # the exporters wrote again only the texture PNGs of the frames whose texture changed
    changed = {f for f in range(len(inc["nodes/texture/texture"]))
               if not np.array_equal(inc["nodes/texture/texture"][f], before["nodes/texture/texture"][f])}
    assert changed and len(changed) < len(inc["nodes/texture/texture"]) and pngs, changed
    for png, mtime in pngs.items():
        assert (png.stat().st_mtime_ns == mtime) == (int(png.name.split(".")[2]) not in changed), png


if __name__ == "__main__":
    if sys.argv[1:] not in (["--write"], ["--add"]):
        sys.exit("usage: python tests/test_golden_exports.py --write | --add")
    here = environment()
    with tempfile.TemporaryDirectory() as tmp:
        mine = {"environment": here, "digests": exported_digests(Path(tmp))}
    others = [r for r in records() if r["environment"] != here] if sys.argv[1] == "--add" else []
    GOLDEN.write_text(json.dumps({"records": others + [mine]}, indent=1, sort_keys=True) + "\n")
    print(f"wrote {GOLDEN}: {len(others) + 1} machines")
