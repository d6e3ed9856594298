"""The mark-up page in a real headless browser, for its tests and its benchmark: Debian's Chromium
driven by Playwright (pip install playwright; apt install chromium). Nothing is downloaded.

WebGL runs on SwiftShader, Chromium's software renderer: no GPU is needed, and what is measured
is the slow case.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path

FLAGS = ["--headless=new", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
         "--disable-background-networking", "--disable-component-update", "--disable-sync", "--no-first-run",
         "--disable-default-apps", "--disable-extensions"]


def chromium() -> str | None:
    """The Chromium binary: $DCSFLOW_CHROMIUM, else Debian's, else None."""
    for path in (os.environ.get("DCSFLOW_CHROMIUM"), "/usr/bin/chromium", shutil.which("chromium")):
        if path and Path(path).exists():
            return path
    return None


@contextmanager
def page(url: str, width: int = 1400, height: int = 850):
    """A Playwright page showing ``url``, ready once ``window.markup`` has drawn its first frame.
    Script checks run past the page's Content-Security-Policy (bypass_csp), which forbids eval."""
    from playwright.sync_api import sync_playwright
    binary = chromium()
    if binary is None:
        raise RuntimeError("no Chromium found: apt install chromium, or set DCSFLOW_CHROMIUM")
    with tempfile.TemporaryDirectory(prefix="dcsflow-chromium-") as profile, sync_playwright() as pw:
        context = pw.chromium.launch_persistent_context(
            profile, executable_path=binary, args=FLAGS, viewport={"width": width, "height": height},
            bypass_csp=True)
        try:
            pg = context.pages[0] if context.pages else context.new_page()
            errors: list[str] = []
            pg.on("pageerror", lambda e: errors.append(str(e)))
            pg.goto(url)
            pg.wait_for_function("window.markup && window.markup.lastFrameMs !== null", timeout=60_000)
            pg.errors = errors
            yield pg
        finally:
            context.close()


def wait_loaded(pg, frame: int, timeout: float = 30_000) -> None:
    """Until the page shows ``frame`` with nothing left loading."""
    pg.wait_for_function(f"window.markup.frame === {frame} && window.markup.loading === 0", timeout=timeout)
