"""The mark-up page (``dcsflow markup STORE``): landmarks corrected on each frame's model in a
browser, straight into the store's edits journal. docs/markup.md shows it."""

from .server import MarkupServer, serve
from .take import MarkupError, MarkupTake

__all__ = ["MarkupError", "MarkupServer", "MarkupTake", "serve"]
