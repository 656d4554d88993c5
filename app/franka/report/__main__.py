"""``python -m app.franka.report``: see :mod:`app.franka.report.cli`."""

from .cli import main

raise SystemExit(main())
