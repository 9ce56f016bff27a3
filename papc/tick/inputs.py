"""Tick stage 1: the robot's inputs and dynamics in control coordinates.

A :class:`papc.robot.Robot` keeps its per-tick buffers in one float64 array,
laid out by :func:`robot_buffer_views` (Python) and read by
:func:`robot_split` (compiled): ``[q, v, qm, vm, M, h, S]`` with ``q``, ``v``
the control coordinates, ``qm``, ``vm`` the model's, ``M`` (nv, nv) and ``h``
the dynamics in control coordinates and ``S`` (mv, nv) the actuator map
(identity when there is none).
"""

from __future__ import annotations

import numpy as np

from .._jit import jit
from . import memory
from .workspace import F, iscalar

__all__ = [
    "apply_map",
    "copy_inputs",
    "finish_dynamics",
    "robot_buffer_size",
    "robot_buffer_views",
    "robot_split",
    "take_inputs",
]


def robot_buffer_views(ws: np.ndarray, nq: int, nv: int, mq: int, mv: int) -> tuple:
    """Views ``(q, v, qm, vm, M, h, S)`` of a robot's buffer array ``ws``.

    Args:
        ws: The buffer, of length ``nq + nv + mq + mv + nv^2 + nv + mv nv``.
        nq: Configuration size (control coordinates).
        nv: Velocity size (control coordinates).
        mq: The model's configuration size.
        mv: The model's velocity size.
    """
    out = []
    o = 0
    for shape in ((nq,), (nv,), (mq,), (mv,), (nv, nv), (nv,), (mv, nv)):
        size = int(np.prod(shape))
        out.append(ws[o : o + size].reshape(shape))
        o += size
    return tuple(out)


def robot_buffer_size(nq: int, nv: int, mq: int, mv: int) -> int:
    """Length of a robot's buffer array (see :func:`robot_buffer_views`)."""
    return nq + nv + mq + mv + nv * nv + nv + mv * nv


@jit
def robot_split(robot_buf, nq, nv, mq, mv):  # pragma: no cover - compiled
    """Compiled :func:`robot_buffer_views`."""
    o = 0
    q = robot_buf[o : o + nq]
    o += nq
    v = robot_buf[o : o + nv]
    o += nv
    qm = robot_buf[o : o + mq]
    o += mq
    vm = robot_buf[o : o + mv]
    o += mv
    M = robot_buf[o : o + nv * nv].reshape((nv, nv))
    o += nv * nv
    h = robot_buf[o : o + nv]
    o += nv
    S = robot_buf[o : o + mv * nv].reshape((mv, nv))
    return q, v, qm, vm, M, h, S


@jit
def copy_inputs(ints, memory_table, q_in, v_in):  # pragma: no cover - compiled
    """Check ``(q, v)``, copy them into the robot's buffers, map them to the model's.

    For a robot with an actuator map, before the Pinocchio pass: ``qm = S q``,
    ``vm = S v`` (:func:`take_inputs`). Returns False if ``q_in`` or ``v_in``
    has the wrong length (nothing read past its end) or holds NaN or infinity;
    the robot's state is then left as it was.

    Args:
        ints: The workspace's int array (sizes ``nq``, ``nv``, ``mq``, ``mv``).
        memory_table: The robot's :attr:`papc.robot.Robot.tick_memory`.
        q_in: Configuration (control coordinates).
        v_in: Velocity.
    """
    q, v, qm, vm, _, _, S = robot_split(
        memory.arrays(memory_table)[0],
        iscalar(ints, F.nq),
        iscalar(ints, F.nv),
        iscalar(ints, F.mq),
        iscalar(ints, F.mv),
    )
    if not take_inputs(q_in, v_in, q, v):
        return False
    apply_map(S, q, qm, True, False)
    apply_map(S, v, vm, True, False)
    return True


@jit
def take_inputs(q_in, v_in, q, v):  # pragma: no cover - compiled
    """Check ``(q_in, v_in)`` and copy them into the robot's ``q``, ``v``.

    The first step of :func:`copy_inputs` and of the compiled tick (which then
    copies them to the model's ``qm``, ``vm`` unless the robot has an actuator
    map: :func:`copy_inputs` mapped them before the Pinocchio pass). ``q_in``,
    ``v_in`` may be ``q``, ``v`` themselves. Returns False, with nothing
    written, if a length is wrong or a value is NaN or infinite.
    """
    nq = q.shape[0]
    nv = v.shape[0]
    if q_in.shape[0] != nq or v_in.shape[0] != nv:
        return False
    bad = 0.0
    for j in range(nq):
        bad += q_in[j] * 0.0  # NaN * 0 and inf * 0 are NaN
    for j in range(nv):
        bad += v_in[j] * 0.0
    if bad != 0.0:
        return False
    for j in range(nq):
        q[j] = q_in[j]
    for j in range(nv):
        v[j] = v_in[j]
    return True


@jit
def apply_map(S, x, out, mapped, transpose):  # pragma: no cover - compiled
    """The actuator map ``S`` (mv, nv) applied to a vector, into ``out``.

    ``out = S x`` (control to model coordinates: positions, velocities,
    accelerations) or, with ``transpose``, ``out = S^T x`` (model torques to
    control torques); ``out = x`` when not ``mapped``. ``out`` must not be ``x``.
    """
    if not mapped:
        for j in range(out.shape[0]):
            out[j] = x[j]
        return
    for j in range(out.shape[0]):
        out[j] = 0.0
    for r in range(S.shape[0]):
        for c in range(S.shape[1]):
            if transpose:
                out[c] += S[r, c] * x[r]
            else:
                out[r] += S[r, c] * x[c]


@jit
def finish_dynamics(M_raw, nle, S, mapped, M, h):  # pragma: no cover - compiled
    """Mirror crba's upper triangle into ``M`` and map to control coordinates.

    ``M = S^T M_raw S``, ``h = S^T nle`` when ``mapped``.
    """
    n = M_raw.shape[0]
    for r in range(n):
        for c in range(r, n):
            M[r, c] = M_raw[r, c]
            M[c, r] = M_raw[r, c]
    if mapped:
        M[:, :] = S.T @ M @ S
        h[:] = S.T @ nle
    else:
        h[:] = nle
