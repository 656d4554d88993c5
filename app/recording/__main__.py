"""``python -m app.recording``: record the sample runs (see :mod:`app.recording.cli`)."""

import sys

from .stop import install

stop = install()  # first: a signal during the imports below is remembered, not lost

from .cli import run  # noqa: E402

sys.exit(run(stop))
