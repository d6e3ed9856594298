"""A benchmark table in the docs says so when the code it measured has changed since: the docs mark
exactly their stale tables, and a change to a benchmarked module makes its table stale."""

from __future__ import annotations

import subprocess
import sys

from dcsflow.engine import cli, figures, registry, staleness
from conftest import ROOT

PERFORMANCE = ROOT / "docs" / "performance.md"


def test_the_docs_mark_exactly_their_stale_tables():
    """Every table of docs/performance.md whose benchmark's code changed since the commit it names
    carries the stale line, and no other does (`dcsflow bench --mark-stale docs/performance.md`
    makes it so)."""
    covers = {b.name: b.covered() for b in registry.load().benchmarks()}
    stale, marked = staleness.stale_tables(PERFORMANCE, covers), staleness.marked(PERFORMANCE)
    wrong = {n: (marked.get(n, "fresh"), stale.get(n, "fresh")) for n in set(stale) | set(marked)
             if marked.get(n) != stale.get(n)}
    assert not wrong, wrong  # name -> (what the table says, what is so)


def _git(repo, *args) -> str:
    done = subprocess.run(["git", "-C", str(repo), *args], capture_output=True, text=True, check=True)
    return done.stdout.strip()


def _table(commit: str) -> list[str]:
    return [f"`dcsflow bench --only toy --figures doc.md`: 2026-12-25, commit {commit}, a CPU (2 cores, 1 GiB), 3 s.",
            "", "| figure | value | target | |", "| --- | --- | --- | --- |", "| speed | 1 s | <= 2 | met |"]


def test_a_change_to_the_code_a_benchmark_covers_makes_its_table_stale(tmp_path, monkeypatch, capsys):
    repo = tmp_path / "repo"
    (repo / "toypkg").mkdir(parents=True)
    (repo / "toypkg" / "__init__.py").write_text("")
    (repo / "toypkg" / "code.py").write_text("SPEED = 1\n")
    (repo / "other.py").write_text("")
    _git(repo, "init", "-q")
    _git(repo, "-c", "user.name=t", "-c", "user.email=t@t", "add", ".")
    _git(repo, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-q", "-m", "toy")
    head = _git(repo, "rev-parse", "--short", "HEAD")
    doc = repo / "doc.md"
    doc.write_text("\n".join(["# Toy", "<!-- bench: toy -->", *_table(head), "<!-- /bench -->", ""]))
    monkeypatch.syspath_prepend(str(repo))
    sys.modules.pop("toypkg", None)
    covers = {"toy": ("toypkg",)}
    assert staleness.stale_tables(doc, covers) == {}
    (repo / "other.py").write_text("x = 1\n")  # code it does not cover
    assert staleness.stale_tables(doc, covers) == {}
    (repo / "toypkg" / "code.py").write_text("SPEED = 2\n")
    stale = staleness.stale_tables(doc, covers)
    assert "toypkg/code.py" in stale["toy"] and head in stale["toy"]
    staleness.mark(doc, stale)
    text = doc.read_text()
    assert staleness.marked(doc) == stale and f"{staleness.STALE} the code it measures has changed" in text
    staleness.mark(doc, stale)  # marking again changes nothing
    assert doc.read_text() == text
    (repo / "toypkg" / "added.py").write_text("")  # a new file counts too
    assert "toypkg/added.py" in staleness.stale_tables(doc, covers)["toy"]
    staleness.mark(doc, {})
    assert staleness.marked(doc) == {} and doc.read_text().splitlines()[2:4] == _table(head)[:2]
    # a table measured with uncommitted changes, or at a commit this checkout lacks, is stale
    doc.write_text("\n".join(["<!-- bench: toy -->", *_table(head + " with uncommitted changes"), "<!-- /bench -->"]))
    assert "uncommitted" in staleness.stale_tables(doc, covers)["toy"]
    doc.write_text("\n".join(["<!-- bench: toy -->", *_table("0123abc"), "<!-- /bench -->"]))
    assert "does not know commit 0123abc" in staleness.stale_tables(doc, covers)["toy"]


def test_a_run_that_writes_the_table_anew_drops_the_stale_line(tmp_path):
    doc = tmp_path / "doc.md"
    doc.write_text("\n".join(["<!-- bench: toy -->", *_table("abc1234"), "<!-- /bench -->", ""]))
    staleness.mark(doc, {"toy": "the code changed"})
    assert staleness.marked(doc) == {"toy": "the code changed"}
    result = {"name": "toy", "seconds": 1.0, "figures": [{"name": "speed", "value": 1, "unit": "s", "target": "<= 2",
                                                          "ok": True}]}
    figures.write(doc, [result], {"cpu": "a CPU", "cores": 2, "memory_gib": 1}, "2026-12-25, commit def5678")
    assert staleness.marked(doc) == {}


def test_mark_stale_outside_a_checkout_is_a_clear_error(tmp_path, capsys):
    doc = tmp_path / "doc.md"
    doc.write_text("\n".join(["<!-- bench: engine.demo -->", *_table("abc1234"), "<!-- /bench -->", ""]))
    assert cli.main(["bench", "--only", "engine.demo", "--mark-stale", str(doc)]) == 2
    assert "is in no git checkout" in capsys.readouterr().err


def test_marking_some_benchmarks_leaves_the_other_tables_as_they_are(tmp_path):
    doc = tmp_path / "doc.md"
    doc.write_text("\n".join(["<!-- bench: a -->", *_table("abc1234"), "<!-- /bench -->",
                              "<!-- bench: b -->", *_table("abc1234"), "<!-- /bench -->", ""]))
    staleness.mark(doc, {"a": "changed", "b": "changed"})
    staleness.mark(doc, {}, {"a"})  # only a's table is looked at: b keeps its mark
    assert staleness.marked(doc) == {"b": "changed"}
