"""Plugin loading and the table of node types.

Plugins come from the ``dcsflow`` entry-point group (installed packages, the built-ins among them)
and from a graph's ``plugins:`` list (module names, or paths to a .py file or a package folder,
relative to the graph file). A plugin that fails to load is recorded with the reason, shown by
``dcsflow plugins``, and is a validation error for any graph that uses it or names it.
"""

from __future__ import annotations

import difflib
import hashlib
import importlib
import importlib.metadata
import importlib.util
import sys
import traceback
from dataclasses import dataclass, field
from pathlib import Path

import pluggy

from . import hookspecs
from .command import Command
from .node import Node
from .types import PortType, TypeTable

ENTRY_POINT_GROUP = "dcsflow"


@dataclass
class PluginFailure:
    plugin: str  # entry point "name = module", or the graph's plugins: entry
    reason: str
    detail: str = ""


@dataclass
class Registry:
    nodes: dict[str, type[Node]] = field(default_factory=dict)
    node_plugin: dict[str, str] = field(default_factory=dict)
    types: TypeTable = field(default_factory=TypeTable)
    failures: list[PluginFailure] = field(default_factory=list)
    plugins: list[str] = field(default_factory=list)
    managers: list[pluggy.PluginManager] = field(default_factory=list)  # one per plugin loaded
    commands: dict[str, Command] = field(default_factory=dict)
    command_plugin: dict[str, str] = field(default_factory=dict)
    plots: dict[str, Command] = field(default_factory=dict)
    plot_plugin: dict[str, str] = field(default_factory=dict)

    def node_class(self, type_name: str) -> type[Node] | None:
        return self.nodes.get(type_name)

    def closest(self, type_name: str) -> list[str]:
        return difflib.get_close_matches(type_name, list(self.nodes), n=3, cutoff=0.5)

    def benchmarks(self) -> list:
        """Every plugin's benchmarks, asked for only by ``dcsflow bench``: benchmark modules import
        what they measure against (trimesh, scikit-image), which no other command needs."""
        return [b for pm in self.managers for benches in pm.hook.dcsflow_benchmarks() for b in benches or ()]

    def _take(self, module, source: str) -> None:
        pm = pluggy.PluginManager("dcsflow")
        pm.add_hookspecs(hookspecs)
        pm.register(module, name=source)
        for ptypes in pm.hook.dcsflow_port_types():
            for t in ptypes or ():
                if not isinstance(t, PortType):
                    raise TypeError(f"dcsflow_port_types returned {t!r}, not a PortType")
                self.types.add(t, source)
        for classes in pm.hook.dcsflow_node_types():
            for cls in classes or ():
                if not (isinstance(cls, type) and issubclass(cls, Node)) or not cls.type:
                    raise TypeError(f"dcsflow_node_types returned {cls!r}, not a Node subclass with a type")
                if cls.type in self.nodes and self.nodes[cls.type] is not cls:
                    raise ValueError(f"node type '{cls.type}' is already provided by {self.node_plugin[cls.type]}")
                self.nodes[cls.type] = cls
                self.node_plugin[cls.type] = source
        self._named(pm.hook.dcsflow_commands(), "dcsflow_commands", "command", self.commands, self.command_plugin,
                    source)
        self._named(pm.hook.dcsflow_plots(), "dcsflow_plots", "plot", self.plots, self.plot_plugin, source)
        self.plugins.append(source)
        self.managers.append(pm)

    @staticmethod
    def _named(results, hook: str, kind: str, into: dict[str, Command], plugin_of: dict[str, str],
               source: str) -> None:
        """The Commands a hook returned, by name, into ``into``; the same name twice is an error."""
        for commands in results:
            for cmd in commands or ():
                if not isinstance(cmd, Command):
                    raise TypeError(f"{hook} returned {cmd!r}, not a Command")
                if cmd.name in into:
                    raise ValueError(f"{kind} '{cmd.name}' is already provided by {plugin_of[cmd.name]}")
                into[cmd.name] = cmd
                plugin_of[cmd.name] = source

    def load_module(self, module, source: str) -> PluginFailure | None:
        try:
            self._take(module, source)
        except Exception as e:  # a plugin's own bug: recorded, never a crash of the engine
            return self._fail(source, f"{type(e).__name__}: {e}")
        return None

    def _fail(self, source: str, reason: str) -> PluginFailure:
        failure = PluginFailure(source, reason, traceback.format_exc())
        self.failures.append(failure)
        return failure

    def load_entry_points(self) -> None:
        for ep in sorted(importlib.metadata.entry_points(group=ENTRY_POINT_GROUP), key=lambda e: e.name):
            source = f"{ep.name} = {ep.value}"
            try:
                module = ep.load()
            except BaseException as e:  # noqa: B036 - a plugin's import that exits or is interrupted fails alone
                self._fail(source, f"cannot import {ep.value}: {_why(e)}")
                continue
            self.load_module(module, source)

    def load_spec(self, spec: str, base_dir: Path | None) -> PluginFailure | None:
        """Load one entry of a graph's ``plugins:`` list: a module name or a path."""
        try:
            module = import_plugin(spec, base_dir)
        except BaseException as e:  # noqa: B036
            return self._fail(spec, _why(e))
        return self.load_module(module, spec)


def _why(e: BaseException) -> str:
    """A failed import in words; a plugin that calls sys.exit() or raises KeyboardInterrupt while
    it is imported is a broken plugin, not the end of dcsflow."""
    if isinstance(e, SystemExit):
        return f"its import called sys.exit({e.code!r})"
    if isinstance(e, KeyboardInterrupt):
        return "its import raised KeyboardInterrupt"
    return f"{type(e).__name__}: {e}"


def import_plugin(spec: str, base_dir: Path | None):
    """A module from a name (``studio_nodes``) or a path (``plugins/studio.py``, a package folder)."""
    looks_like_path = spec.endswith(".py") or "/" in spec or "\\" in spec
    try:
        path = Path(spec).expanduser()
    except RuntimeError as e:
        raise FileNotFoundError(f"{spec}: {e}") from None
    if not path.is_absolute() and base_dir is not None:
        path = base_dir / path
    if looks_like_path or path.exists():
        if not path.exists():
            raise FileNotFoundError(f"no such file or folder: {path}")
        if path.is_dir():
            init = path / "__init__.py"
            if not init.exists():
                raise FileNotFoundError(f"{path} is a folder without __init__.py")
            name, file = path.name, init
        elif path.suffix != ".py":
            raise ImportError(f"{path} is not a Python file (.py) nor a package folder")
        else:
            name, file = path.stem, path
        # A name unique to the file keeps two plugins called "nodes.py" apart.
        modname = f"dcsflow_plugin_{name}_{hashlib.sha1(str(file.resolve()).encode()).hexdigest()[:8]}"
        if modname in sys.modules:
            return sys.modules[modname]
        ispec = importlib.util.spec_from_file_location(
            modname, file, submodule_search_locations=[str(path)] if path.is_dir() else None)
        module = importlib.util.module_from_spec(ispec)
        sys.modules[modname] = module
        try:
            ispec.loader.exec_module(module)
        except BaseException:
            del sys.modules[modname]
            raise
        return module
    return importlib.import_module(spec)


_cache: dict[tuple, Registry] = {}


def load(extra: tuple[str, ...] = (), base_dir: Path | None = None) -> Registry:
    """The registry of the installed plugins plus ``extra`` (a graph's plugins:). Cached per process."""
    key = (tuple(extra), str(base_dir))
    if key not in _cache:
        reg = Registry()
        reg.load_entry_points()
        for spec in extra:
            reg.load_spec(spec, base_dir)
        _cache[key] = reg
    return _cache[key]
