"""The import contract (docs/architecture.md): the engine imports nothing of dcsflow outside
``dcsflow.engine`` and no plugin; the face library imports the engine's public API (``dcsflow``)
at most; plugins import the engine only through ``dcsflow``, never ``dcsflow.engine``. Read from
the source with ``ast``, every import counted, those inside functions too. And no two modules of
the engine import each other, by any path."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from conftest import ROOT


def _architecture():
    """docs/architecture.py, which draws the picture of these imports: one reading of them."""
    spec = importlib.util.spec_from_file_location("architecture", ROOT / "docs" / "architecture.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


_arch = _architecture()
imports_of, package_of = _arch.imports_of, _arch.package_of


def files(*where: str) -> list[Path]:
    return sorted(p for w in where for p in (ROOT / w).rglob("*.py"))


def _dcsflow_modules(names: set[str]) -> set[str]:
    return {n for n in names if n == "dcsflow" or n.startswith("dcsflow.")}


@pytest.mark.parametrize("path", files("dcsflow/engine"), ids=lambda p: p.name)
def test_the_engine_imports_only_itself(path):
    names = imports_of(path, package_of(path))
    outside = {n for n in _dcsflow_modules(names) if not n.startswith("dcsflow.engine")}
    plugins = {n for n in names if n.split(".")[0].startswith("dcs_")}
    assert not outside and not plugins, (outside, plugins)


@pytest.mark.parametrize("path", files("dcsflow/face"), ids=lambda p: p.name)
def test_the_face_library_uses_the_public_api_at_most(path):
    names = imports_of(path, package_of(path))
    engine = {n for n in names if n.startswith("dcsflow.engine")}
    plugins = {n for n in names if n.split(".")[0].startswith("dcs_")}
    assert not engine and not plugins, (engine, plugins)


@pytest.mark.parametrize("path", files("plugins", "docs/examples"), ids=lambda p: str(p.relative_to(ROOT)))
def test_plugins_use_the_public_api(path):
    engine = {n for n in imports_of(path, package_of(path)) if n.startswith("dcsflow.engine")}
    assert not engine, engine


def test_the_public_api_is_what_plugins_get():
    import dcsflow
    for name in dcsflow.__all__:
        assert getattr(dcsflow, name) is not None, name


def test_the_picture_shows_no_forbidden_import():
    assert all(_arch.allowed(a, b) for a, b in _arch.edges()), [e for e in _arch.edges() if not _arch.allowed(*e)]


def test_the_checker_sees_a_forbidden_import(tmp_path):
    """The contract can fail: a plugin file importing the engine's internals is caught."""
    bad = tmp_path / "bad.py"
    bad.write_text("def f():\n    from dcsflow.engine.store import Store\n    from ..x import y\n")
    assert "dcsflow.engine.store" in imports_of(bad, "dcs_bad.sub")
    assert "dcs_bad.x" in imports_of(bad, "dcs_bad.sub")


def import_cycles(folder: Path, package: str) -> list[list[str]]:
    """The circles of imports among the modules of one package folder (``package`` its dotted
    name), each as the modules' names in order. Every import counts, those inside functions too:
    an import deferred into a function still makes each module need the other (a circle that
    only works while one of them imports lazily), so deferring one is no way out of a circle."""
    import networkx as nx
    modules = {p.stem: p for p in folder.glob("*.py") if p.stem != "__init__"}
    graph = nx.DiGraph()
    graph.add_nodes_from(modules)
    for name, path in modules.items():
        for imported in imports_of(path, package):
            target = imported.removeprefix(f"{package}.").split(".")[0]
            if imported.startswith(f"{package}.") and target in modules and target != name:
                graph.add_edge(name, target)
    return sorted(sorted(c) for c in nx.simple_cycles(graph))


def test_the_engine_has_no_import_circle():
    assert import_cycles(ROOT / "dcsflow" / "engine", "dcsflow.engine") == []


def test_the_circle_checker_sees_a_circle_made_inside_a_function(tmp_path):
    """Two modules that import each other, one at the top and one inside a function (as a circle
    is usually kept working), and a third importing one of them: the circle is found, once."""
    (tmp_path / "a.py").write_text("from . import b\n")
    (tmp_path / "b.py").write_text("def f():\n    from .a import g\n")
    (tmp_path / "c.py").write_text("from .a import x\n")
    assert import_cycles(tmp_path, "pkg") == [["a", "b"]]
