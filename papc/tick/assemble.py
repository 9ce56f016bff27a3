"""The compiled tick of one controller: its workspace filled, and the Python glue.

:class:`CompiledTick` is built once from a :class:`TickSpec` (what the
controller resolved from its levels and options). It fills the workspace
(:mod:`papc.tick.workspace`), builds the task plan (each task compiles itself,
:mod:`papc.tasks`) and the PASFs (their delay lines in the workspace), and
:meth:`CompiledTick.run` makes one tick: the input copy, the Pinocchio pass, and
:func:`papc.tick.fused.tick` (split around user task types filled in Python).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from .._checks import check_budget, is_float_vector
from .._jit import compile_notice
from ..commands import Command, Constant
from ..constraints.joint_limits import INTEGRATOR_COEFFICIENT
from ..constraints.sns import workspace_sizes
from ..exceptions import ShapeError
from ..pasf import PASF
from ..tasks import _compiled
from ..tasks.center_of_mass import com_joint_table
from . import fused
from .inputs import copy_inputs, robot_buffer_views
from .project import scratch_size
from .workspace import Workspace

if TYPE_CHECKING:
    from ..constraints.contacts import ContactSpec
    from ..constraints.joint_limits import JointBounds
    from ..robot import Robot
    from ..tasks.base import Task

__all__ = ["COMPILE_SECONDS", "CompiledTick", "PasfSpec", "TickSpec"]

COMPILE_SECONDS = 150.0
"""The compile time of the tick's kernels announced to the user [s]. Measured on
this project's 2-core machine, 2026-12-17, in its slow regime (empty numba cache:
import, the experiment's build and its first tick): 174 s of wall time."""


class PasfSpec(NamedTuple):
    """One separated level's filter: level index, period [s], rho [rad/s], start."""

    level: int
    period: float
    rho: float
    start: str


class TickSpec(NamedTuple):
    """What a controller resolved for its tick (checked already).

    Attributes:
        robot: The robot.
        dt: Control period [s].
        slices: Rows of each level in the stacked task vector.
        task_slices: ``(task, rows)`` of every task.
        gains: (5, m) kpp, kpv, kap, kav, feed-forward per row.
        commands: Per level ``(periodic, aperiodic)`` commands.
        holds: Per level, whether its (periodic) command holds the task value
            of the first tick (its command is then a zero placeholder).
        impedance: (6, m) ``K, D, zeta`` of the periodic and the aperiodic part
            where a part is an impedance with the robot's inertia (``D = -1``:
            from ``zeta``).
        impedance_parts: int (2, k): 1 where level i's periodic / aperiodic
            part is such an impedance.
        event_threshold: (m,) aperiodic-event thresholds (inf: no gate).
        pasfs: The separated levels' filters.
        null_kp: Null-space stiffness per joint [1/s^2].
        null_kv: Null-space damping per joint [1/s].
        q_ref: Posture reference, or None (taken at the first tick when
            ``take_qref``).
        take_qref: Whether the posture takes ``q_ref`` at the first tick.
        damping: Damped-least-squares factor of the projection.
        rank_tol: Relative rank tolerance of the projection.
        cond2_max: Largest ``cond(A_i)`` of the Cholesky path.
        bounds: Joint bounds acting in the stack
            (:class:`papc.constraints.JointBounds`), or None.
        contacts: The contacts (their rows are level 0), or None.
    """

    robot: Robot
    dt: float
    slices: tuple[slice, ...]
    task_slices: tuple[tuple[Task, slice], ...]
    gains: np.ndarray
    commands: tuple[tuple[Command, Command], ...]
    holds: tuple[bool, ...]
    impedance: np.ndarray
    impedance_parts: np.ndarray
    event_threshold: np.ndarray
    pasfs: tuple[PasfSpec, ...]
    null_kp: np.ndarray
    null_kv: np.ndarray
    q_ref: np.ndarray | None
    take_qref: bool
    damping: float
    rank_tol: float
    cond2_max: float
    bounds: JointBounds | None = None
    contacts: ContactSpec | None = None


def _command_tables(spec: TickSpec):
    """Split the varying commands into compiled sinusoid terms and Python ones.

    Returns ``(constants, python, rows, params)``: constant commands
    ``(cmd, which, slice)`` written once, commands evaluated in Python
    ``(cmd, which, slice)``, and per sinusoid term its table row ``(which, row,
    first)`` and ``(omega, phase, amplitude, offset)``; ``which`` is 0 for the
    periodic buffer, 1 for the aperiodic one.
    """
    constants, python, rows, params = [], [], [], []
    for (pcmd, acmd), sl in zip(spec.commands, spec.slices, strict=True):
        for which, cmd in ((0, pcmd), (1, acmd)):
            if isinstance(cmd, Constant):
                constants.append((cmd, which, sl))
                continue
            terms = cmd.sinusoid_terms()
            if terms is None:
                python.append((cmd, which, sl))
                continue
            for c in range(sl.stop - sl.start):
                for e, (om, ph, am, off) in enumerate(terms):
                    rows.append((which, sl.start + c, int(e == 0)))
                    params.append((om[c], ph[c], am[c], off[c]))
    return constants, python, rows, params


class CompiledTick:
    """One controller's tick: workspace, task plan, PASFs and the glue.

    Args:
        spec: The resolved levels and options.
    """

    def __init__(self, spec: TickSpec) -> None:
        robot = spec.robot
        self.robot = robot
        self.spec = spec
        m = spec.slices[-1].stop
        n = robot.nv
        k = len(spec.slices)
        self.plan = plan = _compiled.build_plan(robot, list(spec.task_slices))
        rows, refs, frame_ids, masks = plan.rows, plan.refs, plan.frame_ids, plan.masks
        self.python_tasks = tuple(plan.python_tasks)
        constants, self.python_commands, cmd_rows, cmd_par = _command_tables(spec)
        for p in spec.pasfs:  # refuse before sizing the workspace from them
            check_budget(
                p.period / spec.dt * 4 * _rows(spec, p.level) * 8,
                f"PASF delay line of level {p.level + 1}: period {p.period:g} s / "
                f"dt {spec.dt:g} s",
                "raise dt or shorten the period",
            )
        sizes_pasf = [
            (PASF.buffer_rows(p.period, spec.dt), 2 * _rows(spec, p.level))
            for p in spec.pasfs
        ]
        nxi = sum(size for _, size in sizes_pasf)
        nsw, nsiw = workspace_sizes(n, m) if spec.bounds is not None else (0, 0)
        nb = n if spec.bounds is not None else 0
        self.ws = ws = Workspace(
            {
                "m": m,
                "n": n,
                "k": k,
                "k1": k + 1,
                "nf": max(len(frame_ids), 1),
                "mv": robot.model.nv,
                "ne": rows.shape[0],
                "nc": len(cmd_rows),
                "nxi": nxi,
                "npack": nxi // 2,
                "nsep": len(spec.pasfs),
                "nring": sum(r * 2 * size for r, size in sizes_pasf),
                "nscratch": scratch_size(m, n),
                "nb": nb,
                "kb": k + 1 if nb else 0,
                "nsw": nsw,
                "nsiw": nsiw,
                "ncon": 0 if spec.contacts is None else len(spec.contacts.contacts),
                "nfc": 0 if spec.contacts is None else spec.contacts.rows,
                "nj": robot.model.njoints if plan.uses_com else 0,
            }
        )
        self._fill_sizes(spec, m)
        if spec.bounds is not None:
            self._fill_bounds(spec.bounds)
        ws.set("task_rows", rows)
        ws.set("task_refs", refs)
        if len(frame_ids):
            ws.set("masks", masks)
            ws.set("frame_ids", frame_ids)
        self.frame_ids = tuple(frame_ids)
        if spec.contacts is not None:
            self._fill_contacts(spec.contacts)
        self.uses_com = plan.uses_com
        ws.set("uses_com", self.uses_com)
        if self.uses_com:
            robot.require_com()
        # Python commands and tasks may read Pinocchio's CoM data (robot.com(),
        # data.Ag) before or between the stages: they keep Pinocchio's call
        self._com_compiled = bool(
            self.uses_com
            and not self.python_commands
            and not self.python_tasks
            and self._fill_com(robot)
        )
        ws.set("block", robot.placements is not None and len(frame_ids) > 0)
        for cmd, which, sl in constants:
            buf = ws["periodic_cmd" if which == 0 else "aperiodic_cmd"]
            cmd.evaluate_into(0.0, buf[0, sl], buf[1, sl], buf[2, sl])
        if cmd_rows:
            ws.set("sinusoid_rows", cmd_rows)
            ws.set("sinusoids", cmd_par)
        self.pasfs = self._build_pasfs(spec, sizes_pasf)
        self.manifold = robot.nq != robot.nv
        self._difference = robot.difference  # looked up once
        self.q_ref = spec.q_ref if self.manifold else None
        # what each tick passes, looked up once
        self._arrays = (self.ws.floats, self.ws.ints)
        self._block = bool(self.ws["block"])
        self._memory = robot.tick_memory  # rewritten in place by the robot
        self._mapped = robot.actuator_map is not None
        self._uses_mass = bool(self.ws["uses_mass"])
        self._qdd_model = self.ws["qdd_model"]
        self._pass, self._torque = robot.tick_calls(
            self._uses_mass, com=not self._com_compiled
        )
        # the model's coordinates in the robot's buffers (mapped: copy_inputs)
        views = robot_buffer_views(
            robot.tick_buffers, robot.nq, robot.nv, robot.model.nq, robot.model.nv
        )
        self._q_own, self._v_own, self._qm, self._vm = views[:4]
        self._call = self._first_call
        self._copy = self._first_copy
        self._finish = self._first_finish
        self._plain = self._is_plain()
        # the first tick compiles the tick's kernels when they are not cached
        compile_notice(COMPILE_SECONDS, (copy_inputs, fused.tick))

    def _is_plain(self) -> bool:
        """Whether a tick needs no Python between the Pinocchio pass and the call."""
        return (
            self._block
            and not (self.uses_com and not self._com_compiled)
            and not self.python_commands
            and not self.manifold
            and not self.python_tasks
        )

    def _fill_sizes(self, spec: TickSpec, m: int) -> None:
        """The options, gains, null-space term and level layout into the workspace."""
        ws, robot = self.ws, spec.robot
        ws.set("nq", robot.nq)
        ws.set("nv", robot.nv)
        ws.set("mq", robot.model.nq)
        ws.set("mv", robot.model.nv)
        ws.set("mapped", robot.actuator_map is not None)
        ws.set("manifold", robot.nq != robot.nv)
        ws.set("level_offsets", [sl.start for sl in spec.slices] + [m])
        ws.set("gains", spec.gains)
        ws.set("impedance", spec.impedance)
        ws.set("impedance_parts", spec.impedance_parts)
        ws.set("uses_impedance", bool(spec.impedance_parts.any()))
        # M and h from crba and nle only where a stage needs them; else the
        # torque M qdd + h comes from one rnea after the tick
        ws.set("uses_mass", bool(spec.impedance_parts.any()) or spec.bounds is not None)
        for hold, sl in zip(spec.holds, spec.slices, strict=True):
            ws["hold_rows"][sl] = int(hold)
        ws.set("event_threshold", spec.event_threshold)
        ws.set("null_space", [spec.null_kp, spec.null_kv, np.zeros(robot.nv)])
        if spec.q_ref is not None and robot.nq == robot.nv:
            ws["null_space"][2] = spec.q_ref
        ws.set("take_qref", spec.take_qref)
        ws.set("damping2", spec.damping**2)
        ws.set("rank_tol", spec.rank_tol)
        ws.set("cond2_max", spec.cond2_max)
        ws.set("dt", spec.dt)

    def _fill_com(self, robot: Robot) -> bool:
        """The model's joint table, when the tick can compute the CoM terms.

        Then the tick's Pinocchio pass leaves out
        ``computeCentroidalMapTimeVariation`` (a second kinematic pass) and
        :func:`~papc.tasks.center_of_mass.linear_momentum_map` fills the rows
        the CoM tasks read from the joint Jacobians; it needs every joint's
        placement in Pinocchio's frame memory (:attr:`Robot.placements`) and the
        model's inertias as one block (:attr:`Robot.inertias`, read live: a
        payload set later acts on the next tick). After such a tick
        ``robot.data`` holds the tick's rows 0-2 of ``Ag`` and ``dAg``, its
        ``com[0]`` and ``mass[0]``; the angular rows and ``hg`` are those of the
        last :meth:`Robot.update`.
        """
        joints = com_joint_table(robot.model)
        if joints is None or robot.placements is None or robot.inertias is None:
            return False
        self.ws.set("com_joints", joints)
        self.ws.set("com_compiled", 1)
        return True

    def _fill_bounds(self, b: JointBounds) -> None:
        """The joint bounds into the workspace (they act from the next tick)."""
        ws = self.ws
        ws.set("has_bounds", 1)
        ws.set("bound_c", INTEGRATOR_COEFFICIENT["euler"])  # safe for both steps
        ws.set("bound_q_index", b.q_index)
        for name in ("q_min", "q_max", "v_max", "a_max", "a_box"):
            ws.set(f"bound_{name}", getattr(b, name))
        tau_lo, tau_hi = b.torque_box()
        ws.set("bound_tau_lo", tau_lo)
        ws.set("bound_tau_hi", tau_hi)
        ws.set("torque_bounds", bool(np.isfinite(b.tau_max).any()))
        ws.set("level_scale", 1.0)

    def _fill_contacts(self, c: ContactSpec) -> None:
        """The contacts' layout (rows, frames, cone and foot) into the workspace."""
        ws = self.ws
        ws.set("has_contacts", 1)
        first = np.concatenate([[0], np.cumsum(c.kinds)[:-1]])
        frames = [self.frame_ids.index(f) for f in c.frame_ids]
        ws.set("contact_meta", np.column_stack([c.kinds, frames, first]))
        ws.set("contact_par", np.column_stack([c.friction, c.size, c.center]))
        ws.set("contact_weight", c.weights)
        ws.set("contact_flags", 1)

    def _build_pasfs(self, spec: TickSpec, sizes) -> list[PASF | None]:
        """The PASF objects, their delay lines and inputs as workspace views."""
        ws = self.ws
        index = ws["pasf_index"]
        index[:] = -1
        for i, sl in enumerate(spec.slices):
            index[2, sl] = i
        pasfs: list[PASF | None] = [None] * len(spec.slices)
        o_xi = o_ring = o_pack = 0
        ring = ws["pasf_ring"]
        for s, (p, (r, size)) in enumerate(zip(spec.pasfs, sizes, strict=True)):
            d = size // 2
            sl = spec.slices[p.level]
            buf = ring[o_ring : o_ring + r * 2 * size].reshape(r, 2, size)
            storage = (buf, ws["pasf_state"][s], ws["pasf_par"][s])
            pasfs[p.level] = PASF(
                p.period, p.rho, spec.dt, size, start=p.start, _storage=storage
            )
            ws["pasf_period"][s] = p.period
            gated = bool(np.isfinite(spec.event_threshold[sl]).any())
            ws["pasf_gate"][s] = (int(gated), 0)
            ws["pasf_levels"][s] = (p.level, o_xi, size, o_ring, r)
            for c in range(d):
                ws["pasf_pack"][:, o_pack + c] = (sl.start + c, o_xi + c, o_xi + d + c)
                index[0, sl.start + c] = o_xi + c
                index[1, sl.start + c] = o_xi + d + c
            o_xi += size
            o_ring += r * 2 * size
            o_pack += d
        return pasfs

    def reset(self, dims: tuple[int, ...], keep_q_ref: bool) -> None:
        """Restart eq. (31)'s integral and the PASFs; forget the last tick.

        Args:
            dims: Level dimensions (the ranks read as full until the next tick).
            keep_q_ref: Keep the posture reference (given by the user); else it
                is taken again at the next tick.
        """
        ws = self.ws
        for name in ("x_prev", "zbar", "C_prev", "solver", "started"):
            ws.set(name, 0)
        ws["pasf_gate"][:, 1] = 0  # no aperiodic event
        ws.set("rank", dims)
        if not keep_q_ref:
            ws["null_space"][2] = 0.0
            self.q_ref = None
        for f in self.pasfs:
            if f is not None:
                f.reset()

    def diagnostic_arrays(self, dims: tuple[int, ...]) -> tuple:
        """The arguments of :func:`papc.result.level_diagnostics` (views)."""
        ws = self.ws
        arrays = [ws[name] for name in ("sigma_min", "sigma_max", "rank", "solver")]
        return (dims, *arrays, self.spec.damping > 0)

    # ------------------------------------------------------------- per tick
    def evaluate_commands(self, t: float, checked: bool = False) -> None:
        """Evaluate the commands the compiled tick cannot.

        Args:
            t: Time [s].
            checked: Check each command's shape and finiteness (``evaluate``)
                rather than writing in place unchecked (``evaluate_into``).

        Raises:
            ShapeError: With ``checked``, if a callable command returns the wrong
                shape.
            NonFiniteError: With ``checked``, if a command returns NaN or inf.
        """
        ws = self.ws
        for cmd, which, sl in self.python_commands:
            buf = ws["periodic_cmd" if which == 0 else "aperiodic_cmd"]
            if checked:
                s = cmd.evaluate(t)
                buf[0, sl], buf[1, sl], buf[2, sl] = s.value, s.velocity, s.acceleration
            else:
                cmd.evaluate_into(t, buf[0, sl], buf[1, sl], buf[2, sl])

    def run(self, q: np.ndarray, v: np.ndarray, t: float, commands: bool) -> int:
        """One tick at ``(q, v, t)``; returns :mod:`papc.tick.fused`'s result bits.

        The hot path hands ``(q, v)`` to Pinocchio and to the compiled tick as
        they are: Pinocchio checks the lengths, the tick the finiteness (before
        it writes anything). Inputs of another kind (a list, another dtype, a
        strided array, an int time) go through :meth:`Robot.check_state` once
        and the tick is made with the converted values.

        Args:
            q: Configuration (control coordinates).
            v: Velocity.
            t: Time [s].
            commands: Evaluate the Python commands (False when the caller did).

        Raises:
            ShapeError: If ``q`` or ``v`` has the wrong length (never read past).
            NonFiniteError: If ``q`` or ``v`` holds NaN or infinity (the
                controller's and the robot's state are left as they were; Pinocchio's
                data may hold the rejected state).
        """
        try:
            code = self._tick(q, v, t, commands)
        except (TypeError, ValueError):
            q2, v2 = self.robot.check_state(q, v)  # raises the precise error
            if type(t) is float and is_float_vector(q) and is_float_vector(v):
                raise  # the inputs were not the cause
            # the compiled tick's one signature: own, writable, contiguous float64
            q2, v2 = np.array(q2, dtype=np.float64), np.array(v2, dtype=np.float64)
            code = self._tick(q2, v2, float(t), commands)
        if code & fused.BAD_INPUT:
            self.robot.check_state(q, v)  # raises the precise error
            raise ShapeError(  # pragma: no cover - check_state raised
                f"q, v: expected finite vectors of lengths ({self.robot.nq}, "
                f"{self.robot.nv})"
            )
        return code

    def _tick(self, q: np.ndarray, v: np.ndarray, t: float, commands: bool) -> int:
        """:meth:`run` for inputs of the compiled tick's types (else TypeError)."""
        floats, ints = self._arrays
        memory = self._memory
        if self._mapped:
            if not self._copy(ints, memory, q, v):
                return fused.BAD_INPUT
            q, v = self._q_own, self._v_own
            self._pass(self._qm, self._vm)
        else:  # ValueError on a wrong length
            self._pass(q, v)
        if self._plain:  # all compiled
            code = self._call(fused.ALL, t, floats, ints, memory, q, v)
        else:
            code = self._python_stages(q, v, t, commands)
        if code & fused.TORQUE_PENDING:  # M qdd + h by one rnea
            self._torque(self._qdd_model)
            code ^= fused.TORQUE_PENDING
            code |= self._finish(floats, ints, memory)
        return code

    def _python_stages(
        self, q: np.ndarray, v: np.ndarray, t: float, commands: bool
    ) -> int:
        """The compiled tick with what Python adds between its stages."""
        robot = self.robot
        floats, ints = self._arrays
        memory = self._memory
        if not self._block:
            self._frames_one_by_one()
        if self.uses_com and not self._com_compiled:
            self.ws["mass"][()] = robot.data.mass[0]
        if commands and self.python_commands:
            self.evaluate_commands(t)
        if self.manifold:
            self._posture_error(q)
        if not self.python_tasks:
            return self._call(fused.ALL, t, floats, ints, memory, q, v)
        code = self._call(fused.TASKS, t, floats, ints, memory, q, v)
        if code & fused.BAD_INPUT:
            return code
        X, J, Jd = self.ws["x"], self.ws["J"], self.ws["Jd"]
        for task, sl in self.python_tasks:
            task.fill(X[sl], J[sl], Jd[sl])
        return self._call(fused.PROJECT | fused.LAW, t, floats, ints, memory, q, v)

    def _first_call(
        self,
        stages: int,
        t: float,
        floats: np.ndarray,
        ints: np.ndarray,
        memory: np.ndarray,
        q: np.ndarray,
        v: np.ndarray,
    ) -> int:
        """This tick's first :func:`papc.tick.fused.tick`, then ``_call`` is it.

        The first call compiles the tick (or loads it from the cache) for float64
        vectors and a float time. After it, numba may not compile another
        specialization (a minute each): an input of another type raises
        TypeError, which :meth:`run` answers by converting it.

        Raises:
            TypeError: If ``q``, ``v`` are not contiguous float64 vectors or
                ``t`` is not a float.
        """
        if type(t) is not float or not (is_float_vector(q) and is_float_vector(v)):
            raise TypeError("the compiled tick takes float64 vectors and a float time")
        # mapped: every call gets the robot's own buffers (copy_inputs checked
        # the user's), so the tick may skip numba's dispatch
        return self._once(
            "_call", fused.tick, self._mapped, stages, t, floats, ints, memory, q, v
        )

    def _first_copy(
        self, ints: np.ndarray, memory: np.ndarray, q: np.ndarray, v: np.ndarray
    ) -> bool:
        """The first input copy; then ``_copy`` is :func:`copy_inputs` itself.

        One compiled signature, as :meth:`_first_call`.

        Raises:
            TypeError: If ``q``, ``v`` are not contiguous float64 vectors.
        """
        if not (is_float_vector(q) and is_float_vector(v)):
            raise TypeError("the input copy takes float64 vectors")
        return self._once("_copy", copy_inputs, False, ints, memory, q, v)

    def _first_finish(
        self, floats: np.ndarray, ints: np.ndarray, memory: np.ndarray
    ) -> int:
        """The first :func:`papc.tick.fused.finish_torque`; then ``_finish`` is it.

        Its arguments are the tick's own arrays, always of one type, so after
        the first call ``_finish`` is the compiled entry itself (no dispatch).
        """
        return self._once("_finish", fused.finish_torque, True, floats, ints, memory)

    def _once(self, slot: str, kernel: Any, own: bool, *args: Any) -> Any:
        """Call ``kernel`` a first time, then make it the ``slot`` attribute.

        The call compiles ``kernel`` (or loads it from the cache); numba may not
        compile another specialization of it after that. ``own``: every later
        call passes only papc's own arrays, so the slot takes the compiled
        entry itself (:func:`_compiled_entry`), else the dispatcher.
        """
        result = kernel(*args)
        kernel.disable_compile()
        setattr(self, slot, _compiled_entry(kernel) if own else kernel)
        return result

    def _frames_one_by_one(self) -> None:
        """Write the tasks' frame placements from Python (no block view)."""
        H, oMf = self.ws["frames"], self.robot.data.oMf
        for i, fid in enumerate(self.frame_ids):
            H[i] = oMf[fid].homogeneous

    def _posture_error(self, q: np.ndarray) -> None:
        """``q_ref (-) q`` through Pinocchio when ``nq != nv`` (manifold joints)."""
        ws = self.ws
        if not ws["started"] and ws["take_qref"] and np.isfinite(q).all():
            self.q_ref = np.array(q, dtype=float)  # the first tick's configuration
        if self.q_ref is not None:
            ws["posture_error"][:] = self._difference(q, self.q_ref)


def _compiled_entry(kernel: Any) -> Callable[..., Any]:
    """A compiled kernel's machine-code entry, without numba's type dispatch.

    Calling the dispatcher resolves the arguments' types on every call (0.2-0.5
    us for a tick's arguments); its one compiled overload's ``entry_point`` is
    that overload's own wrapper. The wrapper does not check dtype or
    dimensions, so it is only given arrays papc owns (the workspace, the
    memory table, the robot's buffers), never a user's input.

    Args:
        kernel: A numba dispatcher with exactly one compiled signature.

    Returns:
        The overload's entry, or ``kernel`` itself if it has another number of
        signatures or numba keeps its entries elsewhere.
    """
    signatures = kernel.signatures
    if len(signatures) != 1:
        return kernel
    entry = getattr(kernel.overloads.get(signatures[0]), "entry_point", None)
    return entry if callable(entry) else kernel


def _rows(spec: TickSpec, level: int) -> int:
    """Number of task rows of ``level``."""
    sl = spec.slices[level]
    return sl.stop - sl.start
