"""Reading back a recording that may have been cut (a writer killed: no footer), for the
crash tests and ``benchmarks.recording_crash``."""

from __future__ import annotations

import warnings
from pathlib import Path

__all__ = ["steps_in"]


def steps_in(path: Path) -> list[int]:
    """The step numbers of /plots/torque/measured in a (maybe footerless) recording, sorted
    (``RrdReader.stream`` reads every whole chunk before a cut)."""
    from rerun.chunk import RrdReader

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "no footer": expected for a killed writer
        reader = RrdReader(path)
    steps = []
    for chunk in reader.stream():
        if chunk.entity_path == "/plots/torque/measured" and not chunk.is_static:
            steps += chunk.to_record_batch().column("step").to_pylist()
    return sorted(steps)
