"""``dcsflow preview FAPFILE [-o OUT]``: the FAP pre-visualisation of the paper's section 6."""

from __future__ import annotations

from dcsflow import Command, UserError, float_arg
from dcsflow.face import fapfile


def _arguments(parser) -> None:
    parser.add_argument("fapfile")
    parser.add_argument("-o", "--output", help="an .mp4, .gif or a folder for PNG frames (default: FAPFILE.mp4)")
    parser.add_argument("--fps", type=float_arg, help="frame rate (default: the file's)")


def _run(args) -> int:
    if args.fps is not None and not 0 < args.fps <= fapfile.MAX_FPS:
        raise UserError(f"--fps {args.fps:g}: a frame rate above 0 and at most {fapfile.MAX_FPS:g}")
    from . import preview
    try:
        out = preview.render_file(args.fapfile, args.output, fps=args.fps)
    except (fapfile.FapFileError, OSError) as e:
        raise UserError(str(e)) from None
    print(f"wrote {out}")
    return 0


PREVIEW = Command("preview", "the FAP pre-visualisation: FAPs on a set of landmarks, drawn as outlines",
                  _arguments, _run)
