"""The first compiled projection kernel, kept as a reference for the tests.

It allocates its temporaries and calls BLAS/LAPACK (``@``, ``eigvalsh``), the
straightforward transcription of :func:`papc.priority.project`'s fast path and
eq. (31); :mod:`papc._project_kernel` must give its numbers.
"""

from __future__ import annotations

import math

import numpy as np

from papc._kernel import _jit


@_jit
def _cholesky_solve(A, B, out):  # pragma: no cover - compiled
    """Solve ``A X = B`` for SPD ``A`` (m x m) in place of a copy; False if not PD."""
    m = A.shape[0]
    L = np.zeros((m, m))
    for j in range(m):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if s <= 0.0:
            return False
        L[j, j] = math.sqrt(s)
        for i in range(j + 1, m):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / L[j, j]
    ncol = B.shape[1]
    for c in range(ncol):
        for i in range(m):  # forward: L y = b
            s = B[i, c]
            for k in range(i):
                s -= L[i, k] * out[k, c]
            out[i, c] = s / L[i, i]
        for i in range(m - 1, -1, -1):  # back: L^T x = y
            s = out[i, c]
            for k in range(i + 1, m):
                s -= L[k, i] * out[k, c]
            out[i, c] = s / L[i, i]
    return True


@_jit
def project_and_integrate(
    J,
    Jd,
    v,
    X,
    offs,
    lam2,
    rel_tol,
    cond2_max,
    started,
    X_prev,
    C_prev,
    zbar,
    Gamma,
    Gp,
    Gp0,
    Gdv,
    N,
    zbar_dot,
    smin,
    smax,
):  # pragma: no cover - compiled
    """Projection fast path and eq. (31); see the module docstring.

    Writes ``Gamma``, ``Gp`` (Gamma^+), ``Gdv`` (dGamma/dt v), ``N`` (N_{k+1}),
    ``zbar_dot``, ``smin``/``smax`` per level, updates ``zbar``, ``X_prev`` and
    ``C_prev``. Returns False (nothing of zbar updated) when a level needs the
    accurate path.
    """
    m_total, n = J.shape
    k = offs.shape[0] - 1
    Nc = np.eye(n)
    dN = np.zeros((n, n))
    for i in range(k):
        a = offs[i]
        b = offs[i + 1]
        m = b - a
        Ji = J[a:b]
        if i == 0:
            Jb = Ji.copy()
            dJb = Jd[a:b].copy()
        else:
            Jb = Ji @ Nc
            dJb = Jd[a:b] @ Nc + Ji @ dN
        A = Jb @ Jb.T
        ev = np.linalg.eigvalsh(A)
        sumsq = 0.0
        for r in range(m):
            for c in range(n):
                sumsq += Ji[r, c] * Ji[r, c]
        tau = rel_tol * math.sqrt(sumsq)
        lo_ev = ev[0]
        hi_ev = ev[m - 1]
        s_lo = math.sqrt(lo_ev) if lo_ev > 0.0 else 0.0
        s_hi = math.sqrt(hi_ev) if hi_ev > 0.0 else 0.0
        smin[i] = s_lo
        smax[i] = s_hi
        lo = lo_ev + lam2
        hi = hi_ev + lam2
        if not (s_lo > tau and lo > 0.0 and hi <= cond2_max * lo):
            return False
        if not (lo_ev > 0.0 and hi_ev <= cond2_max * lo_ev):  # P0 comes from A
            return False
        rhs = np.empty((m, 2 * n))
        rhs[:, :n] = Jb
        rhs[:, n:] = dJb
        sol = np.empty((m, 2 * n))
        if not _cholesky_solve(A, rhs, sol):
            return False
        P0 = sol[:, :n].T.copy()  # exact pseudo-inverse: it builds N_{i+1}
        Z = sol[:, n:].T.copy()
        dP0 = Z - P0 @ (Jb @ Z + dJb @ P0)
        if lam2 > 0.0:  # damped least squares for the level's own command
            for r in range(m):
                A[r, r] += lam2
            if not _cholesky_solve(A, rhs, sol):
                return False
            P = sol[:, :n].T.copy()
        else:
            P = P0
        Gamma[a:b] = Jb
        Gp[:, a:b] = P
        Gp0[:, a:b] = P0
        Gdv[a:b] = dJb @ v
        Nc = Nc - P0 @ Jb
        dN = dN - (dP0 @ Jb + P0 @ dJb)
    N[:, :] = Nc
    zbar_dot[:] = Gamma @ v
    # eq. (31): exact increments, trapezoidal coupling C = J Gamma^+ (the exact
    # pseudo-inverses: with damping, Gp differs from them)
    C = J @ Gp0
    if not started:
        zbar[:] = X
    else:
        dz = np.empty(m_total)
        for i in range(k):
            a = offs[i]
            b = offs[i + 1]
            for r in range(a, b):
                s = X[r] - X_prev[r]
                for c in range(a):
                    s -= 0.5 * (C[r, c] + C_prev[r, c]) * dz[c]
                dz[r] = s
                zbar[r] += s
    C_prev[:, :] = C
    X_prev[:] = X
    return True
