"""Exporters: files for other packages, written into the run's output folder."""

from dcsflow import PortType, hookimpl

from .alembic import Alembic
from .creatoon import CreaToon
from .depthfiles import DepthFiles, PointFiles
from .texturefiles import TextureFiles
from .fap import FapFile
from .fbx import FBX
from .landmarks import LandmarksFile
from .maps import MapFiles
from .pointcache import MDD, PC2
from .pose import PoseFile
from .take import TakeFolder
from .usd import USD
from .usdskel import USDSkel
from .vrml import VRML
from .weights import LiveLink, WeightsFile


@hookimpl
def dcsflow_node_types():
    return [VRML, FapFile, LandmarksFile, PC2, MDD, USD, FBX, CreaToon, WeightsFile, LiveLink, USDSkel, PoseFile,
            TakeFolder, DepthFiles, PointFiles, TextureFiles, Alembic, MapFiles]


@hookimpl
def dcsflow_port_types():
    return [PortType("texture.files", "static", "a folder of texture PNGs in the output folder (export.texture's): "
                     "{folder, tiles, frame_digits, texture: how its files are named, and the atlas's info}"),
            PortType("texture.map_files", "static", "a folder of displacement maps in the output folder (export.maps'): "
                     "{folder, tiles, size, units, frame_digits, displacement and mask: how its files are named}")]


@hookimpl
def dcsflow_benchmarks():
    from . import bench
    return bench.BENCHMARKS
