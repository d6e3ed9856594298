"""Textures: each frame's photographic skin from the colour cameras, as UV atlases of the
conformed mesh and as colours of the scans; and the scans' detail finer than the mesh, as
displacement maps."""

from dcsflow import hookimpl

from .displacement import Displacement
from .node import Bake
from .scan import ScanColours


@hookimpl
def dcsflow_node_types():
    return [Bake, ScanColours, Displacement]


@hookimpl
def dcsflow_benchmarks():
    from . import bench
    return bench.BENCHMARKS
