"""Debian's Chromium, as every headless-browser run of the project starts it (the browser
tests, ``benchmarks.app_latency``, ``benchmarks.screenshots``): Playwright drives it with
``executable_path`` (``playwright install`` cannot download here)."""

from __future__ import annotations

import os
from pathlib import Path

CHROMIUM = Path("/usr/bin/chromium")
"""Debian's ``chromium`` package (``scripts/test.sh`` installs it)."""

MISSING = (
    "browser tests need Debian's chromium at /usr/bin/chromium, which is missing or not "
    "executable: "
    "`bash scripts/test.sh` installs it as root or with sudo, or run `sudo apt-get install "
    "chromium` once (never `playwright install`)"
)
"""Why a browser test cannot run here, and how to make it run."""

CHROMIUM_ARGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
)
"""Headless, no GPU (SwiftShader renders), nothing fetched from the network."""


def launch(playwright):
    """A headless Chromium from a started ``sync_playwright()``."""
    return playwright.chromium.launch(executable_path=str(CHROMIUM), args=list(CHROMIUM_ARGS))


def usable() -> bool:
    """/usr/bin/chromium is an executable file (scripts/test.sh checks the same, ``-x``)."""
    return CHROMIUM.is_file() and os.access(CHROMIUM, os.X_OK)
