"""Small numeric nodes with every temporal footprint.

They exist to exercise the engine (tests, benchmarks, a farm's smoke test) and to show plugin
authors each footprint at work on data simple enough to check by hand. Values are float64
vectors per frame (port type ``series``).
"""

from dcsflow import hookimpl

from .local import Add, Scale, Square, Warn
from .ragged import Count, Points
from .sources import Fail, Load, Ramp
from .summary import FrameFiles, Summary
from .temporal import Cumulative, Decay, Mean, MovingAverage, Relative

NODES = [Ramp, Load, Fail, Warn, Scale, Square, Add, MovingAverage, Relative, Cumulative, Decay, Mean, Points, Count,
         Summary, FrameFiles]


@hookimpl
def dcsflow_node_types():
    return NODES


@hookimpl
def dcsflow_benchmarks():
    from . import bench
    return bench.BENCHMARKS
