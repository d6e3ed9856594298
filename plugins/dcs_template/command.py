"""``dcsflow new NAME [--dir DIR] [--demo GRAPH]``: writes NAME_nodes/ (see files.py) into DIR."""

from __future__ import annotations

import keyword
import os
import re
from pathlib import Path

from dcsflow import Command, UserError

#: the demo graph of a dcsflow checkout (an editable install); elsewhere --demo names it
CHECKOUT_DEMO = Path(__file__).resolve().parents[2] / "graphs" / "demo.yaml"


def _arguments(parser) -> None:
    parser.add_argument("name", help="the plugin's name: its node types are NAME.<type>, its package NAME_nodes")
    parser.add_argument("--dir", default=".", help="where to write NAME_nodes/ (default: here)")
    parser.add_argument("--demo", help="the graph the overlay extends (default: this checkout's graphs/demo.yaml)")


def _checked_name(name: str) -> str:
    if not re.fullmatch(r"[a-z][a-z0-9_]*", name) or keyword.iskeyword(name):
        raise UserError(f"plugin name {name!r}: use lower-case letters, digits and _, starting with a letter "
                        f"(it names a Python package and the node types' prefix)")
    return name


def _run(args) -> int:
    from .files import files
    name = _checked_name(args.name)
    target = Path(args.dir) / f"{name}_nodes"
    if target.exists():
        raise UserError(f"{target} exists: dcsflow new writes only into a new folder")
    demo = Path(args.demo) if args.demo else CHECKOUT_DEMO
    if not demo.is_file():
        raise UserError(f"{demo}: no such graph for the overlay to extend: give --demo GRAPH")
    for rel, text in files(name, os.path.relpath(demo.resolve(), target.resolve())).items():
        path = target / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    print(f"wrote {target}/: install it with  pip install -e {target}\n"
          f"then  dcsflow run {target / 'take.yaml'}  or  dcsflow run {target / 'demo_overlay.yaml'}")
    return 0


NEW = Command("new", "write a production's own plugin package and graphs to start from", _arguments, _run)
