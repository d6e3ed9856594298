"""The mark-up page's HTTP server: the page's own files and a small JSON API over one take.

Security: it binds 127.0.0.1 unless told otherwise; it answers only requests whose Host is its
own address (no DNS rebinding) and whose Origin, when sent, is its own page (no other site's page
can post edits); every POST must be JSON of at most 64 kB and is validated in full before
anything is written. The client names frames and landmark ids, never a file: the page's files
are a fixed table.

Framing: a request's body is delimited by one Content-Length of digits only. A request with a
Transfer-Encoding (chunked; with a Content-Length too, two readers could take its body for
different lengths) or with several or malformed Content-Lengths is refused (400) and its
connection closed. A connection that sends nothing for ``idle_timeout`` seconds is closed, so
clients that stall cannot hold the server's threads.

API (all JSON unless said)::

    GET  /api/take                      store, landmark node, frame count, landmark ids and names
    GET  /api/frames/F/model[?ahead]    the scan of frame F (binary, FrameModel.encoded)
    GET  /api/frames/F/generic          the conformed generic mesh of frame F (binary)
    GET  /api/frames/F/landmarks        landmarks with confidence and edited flags, and the warnings the
                                        store's nodes recorded about frame F
    GET  /api/frames/F/projected?from=G landmarks of frame G carried onto frame F's model
    GET  /api/low                       frames with low-confidence landmarks, worst first
    GET  /api/rerun                     what the edits will rerun, and the rerun's progress
    GET  /graph                         the graph that last ran, drawn (HTML), coloured by freshness
    POST /api/edit      {frame, edits: [{landmark, xyz}]}
    POST /api/undo      {}              POST /api/redo {}
    POST /api/rerun     {}              start `dcsflow run` of the graph that last ran
"""

from __future__ import annotations

import json
import re
import socket
import sys
import threading
import traceback
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from urllib.parse import parse_qs, urlsplit

from .rerun import Rerun
from .take import MarkupError, MarkupTake, frame_number

MAX_BODY = 64 * 1024

#: a connection that sends (or takes) nothing for this long is closed (s)
IDLE_TIMEOUT = 30.0

#: a Content-Length the server reads: digits only (int() would also take "+5", " 5", "5_0")
_CONTENT_LENGTH = re.compile(r"[0-9]{1,9}")

#: the page's files: URL path -> (file in dcsflow/markup/static, content type)
STATIC = {
    "/": ("index.html", "text/html; charset=utf-8"),
    "/markup.js": ("markup.js", "text/javascript; charset=utf-8"),
    "/viewer.js": ("viewer.js", "text/javascript; charset=utf-8"),
    "/markup.css": ("markup.css", "text/css; charset=utf-8"),
}

_FRAME_ROUTE = re.compile(r"^/api/frames/([0-9]{1,9})/(model|generic|landmarks|projected)$")

HEADERS = {
    "Cache-Control": "no-store",
    "X-Content-Type-Options": "nosniff",
    "X-Frame-Options": "DENY",
    "Referrer-Policy": "no-referrer",
    "Content-Security-Policy": "default-src 'self'; img-src 'self' data:; frame-ancestors 'none'",
}


class MarkupServer(ThreadingHTTPServer):
    """``idle_timeout``: seconds a connection may send nothing (waiting for a request, or within
    one) or take nothing of an answer before it is closed; each connection reads it as it opens."""

    daemon_threads = True

    def __init__(self, take: MarkupTake, host: str = "127.0.0.1", port: int = 8765):
        self.take = take
        self.idle_timeout = IDLE_TIMEOUT
        self.rerun = Rerun(take.store.location, take.store.engine_dir)
        self._prefetching: set[int] = set()
        self._prefetch_lock = threading.Lock()
        super().__init__((host, port), Handler)
        bound_host, bound_port = self.server_address[:2]
        self.hosts = {f"{n}:{bound_port}" for n in host_names(bound_host)}
        self.origins = {f"http://{h}" for h in self.hosts}

    def handle_error(self, request, client_address):
        """A client that went away or stalled mid-answer is no fault to report; anything else is."""
        if isinstance(sys.exc_info()[1], (ConnectionError, TimeoutError)):
            return
        super().handle_error(request, client_address)

    def server_close(self):
        super().server_close()
        self.rerun.close()

    @property
    def url(self) -> str:
        host, port = self.server_address[:2]
        return f"http://{host}:{port}/"

    def prefetch(self, frame: int) -> None:
        """Read a frame's model, encode it and build its surface in the background, so stepping to
        it (and projecting onto it) is quick."""
        if not 0 <= frame < self.take.n_frames:
            return
        with self._prefetch_lock:
            if frame in self._prefetching:
                return
            self._prefetching.add(frame)

        def work():
            try:
                model = self.take.model(frame)
                model.encoded()
                model.surface  # noqa: B018 - built now, for the next frame's projection
            except MarkupError:
                pass
            finally:
                with self._prefetch_lock:
                    self._prefetching.discard(frame)

        threading.Thread(target=work, daemon=True).start()


LOOPBACK = ("127.0.0.1", "localhost")
ANY_ADDRESS = ("0.0.0.0", "::", "")


def host_names(bound: str) -> set[str]:
    """The names a request's Host may give for a server bound to ``bound``: loopback's names for
    loopback; for every interface (0.0.0.0) also this machine's name, its full name and its
    addresses; otherwise the bound address itself."""
    if bound in LOOPBACK:
        return set(LOOPBACK)
    if bound not in ANY_ADDRESS:
        return {bound}
    names = {socket.gethostname(), socket.getfqdn()}
    return set(LOOPBACK) | names | {address for name in names for address in _addresses(name)}


def _addresses(name: str) -> set[str]:
    """The IPv4 addresses a name resolves to; none for a name the resolver does not know (the name
    itself still works)."""
    try:
        return {info[4][0] for info in socket.getaddrinfo(name, None, socket.AF_INET)}
    except OSError:
        return set()


class Handler(BaseHTTPRequestHandler):
    server: MarkupServer
    protocol_version = "HTTP/1.1"

    def log_message(self, format, *args):  # the terminal shows the address and errors, not every request
        pass

    def setup(self):
        self.timeout = self.server.idle_timeout  # the socket's timeout: a stalled client's read ends
        super().setup()

    # -------------------------------------------------------------- answers

    def _send(self, status: int, body: bytes, content_type: str) -> None:
        self.send_response(status)
        self.send_header("Content-Type", content_type)
        self.send_header("Content-Length", str(len(body)))
        if self.close_connection:
            self.send_header("Connection", "close")
        for k, v in HEADERS.items():
            self.send_header(k, v)
        self.end_headers()
        if self.command != "HEAD":
            self.wfile.write(body)

    def _json(self, status: int, value) -> None:
        self._send(status, json.dumps(value).encode(), "application/json")

    def _error(self, status: int, message: str) -> None:
        self.close_connection = True  # a refused request's body may be unread
        self._json(status, {"error": message})

    def _failed(self, e: Exception) -> None:
        self.log_error("%s %s: %s", self.command, self.path, traceback.format_exc())
        self._error(500, f"{type(e).__name__}: {e} (the server's terminal has the details)")

    def _allowed(self) -> bool:
        """Whether the request is framed plainly and comes to this server from its own page;
        answered with the refusal if not."""
        try:
            self._check_framing()
        except MarkupError as e:
            self._error(e.status, str(e))
            return False
        host = self.headers.get("Host", "")
        if host not in self.server.hosts:
            self._error(403, f"Host {host!r} is not this server's address")
            return False
        origin = self.headers.get("Origin")
        if origin is not None and origin not in self.server.origins:
            self._error(403, f"Origin {origin!r} is not this page")
            return False
        return True

    def _check_framing(self) -> None:
        """One plain Content-Length delimits a body, or there is none; a GET's body is not read,
        so its connection closes after the answer."""
        if "Transfer-Encoding" in self.headers:
            raise MarkupError(400, "Transfer-Encoding is not accepted (a body could be read two ways): send the "
                                   "body with a Content-Length")
        lengths = self.headers.get_all("Content-Length", [])
        if len(lengths) > 1:
            raise MarkupError(400, f"{len(lengths)} Content-Length headers: a request has at most one")
        if lengths and not _CONTENT_LENGTH.fullmatch(lengths[0].strip()):
            raise MarkupError(400, f"Content-Length {lengths[0]!r}: expected a number of bytes")
        if lengths and self.command != "POST" and int(lengths[0]) > 0:
            self.close_connection = True

    # -------------------------------------------------------------- methods

    def do_GET(self):
        if not self._allowed():
            return
        url = urlsplit(self.path)
        try:
            if url.path in STATIC:
                name, ctype = STATIC[url.path]
                self._send(200, resources.files(__package__).joinpath("static", name).read_bytes(), ctype)
            elif url.path == "/api/take":
                self._json(200, self.server.take.summary())
            elif url.path == "/api/low":
                self._json(200, self.server.take.low_confidence_frames())
            elif url.path == "/api/rerun":
                self._json(200, self.server.rerun.pending() | {"progress": self.server.rerun.state()})
            elif url.path == "/graph":
                self._send(200, self.server.rerun.drawing().encode(), "text/html; charset=utf-8")
            elif m := _FRAME_ROUTE.match(url.path):
                self._frame(frame_number(m.group(1)), m.group(2), parse_qs(url.query, keep_blank_values=True))
            else:
                self._error(404, f"{url.path}: no such page")
        except MarkupError as e:
            self._error(e.status, str(e))
        except (ConnectionError, TimeoutError):  # the client went away or stalled: nobody to answer
            self.close_connection = True
        except Exception as e:  # a fault of ours: the page gets an answer, the terminal the traceback
            self._failed(e)

    do_HEAD = do_GET

    def _frame(self, frame: int, what: str, query: dict) -> None:
        take = self.server.take
        if what == "model":
            body = take.model(frame).encoded()
            self._send(200, body, "application/octet-stream")
            if "ahead" in query:  # the page reads it ahead of a step: ready its surface for the projection
                self.server.prefetch(frame)
            else:
                self.server.prefetch(frame + 1)
                self.server.prefetch(frame - 1)
        elif what == "generic":
            self._send(200, take.generic(frame), "application/octet-stream")
        elif what == "landmarks":
            self._json(200, take.landmarks(frame))
        else:
            if "from" not in query:
                raise MarkupError(400, "projected needs ?from=FRAME, the frame whose landmarks to carry")
            self._json(200, take.projected(frame, frame_number(query["from"][0])))

    def do_POST(self):
        if not self._allowed():
            return
        try:
            body = self._body()
            path = urlsplit(self.path).path
            take = self.server.take
            if path == "/api/edit":
                if set(body) != {"frame", "edits"}:
                    raise MarkupError(400, "an edit is {frame, edits: [{landmark, xyz}]}")
                self._json(200, {"done": take.edit(body["frame"], body["edits"])})
            elif path in ("/api/undo", "/api/redo"):
                self._json(200, take.undo(redo=path == "/api/redo"))
            elif path == "/api/rerun":
                self._json(202, self.server.rerun.start())
            else:
                raise MarkupError(404, f"{path}: no such action")
        except MarkupError as e:
            self._error(e.status, str(e))
        except (ConnectionError, TimeoutError):
            self.close_connection = True
        except Exception as e:
            self._failed(e)

    def _body(self) -> dict:
        if self.headers.get("Content-Type", "").split(";")[0].strip() != "application/json":
            raise MarkupError(415, "send JSON (Content-Type: application/json)")
        if "Content-Length" not in self.headers:
            raise MarkupError(411, "a Content-Length is needed")
        length = int(self.headers["Content-Length"])  # digits only: _check_framing saw to it
        if length > MAX_BODY:
            raise MarkupError(413, f"a request body is at most {MAX_BODY} bytes")
        raw = self.rfile.read(length)
        try:
            body = json.loads(raw or b"{}")
        except ValueError as e:  # not JSON, not UTF-8, or an integer of thousands of digits
            raise MarkupError(400, f"malformed JSON: {e}") from None
        except RecursionError:
            raise MarkupError(400, "the JSON is nested too deep (an edit is two levels deep)") from None
        if not isinstance(body, dict):
            raise MarkupError(400, "the request body must be a JSON object")
        return body

    def do_PUT(self):
        self._error(HTTPStatus.METHOD_NOT_ALLOWED, "use GET or POST")

    do_DELETE = do_PATCH = do_PUT


def serve(location: str, port: int = 8765, host: str = "127.0.0.1", ready=None) -> None:
    """Serve the page until interrupted; ``ready(server)`` is called once it listens."""
    take = MarkupTake(location)
    server = MarkupServer(take, host, port)
    if ready is not None:
        ready(server)
    try:
        server.serve_forever()
    finally:
        server.server_close()
