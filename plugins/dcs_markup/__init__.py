"""The mark-up page (``dcsflow markup STORE``): landmarks corrected on each frame's model in a
browser, straight into the store's edits journal. docs/markup.md shows it."""

from dcsflow import hookimpl


@hookimpl
def dcsflow_commands():
    from .command import MARKUP
    return [MARKUP]
