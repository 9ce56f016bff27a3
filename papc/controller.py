"""The prioritized, periodic/aperiodic-separated torque controller.

One control tick (``Controller.step``) runs the paper's sections II-III in
order: tasks, the k-level projection, eq. (31), the PASF split, the PD law (29)
and ``tau = M qdd + h``; :mod:`papc.tick.fused` lists the stages and their
equations.

Path dependence of eq. (31) and the start-up with ``separation_start``:
see :mod:`papc.levels`.
"""

from __future__ import annotations

import threading
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from . import priority
from ._checks import positive
from .constraints.contacts import Contact, contact_level, resolve_contacts
from .constraints.joint_limits import JointLimits
from .constraints.sns import STATUS_INFEASIBLE
from .exceptions import ConcurrencyError
from .gaincheck import check_mode, check_stack
from .levels import Gains, Impedance, JointDamping, Level, Posture
from .monitor import TickMonitor
from .options import RunTimeOptions
from .pasf import PASF
from .result import (
    ControlResult,
    LevelResult,
    ResultBit,
    ResultLayout,
    WorkspaceView,
    level_diagnostics,
    result_spans,
    snapshot,
)
from .stack import (
    checked_levels,
    level_slices,
    resolve,
    start_time,
)
from .tick import fused
from .tick.assemble import CompiledTick
from .tick.fused import WATCHED as _WATCHED
from .tick.workspace import Workspace

if TYPE_CHECKING:
    from .robot import Robot

__all__ = [
    "ControlResult",
    "Controller",
    "Gains",
    "Impedance",
    "JointDamping",
    "Level",
    "LevelResult",
    "Posture",
]


class Controller(RunTimeOptions):
    """Torque controller: a robot and a stack of priority levels.

    Args:
        robot: The robot: a fixed base, or a floating base (free-flyer root
            joint) with ``contacts``.
        levels: Priority levels, highest first. Their dimensions (and the
            contacts' rows) must add up to at most ``robot.nv``.
        dt: Control period T [s]; the PASF delay is ``period / dt`` samples.
        null_space: The null-space term, :class:`JointDamping` (default,
            ``kv = 1``) or :class:`Posture`; unused when the levels fill all the
            degrees of freedom.
        separation_start: Time [s] at which the separated law starts (the
            conventional law runs before, while the PASFs fill); None starts it at
            once, each PASF in its own start mode.
        damping: Damped-least-squares factor for the projection (0: exact).
        torque_limit: Per-joint torque limits [N m]/[N] (True: the robot's effort
            limits; None: no saturation).
        check: The build checks (:mod:`papc.gaincheck`): ``"raise"`` (default)
            raises :class:`~papc.exceptions.UnstableGainsError` for a separated
            level whose loop the exact test (with this ``dt``) finds unstable,
            naming the level, the coordinate and the rightmost root; ``"warn"``
            warns instead; ``"off"`` skips them. A predicted echo above 50 % and
            a periodic command whose period is not the PASF's warn.
        zbar_leak: Rate [1/s] at which the prioritized coordinates of levels 2..k
            are pulled back toward the task values, ``zbar_i += dt * zbar_leak *
            (x_i - zbar_i)`` each tick (0, the default, is the paper's eq. (31)).
            Eq. (31) is path dependent: after disturbances that move a higher
            level, ``zbar_i - x_i`` shifts and the controller then holds
            ``zbar_i``, not ``x_i``, on the command (the soak benchmark measures
            17 mm after an hour of pushes). A small leak (e.g. 0.01-0.1 1/s, well
            below the PASF's ``rho`` and the gains) bounds that drift at the cost
            of a slow coupling between levels.
        limits: Joint bounds kept inside the priority stack
            (:class:`~papc.constraints.JointLimits`; True: every limit the URDF
            gives; None, the default: none, the paper's law). Position and
            velocity limits act through a viability box on ``qdd``, torque
            limits as bounds on ``M qdd + h``; a level they make infeasible is
            scaled down (:attr:`level_scale`), lower levels first
            (docs/joint_limits.md).
        contacts: :class:`~papc.Contact` frames held fixed in the world, for a
            floating-base robot (required for one): constraints above every
            level. Their rows form a level 0 named ``"contacts"`` (zero gains,
            zero command: ``Jc qdd + dJc v = 0``), so :attr:`levels` starts with
            it and the given levels follow; torques act on the actuated joints
            only and the contact forces are the (weighted) minimum-norm ones
            (:mod:`papc.constraints.contacts`).

    The tick after the Pinocchio pass is one compiled call (:mod:`papc.tick`);
    the first tick after installing compiles it (once, then cached on disk).
    A controller is not thread-safe: a call while another thread is inside
    :meth:`step` or :meth:`compute` raises :class:`~papc.exceptions.ConcurrencyError`.

    Attributes:
        ticks: Ticks since the last :meth:`reset`.
        last_code: The result bits of the last tick (:mod:`papc.tick.fused`).

    Raises:
        ModelError: If the robot has a floating base and no contacts, or
            contacts and a fixed base.
        TaskStackError: If the dimensions add up to more than ``robot.nv``, there is
            no level, or a task appears in two levels.
        ParameterError: If ``dt`` is not positive and finite or larger than a
            period, or a gain, command, limit or option is invalid.
        ShapeError: If a gain, command, ``q_ref`` or limit has the wrong size.
        NonFiniteError: If a gain, command, ``q_ref`` or limit is NaN or infinite.
        FrameNotFound: If a task names a frame the robot does not have.
        JointNotFound: If a task names a joint the robot does not have.
    """

    def __init__(
        self,
        robot: Robot,
        levels: Sequence[Level],
        dt: float,
        *,
        null_space: JointDamping | Posture | None = None,
        separation_start: float | None = None,
        damping: float = 0.0,
        torque_limit: object = None,
        zbar_leak: float = 0.0,
        check: str = "raise",
        limits: JointLimits | bool | dict | None = None,
        contacts: Sequence[Contact] | None = None,
    ) -> None:
        self.robot = robot
        self.levels = checked_levels(levels)
        self.contacts = resolve_contacts(robot, contacts)
        if self.contacts is not None:
            self.levels = (contact_level(self.contacts), *self.levels)
        self.dt = positive(dt, "dt")
        for lv in self.levels:
            for task in lv.tasks:
                task.bind(robot)
        self.n, self.m = robot.nv, sum(lv.dim for lv in self.levels)
        self.dims, self.slices = level_slices(self.levels, robot)
        self.damping = positive(damping, "damping", allow_zero=True)
        self._separation_start = start_time(separation_start)
        self.null_space = JointDamping() if null_space is None else null_space
        self.limits = JointLimits.coerce(limits)
        spec = resolve(
            robot,
            self.levels,
            self.slices,
            self.dt,
            self.null_space,
            self._separation_start,
            self.damping,
        )._replace(
            bounds=None if self.limits is None else self.limits.resolve(robot),
            contacts=self.contacts,
        )
        check_stack(robot, self.levels, spec.commands, self.dt, check_mode(check))
        self._qref_given = spec.q_ref is not None
        self._tick = CompiledTick(spec)
        self._ws = self._tick.ws
        self._tau = self._ws["tau"]
        self._monitor = TickMonitor(self)
        self._result_layout = ResultLayout(
            self._ws,
            tuple(lv.name for lv in self.levels),
            tuple(lv.separated for lv in self.levels),
            self.slices,
            self.damping > 0,
            self.contacts is not None,
        )
        self._result_spans = result_spans(self._ws, self._result_layout)
        self.separation_start = self._separation_start  # into the workspace
        self.zbar_leak = zbar_leak  # checked by the setter
        self.torque_limit = torque_limit  # checked by the setter
        self._lock = threading.Lock()
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Restart the integral of eq. (31), the PASFs and the episode warnings.

        A :class:`Posture` without ``q_ref`` takes its reference from the next
        tick again; the last tick's flags (saturation, rank loss) are cleared;
        the next :meth:`step` may take any time.
        """
        self._tick.reset(self.dims, keep_q_ref=self._qref_given)
        self._monitor.reset()
        self.last_code = 0
        self.ticks = 0

    @property
    def labels(self) -> tuple[str, ...]:
        """Labels of all task coordinates, levels stacked."""
        return tuple(lab for lv in self.levels for lab in lv.labels)

    def pasf(self, level: int) -> PASF | None:
        """The PASF of level ``level`` (0-based), or None for a conventional level."""
        return self._tick.pasfs[level]

    # ------------------------------------------------------------------ tick
    def step(self, q: object, v: object, t: float) -> ControlResult:
        """Compute the torques of one control tick, with every input checked.

        Args:
            q: Configuration (control coordinates), shape (nq,).
            v: Velocity, shape (nv,).
            t: Time [s], later than the previous call's (unless after
                :meth:`reset`); calls ``dt`` apart (a :class:`TimingWarning`, once,
                when an interval differs from ``dt`` by more than 1 %).

        Returns:
            The torques and everything that led to them.

        Raises:
            ShapeError: If ``q`` or ``v`` has the wrong shape, or a callable command
                returns the wrong shape.
            NonFiniteError: If ``q``, ``v`` or ``t`` is not finite, a command
                returns NaN or infinity, or the torque comes out non-finite.
            ParameterError: If ``t`` is not a number, or not later than the
                previous call's.
            ConcurrencyError: If another thread is inside this controller.
        """
        # q, v: the tick checks lengths and finiteness itself, before any write
        monitor = self._monitor
        t = monitor.checked_time(t)
        tick = self._tick
        if tick.python_commands:
            tick.evaluate_commands(t, checked=True)
        self._run(q, v, t, commands=False)
        monitor.last_t = t
        return snapshot(t, self._result_spans, self._result_layout, self.last_code)

    def compute(self, q: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        """The hot path: the tick without time checks or a result object.

        The tick's other quantities stay readable until the next call (:attr:`x`,
        :attr:`zbar`, :attr:`periodic`, :attr:`diagnostics`, ...).

        Args:
            q: Configuration (nq,): a contiguous float64 array is used as it is,
                anything else NumPy reads as a vector is converted (length and
                finiteness checked in the tick, before anything is written).
            v: Velocity (nv,), likewise.
            t: Time [s].

        Returns:
            The torques (nv,) [N m]/[N], after saturation: the controller's own
            buffer, overwritten by the next tick (copy it to keep it).

        Raises:
            NonFiniteError: If ``q`` or ``v`` holds NaN or infinity, or the
                torque comes out NaN or infinite (the error names the first stage
                with a non-finite output).
            ShapeError: If ``q`` or ``v`` has the wrong length or is not a vector.
            ConcurrencyError: If another thread is inside this controller.
        """
        return self._run(q, v, t, commands=True)

    def _run(self, q: np.ndarray, v: np.ndarray, t: float, commands: bool):
        if not self._lock.acquire(False):
            raise ConcurrencyError(
                "Controller: called from two threads at once; expected one thread "
                "per controller (build one controller per thread)"
            )
        try:
            code = self._tick.run(q, v, t, commands)
        finally:
            self._lock.release()
        self.ticks += 1
        self.last_code = code
        if code & _WATCHED or self._monitor.episode:
            self._monitor.after_tick(code, t)
        return self._tau

    saturated = ResultBit(
        fused.SATURATED, "Whether the last tick's torque was clipped."
    )
    separation_active = ResultBit(
        fused.ACTIVE, "Whether the last tick ran the separated law."
    )

    def __reduce_ex__(self, protocol):
        raise TypeError(
            "Controller: cannot be copied or pickled (its buffers are views of one "
            "workspace, shared with its PASFs, and it reads its robot's Pinocchio "
            "data in place); build a new Controller with the same levels"
        )

    # ------------------------------------------------- last tick's quantities
    @property
    def workspace(self) -> Workspace:
        """The tick's buffers by name (:data:`papc.tick.workspace.FIELDS`).

        For inspection and tools; a write changes the next tick.
        """
        return self._ws

    x = WorkspaceView("x", doc="Task values of the last tick, levels stacked.")
    zbar = WorkspaceView("zbar", doc="Prioritized coordinates (31) of the last tick.")
    zbar_dot = WorkspaceView("zbar_dot", doc="``Gamma v`` (32) of the last tick.")
    periodic = WorkspaceView(
        "parts", 0, doc="Periodic part of ``zbar`` (``zbar`` on conventional levels)."
    )
    aperiodic = WorkspaceView("parts", 2, doc="Aperiodic part of ``zbar``.")
    zdd_ref = WorkspaceView("zdd_ref", doc="Commanded prioritized accelerations.")
    qdd = WorkspaceView("qdd", doc="Joint accelerations of the last tick.")

    @property
    def commands(self) -> tuple[np.ndarray, np.ndarray]:
        """``(periodic, aperiodic)`` command values of the last tick (views).

        A conventional level's command is in the first.
        """
        return self._ws["periodic_cmd"][0], self._ws["aperiodic_cmd"][0]

    @property
    def diagnostics(self) -> tuple[priority.LevelDiagnostics, ...]:
        """Per-level rank diagnostics of the last tick."""
        return level_diagnostics(*self._tick.diagnostic_arrays(self.dims))

    @property
    def rank_deficient(self) -> np.ndarray:
        """Per-level rank-loss flags of the last tick, (k,) bool (a new array)."""
        return self._ws["rank"] < np.asarray(self.dims)

    level_scale = WorkspaceView(
        "level_scale",
        bounded=True,
        doc="Scale factor per level, then of the null-space term (1: fully met): "
        "the share of each command the joint bounds let through; None without "
        "``limits``.",
    )
    joint_saturation = WorkspaceView(
        "joint_sat",
        bounded=True,
        doc="Per joint, +1 / -1 where ``qdd`` sat on its upper / lower bound, else "
        "0; None without ``limits``.",
    )

    @property
    def contact_forces(self) -> np.ndarray | None:
        """The last tick's contact forces [N] and moments [N m] (None: no contacts).

        Stacked in contact order, 3 per point contact and 6 (force, then moment
        about the frame's origin) per 6-D contact, world-aligned, acting on the
        robot. A view of the tick's workspace.
        """
        return None if self.contacts is None else self._ws["contact_forces"]

    @property
    def contacts_in_cone(self) -> np.ndarray | None:
        """Per contact, whether the last tick's force lay in its friction cone.

        (ncon,) bool, a new array; None without contacts.
        """
        if self.contacts is None:
            return None
        return self._ws["contact_flags"][0] != 0

    @property
    def cop_inside(self) -> np.ndarray | None:
        """Per contact, whether the last tick's centre of pressure lay in its foot.

        (ncon,) bool, a new array (True for point contacts); None without
        contacts.
        """
        if self.contacts is None:
            return None
        return self._ws["contact_flags"][1] != 0

    @property
    def bounds_feasible(self) -> bool:
        """Whether the last tick met every joint bound (True without limits)."""
        return not int(self._ws["bound_status"]) & STATUS_INFEASIBLE

    @property
    def saturation_count(self) -> int:
        """Ticks whose torque was clipped since the last :meth:`reset`."""
        return self._monitor.saturation_count
