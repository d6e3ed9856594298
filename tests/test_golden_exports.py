"""The demo graph's exported files, byte for byte, against the digests recorded in
tests/data/golden/demo_short.json: a refactoring that changes no output changes no byte. A change
meant to alter the outputs records them anew (and says so in its commit):

    python tests/test_golden_exports.py --write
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


def exported_digests(tmp: Path) -> dict[str, str]:
    """sha256 of every file the demo graph exports, by path in the output folder."""
    from dcsflow import main
    out = tmp / "out"
    assert main(["run", str(GRAPH), "--store", str(tmp / "demo.dcs"), "--out", str(out)]) == 0
    return {str(p.relative_to(out)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(out.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory) -> tuple[Path, dict[str, str]]:
    tmp = tmp_path_factory.mktemp("demo")
    return tmp, exported_digests(tmp)


def test_the_demo_exports_the_same_bytes(demo_run):
    """In the fast tier: it runs every node of the demo graph (about 40 s)."""
    want = json.loads(GOLDEN.read_text())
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


if __name__ == "__main__" and sys.argv[1:] == ["--write"]:
    with tempfile.TemporaryDirectory() as tmp:
        GOLDEN.write_text(json.dumps(exported_digests(Path(tmp)), indent=1, sort_keys=True) + "\n")
    print(f"wrote {GOLDEN}")
