"""Centre of mass of the whole robot in the world [m], and its compiled fill.

Plan entry (see :mod:`papc.tasks._compiled`): ``[code, row, axes]`` (packed by
:func:`~papc.tasks.base.pack_axes`).
The fill reads the linear rows of the centroidal map ``A_g``, of its time
variation and the centre of mass, which the plan asks the caller for
(``uses_com``). The tick computes those itself with :func:`linear_momentum_map`
from the joint Jacobians it already has and the model's inertias
(:func:`com_joint_table` gives the joints' layout), in place of Pinocchio's
``computeCentroidalMapTimeVariation``: a second kinematic pass, the largest
call of a floating robot's tick.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from .._jit import jit
from ._so3 import axes_count, axis_at, div, inline_jit
from .base import BuiltinTask, pack_axes, parse_axes

if TYPE_CHECKING:
    from ..robot import Robot
    from ._compiled import PlanBuilder

__all__ = [
    "CenterOfMass",
    "com_joint_table",
    "fill_rows",
    "linear_momentum_map",
]


def com_joint_table(model: pin.Model) -> np.ndarray | None:
    """The joint table of :func:`linear_momentum_map` for ``model``.

    Args:
        model: A Pinocchio model.

    Returns:
        int64 (njoints, 4), per joint: parent joint, row of its placement in
        ``data.oMf`` (its joint frame), first velocity index, nv (row 0, the
        universe, unused); or None when a joint has no joint frame (a model not
        built by Pinocchio's parsers): the tick then asks Pinocchio for the
        centroidal map.
    """
    nj = model.njoints
    joints = np.zeros((nj, 4), dtype=np.int64)
    frame_of = {}
    for f, frame in enumerate(model.frames):
        if frame.type == pin.FrameType.JOINT and frame.parentJoint not in frame_of:
            if frame.placement.isIdentity():
                frame_of[frame.parentJoint] = f
    for i in range(1, nj):
        if i not in frame_of:
            return None
        joint = model.joints[i]
        joints[i] = (model.parents[i], frame_of[i], joint.idx_v, joint.nv)
    return joints


@jit
def linear_momentum_map(
    oMf, J, dJ, v, joints, bodies, work, Ag, dAg, com
):  # pragma: no cover - compiled
    """The linear rows of ``A_g`` and ``dA_g/dt`` and the centre of mass.

    From the joint Jacobians in the world frame (``data.J``, ``data.dJ`` after
    ``computeJointJacobiansTimeVariation``) and the joint placements: with
    ``p_i`` the world centre of body ``i``, ``M_j`` and ``s_j = sum m_i p_i``
    the mass and first moment of the subtree of joint ``j``, a velocity column
    ``c`` of joint ``j`` has ``A_g[:3, c] = M_j J_lin_c - s_j x J_ang_c`` and
    ``dA_g[:3, c] = M_j dJ_lin_c - ds_j/dt x J_ang_c - s_j x dJ_ang_c``, where
    ``ds_j/dt = sum m_i (v_i + w_i x p_i)`` over the subtree (``(v_i, w_i)``
    body ``i``'s spatial velocity in the world frame, accumulated from the
    root). The same quantities as Pinocchio's
    ``computeCentroidalMapTimeVariation`` (its rows 0-2, ``data.com[0]``;
    tests: within 1e-15 relative on five robots) without its second kinematic
    pass.

    Args:
        oMf: (nframes, 12) frame placements (column-major rotation, then the
            translation).
        J: (6, mv) joint Jacobians, world frame (linear rows first).
        dJ: (6, mv) their time variation.
        v: (mv,) the model's velocity.
        joints: int64 (nj, 4) from :func:`com_joint_table`.
        bodies: (nj, >= 4) per joint: mass [kg], centre in the joint frame [m]
            in columns 0-3 (the tick passes :attr:`papc.Robot.inertias`, read
            live).
        work: (nj, 13) work: subtree mass, ``s``, ``ds/dt``, spatial velocity;
            row 0 holds the totals (``work[0, 0]`` the total mass [kg], the
            universe's body excluded as in Pinocchio's ``computeTotalMass``).
        Ag: (>= 3, mv) out: rows 0-2 [kg].
        dAg: (>= 3, mv) out: rows 0-2 [kg/s].
        com: (3,) out: the centre of mass [m].
    """
    nj = joints.shape[0]
    for a in range(13):
        work[0, a] = 0.0
    for i in range(1, nj):
        par = joints[i, 0]
        src = oMf[joints[i, 1]]
        m = bodies[i, 0]
        ov = work[i, 7:13]
        for a in range(6):
            ov[a] = work[par, 7 + a] if par > 0 else 0.0
        c0 = joints[i, 2]
        for c in range(c0, c0 + joints[i, 3]):
            for a in range(6):
                ov[a] += J[a, c] * v[c]
        p0 = (
            src[9]
            + src[0] * bodies[i, 1]
            + src[3] * bodies[i, 2]
            + src[6] * bodies[i, 3]
        )
        p1 = (
            src[10]
            + src[1] * bodies[i, 1]
            + src[4] * bodies[i, 2]
            + src[7] * bodies[i, 3]
        )
        p2 = (
            src[11]
            + src[2] * bodies[i, 1]
            + src[5] * bodies[i, 2]
            + src[8] * bodies[i, 3]
        )
        work[i, 0] = m
        work[i, 1] = m * p0
        work[i, 2] = m * p1
        work[i, 3] = m * p2
        work[i, 4] = m * (ov[0] + ov[4] * p2 - ov[5] * p1)
        work[i, 5] = m * (ov[1] + ov[5] * p0 - ov[3] * p2)
        work[i, 6] = m * (ov[2] + ov[3] * p1 - ov[4] * p0)
    for i in range(nj - 1, 0, -1):  # subtree sums; parents come first
        par = joints[i, 0]
        for a in range(7):
            work[par, a] += work[i, a]
    for i in range(1, nj):
        mj = work[i, 0]
        s0, s1, s2 = work[i, 1], work[i, 2], work[i, 3]
        d0, d1, d2 = work[i, 4], work[i, 5], work[i, 6]
        c0 = joints[i, 2]
        for c in range(c0, c0 + joints[i, 3]):
            w0, w1, w2 = J[3, c], J[4, c], J[5, c]
            u0, u1, u2 = dJ[3, c], dJ[4, c], dJ[5, c]
            Ag[0, c] = mj * J[0, c] - (s1 * w2 - s2 * w1)
            Ag[1, c] = mj * J[1, c] - (s2 * w0 - s0 * w2)
            Ag[2, c] = mj * J[2, c] - (s0 * w1 - s1 * w0)
            dAg[0, c] = mj * dJ[0, c] - (d1 * w2 - d2 * w1) - (s1 * u2 - s2 * u1)
            dAg[1, c] = mj * dJ[1, c] - (d2 * w0 - d0 * w2) - (s2 * u0 - s0 * u2)
            dAg[2, c] = mj * dJ[2, c] - (d0 * w1 - d1 * w0) - (s0 * u1 - s1 * u0)
    total = work[0, 0]
    for a in range(3):
        com[a] = work[0, 1 + a] / total if total > 0.0 else 0.0


@inline_jit
def fill_rows(
    e, rows, refs, H, J6, dJ6, q, v, X, J, Jd, S, mapped, Ag, dAg, com, mass
):  # pragma: no cover - compiled
    """The rows of plan entry ``e``: ``x = c``, ``J = A_g[:3] S / m``, ``dA_g``.

    ``S`` maps control to model velocities when ``mapped``; ``mass`` [kg].
    """
    n = J.shape[1]
    nvm = Ag.shape[1]
    inv = div(1.0, mass)
    axes = rows[e, 2]
    for k in range(axes_count(axes)):
        ax = axis_at(axes, k)
        r = rows[e, 1] + k
        X[r] = com[ax]
        for c in range(n):
            if mapped:
                sj = 0.0
                sd = 0.0
                for j in range(nvm):
                    sj += Ag[ax, j] * S[j, c]
                    sd += dAg[ax, j] * S[j, c]
            else:
                sj = Ag[ax, c]
                sd = dAg[ax, c]
            J[r, c] = sj * inv
            Jd[r, c] = sd * inv


class CenterOfMass(BuiltinTask):
    """World position of the robot's centre of mass [m], the components in ``axes``.

    The Jacobian and its time derivative are those of Pinocchio's centroidal
    map (``J_com = A_g[:3] / m``, ``dJ_com/dt = dA_g[:3]/dt / m``, ``m`` the
    total mass [kg]); binding asks the robot to compute them in its pass
    (:meth:`~papc.Robot.require_com`), and the compiled tick computes them from
    the joint Jacobians it already has (:func:`linear_momentum_map`).

    Args:
        axes: Which components to control (default ``"xyz"``).
        robot: Bind at once to this robot.
        name: Label.

    Attributes:
        axes: The selected components, sorted indices.

    Raises:
        ParameterError: If ``axes`` is invalid.
    """

    def __init__(
        self, *, axes: str = "xyz", robot: Robot | None = None, name: str | None = None
    ) -> None:
        super().__init__(name or "center of mass")
        self.axes = parse_axes(axes)
        self.dim = len(self.axes)
        self.labels = tuple("xyz"[i] for i in self.axes)
        self.units = ("m",) * self.dim
        if robot is not None:
            self.bind(robot)

    def _bind(self, robot: Robot) -> None:
        robot.require_com()

    def plan_rows(self, plan: PlanBuilder, row: int) -> None:
        """Add the task's plan entry (layout in the module docstring)."""
        plan.use_com()
        plan.add(self, row, pack_axes(self.axes))
