"""argparse value types shared by the command lines (app, app.experiments, app.recording)."""

from __future__ import annotations

import argparse


def int_in(lo: int, hi: int | None = None, what: str | None = None):
    """An argparse type: an integer in [lo, hi] (no upper bound when hi is None); the error
    says ``expected <what>, got <text>``."""
    what = what or (f"an integer in {lo}..{hi}" if hi is not None
                    else "a positive integer" if lo == 1 else f"an integer >= {lo}")

    def parse(text: str) -> int:
        try:
            n = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        if n < lo or (hi is not None and n > hi):
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
        return n

    return parse
