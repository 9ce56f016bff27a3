"""Plain NumPy/LAPACK reference of the k-level projection and eq. (31).

:func:`recursion` is the projection as :func:`papc.priority.project` computed it
before the compiled stage (:mod:`papc.tick.project`) replaced it; the tests check
the product against it. :func:`project_and_integrate` is the straightforward
compiled transcription of the fast path and eq. (31) that the stage replaced.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import lapack

from papc._jit import jit as _jit
from papc.priority import CHOLESKY_MAX_CONDITION, LevelDiagnostics, Projection

_EPS = float(np.finfo(float).eps)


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
    for i in range(k):  # only the blocks below the diagonal are read (and kept)
        C[offs[i] : offs[i + 1], offs[i] :] = 0.0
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


def recursion(
    Js: tuple[np.ndarray, ...],
    dJs: tuple[np.ndarray, ...] | None,
    lam: float,
    rank_tol: float,
    sumsq: tuple[float, ...],
) -> Projection:
    """The k-level recursion (4b)-(5) and its time derivative on checked input.

    This is the one place the algorithm lives (a compiled kernel must match it).
    ``sumsq[i]`` is the squared Frobenius norm of ``Js[i]`` (the rank scale).
    """
    n = Js[0].shape[1]
    dims = [J.shape[0] for J in Js]
    m_total = sum(dims)
    with_dots = dJs is not None
    rel_tol = max(rank_tol, n * _EPS)
    lam2 = lam * lam
    damped = lam2 > 0.0
    cond2_max = CHOLESKY_MAX_CONDITION * CHOLESKY_MAX_CONDITION

    Gamma = np.empty((m_total, n))
    Gamma_pinv = np.empty((n, m_total))
    Gamma_pinv_exact = np.empty((n, m_total)) if damped else Gamma_pinv
    Gamma_dot = np.empty((m_total, n)) if with_dots else None
    Gamma_pinv_dot = np.empty((n, m_total)) if with_dots else None

    N = np.eye(n)
    dN = np.zeros((n, n)) if with_dots else None
    Ns = [N]
    dNs = [dN]
    diags = []
    slices = []
    row = 0
    for i, J in enumerate(Js):
        m = dims[i]
        rows = slice(row, row + m)
        slices.append(rows)
        row += m

        # (4c) and its derivative: Jbar = J N, dJbar = dJ N + J dN.
        Jb = Gamma[rows]
        if i == 0:
            Jb[...] = J
        else:
            np.matmul(J, N, out=Jb)
        if with_dots:
            dJb = Gamma_dot[rows]
            if i == 0:
                dJb[...] = dJs[0]
            else:
                np.matmul(dJs[i], N, out=dJb)
                dJb += J @ dN

        # Singular values of Jbar from the eigenvalues of A = Jbar Jbar^T.
        A = Jb @ Jb.T
        ev = lapack.dsyev(A, compute_v=0)[0]
        ev_lo = float(ev[0])
        ev_hi = float(ev[-1])
        tau = rel_tol * math.sqrt(sumsq[i])
        s_min = math.sqrt(ev_lo) if ev_lo > 0.0 else 0.0
        s_max = math.sqrt(ev_hi) if ev_hi > 0.0 else 0.0
        lo = ev_lo + lam2  # extreme eigenvalues of B = A + lam^2 I
        hi = ev_hi + lam2
        solver = "svd"
        P = None
        P0 = dP0 = None  # exact (undamped) pseudo-inverse: it builds N_{i+1}
        # the undamped A must be well conditioned too: P0 (and so N) comes from it
        if (
            s_min > tau
            and lo > 0.0
            and hi <= cond2_max * lo
            and ev_lo > 0.0
            and ev_hi <= cond2_max * ev_lo
        ):
            # Fast path (5): Cholesky of A (and of B = A + lam^2 I when damped),
            # one solve for [Jbar dJbar].
            rhs = np.hstack((Jb, dJb)) if with_dots else Jb
            c, info = lapack.dpotrf(A, lower=1)
            if info == 0:
                X, info = lapack.dpotrs(c, rhs, lower=1)
            if info == 0:
                P0 = X[:, :n].T
                if with_dots:
                    # dP = (I - P Jb) dJb^T B^-1 - P dJb P
                    Z = X[:, n:].T
                    dP0 = Z - P0 @ (Jb @ Z + dJb @ P0)
                if damped:
                    Bm = A.copy()
                    Bm.flat[:: m + 1] += lam2
                    c, info = lapack.dpotrf(Bm, lower=1)
                    if info == 0:
                        X, info = lapack.dpotrs(c, rhs, lower=1)
                    if info == 0:
                        P = X[:, :n].T
                        if with_dots:
                            Z = X[:, n:].T
                            dP = Z - P @ (Jb @ Z + dJb @ P)
                else:
                    P, dP = P0, dP0
            if P is not None:
                solver = "cholesky"
                rank = m
            else:
                P0 = dP0 = None
        if P is None:
            # Rank-revealing SVD; singular values <= tau count as exactly zero.
            U, s, Vt, info = lapack.dgesvd(Jb, full_matrices=0)
            if info != 0:  # pragma: no cover - LAPACK non-convergence
                U, s, Vt = np.linalg.svd(Jb, full_matrices=False)
            s_min = float(s[-1])
            s_max = float(s[0])
            keep = s > tau
            rank = int(np.count_nonzero(keep))
            s_kept = np.where(keep, s, 0.0)
            inv = np.zeros(m)
            np.divide(1.0, s, out=inv, where=keep)
            inv2 = inv * inv
            P0 = (Vt.T * inv) @ U.T
            if with_dots:
                # constant-rank derivative of the pseudo-inverse
                Z = dJb.T @ ((U * inv2) @ U.T)  # dJb^T P^T P
                dP0 = Z - P0 @ (Jb @ Z + dJb @ P0)
                if rank < m:
                    PPt = (Vt.T * inv2) @ Vt
                    dP0 += PPt @ (dJb.T @ (np.eye(m) - Jb @ P0))
            if damped:
                w = 1.0 / (s_kept * s_kept + lam2)  # eigenvalues of B^-1
                P = (Vt.T * (s_kept * w)) @ U.T
                if with_dots:
                    # dP = (I - P Jb) dJb^T B^-1 - P dJb P
                    Z = dJb.T @ ((U * w) @ U.T)
                    dP = Z - P @ (Jb @ Z + dJb @ P)
            else:
                P = P0
                if with_dots:
                    dP = dP0
        Gamma_pinv[:, rows] = P
        if damped:
            Gamma_pinv_exact[:, rows] = P0
        if with_dots:
            Gamma_pinv_dot[:, rows] = dP

        # (4b) and its derivative: N' = N - P Jb, dN' = dN - dP Jb - P dJb, with
        # the exact pseudo-inverse even when damped: N stays a true projector, so
        # damping never lets a lower level act on a higher one.
        N = N - P0 @ Jb
        Ns.append(N)
        if with_dots:
            dN = dN - (dP0 @ Jb + P0 @ dJb)
            dNs.append(dN)

        diags.append(
            LevelDiagnostics(
                dim=m,
                rank=rank,
                sigma_min=s_min,
                sigma_max=s_max,
                condition=s_max / s_min if s_min > 0.0 else math.inf,
                rank_deficient=rank < m,
                damped=damped,
                solver=solver,
            )
        )

    return Projection(
        Jbar=tuple(Gamma[sl] for sl in slices),
        Jbar_pinv=tuple(Gamma_pinv[:, sl] for sl in slices),
        N=tuple(Ns),
        Gamma=Gamma,
        Gamma_pinv=Gamma_pinv,
        diagnostics=tuple(diags),
        Jbar_dot=tuple(Gamma_dot[sl] for sl in slices) if with_dots else None,
        Jbar_pinv_dot=(
            tuple(Gamma_pinv_dot[:, sl] for sl in slices) if with_dots else None
        ),
        N_dot=tuple(dNs) if with_dots else None,
        Gamma_dot=Gamma_dot,
        Gamma_pinv_dot=Gamma_pinv_dot,
        Gamma_pinv_exact=Gamma_pinv_exact,
    )
