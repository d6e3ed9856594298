"""``dcsflow graph``: a graph drawn as Graphviz lays it out (the ``dot`` program, Debian's graphviz
package): a box per node with its id, type, input ports on the left and output ports on the right,
the params that differ from their defaults; an edge per connection, from output port to input
port. What an overlay added or changed is drawn in blue (a dashed box for a node it adds). With a
store, each node is coloured by what a run would do: green when every item is fresh, amber when
some would run, grey when none has run yet."""

from __future__ import annotations

import html
import shutil
import subprocess
from pathlib import Path

from .errors import UserError

FRESH, STALE, NEVER, PLAIN = "#d9f2d9", "#ffe5b4", "#e6e6e6", "#ffffff"
OVERLAY = "#1f5fbf"


def _text(value) -> str:
    return html.escape(str(value), quote=True)


def _changed(decl, top: Path, has_base: bool) -> tuple[bool, set[str]]:
    """(the node is the overlay's own, the parts of it the overlay wrote: 'type', params, 'in:' inputs)."""
    if not has_base:
        return False, set()

    def here(loc) -> bool:
        return loc is not None and loc.file is not None and Path(loc.file).resolve() == top

    if here(decl.loc):
        return True, set()
    parts = {"type"} if here(decl.type_loc) else set()
    parts |= {k for k, loc in decl.param_locs.items() if here(loc)}
    parts |= {f"in:{k}" for k, loc in decl.input_locs.items() if here(loc)}
    return False, parts


def _fill(status) -> str:
    if status is None:
        return PLAIN
    if status.stale == 0:
        return FRESH
    return NEVER if status.fresh == 0 and all("never run" in r for r in status.reasons) else STALE


def _label(node, added: bool, parts: set[str], status) -> str:
    """An HTML-like Graphviz label: a table with the node, its ports and its changed params."""
    decl, cls = node.decl, node.cls
    blue = lambda s, on: f'<font color="{OVERLAY}">{s}</font>' if on else s
    defaults = {p.name: p.default for p in cls.params}
    params = [(k, v) for k, v in node.params.items() if v != defaults.get(k)]
    ins = [p.name for p in cls.inputs if p.name in decl.inputs]
    outs = [p.name for p in cls.outputs]
    rows = [f'<tr><td colspan="2" bgcolor="{_fill(status)}"><b>{blue(_text(decl.id), added)}</b><br/>'
            f'{blue(_text(decl.type), "type" in parts)}</td></tr>']
    for k in range(max(len(ins), len(outs))):
        left = (f'<td port="in_{_text(ins[k])}" align="left">{blue(_text(ins[k]), "in:" + ins[k] in parts)}</td>'
                if k < len(ins) else "<td></td>")
        right = f'<td port="out_{_text(outs[k])}" align="right">{_text(outs[k])}</td>' if k < len(outs) else "<td></td>"
        rows.append(f"<tr>{left}{right}</tr>")
    for name, value in params:
        shown = _text(value if len(str(value)) <= 40 else str(value)[:37] + "...")
        rows.append(f'<tr><td colspan="2" align="left"><font point-size="9">'
                    f'{blue(f"{_text(name)}: {shown}", name in parts)}</font></td></tr>')
    if status is not None and status.stale:
        rows.append(f'<tr><td colspan="2"><font point-size="9">{status.stale} items would run, '
                    f'{status.fresh} fresh</font></td></tr>')
    return f'<<table border="0" cellborder="1" cellspacing="0" cellpadding="3">{"".join(rows)}</table>>'


def dot_source(graph, statuses: dict | None = None) -> str:
    """The graph in Graphviz's dot language."""
    top = Path(graph.source.path).resolve()
    has_base = any(n.decl.loc.file and Path(n.decl.loc.file).resolve() != top for n in graph.nodes.values())
    lines = ["digraph dcsflow {", '  rankdir=LR; node [shape=plain, fontname="Helvetica", fontsize=11];',
             '  edge [color="#555555", arrowsize=0.7];']
    for node_id, node in graph.nodes.items():
        added, parts = _changed(node.decl, top, has_base)
        style = f', color="{OVERLAY}"' if added else ""
        status = statuses.get(node_id) if statuses is not None else None
        lines.append(f'  "{node_id}" [label={_label(node, added, parts, status)}{style}];')
    for node_id, node in graph.nodes.items():
        for port, source in node.decl.inputs.items():
            up, _, out = source.partition(".")
            lines.append(f'  "{up}":"out_{out}":e -> "{node_id}":"in_{port}":w;')
    lines.append("}")
    return "\n".join(lines) + "\n"


def svg(dot_text: str) -> str:
    """The drawing as SVG, laid out by Graphviz's dot; UserError if dot is not installed."""
    program = shutil.which("dot")
    if program is None:
        raise UserError("dcsflow graph needs Graphviz's dot: install the graphviz package (apt install graphviz)")
    done = subprocess.run([program, "-Tsvg"], input=dot_text, capture_output=True, text=True, timeout=120)
    if done.returncode != 0:
        raise RuntimeError(f"dot failed: {done.stderr.strip()[:500]}")
    return done.stdout


def html_page(title: str, drawing: str) -> str:
    """A page holding the SVG and a legend of its colours."""
    legend = "".join(f'<span style="background:{c};border:1px solid #999;padding:0 6px;margin-right:8px">{t}</span>'
                     for c, t in ((FRESH, "fresh"), (STALE, "would run"), (NEVER, "never run")))
    body = drawing[drawing.index("<svg"):]
    return (f"<!doctype html><html><head><meta charset='utf-8'><title>{_text(title)}</title></head>"
            f"<body style='font-family:Helvetica,sans-serif'><h3>{_text(title)}</h3><p>{legend}"
            f"<span style='color:{OVERLAY}'>blue: added or changed by the overlay</span></p>{body}</body></html>")


def draw(graph, statuses: dict | None = None, title: str | None = None) -> str:
    """The graph as SVG, or, with a title, as an HTML page holding the SVG and its legend."""
    drawing = svg(dot_source(graph, statuses))
    return drawing if title is None else html_page(title, drawing)
