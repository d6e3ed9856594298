"""The synthetic 3D-DCS: a performance of the ICT head whose truth is known."""

from dcsflow import hookimpl

from .performance import Performance
from .board import SyntheticBoard
from .rig import Rig


@hookimpl
def dcsflow_node_types():
    return [Performance, Rig, SyntheticBoard]


@hookimpl
def dcsflow_benchmarks():
    from . import bench
    return bench.BENCHMARKS
