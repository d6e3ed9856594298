"""``dcsflow plot fit STORE --node ID [--frame F]``: a conformed mesh against its frame's scan."""

from __future__ import annotations

from dcsflow import Command, int_arg


def _arguments(parser) -> None:
    parser.add_argument("store")
    parser.add_argument("--node", required=True, help="the conformer node")
    parser.add_argument("--frame", type=int_arg, default=0, help="the frame (default 0)")
    parser.add_argument("-o", "--output", help="the PNG to write (default: NODE_fit_frameF.png)")


def _run(args) -> int:
    from . import plot
    print(f"wrote {plot.fit(args.store, args.node, args.frame, args.output)}")
    return 0


FIT = Command("fit", "a conformed mesh against its frame's scan, both ways, coloured by distance", _arguments, _run)
