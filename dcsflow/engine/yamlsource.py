"""YAML that remembers where each value came from, for error messages with file:line.

A graph file is small and hand-written, so the reader refuses, before building anything, what
no graph needs and what could exhaust the machine (an alias bomb, a list nested thousands deep,
a file of megabytes): see the limits below, stated in docs/graphs.md.
"""

from __future__ import annotations

from pathlib import Path

import yaml

from . import regularfile
from .errors import Location, UserError


class LocatedDict(dict):
    """A mapping from a YAML file that knows its own line and the line of each key."""

    file: str = ""
    line: int = 0
    key_lines: dict

    def line_of(self, key) -> int:
        return self.key_lines.get(key, self.line)

    def at(self, key=None, node: str | None = None) -> Location:
        return Location(self.file, self.line_of(key) if key is not None else self.line, node)


class LocatedList(list):
    file: str = ""
    line: int = 0
    item_lines: list


#: the largest graph file read, in bytes
MAX_FILE_BYTES = 1 << 20
#: the most values (scalars, lists, mappings) a file may hold once its aliases are expanded
MAX_VALUES = 100_000
#: the deepest nesting of lists and mappings
MAX_DEPTH = 64

_CParser = getattr(yaml, "CSafeLoader", None)  # libyaml: about four times faster than PyYAML's own


class _Loader(_CParser or yaml.SafeLoader):
    pass


def _construct_mapping(loader: _Loader, node: yaml.MappingNode) -> LocatedDict:
    own = sum(1 for k, _ in node.value if k.tag != "tag:yaml.org,2002:merge")
    loader.flatten_mapping(node)  # a merge key (<<: *base) puts the merged pairs first
    merged = len(node.value) - own
    out = LocatedDict()
    out.file, out.line, out.key_lines = loader.name, node.start_mark.line + 1, {}
    from_merge: set = set()
    for i, (key_node, value_node) in enumerate(node.value):
        key = loader.construct_object(key_node, deep=True)
        try:
            hash(key)
        except TypeError:
            raise UserError("a mapping key must be a plain value", Location(loader.name, key_node.start_mark.line + 1))
        if key in out and key not in from_merge:
            raise UserError(f"key '{key}' appears twice in one mapping",
                            Location(loader.name, key_node.start_mark.line + 1))
        if i < merged:
            from_merge.add(key)  # a key of the mapping itself overrides a merged one, as YAML says
        else:
            from_merge.discard(key)
        out[key] = loader.construct_object(value_node, deep=True)
        out.key_lines[key] = key_node.start_mark.line + 1
    return out


def _construct_sequence(loader: _Loader, node: yaml.SequenceNode) -> LocatedList:
    out = LocatedList(loader.construct_object(v, deep=True) for v in node.value)
    out.file, out.line = loader.name, node.start_mark.line + 1
    out.item_lines = [v.start_mark.line + 1 for v in node.value]
    return out


_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)
_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_SEQUENCE_TAG, _construct_sequence)


class _Level:
    """One open list or mapping while the event stream is read: the values it holds so far (with
    aliases expanded), its anchor, and where in it the stream is (for naming the field)."""

    def __init__(self, event=None):
        self.values = 1 if event is not None else 0
        self.anchor = getattr(event, "anchor", None)
        self.mapping = isinstance(event, yaml.MappingStartEvent)
        self.items = 0  # events of its own items seen (a mapping's keys and values alternate)
        self.key = None

    def place(self) -> str:
        if self.mapping:
            return f".{self.key}" if self.key is not None else ""
        return f"[{self.items - 1}]" if self.items else ""

    def child_seen(self, event) -> None:
        if self.mapping and self.items % 2 == 0:
            self.key = event.value if isinstance(event, yaml.ScalarEvent) else "?"
        self.items += 1


def _check_limits(text: str, name: str) -> None:
    """Refuse nesting deeper than MAX_DEPTH and more than MAX_VALUES values with aliases expanded,
    from the event stream alone (nothing is built, so an alias bomb costs nothing)."""
    sizes: dict[str, int] = {}  # anchor -> values it stands for
    stack = [_Level()]

    def field() -> str:
        places = [level.place() for level in stack[1:]]  # stack[0] holds the document itself
        if len(places) > 8:
            places = places[:6] + [f"...({len(places) - 6} levels more)"]
        return "".join(places).lstrip(".") or "the document"

    def add(n: int, event) -> None:
        stack[-1].values += n
        if sum(level.values for level in stack) > MAX_VALUES:
            what = f"the alias *{event.anchor}" if isinstance(event, yaml.AliasEvent) else "this value"
            raise UserError(f"{field()}: the file holds more than {MAX_VALUES:,} values once its aliases are "
                            f"expanded ({what} passes the limit); a graph file is limited to that", _at(name, event))

    for event in yaml.parse(text, Loader=_Loader):
        if isinstance(event, (yaml.SequenceStartEvent, yaml.MappingStartEvent, yaml.ScalarEvent, yaml.AliasEvent)):
            stack[-1].child_seen(event)
        if isinstance(event, (yaml.SequenceStartEvent, yaml.MappingStartEvent)):
            stack.append(_Level(event))
            if len(stack) - 1 > MAX_DEPTH:
                raise UserError(f"{field()}: lists and mappings are nested more than {MAX_DEPTH} deep here; a "
                                "graph file is limited to that", _at(name, event))
        elif isinstance(event, (yaml.SequenceEndEvent, yaml.MappingEndEvent)):
            level = stack.pop()
            if level.anchor is not None:
                sizes[level.anchor] = level.values
            add(level.values, event)
        elif isinstance(event, yaml.ScalarEvent):
            if event.anchor is not None:
                sizes[event.anchor] = 1
            add(1, event)
        elif isinstance(event, yaml.AliasEvent):
            add(sizes.get(event.anchor, 1), event)


def _at(name: str, event) -> Location:
    return Location(name, event.start_mark.line + 1 if event.start_mark else None)


def _read_text(path: Path, name: str) -> str:
    try:
        data = regularfile.read_regular_file(path, MAX_FILE_BYTES, "a graph file")
        return data.decode("utf-8")
    except FileNotFoundError:
        raise UserError("graph file not found", Location(name))
    except regularfile.FileTooLarge as e:
        raise UserError(f"the file {e.why} (put large data in a file that a path param names)", Location(name))
    except regularfile.RefusedPath as e:
        raise UserError(f"the graph file {e.why}", Location(name))
    except (OSError, UnicodeDecodeError) as e:
        raise UserError(f"cannot read graph file: {e}", Location(name))


def load(path: Path, shown_as: str | None = None):
    """Parse one YAML file; UserError with file:line on syntax errors, unreadable files and files
    past the limits."""
    name = shown_as or str(path)
    text = _read_text(path, name)
    loader = None
    try:
        _check_limits(text, name)
        loader = _Loader(text)
        loader.name = name
        return loader.get_single_data()
    except yaml.MarkedYAMLError as e:
        mark = e.problem_mark or e.context_mark
        line = mark.line + 1 if mark else None
        raise UserError(f"not valid YAML: {e.problem or e.context}", Location(name, line))
    except yaml.YAMLError as e:
        raise UserError(f"not valid YAML: {e}", Location(name))
    finally:
        if loader is not None:
            loader.dispose()
