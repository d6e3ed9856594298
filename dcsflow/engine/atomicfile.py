"""Writing a small file whole or not at all: a temporary file beside it, renamed into place."""

from __future__ import annotations

import os
import time
from pathlib import Path


def write_text(path: Path, text: str) -> None:
    """Replace ``path`` with ``text``; a reader sees the old file or the new one, never half, and
    a failed write (a full disk) leaves no temporary file behind."""
    tmp = path.with_name(f"{path.name}.{os.getpid()}.{time.monotonic_ns()}.tmp")
    try:
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, path)
    except OSError:
        tmp.unlink(missing_ok=True)
        raise
