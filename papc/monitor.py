"""What a controller watches around each tick: time, rank, saturation, finiteness.

:class:`TickMonitor` checks the times :meth:`papc.Controller.step` is given
(later than the previous one; ``dt`` apart or a :class:`TimingWarning` once),
reads the result bits of a tick (:mod:`papc.tick.fused`) and warns once per
episode of rank loss and of saturation, and turns a non-finite torque into a
:class:`~papc.exceptions.NonFiniteError` naming the first stage whose output
is not finite.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ._checks import warn_user
from .exceptions import (
    BoundsWarning,
    ContactWarning,
    NonFiniteError,
    ParameterError,
    RankLossWarning,
    SaturationWarning,
    TimingWarning,
)
from .tick import fused

if TYPE_CHECKING:
    from .controller import Controller

__all__ = ["TickMonitor"]

# the outputs checked, in tick order, when a torque is not finite
_STAGES = (
    ("task values", "x"),
    ("task Jacobians", "J"),
    ("task Jacobian derivatives", "Jd"),
    ("projection (Gamma^+)", "Gamma_pinv"),
    ("prioritized coordinates (eq. 31)", "zbar"),
    ("commands", "periodic_cmd"),
    ("commands", "aperiodic_cmd"),
    ("PD law (29)", "zdd_ref"),
    ("joint accelerations", "qdd"),
    ("contact forces", "contact_forces"),
    ("torque", "tau_raw"),
)

_TASK_ROWS = ("x", "J", "Jd", "zbar", "zdd_ref")  # one row per task coordinate


class TickMonitor:
    """Episode warnings, time checks and the non-finite guard of one controller.

    Args:
        ctrl: The controller watched.
    """

    def __init__(self, ctrl: Controller) -> None:
        self.ctrl = ctrl
        self.reset()

    def reset(self) -> None:
        """Forget the last time and every episode (the controller was reset)."""
        self.rank_lost = [False] * len(self.ctrl.levels)
        self.saturation_warned = False
        self.timing_warned = False
        self.last_t: float | None = None
        self.saturation_count = 0
        self.scaled_since: float | None = None  # start of a scaling episode [s]
        self.scaled_ticks = 0
        self.infeasible_warned = False
        self.contact_since: float | None = None  # start of a contact episode [s]
        self.contact_ticks = 0  # ticks with a force or CoP outside
        # whether an episode (rank loss, scaling, contacts) is running: the
        # controller then hands every tick to after_tick, so that its end is seen
        # (a plain attribute: read every tick)
        self.episode = False

    def checked_time(self, t: object) -> float:
        """``t`` as a finite float later than the previous step's; warn on jitter.

        The caller sets :attr:`last_t` once the tick at ``t`` succeeded.

        Raises:
            ParameterError: If ``t`` is not a number, or not later than the
                previous call's.
            NonFiniteError: If ``t`` is NaN or infinite.
        """
        last = self.last_t
        if type(t) is float and t - t == 0.0 and last is not None:  # finite
            dt = self.ctrl.dt
            if t > last and abs(t - last - dt) <= 0.01 * dt:
                return t  # the common case: one dt after the previous step
        if isinstance(t, bool) or not isinstance(
            t, (int, float, np.floating, np.integer)
        ):
            raise ParameterError(f"t: expected a number (time [s]), got {t!r}")
        t = float(t)
        if not math.isfinite(t):
            raise NonFiniteError(f"t: expected a finite time, got {t}")
        last, dt = self.last_t, self.ctrl.dt
        if last is not None:
            if t <= last:
                raise ParameterError(
                    f"t: expected a time later than the previous step's {last!r} s, "
                    f"got {t!r} s (call reset() to restart the clock)"
                )
            if not self.timing_warned and abs(t - last - dt) > 0.01 * dt:
                warn_user(
                    f"t = {t:.6f} s: step called {t - last:.6g} s after the previous "
                    f"one, expected dt = {dt:g} s (the PASF counts one sample per "
                    "call, so its period is off by the same ratio)",
                    TimingWarning,
                )
                self.timing_warned = True
        return t

    def after_tick(self, code: int, t: float) -> None:
        """Read a tick's result bits: raise on NaN, warn once per episode.

        Raises:
            NonFiniteError: If the torque came out NaN or infinite.
        """
        if code & fused.NONFINITE:
            raise NonFiniteError(self._nonfinite_message(t))
        if code & fused.RANK_LOST or any(self.rank_lost):
            self._rank_episodes(t)
        if code & fused.SATURATED:
            self._saturation(t)
        if code & fused.SCALED or self.scaled_since is not None:
            self._scaling(code, t)
        if code & fused.CONTACT or self.contact_since is not None:
            self._contacts(code, t)
        self.episode = (
            any(self.rank_lost)
            or self.scaled_since is not None
            or self.contact_since is not None
        )
        if code & fused.INFEASIBLE and not self.infeasible_warned:
            warn_user(
                f"t = {t:.4f} s: the joint bounds cannot all be met "
                f"(status {int(self.ctrl.workspace['bound_status'])}); the "
                "torque is clipped to its limit",
                BoundsWarning,
            )
            self.infeasible_warned = True

    def _scaling(self, code: int, t: float) -> None:
        """One warning per episode of a level scaled down by the joint bounds."""
        ctrl = self.ctrl
        if code & fused.SCALED:
            self.scaled_ticks += 1
            if self.scaled_since is None:
                self.scaled_since = t
                scale = ctrl.level_scale
                names = [lv.name for lv in ctrl.levels] + ["null space"]
                low = [
                    f"{names[i]} x {scale[i]:.3g}" for i in np.flatnonzero(scale < 1)
                ]
                joints = [
                    ctrl.robot.joint_names[j]
                    for j in np.flatnonzero(ctrl.joint_saturation)
                ]
                warn_user(
                    f"t = {t:.4f} s: joint bounds scale {', '.join(low)} "
                    f"(joints at a bound: {joints})",
                    BoundsWarning,
                )
        else:
            self.scaled_since = None

    def _contacts(self, code: int, t: float) -> None:
        """One warning per episode of a force outside its cone or a CoP outside."""
        if not code & fused.CONTACT:
            self.contact_since = None
            return
        self.contact_ticks += 1
        if self.contact_since is not None:
            return
        self.contact_since = t
        ws, spec = self.ctrl.workspace, self.ctrl.contacts
        flags = ws["contact_flags"]
        frames = [c.frame for c in spec.contacts]
        cone = [frames[i] for i in np.flatnonzero(flags[0] == 0)]
        foot = [frames[i] for i in np.flatnonzero(flags[1] == 0)]
        warn_user(
            f"t = {t:.4f} s: contact forces outside their friction cone at {cone}, "
            f"centre of pressure outside the foot at {foot} (the cones are "
            "reported, not enforced)",
            ContactWarning,
        )

    def _rank_episodes(self, t: float) -> None:
        ctrl = self.ctrl
        for i, diag in enumerate(ctrl.diagnostics):
            lost = diag.rank_deficient
            if lost and not self.rank_lost[i]:
                warn_user(
                    f"t = {t:.4f} s: level {i + 1} ({ctrl.levels[i].name}) lost rank: "
                    f"rank {diag.rank} < {diag.dim}, smallest singular value "
                    f"{diag.sigma_min:.3g}; its pseudo-inverse is truncated"
                    + (" and damped" if diag.damped else ""),
                    RankLossWarning,
                )
            self.rank_lost[i] = lost

    def _saturation(self, t: float) -> None:
        """Count a saturated tick; warn once, naming the joints over their limit."""
        self.saturation_count += 1
        if not self.saturation_warned:
            ws, robot = self.ctrl.workspace, self.ctrl.robot
            over = np.abs(ws["tau_raw"]) > ws["torque_limit"]
            names = [robot.joint_names[j] for j in np.flatnonzero(over)]
            warn_user(
                f"t = {t:.4f} s: torque saturated on joints {names}", SaturationWarning
            )
            self.saturation_warned = True

    def _nonfinite_message(self, t: float) -> str:
        """Name the first stage whose output is not finite."""
        ctrl = self.ctrl
        robot, ws = ctrl.robot, ctrl.workspace
        if not (np.isfinite(robot.q).all() and np.isfinite(robot.v).all()):
            where = "the input state (q, v)"
            return self._nonfinite_text(t, where)
        if not ws["uses_mass"]:  # the tick took M qdd + h from rnea: make M, h
            robot.update_unchecked(robot.q.copy(), robot.v.copy())
        if not (np.isfinite(robot.M).all() and np.isfinite(robot.h).all()):
            where = "the dynamics (M, h) from Pinocchio"
        else:
            where = "the torque"
            for stage, name in _STAGES:
                bad = ~np.isfinite(ws[name])
                if bad.any():
                    where = f"{stage} ({name})"
                    if name in _TASK_ROWS:
                        row = int(np.flatnonzero(bad.reshape(ctrl.m, -1).any(1))[0])
                        lv = next(i for i, s in enumerate(ctrl.slices) if row < s.stop)
                        where += f", level {lv + 1} ({ctrl.levels[lv].name})"
                    break
        return self._nonfinite_text(t, where)

    @staticmethod
    def _nonfinite_text(t: float, where: str) -> str:
        return (
            f"t = {t:.6g} s: expected finite torques, got NaN or infinity; it first "
            f"appears in {where}. Check the state, commands and gains for values "
            "that overflow"
        )
