"""dcsflow: 3D facial performance capture to animation data, as a plugin dataflow engine.

The plugin API is what this module exports; everything else is the engine's own.
"""

__version__ = "0.1.0"

from .footprint import Local, Reference, Segmented, Whole, Window  # noqa: E402
from .hookspecs import hookimpl  # noqa: E402
from .node import FileSpec, FrameSpec, Node, Port, RaggedSpec, SpecError, StaticSpec, common_frame_count  # noqa: E402
from .params import Param  # noqa: E402
from .types import Field, PortType  # noqa: E402

__all__ = ["Node", "Port", "Param", "PortType", "Field", "FrameSpec", "RaggedSpec", "StaticSpec", "FileSpec",
           "SpecError", "common_frame_count", "Local", "Window", "Reference", "Segmented", "Whole", "hookimpl"]
