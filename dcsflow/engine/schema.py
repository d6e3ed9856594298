"""A JSON Schema of graph files, built from the registered node types (for editors)."""

from __future__ import annotations

from .registry import Registry

_JSON_TYPES = {"int": "integer", "float": "number", "bool": "boolean", "str": "string", "path": "string",
               "list": "array", "dict": "object"}


_TRUTH = {"type": "array", "items": {"type": "string"},
          "description": "inputs this graph feeds the synthetic truth on purpose (a best case, a test)"}


def _param_schema(p) -> dict:
    s: dict = {"type": _JSON_TYPES[p.kind], "description": p.doc}
    if p.default is not None:
        s["default"] = p.default
    target = s
    if p.kind == "list" and p.item_kind:
        s["items"] = target = {"type": _JSON_TYPES[p.item_kind]}
    if p.min is not None:
        target["minimum"] = p.min
    if p.max is not None:
        target["maximum"] = p.max
    if p.choices is not None:
        target["enum"] = list(p.choices)
    return s
_KEEP = {"type": "boolean", "default": True,
         "description": "false: an intermediate; its per-frame outputs are dropped once everything that reads them "
                        "is done, and computed again if a rerun needs them"}


def graph_schema(reg: Registry) -> dict:
    node_variants = []
    for type_name in sorted(reg.nodes):
        cls = reg.nodes[type_name]
        node_variants.append({
            "type": "object",
            "description": cls.doc.strip().splitlines()[0] if cls.doc.strip() else type_name,
            "properties": {
                "id": {"type": "string", "pattern": r"^[A-Za-z_][A-Za-z0-9_-]*$"},
                "type": {"const": type_name},
                "params": {"type": "object", "additionalProperties": False,
                           "properties": {p.name: _param_schema(p) for p in cls.params}},
                "inputs": {"type": "object", "additionalProperties": False,
                           "properties": {p.name: {"type": "string", "pattern": r"^[^.]+\.[^.]+$",
                                                   "description": f"{p.type}: {p.doc}"} for p in cls.inputs}},
                "truth": _TRUTH,
                "keep": _KEEP,
            },
            "required": ["id", "type"],
            "additionalProperties": False,
        })
    override = {"type": "object", "properties": {"type": {"enum": sorted(reg.nodes)}, "params": {"type": "object"},
                                                 "inputs": {"type": "object"}, "truth": _TRUTH,
                                                 "keep": _KEEP},
                "additionalProperties": False}
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "dcsflow graph",
        "type": "object",
        "properties": {
            "dcsflow": {"const": 1, "description": "graph format version"},
            "extends": {"type": "string", "description": "a graph file this one overlays, relative to it"},
            "plugins": {"type": "array", "items": {"type": "string"}},
            "frame_chunk": {"type": "integer", "minimum": 1, "maximum": 10000, "default": 25},
            "retries": {"type": "integer", "minimum": 0, "maximum": 10, "default": 1,
                        "description": "times a failed work item is run again before the run reports it"},
            "nodes": {"type": "array", "items": {"oneOf": node_variants}},
            "override": {"type": "object", "additionalProperties": override},
        },
        "required": ["dcsflow"],
        "additionalProperties": False,
    }
