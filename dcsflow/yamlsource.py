"""YAML that remembers where each value came from, for error messages with file:line."""

from __future__ import annotations

from pathlib import Path

import yaml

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


class _Loader(yaml.SafeLoader):
    pass


def _construct_mapping(loader: _Loader, node: yaml.MappingNode) -> LocatedDict:
    loader.flatten_mapping(node)
    out = LocatedDict()
    out.file, out.line, out.key_lines = loader.name, node.start_mark.line + 1, {}
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=True)
        try:
            hash(key)
        except TypeError:
            raise UserError("a mapping key must be a plain value", Location(loader.name, key_node.start_mark.line + 1))
        if key in out:
            raise UserError(f"key '{key}' appears twice in one mapping",
                            Location(loader.name, key_node.start_mark.line + 1))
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


def load(path: Path, shown_as: str | None = None):
    """Parse one YAML file; UserError with file:line on syntax errors or unreadable files."""
    name = shown_as or str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise UserError("graph file not found", Location(name))
    except (OSError, UnicodeDecodeError) as e:
        raise UserError(f"cannot read graph file: {e}", Location(name))
    loader = None
    try:
        loader = _Loader(text)  # it already reads: a control character fails here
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
