"""``dcsflow markup STORE [--port P] [--host ADDR]``: the mark-up page's server."""

from __future__ import annotations

import sys

from dcsflow import Command, UserError, int_arg


def _arguments(parser) -> None:
    parser.add_argument("store")
    parser.add_argument("--port", type=int_arg, default=8765, help="port to listen on (default 8765; 0: any free port)")
    parser.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1, this machine "
                        "only; 0.0.0.0: every interface, docs/markup.md says which names it then answers to)")


def _ready(server) -> None:
    print(f"mark-up page for {server.take.store.location}: {server.url}", flush=True)
    if server.server_address[0] not in ("127.0.0.1", "localhost"):
        print(f"warning: listening on {server.server_address[0]}: anyone who reaches it can edit this take",
              file=sys.stderr)
    print("Ctrl-C stops it; every edit is already in the store's journal", file=sys.stderr, flush=True)


def _run(args) -> int:
    if not 0 <= args.port <= 65535:
        raise UserError(f"--port {args.port}: a port is 0 to 65535 (0: any free port)")
    from .server import serve
    try:
        serve(args.store, args.port, args.host, _ready)
    except OSError as e:
        raise UserError(f"cannot listen on {args.host}:{args.port}: {e.strerror or e}") from None
    except KeyboardInterrupt:
        print("stopped", file=sys.stderr)
    return 0


MARKUP = Command("markup", "the mark-up web page: correct landmarks on each frame's model in a browser",
                 _arguments, _run)
