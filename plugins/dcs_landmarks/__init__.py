"""Landmarks: placing the set on a take, tracking it, and the person's corrections."""

from dcsflow import hookimpl

from .edits import Edits
from .place import Place
from .project import Project
from .read import Read
from .retrack import Retrack
from .track import Track


@hookimpl
def dcsflow_node_types():
    return [Place, Track, Retrack, Project, Edits, Read]


@hookimpl
def dcsflow_benchmarks():
    from . import bench, placebench
    return bench.BENCHMARKS + placebench.BENCHMARKS


@hookimpl
def dcsflow_commands():
    from .corrections import COMMAND
    return [COMMAND]
