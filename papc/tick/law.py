"""Tick stages after the split: PD law (29), joint accelerations, torque.

Then ``tau = M qdd + h`` and its saturation.
"""

from __future__ import annotations

from .._jit import jit

__all__ = [
    "joint_accelerations",
    "null_acceleration",
    "pd_law",
    "saturate",
    "torques",
]


@jit
def pd_law(
    active, index, split, p_all, a_all, gains, pc, ac, zbar, zbar_dot, parts, zdd
):  # pragma: no cover - compiled
    """The split (35b) of each row and the PD law (29) into ``zdd``.

    Args:
        active: Whether the separated law runs (``t >= separation_start``);
            before, every level runs the conventional law (periodic gains on the
            whole ``zbar`` toward the sum of both commands).
        index: int (3, m) per row: PASF value slot, velocity slot (-1 for a
            conventional row), level.
        split: int (k,) per level: 1 when its PASF stepped this tick.
        p_all: The PASFs' periodic outputs.
        a_all: Their aperiodic outputs.
        gains: (5, m) rows kpp, kpv, kap, kav, feed-forward.
        pc: (3, m) periodic command value, velocity, acceleration.
        ac: (3, m) aperiodic command value, velocity, acceleration.
        zbar: (m,) prioritized coordinates.
        zbar_dot: (m,) their velocities.
        parts: (4, m) output zp, zp_dot, za, za_dot.
        zdd: (m,) output commanded prioritized accelerations.
    """
    m = zbar.shape[0]
    for r in range(m):
        iv = index[0, r]
        if iv >= 0 and split[index[2, r]] and active:
            idd = index[1, r]
            parts[0, r] = p_all[iv]
            parts[1, r] = p_all[idd]
            parts[2, r] = a_all[iv]
            parts[3, r] = a_all[idd]
        else:
            parts[0, r] = zbar[r]
            parts[1, r] = zbar_dot[r]
            parts[2, r] = 0.0
            parts[3, r] = 0.0
        ff = gains[4, r] * (pc[2, r] + ac[2, r])
        if active:
            zdd[r] = (
                gains[0, r] * (pc[0, r] - parts[0, r])
                + gains[1, r] * (pc[1, r] - parts[1, r])
                + gains[2, r] * (ac[0, r] - parts[2, r])
                + gains[3, r] * (ac[1, r] - parts[3, r])
                + ff
            )
        else:
            zdd[r] = (
                gains[0, r] * (pc[0, r] + ac[0, r] - zbar[r])
                + gains[1, r] * (pc[1, r] + ac[1, r] - zbar_dot[r])
                + ff
            )


@jit
def null_acceleration(ns, manifold, posture_error, q, v, a_null):  # pragma: no cover
    """The null-space term ``a_null = kp (q_ref (-) q) - kv v`` [rad/s^2].

    ``ns`` rows kp, kv, q_ref; the configuration difference is ``q_ref - q``
    when ``nq == nv`` and the given ``posture_error`` (Pinocchio's
    ``difference``) otherwise.
    """
    for j in range(v.shape[0]):
        e = posture_error[j] if manifold else ns[2, j] - q[j]
        a_null[j] = ns[0, j] * e - ns[1, j] * v[j]


@jit
def joint_accelerations(zdd, Gdv, Gp, N, a_null, use_null, qdd):  # pragma: no cover
    """``qdd = Gamma^+ (zdd - dGamma/dt v) + N_{k+1} a_null`` (the form of (23)).

    Explicit loops: no temporary, no BLAS call (on these sizes either costs more
    than the arithmetic).
    """
    n, m = Gp.shape
    for r in range(n):
        s = 0.0
        for c in range(m):
            s += Gp[r, c] * (zdd[c] - Gdv[c])
        if use_null:
            for c in range(n):
                s += N[r, c] * a_null[c]
        qdd[r] = s


@jit
def torques(M, qdd, h, tau):  # pragma: no cover - compiled
    """``tau = M qdd + h`` (gravity and Coriolis compensated); explicit loops."""
    n = qdd.shape[0]
    for r in range(n):
        s = h[r]
        for c in range(n):
            s += M[r, c] * qdd[c]
        tau[r] = s


@jit
def saturate(tau, lim):  # pragma: no cover - compiled
    """Clip ``tau`` to ``+-lim`` in place; True if a torque was clipped.

    A NaN torque is never passed on: it compares false with the limit, so it is
    caught here and reported as clipped (set to 0; the caller raises).
    """
    clipped = False
    for j in range(tau.shape[0]):
        x = tau[j]
        if x > lim[j]:
            tau[j] = lim[j]
            clipped = True
        elif x < -lim[j]:
            tau[j] = -lim[j]
            clipped = True
        elif x != x:
            tau[j] = 0.0
            clipped = True
    return clipped
