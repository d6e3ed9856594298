"""The hooks a dcsflow plugin implements (pluggy). Built-in plugins use exactly these.

A plugin is a module (or package) registered under the entry-point group ``dcsflow``, or named in
a graph's ``plugins:`` list, that defines any of these functions decorated with
``dcsflow.hookimpl``.
"""

import pluggy

hookspec = pluggy.HookspecMarker("dcsflow")
hookimpl = pluggy.HookimplMarker("dcsflow")


@hookspec
def dcsflow_node_types():
    """Return a list of Node subclasses this plugin provides."""


@hookspec
def dcsflow_port_types():
    """Return a list of PortType this plugin adds to the built-in ones."""


@hookspec
def dcsflow_benchmarks():
    """Return a list of Benchmark this plugin contributes to ``dcsflow bench``."""


@hookspec
def dcsflow_commands():
    """Return a list of Command: subcommands this plugin adds to ``dcsflow`` (as datasette and
    pytest plugins add theirs). Import heavy libraries inside ``Command.run``, not at module level:
    every ``dcsflow`` invocation lists the commands."""


@hookspec
def dcsflow_plots():
    """Return a list of Command: the pictures this plugin adds to ``dcsflow plot`` (``dcsflow plot
    NAME ...``, one Command a kind of picture, its name the kind's). Import heavy libraries inside
    ``Command.run``."""
