"""Rerun recordings: the recorder every run writes through (:mod:`.recorder`) and the command
that records the sample runs (``python -m app.recording``, :mod:`.cli`)."""

from .recorder import RecordingError as RecordingError
from .recorder import RunRecorder as RunRecorder
