"""Blend-shape animation: weights of a shape set solved from the capture, read from files, and
retargeted onto another face's shapes (the ICT expressions, ARKit-named rigs as OBJ folders or FBX
shape keys)."""

from dcsflow import hookimpl

from .read import ReadWeights
from .retarget import Retarget
from .solve import Solve


@hookimpl
def dcsflow_node_types():
    return [Solve, ReadWeights, Retarget]


@hookimpl
def dcsflow_benchmarks():
    from . import bench
    return bench.BENCHMARKS
