"""Calibration: a rig calibrated from a board take, and the calibration files of other tools."""

from dcsflow import hookimpl

from .node import CalibrateBoard


@hookimpl
def dcsflow_node_types():
    return [CalibrateBoard]


@hookimpl
def dcsflow_benchmarks():
    from . import bench
    return bench.BENCHMARKS


@hookimpl
def dcsflow_commands():
    from .commands import CALIBRATE, CALIBRATION
    return [CALIBRATE, CALIBRATION]
