"""Tick stage: the k-level projection (4b)-(6b) and eq. (31)-(32), compiled.

:func:`project_levels` computes, level by level, ``Jbar_i = J_i N_i`` and its
derivative, the exact and (with damping) damped pseudo-inverses, ``dGamma/dt
v``, ``N_{k+1}`` and each level's singular values, rank and solver; a level
that keeps full rank with ``cond(A_i) <= CHOLESKY_MAX_CONDITION^2`` takes the
Cholesky fast path (5), any other the rank-revealing SVD of :func:`_level_svd`
(the same formulas as :mod:`papc.priority` documents). :func:`integrate_zbar`
is eq. (31) and (32). The tick and :func:`papc.priority.project` run this same
code; ``tests/reference_projection.py`` holds the NumPy oracle.

On the fast path nothing is allocated: every intermediate lives in a
caller-owned float64 ``scratch`` vector of length :func:`scratch_size`, the
small products are explicit loops (no BLAS call overhead on 3 x 6 matrices)
and the extreme eigenvalues of ``A_i = Jbar_i Jbar_i^T`` come from
:func:`_sym_eig_extremes` (Jacobi in registers up to 3 x 3, Householder and
implicit QL above) instead of LAPACK.

Choices made for speed (each measured on a 3 + 3 row, 6 joint stack):

* The matrices updated along rows (``dN``, ``dJbar``, ``Z``, ``dP0``, ``C``)
  are row blocks of one 2-D view of the scratch (one reshape, ~15 ns); the
  small per-level ``m_i x m_i`` matrices are 1-D slices addressed by index
  arithmetic.
* Products are written as updates of contiguous rows (``C[r] += x B[q]``), which
  the compiler vectorizes; a dot-product loop cannot be reordered without
  fast-math and waits on every addition. Where a reduction is unavoidable
  (``A = Jbar Jbar^T``) it is split into independent partial sums.
* ``Jbar`` and ``dJbar`` are computed in one pass, and so are ``N`` and ``dN``.
* Levels of 3 rows (positions, the common case) keep ``A``, its Cholesky factor
  and ``T = Jbar Z + dJbar P0`` in registers (:func:`_gram3`, :func:`_eig3`,
  :func:`_cholesky3`, :func:`_solve3`, :func:`_dpinv3`, :func:`_null_update3`:
  the same operations as the general routines); other sizes take the general
  loops.
* Work no output depends on is skipped: the last level needs neither ``Z``,
  ``dP0`` nor the ``dN`` update.

A NaN or infinite entry in ``J`` makes the eigenvalues NaN, the gates fail and
the level's SVD path returns NaN outputs (rank 0), so that the tick reports the
bad input (:class:`~papc.exceptions.NonFiniteError`) instead of an SVD error.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import jit as _jit

__all__ = ["integrate_zbar", "project_levels", "scratch_size"]

CHOLESKY = 0
SVD = 1

_EPS = 2.220446049250313e-16
_MAX_SWEEPS = 60
"""Safety cap on Jacobi sweeps (3 x 3 needs about 4) and on QL iterations per
eigenvalue (about 2)."""


def scratch_size(m: int, n: int) -> int:
    """Length of the float64 ``scratch`` vector :func:`project_and_integrate` needs.

    Args:
        m: Total number of task rows (rows of ``J``, all levels).
        n: Number of joints (columns of ``J``).

    Returns:
        The number of float64 entries, ``(3 n + 2 m) max(n, m) + 3 m^2 + 2 m``.
    """
    return (3 * n + 2 * m) * max(n, m) + 3 * m * m + 2 * m


# ---------------------------------------------------------------- eigenvalues
@_jit
def _jacobi_angle(app, aqq, apq):  # pragma: no cover - compiled
    """``(t, c, s)``: tangent, cosine, sine of the rotation that zeroes ``apq``.

    ``t`` is the smaller root of ``t^2 + 2 t theta = 1``, ``theta = (aqq - app) /
    (2 apq)``, written as ``t = 2x / (1 + sqrt(1 + 4x^2))``, ``x = apq / (aqq -
    app)``. Once the rotations are small (``|x| <= 1e-3``, the later sweeps) the
    series ``t = x (1 - x^2 + 2 x^4)`` and ``c = 1 - t^2/2 + 3 t^4/8`` are exact to
    round-off (next terms ``5 x^7`` and ``5 t^6 / 16``) and save two square roots
    and a division on the critical path. ``apq`` must be nonzero and the entries
    scaled so that ``h^2`` cannot overflow.
    """
    h = aqq - app
    if abs(apq) <= 1e-3 * abs(h):
        x = apq / h
        x2 = x * x
        t = x * (1.0 - x2 * (1.0 - 2.0 * x2))
        t2 = t * t
        c = 1.0 - t2 * (0.5 - 0.375 * t2)
    else:
        r = math.sqrt(h * h + 4.0 * apq * apq)
        w = abs(h) + r  # > 0: apq != 0
        t = 2.0 * apq / w
        if h < 0.0:
            t = -t
        c = math.sqrt(w / (2.0 * r))  # 1 / sqrt(1 + t^2)
    return t, c, t * c


@_jit
def _eig3(a00, a10, a11, a20, a21, a22):  # pragma: no cover - compiled
    """:func:`_sym_eig_extremes` of the 3 x 3 with this lower triangle.

    The six entries stay in registers (the rotations are serial, so memory
    round trips would add to the critical path).
    """
    scale = 0.0
    for x in (a00, a10, a11, a20, a21, a22):
        x = abs(x)
        if not x < math.inf:
            return math.nan, math.nan
        scale = max(scale, x)
    if scale == 0.0:
        return 0.0, 0.0
    a01 = a10
    a02 = a20
    a12 = a21
    e = 0
    if scale > 2.0**400 or scale < 2.0**-400:  # see _sym_eig_extremes
        e = math.frexp(scale)[1]
        a00 = math.ldexp(a00, -e)
        a11 = math.ldexp(a11, -e)
        a22 = math.ldexp(a22, -e)
        a01 = math.ldexp(a01, -e)
        a02 = math.ldexp(a02, -e)
        a12 = math.ldexp(a12, -e)
        scale = math.ldexp(scale, -e)
    tiny = _EPS * scale / 24.0
    for _ in range(_MAX_SWEEPS):
        rotated = False
        if abs(a01) > tiny:
            rotated = True
            t, c, s = _jacobi_angle(a00, a11, a01)
            a00 -= t * a01
            a11 += t * a01
            a01 = 0.0
            x = c * a02 - s * a12
            a12 = s * a02 + c * a12
            a02 = x
        if abs(a02) > tiny:
            rotated = True
            t, c, s = _jacobi_angle(a00, a22, a02)
            a00 -= t * a02
            a22 += t * a02
            a02 = 0.0
            x = c * a01 - s * a12
            a12 = s * a01 + c * a12
            a01 = x
        if abs(a12) > tiny:
            rotated = True
            t, c, s = _jacobi_angle(a11, a22, a12)
            a11 -= t * a12
            a22 += t * a12
            a12 = 0.0
            x = c * a01 - s * a02
            a02 = s * a01 + c * a02
            a01 = x
        if not rotated:
            break
    lo = min(a00, min(a11, a22))
    hi = max(a00, max(a11, a22))
    if e != 0:
        lo = math.ldexp(lo, e)
        hi = math.ldexp(hi, e)
    return lo, hi


@_jit
def _tridiagonalize(w, m, tiny):  # pragma: no cover - compiled
    """Householder reduction of the flat m x m ``w`` (lower triangle) to tridiagonal.

    ``A = Q T Q^T`` with ``Q`` a product of reflections ``H = I - beta u u^T``,
    applied two-sided to the trailing block (lower triangle only). Eigenvalues
    only, so ``Q`` is not kept: on return ``w[:m]`` holds the diagonal of ``T``
    and ``w[m:2m]`` its subdiagonal with a trailing 0 (``m >= 2``). The upper row
    of step ``k`` holds its work vector ``p = beta A u``. About ``4 m^3 / 3``
    flops; backward stable (the eigenvalues of ``T`` are those of a matrix
    within a few ``eps ||A||`` of ``A``). Entries below the subdiagonal whose
    norm is at most ``tiny`` are dropped, not reflected (as the Jacobi routines
    drop such entries; reflecting them would underflow ``u^T u``).
    """
    for k in range(m - 2):
        c0 = k + 1
        x0 = w[c0 * m + k]
        sigma = 0.0
        for i in range(c0 + 1, m):
            x = w[i * m + k]
            sigma += x * x
        if math.sqrt(sigma) <= tiny:  # tridiagonal in this column, to round-off
            continue
        nrm = math.sqrt(x0 * x0 + sigma)
        alpha = -nrm if x0 >= 0.0 else nrm
        u0 = x0 - alpha  # u = x - alpha e_1, stored over x
        w[c0 * m + k] = u0
        beta = 2.0 / (u0 * u0 + sigma)
        up = 0.0
        for i in range(c0, m):  # p = beta A22 u, from the lower triangle
            s = 0.0
            for j in range(c0, i + 1):
                s += w[i * m + j] * w[j * m + k]
            for j in range(i + 1, m):
                s += w[j * m + i] * w[j * m + k]
            s *= beta
            w[k * m + i] = s
            up += s * w[i * m + k]
        half = 0.5 * beta * up
        for i in range(c0, m):  # p <- p - (beta u.p / 2) u
            w[k * m + i] -= half * w[i * m + k]
        for i in range(c0, m):  # A22 -= u p^T + p u^T (lower triangle)
            ui = w[i * m + k]
            pi = w[k * m + i]
            for j in range(c0, i + 1):
                w[i * m + j] -= ui * w[k * m + j] + pi * w[j * m + k]
        w[c0 * m + k] = alpha
    for i in range(1, m):  # diagonal into row 0 (its upper part is free)
        w[i] = w[i * m + i]
    for i in range(1, m - 1):  # subdiagonal into row 1 (read from rows >= 2)
        w[m + i] = w[(i + 1) * m + i]
    w[2 * m - 1] = 0.0


@_jit
def _tridiagonal_extremes(d, e, m):  # pragma: no cover - compiled
    """Lowest and highest eigenvalue of the symmetric tridiagonal ``(d, e)``.

    Implicit QL with Wilkinson shifts, eigenvalues only (``d`` and ``e`` are
    overwritten; ``e[m-1]`` must be 0). A subdiagonal entry is dropped when it no
    longer changes ``|d_i| + |d_{i+1}|`` in floating point, so each eigenvalue is
    exact to a few ``eps ||T||``; about 2 iterations of ``O(m)`` per eigenvalue.
    """
    for ll in range(m):
        for _ in range(_MAX_SWEEPS):
            mm = ll
            while mm < m - 1:
                dd = abs(d[mm]) + abs(d[mm + 1])
                if abs(e[mm]) + dd == dd:
                    break
                mm += 1
            if mm == ll:
                break
            # entries are scaled into [2^-400, 2^400] (_sym_eig_extremes), so the
            # squares below neither overflow nor underflow: sqrt, not hypot
            g = (d[ll + 1] - d[ll]) / (2.0 * e[ll])
            r = math.sqrt(g * g + 1.0)
            g = d[mm] - d[ll] + e[ll] / (g + math.copysign(r, g))
            s = 1.0
            c = 1.0
            p = 0.0
            underflow = False
            for i in range(mm - 1, ll - 1, -1):
                f = s * e[i]
                b = c * e[i]
                r = math.sqrt(f * f + g * g)
                e[i + 1] = r
                if r == 0.0:  # recover from underflow: split here
                    d[i + 1] -= p
                    e[mm] = 0.0
                    underflow = True
                    break
                inv = 1.0 / r
                s = f * inv
                c = g * inv
                g = d[i + 1] - p
                r = (d[i] - g) * s + 2.0 * c * b
                p = s * r
                d[i + 1] = g + p
                g = c * r - b
            if not underflow:
                d[ll] -= p
                e[ll] = g
                e[mm] = 0.0
    lo = d[0]
    hi = lo
    for i in range(1, m):
        lo = min(lo, d[i])
        hi = max(hi, d[i])
    return lo, hi


@_jit
def _sym_eig_extremes(a, m, work):  # pragma: no cover - compiled
    """Lowest and highest eigenvalue of a symmetric matrix.

    Only the lower triangle is read (like ``numpy.linalg.eigvalsh``). m = 2 and
    m = 3 by Jacobi rotations in registers (:func:`_eig3`), until no
    off-diagonal entry exceeds ``eps max|a_ij| / (8 m)``; m >= 4 by a
    Householder reduction to tridiagonal form (:func:`_tridiagonalize`) and
    implicit QL (:func:`_tridiagonal_extremes`), about ``4 m^3 / 3`` flops (the
    cyclic Jacobi it replaced took 13 us on the 12 x 12 of two 6-D contacts,
    this about 2 us). Both are backward stable, so the error is a few
    ``eps ||A||`` (tests: within ``1e-14 ||A||`` of ``eigvalsh`` for m <= 12).
    Entries beyond ``2^+-400`` are first scaled by an exact power of two.

    Args:
        a: 1-D float64 array, the m x m matrix row major in ``a[:m*m]``; not
            modified.
        m: Matrix size, >= 1.
        work: 1-D float64 array of at least ``m*m`` entries, overwritten (must
            not overlap ``a[:m*m]``).

    Returns:
        ``(lowest, highest)``; both NaN when an entry is NaN or infinite.
    """
    if m == 3:
        return _eig3(a[0], a[3], a[4], a[6], a[7], a[8])
    scale = 0.0
    for i in range(m):
        for j in range(i + 1):
            x = a[i * m + j]
            work[i * m + j] = x  # the routines below read the lower triangle
            x = abs(x)
            if not x < math.inf:
                return math.nan, math.nan
            scale = max(scale, x)
    if m == 1 or scale == 0.0:
        return work[0], work[0]
    # exact power-of-two scaling, only where h^2 + 4 a_pq^2 could overflow or
    # a_pq^2 underflow
    e = 0
    if scale > 2.0**400 or scale < 2.0**-400:
        e = math.frexp(scale)[1]
        for i in range(m):
            for j in range(i + 1):
                work[i * m + j] = math.ldexp(work[i * m + j], -e)
        scale = math.ldexp(scale, -e)
    if m == 2:
        lo = work[0]
        hi = work[3]
        if abs(work[2]) > _EPS * scale / 16.0:
            t, _, _ = _jacobi_angle(lo, hi, work[2])
            lo -= t * work[2]
            hi += t * work[2]
        lo, hi = min(lo, hi), max(lo, hi)
    else:
        _tridiagonalize(work, m, _EPS * scale / (8.0 * m))
        lo, hi = _tridiagonal_extremes(work[:m], work[m : 2 * m], m)
    if e != 0:
        lo = math.ldexp(lo, e)
        hi = math.ldexp(hi, e)
    return lo, hi


# ------------------------------------------------------------ linear algebra
@_jit
def _cholesky(a, m, shift, low, dinv):  # pragma: no cover - compiled
    """Lower Cholesky factor of ``A + shift I`` (flat m x m) into ``low``.

    ``dinv`` receives ``1 / L_jj`` (the substitutions multiply by it). False
    when a pivot is ``<= 0`` (the old kernel's test).
    """
    for j in range(m):
        s = a[j * m + j] + shift
        for q in range(j):
            s -= low[j * m + q] * low[j * m + q]
        if s <= 0.0:
            return False
        d = math.sqrt(s)
        low[j * m + j] = d
        dinv[j] = 1.0 / d
        for i in range(j + 1, m):
            s = a[i * m + j]
            for q in range(j):
                s -= low[i * m + q] * low[j * m + q]
            low[i * m + j] = s / d
    return True


@_jit
def _solve_t(low, m, dinv, B, r0, n, out, c0):  # pragma: no cover - compiled
    """``out[:, c0:c0+m] = (A^{-1} B[r0:r0+m, :n])^T`` with ``A = L L^T``.

    ``B`` and ``out`` are 2-D: the transposed solution (``Jbar^T A^-1``, the
    pseudo-inverse) lands in its columns of ``Gp0``/``Gp`` without a copy. Each
    substitution step updates all ``n`` columns at once (the loop over columns is
    innermost): the columns are independent, so no step waits on the one before,
    and every entry sees the same operations in the same order as a dot product
    would give it.
    """
    for i in range(m):  # forward: L y = b
        ci = c0 + i
        for c in range(n):
            out[c, ci] = B[r0 + i, c]
        for q in range(i):
            x = low[i * m + q]
            cq = c0 + q
            for c in range(n):
                out[c, ci] -= x * out[c, cq]
        d = dinv[i]
        for c in range(n):
            out[c, ci] *= d
    for i in range(m - 1, -1, -1):  # back: L^T x = y
        ci = c0 + i
        for q in range(i + 1, m):
            x = low[q * m + i]
            cq = c0 + q
            for c in range(n):
                out[c, ci] -= x * out[c, cq]
        d = dinv[i]
        for c in range(n):
            out[c, ci] *= d


@_jit
def _gram3(G, a, n):  # pragma: no cover - compiled
    """Lower triangle of ``G[a:a+3, :n] G[a:a+3, :n]^T``: six independent sums."""
    s00 = 0.0
    s10 = 0.0
    s11 = 0.0
    s20 = 0.0
    s21 = 0.0
    s22 = 0.0
    for q in range(n):
        g0 = G[a, q]
        g1 = G[a + 1, q]
        g2 = G[a + 2, q]
        s00 += g0 * g0
        s10 += g1 * g0
        s11 += g1 * g1
        s20 += g2 * g0
        s21 += g2 * g1
        s22 += g2 * g2
    return s00, s10, s11, s20, s21, s22


@_jit
def _cholesky3(a00, a10, a11, a20, a21, a22, shift):  # pragma: no cover - compiled
    """:func:`_cholesky` of a 3 x 3 in registers (same operations, same order).

    Returns ``(ok, (l00, l10, l11, l20, l21, l22, 1/l00, 1/l11, 1/l22))``.
    """
    fail = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    s = a00 + shift
    if s <= 0.0:
        return False, fail
    l00 = math.sqrt(s)
    l10 = a10 / l00
    l20 = a20 / l00
    s = a11 + shift - l10 * l10
    if s <= 0.0:
        return False, fail
    l11 = math.sqrt(s)
    l21 = (a21 - l20 * l10) / l11
    s = a22 + shift - l20 * l20 - l21 * l21
    if s <= 0.0:
        return False, fail
    l22 = math.sqrt(s)
    return True, (l00, l10, l11, l20, l21, l22, 1.0 / l00, 1.0 / l11, 1.0 / l22)


@_jit
def _solve3(f, B, r0, n, out, c0):  # pragma: no cover - compiled
    """:func:`_solve_t` for m = 3 with the factor ``f`` of :func:`_cholesky3`."""
    _, l10, _, l20, l21, _, d0, d1, d2 = f
    for c in range(n):
        if B[r0, c] == 0.0 and B[r0 + 1, c] == 0.0 and B[r0 + 2, c] == 0.0:
            out[c, c0] = 0.0  # a joint that does not move the level
            out[c, c0 + 1] = 0.0
            out[c, c0 + 2] = 0.0
            continue
        y0 = B[r0, c] * d0
        y1 = (B[r0 + 1, c] - l10 * y0) * d1
        y2 = (B[r0 + 2, c] - l20 * y0 - l21 * y1) * d2
        x2 = y2 * d2
        x1 = (y1 - l21 * x2) * d1
        x0 = (y0 - l10 * x1 - l20 * x2) * d0
        out[c, c0] = x0
        out[c, c0 + 1] = x1
        out[c, c0 + 2] = x2


@_jit
def _dpinv3(Gamma, a, dJb, Z, P0, n, dP):  # pragma: no cover - compiled
    """:func:`_dpinv` for m = 3, ``T`` in registers."""
    t00 = 0.0
    t01 = 0.0
    t02 = 0.0
    t10 = 0.0
    t11 = 0.0
    t12 = 0.0
    t20 = 0.0
    t21 = 0.0
    t22 = 0.0
    for q in range(n):
        g0 = Gamma[a, q]
        g1 = Gamma[a + 1, q]
        g2 = Gamma[a + 2, q]
        h0 = dJb[0, q]
        h1 = dJb[1, q]
        h2 = dJb[2, q]
        if g0 == 0.0 and g1 == 0.0 and g2 == 0.0:
            if h0 == 0.0 and h1 == 0.0 and h2 == 0.0:
                continue  # a joint this level does not move
        z0 = Z[q, 0]
        z1 = Z[q, 1]
        z2 = Z[q, 2]
        p0 = P0[q, a]
        p1 = P0[q, a + 1]
        p2 = P0[q, a + 2]
        t00 += g0 * z0 + h0 * p0
        t01 += g0 * z1 + h0 * p1
        t02 += g0 * z2 + h0 * p2
        t10 += g1 * z0 + h1 * p0
        t11 += g1 * z1 + h1 * p1
        t12 += g1 * z2 + h1 * p2
        t20 += g2 * z0 + h2 * p0
        t21 += g2 * z1 + h2 * p1
        t22 += g2 * z2 + h2 * p2
    for r in range(n):
        p0 = P0[r, a]
        p1 = P0[r, a + 1]
        p2 = P0[r, a + 2]
        dP[r, 0] = Z[r, 0] - (p0 * t00 + p1 * t10 + p2 * t20)
        dP[r, 1] = Z[r, 1] - (p0 * t01 + p1 * t11 + p2 * t21)
        dP[r, 2] = Z[r, 2] - (p0 * t02 + p1 * t12 + p2 * t22)


@_jit
def _null_update3(P0, a, dP, Gamma, dJb, n, N, dN, first, last):  # pragma: no cover
    """:func:`_null_update` for m = 3: one pass over each row of ``N``/``dN``."""
    for r in range(n):
        p0 = P0[r, a]
        p1 = P0[r, a + 1]
        p2 = P0[r, a + 2]
        if _zero_row(P0, r, a, dP, 3, last):  # N[r] and dN[r] stay as they are
            if first:
                _identity_row(N, dN, r, n, last)
            continue
        if last:
            for c in range(n):
                x = p0 * Gamma[a, c] + p1 * Gamma[a + 1, c] + p2 * Gamma[a + 2, c]
                if first:
                    N[r, c] = (1.0 if r == c else 0.0) - x
                else:
                    N[r, c] -= x
        else:
            e0 = dP[r, 0]
            e1 = dP[r, 1]
            e2 = dP[r, 2]
            for c in range(n):
                g0 = Gamma[a, c]
                g1 = Gamma[a + 1, c]
                g2 = Gamma[a + 2, c]
                x = p0 * g0 + p1 * g1 + p2 * g2
                y = (e0 * g0 + e1 * g1 + e2 * g2) + (
                    p0 * dJb[0, c] + p1 * dJb[1, c] + p2 * dJb[2, c]
                )
                if first:
                    N[r, c] = (1.0 if r == c else 0.0) - x
                    dN[r, c] = -y
                else:
                    N[r, c] -= x
                    dN[r, c] -= y


@_jit
def _identity_row(N, dN, r, n, last):  # pragma: no cover - compiled
    """Row ``r`` of ``N = I`` and, unless ``last``, of ``dN = 0``."""
    for c in range(n):
        N[r, c] = 1.0 if r == c else 0.0
    if not last:
        for c in range(n):
            dN[r, c] = 0.0


@_jit
def _zero_row(P0, r, a, dP, m, last):  # pragma: no cover - compiled
    """True when ``P0[r, a:a+m]`` (and unless ``last``, ``dP[r, :m]``) are all 0."""
    for q in range(m):
        if P0[r, a + q] != 0.0:
            return False
    if not last:
        for q in range(m):
            if dP[r, q] != 0.0:
                return False
    return True


@_jit
def _dot_rows(X, r, Y, s, n):  # pragma: no cover - compiled
    """``X[r, :n] . Y[s, :n]`` (2-D arrays) with four partial sums."""
    s0 = 0.0
    s1 = 0.0
    s2 = 0.0
    s3 = 0.0
    q = 0
    while q + 4 <= n:
        s0 += X[r, q] * Y[s, q]
        s1 += X[r, q + 1] * Y[s, q + 1]
        s2 += X[r, q + 2] * Y[s, q + 2]
        s3 += X[r, q + 3] * Y[s, q + 3]
        q += 4
    while q < n:
        s0 += X[r, q] * Y[s, q]
        q += 1
    return (s0 + s1) + (s2 + s3)


@_jit
def _dot_row_vec(X, r, v, n):  # pragma: no cover - compiled
    """``X[r, :n] . v[:n]`` (2-D ``X``) with four partial sums."""
    s0 = 0.0
    s1 = 0.0
    s2 = 0.0
    s3 = 0.0
    q = 0
    while q + 4 <= n:
        s0 += X[r, q] * v[q]
        s1 += X[r, q + 1] * v[q + 1]
        s2 += X[r, q + 2] * v[q + 2]
        s3 += X[r, q + 3] * v[q + 3]
        q += 4
    while q < n:
        s0 += X[r, q] * v[q]
        q += 1
    return (s0 + s1) + (s2 + s3)


@_jit
def _jbar(J, Jd, a, m, N, dN, n, Gamma, dJb):  # pragma: no cover - compiled
    """(4c) for rows ``a:a+m``: ``Gamma = J N``, ``dJb = Jd N + J dN`` in one pass.

    Row updates along contiguous rows (``Gamma[r] += J[r, q] N[q]``), which the
    compiler vectorizes; the loads of ``N`` serve both products. A joint that
    moves neither ``J[r]`` nor ``Jd[r]`` (both 0: a foot's row and an arm joint)
    adds nothing and is skipped.
    """
    for r in range(m):
        ra = a + r
        for c in range(n):
            Gamma[ra, c] = 0.0
            dJb[r, c] = 0.0
        for q in range(n):
            x = J[ra, q]
            xd = Jd[ra, q]
            if x == 0.0 and xd == 0.0:  # a joint that does not move this row
                continue
            for c in range(n):
                y = N[q, c]
                Gamma[ra, c] += x * y
                dJb[r, c] += xd * y + x * dN[q, c]


@_jit
def _dpinv(Gamma, a, dJb, Z, P0, m, n, t, dP):  # pragma: no cover - compiled
    """``dP0 = Z - P0 T`` with ``T = Jbar Z + dJbar P0``, ``P0 = Gp0[:, a:a+m]``.

    The derivative of the exact pseudo-inverse, ``(I - P0 Jbar) dJbar^T A^-1 -
    P0 dJbar P0``, with ``Z = dJbar^T A^-1`` (n x m). ``t`` (m x m) is flat.
    """
    for r in range(m):  # row updates t[r] += x Z[q] + y P0[q]: no serial sums
        ra = a + r
        o = r * m
        for c in range(m):
            t[o + c] = 0.0
        for q in range(n):
            x = Gamma[ra, q]
            y = dJb[r, q]
            if x == 0.0 and y == 0.0:  # a joint this level does not move
                continue
            for c in range(m):
                t[o + c] += x * Z[q, c] + y * P0[q, a + c]
    for r in range(n):
        for c in range(m):
            dP[r, c] = Z[r, c]
        for q in range(m):
            p = P0[r, a + q]
            for c in range(m):
                dP[r, c] -= p * t[q * m + c]


@_jit
def _null_update(P0, a, dP, Gamma, dJb, m, n, N, dN, first, last):  # pragma: no cover
    """(4b): ``N -= P0 Jbar``, and unless ``last``, ``dN -= dP0 Jbar + P0 dJbar``.

    ``P0`` is ``Gp0[:, a:a+m]``, ``Jbar`` is ``Gamma[a:a+m]``, ``dP`` is n x m.
    With ``first`` the current ``N`` is ``I`` and ``dN`` is 0 (not read).
    In place: nothing on the right depends on ``N`` or ``dN``. Row updates as in
    :func:`_jbar`; a row ``r`` whose ``P0`` (and ``dP0``) entries are all 0 (a
    joint that does not move the level) is left as it is.
    """
    for r in range(n):
        if first:
            _identity_row(N, dN, r, n, last)
        if _zero_row(P0, r, a, dP, m, last):  # a joint the level does not move
            continue
        for q in range(m):
            p = P0[r, a + q]
            ra = a + q
            if last:
                for c in range(n):
                    N[r, c] -= p * Gamma[ra, c]
            else:
                dp = dP[r, q]
                for c in range(n):
                    y = Gamma[ra, c]
                    N[r, c] -= p * y
                    dN[r, c] -= dp * y + p * dJb[q, c]


# ----------------------------------------------------------- accurate level
@_jit
def _level_svd(Gamma, a, m, dJb, tau, lam2, Gp0, Gp, dP, need_dot):  # pragma: no cover
    """One level by a rank-revealing SVD (lost or ill-conditioned directions).

    ``Jbar = U S V^T``; singular values ``<= tau`` count as zero, so ``P0 =
    V S^+ U^T`` is the truncated pseudo-inverse (it builds ``N_{i+1}``, an
    orthogonal projector). With ``need_dot`` also ``dP0`` (constant-rank
    derivative) into ``dP[:, :m]``. ``P`` (damped least squares when ``lam2 > 0``)
    goes to ``Gp[:, a:a+m]``. Allocates: taken only on the ticks that need it.
    A non-finite ``Jbar`` gives NaN outputs (rank 0) instead of an SVD error.

    Returns:
        ``(rank, sigma_min, sigma_max)``.
    """
    n = Gamma.shape[1]
    Jb = np.ascontiguousarray(Gamma[a : a + m, :])
    if not np.isfinite(Jb).all():  # no SVD of NaN: NaN out, the tick reports it
        Gp0[:, a : a + m] = np.nan
        Gp[:, a : a + m] = np.nan
        dP[:, :m] = np.nan
        return 0, np.nan, np.nan
    U, s, Vt = np.linalg.svd(Jb, full_matrices=False)
    inv = np.zeros(m)
    kept = np.zeros(m)
    rank = 0
    for r in range(m):
        if s[r] > tau:
            inv[r] = 1.0 / s[r]
            kept[r] = s[r]
            rank += 1
    V = np.ascontiguousarray(Vt.T)
    Ut = np.ascontiguousarray(U.T)
    P0 = (V * inv) @ Ut
    Gp0[:, a : a + m] = P0
    if need_dot:
        dJ = np.ascontiguousarray(dJb[:m, :n])
        inv2 = inv * inv
        Z = dJ.T.copy() @ ((U * inv2) @ Ut)  # dJbar^T P^T P
        dP0 = Z - P0 @ (Jb @ Z + dJ @ P0)
        if rank < m:
            PPt = (V * inv2) @ Vt
            dP0 += PPt @ (dJ.T.copy() @ (np.eye(m) - Jb @ P0))
        dP[:, :m] = dP0
    if lam2 > 0.0:
        w = kept / (kept * kept + lam2)
        Gp[:, a : a + m] = (V * w) @ Ut
    else:
        Gp[:, a : a + m] = P0
    return rank, s[m - 1], s[0]


@_jit
def _damped_dot(Gamma, a, m, dJb, lam2, Gp, out):  # pragma: no cover - compiled
    """``dP = Z - P (Jbar Z + dJbar P)``, ``Z = dJbar^T B^-1``, ``B = A + lam2 I``.

    The derivative of the damped pseudo-inverse ``P = Gp[:, a:a+m]`` into
    ``out`` (n, m); only :func:`papc.priority.project` asks for it.
    """
    n = Gamma.shape[1]
    Jb = np.ascontiguousarray(Gamma[a : a + m, :])
    dJ = np.ascontiguousarray(dJb[:m, :n])
    P = np.ascontiguousarray(Gp[:, a : a + m])
    B = Jb @ Jb.T + lam2 * np.eye(m)
    Z = np.linalg.solve(B, dJ).T.copy()  # B symmetric: (B^-1 dJ)^T = dJ^T B^-1
    out[:, :] = Z - P @ (Jb @ Z + dJ @ P)


# ------------------------------------------------------------------- stages
@_jit
def _scratch_views(scratch, n, mt):  # pragma: no cover - compiled
    """The projection's work arrays, views of ``scratch`` (see scratch_size).

    Row blocks of one 2-D view for the matrices updated along rows (``dN``,
    ``dJbar``, ``Z``, ``dP0``), flat ``m_i x m_i`` matrices for ``A``, ``L``,
    ``T`` and ``1 / diag(L)``.
    """
    w = max(n, mt)
    if scratch.shape[0] < (3 * n + 2 * mt) * w + 3 * mt * mt + 2 * mt:
        raise ValueError("scratch: shorter than scratch_size(m, n)")
    S = scratch[: (3 * n + 2 * mt) * w].reshape((3 * n + 2 * mt, w))
    o = (3 * n + 2 * mt) * w
    A = scratch[o : o + mt * mt]  # Jbar Jbar^T
    L = scratch[o + mt * mt : o + 2 * mt * mt]  # Jacobi work, then Cholesky
    T = scratch[o + 2 * mt * mt : o + 3 * mt * mt]  # Jbar Z + dJbar P0
    dinv = scratch[o + 3 * mt * mt : o + 3 * mt * mt + mt]  # 1 / diag(L)
    # dN (n, n), dJbar (m_i, n), Z = dJbar^T A^-1 (n, m_i), dP0 (n, m_i)
    return (
        S[:n],
        S[n : n + mt],
        S[n + mt : 2 * n + mt],
        S[2 * n + mt : 3 * n + mt],
        A,
        L,
        T,
        dinv,
    )


@_jit
def _level_gram(J, Jd, i, a, m, N, dN, Gamma, dJb, A, L):  # pragma: no cover
    """(4c) ``Jbar = J_i N_i``, ``dJbar``; extreme eigenvalues of ``A = Jbar Jbar^T``.

    Returns ``(lo_ev, hi_ev, g3)``, ``g3`` the lower triangle of ``A`` when
    ``m == 3`` (kept in registers), else zeros (``A`` is in its buffer).
    """
    n = J.shape[1]
    if i == 0:
        for r in range(m):
            for c in range(n):
                Gamma[a + r, c] = J[a + r, c]
                dJb[r, c] = Jd[a + r, c]
    else:
        _jbar(J, Jd, a, m, N, dN, n, Gamma, dJb)
    if m == 3:
        g3 = _gram3(Gamma, a, n)
        lo_ev, hi_ev = _eig3(g3[0], g3[1], g3[2], g3[3], g3[4], g3[5])
        return lo_ev, hi_ev, g3
    for r in range(m):
        for s in range(r + 1):
            x = _dot_rows(Gamma, a + r, Gamma, a + s, n)
            A[r * m + s] = x
            A[s * m + r] = x
    lo_ev, hi_ev = _sym_eig_extremes(A, m, L)
    return lo_ev, hi_ev, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@_jit
def _level_cholesky(
    Gamma, a, m, dJb, g3, lam2, last, Gp0, Gp, Z, dP, A, L, T, dinv
):  # pragma: no cover - compiled
    """(5) by Cholesky of ``A``; False if a factorisation fails (then: SVD).

    ``P0 = Jbar^T A^-1`` (it builds ``N_{i+1}``), ``dP0 = Z - P0 (Jbar Z +
    dJbar P0)`` with ``Z = dJbar^T A^-1`` unless ``last``, and ``P`` from ``A +
    lam2 I`` (damped least squares) when damped.
    """
    n = Gamma.shape[1]
    if m == 3:
        a00, a10, a11, a20, a21, a22 = g3
        ok, f3 = _cholesky3(a00, a10, a11, a20, a21, a22, 0.0)
        if not ok:
            return False
        _solve3(f3, Gamma, a, n, Gp0, a)
        if not last:
            _solve3(f3, dJb, 0, n, Z, 0)
            _dpinv3(Gamma, a, dJb, Z, Gp0, n, dP)
        if lam2 > 0.0:
            ok, f3 = _cholesky3(a00, a10, a11, a20, a21, a22, lam2)
            if not ok:
                return False
            _solve3(f3, Gamma, a, n, Gp, a)
        return True
    if not _cholesky(A, m, 0.0, L, dinv):
        return False
    _solve_t(L, m, dinv, Gamma, a, n, Gp0, a)
    if not last:
        _solve_t(L, m, dinv, dJb, 0, n, Z, 0)
        _dpinv(Gamma, a, dJb, Z, Gp0, m, n, T, dP)
    if lam2 > 0.0:
        if not _cholesky(A, m, lam2, L, dinv):
            return False
        _solve_t(L, m, dinv, Gamma, a, n, Gp, a)
    return True


@_jit
def _store_derivatives(Gamma, a, m, dJb, dP, lam2, Gp, dGamma, Gpd):  # pragma: no cover
    """``dGamma`` rows and ``dGamma^+/dt`` columns of a level (``full`` only)."""
    n = Gamma.shape[1]
    for r in range(m):
        for c in range(n):
            dGamma[a + r, c] = dJb[r, c]
    if lam2 > 0.0:
        _damped_dot(Gamma, a, m, dJb, lam2, Gp, Gpd[:, a : a + m])
    else:
        for r in range(n):
            for c in range(m):
                Gpd[r, a + c] = dP[r, c]


@_jit
def project_levels(
    J,
    Jd,
    v,
    offs,
    lam2,
    rel_tol,
    cond2_max,
    Gamma,
    Gp,
    Gp0,
    Gdv,
    N,
    smin,
    smax,
    rank,
    solver,
    scratch,
    full,
    Ns,
    dNs,
    dGamma,
    Gpd,
):  # pragma: no cover - compiled
    """The k-level projection (4b)-(5) and its time derivative; see the module doc.

    Each level takes the Cholesky fast path (5) when it keeps full rank and
    ``cond(A_i) <= cond2_max`` (with and without damping), else a rank-revealing
    SVD (:func:`_level_svd`). Allocation-free on the fast path.

    Args:
        J: Stacked task Jacobians (m, n), level ``i`` in rows
            ``offs[i]:offs[i+1]``.
        Jd: Their time derivatives (m, n) [1/s].
        v: Joint velocities (n,).
        offs: int64 (k + 1,) row offsets of the levels, ``offs[k] == m``.
        lam2: Squared damping ``lambda^2`` (0: undamped).
        rel_tol: Relative rank tolerance (scale ``||J_i||_F``).
        cond2_max: Largest condition number of ``A_i = Jbar_i Jbar_i^T`` for the
            fast path (squared condition of ``Jbar_i``).
        Gamma: (m, n) output ``[Jbar_1; ...; Jbar_k]``.
        Gp: (n, m) output ``Gamma^+`` (damped when ``lam2 > 0``).
        Gp0: (n, m) output exact (truncated) pseudo-inverses.
        Gdv: (m,) output ``dGamma/dt v``.
        N: (n, n) output ``N_{k+1}``.
        smin: (k,) output smallest singular value of each ``Jbar_i``.
        smax: (k,) output largest singular value of each ``Jbar_i``.
        rank: int64 (k,) output rank of each ``Jbar_i``.
        solver: int64 (k,) output :data:`CHOLESKY` or :data:`SVD` per level.
        scratch: Contiguous float64 work array of ``scratch_size(m, n)``.
        full: Also write the four outputs below (what
            :func:`papc.priority.project` returns); the tick passes False and
            zero-size arrays.
        Ns: (k + 1, n, n) output ``N_1 .. N_{k+1}``.
        dNs: (k + 1, n, n) output their time derivatives.
        dGamma: (m, n) output ``dGamma/dt``.
        Gpd: (n, m) output ``dGamma^+/dt``.
    """
    mt, n = J.shape
    k = offs.shape[0] - 1
    dN, dJb, Z, dP, A, L, T, dinv = _scratch_views(scratch, n, mt)
    if k == 0 or full:
        for r in range(n):
            for c in range(n):
                N[r, c] = 1.0 if r == c else 0.0
                dN[r, c] = 0.0
    if full:
        Ns[0] = N
        dNs[0] = dN
    for i in range(k):
        a = offs[i]
        b = offs[i + 1]
        m = b - a
        last = i == k - 1 and not full  # the last level needs no dP0 nor dN
        lo_ev, hi_ev, g3 = _level_gram(J, Jd, i, a, m, N, dN, Gamma, dJb, A, L)
        sumsq = 0.0
        for r in range(a, b):
            sumsq += _dot_rows(J, r, J, r, n)
        tau = rel_tol * math.sqrt(sumsq)
        s_lo = math.sqrt(lo_ev) if lo_ev > 0.0 else 0.0
        s_hi = math.sqrt(hi_ev) if hi_ev > 0.0 else 0.0
        lo = lo_ev + lam2
        hi = hi_ev + lam2
        # the undamped A must be well conditioned too: P0 (and so N) comes from it
        fast = (
            s_lo > tau
            and lo > 0.0
            and hi <= cond2_max * lo
            and lo_ev > 0.0
            and hi_ev <= cond2_max * lo_ev
        ) and _level_cholesky(
            Gamma, a, m, dJb, g3, lam2, last, Gp0, Gp, Z, dP, A, L, T, dinv
        )
        if fast:
            smin[i], smax[i], rank[i], solver[i] = s_lo, s_hi, m, CHOLESKY
            if not lam2 > 0.0:
                for c in range(n):
                    for r in range(a, b):
                        Gp[c, r] = Gp0[c, r]
        else:
            rank[i], smin[i], smax[i] = _level_svd(
                Gamma, a, m, dJb, tau, lam2, Gp0, Gp, dP, not last
            )
            solver[i] = SVD
        for r in range(m):
            Gdv[a + r] = _dot_row_vec(dJb, r, v, n)
        if full:
            _store_derivatives(Gamma, a, m, dJb, dP, lam2, Gp, dGamma, Gpd)
        # (4b): N_{i+1} = N_i - P0 Jbar, dN_{i+1} = dN_i - (dP0 Jbar + P0 dJbar)
        first = i == 0 and not full
        if m == 3:
            _null_update3(Gp0, a, dP, Gamma, dJb, n, N, dN, first, last)
        else:
            _null_update(Gp0, a, dP, Gamma, dJb, m, n, N, dN, first, last)
        if full:
            Ns[i + 1] = N
            dNs[i + 1] = dN


@_jit
def integrate_zbar(
    J, X, v, Gamma, Gp0, offs, started, X_prev, C_prev, zbar, zbar_dot, C, dz
):  # pragma: no cover - compiled
    """Eq. (31) and (32): ``zbar`` by exact increments, ``zbar_dot = Gamma v``.

    The increments of level ``i`` remove what the higher levels' increments
    explain, through the trapezoidal coupling ``C = J Gamma^+`` (the exact
    pseudo-inverses: with damping ``Gamma^+`` differs from them). Only ``C``'s
    blocks below the diagonal (rows of level ``i``, columns of levels ``< i``)
    take part, so only they are computed; the other entries are set to 0. On the
    first tick (``started`` False) ``zbar = X``.

    Args:
        J: Stacked task Jacobians (m, n).
        X: Task values (m,).
        v: Joint velocities (n,).
        Gamma: (m, n) ``[Jbar_1; ...; Jbar_k]``.
        Gp0: (n, m) exact pseudo-inverses.
        offs: int64 (k + 1,) row offsets of the levels.
        started: False on the first tick.
        X_prev: (m,) ``X`` of the previous tick, updated.
        C_prev: (m, m) ``C`` of the previous tick (its blocks below the
            diagonal), updated.
        zbar: (m,) prioritized coordinates, updated.
        zbar_dot: (m,) output ``Gamma v``.
        C: (m, m) work: ``J Gamma^+`` below the block diagonal.
        dz: (m,) work: the increments.
    """
    mt, n = J.shape
    k = offs.shape[0] - 1
    for r in range(mt):
        zbar_dot[r] = _dot_row_vec(Gamma, r, v, n)
    for i in range(k):  # only the blocks below the diagonal are ever read
        a = offs[i]
        for r in range(a, offs[i + 1]):
            for c in range(a, mt):
                C[r, c] = 0.0
            if a == 0:
                continue
            for c in range(a):
                C[r, c] = 0.0
            for q in range(n):
                x = J[r, q]
                if x == 0.0:  # a joint that does not move this row
                    continue
                for c in range(a):
                    C[r, c] += x * Gp0[q, c]
    if not started:
        for r in range(mt):
            zbar[r] = X[r]
    else:
        for i in range(k):
            a = offs[i]
            b = offs[i + 1]
            for r in range(a, b):
                s = X[r] - X_prev[r]
                for c in range(a):
                    s -= 0.5 * (C[r, c] + C_prev[r, c]) * dz[c]
                dz[r] = s
                zbar[r] += s
    for r in range(mt):
        for c in range(mt):
            C_prev[r, c] = C[r, c]
        X_prev[r] = X[r]
