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


def test_the_demo_exports_the_same_bytes(tmp_path):
    """In the fast tier: it runs every node of the demo graph (about 40 s)."""
    want = json.loads(GOLDEN.read_text())
    got = exported_digests(tmp_path)
    assert sorted(got) == sorted(want)
    changed = [name for name in want if got[name] != want[name]]
    assert not changed, f"exports changed: {changed}"


if __name__ == "__main__" and sys.argv[1:] == ["--write"]:
    with tempfile.TemporaryDirectory() as tmp:
        GOLDEN.write_text(json.dumps(exported_digests(Path(tmp)), indent=1, sort_keys=True) + "\n")
    print(f"wrote {GOLDEN}")
