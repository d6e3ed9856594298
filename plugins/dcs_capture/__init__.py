"""Sources that read a real rig's output: image sequences, videos, per-frame models."""

from dcsflow import hookimpl

from .images import Images
from .models import Models
from .video import Video


@hookimpl
def dcsflow_node_types():
    return [Images, Video, Models]
