"""Graph files: YAML -> overlays resolved -> nodes bound to their types and validated.

Everything here happens before any work runs and never touches a store. All problems found are
reported together, each with ``file:line`` and the node (see :mod:`dcsflow.errors`).
"""

from __future__ import annotations

import dataclasses
import difflib
import graphlib
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import registry as registry_mod
from . import yamlsource
from .errors import GraphErrors, Location, UserError
from .footprint import Footprint
from .node import FrameSpec, Node, RaggedSpec, Spec, SpecError
from .regularfile import RefusedPath, check_regular_file

FORMAT_VERSION = 1
DEFAULT_FRAME_CHUNK = 25
_ID = re.compile(r"[A-Za-z_][A-Za-z0-9_-]*")
_TOP_KEYS = ("dcsflow", "extends", "plugins", "nodes", "override", "frame_chunk", "retries")
DEFAULT_RETRIES = 1
_NODE_KEYS = ("id", "type", "params", "inputs", "truth", "keep")
_OVERRIDE_KEYS = ("type", "params", "inputs", "truth", "keep")


@dataclass
class NodeDecl:
    """One node as the graph files declare it, with where each part was written."""

    id: str
    type: str
    loc: Location
    type_loc: Location
    params: dict[str, Any] = field(default_factory=dict)
    param_locs: dict[str, Location] = field(default_factory=dict)
    param_dirs: dict[str, Path] = field(default_factory=dict)
    inputs: dict[str, str] = field(default_factory=dict)
    input_locs: dict[str, Location] = field(default_factory=dict)
    truth: tuple[str, ...] = ()  # inputs the graph feeds the synthetic truth on purpose
    truth_loc: Location | None = None
    keep: bool = True  # false: an intermediate, whose per-frame data goes once what reads it is done


@dataclass
class GraphSource:
    """A graph file with its overlays resolved, not yet bound to plugins."""

    path: Path
    nodes: list[NodeDecl]
    plugins: list[tuple[str, Path, Location]]
    frame_chunk: int
    retries: int = DEFAULT_RETRIES


def _resolved(path: Path) -> Path:
    """The absolute path, links followed where they can be (a symlink loop stays as written)."""
    try:
        return path.resolve()
    except (OSError, RuntimeError):
        return path.absolute()


def _shown(path: Path) -> str:
    try:
        return str(_resolved(path).relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


def _exists(path: Path) -> bool:
    try:
        return path.exists()
    except (OSError, ValueError):  # a name too long, a NUL in it
        return False


def _extends_problem(target: Path) -> str | None:
    """Why the file ``extends`` names cannot be read as a graph file (nothing there, a FIFO, a
    device, a folder), in words; None where it can be tried."""
    if not _exists(target):
        return f"extends a file that does not exist: {_shown(target)}"
    try:
        check_regular_file(target)
    except RefusedPath as e:
        return f"extends {_shown(target)}, which {e.why}"
    except OSError:  # reading it names what stands in the way
        pass
    return None


def read(path: str | Path) -> GraphSource:
    """Read a graph file and everything it extends. Raises GraphErrors."""
    errors: list[UserError] = []
    src = _read_file(Path(path), errors, chain=())
    if errors:
        raise GraphErrors(errors)
    return src


def _read_file(path: Path, errors: list[UserError], chain: tuple[Path, ...]) -> GraphSource:
    shown = _shown(path)
    empty = GraphSource(path, [], [], DEFAULT_FRAME_CHUNK)
    if _resolved(path) in chain:
        names = " -> ".join(_shown(p) for p in chain + (_resolved(path),))
        errors.append(UserError(f"extends forms a cycle: {names}", Location(shown)))
        return empty
    try:
        doc = yamlsource.load(path, shown)
    except UserError as e:
        errors.append(e)
        return empty
    if not isinstance(doc, yamlsource.LocatedDict):
        errors.append(UserError("a graph file must be a mapping with 'dcsflow: 1' and 'nodes:'", Location(shown, 1)))
        return empty
    for key in doc:
        if key not in _TOP_KEYS:
            errors.append(UserError(f"unknown top-level key '{key}'{_hint(key, _TOP_KEYS)}; "
                                    f"allowed: {', '.join(_TOP_KEYS)}", doc.at(key)))
    version = doc.get("dcsflow")
    if version is None:
        errors.append(UserError(f"missing format header 'dcsflow: {FORMAT_VERSION}'", doc.at()))
    elif isinstance(version, bool) or version != FORMAT_VERSION:
        errors.append(UserError(f"graph format version {version!r} is not supported (this dcsflow reads "
                                f"version {FORMAT_VERSION})", doc.at("dcsflow")))
    base_dir = path.parent
    extends_failed = False
    if "extends" in doc:
        ext = doc["extends"]
        if not isinstance(ext, str):
            errors.append(UserError("'extends' must be a file name", doc.at("extends")))
            src, extends_failed = empty, True
        else:
            target = (base_dir / ext) if not Path(ext).is_absolute() else Path(ext)
            problem = _extends_problem(target)
            if problem:
                errors.append(UserError(problem, doc.at("extends")))
                src, extends_failed = empty, True
            else:
                src = _read_file(target, errors, chain + (_resolved(path),))
    else:
        src = GraphSource(path, [], [], DEFAULT_FRAME_CHUNK)
    src.path = path
    if "frame_chunk" in doc:
        fc = doc["frame_chunk"]
        if isinstance(fc, bool) or not isinstance(fc, int) or not 1 <= fc <= 10000:
            errors.append(UserError(f"'frame_chunk' = {fc!r} must be an int in [1, 10000]", doc.at("frame_chunk")))
        else:
            src.frame_chunk = fc
    if "retries" in doc:
        rt = doc["retries"]
        if isinstance(rt, bool) or not isinstance(rt, int) or not 0 <= rt <= 10:
            errors.append(UserError(f"'retries' = {rt!r} must be an int in [0, 10]", doc.at("retries")))
        else:
            src.retries = rt
    _read_plugins(doc, base_dir, src, errors)
    _read_nodes(doc, base_dir, src, errors)
    if not extends_failed:  # overrides of a base that could not be read would only add noise
        _read_overrides(doc, base_dir, src, errors)
    return src


def _hint(name: str, options) -> str:
    close = difflib.get_close_matches(str(name), [str(o) for o in options], n=1)
    return f" (did you mean '{close[0]}'?)" if close else ""


def _read_plugins(doc, base_dir: Path, src: GraphSource, errors) -> None:
    plugins = doc.get("plugins", [])
    if plugins is None:
        return
    if not isinstance(plugins, list):
        errors.append(UserError("'plugins' must be a list of module names or paths", doc.at("plugins")))
        return
    for i, spec in enumerate(plugins):
        loc = Location(doc.file, plugins.item_lines[i])
        if not isinstance(spec, str) or not spec:
            errors.append(UserError(f"plugins entry {spec!r} must be a module name or a path", loc))
        elif spec not in [p[0] for p in src.plugins]:
            src.plugins.append((spec, base_dir, loc))


def _read_inputs(raw, owner: yamlsource.LocatedDict, key: str, node_id: str, errors) -> tuple[dict, dict]:
    inputs, locs = {}, {}
    if raw is None:
        return inputs, locs
    if not isinstance(raw, yamlsource.LocatedDict):
        errors.append(UserError("'inputs' must map each input port to 'node.port'", owner.at(key, node_id)))
        return inputs, locs
    for port, ref in raw.items():
        loc = raw.at(port, node_id)
        if not isinstance(ref, str) or ref.count(".") != 1 or not all(ref.split(".")):
            errors.append(UserError(f"input '{port}' = {ref!r} must be written 'node.port'", loc))
            continue
        inputs[str(port)], locs[str(port)] = ref, loc
    return inputs, locs


def _read_params(raw, owner, key, node_id, base_dir, decl: NodeDecl, errors) -> None:
    if raw is None:
        return
    if not isinstance(raw, yamlsource.LocatedDict):
        errors.append(UserError("'params' must be a mapping of param names to values", owner.at(key, node_id)))
        return
    for name, value in raw.items():
        decl.params[str(name)] = value
        decl.param_locs[str(name)] = raw.at(name, node_id)
        decl.param_dirs[str(name)] = base_dir


def _read_nodes(doc, base_dir: Path, src: GraphSource, errors) -> None:
    nodes = doc.get("nodes")
    if nodes is None:
        if "extends" not in doc:
            errors.append(UserError("a graph needs a 'nodes:' list", doc.at()))
        return
    if not isinstance(nodes, list):
        errors.append(UserError("'nodes' must be a list of nodes", doc.at("nodes")))
        return
    seen = {d.id: d for d in src.nodes}
    for i, raw in enumerate(nodes):
        if not isinstance(raw, yamlsource.LocatedDict):
            errors.append(UserError("each node must be a mapping with 'id' and 'type'",
                                    Location(doc.file, nodes.item_lines[i])))
            continue
        node_id = raw.get("id")
        if not isinstance(node_id, str) or not _ID.fullmatch(node_id):
            errors.append(UserError(f"node id {node_id!r} must be a name of letters, digits, '_' or '-' "
                                    "(no dots: inputs are written 'node.port')", raw.at("id" if "id" in raw else None)))
            continue
        for key in raw:
            if key not in _NODE_KEYS:
                errors.append(UserError(f"unknown key '{key}'{_hint(key, _NODE_KEYS)}; allowed: "
                                        f"{', '.join(_NODE_KEYS)}", raw.at(key, node_id)))
        ntype = raw.get("type")
        if not isinstance(ntype, str) or not ntype:
            errors.append(UserError("missing 'type'", raw.at("type" if "type" in raw else None, node_id)))
            continue
        if node_id in seen:
            first = seen[node_id].loc
            errors.append(UserError(f"duplicate node id (first defined at {first.file}:{first.line})", raw.at("id", node_id)))
            continue
        decl = NodeDecl(node_id, ntype, raw.at(None, node_id), raw.at("type", node_id))
        _read_params(raw.get("params"), raw, "params", node_id, base_dir, decl, errors)
        decl.inputs, decl.input_locs = _read_inputs(raw.get("inputs"), raw, "inputs", node_id, errors)
        _read_truth(raw, node_id, decl, errors)
        _read_keep(raw, node_id, decl, errors)
        src.nodes.append(decl)
        seen[node_id] = decl


def _read_keep(raw, node_id: str, decl: NodeDecl, errors) -> None:
    """``keep: false``: the node's per-frame outputs are intermediates (docs/store.md)."""
    if "keep" not in raw:
        return
    if not isinstance(raw["keep"], bool):
        errors.append(UserError(f"'keep' = {raw['keep']!r} must be true or false (false: drop this node's per-frame "
                                "outputs once everything that reads them is done)", raw.at("keep", node_id)))
        return
    decl.keep = raw["keep"]


def _read_truth(raw, node_id: str, decl: NodeDecl, errors) -> None:
    """``truth: [input, ...]``: the inputs a graph feeds the synthetic truth on purpose."""
    if "truth" not in raw:
        return
    value = raw["truth"]
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        errors.append(UserError("'truth' must list input names (the inputs fed the synthetic truth on purpose)",
                                raw.at("truth", node_id)))
        return
    decl.truth, decl.truth_loc = tuple(value), raw.at("truth", node_id)


def _read_overrides(doc, base_dir: Path, src: GraphSource, errors) -> None:
    over = doc.get("override")
    if over is None:
        return
    if not isinstance(over, yamlsource.LocatedDict):
        errors.append(UserError("'override' must map node ids to {type, params, inputs}", doc.at("override")))
        return
    by_id = {d.id: d for d in src.nodes}
    for node_id, change in over.items():
        loc = over.at(node_id, str(node_id))
        if node_id not in by_id:
            errors.append(UserError(f"override names a node the graph does not have{_hint(node_id, by_id)}", loc))
            continue
        if not isinstance(change, yamlsource.LocatedDict):
            errors.append(UserError("an override must be a mapping with type, params or inputs", loc))
            continue
        decl = by_id[node_id]
        for key in change:
            if key not in _OVERRIDE_KEYS:
                errors.append(UserError(f"unknown override key '{key}'{_hint(key, _OVERRIDE_KEYS)}; allowed: "
                                        f"{', '.join(_OVERRIDE_KEYS)}", change.at(key, node_id)))
        if "type" in change:
            if not isinstance(change["type"], str) or not change["type"]:
                errors.append(UserError("override 'type' must be a node type name", change.at("type", node_id)))
            else:
                if change["type"] != decl.type:
                    # Another type has other params: the base's params do not carry over.
                    decl.params, decl.param_locs, decl.param_dirs = {}, {}, {}
                decl.type, decl.type_loc = change["type"], change.at("type", node_id)
        _read_params(change.get("params"), change, "params", node_id, base_dir, decl, errors)
        inputs, locs = _read_inputs(change.get("inputs"), change, "inputs", node_id, errors)
        decl.inputs.update(inputs)
        decl.input_locs.update(locs)
        _read_truth(change, node_id, decl, errors)
        _read_keep(change, node_id, decl, errors)


# ----------------------------------------------------------------------------------- binding


@dataclass
class BoundNode:
    decl: NodeDecl
    cls: type[Node]
    node: Node
    params: dict[str, Any]
    footprint: Footprint
    specs: dict[str, Spec] = field(default_factory=dict)
    input_rates: dict[str, float] = field(default_factory=dict)  # frame rate of each per-frame input that has one

    @property
    def id(self) -> str:
        return self.decl.id


@dataclass
class Graph:
    source: GraphSource
    registry: registry_mod.Registry
    nodes: dict[str, BoundNode]  # in topological order
    needs: dict[str, set[str]]  # node -> the nodes it reads from

    @property
    def plugin_specs(self) -> tuple[str, ...]:
        return tuple(str(_plugin_path(spec, base)) for spec, base, _ in self.source.plugins)

    def to_json(self) -> dict:
        """The graph as plain data, overlays resolved: its nodes in the order they run, each with
        its type, version, params (defaults filled in) and inputs."""
        return {"file": str(self.source.path), "frame_chunk": self.source.frame_chunk, "retries": self.source.retries,
                "nodes": {i: {"type": b.cls.type, "version": b.cls.version, "params": b.params,
                              "inputs": dict(b.decl.inputs)} for i, b in self.nodes.items()}}

    def upstream(self, node_id: str) -> set[str]:
        """The node and every node it depends on."""
        seen, todo = {node_id}, [node_id]
        while todo:
            for up in self.needs[todo.pop()] - seen:
                seen.add(up)
                todo.append(up)
        return seen



def _a_cycle(needs: dict[str, set[str]]) -> list[str]:
    """One cycle of the graph in the direction data flows, starting at its smallest node id, or
    []: naming one is enough to act on, and a graph can have exponentially many."""
    try:
        graphlib.TopologicalSorter(needs).prepare()
    except graphlib.CycleError as e:
        ring = e.args[1][:-1]  # each node feeds the next; the last repeats the first
        i = ring.index(min(ring))
        return ring[i:] + ring[:i]
    return []


def _plugin_path(spec: str, base: Path) -> str:
    """A plugins: entry as workers must see it: paths made absolute, module names as they are."""
    try:
        p = Path(spec).expanduser()
    except RuntimeError:  # ~nosuchuser: loading it says so
        return spec
    if spec.endswith(".py") or "/" in spec or "\\" in spec or _exists(base / p):
        return str(p if p.is_absolute() else _resolved(base / p))
    return spec


def load(path: str | Path) -> Graph:
    """Read, bind and validate a graph file. Raises GraphErrors listing every problem found."""
    src = read(path)
    return bind(src)


def bind(src: GraphSource) -> Graph:
    """The graph's nodes bound to their plugins' types, params checked, connections checked and
    ordered, and each node's output specs: every problem found is raised together (GraphErrors),
    but specs are only asked of a graph that is otherwise sound."""
    errors: list[UserError] = []
    reg, graph_plugins = _registry(src, errors)
    notes = [f for f in reg.failures if f.plugin not in graph_plugins]  # the graph's own are errors already
    bound = {b.id: b for b in (_bind_node(decl, reg, notes, src.path.parent, errors) for decl in src.nodes) if b}
    needs = _connect(src.nodes, bound, errors)
    errors += _truth_errors(src.nodes, bound)
    cycle = _a_cycle(needs)
    if cycle:
        decl = next(d for d in src.nodes if d.id == cycle[0])
        errors.append(UserError(f"the graph has a cycle: {' -> '.join(cycle + [cycle[0]])}", decl.loc))
    if errors:
        raise GraphErrors(errors)
    nodes = {i: bound[i] for i in graphlib.TopologicalSorter(needs).static_order()}
    for b in nodes.values():
        b.specs = _specs(b, nodes, reg)
    return Graph(src, reg, nodes, needs)


def _registry(src: GraphSource, errors: list[UserError]) -> tuple[registry_mod.Registry, tuple[str, ...]]:
    """The installed plugins and the graph's own (as the registry names them); a graph plugin
    that fails to load is an error."""
    plugin_specs = tuple(_plugin_path(spec, base) for spec, base, _ in src.plugins)
    reg = registry_mod.load(plugin_specs, None)
    failed = {f.plugin: f for f in reg.failures}
    for (spec, _, loc), abs_spec in zip(src.plugins, plugin_specs):
        if abs_spec in failed:
            errors.append(UserError(f"cannot load plugin '{spec}': {failed[abs_spec].reason}", loc))
    return reg, plugin_specs


def _bind_node(decl: NodeDecl, reg: registry_mod.Registry, notes: list, base_dir: Path,
               errors: list[UserError]) -> BoundNode | None:
    """One node bound to its type with its params checked, or None (the errors said why);
    ``notes``: the installed plugins that failed to load, named beside an unknown type."""
    cls = reg.node_class(decl.type)
    if cls is None:
        errors.append(UserError(_unknown_type(decl.type, reg, notes), decl.type_loc))
        return None
    values = _check_params(decl, cls, base_dir, errors)
    if values is None:
        return None
    node = cls()
    try:
        fp = node.footprint(values)
    except (ValueError, TypeError) as e:
        errors.append(UserError(f"bad params: {e}", decl.loc))
        return None
    return BoundNode(decl, cls, node, values, fp)


def _unknown_type(name: str, reg: registry_mod.Registry, notes: list) -> str:
    close = reg.closest(name)
    msg = f"unknown node type '{name}'" + (f" (closest: {', '.join(close)})" if close else " (see 'dcsflow plugins')")
    for f in notes:
        msg += f"; note: plugin '{f.plugin}' failed to load: {f.reason}"
    return msg


def _check_params(decl: NodeDecl, cls: type[Node], base_dir: Path, errors: list[UserError]) -> dict | None:
    """Every param of the node's type, as given or its default, checked; None if any is wrong."""
    by_name = {p.name: p for p in cls.params}
    bad = False
    for name in decl.params:
        if name not in by_name:
            errors.append(UserError(f"unknown param '{name}'{_hint(name, by_name)}; known params: "
                                    f"{', '.join(sorted(by_name)) or 'none'}", decl.param_locs[name]))
            bad = True
    values = {}
    for p in cls.params:
        if p.name not in decl.params:
            values[p.name] = p.check(p.default, base_dir) if p.default is not None else None
            continue
        try:
            values[p.name] = p.check(decl.params[p.name], decl.param_dirs[p.name])
        except ValueError as e:
            errors.append(UserError(str(e), decl.param_locs[p.name]))
            bad = True
    return None if bad else values


def _connect(decls: list[NodeDecl], bound: dict[str, BoundNode], errors: list[UserError]) -> dict[str, set[str]]:
    """Node -> the nodes it reads from, with every connection checked (the nodes exist, the ports
    exist and their types agree, no required input is left open)."""
    needs: dict[str, set[str]] = {d.id: set() for d in decls}
    for decl in decls:
        for port, ref in decl.inputs.items():
            up_id, up_port = ref.split(".")
            if up_id not in needs:
                errors.append(UserError(f"input '{port}' refers to unknown node '{up_id}'{_hint(up_id, needs)}",
                                        decl.input_locs[port]))
                continue
            needs[decl.id].add(up_id)
            if decl.id in bound and up_id in bound:
                why = _port_mismatch(bound[decl.id], port, bound[up_id], up_port)
                if why:
                    errors.append(UserError(why, decl.input_locs[port]))
        if decl.id in bound:
            for p in bound[decl.id].cls.inputs:
                if p.name not in decl.inputs and not p.optional:
                    errors.append(UserError(f"input port '{p.name}' ({p.type}) is not connected", decl.loc))
    return needs


def _takes_truth(cls) -> bool:
    return cls.takes_truth or (bool(cls.outputs) and all(p.type == "files" for p in cls.outputs))


def _truth_errors(decls: list[NodeDecl], bound: dict[str, BoundNode]) -> list[UserError]:
    """A truth output may flow only into exporters, evaluators and simulators, or into an input the
    graph names under the node's ``truth:``; a name there must be one of the node's inputs."""
    errors = []
    for decl in decls:
        b = bound.get(decl.id)
        if b is None:
            continue
        for name in decl.truth:
            if name not in decl.inputs:
                errors.append(UserError(f"'truth' names '{name}', which is not a connected input of this node",
                                        decl.truth_loc))
        if _takes_truth(b.cls):
            continue
        for port, ref in decl.inputs.items():
            up_id, up_port = ref.split(".")
            up = bound.get(up_id)
            out = next((p for p in up.cls.outputs if p.name == up_port), None) if up else None
            if out is not None and out.truth and port not in decl.truth:
                errors.append(UserError(
                    f"input '{port}' reads {ref}, the synthetic truth: a measuring node must not see it. If this is "
                    f"on purpose (a best case, a test), say so with  truth: [{port}]", decl.input_locs[port]))
    return errors


def _port_mismatch(b: BoundNode, port: str, up: BoundNode, up_port: str) -> str | None:
    """Why input ``port`` of ``b`` cannot read output ``up_port`` of ``up``, or None."""
    in_ports = {p.name: p for p in b.cls.inputs}
    if port not in in_ports:
        return (f"'{b.decl.type}' has no input port '{port}'{_hint(port, in_ports)}; inputs: "
                f"{', '.join(in_ports) or 'none'}")
    out_ports = {p.name: p for p in up.cls.outputs}
    if up_port not in out_ports:
        return (f"node '{up.id}' ({up.decl.type}) has no output port '{up_port}'{_hint(up_port, out_ports)}; "
                f"outputs: {', '.join(out_ports) or 'none'}")
    if not in_ports[port].takes(out_ports[up_port].type):
        return f"input '{port}' takes type '{in_ports[port].type}' but '{up.id}.{up_port}' gives '{out_ports[up_port].type}'"
    return None


def _specs(b: BoundNode, nodes: dict[str, BoundNode], reg: registry_mod.Registry) -> dict:
    """A node's output specs from its upstream's (which come first in ``nodes``); GraphErrors with
    one clear line for a plugin that cannot say what it outputs."""
    inputs = {port: nodes[ref.split(".")[0]].specs.get(ref.split(".")[1]) for port, ref in b.decl.inputs.items()}
    try:
        specs = b.node.specs(b.params, inputs, reg.types)
    except SpecError as e:
        raise GraphErrors([UserError(str(e), b.decl.loc)]) from None
    except Exception as e:  # a plugin's bug must still come out as one clear line
        raise GraphErrors([UserError(f"node type '{b.decl.type}' ({reg.node_plugin[b.decl.type]}) failed to say "
                                     f"what it outputs: {type(e).__name__}: {e}", b.decl.loc)]) from None
    missing = [p.name for p in b.cls.outputs if p.name not in specs]
    if missing:
        raise GraphErrors([UserError(f"node type '{b.decl.type}' gave no spec for outputs {missing} (a plugin bug)",
                                     b.decl.loc)])
    b.input_rates = {port: s.fps for port, s in inputs.items() if isinstance(s, (FrameSpec, RaggedSpec)) and s.fps}
    return _with_steps(_with_rate(specs, set(b.input_rates.values())), b.cls.outputs, reg.types)


def _with_steps(specs: dict, outputs, types) -> dict:
    """Dense outputs of a float type with a precision take it (the store keeps them to it)."""
    steps = {p.name: types.get(p.type).step for p in outputs}
    return {port: dataclasses.replace(s, step=steps[port]) if isinstance(s, FrameSpec) and steps.get(port)
            and np.dtype(s.dtype).kind == "f" else s for port, s in specs.items()}


def _with_rate(specs: dict, rates: set[float]) -> dict:
    """Per-frame outputs that say no frame rate take their inputs' one, where they agree on one."""
    if len(rates) != 1:
        return specs
    (fps,) = rates
    return {port: dataclasses.replace(s, fps=fps) if isinstance(s, (FrameSpec, RaggedSpec)) and not s.fps else s
            for port, s in specs.items()}
