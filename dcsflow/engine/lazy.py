"""Modules imported when first used: a plugin's heavy libraries (Open3D, SciPy) cost nothing to
the commands that only read node declarations (``validate``, ``plugins``, ``--help``).

Thread-safe: the first look-up in a lazy module runs its import while other threads that look up
a name it does not have yet wait for the whole import (a server's threads reach Open3D at once),
so no thread sees a module half made."""

from __future__ import annotations

import importlib.util
import sys
import threading
from types import ModuleType

#: held while a lazy module is made, so two threads asking for one at once get the same module
_MAKING = threading.Lock()

#: module name -> the lock held while that lazy module is imported
_IMPORT_LOCKS: dict[str, threading.RLock] = {}

#: the lazy modules whose import is running (the importing thread's own look-ups find what is made)
_IMPORTING: set[str] = set()


class _LazyModule(ModuleType):
    """A module not imported yet: the first name looked up that it lacks imports it, under its
    lock; afterwards it is a plain module."""

    def __getattr__(self, attr: str):
        name = self.__spec__.name
        with _IMPORT_LOCKS[name]:
            if type(self) is _LazyModule and name not in _IMPORTING:
                _IMPORTING.add(name)
                try:
                    self.__spec__.loader.exec_module(self)
                    self.__class__ = ModuleType
                finally:
                    _IMPORTING.discard(name)
        return ModuleType.__getattribute__(self, attr)


def lazy_import(name: str) -> ModuleType:
    """The module ``name``, imported at the first look-up of a name in it; the module itself when
    it is already loaded. A module that is not installed fails here."""
    module = sys.modules.get(name)
    if module is None:
        spec = importlib.util.find_spec(name)  # imports its package, if any: outside the lock
        if spec is None:
            raise ModuleNotFoundError(f"No module named '{name}'", name=name)
        with _MAKING:
            module = sys.modules.get(name) or _lazy_module(spec)
    return module


def _lazy_module(spec) -> ModuleType:
    """A lazy module of ``spec``, in sys.modules: its code has not run yet."""
    module = importlib.util.module_from_spec(spec)
    _IMPORT_LOCKS[spec.name] = threading.RLock()
    module.__class__ = _LazyModule
    sys.modules[spec.name] = module
    return module
