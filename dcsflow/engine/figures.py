"""``dcsflow bench --figures DOC``: each benchmark's figures written into a document as a table,
with the date, machine and commit of the run that measured them, so that no number in the
document is copied by hand.

A document marks where a benchmark's table goes with two lines::

    <!-- bench: engine.demo -->
    <!-- /bench -->

and everything between them is replaced by the run's table. Prose around it is the author's.
"""

from __future__ import annotations

import os
import re
import subprocess
from pathlib import Path

from .errors import UserError

_START = re.compile(r"^<!-- bench: (\S+) -->$")
_END = "<!-- /bench -->"


class FiguresError(UserError):
    """A document whose marks are missing or do not pair, naming the file and line."""


def marks(doc: Path, lines: list[str] | None = None) -> dict[str, tuple[int, int]]:
    """The benchmarks the document (its ``lines``, read from it if not given) has a table for:
    name -> (start line, end line), 0-based; FiguresError for a mark without its end, an end
    without its mark, or a name marked twice."""
    found, open_at, name = {}, None, None
    for i, line in enumerate(doc.read_text().splitlines() if lines is None else lines):
        start = _START.match(line.strip())
        if start:
            if open_at is not None:
                raise FiguresError(f"{doc}:{i + 1}: a table for '{start.group(1)}' starts inside the one for "
                                   f"'{name}' (line {open_at + 1}): its '{_END}' is missing")
            open_at, name = i, start.group(1)
            if name in found:
                raise FiguresError(f"{doc}:{i + 1}: a second table for '{name}' (the first at line "
                                   f"{found[name][0] + 1})")
        elif line.strip() == _END:
            if open_at is None:
                raise FiguresError(f"{doc}:{i + 1}: '{_END}' without a '<!-- bench: NAME -->' before it")
            found[name], open_at = (open_at, i), None
    if open_at is not None:
        raise FiguresError(f"{doc}:{open_at + 1}: the table for '{name}' has no '{_END}'")
    return found


def tables_for(doc: Path, names: list[str], lines: list[str] | None = None) -> dict[str, tuple[int, int]]:
    """``marks`` of the document, FiguresError naming any of ``names`` it has no table for."""
    found = marks(doc, lines)
    missing = [n for n in names if n not in found]
    if missing:
        raise FiguresError(f"{doc}: no table for {', '.join(missing)} (mark where it goes with the lines "
                           f"'<!-- bench: NAME -->' and '{_END}')")
    return found


def git(folder: Path, *args: str) -> subprocess.CompletedProcess:
    """``git -C folder ARGS``, its output captured, whatever its exit."""
    return subprocess.run(["git", "-C", str(folder), *args], capture_output=True, text=True, check=False)


def commit(folder: Path, written: Path | None = None) -> str:
    """The commit of the checkout holding ``folder``, short, and whether tracked files differ from
    it, ``written`` aside (the document the figures go into: the command's own output, which an
    earlier benchmark's figures may have changed)."""
    head = git(folder, "rev-parse", "--short", "HEAD")
    if head.returncode != 0:
        return "not a git checkout"
    top = Path(git(folder, "rev-parse", "--show-toplevel").stdout.strip())
    listed = git(folder, "status", "--porcelain", "--untracked-files=no").stdout.splitlines()
    aside = written.resolve() if written is not None else None
    changed = [line for line in listed if (top / line[3:]).resolve() != aside]
    return head.stdout.strip() + (" with uncommitted changes" if changed else "")


def _cell(text) -> str:
    return str(text).replace("|", "\\|")


def _verdict(target: str, ok: bool) -> str:
    """'met' or 'missed' for a figure with a target (a comparison: <=, <, >=, >, ==), 'skipped'
    for one not measured, nothing for a figure given for information."""
    if target == "skipped":
        return "**skipped**"
    if target[:1] in ("<", ">", "="):
        return "met" if ok else "**missed**"
    return ""


def table(result: dict, machine: dict, measured: str, doc: Path) -> list[str]:
    """A benchmark's result (``dcsflow bench --json``'s entry) as the lines of its table."""
    command = f"dcsflow bench --only {result['name']} --figures {os.path.relpath(doc)}"
    units = f", {machine['vector_units']}" if machine.get("vector_units") else ""
    lines = [f"`{command}`: {measured}, {machine['cpu']} ({machine['cores']} cores, {machine['memory_gib']} GiB"
             f"{units}), {result['seconds']:.0f} s.", "", "| figure | value | target | |", "| --- | --- | --- | --- |"]
    for f in result["figures"]:
        verdict = _verdict(f["target"], f["ok"])
        lines.append(f"| {_cell(f['name'])} | {_cell(f['value'])} {_cell(f['unit'])} | {_cell(f['target'])} | "
                     f"{verdict} |")
    return lines


def write(doc: Path, results: list[dict], machine: dict, measured: str) -> None:
    """Replace each result's table in ``doc`` (FiguresError naming a benchmark it has no table for),
    atomically: the file is whole before and after."""
    lines = doc.read_text().splitlines()
    found = tables_for(doc, [r["name"] for r in results], lines)
    for r in sorted(results, key=lambda r: found[r["name"]][0], reverse=True):
        start, end = found[r["name"]]
        lines[start + 1:end] = table(r, machine, measured, doc)
    write_lines(doc, lines)


def write_lines(doc: Path, lines: list[str]) -> None:
    """The document's text made ``lines``, atomically: the file is whole before and after."""
    temporary = doc.with_name(doc.name + ".tmp")
    temporary.write_text("\n".join(lines) + "\n")
    os.replace(temporary, doc)
