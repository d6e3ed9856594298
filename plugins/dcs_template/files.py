"""The files ``dcsflow new NAME`` writes: a plugin package in the layout of docs/examples/studio_nodes
(which is this template's output for the name ``studio``), with one node a production can grow
from, a take graph that runs it alone, and an overlay of the demo graph that puts it to work."""

from __future__ import annotations

PYPROJECT = '''[build-system]
requires = ["setuptools>=64"]
build-backend = "setuptools.build_meta"

[project]
name = "{dist}"
version = "1.0.0"
description = "{name}'s own dcsflow nodes (made by dcsflow new; docs/plugins.md tells the rest)"
requires-python = ">=3.11"
dependencies = ["dcsflow", "numpy"]

# This line is all it takes for dcsflow to find the plugin once the package is installed.
[project.entry-points.dcsflow]
{name} = "{package}"

[tool.setuptools]
packages = ["{package}"]
'''

MODULE = '''"""{package}: {name}'s own dcsflow node, shipped as its own package.

``{name}.deadband`` is a noise gate for animation channels: values whose magnitude stays under a
threshold are set to zero, so a channel that should rest does rest. It works on any ``series``
and keeps its channels' names (blend-shape weights stay named for the exporters).
"""

import numpy as np

from dcsflow import FrameSpec, Node, Param, Port, hookimpl


class Deadband(Node):
    type = "{name}.deadband"
    version = 1
    doc = "Zeroes channel values whose magnitude is below 'threshold' (a noise gate)."
    inputs = (Port("x", "series", "channels to gate"),)
    outputs = (Port("y", "series", "gated channels"),)
    params = (Param("threshold", "float", 0.05, "values with |x| below this become 0", min=0.0, max=1e9),)

    def specs(self, params, inputs, types):
        x = inputs["x"]
        return {{"y": FrameSpec(x.n_frames, x.frame_shape, x.dtype, labels=x.labels)}}

    def compute(self, ctx):
        x = ctx.read("x")
        return {{"y": np.where(np.abs(x) < ctx.params["threshold"], 0.0, x)}}


@hookimpl
def dcsflow_node_types():
    return [Deadband]
'''

TAKE = '''# A take that uses the production's node next to the built-in ones.
dcsflow: 1
nodes:
  - {{id: channels, type: debug.ramp, params: {{frames: 60, width: 4}}}}
  - {{id: gated, type: {name}.deadband, params: {{threshold: 0.5}}, inputs: {{x: channels.y}}}}
  - {{id: report, type: debug.summary, inputs: {{x: gated.y}}}}
'''

OVERLAY = '''# {name}'s changes to the demo graph: its own node gates the solved blend-shape weights before
# they go out to Live Link, so that shapes that should rest do rest. Only the gate and the
# Live Link file rerun on a store the demo has filled.
dcsflow: 1
extends: {demo}
nodes:
  - {{id: gated, type: {name}.deadband, params: {{threshold: 0.02}}, inputs: {{x: solve.weights}}}}
override:
  live_link: {{inputs: {{weights: gated.y}}}}
'''


def files(name: str, demo: str) -> dict[str, str]:
    """Relative path -> text of every file, for a plugin called ``name`` whose overlay extends the
    demo graph at ``demo`` (a path relative to the package folder)."""
    package = f"{name}_nodes"
    fill = {"name": name, "package": package, "dist": package.replace("_", "-"), "demo": demo}
    return {"pyproject.toml": PYPROJECT.format(**fill), f"{package}/__init__.py": MODULE.format(**fill),
            "take.yaml": TAKE.format(**fill), "demo_overlay.yaml": OVERLAY.format(**fill)}
