"""The conformer: one generic mesh fitted to every frame's scan."""

from dcsflow import hookimpl

from .nicp import NICP
from .rbf import RBF
from .skinflow import SkinFlow


@hookimpl
def dcsflow_node_types():
    return [RBF, NICP, SkinFlow]


@hookimpl
def dcsflow_benchmarks():
    from . import bench
    return bench.BENCHMARKS


@hookimpl
def dcsflow_plots():
    from .commands import FIT
    return [FIT]
