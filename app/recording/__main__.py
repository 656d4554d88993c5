"""``python -m app.recording``: record the sample runs (see :mod:`app.recording.cli`)."""

import sys

from .cli import main

sys.exit(main())
