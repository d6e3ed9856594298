"""The capture and face port types (dcsflow.face.porttypes) that the built-in plugins share."""

from dcsflow import hookimpl


@hookimpl
def dcsflow_port_types():
    from dcsflow.face.porttypes import PORT_TYPES
    return list(PORT_TYPES)
