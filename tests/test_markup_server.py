"""The mark-up page's server under the requests a page or a client makes at the wrong moment or
in the wrong shape: the first edit on a fresh server (Open3D still importing), ambiguous framing,
connections that send nothing, and another writer holding the journal."""

from __future__ import annotations

import fcntl
import http.client
import json
import re
import socket
import subprocess
import sys
import threading
import time
import uuid

import numpy as np
import pytest

from dcs_markup.server import IDLE_TIMEOUT, MarkupServer
from dcs_markup.take import SCAN, MarkupTake
from dcsflow.engine import cli
from dcsflow.engine.journal import Journal
from dcsflow.engine.lazy import lazy_import
from dcsflow.engine.store import Store
from conftest import write_graph

FRAMES = 3

SCANS = f"""\
dcsflow: 1
frame_chunk: {FRAMES}
nodes:
  - {{id: performance, type: synthetic.performance, params: {{frames: {FRAMES}}}}}
  - {{id: seq, type: mesh.from_sequence, inputs: {{mesh: performance.mesh, topology: performance.topology}},
     truth: [mesh]}}
"""

LANDMARKS = """\
  - {id: given, type: landmarks.read, params: {path: given.npy}, inputs: {scan: seq.scan}}
  - {id: edited, type: landmarks.edits, inputs: {landmarks: given.landmarks, confidence: given.confidence}}
"""


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    """A 3-frame take: the synthetic face's mesh as its scans, its true landmarks given in a file,
    and a landmarks.edits node (about 5 s to build)."""
    tmp = tmp_path_factory.mktemp("markup_server")
    assert cli.main(["run", str(write_graph(tmp, SCANS, "scans.yaml")), "--store", str(tmp / "t.dcs"),
                     "--out", str(tmp / "out")]) == 0
    np.save(tmp / "given.npy", Store.open(str(tmp / "t.dcs"), "r").read_frames("performance", "landmarks",
                                                                               range(FRAMES)))
    assert cli.main(["run", str(write_graph(tmp, SCANS + LANDMARKS)), "--store", str(tmp / "t.dcs"),
                     "--out", str(tmp / "out")]) == 0
    return tmp / "t.dcs"


@pytest.fixture(scope="module")
def server(store):
    server = MarkupServer(MarkupTake(str(store)), port=0)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    yield server
    server.shutdown()
    server.server_close()


def on_model(store, frame: int = 0, vertex: int = 0) -> list[float]:
    """A point of the frame's model: one of its vertices."""
    scan = Store.open(str(store), "r").read_ragged("seq", "scan", range(frame, frame + 1), SCAN.fields)[0]
    return [float(v) for v in scan["vertices"][vertex]]


def an_edit(store, landmark: str = "2.1", vertex: int = 0) -> dict:
    return {"frame": 0, "edits": [{"landmark": landmark, "xyz": on_model(store, 0, vertex)}]}


def call(port: int, method: str, path: str, body=None) -> tuple[int, bytes]:
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=60)
    headers = {"Host": f"127.0.0.1:{port}"}
    data = None
    if body is not None:
        data = json.dumps(body).encode()
        headers["Content-Type"] = "application/json"
    conn.request(method, path, body=data, headers=headers)
    res = conn.getresponse()
    payload = res.read()
    conn.close()
    return res.status, payload


def raw_exchange(port: int, request: bytes, timeout: float = 5.0) -> bytes:
    """Send bytes as they are and read until the server closes the connection."""
    with socket.create_connection(("127.0.0.1", port), timeout=timeout) as s:
        s.sendall(request)
        out = b""
        while chunk := s.recv(65536):
            out += chunk
    return out


def journal_text(store) -> str:
    path = store / "_dcsflow" / "journal.jsonl"
    return path.read_text() if path.exists() else ""


# ------------------------------------------------------------------ a module imported lazily

def test_a_lazy_module_is_whole_to_every_thread(tmp_path, monkeypatch):
    """Threads that reach a lazily imported module while its first look-up imports it wait for
    the whole module: none finds a name missing that the module defines later."""
    name = f"slow_{uuid.uuid4().hex}"
    (tmp_path / f"{name}.py").write_text("import time\nfirst = 1\ntime.sleep(0.5)\nlast = 2\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    module = lazy_import(name)
    assert lazy_import(name) is module and sys.modules[name] is module
    found, errors = [], []

    def look_up(attr):
        try:
            found.append(getattr(module, attr))
        except AttributeError as e:
            errors.append(e)

    importer = threading.Thread(target=look_up, args=("first",))
    importer.start()
    time.sleep(0.1)  # the import is under way: 'first' is made, 'last' not yet
    others = [threading.Thread(target=look_up, args=("last",)) for _ in range(8)]
    for t in others:
        t.start()
    for t in [importer, *others]:
        t.join(10)
    monkeypatch.delitem(sys.modules, name)
    assert errors == [] and sorted(found) == [1] + [2] * 8
    with pytest.raises(AttributeError, match="no attribute 'missing'"):
        module.missing  # noqa: B018 - a name the module lacks fails as for any module


# ------------------------------------------------------------------ the first edit on a fresh server

def fresh_server(store) -> tuple[subprocess.Popen, int]:
    """`dcsflow markup STORE --port 0` in a process of its own (nothing imported yet), and its port."""
    proc = subprocess.Popen([sys.executable, "-m", "dcsflow", "markup", str(store), "--port", "0"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = proc.stdout.readline()
    found = re.search(r"http://127\.0\.0\.1:([0-9]+)/", line)
    if found is None:
        proc.kill()
        pytest.fail(f"the server printed {line!r}, not its address: {proc.communicate()[1]}")
    return proc, int(found.group(1))


@pytest.mark.parametrize("servers", [2, pytest.param(10, marks=pytest.mark.slow)])
def test_the_first_edit_on_a_fresh_server_succeeds(store, servers):
    """As a user does on opening the page: the first model arrives, and an edit follows at once,
    while the server reads the next frame ahead (its first surface imports Open3D)."""
    edit = an_edit(store)
    for _ in range(servers):
        proc, port = fresh_server(store)
        try:
            assert call(port, "GET", "/api/frames/0/model")[0] == 200
            first = call(port, "POST", "/api/edit", edit)
            second = call(port, "POST", "/api/edit", edit)
        finally:
            proc.terminate()
            err = proc.communicate(timeout=30)[1]
        assert first[0] == 200 and second[0] == 200, (first, second, err)
        assert "Traceback" not in err, err
        seqs = [json.loads(answer)["done"][0]["seq"] for _, answer in (first, second)]
        journal = Journal(store / "_dcsflow")
        assert [journal.entry(s).new for s in seqs] == [edit["edits"][0]["xyz"]] * 2


# ------------------------------------------------------------------ framing

def test_ambiguous_framing_is_refused_and_writes_nothing(store, server, capsys):
    port = server.server_address[1]
    body = json.dumps(an_edit(store, "2.10")).encode()
    head = f"POST /api/edit HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nContent-Type: application/json\r\n"
    chunked = b"%x\r\n%s\r\n0\r\n\r\n" % (len(body), body)
    cases = [
        (f"Content-Length: {len(body)}\r\nTransfer-Encoding: chunked\r\n", chunked, b"Transfer-Encoding"),
        ("Transfer-Encoding: chunked\r\n", chunked, b"Transfer-Encoding"),
        (f"Content-Length: {len(body)}\r\nContent-Length: {len(body)}\r\n", body, b"2 Content-Length headers"),
        (f"Content-Length: {len(body)}\r\nContent-Length: 5\r\n", body, b"2 Content-Length headers"),
        (f"Content-Length: +{len(body)}\r\n", body, b"expected a number of bytes"),
        ("Content-Length: -1\r\n", body, b"expected a number of bytes"),
        (f"Content-Length: {len(body)}x\r\n", body, b"expected a number of bytes"),
    ]
    before = journal_text(store)
    for headers, data, said in cases:
        started = time.monotonic()
        answer = raw_exchange(port, (head + headers + "\r\n").encode() + data)
        assert answer.startswith(b"HTTP/1.1 400 "), (headers, answer)
        assert said in answer and b"Connection: close" in answer, (headers, answer)
        assert time.monotonic() - started < 2.0, headers
    assert journal_text(store) == before
    assert "Traceback" not in capsys.readouterr().err


def test_a_body_sent_with_a_get_is_never_read_as_a_request(store, server):
    """A GET's body is not read, so its connection closes after the answer: an edit hidden in it
    is not served."""
    port = server.server_address[1]
    body = json.dumps(an_edit(store, "2.11")).encode()
    hidden = (f"POST /api/edit HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nContent-Type: application/json\r\n"
              f"Content-Length: {len(body)}\r\n\r\n").encode() + body
    before = journal_text(store)
    answer = raw_exchange(port, f"GET /api/take HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n"
                                f"Content-Length: {len(hidden)}\r\n\r\n".encode() + hidden)
    assert answer.startswith(b"HTTP/1.1 200 ") and answer.count(b"HTTP/1.1 ") == 1, answer
    assert journal_text(store) == before


# ------------------------------------------------------------------ idle connections

def test_connections_that_send_nothing_are_closed(store, server, capsys):
    port = server.server_address[1]
    server.idle_timeout = 0.5
    try:
        threads_before = threading.active_count()
        silent = [socket.create_connection(("127.0.0.1", port)) for _ in range(20)]
        half_headers = socket.create_connection(("127.0.0.1", port))
        half_headers.sendall(f"GET /api/take HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n".encode())
        half_body = socket.create_connection(("127.0.0.1", port))
        half_body.sendall(f"POST /api/edit HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nContent-Type: application/json\r\n"
                          "Content-Length: 100\r\n\r\n{\"frame\": 0, ".encode())
        before = journal_text(store)
        started = time.monotonic()
        for s in [*silent, half_headers, half_body]:
            s.settimeout(5)
            assert s.recv(1024) == b""  # closed by the server
            s.close()
        assert time.monotonic() - started < 2.0
        deadline = time.monotonic() + 2.0
        while threading.active_count() > threads_before and time.monotonic() < deadline:
            time.sleep(0.05)
        assert threading.active_count() <= threads_before  # no thread still held by them
        assert journal_text(store) == before
        assert call(port, "GET", "/api/take")[0] == 200  # and it still serves
    finally:
        server.idle_timeout = IDLE_TIMEOUT
    assert "Traceback" not in capsys.readouterr().err


# ------------------------------------------------------------------ another writer

def test_an_edit_while_another_writer_holds_the_journal_is_refused_at_once(store, server):
    port = server.server_address[1]
    edit = an_edit(store, "2.12")
    (store / "_dcsflow").mkdir(exist_ok=True)
    before = journal_text(store)
    with open(store / "_dcsflow" / "journal.lock", "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        for path, body in [("/api/edit", edit), ("/api/undo", {})]:
            started = time.monotonic()
            status, answer = call(port, "POST", path, body)
            assert status == 503 and "another writer held the journal's lock" in json.loads(answer)["error"], answer
            assert "try again" in json.loads(answer)["error"]
            assert time.monotonic() - started < 2.0
        assert journal_text(store) == before
    status, answer = call(port, "POST", "/api/edit", edit)  # the lock let go: saved
    assert status == 200 and json.loads(answer)["done"][0]["landmark"] == "2.12"


def test_edits_while_a_script_writes_the_journal_are_answered_quickly(store, server):
    """A script appending edits as fast as it can: every page edit is answered within 2 s, and
    each one answered saved is in the journal."""
    port = server.server_address[1]
    stop = threading.Event()

    def script():
        journal = Journal(store / "_dcsflow")
        while not stop.is_set():
            journal.set("landmarks", 1, "2.13", on_model(store, 1))

    writer = threading.Thread(target=script)
    writer.start()
    try:
        answers = []
        for vertex in range(8):
            edit = an_edit(store, "2.14", vertex)
            started = time.monotonic()
            status, answer = call(port, "POST", "/api/edit", edit)
            answers.append((status, answer, edit))
            assert time.monotonic() - started < 2.0, status
    finally:
        stop.set()
        writer.join(30)
    journal = Journal(store / "_dcsflow")
    saved = [(json.loads(a)["done"][0]["seq"], e) for s, a, e in answers if s == 200]
    assert saved and all(s in (200, 503) for s, _, _ in answers)
    assert all(journal.entry(seq).new == e["edits"][0]["xyz"] for seq, e in saved)


def test_an_edit_batch_is_written_whole(store, server):
    port = server.server_address[1]
    edits = [an_edit(store, lid, v)["edits"][0] for lid, v in (("2.2", 3), ("2.3", 4), ("2.4", 5))]
    status, answer = call(port, "POST", "/api/edit", {"frame": 0, "edits": edits})
    assert status == 200
    done = json.loads(answer)["done"]
    assert [d["landmark"] for d in done] == ["2.2", "2.3", "2.4"]
    seqs = [d["seq"] for d in done]
    assert seqs == list(range(seqs[0], seqs[0] + 3))  # one hold of the lock: no other writer between them
