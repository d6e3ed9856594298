"""MPEG-4 FAPs: the encoder of the paper's section 5 (docs/design.md, References), .fap files, a
decoder, exaggeration and re-timing."""

from dcsflow import hookimpl

from .decode import Decode
from .encode import Encode
from .read import Read
from .timing import Exaggerate, Retime


@hookimpl
def dcsflow_node_types():
    return [Encode, Decode, Read, Exaggerate, Retime]


@hookimpl
def dcsflow_benchmarks():
    from . import bench
    return bench.BENCHMARKS


@hookimpl
def dcsflow_commands():
    from .commands import PREVIEW
    return [PREVIEW]
