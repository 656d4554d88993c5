"""The paper's experiments (Likar & Zlajpah 2014, Section 5), redone in simulation.

Each experiment writes ``<out>/<name>/report.md`` with its tables and PNG plots, stating
the command and the seed that made it; ``<out>/README.md`` indexes them::

    python -m app.experiments all                # the four reports under reports/
    python -m app.experiments planar --quick     # one, reduced (seconds)

Experiments: ``planar`` (5.1, 4-DOF planar arm), ``slide`` (5.2, lwr7 sliding along an
obstacle, tracking), ``timing`` (5.3, DIRECT vs the combined method vs the profile search),
``sweep`` (5.4, contacts from base to flange from four directions).
"""

from .cli import EXPERIMENTS as EXPERIMENTS
from .cli import build_parser as build_parser
from .cli import main as main
from .common import ExperimentError as ExperimentError
from .common import Report as Report
from .index import write_index as write_index
from .planar import run_planar as run_planar
from .slide import run_slide as run_slide
from .sweep import run_sweep as run_sweep
from .timing import run_timing as run_timing

__all__ = [
    "EXPERIMENTS",
    "ExperimentError",
    "Report",
    "build_parser",
    "main",
    "run_planar",
    "run_slide",
    "run_sweep",
    "run_timing",
    "write_index",
]
