"""Simulation: forward dynamics by Pinocchio's ABA, fixed-step integration, logs.

A :class:`Simulator` closes the loop between a :class:`~papc.controller.Controller`
and the robot's rigid-body dynamics::

    tau     = controller.compute(q, v, t)          zero-order hold over a control period
    tau_ext = sum of the disturbances at (t, q, v)
    qdd     = ABA(q, v, tau + tau_ext)             Pinocchio, on robot.data_sim
    (q, v)  <- integrate                           semi-implicit Euler or RK4

Everything is in control coordinates (``q``, ``v``, ``tau``). A robot with an
actuator map ``q_model = S q`` (the bundled ``dual_xyz`` testbed) runs ABA in model
coordinates: ``tau_model = S^-T tau`` and ``qdd = S^-1 qdd_model``.

The simulator uses the robot's second Pinocchio data (``robot.data_sim``), never
the controller's, so a tick's cache is left as the controller filled it.

Disturbances (:class:`Push`, :class:`BallContact`, or any callable
``(t, q, v) -> tau_ext``) add joint torques; each also reports the world force it
applies, which the :class:`Log` records.

Integrators:

* ``"euler"`` (default): semi-implicit (symplectic) Euler at step ``dt``,
  ``v += dt qdd`` then ``q = q (+) dt v``. For robots whose configuration space is a
  vector space (revolute and prismatic joints, or an actuator map) the whole step,
  the model-coordinate state and the limit and divergence checks are one
  matrix-vector product (see :meth:`Simulator.run`).
* ``"rk4"``: classic Runge-Kutta on ``(q, v)`` with the torque held over the step
  and the disturbances evaluated at the stage times ``t``, ``t + dt/2``, ``t + dt``.

The controller ticks every ``controller.dt`` [s]; the simulation step ``dt`` may be
``controller.dt / k`` for an integer ``k`` (the torque is then held for ``k``
steps).

``Simulator(..., engine="mujoco")`` runs the same loop in MuJoCo instead
(:mod:`papc.mujoco_engine`: the model built from the robot's URDF, floors and
contacts, the disturbances as body forces), with the same :class:`Log`.
"""

from __future__ import annotations

import csv
import json
import math
import os
import sys
import threading
import warnings
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
import pinocchio as pin

from ._checks import as_vector, check_budget, positive
from ._io import atomic_open, read_npz
from .exceptions import (
    ConcurrencyError,
    FileFormatError,
    LimitWarning,
    PapcError,
    ParameterError,
)

if TYPE_CHECKING:
    from .controller import Controller
    from .mujoco_engine import MujocoModel
    from .robot import Robot

__all__ = [
    "BallContact",
    "CallableDisturbance",
    "Disturbance",
    "LevelLog",
    "Log",
    "ProgressBar",
    "Push",
    "SimulationDiverged",
    "Simulator",
]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class ProgressBar(Protocol):
    """A caller's progress bar for :meth:`Simulator.run` (a tqdm bar is one)."""

    def reset(self, total: int | None = None) -> object:
        """Restart at 0 of ``total`` steps."""

    def update(self, n: int = 1) -> object:
        """Advance by ``n`` steps."""

    def close(self) -> object:
        """End the bar (the run calls it when it ends, also on an error)."""


#: Joints whose configuration space is a vector space with ``nq = nv``.
_VECTOR_JOINTS = frozenset(
    {
        "JointModelRX",
        "JointModelRY",
        "JointModelRZ",
        "JointModelRevoluteUnaligned",
        "JointModelPX",
        "JointModelPY",
        "JointModelPZ",
        "JointModelPrismaticUnaligned",
        "JointModelTranslation",
        "JointModelHX",
        "JointModelHY",
        "JointModelHZ",
        "JointModelHelicalUnaligned",
    }
)
_PRISMATIC = frozenset(
    {
        "JointModelPX",
        "JointModelPY",
        "JointModelPZ",
        "JointModelPrismaticUnaligned",
        "JointModelTranslation",
    }
)
#: A state whose entries sum (in magnitude) beyond this has diverged.
_HUGE = 1e100


class SimulationDiverged(PapcError):
    """The simulated state became non-finite (NaN or infinity).

    Attributes:
        t: Time [s] at which the non-finite state appeared.
        log: The samples recorded up to that time (a :class:`Log`), or None.
    """

    def __init__(self, message: str, t: float, log: Log | None = None) -> None:
        super().__init__(message)
        self.t = t
        self.log = log


# --------------------------------------------------------------------------- #
# disturbances
# --------------------------------------------------------------------------- #
class _Stage:
    """One evaluation point of the dynamics.

    Holds the state in both coordinates and a lazily computed kinematics pass on
    ``robot.data_sim``.
    """

    __slots__ = ("data", "done", "model", "q", "qm", "robot", "v", "vm")

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        self.model = robot.model
        self.data = robot.data_sim
        self.q = self.v = self.qm = self.vm = np.zeros(0)
        self.done = False

    def set(self, q: np.ndarray, v: np.ndarray, qm: np.ndarray, vm: np.ndarray):
        self.q, self.v, self.qm, self.vm = q, v, qm, vm
        self.done = False

    def kinematics(self) -> None:
        """Joint placements and Jacobians at ``qm`` (once per stage)."""
        if not self.done:
            pin.computeJointJacobians(self.model, self.data, self.qm)
            self.done = True

    def position(self, frame_id: int) -> np.ndarray:
        """World position of a frame's origin [m] (after :meth:`kinematics`)."""
        return pin.updateFramePlacement(self.model, self.data, frame_id).translation

    def jacobian(self, frame_id: int) -> np.ndarray:
        """Linear world-aligned frame Jacobian (3, nv_model) at the frame origin."""
        return pin.getFrameJacobian(self.model, self.data, frame_id, _LWA)[:3]


class Disturbance:
    """Base class of the simulator's disturbances.

    A disturbance adds joint torques ``tau_ext`` (control coordinates) to the
    controller's and reports the world force it applies (for logs).

    Attributes:
        name: Label in logs (unique within a simulator).
        force: World force [N] (3,) at the last evaluation.
        magnitude: Its magnitude [N] at the last evaluation.
    """

    name: str = "disturbance"

    def __init__(self, name: str) -> None:
        if not isinstance(name, str) or not name:
            raise ParameterError(f"name: expected a non-empty string, got {name!r}")
        self.name = name
        self.force = np.zeros(3)
        self.magnitude = 0.0
        self._robot: Robot | None = None

    def bind(self, robot: Robot) -> None:
        """Resolve frame names on ``robot`` (the simulator calls it).

        Raises:
            FrameNotFound: If a frame does not exist (close matches listed).
        """
        self._robot = robot

    def torque(self, robot: Robot, t: float, q: object, v: object) -> np.ndarray:
        """External joint torques at ``(t, q, v)``, control coordinates.

        Uses (and overwrites) ``robot.data_sim``.

        Args:
            robot: The simulated robot.
            t: Time [s].
            q: Configuration (nq,), control coordinates.
            v: Velocity (nv,) [rad/s] or [m/s].

        Returns:
            ``tau_ext`` (nv,) [N m] or [N].

        Raises:
            ShapeError: If ``q`` or ``v`` has the wrong shape.
            NonFiniteError: If ``q`` or ``v`` is not finite.
            FrameNotFound: If a frame does not exist on ``robot``.
        """
        q, v = robot.check_state(q, v)
        if self._robot is not robot:
            self.bind(robot)
        qm, vm = robot.to_model(q, v)
        st = _Stage(robot)
        st.set(q, v, qm, vm)
        out = self._evaluate(st, float(t))
        return np.zeros(robot.nv) if out is None else np.array(out, dtype=float)

    def _evaluate(self, st: _Stage, t: float) -> np.ndarray | None:
        """Torque (control coordinates) or None for zero; set :attr:`force`."""
        raise NotImplementedError

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r})"


class Push(Disturbance):
    """A world force on a frame's origin over a time window, with smooth ramps.

    The force is ``s(t) F`` with a raised-cosine profile ``s``: 0 before ``start``,
    rising as ``(1 - cos(pi (t - start)/ramp))/2`` to 1 at ``start + ramp``, 1 until
    ``stop - ramp``, falling symmetrically to 0 at ``stop``, 0 after. The joint
    torque is ``tau_ext = J^T F`` with ``J`` the linear, world-aligned Jacobian of
    the frame origin in control coordinates (``S^T J_model^T F`` with an actuator
    map).

    Args:
        frame: Frame name (e.g. ``"upper_tip"``).
        force: World force [N], shape (3,).
        start: Start of the window [s].
        stop: End of the window [s], > ``start``.
        ramp: Duration of each ramp [s], ``0 <= ramp <= (stop - start)/2``.
        name: Label in logs.

    Raises:
        ShapeError: If ``force`` is not a 3-vector.
        NonFiniteError: If ``force`` is not finite.
        ParameterError: If the times are not finite, ``stop <= start``, ``ramp``
            is negative or longer than half the window.
    """

    def __init__(
        self,
        frame: str,
        force: Sequence[float] | np.ndarray,
        start: float,
        stop: float,
        ramp: float = 0.2,
        *,
        name: str = "push",
    ) -> None:
        super().__init__(name)
        if not isinstance(frame, str):
            raise ParameterError(f"Push.frame: expected a frame name, got {frame!r}")
        self.frame = frame
        self.F = as_vector(force, 3, "Push.force").copy()
        self.start = _finite(start, "Push.start")
        self.stop = _finite(stop, "Push.stop")
        if self.stop <= self.start:
            raise ParameterError(
                f"Push.stop: expected stop > start = {self.start} s, got {self.stop} s"
            )
        self.ramp = positive(ramp, "Push.ramp", allow_zero=True)
        if 2.0 * self.ramp > self.stop - self.start:
            raise ParameterError(
                f"Push.ramp: expected ramp <= (stop - start)/2 = "
                f"{(self.stop - self.start) / 2} s, got {self.ramp} s"
            )
        self._fid = -1

    def bind(self, robot: Robot) -> None:
        """Resolve the frame on ``robot``.

        Raises:
            FrameNotFound: If the frame does not exist (close matches listed).
        """
        self._fid = robot.frame_id(self.frame)
        self._robot = robot

    def profile(self, t: float) -> float:
        """The ramp profile ``s(t)`` in [0, 1] at time ``t`` [s]."""
        if t < self.start or t > self.stop:
            return 0.0
        r = self.ramp
        if r == 0.0:
            return 1.0 if t < self.stop else 0.0
        if t < self.start + r:
            return 0.5 * (1.0 - math.cos(math.pi * (t - self.start) / r))
        if t > self.stop - r:
            return 0.5 * (1.0 - math.cos(math.pi * (self.stop - t) / r))
        return 1.0

    def force_at(self, t: float) -> np.ndarray:
        """The world force [N] (3,) at time ``t`` [s]."""
        return self.profile(t) * self.F

    def _evaluate(self, st: _Stage, t: float) -> np.ndarray | None:
        s = self.profile(t)
        if s == 0.0:
            self.force.fill(0.0)
            self.magnitude = 0.0
            return None
        np.multiply(self.F, s, out=self.force)
        self.magnitude = float(np.linalg.norm(self.force))
        st.kinematics()
        return st.robot.torque_from_model(st.jacobian(self._fid).T @ self.force)


class BallContact(Disturbance):
    """A ball of diameter ``D`` held between two frames (unilateral spring-damper).

    With ``axis="z"`` (or ``"x"``, ``"y"``) the gap is measured along that world
    axis, ``g = z_a - z_b`` (``frame_a`` is on the +axis side); with ``axis=None``
    along the line between the frames, ``g = |p_a - p_b|``. The penetration is
    ``p = D - g``; while ``p > 0`` the contact pushes the frames apart with
    ``f = max(stiffness p + damping dp/dt, 0)`` (it never pulls): ``+f n`` on
    ``frame_a`` and ``-f n`` on ``frame_b`` (``n`` the axis, or the unit vector
    from ``b`` to ``a``). The recorded force is the one on ``frame_a``.

    For the paper's testbed, ``BallContact("upper_tip", "lower_tip", 0.06, 2000, 5)``
    gives ``p = 0.06 - ((z1 - z2) + 0.1)``.

    Args:
        frame_a: The frame on the +``n`` side.
        frame_b: The other frame.
        diameter: Ball diameter D [m], > 0.
        stiffness: Contact stiffness [N/m], >= 0.
        damping: Contact damping [N s/m], >= 0.
        axis: ``"x"``, ``"y"``, ``"z"`` or None (along the line between frames).
        name: Label in logs.

    Attributes:
        penetration: ``p`` [m] at the last evaluation.
        penetration_rate: ``dp/dt`` [m/s] at the last evaluation (0 when apart).

    Raises:
        ParameterError: If a parameter is out of range, the frames are equal, or
            ``axis`` is not one of the choices.
    """

    def __init__(
        self,
        frame_a: str,
        frame_b: str,
        diameter: float,
        stiffness: float,
        damping: float,
        axis: str | None = "z",
        *,
        name: str = "ball",
    ) -> None:
        super().__init__(name)
        for role, fr in (("frame_a", frame_a), ("frame_b", frame_b)):
            if not isinstance(fr, str):
                raise ParameterError(
                    f"BallContact.{role}: expected a frame name, got {fr!r}"
                )
        if frame_a == frame_b:
            raise ParameterError(
                f"BallContact: expected two different frames, got {frame_a!r} twice"
            )
        self.frame_a, self.frame_b = frame_a, frame_b
        self.diameter = positive(diameter, "BallContact.diameter")
        self.stiffness = positive(stiffness, "BallContact.stiffness", allow_zero=True)
        self.damping = positive(damping, "BallContact.damping", allow_zero=True)
        if axis is not None and axis not in ("x", "y", "z"):
            raise ParameterError(
                f"BallContact.axis: expected 'x', 'y', 'z' or None, got {axis!r}"
            )
        self.axis = axis
        self._ax = None if axis is None else "xyz".index(axis)
        self.penetration = 0.0
        self.penetration_rate = 0.0
        self._fa = self._fb = -1

    def bind(self, robot: Robot) -> None:
        """Resolve both frames on ``robot``.

        Raises:
            FrameNotFound: If a frame does not exist (close matches listed).
        """
        self._fa = robot.frame_id(self.frame_a)
        self._fb = robot.frame_id(self.frame_b)
        self._robot = robot

    def _evaluate(self, st: _Stage, t: float) -> np.ndarray | None:
        st.kinematics()
        d = st.position(self._fa) - st.position(self._fb)
        ax = self._ax
        if ax is not None:
            gap = float(d[ax])
        else:
            gap = float(math.sqrt(d @ d))
        p = self.diameter - gap
        self.penetration = p
        if p <= 0.0:
            self.penetration_rate = 0.0
            self.force.fill(0.0)
            self.magnitude = 0.0
            return None
        Jrel = st.jacobian(self._fa) - st.jacobian(self._fb)  # (3, nv_model)
        if ax is not None:
            row = Jrel[ax]
            n = None
        else:
            n = d / gap if gap > 1e-12 else np.array([0.0, 0.0, 1.0])
            row = n @ Jrel
        pdot = -float(row @ st.vm)
        self.penetration_rate = pdot
        f = self.stiffness * p + self.damping * pdot
        if f <= 0.0:
            self.force.fill(0.0)
            self.magnitude = 0.0
            return None
        self.magnitude = f
        if n is None:
            self.force.fill(0.0)
            self.force[ax] = f
        else:
            np.multiply(n, f, out=self.force)
        return st.robot.torque_from_model(f * row)


class CallableDisturbance(Disturbance):
    """Wraps a callable ``(t, q, v) -> tau_ext`` (control coordinates, (nv,)).

    Its output is checked at every call (shape and finite values); its world force
    is recorded as zero.

    Args:
        fn: The callable; ``t`` [s], ``q`` (nq,), ``v`` (nv,) -> (nv,) [N m]/[N].
        name: Label (default: the function's name).

    Raises:
        ParameterError: If ``fn`` is not callable.
    """

    def __init__(self, fn: Callable[..., Any], *, name: str | None = None) -> None:
        if not callable(fn):
            raise ParameterError(
                f"disturbance: expected a callable (t, q, v) -> tau_ext, got "
                f"{type(fn).__name__}"
            )
        if name is None:
            name = getattr(fn, "__name__", "") or "callable"
            if name == "<lambda>":
                name = "callable"
        super().__init__(name)
        self.fn = fn
        self._shape: tuple[int, ...] = ()

    def bind(self, robot: Robot) -> None:
        """Remember the robot (for the expected output shape)."""
        self._robot = robot
        self._shape = (robot.nv,)

    def _evaluate(self, st: _Stage, t: float) -> np.ndarray | None:
        out = self.fn(t, st.q, st.v)
        arr = out if isinstance(out, np.ndarray) else np.asarray(out, dtype=float)
        if arr.shape != self._shape or not np.isfinite(arr).all():
            arr = as_vector(
                out, st.robot.nv, f"disturbance {self.name!r} output at t = {t} s"
            )
        return arr


def _finite(value: object, name: str) -> float:
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        raise ParameterError(
            f"{name}: expected a number, got {type(value).__name__} {value!r}"
        ) from exc
    if not math.isfinite(x):
        raise ParameterError(f"{name}: expected a finite number, got {value!r}")
    return x


# --------------------------------------------------------------------------- #
# the log
# --------------------------------------------------------------------------- #
_ARRAYS = (
    "t",
    "q",
    "v",
    "tau",
    "tau_ext",
    "x",
    "zbar",
    "zbar_dot",
    "periodic",
    "aperiodic",
    "periodic_command",
    "aperiodic_command",
    "zdd_ref",
    "saturated",
    "rank_deficient",
    "separation_active",
    "joint_saturation",
    "level_scale",
    "bounds_feasible",
    "contact_forces",
    "contacts_in_cone",
    "cop_inside",
    "q_end",
    "v_end",
)
#: Arrays a log of a controller without ``limits`` holds with zero columns and
#: that logs written before they existed lack (:meth:`Log.load` fills them in).
_BOUND_ARRAYS = ("joint_saturation", "level_scale", "bounds_feasible")
#: Arrays a log of a controller without contacts holds with zero columns and that
#: logs written before they existed lack (:meth:`Log.load` fills them in).
_CONTACT_ARRAYS = ("contact_forces", "contacts_in_cone", "cop_inside")
#: Metadata keys of logs written before they existed, and their default.
_LATER_META: dict[str, Any] = {"contact_frames": [], "contact_kinds": []}
_META = (
    "joint_names",
    "joint_units",
    "q_names",
    "q_units",
    "labels",
    "units",
    "level_names",
    "level_slices",
    "separated",
    "dt",
    "record_every",
    "integrator",
    "robot_name",
    "limit_violations",
    "force_frames",
    "t_end",
    "contact_frames",
    "contact_kinds",
)
_TASK_ARRAYS = (
    "x",
    "zbar",
    "zbar_dot",
    "periodic",
    "aperiodic",
    "periodic_command",
    "aperiodic_command",
    "zdd_ref",
)


_NAME_LISTS = (
    "joint_names",
    "joint_units",
    "q_names",
    "q_units",
    "labels",
    "units",
    "level_names",
    "force_names",
    "contact_frames",
    "contact_kinds",
)


def _log_meta(data: dict[str, np.ndarray], name: str) -> dict[str, Any]:
    """The metadata of a saved log, checked key by key and converted."""
    raw = data.get("__meta__")
    if raw is None:
        raise FileFormatError(f"{name}: expected a papc log (.npz), no metadata")
    if raw.shape != () or raw.dtype.kind != "U":
        raise FileFormatError(f"{name}: __meta__: expected a JSON string")
    try:
        meta = json.loads(str(raw))
    except ValueError as exc:
        raise FileFormatError(f"{name}: __meta__: malformed JSON ({exc})") from exc
    if not isinstance(meta, dict):
        raise FileFormatError(f"{name}: __meta__: expected a JSON object")
    for key, default in _LATER_META.items():
        meta.setdefault(key, default)
    missing = [k for k in (*_META, "force_names") if k not in meta]
    if missing:
        raise FileFormatError(f"{name}: __meta__: missing keys {missing}")
    out: dict[str, Any] = {k: meta[k] for k in (*_META, "force_names")}

    def bad(key: str, expected: str) -> FileFormatError:
        return FileFormatError(
            f"{name}: __meta__.{key}: expected {expected}, got {meta[key]!r:.80}"
        )

    for key in _NAME_LISTS:
        value = meta[key]
        if not isinstance(value, list) or not all(isinstance(x, str) for x in value):
            raise bad(key, "a list of strings")
        out[key] = tuple(value)
    slices = meta["level_slices"]
    if not isinstance(slices, list) or not all(
        isinstance(p, list)
        and len(p) == 2
        and all(isinstance(i, int) and not isinstance(i, bool) for i in p)
        for p in slices
    ):
        raise bad("level_slices", "a list of [start, stop] integer pairs")
    out["level_slices"] = tuple(tuple(p) for p in slices)
    sep = meta["separated"]
    if not isinstance(sep, list) or not all(isinstance(x, bool) for x in sep):
        raise bad("separated", "a list of true/false")
    out["separated"] = tuple(sep)
    for key in ("dt", "t_end"):
        if not isinstance(meta[key], (int, float)) or isinstance(meta[key], bool):
            raise bad(key, "a number")
        out[key] = float(meta[key])
    every = meta["record_every"]
    if not isinstance(every, int) or isinstance(every, bool) or every < 1:
        raise bad("record_every", "an integer >= 1")
    for key in ("integrator", "robot_name"):
        if not isinstance(meta[key], str):
            raise bad(key, "a string")
    for key in ("limit_violations", "force_frames"):
        if not isinstance(meta[key], dict):
            raise bad(key, "a JSON object")
    return out


_ABSENT_DTYPES = {
    "joint_saturation": np.int8,
    "level_scale": float,
    "contact_forces": float,
    "contacts_in_cone": bool,
    "cop_inside": bool,
}


def _absent_array(key: str, n: int) -> np.ndarray:
    """The ``key`` array of an ``n``-sample log without joint bounds or contacts."""
    if key == "bounds_feasible":
        return np.ones(n, dtype=bool)
    return np.zeros((n, 0), dtype=_ABSENT_DTYPES[key])


def _check_log_shapes(
    arrays: dict[str, np.ndarray],
    forces: dict[str, np.ndarray],
    mags: dict[str, np.ndarray],
    meta: dict[str, Any],
    name: str,
) -> None:
    """Every saved array against the others and the metadata (one length N)."""
    t = arrays["t"]
    if t.ndim != 1:
        raise FileFormatError(f"{name}: t: expected shape (N,), got {t.shape}")
    n = t.shape[0]
    nq, nv, m = len(meta["q_names"]), len(meta["joint_names"]), len(meta["labels"])
    k = len(meta["level_names"])
    for key, size, want in (
        ("joint_units", nv, "joint_names"),
        ("q_units", nq, "q_names"),
        ("units", m, "labels"),
        ("separated", k, "level_names"),
        ("level_slices", k, "level_names"),
    ):
        if len(meta[key]) != size:
            raise FileFormatError(
                f"{name}: __meta__.{key}: expected {size} entries (as {want}), got "
                f"{len(meta[key])}"
            )
    stop = 0
    for a, b in meta["level_slices"]:
        if a != stop or b < a:
            raise FileFormatError(
                f"{name}: __meta__.level_slices: expected contiguous [start, stop) "
                f"pairs from 0, got {list(meta['level_slices'])}"
            )
        stop = b
    if stop != m:
        raise FileFormatError(
            f"{name}: __meta__.level_slices: expected them to cover the {m} task "
            f"columns, they cover {stop}"
        )
    want: dict[str, tuple[tuple[int, ...], str]] = {
        "q": ((n, nq), "f"),
        "v": ((n, nv), "f"),
        "tau": ((n, nv), "f"),
        "tau_ext": ((n, nv), "f"),
        "saturated": ((n,), "b"),
        "separation_active": ((n,), "b"),
        "rank_deficient": ((n, k), "b"),
        "q_end": ((nq,), "f"),
        "v_end": ((nv,), "f"),
        **{key: ((n, m), "f") for key in _TASK_ARRAYS},
    }
    checks = [(key, arrays[key], *want[key]) for key in want]
    checks += [(f"forces[{f!r}]", a, (n, 3), "f") for f, a in forces.items()]
    checks += [(f"force_magnitude[{f!r}]", a, (n,), "f") for f, a in mags.items()]
    checks.append(("t", t, (n,), "f"))
    for key in _BOUND_ARRAYS:  # present only for a controller with limits
        if key in arrays:
            arr = arrays[key]
            checks.append(
                (key, arr, (n, *arr.shape[1:]), "b" if arr.ndim == 1 else "f")
            )
    ncon = len(meta["contact_frames"])
    if len(meta["contact_kinds"]) != ncon or not set(meta["contact_kinds"]) <= {
        "6d",
        "point",
    }:
        raise FileFormatError(
            f"{name}: __meta__.contact_kinds: expected '6d' or 'point' per contact "
            f"frame ({ncon}), got {list(meta['contact_kinds'])}"
        )
    nfc = sum(6 if kind == "6d" else 3 for kind in meta["contact_kinds"])
    if "contact_forces" in arrays:
        checks.append(("contact_forces", arrays["contact_forces"], (n, nfc), "f"))
    for key in ("contacts_in_cone", "cop_inside"):
        if key in arrays:
            checks.append((key, arrays[key], (n, ncon), "b"))
    for key, arr, shape, kind in checks:
        if arr.shape != shape:
            raise FileFormatError(
                f"{name}: {key}: expected shape {shape} (N = {n} samples of t), got "
                f"{arr.shape}"
            )
        ok = arr.dtype.kind == "b" if kind == "b" else arr.dtype.kind in "fiu"
        if not ok:
            what = "booleans" if kind == "b" else "numbers"
            raise FileFormatError(f"{name}: {key}: expected {what}, got {arr.dtype}")


@dataclass(frozen=True, eq=False)
class LevelLog:
    """One priority level's columns of a :class:`Log` (views, no copies).

    Attributes:
        name: Level label.
        separated: Whether the level separates periodic and aperiodic parts.
        labels: Its task coordinate labels.
        units: Their units.
        t: Sample times [s] (N,).
        x, zbar, zbar_dot, periodic, aperiodic, periodic_command,
            aperiodic_command, zdd_ref: (N, m_i) in the task units ([m], [m/s],
            [m/s^2] for a position task).
        rank_deficient: Rank loss of the level per sample (N,).
    """

    name: str
    separated: bool
    labels: tuple[str, ...]
    units: tuple[str, ...]
    t: np.ndarray
    x: np.ndarray
    zbar: np.ndarray
    zbar_dot: np.ndarray
    periodic: np.ndarray
    aperiodic: np.ndarray
    periodic_command: np.ndarray
    aperiodic_command: np.ndarray
    zdd_ref: np.ndarray
    rank_deficient: np.ndarray


@dataclass(frozen=True, eq=False)
class Log:
    """A simulation's samples (rows) and what they mean.

    Sample ``k`` is the state at ``t[k]`` and what the controller computed from it
    (the torque then held over the step; with a simulation step shorter than the
    control period, the quantities of the last control tick). Disturbance torques
    and forces are those at the start of the step. Task arrays stack the levels'
    coordinates (``level_slices`` say which columns belong to which level).

    Attributes:
        t: Times [s] (N,).
        q: Configurations (N, nq), control coordinates [rad] or [m].
        v: Velocities (N, nv) [rad/s] or [m/s].
        tau: Controller torques (N, nv) [N m] or [N].
        tau_ext: Disturbance torques (N, nv) [N m] or [N].
        x: Task values (N, m).
        zbar: Prioritized coordinates, eq. (31) (N, m).
        zbar_dot: Their velocities, eq. (32) (N, m).
        periodic: Periodic parts (N, m).
        aperiodic: Aperiodic parts (N, m).
        periodic_command: Periodic (or conventional) command values (N, m).
        aperiodic_command: Aperiodic command values (N, m).
        zdd_ref: Commanded prioritized accelerations (N, m).
        saturated: Whether the torque was clipped (N,).
        rank_deficient: Rank loss per level (N, k).
        separation_active: Whether the separated law ran (N,).
        joint_saturation: Per joint, +1 / -1 where ``qdd`` sat on its upper /
            lower joint bound, else 0 (N, nv) int8; (N, 0) when the controller
            has no ``limits``.
        level_scale: Scale factor of each level, then of the null-space term
            (1: fully met, below 1: shrunk by the joint bounds) (N, k + 1);
            (N, 0) without ``limits``.
        bounds_feasible: Whether the tick met every joint bound (N,) (all True
            without ``limits``).
        contact_forces: The contacts' forces [N] and (6-D contacts) moments
            [N m], world-aligned at each contact frame's origin, acting on the
            robot, stacked in ``contact_frames`` order (N, 3 or 6 per contact);
            (N, 0) without contacts.
        contacts_in_cone: Per contact, whether its force lay in its friction
            cone (N, ncon) bool.
        cop_inside: Per contact, whether its centre of pressure lay inside its
            foot (N, ncon) bool (True for point contacts).
        forces: Disturbance name -> world force [N] (N, 3).
        force_magnitude: Disturbance name -> force magnitude [N] (N,).
        joint_names: Control coordinate names (nv,).
        joint_units: Their units, ``"rad"`` or ``"m"``.
        q_names: Configuration entry names (nq,) (``joint_names`` when nq = nv).
        q_units: Their units.
        labels: Task coordinate labels, ``"L<level> <task> <coordinate>"`` (m,).
        units: Task coordinate units (m,).
        level_names: Level labels (k,).
        level_slices: Each level's ``(start, stop)`` columns in the task arrays.
        separated: Whether each level is separated (k,).
        dt: Simulation step [s].
        record_every: Steps between samples (the sample period is
            ``dt * record_every``).
        integrator: ``"euler"`` or ``"rk4"`` (papc's engine), ``"mujoco-euler"``
            or ``"mujoco-implicitfast"`` (MuJoCo's).
        robot_name: The robot's name.
        limit_violations: ``{"position_ticks", "velocity_ticks": int,
            "position", "velocity": {joint: ticks}}``, model joints.
        force_frames: Disturbance name -> the frame its recorded force acts on
            (a push's frame, a ball's first frame), for viewers.
        contact_frames: The contacts' frames (ncon,), empty without contacts.
        contact_kinds: Their kinds, ``"6d"`` or ``"point"`` (ncon,).
        q_end: Configuration after the last step (nq,).
        v_end: Velocity after the last step (nv,).
        t_end: Time after the last step [s].
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    tau_ext: np.ndarray
    x: np.ndarray
    zbar: np.ndarray
    zbar_dot: np.ndarray
    periodic: np.ndarray
    aperiodic: np.ndarray
    periodic_command: np.ndarray
    aperiodic_command: np.ndarray
    zdd_ref: np.ndarray
    saturated: np.ndarray
    rank_deficient: np.ndarray
    separation_active: np.ndarray
    joint_saturation: np.ndarray = field(
        default_factory=lambda: np.zeros((0, 0), dtype=np.int8)
    )
    level_scale: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    bounds_feasible: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    contact_forces: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    contacts_in_cone: np.ndarray = field(
        default_factory=lambda: np.zeros((0, 0), dtype=bool)
    )
    cop_inside: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), dtype=bool))
    forces: dict[str, np.ndarray] = field(default_factory=dict)
    force_magnitude: dict[str, np.ndarray] = field(default_factory=dict)
    joint_names: tuple[str, ...] = ()
    joint_units: tuple[str, ...] = ()
    q_names: tuple[str, ...] = ()
    q_units: tuple[str, ...] = ()
    labels: tuple[str, ...] = ()
    units: tuple[str, ...] = ()
    level_names: tuple[str, ...] = ()
    level_slices: tuple[tuple[int, int], ...] = ()
    separated: tuple[bool, ...] = ()
    dt: float = 0.0
    record_every: int = 1
    integrator: str = "euler"
    robot_name: str = ""
    limit_violations: dict[str, Any] = field(default_factory=dict)
    force_frames: dict[str, str] = field(default_factory=dict)
    q_end: np.ndarray = field(default_factory=lambda: np.zeros(0))
    v_end: np.ndarray = field(default_factory=lambda: np.zeros(0))
    t_end: float = 0.0
    contact_frames: tuple[str, ...] = ()
    contact_kinds: tuple[str, ...] = ()

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def sample_period(self) -> float:
        """Time between samples [s]."""
        return self.dt * self.record_every

    @property
    def bounded(self) -> bool:
        """Whether the controller kept joint bounds (``limits``) in this run."""
        return self.level_scale.ndim == 2 and self.level_scale.shape[1] > 0

    def scaled_episodes(self) -> list[tuple[int, float, float]]:
        """Stretches of samples in which a level was scaled by the joint bounds.

        Returns:
            ``(level, t_start, duration)`` per episode, ``level`` 0-based
            (``k``: the null-space term), ``duration`` [s] counted in samples
            (``sample_period`` each); empty without ``limits``.
        """
        if not self.bounded:
            return []
        out = []
        for i in range(self.level_scale.shape[1]):
            low = np.concatenate(([False], self.level_scale[:, i] < 1.0, [False]))
            edges = np.flatnonzero(np.diff(low.astype(np.int8)))
            for a, b in zip(edges[::2], edges[1::2], strict=True):
                out.append((i, float(self.t[a]), (b - a) * self.sample_period))
        return out

    # --------------------------------------------------------------- views
    def level(self, i: int) -> LevelLog:
        """The columns of priority level ``i`` (0-based) as views.

        Raises:
            ParameterError: If there is no level ``i``.
        """
        k = len(self.level_slices)
        if (
            isinstance(i, bool)
            or not isinstance(i, (int, np.integer))
            or not (-k <= i < k)
        ):
            raise ParameterError(f"level: expected an index in [0, {k}), got {i!r}")
        i = int(i) % k
        a, b = self.level_slices[i]
        cols = {name: getattr(self, name)[:, a:b] for name in _TASK_ARRAYS}
        return LevelLog(
            name=self.level_names[i],
            separated=bool(self.separated[i]),
            labels=tuple(self.labels[a:b]),
            units=tuple(self.units[a:b]),
            t=self.t,
            rank_deficient=self.rank_deficient[:, i],
            **cols,
        )

    def between(self, t0: float, t1: float) -> Log:
        """The samples with ``t0 <= t <= t1`` [s], as a Log of views.

        Raises:
            ParameterError: If a bound is not finite or ``t1 < t0``.
        """
        a_t = _finite(t0, "t0")
        b_t = _finite(t1, "t1")
        if b_t < a_t:
            raise ParameterError(f"t1: expected t1 >= t0 = {a_t} s, got {b_t} s")
        a = int(np.searchsorted(self.t, a_t, side="left"))
        b = int(np.searchsorted(self.t, b_t, side="right"))
        return self._rows(slice(a, b))

    def _rows(self, rows: slice) -> Log:
        arrays = {
            name: getattr(self, name)[rows]
            for name in _ARRAYS
            if name not in ("q_end", "v_end")
        }
        return replace(
            self,
            forces={k: f[rows] for k, f in self.forces.items()},
            force_magnitude={k: f[rows] for k, f in self.force_magnitude.items()},
            **arrays,
        )

    # ------------------------------------------------------------- files
    def _meta(self) -> dict[str, Any]:
        meta: dict[str, Any] = {name: getattr(self, name) for name in _META}
        meta["level_slices"] = [list(s) for s in self.level_slices]
        meta["separated"] = [bool(s) for s in self.separated]
        meta["force_names"] = list(self.forces)
        return meta

    def save(self, path: str | os.PathLike) -> Path:
        """Write the log to a ``.npz`` file (metadata as a JSON string inside).

        The file is written to a temporary name in the same folder and renamed
        once complete: an error or an interrupt leaves an earlier file of that
        name as it was.

        Args:
            path: File path (``.npz`` is appended if missing, as numpy does).

        Returns:
            The path written.

        Raises:
            OutputError: If the file cannot be written (the message names it).
        """
        target = Path(os.fspath(path))
        if target.suffix != ".npz":
            target = target.with_name(target.name + ".npz")
        arrays = {name: np.asarray(getattr(self, name)) for name in _ARRAYS}
        for i, name in enumerate(self.forces):
            arrays[f"force_{i}"] = np.asarray(self.forces[name])
            arrays[f"force_magnitude_{i}"] = np.asarray(self.force_magnitude[name])
        arrays["__meta__"] = np.array(json.dumps(self._meta()))
        with atomic_open(target, "wb") as fh:
            np.savez(fh, **arrays)
        return target

    @classmethod
    def load(cls, path: str | os.PathLike) -> Log:
        """Read a log written by :meth:`save`, checking it first.

        The archive's headers are checked before anything is allocated, then the
        metadata and every array's shape against each other (one length ``N``
        for every per-sample array, widths matching the names and levels).

        Raises:
            FileFormatError: If the file is empty, truncated, corrupt, not a papc
                log, or its arrays and metadata disagree; the message names the
                file and the cause.
            BudgetError: If its arrays would need more memory than the budget.
            OSError: If the file cannot be opened.
        """
        name = os.fspath(path)
        data = read_npz(name)
        meta = _log_meta(data, name)
        arrays = {}
        for key in _ARRAYS:
            if key not in data:
                later = key in _BOUND_ARRAYS or (
                    key in _CONTACT_ARRAYS and not meta["contact_frames"]
                )
                if not later:
                    raise FileFormatError(f"{name}: expected array {key!r}, missing")
                # written before these arrays existed: what a log without joint
                # bounds or contacts holds
                arrays[key] = _absent_array(key, data["t"].shape[0])
                continue
            arrays[key] = data[key]
        names = meta.pop("force_names")
        forces, mags = {}, {}
        for i, n in enumerate(names):
            for key, into in ((f"force_{i}", forces), (f"force_magnitude_{i}", mags)):
                if key not in data:
                    raise FileFormatError(
                        f"{name}: expected array {key!r} (force {n!r}), missing"
                    )
                into[n] = data[key]
        _check_log_shapes(arrays, forces, mags, meta, name)
        try:
            return cls(forces=forces, force_magnitude=mags, **arrays, **meta)
        except TypeError as exc:  # pragma: no cover - _log_meta checked the keys
            raise FileFormatError(f"{name}: not a papc log ({exc})") from exc

    def columns(self) -> tuple[list[str], np.ndarray]:
        """Column headers (each with its unit) and the data as one float matrix.

        Returns:
            ``(headers, data)`` with ``data`` of shape (N, len(headers)); booleans
            are 0/1.
        """
        heads: list[str] = ["t [s]"]
        blocks: list[np.ndarray] = [self.t[:, None]]

        def add(prefix: str, names: Sequence[str], units: Sequence[str], arr):
            heads.extend(
                f"{prefix}[{n}] [{u}]" for n, u in zip(names, units, strict=True)
            )
            blocks.append(np.asarray(arr, dtype=float).reshape(len(self), -1))

        ju = self.joint_units
        add("q", self.q_names, self.q_units, self.q)
        add("v", self.joint_names, [_per_s(u) for u in ju], self.v)
        add("tau", self.joint_names, [_torque_unit(u) for u in ju], self.tau)
        add("tau_ext", self.joint_names, [_torque_unit(u) for u in ju], self.tau_ext)
        lab, un = self.labels, self.units
        add("x", lab, un, self.x)
        add("zbar", lab, un, self.zbar)
        add("zbar_dot", lab, [_per_s(u) for u in un], self.zbar_dot)
        add("periodic", lab, un, self.periodic)
        add("aperiodic", lab, un, self.aperiodic)
        add("periodic_command", lab, un, self.periodic_command)
        add("aperiodic_command", lab, un, self.aperiodic_command)
        add("zdd_ref", lab, [_per_s2(u) for u in un], self.zdd_ref)
        heads.append("saturated [-]")
        blocks.append(self.saturated[:, None].astype(float))
        heads.append("separation_active [-]")
        blocks.append(self.separation_active[:, None].astype(float))
        add(
            "rank_deficient",
            self.level_names,
            ["-"] * len(self.level_names),
            self.rank_deficient,
        )
        if self.bounded:
            ju = ["-"] * len(self.joint_names)
            add("joint_saturation", self.joint_names, ju, self.joint_saturation)
            scaled = (*self.level_names, "null space")
            add("level_scale", scaled, ["-"] * len(scaled), self.level_scale)
            heads.append("bounds_feasible [-]")
            blocks.append(self.bounds_feasible[:, None].astype(float))
        self._contact_columns(heads, blocks)
        for name, f in self.forces.items():
            heads.extend(f"force[{name}] {c} [N]" for c in "xyz")
            blocks.append(np.asarray(f, dtype=float))
            heads.append(f"force_magnitude[{name}] [N]")
            blocks.append(np.asarray(self.force_magnitude[name], dtype=float)[:, None])
        return heads, np.hstack(blocks)

    def _contact_columns(self, heads: list[str], blocks: list[np.ndarray]) -> None:
        """The contacts' columns of :meth:`columns` (none without contacts)."""
        if not self.contact_frames:
            return
        for frame, kind in zip(self.contact_frames, self.contact_kinds, strict=True):
            heads.extend(f"contact_force[{frame}] f{c} [N]" for c in "xyz")
            if kind == "6d":
                heads.extend(f"contact_force[{frame}] m{c} [N m]" for c in "xyz")
        blocks.append(np.asarray(self.contact_forces, dtype=float))
        for key in ("contacts_in_cone", "cop_inside"):
            heads.extend(f"{key}[{frame}] [-]" for frame in self.contact_frames)
            blocks.append(np.asarray(getattr(self, key), dtype=float))

    def to_csv(self, path: str | os.PathLike) -> Path:
        """Write the samples to a CSV file, one header row then one row a sample.

        The header names every column with its unit (``t [s]``, ``q[th1] [rad]``,
        ``tau[z1] [N]``, ``force[push] x [N]``, ...); values are written with
        ``%.17g`` (exact round-trip), booleans as 0/1.

        Written atomically like :meth:`save`.

        Args:
            path: File path.

        Returns:
            The path written.

        Raises:
            OutputError: If the file cannot be written (the message names it).
        """
        heads, data = self.columns()
        with atomic_open(path, "w", newline="", encoding="utf-8") as fh:
            csv.writer(fh).writerow(heads)
            np.savetxt(fh, data, delimiter=",", fmt="%.17g")
        return Path(path)

    def __repr__(self) -> str:
        return (
            f"Log({self.robot_name!r}, samples={len(self)}, "
            f"t=[{self.t[0] if len(self) else 0:.4g}, "
            f"{self.t[-1] if len(self) else 0:.4g}] s, levels={len(self.level_names)})"
        )


def _per_s(u: str) -> str:
    return "1/s" if u in ("", "-") else f"{u}/s"


def _per_s2(u: str) -> str:
    return "1/s^2" if u in ("", "-") else f"{u}/s^2"


def _torque_unit(u: str) -> str:
    return {"rad": "N m", "m": "N"}.get(u, "-")


# --------------------------------------------------------------------------- #
# robot coordinate metadata
# --------------------------------------------------------------------------- #
def _joint_coords(
    model: pin.Model,
) -> tuple[list[str], list[str], list[str], list[str]]:
    """Names and units of the model's q and v entries, in index order."""
    qn = [""] * model.nq
    qu = ["-"] * model.nq
    vn = [""] * model.nv
    vu = ["rad"] * model.nv
    for jid in range(1, model.njoints):
        j = model.joints[jid]
        name = model.names[jid]
        kind = j.shortname()
        if kind in _PRISMATIC:
            q_units = v_units = ["m"] * j.nv
        elif kind == "JointModelFreeFlyer":
            q_units = ["m"] * 3 + ["-"] * 4
            v_units = ["m"] * 3 + ["rad"] * 3
        elif kind == "JointModelPlanar":
            q_units = ["m", "m", "-", "-"]
            v_units = ["m", "m", "rad"]
        elif kind in _VECTOR_JOINTS:
            q_units = v_units = ["rad"] * j.nv
        else:  # unbounded revolute (cos, sin), spherical (quaternion), ...
            q_units = ["-"] * j.nq
            v_units = ["rad"] * j.nv
        for k in range(j.nq):
            qn[j.idx_q + k] = name if j.nq == 1 else f"{name}[{k}]"
            qu[j.idx_q + k] = q_units[k]
        for k in range(j.nv):
            vn[j.idx_v + k] = name if j.nv == 1 else f"{name}[{k}]"
            vu[j.idx_v + k] = v_units[k]
    return qn, qu, vn, vu


def _engine_choice(engine: object) -> tuple[str, Any]:
    """``(engine name, MuJoCo model or None)`` of a Simulator's ``engine``."""
    if isinstance(engine, str) and engine in ("papc", "mujoco"):
        return engine, None
    from .mujoco_engine import MujocoModel

    if isinstance(engine, MujocoModel):
        return "mujoco", engine
    raise ParameterError(
        f"engine: expected 'papc', 'mujoco' or a MujocoModel, got {engine!r}"
    )


def _is_vector_space(robot: Robot) -> bool:
    if robot.actuator_map is not None:
        return True
    model = robot.model
    return model.nq == model.nv and all(
        model.joints[j].shortname() in _VECTOR_JOINTS for j in range(1, model.njoints)
    )


# --------------------------------------------------------------------------- #
# a stand-in for "no controller": zero torque
# --------------------------------------------------------------------------- #
class _ZeroController:
    def __init__(self, robot: Robot, dt: float) -> None:
        self.robot = robot
        self.dt = dt
        self.n = robot.nv
        self.m = 0
        self.levels: tuple = ()
        self.slices: tuple = ()
        self.dims: tuple = ()
        self.labels: tuple = ()
        self._tau = np.zeros(robot.nv)
        self.x = self.zbar = self.zbar_dot = self.periodic = np.zeros(0)
        self.aperiodic = self.zdd_ref = np.zeros(0)
        self.commands = (np.zeros(0), np.zeros(0))
        self.diagnostics: tuple = ()
        self.saturated = False
        self.separation_active = False

    def compute(self, q: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        return self._tau

    def reset(self) -> None:
        pass


# --------------------------------------------------------------------------- #
# the simulator
# --------------------------------------------------------------------------- #
class Simulator:
    """Closed-loop simulation of a controller on a robot (Pinocchio ABA).

    Args:
        robot: The robot (the one the controller was built for).
        controller: The controller, or None for zero torque (passive dynamics;
            ``dt`` is then required).
        dt: Simulation step [s]; default ``controller.dt``. It must be
            ``controller.dt / k`` for an integer ``k >= 1`` (the controller's torque
            is held for ``k`` steps).
        integrator: ``"euler"`` (semi-implicit Euler) or ``"rk4"``.
        gravity: None keeps ``robot.gravity``; True/False switches it. This changes
            the model shared by the controller and the dynamics: the controller's
            ``h = C v + g`` then cancels gravity, so with a controller the closed
            loop is the same either way (up to torque saturation).
        disturbances: :class:`Disturbance` objects or callables
            ``(t, q, v) -> tau_ext`` (control coordinates); names must be unique.
        record_every: Record one sample every this many steps.
        engine: ``"papc"`` (Pinocchio ABA, the integrators above) or ``"mujoco"``
            (:class:`papc.mujoco_engine.MujocoEngine`: MuJoCo's timestep is ``dt``,
            integrator ``"euler"`` or ``"implicitfast"``), or a
            :class:`papc.mujoco_engine.MujocoModel` of the robot (MuJoCo with that
            model: floor, friction, limits as built).

    Attributes:
        robot: The simulated robot.
        controller: The controller (a zero-torque stand-in when None was given).
        dt: Simulation step [s].
        integrator: ``"euler"`` or ``"rk4"``.
        disturbances: The disturbances (callables wrapped in
            :class:`CallableDisturbance`).
        record_every: Steps between recorded samples.
        engine: ``"papc"`` or ``"mujoco"``.
        mujoco: The :class:`papc.mujoco_engine.MujocoEngine` (its ``model`` and
            ``data``) with ``engine="mujoco"``, else None.

    Raises:
        ParameterError: If ``dt``, ``integrator``, ``record_every``, ``engine`` or
            a disturbance is invalid, the controller belongs to another robot, or
            two disturbances share a name.
        ModelError: If MuJoCo cannot build the robot's model.
        FrameNotFound: If a disturbance names a frame the robot does not have.
    """

    def __init__(
        self,
        robot: Robot,
        controller: Controller | None,
        *,
        dt: float | None = None,
        integrator: str = "euler",
        gravity: bool | None = None,
        disturbances: Iterable[Disturbance | Callable[..., Any]] = (),
        record_every: int = 1,
        engine: str | MujocoModel = "papc",
    ) -> None:
        self.robot = robot
        self._run_lock = threading.Lock()
        if controller is None:
            if dt is None:
                raise ParameterError(
                    "dt: expected a step [s] when there is no controller, got None"
                )
            self.dt = positive(dt, "dt")
            self.controller: Any = _ZeroController(robot, self.dt)
            self._substeps = 1
        else:
            if getattr(controller, "robot", robot) is not robot:
                other = controller.robot.name
                which = (
                    f"another Robot object named {other!r} (load the robot once and "
                    "give the same object to both)"
                    if other == robot.name
                    else f"one of {other}"
                )
                raise ParameterError(
                    f"controller: expected a controller of this {robot.name}, "
                    f"got {which}"
                )
            self.controller = controller
            cdt = float(controller.dt)
            self.dt = cdt if dt is None else positive(dt, "dt")
            k = round(cdt / self.dt)
            if k < 1 or abs(k * self.dt - cdt) > 1e-9 * cdt:
                raise ParameterError(
                    f"dt: expected controller.dt / k for an integer k >= 1 "
                    f"(controller.dt = {cdt} s), got {self.dt} s"
                )
            self._substeps = int(k)
        self.engine, mj_model = _engine_choice(engine)
        if integrator not in ("euler", "rk4") and self.engine == "papc":
            raise ParameterError(
                f"integrator: expected 'euler' or 'rk4', got {integrator!r}"
            )
        self.integrator = integrator
        if gravity is not None:
            if not isinstance(gravity, (bool, np.bool_)):
                raise ParameterError(
                    f"gravity: expected None, True or False, got {gravity!r}"
                )
            robot.gravity = bool(gravity)
        if (
            isinstance(record_every, bool)
            or not isinstance(record_every, (int, np.integer))
            or record_every < 1
        ):
            raise ParameterError(
                f"record_every: expected an integer >= 1, got {record_every!r}"
            )
        self.record_every = int(record_every)
        dists: list[Disturbance] = []
        for d in disturbances:
            if isinstance(d, Disturbance):
                dists.append(d)
            elif callable(d):
                dists.append(CallableDisturbance(d))
            else:
                raise ParameterError(
                    "disturbances: expected Disturbance objects or callables "
                    f"(t, q, v) -> tau_ext, got {type(d).__name__}"
                )
        names = [d.name for d in dists]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ParameterError(
                f"disturbances: expected unique names, got duplicates {dup} "
                "(pass name=...)"
            )
        for d in dists:
            d.bind(robot)
        self.disturbances: tuple[Disturbance, ...] = tuple(dists)
        self._setup()
        self.mujoco: Any = None
        if self.engine == "mujoco":
            from .mujoco_engine import MujocoEngine

            self.mujoco = MujocoEngine(self, mj_model)

    # ----------------------------------------------------------- set-up
    def _setup(self) -> None:
        robot = self.robot
        model = robot.model
        n, nq = robot.nv, robot.nq
        S = None if robot.actuator_map is None else np.array(robot.actuator_map.S)
        self._S = S
        self._S_inv = None if S is None else np.linalg.inv(S)
        self._S_invT = None if S is None else np.ascontiguousarray(self._S_inv.T)
        self._vector = _is_vector_space(robot)
        # model-coordinate names, units and limits
        qn, qu, vn, vu = _joint_coords(model)
        self._model_qnames, self._model_vnames = qn, vn
        lo = np.asarray(model.lowerPositionLimit, dtype=float)
        hi = np.asarray(model.upperPositionLimit, dtype=float)
        ok = np.isfinite(lo) & np.isfinite(hi) & (lo < hi)
        ok &= (np.abs(lo) < 1e300) & (np.abs(hi) < 1e300)
        self._qlim_idx = np.flatnonzero(ok)
        self._qlo, self._qhi = lo, hi
        vl = np.asarray(model.velocityLimit, dtype=float)
        vok = np.isfinite(vl) & (vl > 0) & (vl < 1e300)
        self._vlim_idx = np.flatnonzero(vok)
        self._vlim = vl
        # control-coordinate names and units
        if S is None:
            self._joint_units = tuple(vu)
        else:
            units = []
            for k in range(n):
                us = {vu[r] for r in np.flatnonzero(S[:, k])}
                units.append(us.pop() if len(us) == 1 else "-")
            self._joint_units = tuple(units)
        # one name per velocity entry (a free flyer's six: root_joint[0..5])
        self._joint_names = tuple(vn) if S is None else tuple(robot.joint_names)
        if nq == n and S is not None:
            self._q_names, self._q_units = self._joint_names, self._joint_units
        elif nq == n:
            self._q_names, self._q_units = tuple(vn), self._joint_units
        else:
            self._q_names, self._q_units = tuple(qn), tuple(qu)
        # buffers
        self._tau_ext = np.zeros(n)
        self._tau_tot = np.zeros(n)
        self._tau_m = np.zeros(n)
        self._stage = _Stage(robot)
        if self._vector:
            self._build_step_matrix()

    def _build_step_matrix(self) -> None:
        """The semi-implicit Euler step of a vector-space robot as one product.

        ``Z = G Y`` with ``Y = [q; v; qdd_model; 1]`` gives
        ``Z = [q'; v'; q_model'; v_model'; margins]``: the next state
        (``v' = v + dt S^-1 qdd_model``, ``q' = q + dt v'``), the same in model
        coordinates, and margins ``<= 0`` while every limited joint is within its
        position and velocity limits and the state is finite (two rows
        ``+-sum(q', v') - 1e100``; NaN propagates). ``H`` maps ``[q; v; 1]`` to
        ``Z`` for the initial state.
        """
        n = self.robot.nv
        dt = self.dt
        eye = np.eye(n)
        S = eye if self._S is None else self._S
        S_inv = eye if self._S_inv is None else self._S_inv
        nx = 2 * n
        qi, vi = self._qlim_idx, self._vlim_idx
        rows = 2 * nx + 2 * len(qi) + 2 * len(vi) + 2
        H = np.zeros((rows, nx + 1))
        H[:nx, :nx] = np.eye(nx)
        H[nx : nx + n, :n] = S
        H[nx + n : 2 * nx, n:nx] = S
        r = 2 * nx
        for i in qi:  # q_model_i - hi_i <= 0 and lo_i - q_model_i <= 0
            H[r, :n] = S[i]
            H[r, -1] = -self._qhi[i]
            H[r + 1, :n] = -S[i]
            H[r + 1, -1] = self._qlo[i]
            r += 2
        for i in vi:  # |v_model_i| - vlim_i <= 0
            H[r, n:nx] = S[i]
            H[r, -1] = -self._vlim[i]
            H[r + 1, n:nx] = -S[i]
            H[r + 1, -1] = -self._vlim[i]
            r += 2
        H[r, :nx] = 1.0
        H[r, -1] = -_HUGE
        H[r + 1, :nx] = -1.0
        H[r + 1, -1] = -_HUGE
        # Phi: [q; v; a_model; 1] -> [q'; v'; 1]
        Phi = np.zeros((nx + 1, 3 * n + 1))
        Phi[:n, :n] = eye
        Phi[:n, n:nx] = dt * eye
        Phi[:n, nx : 3 * n] = dt * dt * S_inv
        Phi[n:nx, n:nx] = eye
        Phi[n:nx, nx : 3 * n] = dt * S_inv
        Phi[nx, -1] = 1.0
        self._H = H
        self._G = np.ascontiguousarray(H @ Phi)

    # ----------------------------------------------------------- dynamics
    def _disturb(self, t: float) -> np.ndarray | None:
        """Sum of the disturbances at the stage set on ``self._stage``."""
        total = None
        for d in self.disturbances:
            tau = d._evaluate(self._stage, t)
            if tau is not None:
                if total is None:
                    total = self._tau_ext
                    total[:] = tau
                else:
                    total += tau
        return total

    def _accel_model(
        self, qm: np.ndarray, vm: np.ndarray, tau: np.ndarray
    ) -> np.ndarray:
        """ABA in model coordinates with a control-coordinate torque."""
        if self._S_invT is not None:
            tau = np.dot(self._S_invT, tau, out=self._tau_m)
        return pin.aba(self.robot.model, self.robot.data_sim, qm, vm, tau)

    def acceleration(
        self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, t: float = 0.0
    ) -> np.ndarray:
        """Joint accelerations (control coordinates) under ``tau`` and disturbances.

        The disturbances are evaluated at ``(t, q, v)``.

        Args:
            q: Configuration (nq,).
            v: Velocity (nv,).
            tau: Controller torque (nv,) [N m]/[N].
            t: Time [s] (for the disturbances).

        Raises:
            ShapeError: If a vector has the wrong shape.
            NonFiniteError: If a vector is not finite.
        """
        q, v = self.robot.check_state(q, v)
        tau = as_vector(tau, self.robot.nv, "tau")
        return self._accel(q, v, tau, float(t)).copy()

    def _accel(
        self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, t: float
    ) -> np.ndarray:
        qm, vm = self.robot.to_model(q, v)
        self._stage.set(q, v, qm, vm)
        ext = self._disturb(t) if self.disturbances else None
        if ext is not None:
            tau = np.add(tau, ext, out=self._tau_tot)
        a = self._accel_model(qm, vm, tau)
        return a if self._S_inv is None else self._S_inv @ a

    # ----------------------------------------------------------- run
    def run(
        self,
        q0: object,
        v0: object,
        t0: float,
        t1: float,
        *,
        progress: bool | ProgressBar | None = None,
        reset: bool = True,
    ) -> Log:
        """Simulate from ``(q0, v0)`` at ``t0`` to ``t1`` and return the log.

        The number of steps is ``round((t1 - t0) / dt)``; step ``i`` starts at
        ``t0 + i dt``. Samples are the state at the start of every
        ``record_every``-th step and the controller's quantities computed from it.
        Joint limits (model coordinates, finite limits only) are counted at every
        simulated state and warned about once.

        Args:
            q0: Initial configuration (nq,), control coordinates.
            v0: Initial velocity (nv,).
            t0: Start time [s] (may be negative).
            t1: End time [s], > ``t0``.
            progress: Show a tqdm progress bar (None: only if stderr is a TTY),
                or drive the caller's :class:`ProgressBar` (reset to the number
                of steps, updated, closed).
            reset: Call ``controller.reset()`` first (a fresh episode); False
                continues the controller's state (eq. (31) integral, PASFs).

        Returns:
            The :class:`Log`.

        Raises:
            ShapeError: If ``q0`` or ``v0`` has the wrong shape.
            NonFiniteError: If ``q0`` or ``v0`` is not finite, or a callable
                disturbance returns non-finite values.
            ParameterError: If ``t0``/``t1`` are not finite, ``t1 <= t0`` or the
                span rounds to no step.
            BudgetError: If the log would need more memory than the budget
                (:meth:`check_budget`).
            SimulationDiverged: If the state becomes non-finite (the exception
                carries the time and the samples recorded so far).
            ConcurrencyError: If another thread is running this simulator.
        """
        if not self._run_lock.acquire(blocking=False):
            raise ConcurrencyError(
                "Simulator: run() called from two threads at once; expected one "
                "thread per simulator (build one simulator and controller per "
                "thread)"
            )
        try:
            return self._run(q0, v0, t0, t1, progress, reset)
        finally:
            self._run_lock.release()

    def _run(self, q0, v0, t0, t1, progress, reset) -> Log:
        robot = self.robot
        q = as_vector(q0, robot.nq, "q0").copy()
        v = as_vector(v0, robot.nv, "v0").copy()
        t0 = _finite(t0, "t0")
        t1 = _finite(t1, "t1")
        if t1 <= t0:
            raise ParameterError(f"t1: expected t1 > t0 = {t0} s, got {t1} s")
        self.check_budget(t0, t1)
        nsteps = round((t1 - t0) / self.dt)
        if nsteps < 1:
            raise ParameterError(
                f"t1: expected t1 - t0 to span at least one step (dt = {self.dt} s), "
                f"got {t1 - t0} s"
            )
        if reset:
            self.controller.reset()
        rec = _Recorder(self, nsteps)
        self._lim_pos = np.zeros(robot.model.nq, dtype=np.int64)
        self._lim_vel = np.zeros(robot.model.nv, dtype=np.int64)
        self._lim_ticks = [0, 0]
        self._lim_warned = False
        if progress is None:
            isatty = getattr(sys.stderr, "isatty", None)
            show = bool(isatty()) if callable(isatty) else False
        else:
            show = bool(progress)
        bar = None
        if hasattr(progress, "update"):
            bar = progress
            bar.reset(total=nsteps)
        elif show:
            from tqdm import tqdm

            bar = tqdm(total=nsteps, unit="step", desc=f"simulating {robot.name}")
        # overflow on the way to a divergence is reported as SimulationDiverged
        try:
            with np.errstate(over="ignore", invalid="ignore"):
                if self.mujoco is not None:
                    hooks = self._engine_hooks(rec, bar)
                    q, v, t_end = self.mujoco.run(q, v, t0, nsteps, hooks)
                else:
                    fast = self._vector and self.integrator == "euler"
                    loop = self._run_euler_linear if fast else self._run_general
                    q, v, t_end = loop(q, v, t0, nsteps, rec, bar)
        finally:
            if bar is not None:
                bar.close()
        return rec.log(rec.count, q, v, t_end, self._limit_summary())

    def _engine_hooks(self, rec: _Recorder, bar) -> Any:
        """What another engine's loop needs of this simulator (one run)."""
        from .mujoco_engine import EngineHooks

        stage = self._stage
        return EngineHooks(
            record=rec.record,
            check=lambda q, v, t: self._check_general(q, v, t, rec),
            chunks=lambda nsteps: self._chunks(nsteps, bar),
            stage=stage.set,
            evaluate=lambda d, t: d._evaluate(stage, t),
            log=lambda t: rec.log(rec.count, None, None, t, self._limit_summary()),
            substeps=self._substeps,
            limits=self._counted_limits(),
        )

    def _counted_limits(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Model-coordinate ``(lower, upper, |velocity|)`` limits that are counted.

        The others are infinite, so a state within all three counts nothing.
        """
        lo = np.full(self.robot.model.nq, -np.inf)
        hi = np.full(self.robot.model.nq, np.inf)
        vl = np.full(self.robot.model.nv, np.inf)
        qi, vi = self._qlim_idx, self._vlim_idx
        lo[qi], hi[qi], vl[vi] = self._qlo[qi], self._qhi[qi], self._vlim[vi]
        return lo, hi, vl

    def check_budget(self, t0: float, t1: float) -> None:
        """Refuse a run from ``t0`` to ``t1`` [s] whose log would not fit in memory.

        :meth:`run` calls it before allocating; a scenario calls it when loaded.

        Raises:
            BudgetError: Naming the samples, columns and bytes (see
                :func:`papc._checks.check_budget`).
        """
        span = float(t1) - float(t0)
        steps = span / self.dt
        rows = math.ceil(steps / self.record_every) if math.isfinite(steps) else steps
        cols = sum(w for _, w in _Recorder.widths(self))
        per_row = 8 * cols + 2 + len(self.controller.levels)  # floats, then flags
        check_budget(
            float(rows) * per_row,
            f"simulation log: t1 - t0 = {span:g} s at dt = {self.dt:g} s with "
            f"record_every = {self.record_every}: {float(rows):.3g} samples x "
            f"{cols} columns",
            "shorten t1 - t0, raise record_every (or [simulation] record_every) or "
            "raise dt",
        )

    def _chunks(self, nsteps: int, bar) -> Iterable[tuple[int, int]]:
        size = nsteps if bar is None else max(1, nsteps // 200)
        for a in range(0, nsteps, size):
            b = min(nsteps, a + size)
            yield a, b
            if bar is not None:
                bar.update(b - a)

    def _run_euler_linear(self, q, v, t0, nsteps, rec, bar):
        robot = self.robot
        model, data = robot.model, robot.data_sim
        n = robot.nv
        nx = 2 * n
        G, H = self._G, self._H
        Z = [np.zeros(G.shape[0]), np.zeros(G.shape[0])]
        x0 = np.concatenate([q, v, [1.0]])
        np.dot(H, x0, out=Z[0])
        views = [
            (z[:n], z[n:nx], z[nx : nx + n], z[nx + n : 2 * nx], z[2 * nx :]) for z in Z
        ]
        if not views[0][4].max() <= 0.0:
            self._margins_exceeded(Z[0], t0, rec)
        Y = np.zeros(3 * n + 1)
        Y[-1] = 1.0
        Yx, Ya = Y[:nx], Y[nx : 3 * n]
        S_invT, tau_m, tau_tot = self._S_invT, self._tau_m, self._tau_tot
        dists = bool(self.disturbances)
        stage = self._stage
        disturb = self._disturb
        compute = self.controller.compute
        aba = pin.aba
        dot = np.dot
        sub = self._substeps
        every = self.record_every
        dt = self.dt
        record = rec.record
        cur = 0
        tau = None
        for a, b in self._chunks(nsteps, bar):
            for i in range(a, b):
                t = t0 + i * dt
                qc, vc, qm, vm, _ = views[cur]
                if i % sub == 0:
                    tau = compute(qc, vc, t)
                tt = tau
                ext = None
                if dists:
                    stage.set(qc, vc, qm, vm)
                    ext = disturb(t)
                    if ext is not None:
                        tt = np.add(tau, ext, out=tau_tot)
                if S_invT is not None:
                    tt = dot(S_invT, tt, out=tau_m)
                acc = aba(model, data, qm, vm, tt)
                if i % every == 0:
                    record(t, qc, vc, tau, ext)
                Yx[:] = Z[cur][:nx]
                Ya[:] = acc
                cur ^= 1
                zn = Z[cur]
                dot(G, Y, out=zn)
                if not views[cur][4].max() <= 0.0:
                    self._margins_exceeded(zn, t + dt, rec)
        t_end = t0 + nsteps * dt
        return Z[cur][:n].copy(), Z[cur][n:nx].copy(), t_end

    def _margins_exceeded(self, z: np.ndarray, t: float, rec: _Recorder) -> None:
        """Slow path of the linear Euler loop: divergence or a limit reached."""
        n = self.robot.nv
        nx = 2 * n
        if not abs(float(z[:nx].sum())) <= _HUGE:
            self._diverged(z[:n], z[n:nx], t, rec)
        self._count_limits(z[nx : nx + n], z[nx + n : 2 * nx], t)

    def _diverged(self, q, v, t, rec) -> None:
        q = np.asarray(q)
        bad_q = not (np.all(np.isfinite(q)) and np.abs(q).sum() <= _HUGE)
        what, val = ("q", q) if bad_q else ("v", np.asarray(v))
        raise SimulationDiverged(
            f"simulation diverged at t = {t:.6g} s: {what}: expected finite values "
            f"(|sum| <= {_HUGE:.0e}), got {val.tolist()}; reduce dt, the gains or "
            "the disturbance, or use integrator='rk4'",
            t=t,
            log=rec.log(rec.count, None, None, t, self._limit_summary()),
        )

    def _count_limits(self, qm: np.ndarray, vm: np.ndarray, t: float) -> None:
        qi, vi = self._qlim_idx, self._vlim_idx
        pos = np.zeros(len(qm), dtype=bool)
        pos[qi] = (qm[qi] < self._qlo[qi]) | (qm[qi] > self._qhi[qi])
        vel = np.zeros(len(vm), dtype=bool)
        vel[vi] = np.abs(vm[vi]) > self._vlim[vi]
        if not (pos.any() or vel.any()):
            return
        self._lim_pos += pos
        self._lim_vel += vel
        self._lim_ticks[0] += int(pos.any())
        self._lim_ticks[1] += int(vel.any())
        if not self._lim_warned:
            self._lim_warned = True
            parts = []
            for i in np.flatnonzero(pos):
                parts.append(
                    f"{self._model_qnames[i]} q = {qm[i]:.4g} outside "
                    f"[{self._qlo[i]:.4g}, {self._qhi[i]:.4g}]"
                )
            for i in np.flatnonzero(vel):
                parts.append(
                    f"{self._model_vnames[i]} |v| = {abs(vm[i]):.4g} > "
                    f"{self._vlim[i]:.4g}"
                )
            warnings.warn(
                f"t = {t:.4f} s: {self.robot.name}: joint limit reached "
                f"(model joints): {'; '.join(parts)}; counted in "
                "log.limit_violations (warned once per run)",
                LimitWarning,
                stacklevel=5,
            )

    def _limit_summary(self) -> dict[str, Any]:
        return {
            "position_ticks": int(self._lim_ticks[0]),
            "velocity_ticks": int(self._lim_ticks[1]),
            "position": {
                self._model_qnames[i]: int(c) for i, c in enumerate(self._lim_pos) if c
            },
            "velocity": {
                self._model_vnames[i]: int(c) for i, c in enumerate(self._lim_vel) if c
            },
        }

    def _check_general(self, q, v, t, rec) -> None:
        s = float(q @ q) + float(v @ v)
        if not s <= _HUGE * _HUGE:
            self._diverged(q, v, t, rec)
        qm, vm = self.robot.to_model(q, v)
        self._count_limits(qm, vm, t)

    def _run_general(self, q, v, t0, nsteps, rec, bar):
        robot = self.robot
        integrate = robot.integrate
        compute = self.controller.compute
        accel = self._accel
        dt = self.dt
        h2 = 0.5 * dt
        rk4 = self.integrator == "rk4"
        sub = self._substeps
        every = self.record_every
        ext_buf = self._tau_ext
        self._check_general(q, v, t0, rec)
        tau = None
        for a, b in self._chunks(nsteps, bar):
            for i in range(a, b):
                t = t0 + i * dt
                if i % sub == 0:
                    tau = compute(q, v, t).copy()
                ext_buf.fill(0.0)
                k1 = accel(q, v, tau, t)
                if i % every == 0:
                    rec.record(t, q, v, tau, ext_buf if self.disturbances else None)
                if rk4:
                    k1 = k1.copy()
                    v2 = v + h2 * k1
                    k2 = accel(integrate(q, h2 * v), v2, tau, t + h2).copy()
                    v3 = v + h2 * k2
                    k3 = accel(integrate(q, h2 * v2), v3, tau, t + h2).copy()
                    v4 = v + dt * k3
                    k4 = accel(integrate(q, dt * v3), v4, tau, t + dt)
                    q = integrate(q, (dt / 6.0) * (v + 2.0 * (v2 + v3) + v4))
                    v = v + (dt / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
                else:
                    v = v + dt * k1
                    q = integrate(q, dt * v)
                self._check_general(q, v, t + dt, rec)
        return q, v, t0 + nsteps * dt


class _Recorder:
    """Preallocated sample storage: one float matrix, filled row by row."""

    def __init__(self, sim: Simulator, nsteps: int) -> None:
        self.sim = sim
        robot, ctrl = sim.robot, sim.controller
        n, nd = robot.nv, len(sim.disturbances)
        self.k = len(ctrl.levels)
        self.rows = (nsteps + sim.record_every - 1) // sim.record_every
        widths = self.widths(sim)
        self.cols: dict[str, slice] = {}
        o = 0
        for name, w in widths:
            self.cols[name] = slice(o, o + w)
            o += w
        self.B = np.zeros((self.rows, o))
        self.sat = np.zeros(self.rows, dtype=bool)
        self.sep = np.zeros(self.rows, dtype=bool)
        self.rank = np.zeros((self.rows, self.k), dtype=bool)
        self.bounded = getattr(ctrl, "limits", None) is not None
        nb, ks = (n, self.k + 1) if self.bounded else (0, 0)
        self.joint_sat = np.zeros((self.rows, nb), dtype=np.int8)
        self.scale = np.ones((self.rows, ks))
        self.feasible = np.ones(self.rows, dtype=bool)
        spec = getattr(ctrl, "contacts", None)
        contacts = () if spec is None else tuple(spec.contacts)
        self.contact_frames = tuple(c.frame for c in contacts)
        self.contact_kinds = tuple(c.kind for c in contacts)
        nfc = sum(c.dim for c in contacts)
        self.cforce = np.zeros((self.rows, nfc))
        self.cone = np.ones((self.rows, len(contacts)), dtype=bool)
        self.cop = np.ones((self.rows, len(contacts)), dtype=bool)
        self.count = 0
        self._t = np.zeros(1)
        self._zeros = np.zeros(n)
        self._fmag = np.zeros(nd)
        self._forces = [d.force for d in sim.disturbances]
        self._dists = sim.disturbances
        self._ctrl = ctrl

    @staticmethod
    def widths(sim: Simulator) -> list[tuple[str, int]]:
        """The float columns of a row: ``(name, width)`` in order."""
        n, nq, m = sim.robot.nv, sim.robot.nq, sim.controller.m
        nd = len(sim.disturbances)
        widths = [("t", 1), ("q", nq), ("v", n), ("tau", n), ("tau_ext", n)]
        widths += [(name, m) for name in _TASK_ARRAYS]
        widths += [(f"force_{i}", 3) for i in range(nd)]
        widths += [("force_magnitude", nd)]
        return widths

    def record(self, t, q, v, tau, ext) -> None:
        c = self._ctrl
        k = self.count
        self._t[0] = t
        for j, d in enumerate(self._dists):
            self._fmag[j] = d.magnitude
        pc, ac = c.commands
        np.concatenate(
            [
                self._t,
                q,
                v,
                tau,
                self._zeros if ext is None else ext,
                c.x,
                c.zbar,
                c.zbar_dot,
                c.periodic,
                c.aperiodic,
                pc,
                ac,
                c.zdd_ref,
                *self._forces,
                self._fmag,
            ],
            out=self.B[k],
        )
        self.sat[k] = c.saturated
        self.sep[k] = c.separation_active
        if self.k:
            self.rank[k] = c.rank_deficient
        if self.bounded:
            self.joint_sat[k] = c.joint_saturation
            self.scale[k] = c.level_scale
            self.feasible[k] = c.bounds_feasible
        if self.contact_frames:
            self.cforce[k] = c.contact_forces
            self.cone[k] = c.contacts_in_cone
            self.cop[k] = c.cop_inside
        self.count = k + 1

    def log(self, count, q_end, v_end, t_end, limits) -> Log:
        sim, robot, ctrl = self.sim, self.sim.robot, self.sim.controller
        B = self.B[:count]
        col = self.cols
        arrays = {name: B[:, col[name]] for name in ("q", "v", "tau", "tau_ext")}
        arrays.update({name: B[:, col[name]] for name in _TASK_ARRAYS})
        mags = B[:, col["force_magnitude"]]
        forces = {
            d.name: B[:, col[f"force_{i}"]] for i, d in enumerate(sim.disturbances)
        }
        force_mag = {d.name: mags[:, i] for i, d in enumerate(sim.disturbances)}
        labels, units = [], []
        for i, lv in enumerate(ctrl.levels):
            for task in lv.tasks:
                tl = tuple(task.labels)
                tu = tuple(getattr(task, "units", ()) or ())
                if len(tu) != len(tl):
                    tu = ("-",) * len(tl)
                labels.extend(f"L{i + 1} {task.name} {lab}" for lab in tl)
                units.extend(tu)
        nan_n = np.full(robot.nq, np.nan)
        return Log(
            t=B[:, 0],
            saturated=self.sat[:count],
            rank_deficient=self.rank[:count],
            separation_active=self.sep[:count],
            joint_saturation=self.joint_sat[:count],
            level_scale=self.scale[:count],
            bounds_feasible=self.feasible[:count],
            contact_forces=self.cforce[:count],
            contacts_in_cone=self.cone[:count],
            cop_inside=self.cop[:count],
            contact_frames=self.contact_frames,
            contact_kinds=self.contact_kinds,
            forces=forces,
            force_magnitude=force_mag,
            joint_names=sim._joint_names,
            joint_units=sim._joint_units,
            q_names=tuple(sim._q_names),
            q_units=tuple(sim._q_units),
            labels=tuple(labels),
            units=tuple(units),
            level_names=tuple(lv.name for lv in ctrl.levels),
            level_slices=tuple((int(s.start), int(s.stop)) for s in ctrl.slices),
            separated=tuple(bool(lv.separated) for lv in ctrl.levels),
            dt=float(sim.dt),
            record_every=sim.record_every,
            integrator=sim.integrator
            if sim.engine == "papc"
            else f"{sim.engine}-{sim.integrator}",
            robot_name=robot.name,
            limit_violations=limits,
            force_frames={
                d.name: str(getattr(d, "frame", None) or getattr(d, "frame_a", ""))
                for d in sim.disturbances
                if getattr(d, "frame", None) or getattr(d, "frame_a", None)
            },
            q_end=nan_n if q_end is None else np.asarray(q_end, dtype=float),
            v_end=np.full(robot.nv, np.nan)
            if v_end is None
            else np.asarray(v_end, dtype=float),
            t_end=float(t_end),
            **arrays,
        )
