"""A ``dcsflow`` subcommand that a plugin adds (the ``dcsflow_commands`` hook)."""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from typing import Callable


@dataclass(frozen=True)
class Command:
    """``name`` and one line of ``help`` for ``dcsflow --help``; ``arguments(parser)`` declares its
    arguments on an argparse parser; ``run(args)`` does the work and returns the exit code (0 done,
    1 failed, 2 bad input). ``run`` may raise UserError, StoreError or GraphErrors for bad input:
    the CLI prints them as one ``error:`` line and exits 2."""

    name: str
    help: str
    arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]
