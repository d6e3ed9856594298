"""export.depth as OpenEXR: depth maps in float and half, read back with OpenEXR against the store;
an unknown pixel type is bad input (exit 2, the node named)."""

import json

import numpy as np
import pytest
import zarr

from dcsflow.engine import cli
from conftest import run, write_graph

#: a source of depth maps (two left cameras, 0 where unknown, far beyond half's 0.5 mm steps) and
#: the calibration that names their cameras, written beside the graph
PLUGIN = '''
import numpy as np
from dcsflow import FrameSpec, Node, Port, StaticSpec, hookimpl


class Depths(Node):
    type = "test.depths"
    doc = "Two frames of depth maps of two left cameras, 0 where unknown."
    outputs = (Port("depth", "depth"), Port("calibration", "calibration"))

    def specs(self, params, inputs, types):
        return {"depth": FrameSpec(2, (2, 24, 32), "float32"), "calibration": StaticSpec(2)}

    def compute_static(self, ctx):
        return {"calibration": {"cameras": [{"name": f"pod{k}.left", "role": "left"} for k in range(2)]}}

    def compute(self, ctx):
        rng = np.random.default_rng(ctx.frames.start)
        depth = rng.uniform(300.0, 2500.0, (len(ctx.frames), 2, 24, 32)).astype(np.float32)
        depth[:, :, :4] = 0.0
        return {"depth": depth}


@hookimpl
def dcsflow_node_types():
    return [Depths]
'''


def _graph(tmp_path, pixel_type: str = "float"):
    (tmp_path / "depths.py").write_text(PLUGIN)
    return write_graph(tmp_path, f"""\
dcsflow: 1
plugins: [{tmp_path / 'depths.py'}]
nodes:
  - {{id: source, type: test.depths}}
  - {{id: full, type: export.depth, params: {{format: exr, pixel_type: {pixel_type}}},
     inputs: {{depth: source.depth, calibration: source.calibration}}}}
  - {{id: half, type: export.depth, params: {{format: exr, pixel_type: half}},
     inputs: {{depth: source.depth, calibration: source.calibration}}}}
""")


def _read_z(path) -> np.ndarray:
    import OpenEXR
    with OpenEXR.File(str(path)) as exr:
        channels = exr.channels()
        assert list(channels) == ["Z"], list(channels)
        return channels["Z"].pixels


def test_depth_maps_read_back_from_exr_in_float_and_half(tmp_path):
    assert run(_graph(tmp_path), tmp_path / "d.dcs", tmp_path / "out") == 0
    depth = zarr.open_group(str(tmp_path / "d.dcs"), mode="r")["nodes/source/depth"][...]
    assert (depth == 0).any() and depth.max() > 2048  # unknown pixels, and half's coarsest steps
    for node, dtype in (("full", np.float32), ("half", np.float16)):
        meta = json.loads((tmp_path / "out" / node / "depth.json").read_text())
        assert meta["format"] == "exr" and meta["channel"] == "Z" and meta["units"] == "mm" and meta["unknown"] == 0
        assert [c["name"] for c in meta["cameras"]] == ["pod0.left", "pod1.left"]
        for f in range(2):
            for k, cam in enumerate(meta["cameras"]):
                z = _read_z(tmp_path / "out" / node / cam["name"] / f"{f:06d}.exr")
                assert z.dtype == dtype and z.shape == (24, 32)
                expect = depth[f, k]
                if dtype == np.float32:
                    assert np.array_equal(z, expect)
                else:  # half: 11 significant bits, rounded to nearest
                    assert np.all(np.abs(z.astype(np.float64) - expect) <= np.abs(expect) * 2.0 ** -11)
                    assert np.array_equal(z == 0, expect == 0)


def test_an_unknown_pixel_type_is_bad_input_naming_the_node(tmp_path, capsys):
    capsys.readouterr()
    code = cli.main(["run", str(_graph(tmp_path, "double")), "--store", str(tmp_path / "d.dcs"),
                     "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and "'full'" in err and "pixel_type" in err and "half" in err, err
    assert "Traceback" not in err and not (tmp_path / "out").exists()
