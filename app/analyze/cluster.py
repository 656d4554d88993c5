"""``torque-contact analyze --scheduler tcp://HOST:PORT``: the per-log function
(:func:`app.analyze.cli._safe`: :func:`~app.analyze.pipeline.analyze_log`, errors returned)
mapped over the logs on a Dask distributed cluster instead of local worker processes.

The workers read the logs and write the outputs at the paths the command line names, so
both must be on a file system every worker sees at the same path (a shared folder), and the
workers must import this project at the same version (``pip install
'torque-contact[cluster]'`` on each). The results (a few numbers per contact) come back to
the command line, which prints them as ``--jobs`` does. A signal cancels the logs not yet
started; those a worker has begun finish there (each writes its outputs whole, or none).
"""

from __future__ import annotations

from collections.abc import Iterator

from .logs import LogError

__all__ = ["ClusterError", "map_on_cluster"]

CONNECT_TIMEOUT = 20.0
"""[s] to reach the scheduler."""


class ClusterError(LogError):
    """The cluster cannot be used: distributed missing, the scheduler unreachable."""


def map_on_cluster(fn, jobs, address: str, stop) -> Iterator[tuple[str, object]]:
    """(label, fn(src, opts)) per job, in order of completion, each run on the cluster at
    ``address`` (a Dask scheduler, ``tcp://HOST:PORT``). A worker that dies or a task that
    fails otherwise is reported as a LogError for its log. ``stop``: the command line's
    StopRequest (a signal raises Stopped here, after cancelling the pending logs)."""
    try:
        from distributed import Client, as_completed
    except ImportError as exc:
        raise ClusterError("--scheduler: needs the distributed package (pip install "
                           "'torque-contact[cluster]')") from exc
    try:
        client = Client(address, timeout=CONNECT_TIMEOUT, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        raise ClusterError(f"--scheduler {address}: cannot reach a Dask scheduler there "
                           f"({type(exc).__name__}: {exc})") from exc
    futures = {}
    try:
        for src, opts in jobs:
            fut = client.submit(fn, src, opts, pure=False, key=f"analyze-{src.label}-{id(src)}")
            futures[fut] = src.label
        with stop.interruptible():
            for fut in as_completed(list(futures), loop=client.loop):
                yield futures[fut], _result(fut)
    except BaseException:
        client.cancel(list(futures))
        raise
    finally:
        client.close()


def _result(fut):
    try:
        return fut.result()
    except Exception as exc:  # KilledWorker, a lost connection, ...
        return LogError(f"its cluster task failed ({type(exc).__name__}: {exc})")
