"""A test plugin: static inputs that do not fit, for the exporters' error messages."""

import numpy as np

from dcsflow import Node, Port, StaticSpec, hookimpl


class SmallTopology(Node):
    type = "test.small_topology"
    doc = "A topology whose one face names vertex 99,999 (no mesh here has that many)."
    outputs = (Port("topology", "mesh.topology"),)

    def specs(self, params, inputs, types):
        return {"topology": StaticSpec(5)}

    def compute_static(self, ctx):
        return {"topology": {"faces": np.array([[0, 1, 99_999]], np.int32)}}


class MasklessFapu(Node):
    type = "test.maskless_fapu"
    doc = "A neutral-face record without a FAP mask."
    outputs = (Port("fapu", "fapu"),)

    def specs(self, params, inputs, types):
        return {"fapu": StaticSpec(5)}

    def compute_static(self, ctx):
        return {"fapu": {"frame": 0, "fapu": {"MNS": 0.02}}}


@hookimpl
def dcsflow_node_types():
    return [SmallTopology, MasklessFapu]
