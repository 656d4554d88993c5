"""Issue 20, one verdict: every surface says the same word and links for the same estimate.

The surfaces, each through its own code path: the app's status strip
(``panel_text.headline_of``), the panel's Status and Reason readouts (``readouts``), the
``torque-contact analyze`` table row (``estimate_row``) and contact summary
(``ContactSummary.line``), the Rerun recording's events (read back from the file), and the
Franka report's per-touch line (``mean_row`` / its table cells). The estimates: the 21
bundled Franka touches (the replay's, = the report's "default, mean") and a seeded
simulated mix (lwr7 and panda, 30 dB, radial and tilted pushes). The known answers: the
precedence checked against the estimate's own fields (an independent path: ``fit_pvalue``,
``ambiguous``, the codes and the links worked out here from the segments), and on the
Franka touches the counts of each word.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("mujoco")
pytest.importorskip("rerun")

from test_recording import read  # noqa: E402

from app.analyze.outputs import COLUMNS, estimate_row  # noqa: E402
from app.analyze.pipeline import _ContactLog  # noqa: E402
from app.franka.report.analysis import mean_row  # noqa: E402
from app.franka.report.findings import ROW_COLUMNS, _row_cells  # noqa: E402
from app.live.panel_text import headline_of  # noqa: E402
from app.live.session import Session, readouts  # noqa: E402
from app.recording import RunRecorder  # noqa: E402
from app.recording.recorder import verdict_line  # noqa: E402
from conftest import LWR7  # noqa: E402
from estimator import (  # noqa: E402
    ContactEstimate,
    EstimatorError,
    RobotModel,
    Verdict,
    Word,
    verdict,
)
from estimator.verdict import word_of  # noqa: E402


def _links_by_hand(robot: RobotModel, e: ContactEstimate) -> set[str]:
    """The links an estimate names, from its fields and the segments' s ranges."""
    out = {e.body} | {c.body for c in e.candidates}
    out |= {b for r in e.reasons if r.code == "coaxial" for b in r.bodies}
    for lo, hi in [e.interval, *e.valleys]:
        if hi > lo:
            out |= {seg.body for seg in robot.segments
                    if seg.s_start <= hi + 1e-12 and seg.s_end >= lo - 1e-12}
    return out


def _word_by_hand(robot: RobotModel, e: ContactEstimate) -> str:
    """The module docstring's precedence, from the estimate's own fields."""
    if e.fit_pvalue < 1e-3:
        return "MODEL DOES NOT FIT"
    doubt = {"valley", "rival", "uncertain", "coaxial"} & set(e.codes)
    if doubt or e.ambiguous or len(_links_by_hand(robot, e)) > 1:
        return "AMBIGUOUS"
    if "implausible_force" in e.codes:
        return "MODEL DOES NOT FIT"
    return "LOCATED"


def _check_view(view, robot) -> Verdict:
    """The strip and the readouts of one view say its estimate's verdict."""
    v = verdict(robot, view.estimate, view.reason if view.estimate is None else "")
    assert view.verdict == v
    texts = readouts(view)
    assert headline_of(view, texts).word == v.word
    assert texts["Status"] == v.label and texts["Reason"].startswith(v.sentence)
    return v


def _check_analyze(robot, e: ContactEstimate, v: Verdict) -> None:
    """The table's row and the contact summary of one sample with this estimate."""
    tau = e.tau_explained  # any measurement: the row's residual is not compared
    row = dict(zip(COLUMNS, estimate_row(0.0, e, tau, "global", verdict(robot, e)),
                   strict=True))
    assert row["verdict"] == v.word and row["links"] == v.links_text
    assert row["links"].split()[0] == e.body  # named, the best first (not a count)
    log = _ContactLog(robot)
    log.add(0, 0.0, e)  # the summary's own verdict (none handed in)
    (summary,) = log.finish()
    assert summary.word == v.word
    assert tuple(b for b, _ in summary.reported) == v.links
    assert f"  {v.word} ({v.word} 1 of 1 samples)" in summary.line()
    assert f"links reported {v.links_text};" in summary.line()


def _check_recording(tmp_path, robot, q_of, estimates, verdicts) -> None:
    """One recording, a step without contact between the estimates: each estimate's step
    logs its verdict line."""
    path = tmp_path / "verdicts.rrd"
    with RunRecorder(path, robot, flush_interval=0.0) as rec:
        for i, e in enumerate(estimates):
            rec.log_step(2 * i, q=q_of[i], tau_measured=np.zeros(robot.nv), landscape=False)
            rec.log_step(2 * i + 1, q=q_of[i], tau_measured=e.tau_explained, estimate=e,
                         landscape=False)
    texts: dict[int, list[str]] = {}
    for r in read(path)["/events"]:
        if not r["static"] and r.get("TextLog:text") is not None:
            texts.setdefault(r["step"], []).extend(r["TextLog:text"])
    for i, v in enumerate(verdicts):
        assert texts.get(2 * i + 1) == [verdict_line(v)], i
        assert verdict_line(v).startswith(f"{v.word}: ") and v.links_text in verdict_line(v)


@pytest.fixture(scope="module")
def franka():
    from app.franka.data import FrankaDataError

    try:
        s = Session("panda", snr_db=None)
        ok, message = s.replay_status()
    except FrankaDataError as exc:
        pytest.skip(f"Franka replay data not available: {exc}")
    if not ok:
        pytest.skip(message)
    s.apply({"landscape": False, "mode": "replay"})
    views = []
    for k in range(len(s.replay_labels())):
        s.apply({"touch": k})
        views.append(s.update())
    return s, views


def test_every_surface_says_the_same_on_the_franka_touches(franka, tmp_path):
    s, views = franka
    robot = s.robot
    from app.franka.replay import replay_items

    items = replay_items(robot)
    assert len(views) == len(items) == 21
    verdicts = []
    for view, item in zip(views, items, strict=True):
        e = view.estimate
        assert e is not None and e.s == item.estimate.s  # the replay's estimate
        v = _check_view(view, robot)
        assert v.word == _word_by_hand(robot, e)
        assert set(v.links) == _links_by_hand(robot, e) and v.best == e.body
        _check_analyze(robot, e, v)
        row = mean_row(robot, item.touch, "default")  # the report's own path, same estimate
        cells = dict(zip(ROW_COLUMNS, _row_cells(row), strict=True))
        assert row.verdict == cells["verdict"] == v.word
        assert cells["candidate links"] == " ".join(
            str(k) for k in sorted(int(b.rsplit("link", 1)[1]) for b in v.links))
        assert f"{v.label}, links" in item.note  # the replay's note (the app's Overview)
        verdicts.append(v)
    _check_recording(tmp_path, robot, [vw.q for vw in views], [vw.estimate for vw in views],
                     verdicts)
    # Known answers (the estimates' own fields, by hand above), with the replay's real-torques
    # default (the cone, friction 0.3): 7 touches the fit test rejects (11 with the normal
    # model), 10 ambiguous, 4 located; the right or wrong link is said for every word.
    words = [v.word for v in verdicts]
    assert (words.count("MODEL DOES NOT FIT"), words.count("AMBIGUOUS"),
            words.count("LOCATED")) == (7, 10, 4)
    assert sum(not vw.estimate.model_fits for vw in views) == 7
    for view in views:
        h = headline_of(view, readouts(view))
        rp = view.replay
        assert h.detail or "(right)" in h.why
        if h.detail:
            among = "among them" if f"panda_link{rp.true_link}" in view.verdict.links else (
                "not among them")
            assert h.detail.endswith(f"the touched link {among}")


@pytest.mark.parametrize("robot_name", ["lwr7", "panda"])
def test_every_surface_says_the_same_on_a_seeded_simulated_mix(robot_name, tmp_path):
    """30 dB noise, random contacts (seeded), radial and tilted 35 deg off the normal (beyond
    what the normal model explains): every word the mix gives is said alike everywhere."""
    s = Session(robot_name, snr_db=30.0, seed=20)
    s.apply({"landscape": False, "tracking": False})
    robot = s.robot
    views = []
    for k in range(16):
        s.random_contact()
        s.apply({"tilt": math.radians(35.0) if k % 3 == 2 else 0.0})
        views.append(s.update())
    seen, est, vs = set(), [], []
    for view in views:
        v = _check_view(view, robot)
        seen.add(v.word)
        if view.estimate is None:
            assert v.word == "NO CONTACT" and v.links == ()
            continue
        assert v.word == _word_by_hand(robot, view.estimate)
        assert set(v.links) == _links_by_hand(robot, view.estimate)
        _check_analyze(robot, view.estimate, v)
        est.append(view.estimate)
        vs.append(v)
    # The mix holds several stories: on the lwr7 all four words (seed 20: the tilted pushes
    # fail the fit test, links 2-3 lie in valleys, two pushes make no torque).
    assert len(seen) >= 2 and (robot_name != "lwr7" or len(seen) == 4), seen
    _check_recording(tmp_path, robot, [vw.q for vw in views if vw.estimate is not None], est,
                     vs)


def test_the_precedence_of_the_words():
    """word_of: a rejected fit first, then the doubts, then an implausible force."""
    assert word_of(("rival", "model_rejected")) == Word.MODEL_DOES_NOT_FIT
    assert word_of(("valley", "implausible_force")) == Word.AMBIGUOUS
    assert word_of(("coaxial",)) == Word.AMBIGUOUS
    assert word_of(("implausible_force",)) == Word.MODEL_DOES_NOT_FIT
    assert word_of((), spread=True) == Word.AMBIGUOUS
    assert word_of(()) == Word.LOCATED
    robot = RobotModel.from_mjcf(LWR7)
    v = verdict(robot, None, "below the threshold")
    assert (v.word, v.sentence, v.links, v.label) == (
        "NO CONTACT", "below the threshold", (), "NO CONTACT")
    with pytest.raises(EstimatorError, match="expected a RobotModel and a ContactEstimate or "
                       "None, got RobotModel and str"):
        verdict(robot, "LOCATED")
