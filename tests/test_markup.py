"""The mark-up page: its API's validation and security over HTTP, and the page itself in headless
Chromium (drag a landmark, next frame from the projected landmarks, undo, rerun)."""

from __future__ import annotations

import http.client
import json
import os
import shutil
import threading
import time

import numpy as np
import pytest

from dcsflow.engine import runrecord
from dcsflow.engine.journal import Journal
from dcs_markup import browser
from dcs_markup.server import MarkupServer
from dcs_markup.take import MarkupTake
from dcs_markup.take import SCAN
from dcsflow.engine.store import Store
from dcsflow.face.porttypes import named
from dcsflow.face.surface import Surface
from conftest import TAKE_FRAMES, run, without_nicp, write_graph

EDIT_FRAME = TAKE_FRAMES - 11  # the last frame of the take's last chunk but one (frame_chunk 10): a short rerun


@pytest.fixture(scope="module")
def served(tracked_take, tmp_path_factory):
    """A copy of the shared take (its own out folder, so a rerun touches nothing shared), served."""
    src, graph = tracked_take
    tmp = tmp_path_factory.mktemp("markup")
    shutil.copytree(src / "t.dcs", tmp / "t.dcs")
    shutil.copytree(src / "out", tmp / "out")
    runrecord.write(tmp / "t.dcs" / "_dcsflow", without_nicp(graph), tmp / "out")
    server = MarkupServer(MarkupTake(str(tmp / "t.dcs")), port=0)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield server, tmp / "t.dcs"
    server.shutdown()
    server.server_close()


def call(server, method, path, body=None, headers=None, raw=None):
    host, port = server.server_address[:2]
    conn = http.client.HTTPConnection(host, port, timeout=120)
    h = {"Host": f"127.0.0.1:{port}"}
    data = raw
    if body is not None:
        data = json.dumps(body).encode()
        h["Content-Type"] = "application/json"
    h.update(headers or {})
    conn.request(method, path, body=data, headers=h)
    res = conn.getresponse()
    payload = res.read()
    conn.close()
    try:
        return res.status, json.loads(payload)
    except (json.JSONDecodeError, UnicodeDecodeError):
        return res.status, payload


def scan_surface(store_path, frame) -> Surface:
    store = Store.open(str(store_path), "r")
    scan = store.read_ragged("scan", "scan", range(frame, frame + 1), SCAN.fields)[0]
    return Surface(scan["vertices"], scan["faces"])


def distance_to(surface: Surface, points) -> np.ndarray:
    p = np.asarray(points, float).reshape(-1, 3)
    near, _ = surface.closest(p)
    return np.linalg.norm(near - p, axis=1)


def journal_lines(store_path) -> int:
    path = store_path / "_dcsflow" / "journal.jsonl"
    return len(path.read_text().splitlines()) if path.exists() else 0


def test_serves_on_loopback_only_by_default(served):
    server, _ = served
    assert server.server_address[0] == "127.0.0.1"
    status, take = call(server, "GET", "/api/take")
    assert status == 200 and take["node"] == "edited" and take["scan"] == "scan.scan" and take["frames"] == TAKE_FRAMES
    assert take["generic"] == "conform"


def test_refuses_and_writes_nothing_on_bad_requests(served):
    server, store = served
    port = server.server_address[1]
    status, lm = call(server, "GET", f"/api/frames/{EDIT_FRAME}/landmarks")
    assert status == 200
    row = next(r for r in lm["landmarks"] if r["id"] == "5.1")
    surface = scan_surface(store, EDIT_FRAME)
    on, normal = surface.closest(np.array([row["xyz"]]))
    good = {"frame": EDIT_FRAME, "edits": [{"landmark": "5.1", "xyz": [float(v) for v in on[0]]}]}
    before = journal_lines(store)
    bad = [
        ({"Host": "evil.example:80"}, "/api/edit", good, 403),                 # DNS rebinding
        ({"Host": f"attacker.test:{port}"}, "/api/edit", good, 403),
        ({"Origin": "http://evil.example"}, "/api/edit", good, 403),            # another site's page
        ({"Origin": f"http://127.0.0.1:{port + 1}"}, "/api/edit", good, 403),
        ({}, "/api/edit", {"frame": 4000, "edits": good["edits"]}, 404),        # unknown frame
        ({}, "/api/edit", {"frame": -1, "edits": good["edits"]}, 404),
        ({}, "/api/edit", {"frame": "3", "edits": good["edits"]}, 400),
        ({}, "/api/edit", {"frame": EDIT_FRAME, "edits": [{"landmark": "99.9", "xyz": [0, 0, 0]}]}, 404),
        ({}, "/api/edit", {"frame": EDIT_FRAME, "edits": [{"landmark": "5.1",          # 10 mm off the model
                                                            "xyz": list(on[0] + 10 * normal[0])}]}, 422),
        ({}, "/api/edit", {"frame": EDIT_FRAME, "edits": [{"landmark": "5.1", "xyz": [1, "2", 3]}]}, 400),
        ({}, "/api/edit", {"frame": EDIT_FRAME, "edits": [{"landmark": "5.1", "xyz": [1, 2]}]}, 400),
        ({}, "/api/edit", {"frame": EDIT_FRAME, "edits": [{"landmark": "5.1", "xyz": [1e400, 0, 0]}]}, 400),
        ({}, "/api/edit", {"frame": EDIT_FRAME, "edits": [good["edits"][0], {"landmark": "x", "xyz": [0, 0, 0]}]},
         404),                                                                  # all or nothing
        ({}, "/api/edit", {"frame": EDIT_FRAME, "edits": []}, 400),
        ({}, "/api/edit", {"frame": EDIT_FRAME, "edits": good["edits"], "path": "/etc/passwd"}, 400),
        ({}, "/api/edit", [1, 2, 3], 400),
        ({}, "/api/nothing", {}, 404),
    ]
    for headers, path, body, expected in bad:
        status, answer = call(server, "POST", path, body, headers)
        assert status == expected, (headers, body, answer)
        assert "error" in answer
    deep = b'{"frame": %d, "edits": ' % EDIT_FRAME + b"[" * 30_000 + b"]" * 30_000 + b"}"
    huge = json.dumps({"frame": EDIT_FRAME, "edits": [{"landmark": "5.1", "xyz": [0, 0, 0]}]}).replace(
        "[0, 0, 0]", "[" + "9" * 400 + ", 0, 0]").encode()
    raw = [({"Content-Type": "application/json"}, b"{not json", 400),
           ({"Content-Type": "application/json"}, deep, 400),                   # nested 30,000 deep
           ({"Content-Type": "application/json"}, huge, 400),                   # an integer of 400 digits
           ({"Content-Type": "application/json"}, huge.replace(b"9" * 400, b"9" * 5000), 400),
           ({"Content-Type": "text/plain"}, json.dumps(good).encode(), 415),
           ({"Content-Type": "application/json"}, b" " * 70_000, 413)]
    for headers, data, expected in raw:
        status, _ = call(server, "POST", "/api/edit", headers=headers, raw=data)
        assert status == expected
    for path, expected in [(f"/api/frames/{TAKE_FRAMES}/model", 404), ("/api/frames/1/projected", 400),
                           ("/api/frames/1/projected?from=x", 400), ("/api/frames/1/projected?from=%C2%B2", 400),
                           ("/api/frames/%D9%A3/landmarks", 404), ("/../../etc/passwd", 404),
                           ("/static/index.html", 404), ("/api/frames/1/landmarks/../../take", 404)]:
        assert call(server, "GET", path)[0] == expected, path
    assert call(server, "GET", "/api/take", headers={"Host": "localhost.evil:1"})[0] == 403
    assert call(server, "PUT", "/api/edit", good)[0] == 405
    assert journal_lines(store) == before


def test_on_every_interface_it_answers_to_this_machine_s_names(served, capsys):
    import socket
    _, store = served
    server = MarkupServer(MarkupTake(str(store)), host="0.0.0.0", port=0)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        port = server.server_address[1]
        for name in ("127.0.0.1", "localhost", socket.gethostname()):
            conn = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
            conn.request("GET", "/api/take", headers={"Host": f"{name}:{port}"})
            assert conn.getresponse().status == 200, name
            conn.close()
        conn = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
        conn.request("GET", "/api/take", headers={"Host": f"evil.example:{port}"})
        assert conn.getresponse().status == 403
        conn.close()
        for _ in range(5):  # clients that go away before the answer: no traceback in the terminal
            with socket.create_connection(("127.0.0.1", port)) as s:
                s.sendall(f"GET /api/frames/3/model HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n\r\n".encode())
                s.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, b"\x01\x00\x00\x00\x00\x00\x00\x00")
        time.sleep(3)  # the answers meet closed connections
        conn = http.client.HTTPConnection("127.0.0.1", port, timeout=60)
        conn.request("GET", "/api/take", headers={"Host": f"127.0.0.1:{port}"})
        assert conn.getresponse().status == 200  # still serving
        conn.close()
    finally:
        server.shutdown()
        server.server_close()
    assert "Traceback" not in capsys.readouterr().err


@pytest.mark.skipif(shutil.which("dot") is None and not os.environ.get("CI"), reason="no Graphviz (apt install graphviz)")
def test_the_page_serves_the_graph_drawn(served):
    server, _ = served
    status, body = call(server, "GET", "/graph")
    assert status == 200 and b"<svg" in body and b"<title>track</title>" in body


@pytest.mark.skipif(browser.chromium() is None and not os.environ.get("CI"),
                    reason="no Chromium here (apt install chromium); CI installs it")
def test_drag_project_undo_in_chromium(served):
    server, store = served
    journal_before = len(Journal(store / "_dcsflow").active())
    with browser.page(server.url) as pg:
        pg.evaluate(f"window.markup.goto({EDIT_FRAME}, false)")
        browser.wait_loaded(pg, EDIT_FRAME)
        before = {r["id"]: r["xyz"] for r in pg.evaluate("window.markup.rows")}
        s = pg.evaluate("window.markup.screenOf('5.1')")
        pg.mouse.move(s["x"], s["y"])
        pg.mouse.down()
        pg.mouse.move(s["x"] + 18, s["y"] + 12, steps=6)
        pg.mouse.up()
        pg.wait_for_function("document.getElementById('status').textContent.startsWith('saved')")

        # the journal has the edit, on the model's surface, where the drag left it
        active = Journal(store / "_dcsflow").active()
        assert len(active) == journal_before + 1
        entry = active[-1]
        assert (entry.frame, entry.key) == (EDIT_FRAME, "5.1")
        surface = scan_surface(store, EDIT_FRAME)
        assert distance_to(surface, entry.new)[0] < 0.05  # mm: on the surface
        assert np.linalg.norm(np.subtract(entry.new, before["5.1"])) > 2.0  # it did move, by millimetres

        # next frame: the current landmarks projected onto its model
        pg.keyboard.press("ArrowRight")
        browser.wait_loaded(pg, EDIT_FRAME + 1)
        rows = pg.evaluate("window.markup.rows")
        proposed = [r for r in rows if r["proposed"]]
        assert len(proposed) == len(rows)
        nxt = scan_surface(store, EDIT_FRAME + 1)
        d = distance_to(nxt, [r["xyz"] for r in proposed])
        assert np.mean(d < 0.01) >= 0.95  # on the next model (a landmark over a hole may stay off it)
        carried = next(r for r in proposed if r["id"] == "5.1")
        assert np.linalg.norm(np.subtract(carried["xyz"], entry.new)) < 3.0  # the edit is carried along
        status, api = call(server, "GET", f"/api/frames/{EDIT_FRAME + 1}/projected?from={EDIT_FRAME}")
        assert [r["xyz"] for r in api["landmarks"]] == [r["xyz"] for r in proposed]

        # undo: the edit is gone from the journal's effect, the page says so
        pg.keyboard.press("Control+z")
        pg.wait_for_function("document.getElementById('status').textContent.startsWith('undo')")
        assert len(Journal(store / "_dcsflow").active()) == journal_before
        assert not pg.errors


def test_shows_and_reruns_what_an_edit_invalidates(served):
    server, store = served
    status, pending = call(server, "GET", "/api/rerun")
    assert status == 200 and pending["known"] and pending["nodes"] == {}
    status, lm = call(server, "GET", f"/api/frames/{EDIT_FRAME}/landmarks")
    row = next(r for r in lm["landmarks"] if r["id"] == "8.4")
    near, _ = scan_surface(store, EDIT_FRAME).closest(np.array([row["xyz"]]) + [1.5, 1.0, 0.0])
    xyz = [float(v) for v in near[0]]
    assert call(server, "POST", "/api/edit", {"frame": EDIT_FRAME, "edits": [{"landmark": "8.4", "xyz": xyz}]})[0] == 200
    _, pending = call(server, "GET", "/api/rerun")
    assert {"edited", "conform"} <= set(pending["nodes"]) and "track" not in pending["nodes"]
    # the chunks before the edited frame's (and the static topology) stay; the two chunks from the
    # edited frame on wait on the re-tracking
    before = EDIT_FRAME // 10
    assert pending["nodes"]["conform"]["stale"] == 2 and pending["nodes"]["conform"]["fresh"] == before + 1
    status, progress = call(server, "POST", "/api/rerun", {})
    assert status == 202 and progress["running"]
    server.rerun._proc.wait(timeout=600)
    _, pending = call(server, "GET", "/api/rerun")
    assert pending["progress"]["returncode"] == 0, pending["progress"]["log"]
    assert pending["nodes"] == {}
    after = Store.open(str(store), "r").read_frames("edited", "landmarks", range(EDIT_FRAME, EDIT_FRAME + 1))[0]
    labels = Store.open(str(store), "r").labels("edited", "landmarks")
    assert np.allclose(after[labels.index("8.4")], xyz, atol=1e-4)


def test_cli_refuses_what_it_cannot_serve(tmp_path, capsys):
    from dcsflow.engine import cli
    assert cli.main(["markup", str(tmp_path / "none.dcs")]) == 2
    assert "none.dcs is not a dcsflow store" in capsys.readouterr().err
    assert cli.main(["markup", str(tmp_path), "--port", "70000"]) == 2
    assert "--port 70000" in capsys.readouterr().err


def test_the_page_shows_the_scans_coloured_from_the_colour_cameras(tracked_take, tmp_path):
    """With texture.scan run over the same scans for frames 0-9, the page's model of frame 5 has its
    colours; frame 25, which it has not coloured, the scan's own."""
    src, graph = tracked_take
    shutil.copytree(src / "t.dcs", tmp_path / "t.dcs")
    overlay = write_graph(tmp_path, f"""\
dcsflow: 1
extends: {graph}
nodes:
  - id: coloured
    type: texture.scan
    params: {{camera_colour_space: linear}}
    inputs: {{scan: scan.scan, colour: rig.colour, calibration: rig.calibration}}
""", "coloured.yaml")
    assert run(overlay, tmp_path / "t.dcs", tmp_path / "out", "--until", "coloured", "--frames", "0:10") == 0
    take = MarkupTake(str(tmp_path / "t.dcs"))
    assert take.colour_node == "coloured.colours"
    store = Store.open(str(tmp_path / "t.dcs"), "r")
    coloured = store.read_ragged("coloured", "colours", range(5, 6), named("scan.colours").fields)[0]
    own = store.read_ragged("scan", "scan", range(25, 26), SCAN.fields)[0]
    assert np.array_equal(take.model(5).rgb, coloured["rgb"])
    assert not np.array_equal(coloured["rgb"], store.read_ragged("scan", "scan", range(5, 6), SCAN.fields)[0]["rgb"])
    assert np.array_equal(take.model(25).rgb, own["rgb"])
