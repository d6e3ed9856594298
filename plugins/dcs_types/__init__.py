"""The capture and face port types (dcsflow.face.porttypes) that the built-in plugins share, and
the maps of a UV atlas that are not colour (``maps``)."""

from dcsflow import hookimpl


@hookimpl
def dcsflow_port_types():
    from dcsflow.face.porttypes import PORT_TYPES

    from .maps import MAP_TYPES
    return list(PORT_TYPES) + list(MAP_TYPES)
