"""``dcsflow plot trajectory STORE --node ID --vertex V``: a vertex before and after a filter."""

from __future__ import annotations

from dcsflow import Command, int_arg


def _arguments(parser) -> None:
    parser.add_argument("store")
    parser.add_argument("--node", required=True, help="the filter node")
    parser.add_argument("--vertex", type=int_arg, required=True, help="the vertex (or landmark) index")
    parser.add_argument("-o", "--output", help="the PNG to write (default: NODE_vertexV.png)")


def _run(args) -> int:
    from . import plot
    print(f"wrote {plot.trajectory(args.store, args.node, args.vertex, args.output)}")
    return 0


TRAJECTORY = Command("trajectory", "one vertex before and after a filter", _arguments, _run)
