"""SIGINT / SIGTERM from a program's first instruction to its last: never lost, never a
traceback, never in the middle of a file being written.

:func:`install` is meant as the first thing a command does (this module imports nothing but
the standard library, so it is quick). From then on a signal is *remembered* (``stop``
turns true, ``stop.signum`` says which) and, by default, nothing else happens: no
KeyboardInterrupt lands inside an import (some libraries catch BaseException around their
optional imports and would swallow it) or inside a writer. The command looks at ``stop``
where it can end cleanly: after its imports, between two steps. Inside
``with stop.interruptible():`` (long computations that write nothing) a signal raises
:class:`Stopped` at once instead. ``stop.on_signal`` (a callable taking the signal number),
when set, is called too (``app --record``: end the server loop).
"""

from __future__ import annotations

import signal
from collections.abc import Callable, Iterator
from contextlib import contextmanager

__all__ = ["SIGNALS", "StopFlag", "StopRequest", "Stopped", "install"]

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class StopFlag:
    """A stop flag that a signal handler may set, read by a loop that polls it.

    Not a :class:`threading.Event`: its ``set`` takes the lock that its ``wait`` and
    ``clear`` hold for a moment, so a SIGTERM handler that sets one while the main thread is
    inside one of those waits for itself forever (a CI run saw ``python -m app`` hang after
    SIGTERM that way). Setting this is one attribute store: no lock, safe from a handler and
    from any thread."""

    __slots__ = ("_set",)

    def __init__(self):
        self._set = False

    def set(self) -> None:
        self._set = True

    def is_set(self) -> bool:
        return self._set


class Stopped(BaseException):  # noqa: N818 (not an error: a request, like KeyboardInterrupt)
    """Raised by the handler inside :meth:`StopRequest.interruptible`."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum

    def __reduce__(self):  # from a worker process to its parent
        return Stopped, (self.signum,)


class StopRequest:
    """The handler of SIGINT and SIGTERM (see the module docstring)."""

    def __init__(self):
        self.signum: int | None = None
        self.on_signal: Callable[[int], None] | None = None
        self._interruptible = 0
        self._raised = False
        self._previous: dict[int, object] = {}

    def __call__(self, signum, frame) -> None:
        first = self.signum is None
        self.signum = signum
        if first and self.on_signal is not None:
            self.on_signal(signum)
        # Raise once: a second signal (another Ctrl-C, a pool's second SIGTERM to a worker)
        # arriving while the first Stopped is being cleaned up or reported would otherwise
        # raise inside that handling (a traceback printed, a temporary file left).
        if self._interruptible and not self._raised:
            self._raised = True
            raise Stopped(signum)

    def __bool__(self) -> bool:
        return self.signum is not None

    @property
    def name(self) -> str:
        """The signal's name ("SIGINT"), "" when none came."""
        return signal.Signals(self.signum).name if self.signum is not None else ""

    @property
    def exit_code(self) -> int:
        """128 + the signal's number (the shell's convention for a death by signal)."""
        return 128 + (self.signum or signal.SIGINT)

    def check(self) -> None:
        """Raise :class:`Stopped` if a signal came."""
        if self.signum is not None:
            self._raised = True
            raise Stopped(self.signum)

    @contextmanager
    def interruptible(self) -> Iterator[None]:
        """Within: a signal (or one that came before) raises :class:`Stopped` at once."""
        self.check()
        self._interruptible += 1
        try:
            yield
        finally:
            self._interruptible -= 1


    def restore(self) -> None:
        """Put back the handlers :func:`install` replaced (for callers in a longer-lived
        process: tests)."""
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous = {}


def install() -> StopRequest:
    """A :class:`StopRequest` installed as the handler of SIGINT and SIGTERM."""
    stop = StopRequest()
    for sig in SIGNALS:
        stop._previous[sig] = signal.signal(sig, stop)
    return stop
