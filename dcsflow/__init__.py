"""dcsflow: 3D facial performance capture to animation data, as a plugin dataflow engine.

This module is the engine's public API, the one plugins import (the import-contract test keeps
it so): the node API, the hooks, the command and benchmark types, the store and its journal, and
running a graph. ``dcsflow.face`` is the face and geometry library plugins build on. Everything
under ``dcsflow.engine`` that is not named here is the engine's own.
"""

from .engine.version import __version__
from .engine.bench import Benchmark, Figure, MeasuredRun, at_least, at_most, run_graph, run_measured
from .engine.command import Command
from .engine.errors import GraphErrors, StoreError, UserError
from .engine.footprint import Local, Outward, Reference, Segmented, Whole, Window
from .engine.hookspecs import hookimpl
from .engine.journal import Journal, JournalError
from .engine.lazy import lazy_import
from .engine.manifest import node_records
from .engine.node import ALL_FRAMES, FileSpec, FrameSpec, Node, Port, RaggedSpec, SpecError, StaticSpec, common_frame_count
from .engine.numbers import NumberError, float_arg, int_arg, parse_float, parse_int, parsed
from .engine.params import Param
from .engine.regularfile import (FileTooLarge, RefusedPath, check_folder, check_regular_file, read_regular_file,
                                 regular_files)
from .engine.types import Bounds, Field, PortType

#: run the engine from a plugin or a script: imported when first used (the driver brings the
#: executors, the CLI every command)
_LAZY = {"load_graph": ("graph", "load"), "run": ("driver", "run"), "RunSummary": ("driver", "RunSummary"),
         "main": ("cli", "main"),
         "status": ("status", "status"), "last_run": ("runrecord", "read"),
         "Store": ("store", "Store"), "draw_graph": ("drawing", "draw"), "collect": ("driver", "collect"),
         "DASK_WORKER_ENVIRON": ("executors", "DASK_WORKER_ENVIRON"),
         "StoreWarnings": ("warnings_record", "StoreWarnings"),
         "EDITED_FRAMES_DONE": ("driver", "EDITED_FRAMES_DONE"),
         "EDITED_FRAMES_FIRST": ("driver", "EDITED_FRAMES_FIRST")}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib
        module, attr = _LAZY[name]
        return getattr(importlib.import_module(f".engine.{module}", __name__), attr)
    raise AttributeError(f"module 'dcsflow' has no attribute {name!r}")


__all__ = ["__version__", "ALL_FRAMES", "Node", "Port", "Param", "PortType", "Field", "Bounds", "FrameSpec", "RaggedSpec", "StaticSpec",
           "FileSpec", "SpecError", "common_frame_count", "Local", "Window", "Reference", "Segmented", "Outward", "Whole",
           "hookimpl", "Command", "Benchmark", "Figure", "at_least", "at_most", "run_graph", "run_measured",
           "MeasuredRun", "UserError", "StoreError", "GraphErrors", "lazy_import", "Journal", "JournalError", "node_records",
           "NumberError", "parse_int", "parse_float", "parsed", "int_arg", "float_arg",
           "RefusedPath", "FileTooLarge", "check_regular_file", "check_folder", "read_regular_file",
           "regular_files", *_LAZY]
