"""Temporal filters: per-vertex Gaussian smoothing through the take."""

from dcsflow import hookimpl

from .gaussian import Gaussian, GaussianLandmarks


@hookimpl
def dcsflow_node_types():
    return [Gaussian, GaussianLandmarks]


@hookimpl
def dcsflow_plots():
    from .commands import TRAJECTORY
    return [TRAJECTORY]
