"""`dcsflow bench --figures DOC`: each benchmark's figures replace its marked table in the doc, with
the date, machine and commit; a doc without the marks, unpaired marks or --quick are refused
before anything runs, naming the file and line."""

from __future__ import annotations

import pytest

from dcsflow import Benchmark, Figure, at_most
from dcsflow.engine import cli, figures, registry

DOC = """# Figures

Prose before.

<!-- bench: toy.speed -->
| an old table | 1 |
<!-- /bench -->

Prose after, kept.
"""


@pytest.fixture
def toy(monkeypatch):
    """A registry holding one benchmark, which counts its runs: one figure met, one missed, one
    for information."""
    runs = []

    def run(quick):
        runs.append(quick)
        return [at_most("seconds a frame", 0.42, 1.0, "s"), at_most("bytes a frame", 7.5, 5.0, "MB"),
                Figure("bad pixels", 9.9, "%", "< plain 9.3", False),
                Figure("frames | rerun", "3 / 45", "items", "(for information)", True),
                Figure("needs a package", 0, "", "skipped", False), Figure("a peer's", 1.5, "s", "", True)]
    monkeypatch.setattr(registry.load(), "benchmarks", lambda: [Benchmark("toy.speed", "a toy", run)])
    return runs


def test_the_figures_replace_the_marked_table_and_nothing_else(toy, tmp_path, capsys):
    doc = tmp_path / "perf.md"
    doc.write_text(DOC)
    assert cli.main(["bench", "--only", "toy", "--figures", str(doc)]) == 1  # a figure missed
    text = doc.read_text()
    assert "an old table" not in text and text.startswith("# Figures\n\nProse before.\n")
    assert text.endswith("<!-- /bench -->\n\nProse after, kept.\n")
    assert "| seconds a frame | 0.42 s | <= 1.0 | met |" in text
    assert "| bytes a frame | 7.5 MB | <= 5.0 | **missed** |" in text
    assert "| bad pixels | 9.9 % | < plain 9.3 | **missed** |" in text
    assert "| frames \\| rerun | 3 / 45 items | (for information) |  |" in text
    assert "| needs a package | 0  | skipped | **skipped** |" in text and "| a peer's | 1.5 s |  |  |" in text
    header = next(line for line in text.splitlines() if line.startswith("`dcsflow bench"))
    assert "--only toy.speed --figures" in header and "commit" in header and "cores" in header
    flags = next((line for line in open("/proc/cpuinfo") if line.startswith("flags")), "").split()
    assert ("AVX-512" in header) == ("avx512f" in flags)  # two CPUs of one name told apart
    assert cli.main(["bench", "--only", "toy", "--figures", str(doc)]) == 1
    assert doc.read_text().count("| seconds a frame |") == 1 and toy == [False, False]


@pytest.mark.parametrize("text, said", [
    ("# no marks\n", "no table for toy.speed"),
    ("<!-- bench: toy.speed -->\n| x |\n", ":1: the table for 'toy.speed' has no '<!-- /bench -->'"),
    ("x\n<!-- /bench -->\n", ":2: '<!-- /bench -->' without"),
    ("<!-- bench: toy.speed -->\n<!-- bench: other -->\n", ":2: a table for 'other' starts inside"),
    ("<!-- bench: toy.speed -->\n<!-- /bench -->\n<!-- bench: toy.speed -->\n<!-- /bench -->\n",
     ":3: a second table for 'toy.speed'"),
])
def test_a_doc_that_cannot_take_the_figures_is_refused_before_anything_runs(toy, tmp_path, capsys, text, said):
    doc = tmp_path / "perf.md"
    doc.write_text(text)
    assert cli.main(["bench", "--only", "toy", "--figures", str(doc)]) == 2
    err = capsys.readouterr().err
    assert said in err and str(doc) in err and toy == []
    assert doc.read_text() == text


def test_quick_figures_are_not_written(toy, tmp_path, capsys):
    doc = tmp_path / "perf.md"
    doc.write_text(DOC)
    assert cli.main(["bench", "--quick", "--only", "toy", "--figures", str(doc)]) == 2
    assert "--quick" in capsys.readouterr().err and toy == [] and doc.read_text() == DOC


def test_the_commit_says_when_the_checkout_has_changes(tmp_path):
    import subprocess
    assert figures.commit(tmp_path) == "not a git checkout"
    git = ["git", "-C", str(tmp_path), "-c", "user.name=t", "-c", "user.email=t@t"]
    subprocess.run([*git, "init", "-q"], check=True)
    (tmp_path / "a").write_text("1")
    subprocess.run([*git, "add", "a"], check=True)
    subprocess.run([*git, "commit", "-qm", "a"], check=True)
    clean = figures.commit(tmp_path)
    assert len(clean) >= 7 and "uncommitted" not in clean
    (tmp_path / "doc.md").write_text("x")
    subprocess.run([*git, "add", "doc.md"], check=True)
    subprocess.run([*git, "commit", "-qm", "doc"], check=True)
    clean = figures.commit(tmp_path)
    (tmp_path / "doc.md").write_text("figures")  # the document the figures go into is the command's output
    assert figures.commit(tmp_path, tmp_path / "doc.md") == clean
    assert figures.commit(tmp_path) == clean + " with uncommitted changes"
    (tmp_path / "a").write_text("2")
    assert figures.commit(tmp_path, tmp_path / "doc.md") == clean + " with uncommitted changes"


def test_a_failing_benchmark_is_reported_and_the_others_still_written(monkeypatch, tmp_path, capsys):
    def broken(quick):
        raise AttributeError("'_Context' object has no attribute 'connected'")
    monkeypatch.setattr(registry.load(), "benchmarks", lambda: [
        Benchmark("toy.first", "", lambda quick: [at_most("a", 1.0, 2.0, "s")]), Benchmark("toy.broken", "", broken),
        Benchmark("toy.last", "", lambda quick: [at_most("b", 1.0, 2.0, "s")])])
    doc = tmp_path / "perf.md"
    doc.write_text("".join(f"<!-- bench: toy.{n} -->\n<!-- /bench -->\n" for n in ("first", "broken", "last")))
    assert cli.main(["bench", "--only", "toy", "--figures", str(doc)]) == 1
    assert "FAIL toy.broken: AttributeError" in capsys.readouterr().out
    text = doc.read_text()
    assert "| a | 1.0 s |" in text and "| b | 1.0 s |" in text
    assert "<!-- bench: toy.broken -->\n<!-- /bench -->" in text  # its old table stays


def test_every_benchmark_has_a_table_in_the_performance_doc_and_every_table_a_benchmark():
    """docs/performance.md's tables are what `dcsflow bench --figures` writes: one mark for each
    benchmark the built-in plugins register, and no mark that no benchmark fills."""
    from conftest import ROOT
    marked = set(figures.marks(ROOT / "docs" / "performance.md"))
    registered = {b.name for b in registry.load().benchmarks()}
    assert marked == registered, (f"benchmarks without a table: {sorted(registered - marked)}; "
                                  f"tables of no benchmark: {sorted(marked - registered)}")
