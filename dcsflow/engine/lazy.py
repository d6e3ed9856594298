"""Modules imported when first used: a plugin's heavy libraries (Open3D, SciPy) cost nothing to
the commands that only read node declarations (``validate``, ``plugins``, ``--help``)."""

from __future__ import annotations

import importlib.util
import sys
from types import ModuleType


def lazy_import(name: str) -> ModuleType:
    """The module ``name``, loaded at its first attribute access (stdlib's LazyLoader); the
    module itself when it is already loaded. A module that is not installed fails here."""
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.find_spec(name)
    if spec is None:
        raise ModuleNotFoundError(f"No module named '{name}'", name=name)
    spec.loader = importlib.util.LazyLoader(spec.loader)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module
