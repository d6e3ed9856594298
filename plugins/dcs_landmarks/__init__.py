"""Landmarks (issue 5): placing the set on a take, tracking it, and the person's corrections."""

from dcsflow import hookimpl

from .edits import Edits
from .place import Place
from .project import Project
from .track import Track


@hookimpl
def dcsflow_node_types():
    return [Place, Track, Project, Edits]


@hookimpl
def dcsflow_benchmarks():
    from . import bench
    return bench.BENCHMARKS


@hookimpl
def dcsflow_commands():
    from .corrections import COMMAND
    return [COMMAND]
