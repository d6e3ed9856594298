"""The README's command list says what ``dcsflow --help`` says: every command, and every option
of each (subcommands such as ``landmarks show`` by their own parsers)."""

import argparse
import re

from dcsflow.engine import cli
from conftest import ROOT


def _readme_commands() -> dict[str, set[str]]:
    text = (ROOT / "README.md").read_text()
    block = text.split("## Commands", 1)[1].split("```", 2)[1]
    lines, out = [], {}
    for line in block.splitlines():
        if line.startswith("dcsflow "):
            lines.append(line)
        elif line.startswith(" ") and lines:
            lines[-1] += " " + line.strip()
    for line in lines:
        words = line.split()
        key = " ".join(w for w in words[1:3] if re.fullmatch(r"[a-z]+", w))
        out[key] = set(re.findall(r"(?<![\w-])--?[a-z][a-z-]*", line.split("(", 1)[0]))
    return out


def _parsers() -> dict[str, argparse.ArgumentParser]:
    """Each command's parser, and each sub-action's under 'command action'."""
    top = cli.build_parser()
    sub = next(a for a in top._actions if isinstance(a, argparse._SubParsersAction))
    out = {}
    for name, parser in sub.choices.items():
        nested = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        positional = [a for a in parser._actions if not a.option_strings and a.choices and not nested]
        if nested:
            out.update({f"{name} {k}": p for k, p in nested[0].choices.items()})
        elif positional and isinstance(positional[0].choices, (list, tuple)):
            out.update({f"{name} {c}": parser for c in positional[0].choices})
        else:
            out[name] = parser
    return out


def _options(parser) -> list[set[str]]:
    """Each option's spellings (``{-o, --output}``), help aside."""
    return [set(a.option_strings) for a in parser._actions if a.option_strings and "--help" not in a.option_strings]


def test_readme_lists_every_command_with_its_options():
    readme, parsers = _readme_commands(), _parsers()
    assert sorted(readme) == sorted(parsers), (sorted(readme), sorted(parsers))
    # actions of one parser (landmarks show, edit, undo) share its options: the README's lines together
    by_parser = {}
    for name, parser in parsers.items():
        by_parser.setdefault(id(parser), (parser, []))[1].append(name)
    for parser, names in by_parser.values():
        shown, options = set().union(*(readme[n] for n in names)), _options(parser)
        missing = [sorted(o) for o in options if not o & shown]
        assert not missing, f"README's 'dcsflow {' / '.join(names)}' does not show {missing}"
        unknown = shown - set().union(*options) if options else shown
        assert not unknown, f"README's 'dcsflow {' / '.join(names)}' shows {sorted(unknown)}, which it does not take"
