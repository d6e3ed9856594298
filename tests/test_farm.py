"""The Dask executor on the demo graph (4 frames of it, by an overlay): byte-identical to serial."""

import numpy as np

from dcsflow import cli
from conftest import ROOT, store_arrays, tree_state, write_graph


def test_demo_graph_on_dask_is_byte_identical_to_serial(tmp_path, capsys):
    g = write_graph(tmp_path, f"""\
dcsflow: 1
extends: {ROOT / 'graphs' / 'demo.yaml'}
override:
  performance: {{params: {{frames: 4}}}}
""")
    assert cli.main(["run", str(g), "--store", str(tmp_path / "serial.dcs"), "--out", str(tmp_path / "serial")]) == 0
    assert cli.main(["run", str(g), "--store", str(tmp_path / "dask.dcs"), "--out", str(tmp_path / "dask"),
                     "--executor", "dask", "--workers", "2"]) == 0
    a, b = store_arrays(tmp_path / "serial.dcs"), store_arrays(tmp_path / "dask.dcs")
    assert a.keys() == b.keys() and len(a) > 10
    for k in a:
        assert np.array_equal(a[k], b[k]), k
    files_a = {k: v[2] for k, v in tree_state(tmp_path / "serial").items()}
    files_b = {k: v[2] for k, v in tree_state(tmp_path / "dask").items()}
    # one .wrl a frame, the landmark table (CSV, JSON), the .fap file, the channel table, FBX, USD and
    # PC2: the same bytes
    assert files_a == files_b and len(files_a) == 11, sorted(files_a)
