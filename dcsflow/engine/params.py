"""Typed node parameters: defaults, bounds, choices, and validation with clear messages."""

from __future__ import annotations

import difflib
import math
import reprlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .regularfile import RefusedPath, check_file_or_folder

_KINDS = ("int", "float", "bool", "str", "path", "list", "dict")

_short = reprlib.Repr()
_short.maxstring, _short.maxother, _short.maxlist, _short.maxdict, _short.maxlevel = 60, 60, 6, 6, 3


def shown(value: Any) -> str:
    """A value as an error message shows it: at most a line, however large the value."""
    return _short.repr(value)


@dataclass(frozen=True)
class Param:
    """One parameter of a node type.

    ``kind`` is one of int, float, bool, str, path, list, dict. A ``path`` is resolved relative to
    the graph file that names it and must exist (``must_exist``); what it names must be a regular
    file or a folder (a FIFO, a device or a socket is refused, through a symlink too). In cache keys
    it stands for the content of the file (or the listing of the folder), never for where it is.
    ``affects_output`` False keeps a param (a thread count, a simulated cost) out of cache keys.
    """

    name: str
    kind: str
    default: Any = None
    doc: str = ""
    min: float | None = None
    max: float | None = None
    choices: tuple | None = None
    units: str | None = None
    affects_output: bool = True
    must_exist: bool = True
    item_kind: str | None = None  # for list params: the kind of each element

    def __post_init__(self) -> None:
        if self.kind not in _KINDS:
            raise ValueError(f"param '{self.name}': kind must be one of {', '.join(_KINDS)}")

    def allowed(self) -> str:
        """The allowed values, in words, for error messages and listings."""
        if self.choices is not None:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if self.min is not None and self.max is not None:
            return f"{self.kind} in [{self.min}, {self.max}]"
        if self.min is not None:
            return f"{self.kind} >= {self.min}"
        if self.max is not None:
            return f"{self.kind} <= {self.max}"
        return self.kind

    def describe(self) -> dict:
        out = {"name": self.name, "kind": self.kind, "default": self.default, "doc": self.doc,
               "allowed": self.allowed()}
        if self.units:
            out["units"] = self.units
        if not self.affects_output:
            out["affects_output"] = False
        return out

    def check(self, value: Any, base_dir: Path | None) -> Any:
        """The validated value, or ValueError with a message naming the param and what is allowed."""
        v = self._coerce(value)
        if v is None:  # a param whose default is None, left unset
            return v
        if self.kind in ("int", "float"):
            if self.kind == "float" and not math.isfinite(v):
                raise ValueError(f"param '{self.name}' = {shown(value)} is not a finite number: allowed {self.allowed()}")
            if self.min is not None and v < self.min or self.max is not None and v > self.max:
                raise ValueError(f"param '{self.name}' = {shown(value)} is out of range: allowed {self.allowed()}")
        if self.kind == "list" and self.item_kind is not None:
            item = Param(self.name + "[]", self.item_kind, min=self.min, max=self.max, choices=self.choices)
            v = [item.check(x, base_dir) for x in v]
        elif self.choices is not None and v not in self.choices:
            close = difflib.get_close_matches(str(v), [str(c) for c in self.choices], n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ValueError(f"param '{self.name}' = {shown(value)} is not allowed: {self.allowed()}{hint}")
        if self.kind == "path" and v is not None:
            v = str(self._path(v, base_dir))
        return v

    def _path(self, value: str, base_dir: Path | None) -> Path:
        try:
            p = Path(value).expanduser()
        except RuntimeError as e:  # ~nosuchuser/...
            raise ValueError(f"param '{self.name}' = {shown(value)}: {e}") from None
        if not p.is_absolute() and base_dir is not None:
            p = base_dir / p
        if "\0" in value:
            raise ValueError(f"param '{self.name}' = {shown(value)}: a path cannot hold a NUL character")
        try:
            found = p.exists()
        except OSError as e:  # a name too long, a symlink loop
            raise ValueError(f"param '{self.name}' = {shown(value)}: cannot use this path: {e.strerror or e}") from None
        if self.must_exist and not found:
            raise ValueError(f"param '{self.name}': file not found: {shown(str(p))}")
        if found:
            try:
                check_file_or_folder(p)
            except RefusedPath as e:  # a FIFO would block its reader, a device read without end
                raise ValueError(f"param '{self.name}' = {shown(value)}: {e.why}") from None
        return p

    def _coerce(self, value: Any) -> Any:
        if value is None:
            if self.default is None:
                return None
            raise self._wrong_type(value)
        if self.kind == "bool":
            if isinstance(value, bool):
                return value
            raise self._wrong_type(value)
        if self.kind == "int":
            if isinstance(value, bool) or not isinstance(value, int):
                if isinstance(value, float) and value.is_integer():
                    return int(value)
                raise self._wrong_type(value)
            return int(value)
        if self.kind == "float":
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise self._wrong_type(value)
            return float(value)
        if self.kind in ("str", "path"):
            if not isinstance(value, str):
                raise self._wrong_type(value)
            return value
        if self.kind == "list":
            if not isinstance(value, (list, tuple)):
                raise self._wrong_type(value)
            return list(value)
        if self.kind == "dict":
            if not isinstance(value, dict):
                raise self._wrong_type(value)
            return dict(value)
        raise self._wrong_type(value)

    def _wrong_type(self, value: Any) -> ValueError:
        return ValueError(f"param '{self.name}' = {shown(value)} has the wrong type: expected {self.allowed()}")
