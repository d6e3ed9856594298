"""Draws docs/img/architecture.svg from the code: the packages and every import between them.

    python docs/architecture.py [-o docs/img/architecture.svg]

Each arrow is an import found in the source (``ast``, imports inside functions included); its
label counts the files that make it. An arrow the contract forbids (tests/test_import_contract.py)
is drawn red. Nothing here is run by dcsflow itself.
"""

from __future__ import annotations

import argparse
import ast
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def imports_of(path: Path, package: str) -> set[str]:
    """The absolute names of every module ``path`` imports (``package`` is the file's own package,
    for resolving relative imports); ``from pkg import name`` gives ``pkg`` and ``pkg.name``."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = package.split(".")
                mod = ".".join(parts[:len(parts) - node.level + 1] + ([node.module] if node.module else []))
            else:
                mod = node.module
            out.add(mod)
            out |= {f"{mod}.{a.name}" for a in node.names}
    return out


def package_of(path: Path) -> str:
    """The package a source file belongs to (for __init__.py, the package itself)."""
    base = ROOT / "plugins" if path.is_relative_to(ROOT / "plugins") else ROOT
    return ".".join(path.relative_to(base).with_suffix("").parts[:-1])


def part_of(module: str) -> str | None:
    """Which part of the project a module is: dcsflow.engine, dcsflow (the public API),
    dcsflow.face, or a plugin package; None for anything else."""
    if module == "dcsflow" or module.startswith("dcsflow.") and module.split(".")[1] not in ("engine", "face"):
        return "dcsflow"
    if module.startswith(("dcsflow.engine", "dcsflow.face")):
        return ".".join(module.split(".")[:2])
    if module.split(".")[0].startswith("dcs_"):
        return module.split(".")[0]
    return None


def sources() -> list[Path]:
    return sorted([*(ROOT / "dcsflow").rglob("*.py"), *(ROOT / "plugins").rglob("*.py")])


def edges() -> Counter:
    """(from part, to part) -> number of files with such an import."""
    out: Counter = Counter()
    for path in sources():
        here = part_of(package_of(path) if path.name != "__init__.py" else package_of(path))
        if path == ROOT / "dcsflow" / "__init__.py" or path == ROOT / "dcsflow" / "__main__.py":
            here = "dcsflow"
        targets = {part_of(m) for m in imports_of(path, package_of(path))} - {None, here}
        for t in targets:
            out[(here, t)] += 1
    return out


def allowed(a: str, b: str) -> bool:
    """The contract: the engine imports only itself; the API re-exports the engine; the face
    library and plugins import the API (and the face library); no plugin's code is imported by
    the engine, the API or the face library."""
    if a == "dcsflow.engine":
        return False
    if a == "dcsflow":
        return b == "dcsflow.engine"
    if a == "dcsflow.face":
        return b == "dcsflow"
    return b in ("dcsflow", "dcsflow.face") or b.startswith("dcs_")


def svg(counts: Counter) -> str:
    plugins = sorted({p for e in counts for p in e if p.startswith("dcs_")})
    rows = [plugins, ["dcsflow.face"], ["dcsflow"], ["dcsflow.engine"]]
    labels = {"dcsflow": "dcsflow (public API)", "dcsflow.face": "dcsflow.face (face and geometry library)",
              "dcsflow.engine": "dcsflow.engine (the engine)"}
    w, box_h, gap_y = 1240, 34, 110
    pos = {}
    for r, row in enumerate(rows):
        bw = min(150, (w - 40) // len(row) - 10) if len(row) > 1 else 380
        total = len(row) * bw + (len(row) - 1) * 10
        for i, name in enumerate(row):
            pos[name] = (20 + (w - 40 - total) / 2 + i * (bw + 10), 30 + r * gap_y, bw)
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{30 + len(rows) * gap_y}" '
           'font-family="sans-serif" font-size="12">',
           '<defs><marker id="a" viewBox="0 0 10 10" refX="9" refY="5" markerWidth="7" markerHeight="7" '
           'orient="auto-start-reverse"><path d="M0 0L10 5L0 10z" fill="#555"/></marker>'
           '<marker id="r" viewBox="0 0 10 10" refX="9" refY="5" markerWidth="7" markerHeight="7" '
           'orient="auto-start-reverse"><path d="M0 0L10 5L0 10z" fill="#c00"/></marker></defs>',
           '<rect width="100%" height="100%" fill="white"/>']
    for (a, b), n in sorted(counts.items()):
        if a.startswith("dcs_") and b.startswith("dcs_"):
            continue  # plugin to plugin: named in the text, not drawn
        (xa, ya, wa), (xb, yb, wb) = pos[a], pos[b]
        ok = allowed(a, b)
        x1, y1, x2, y2 = xa + wa / 2, ya + box_h, xb + wb / 2, yb
        if yb < ya:
            y1, y2 = ya, yb + box_h
        colour, mark = ("#555", "a") if ok else ("#c00", "r")
        out.append(f'<line x1="{x1:.0f}" y1="{y1}" x2="{x2:.0f}" y2="{y2}" stroke="{colour}" stroke-opacity="0.6" '
                   f'marker-end="url(#{mark})"/>')
    for name, (x, y, bw) in pos.items():
        fill = {"dcsflow.engine": "#dbe8f6", "dcsflow": "#e8f4e0", "dcsflow.face": "#fbeed5"}.get(name, "#eeeeee")
        out.append(f'<rect x="{x:.0f}" y="{y}" width="{bw}" height="{box_h}" rx="5" fill="{fill}" stroke="#333"/>')
        out.append(f'<text x="{x + bw / 2:.0f}" y="{y + 21}" text-anchor="middle">{labels.get(name, name)}</text>')
    bad = [f"{a} -> {b}" for (a, b) in counts if not allowed(a, b)]
    note = "every import allowed by the contract" if not bad else "forbidden: " + ", ".join(bad)
    out.append(f'<text x="20" y="{20 + len(rows) * gap_y}" fill="{"#333" if not bad else "#c00"}">{note}</text>')
    out.append("</svg>")
    return "\n".join(out) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--output", default=str(ROOT / "docs" / "img" / "architecture.svg"))
    args = ap.parse_args()
    counts = edges()
    Path(args.output).write_text(svg(counts))
    for (a, b), n in sorted(counts.items()):
        print(f"{a:>16} -> {b:<16} {n:3d} files{'' if allowed(a, b) else '  FORBIDDEN'}")
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
