"""``dcsflow new NAME``: a production's own plugin package and graphs to start from."""

from dcsflow import hookimpl


@hookimpl
def dcsflow_commands():
    from .command import NEW
    return [NEW]
