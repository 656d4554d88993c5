"""The Franka replay: a recorded touch on a real Panda (``--robot panda``, the
franka_contacts data), as ``app.franka.replay.replay_items`` estimated it.

Pose ``touch.q``, measurement ``touch.delta_tau_mean`` (no simulation, no noise added) and
its recorded estimate; only the touched link is known, so the estimator settings do not
apply.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from app.live import controls as C
from app.live.modes.base import CONTACT_KEYS, POSE_KEYS, SETTINGS_KEYS, Frame, Mode, ModeContext
from app.live.records import ReplayInfo, ReplayUnavailable, Settings

__all__ = ["ReplayMode"]


class ReplayMode(Mode):
    """The recorded touch :attr:`index` of :meth:`items` (loaded once, on first use)."""

    name = "replay"
    label = "Franka replay"
    ignored = CONTACT_KEYS | POSE_KEYS | SETTINGS_KEYS
    keys = frozenset({"touch", C.TOUCH_PREV.key})
    starts = keys
    started_event = "replay_touch"
    stopped_event = "replay_stopped"

    def __init__(self, ctx: ModeContext):
        super().__init__(ctx)
        self.index = 0
        """The touch shown (or shown first when the replay starts)."""
        self._items: list | None = None
        self._error: str | None = None

    @property
    def q(self) -> np.ndarray:
        # The recorded pose as measured (the estimate was made there), not clamped.
        return np.array(self.items()[self.index].touch.q, dtype=float)

    def marker(self) -> object:
        return self.index

    def is_panda(self) -> bool:
        p = self.ctx.profile
        return p is not None and p.name == "panda"

    def items(self) -> list:
        """The recorded touches and their estimates (``app.franka.replay.replay_items`` on
        this robot), loaded once.

        Raises:
            ReplayUnavailable: the robot is not the Panda, or the data is missing or
                malformed (the message says where it was looked for).
        """
        if self._items is not None:
            return self._items
        if not self.is_panda():
            raise ReplayUnavailable(
                "Franka replay needs --robot panda: the touches were recorded on a Franka "
                f"Panda (this session runs {self.ctx.robot.name})"
            )
        if self._error is not None:
            raise ReplayUnavailable(self._error)
        from app.franka.data import FrankaDataError
        from app.franka.replay import replay_items

        try:
            self._items = replay_items(self.ctx.robot, self.ctx.replay_data)
        except FrankaDataError as exc:
            self._error = f"Franka replay unavailable: {exc}"
            raise ReplayUnavailable(self._error) from exc
        if not self._items:
            self._items = None
            self._error = "Franka replay unavailable: the data holds no touches"
            raise ReplayUnavailable(self._error)
        return self._items

    def unavailable(self) -> str:
        try:
            self.items()
        except ReplayUnavailable as exc:
            return str(exc)
        return ""

    def status(self) -> tuple[bool, str]:
        """(whether the replay can run, a line for the panel saying what it shows or why
        it is unavailable)."""
        why = self.unavailable()
        if why:
            return False, why
        return True, (
            f"{len(self._items)} real touches on a Franka Panda (franka_contacts): the arm in "
            "the recorded pose, the measured Δτ (rest bias removed) as the measurement, no "
            "simulation and no added noise. Only the touched link is known: no true point "
            "or force."
        )

    def labels(self) -> tuple[str, ...]:
        """The touches as the dropdown lists them, "link k: file (config c)" (empty when the
        replay is unavailable)."""
        if self.unavailable():
            return ()
        return tuple(
            f"link {it.touch.link}: {Path(it.touch.source_file).name} (config {it.touch.config})"
            for it in self._items
        )

    def enter(self, now: float, settings: Settings) -> Settings:
        self.items()
        return settings

    def exit(self) -> None:
        self.index = 0  # the next start shows the first touch (unless one is picked)

    def reset(self) -> None:
        self.index = 0

    def select(self, index) -> None:
        """Show touch ``index``.

        Raises:
            ReplayUnavailable: see :meth:`items`.
            ValueError: not an index of the list.
        """
        items = self.items()
        if isinstance(index, bool) or not isinstance(index, (int, np.integer)):
            raise ValueError(f"touch: expected an index 0..{len(items) - 1}, got {index!r}")
        k = int(index)
        if not 0 <= k < len(items):
            raise ValueError(f"touch: expected an index 0..{len(items) - 1}, got {k}")
        self.index = k

    def apply(self, changes: dict, settings: Settings) -> list[str]:
        """``"touch"`` (an index) and ``"touch_step"`` (+-n: next / previous, wrapping; from
        another mode: the first, or the last going back).

        Raises:
            ReplayUnavailable, ValueError: no replay here, or a touch that is not one (the
                replay does not start).
        """
        problems = []
        if "touch" in changes:
            self.select(changes["touch"])
        delta = changes.get(C.TOUCH_PREV.key)
        if delta:
            n = len(self.items())
            if "touch" in changes or self.active:
                self.index = (self.index + int(delta)) % n
            else:
                self.index = 0 if delta >= 0 else n - 1
        return problems

    def info(self, index: int | None = None) -> ReplayInfo:
        """What the replay shows for touch ``index`` (default: the current one)."""
        from app.franka import estimates as fr

        robot, items = self.ctx.robot, self.items()
        k = self.index if index is None else int(index)
        item = items[k]
        segs = tuple(i for i, seg in enumerate(robot.segments) if seg.body == item.true_body)
        span = (
            (min(robot.segments[i].s_start for i in segs),
             max(robot.segments[i].s_end for i in segs))
            if segs else (0.0, 0.0)
        )
        est = item.estimate
        return ReplayInfo(
            index=k, count=len(items), label=self.labels()[k], true_link=int(item.touch.link),
            true_body=item.true_body, true_segments=segs, true_span=span,
            estimated_link=None if est is None else fr.link_of(est.body), note=item.note,
            source_file=item.touch.source_file,
        )

    def frame(self, settings: Settings, now: float) -> Frame:
        from app.franka.estimates import replay_estimator_options, rest_noise_of_mean

        item = self.items()[self.index]
        touch = item.touch
        tau = np.array(touch.delta_tau_mean, dtype=float)
        sigma = float(rest_noise_of_mean(touch))
        return Frame(
            mode=self.name, q=np.array(touch.q, dtype=float), tau_true=tau.copy(), tau=tau,
            sigma=sigma, noise_on=True,  # the sensors' own noise, measured at rest
            options=replay_estimator_options(sigma), time=now - self.ctx.t0, recorded=True,
            estimate=item.estimate, replay=self.info(),
        )
