"""Errors a user can act on.

Everything that is the user's input being wrong (a graph file, a param, a missing file, a broken
plugin) raises a :class:`UserError` with the place it comes from. The CLI prints these as
``error: FILE:LINE: node 'ID': message`` and exits 2 without a traceback.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Location:
    """Where in the user's input a problem is: a file, a line (1-based), a node id."""

    file: str | None = None
    line: int | None = None
    node: str | None = None

    def prefix(self) -> str:
        parts = []
        if self.file:
            parts.append(f"{self.file}:{self.line}" if self.line else self.file)
        if self.node:
            parts.append(f"node '{self.node}'")
        return ": ".join(parts)


class UserError(Exception):
    """One problem with the user's input, with where it is."""

    def __init__(self, message: str, location: Location | None = None):
        super().__init__(message)
        self.message = message
        self.location = location or Location()

    def __str__(self) -> str:
        prefix = self.location.prefix()
        return f"{prefix}: {self.message}" if prefix else self.message


class GraphErrors(Exception):
    """Several problems found together (validation reports all it finds, not just the first)."""

    def __init__(self, errors: list[UserError]):
        super().__init__("\n".join(str(e) for e in errors))
        self.errors = errors


class StoreError(Exception):
    """The store cannot be used as asked (locked, damaged, wrong version)."""


class RunError(Exception):
    """A run that cannot go on because its store cannot be written (a full disk, a lost mount).
    What the manifest recorded before stands; the journal is untouched."""
