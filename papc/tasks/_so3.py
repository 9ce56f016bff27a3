"""Small SO(3) helpers for the orientation tasks (numpy; compiled by numba).

Pinocchio gives ``log3`` and its Jacobian ``Jlog3`` (the inverse right Jacobian,
``d log3(R)/dt = Jlog3(R) w_body``); the orientation tasks also need the time
derivative of ``Jlog3``, which no library provides, so it is written here.
"""

from __future__ import annotations

import numpy as np

from .._kernel import _jit


@_jit
def skew(w: np.ndarray) -> np.ndarray:
    """The cross-product matrix ``[w]x`` of a 3-vector."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


@_jit
def _c_and_dc_over_theta(theta: float) -> tuple[float, float]:
    """``c(t) = 1/t^2 - (1 + cos t)/(2 t sin t)`` and ``c'(t)/t``, stable near 0."""
    if theta < 1e-2:
        t2 = theta * theta
        return 1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0, 1.0 / 360.0 + t2 / 7560.0
    half = 0.5 * theta
    cot = np.cos(half) / np.sin(half)
    c = 1.0 / theta**2 - cot / (2.0 * theta)
    dc = (
        -2.0 / theta**3
        + cot / (2.0 * theta**2)
        + 1.0 / (4.0 * theta * np.sin(half) ** 2)
    )
    return c, dc / theta


@_jit
def jlog3(r: np.ndarray) -> np.ndarray:
    """``Jlog3`` from the rotation vector ``r`` (same as ``pinocchio.Jlog3``)."""
    theta = np.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
    c, _ = _c_and_dc_over_theta(theta)
    A = skew(r)
    return np.eye(3) + 0.5 * A + c * (A @ A)


@_jit
def jlog3_dot(r: np.ndarray, r_dot: np.ndarray) -> np.ndarray:
    """Time derivative of :func:`jlog3` along ``r(t)`` with velocity ``r_dot``."""
    theta = np.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
    c, dc_over_t = _c_and_dc_over_theta(theta)
    A = skew(r)
    Ad = skew(r_dot)
    rr = r[0] * r_dot[0] + r[1] * r_dot[1] + r[2] * r_dot[2]
    return 0.5 * Ad + dc_over_t * rr * (A @ A) + c * (Ad @ A + A @ Ad)


@_jit
def orientation_terms(R, Jw, dJw, v, r, w):  # pragma: no cover - compiled
    """Jacobian and its derivative of ``r = log3(R_ref^T R)`` (3 rows each).

    ``J = Jlog3(r) R^T Jw`` and ``dJ/dt = dJlog3 R^T Jw + Jlog3 (-R^T [w]x Jw +
    R^T dJw)``, where ``Jw`` maps ``v`` to the world angular velocity of ``R``
    relative to the (world-fixed or moving) reference and ``w`` is the world
    angular velocity of ``R`` itself (``d(R^T)/dt X = -R^T (w x X)``).
    """
    Jl = jlog3(r)
    Rt = R.T.copy()
    RtJw = Rt @ Jw
    J = Jl @ RtJw
    r_dot = J @ v
    inner = Rt @ (dJw - skew(w) @ Jw)
    Jd = jlog3_dot(r, r_dot) @ RtJw + Jl @ inner
    return J, Jd


@_jit
def log3(R):  # pragma: no cover - compiled
    """Rotation vector of a rotation matrix (same convention as ``pinocchio.log3``)."""
    w0 = R[2, 1] - R[1, 2]
    w1 = R[0, 2] - R[2, 0]
    w2 = R[1, 0] - R[0, 1]
    s = 0.5 * np.sqrt(w0 * w0 + w1 * w1 + w2 * w2)  # sin(theta)
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)  # cos(theta)
    theta = np.arctan2(s, c)
    out = np.empty(3)
    if theta < 1e-4:
        k = 0.5 * (1.0 + theta * theta / 6.0)  # theta / (2 sin theta)
        out[0] = k * w0
        out[1] = k * w1
        out[2] = k * w2
    elif np.pi - theta > 1e-4:
        k = theta / (2.0 * s)
        out[0] = k * w0
        out[1] = k * w1
        out[2] = k * w2
    else:
        # near pi: the axis from the symmetric part,
        # R + R^T = 2 cos I + 2 (1 - cos) n n^T
        d = np.array([R[0, 0], R[1, 1], R[2, 2]])
        i = int(np.argmax(d))
        a = np.empty(3)
        a[i] = np.sqrt(max((d[i] - c) / (1.0 - c), 0.0))
        for j in range(3):
            if j != i:
                a[j] = 0.5 * (R[i, j] + R[j, i]) / ((1.0 - c) * a[i])
        # the sign from the antisymmetric part
        sgn = a[0] * w0 + a[1] * w1 + a[2] * w2
        if sgn < 0.0:
            a = -a
        nrm = np.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
        out[:] = theta * a / nrm
    return out
