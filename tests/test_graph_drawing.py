"""``dcsflow graph``: the demo and an overlay of it drawn as SVG that headless Chromium opens, every
node and connection in it; the overlay's changes in blue; with a store, nodes coloured by what a run
would do; the HTML page, also served by the mark-up server."""

import os
import re
import shutil

import pytest

from dcs_markup import browser
from dcs_markup.rerun import Rerun
from dcs_markup.take import MarkupError
from dcsflow.engine import cli, drawing
from dcsflow.engine.folder import folder_at
from conftest import ROOT, run, write_graph

needs_dot = pytest.mark.skipif(shutil.which("dot") is None and not os.environ.get("CI"),
                               reason="no Graphviz here (apt install graphviz); CI installs it")
needs_chromium = pytest.mark.skipif(browser.chromium() is None and not os.environ.get("CI"),
                                    reason="no Chromium here (apt install chromium); CI installs it")

CHAIN = """\
dcsflow: 1
nodes:
  - {id: src, type: debug.ramp, params: {frames: 20, width: 2}}
  - {id: scaled, type: debug.scale, inputs: {x: src.y}}
  - {id: csv, type: debug.summary, inputs: {x: scaled.y}}
"""


def _open_in_chromium(path):
    """What Chromium draws of the file: the SVG's node groups' titles and its edge count."""
    from playwright.sync_api import sync_playwright
    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=browser.chromium(), args=browser.FLAGS)
        page = b.new_page()
        page.goto(path.resolve().as_uri())
        titles = page.eval_on_selector_all("g.node > title", "els => els.map(e => e.textContent)")
        edges = page.eval_on_selector_all("g.edge", "els => els.length")
        box = page.eval_on_selector("svg", "s => { const r = s.getBoundingClientRect(); return [r.width, r.height] }")
        b.close()
    return titles, edges, box


def _node_block(svg: str, node: str) -> str:
    """The SVG group of one node."""
    start = svg.index(f"<title>{node}</title>")
    return svg[start:svg.index("</g>", start)]


@needs_dot
@needs_chromium
@pytest.mark.parametrize("graph", ["graphs/demo.yaml", "tests/data/graphs/demo_short.yaml"])
def test_the_demo_and_an_overlay_draw_in_chromium(tmp_path, graph):
    out = tmp_path / "g.svg"
    assert cli.main(["graph", str(ROOT / graph), "-o", str(out)]) == 0
    g = cli._load_graph(str(ROOT / graph))
    titles, edges, box = _open_in_chromium(out)
    assert sorted(titles) == sorted(g.nodes)
    assert edges == sum(len(n.decl.inputs) for n in g.nodes.values())
    assert box[0] > 500 and box[1] > 200
    svg = out.read_text()
    blue = re.findall(rf'fill="{drawing.OVERLAY}"[^>]*>([^<]*)<', svg)
    if graph.endswith("demo_short.yaml"):
        assert blue == ["frames: 6", "size: 256"]  # the overlay's two changes
    else:
        # demo.yaml is capture.yaml with a synthetic source: the node it adds, the rig's type and
        # inputs, and the colour space of the rig's cameras for the texture and the scans' colours
        assert sorted(blue) == sorted(["performance", "synthetic.rig", "mesh", "topology", "albedo"]
                                      + ["camera_colour_space: linear"] * 2)


@needs_dot
def test_an_overlay_that_adds_and_swaps_is_marked(tmp_path):
    base = write_graph(tmp_path, CHAIN, "base.yaml")
    write_graph(tmp_path, """\
dcsflow: 1
extends: base.yaml
override:
  scaled: {params: {factor: 3.0}}
nodes:
  - {id: extra, type: debug.scale, inputs: {x: scaled.y}}
""", "over.yaml")
    assert base.exists()
    out = tmp_path / "o.svg"
    assert cli.main(["graph", str(tmp_path / "over.yaml"), "-o", str(out)]) == 0
    svg = out.read_text()
    assert re.search(rf'fill="{drawing.OVERLAY}"[^>]*>extra<', _node_block(svg, "extra"))
    assert re.search(rf'fill="{drawing.OVERLAY}"[^>]*>factor: 3.0<', _node_block(svg, "scaled"))
    assert not re.search(rf'fill="{drawing.OVERLAY}"', _node_block(svg, "src"))


@needs_dot
def test_with_a_store_nodes_are_coloured_by_freshness(tmp_path):
    g = write_graph(tmp_path, CHAIN)
    store = tmp_path / "t.dcs"

    def fill(node):
        out = tmp_path / "s.svg"
        assert cli.main(["graph", str(g), "--store", str(store), "-o", str(out)]) == 0
        return re.search(r'polygon fill="(#[0-9a-f]{6})"', _node_block(out.read_text(), node)).group(1)

    assert fill("scaled") == drawing.NEVER
    assert run(g, store, tmp_path / "out") == 0
    assert fill("scaled") == drawing.FRESH
    g.write_text(CHAIN.replace("{id: scaled, type: debug.scale,", "{id: scaled, type: debug.scale, params: {factor: 5},"))
    assert fill("scaled") == drawing.STALE and fill("src") == drawing.FRESH


@needs_dot
def test_html_page_and_bad_output(tmp_path, capsys):
    g = write_graph(tmp_path, CHAIN)
    assert cli.main(["graph", str(g), "-o", str(tmp_path / "g.html")]) == 0
    page = (tmp_path / "g.html").read_text()
    assert page.startswith("<!doctype html>") and "<svg" in page and "fresh" in page
    assert cli.main(["graph", str(g), "-o", str(tmp_path / "g.png")]) == 2
    assert "g.png" in capsys.readouterr().err


@needs_dot
def test_the_markup_servers_drawing_is_of_the_graph_that_last_ran(tmp_path):
    """What the mark-up server answers at /graph (tests/test_markup.py asks it over HTTP)."""
    g = write_graph(tmp_path, CHAIN)
    store = tmp_path / "t.dcs"
    rerun = Rerun(str(store), folder_at(str(store)).child("_dcsflow"))
    with pytest.raises(MarkupError):  # nothing has run: nothing to draw
        rerun.drawing()
    assert run(g, store, tmp_path / "out") == 0
    page = rerun.drawing()
    assert "<svg" in page and "<title>scaled</title>" in page and drawing.FRESH in page
