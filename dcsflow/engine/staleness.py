"""Which benchmark tables of a document no longer describe the code they measured.

A table's first line names the commit its figures were measured at (``figures.table`` writes it);
its benchmark names the code the figures depend on (``Benchmark.covers``: packages and modules by
dotted name, its own package where it names none). The table is stale when a source file of that
code differs between that commit and the checkout as it stands (changed in a later commit, in the
working tree, or added since), when the checkout does not know the commit, or when the figures
were measured with uncommitted changes (the code they measured is then not known).

A stale table says so in a line of its own under its first one (``mark``); a run of its benchmark
with ``--figures`` writes the table anew, without it.
"""

from __future__ import annotations

import importlib.util
import os
import re
from pathlib import Path

from . import figures

STALE = "**Stale:**"
_RERUN = ": the command above measures it again."
_MEASURED = re.compile(r", commit ([0-9a-f]{7,40})( with uncommitted changes)?,")


def source_paths(names: tuple[str, ...]) -> list[Path]:
    """The source folders (packages) and files (modules) of dotted names; ValueError naming one that
    cannot be found."""
    out = []
    for name in names:
        spec = importlib.util.find_spec(name)
        if spec is None:
            raise ValueError(f"a benchmark covers '{name}', which is no module or package")
        if spec.submodule_search_locations:
            out += [Path(p) for p in spec.submodule_search_locations]
        else:
            out.append(Path(spec.origin))
    return out


def changed_since(checkout: Path, commit: str, paths: list[Path]) -> list[str] | None:
    """The files under ``paths`` that differ between ``commit`` and the working tree (tracked ones
    changed, untracked ones added), relative to the checkout; None when it does not know the commit."""
    inside = [os.path.relpath(p, checkout) for p in paths if Path(p).resolve().is_relative_to(checkout.resolve())]
    if not inside:
        return []
    diff = figures.git(checkout, "diff", "--name-only", commit, "--", *inside)
    if diff.returncode != 0:
        return None
    added = figures.git(checkout, "ls-files", "--others", "--exclude-standard", "--", *inside)
    return sorted({*diff.stdout.split(), *added.stdout.split()} - {""})


def why_stale(first_line: str, covers: tuple[str, ...], checkout: Path) -> str | None:
    """Why a table whose first line is ``first_line`` no longer describes the code its benchmark
    covers, or None while it does."""
    found = _MEASURED.search(first_line)
    if found is None:
        return "its first line names no commit it was measured at"
    commit, uncommitted = found.group(1), found.group(2)
    if uncommitted:
        return f"it was measured at commit {commit} with uncommitted changes: the code it measured is not known"
    changed = changed_since(checkout, commit, source_paths(covers))
    if changed is None:
        return f"this checkout does not know commit {commit}, which it was measured at"
    if not changed:
        return None
    shown = ", ".join(changed[:6]) + (f" and {len(changed) - 6} more" if len(changed) > 6 else "")
    return f"the code it measures has changed since commit {commit} ({shown})"


def stale_tables(doc: Path, covers: dict[str, tuple[str, ...]]) -> dict[str, str]:
    """Benchmark name -> why its table in ``doc`` is stale, for the tables of the benchmarks named
    in ``covers`` (name -> what it covers), against the git checkout holding ``doc``; ValueError
    where ``doc`` is in none."""
    top = figures.git(doc.resolve().parent, "rev-parse", "--show-toplevel")
    if top.returncode != 0:
        raise ValueError(f"{doc} is in no git checkout: which code its tables measured is not known")
    checkout = Path(top.stdout.strip())
    lines = doc.read_text().splitlines()
    out = {}
    for name, (start, _) in figures.marks(doc, lines).items():
        if name in covers:
            why = why_stale(lines[start + 1], covers[name], checkout)
            if why:
                out[name] = why
    return out


def marked(doc: Path) -> dict[str, str]:
    """Benchmark name -> the reason its table in ``doc`` gives for being stale, of the tables that
    carry the stale line."""
    lines = doc.read_text().splitlines()
    out = {}
    for name, (start, end) in figures.marks(doc, lines).items():
        for line in lines[start + 1:end]:
            if line.startswith(STALE):
                out[name] = line[len(STALE):].strip().removesuffix(_RERUN).strip()
    return out


def mark(doc: Path, stale: dict[str, str], names: set[str] | None = None) -> None:
    """Give each table of ``doc`` of the benchmarks ``names`` (None: every table) the stale line
    if its benchmark is in ``stale`` (name -> why), and take it from the others, atomically; the
    tables of other benchmarks are left as they are."""
    lines = doc.read_text().splitlines()
    found = figures.marks(doc, lines)
    for name, (start, end) in sorted(found.items(), key=lambda kv: kv[1][0], reverse=True):
        if names is not None and name not in names:
            continue
        body = _unmarked(lines[start + 1:end])
        if name in stale:
            body[1:1] = ["", f"{STALE} {stale[name]}{_RERUN}"]
        lines[start + 1:end] = body
    figures.write_lines(doc, lines)


def _unmarked(body: list[str]) -> list[str]:
    """A table's lines without its stale line and the blank line before it."""
    out = []
    for line in body:
        if line.startswith(STALE):
            if out and out[-1] == "":
                out.pop()
        else:
            out.append(line)
    return out
