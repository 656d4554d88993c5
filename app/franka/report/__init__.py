r"""The one check against a real arm: the estimator on 21 real Franka Panda touches.

``python -m app.franka.report [--data PATH] [--out reports/franka]`` runs the estimator on every
touch of ``shared/data/franka_contacts`` (7 links x 3 touches, only the touched link is known)
and writes ``report.md``, ``touches.csv``, ``summary.json`` and two PNGs into ``--out``.

What is estimated (decided here, stated in the report):

* Torques: ``Touch.delta_tau`` = tau_ext of the touch rows minus the mean of the rest rows of
  the same touch; q from the data. Two *aggregations*, both reported:

  - ``mean``: one estimate on the mean of the touch block (``Touch.delta_tau_mean``) at the
    mean rest q;
  - ``rows``: one estimate per *distinct* touch row (duplicated rows dropped: they carry no new
    value) at that row's q, aggregated by a majority vote over the best link (ties: the link
    whose rows have the lowest median cost); "candidate links" are those named by at least
    half of the rows; s, cost, angle, amplitude are medians over the rows that voted for the
    winning link.

* Noise levels (never tuned on these touches; they look at rest rows or at the fit residual,
  never at the touch labels). The estimator assumes i.i.d. noise of one standard deviation
  per joint, so per-joint standard deviations are combined as their root mean square (this
  keeps E|noise|^2 right):

  - ``rest``: sigma_j = std (ddof 1) of the distinct rest rows of the same touch, per joint;
  - ``pooled``: sigma_j pooled over the rest blocks of all 21 touches (each about its own
    mean);
  - ``rest+resid``: max(``rest``, |tau - tau_explained| / sqrt(nv - 3)), the a-posteriori
    noise level of a first fit (nv equations, 3 unknowns s, phi, f): it lets the ambiguity
    tolerance grow to cover model error, which the rest rows cannot see.

  The noise of the estimator's *input* follows from sigma and the distinct row counts
  n_rest, n_touch: sigma * sqrt(1/n_touch + 1/n_rest) for the block mean, sigma *
  sqrt(1 + 1/n_rest) for one row (the rest mean is subtracted from both).

* Detection is left to the glove label (every touch block is a contact), so the estimator's
  own onset threshold is switched off (``onset_sigmas=0``); the report still gives
  |Delta tau| / (sigma sqrt(nv)), the detection margin in noise norms (default onset: 5).

The module holds no estimator math: it calls ``ContactEstimator.estimate`` / ``.profile`` and
reads their results.

The package: :mod:`.analysis` (the estimates per touch, the rows and shares),
:mod:`.findings` (the report's text: tables and findings, every number computed from the
rows), :mod:`.plots` (the two PNGs) and :mod:`.cli` (the files written and the command line).
"""

from .analysis import *  # noqa: F403
from .analysis import __all__ as _analysis_all
from .cli import main, write_report
from .findings import ROW_COLUMNS, SHARE_COLUMNS, confusion, target_47_met

__all__ = [*_analysis_all, "ROW_COLUMNS", "SHARE_COLUMNS", "confusion", "main",
           "target_47_met", "write_report"]
