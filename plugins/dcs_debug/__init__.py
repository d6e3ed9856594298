"""Small numeric nodes with every temporal footprint.

They exist to exercise the engine (tests, benchmarks, a farm's smoke test) and to show plugin
authors each footprint at work on data simple enough to check by hand. Values are float64
vectors per frame (port type ``series``).
"""

from dcsflow import hookimpl

from .local import Add, Scale, Square, Warn
from .ragged import Count, Points
from .sources import Fail, Load, Ramp
from .standin import StandIn
from .summary import FrameFiles, Summary
from .temporal import Cumulative, Decay, Mean, MovingAverage, Relative

NODES = [Ramp, Load, Fail, Warn, Scale, Square, Add, MovingAverage, Relative, Cumulative, Decay, Mean, Points, Count,
         Summary, FrameFiles, StandIn]


@hookimpl
def dcsflow_node_types():
    return NODES


@hookimpl
def dcsflow_benchmarks():
    from . import (bench_commands, bench_demo, bench_engine, bench_farm, bench_memory, bench_replay, bench_store,
                   bench_suite)
    return (bench_commands.BENCHMARKS + bench_engine.BENCHMARKS + bench_memory.BENCHMARKS + bench_farm.BENCHMARKS
            + bench_replay.BENCHMARKS + bench_store.BENCHMARKS + bench_demo.BENCHMARKS + bench_suite.BENCHMARKS)
