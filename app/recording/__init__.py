"""Rerun recordings: the recorder every run writes through (:mod:`.recorder`) and the command
that records the sample runs (``python -m app.recording``, :mod:`.cli`).

The package imports its recorder (rerun, trimesh, the estimator) on first use, so that
``python -m app.recording`` and ``app --record`` install their signal handlers
(:mod:`.stop`) before any heavy import."""

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .recorder import RecordingError as RecordingError
    from .recorder import RunRecorder as RunRecorder

__all__ = ["RecordingError", "RunRecorder"]


def __getattr__(name: str):
    if name in __all__:
        from . import recorder

        return getattr(recorder, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
