"""Stability of the separated periodic/aperiodic loop (section IV of the paper).

**A + p2 Ap Hurwitz is necessary for the constant (DC) behaviour but NOT
sufficient for stability (Theorem 1 of the paper is false as stated).**

The gains are diagonal, so every task coordinate of a separated level is one
scalar loop. With ``zbar_p = PASF(zbar)`` and ``zbar_a = zbar - zbar_p`` the
closed loop ``zbar'' = Kap (za_cmd - zbar_a) + Kav (...) + Kpp (zp_cmd - zbar_p)
+ Kpv (...)`` has the characteristic equation

    s^2 + Kav s + Kap + ((Kpp - Kap) + (Kpv - Kav) s) Fp(s) = 0,
    Fp(s) = rho Pi (1 + e^{-Pi s}) / ((rho Pi + 2) + (rho Pi - 2) e^{-Pi s}).

Multiplied by Fp's denominator over ``rho Pi + 2`` it is the entire
quasi-polynomial of neutral type

    h(s) = P0(s) + P1(s) e^{-Pi s},
    P0 = Pa + p2 dP,  P1 = -p1 Pa + p2 dP,
    Pa = s^2 + Kav s + Kap,  dP = (Kpp - Kap) + (Kpv - Kav) s,

with ``p1 = (2 - rho Pi)/(2 + rho Pi)``, ``p2 = rho Pi/(2 + rho Pi)``. ``P0`` is
the characteristic polynomial of ``A + p2 Ap``: the paper's Hurwitz hypothesis
looks at ``P0`` alone and ignores the delayed term. Since ``|p1| < 1`` the chain
of roots that every neutral equation has lies near ``Re s = ln|p1|/Pi < 0``
(these are the PASF's own modes, time constant about ``1/rho``).

What this module offers, per coordinate:

- :func:`hurwitz_check`: the paper's hypothesis (``A + p2 Ap`` Hurwitz, matrix
  form (36)). For non-negative gains it fails only when both position gains or
  both velocity gains vanish; the first puts a root at ``s = 0``, and every
  undamped loop we tried is unstable. Beyond that it says almost nothing: at
  DC ``Fp(0) = 1`` and ``h(0) = 2 p2 Kpp``, so even a Hurwitz ``A + p2 Ap`` with
  ``Kpp = 0`` leaves a root at ``s = 0``, and many Hurwitz gains are unstable.
- :func:`theorem1_conditions`: whether the proof's conditions (38)-(41) can be
  met. They cannot, even for the paper's own separated gains; the module
  computes by how much they are missed and gives a bound that no ``Q`` beats.
- :func:`exact_test`: the number of right-half-plane roots of ``h`` by the
  argument principle along the imaginary axis (narrow pass bands resolved),
  the rightmost root and the slowest time constant. This is the verdict.
- :func:`harmonic_condition`: the cheap pre-check
  ``(Kpp - w^2)(Kap - w^2) + Kpv Kav w^2 > 0`` at every harmonic
  ``w_k = 2 pi k / Pi``, ``k >= 1`` (necessary to first order in ``rho``).
- :func:`sampled_test`: the loop as the simulator runs it (semi-implicit Euler
  at ``dt``, zero-order hold, discrete PASF with a delay of ``Pi/dt`` samples),
  unstable roots counted by the argument principle on the unit circle.
- :func:`check_coordinate` / :func:`check_gains` bundle all of it.
- :func:`stability_map`: the exact test and the hypothesis over a 2-D grid of
  two parameters (e.g. ``kap`` x ``kav``), chunked through any ``map``-like
  function (``papc stability --map`` runs it on Dask): a
  :class:`StabilityMap` of the rightmost root's real part, the stable region
  and the points where the hypothesis holds but the loop is unstable.

Reconstruction of the proof's conditions (the OCR of (41) is damaged). With
``Q > 0`` and ``P`` solving (38) ``(A + p2 Ap)^T P + P (A + p2 Ap) + Q = 0``::

    (41a) lambda_min(Q) > sqrt(3 psi1 + 3 p2^2 psi2)
    (41b) r = psi1 / lambda_min(Q),  w = psi2 / lambda_min(Q)
    (41c) psi1 > 3 gamma p2^2 + p2^2 psi2
    (41d) psi2 > 3 gamma p1^2 / alpha
    (41e) gamma = lambda_max(P)^2 lambda_max(Ap^T Ap),  alpha = 1 - p1^2

(consistent with (46)-(47)). Taking ``psi1, psi2`` at their infima, (41) holds
for some admissible ``psi`` iff ``lambda_min(Q) > required`` with
``required^2 = 9 gamma p2^2 + 18 gamma p2^2 p1^2 / alpha``. Both sides scale
like ``Q``, so the test is on ``lambda_min(Q) / lambda_max(P)``; for any
eigenvalue ``lambda`` of ``A + p2 Ap`` that ratio is at most ``-2 Re lambda``,
which the module reports as an upper bound valid for every ``Q``. Even where
(41) can be met it certifies nothing: inequality (45) of the proof drops cross
terms, so the proof is not valid.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ._checks import gain_vector, positive
from ._jit import jit
from .exceptions import NonFiniteError, ParameterError, ShapeError

__all__ = [
    "MAP_PARAMETERS",
    "STATEMENT",
    "BuildVerdict",
    "CoordinateStability",
    "ExactTestResult",
    "HarmonicCondition",
    "HurwitzResult",
    "SampledTestResult",
    "StabilityMap",
    "StabilityReport",
    "Theorem1Conditions",
    "build_verdict",
    "characteristic_function",
    "check_coordinate",
    "check_gains",
    "echo_ratio",
    "exact_test",
    "harmonic_condition",
    "hurwitz_check",
    "sampled_test",
    "stability_map",
    "theorem1_conditions",
]

STATEMENT = (
    "A + p2 Ap Hurwitz is necessary for the constant (DC) behaviour but NOT "
    "sufficient for stability (Theorem 1 of the paper is false as stated)"
)
"""The one-line verdict on the paper's Theorem 1, repeated in every report."""

_PI = math.pi
_REQUIREMENT_41 = (
    "(41a) lambda_min(Q) > sqrt(3 psi1 + 3 p2^2 psi2) with (41c) "
    "psi1 > 3 gamma p2^2 + p2^2 psi2, (41d) psi2 > 3 gamma p1^2/alpha, "
    "(41e) gamma = lambda_max(P)^2 lambda_max(Ap^T Ap), alpha = 1 - p1^2"
)
_SAMPLES_PER_PERIOD = 32  # base grid: points per 2 pi turn of the delay term
_ARG_STEP = _PI / 4  # refine wherever the argument moves more than this
_ZERO_SAFETY = 0.5  # refine wherever a step exceeds this times |f / f'|
_LOCAL_OFFSETS = np.geomspace(1e-3, 30.0, 12)


# ----------------------------------------------------------------------------
# Private helpers: PASF coefficients, the characteristic quasi-polynomial
# ----------------------------------------------------------------------------


def _coefficients(period: float, rho: float) -> tuple[float, float]:
    """PASF coefficients ``(p1, p2)`` of (28)."""
    x = rho * period
    return (2.0 - x) / (2.0 + x), x / (2.0 + x)


def _fp(s: np.ndarray, period: float, rho: float) -> np.ndarray:
    """Periodic-pass filter ``Fp(s)`` of (26a) for complex ``s``."""
    e = np.exp(-period * s)
    x = rho * period
    return x * (1.0 + e) / ((x + 2.0) + (x - 2.0) * e)


def _pval(c: np.ndarray, s: Any) -> Any:
    """Value of the quadratic with descending coefficients ``c`` at ``s``."""
    return (c[0] * s + c[1]) * s + c[2]


def _pabs(c: np.ndarray, s: Any) -> Any:
    """Sum of the magnitudes of the terms of the quadratic (a rounding scale)."""
    a = np.abs(s)
    return (np.abs(c[0]) * a + np.abs(c[1])) * a + np.abs(c[2])


def _pder(c: np.ndarray, s: Any) -> Any:
    """Derivative of the quadratic with descending coefficients ``c``."""
    return 2.0 * c[0] * s + c[1]


def _pshift(c: np.ndarray, sigma: float) -> np.ndarray:
    """Coefficients of ``P(s + sigma)`` for the quadratic ``P``."""
    return np.array(
        [c[0], c[1] + 2.0 * c[0] * sigma, c[2] + c[1] * sigma + c[0] * sigma**2]
    )


def _proots(c: np.ndarray) -> np.ndarray:
    """Roots of a quadratic with descending coefficients (leading may be 0)."""
    if c[0] != 0.0:
        return np.roots(c).astype(complex)
    if c[1] != 0.0:
        return np.array([-c[2] / c[1]], dtype=complex)
    return np.zeros(0, dtype=complex)


class _Loop:
    """One scalar loop: gains, PASF coefficients, ``h = P0 + P1 e^{-Pi s}``."""

    __slots__ = (
        "chain",
        "dp",
        "kap",
        "kav",
        "kpp",
        "kpv",
        "p0",
        "p1",
        "p1q",
        "p2",
        "pa",
        "period",
        "pp",
        "rho",
    )

    def __init__(
        self, kpp: float, kpv: float, kap: float, kav: float, period: float, rho: float
    ) -> None:
        self.kpp, self.kpv, self.kap, self.kav = kpp, kpv, kap, kav
        self.period, self.rho = period, rho
        self.p1, self.p2 = _coefficients(period, rho)
        self.pa = np.array([1.0, kav, kap])
        self.pp = np.array([1.0, kpv, kpp])
        self.dp = np.array([0.0, kpv - kav, kpp - kap])
        self.p0 = self.pa + self.p2 * self.dp
        self.p1q = -self.p1 * self.pa + self.p2 * self.dp
        # abscissa of the neutral root chain (difference operator 1 - p1 e^{-Pi s})
        self.chain = math.log(abs(self.p1)) / period if self.p1 != 0.0 else -math.inf

    def h(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``h(s)``, ``h'(s)`` and a magnitude scale ``|P0| + |P1 e^{-Pi s}|``."""
        e = np.exp(-self.period * s)
        a = _pval(self.p0, s)
        b = _pval(self.p1q, s) * e
        d = (
            _pder(self.p0, s)
            + (_pder(self.p1q, s) - self.period * _pval(self.p1q, s)) * e
        )
        scale = _pabs(self.p0, s) + _pabs(self.p1q, s) * np.abs(e)
        return a + b, d, scale


# ----------------------------------------------------------------------------
# Argument principle: adaptive unwrapping of the argument along a contour
# ----------------------------------------------------------------------------


def _adaptive_arg(
    func: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
    t: np.ndarray,
    max_rounds: int = 80,
    max_points: int = 4_000_000,
) -> tuple[float, np.ndarray, np.ndarray, bool, bool]:
    """Continuous change of ``arg F(t)`` over the sorted grid ``t``, refined.

    ``func(t)`` returns ``F(t)`` and ``dist(t)``, an estimate of the distance
    (in ``t``) to the nearest zero of ``F`` (``|F / F'|``). An interval is
    bisected while the argument moves more than pi/4 across it or it is longer
    than half the distance estimate at its ends.

    Returns:
        (change of the argument [rad], final grid, F on it, a zero of F is on
        the contour, refinement converged).
    """
    val, dist = func(t)
    tiny = 1e-13 * max(1.0, float(np.max(np.abs(t))))
    on_contour = bool(np.any(val == 0))
    converged = False
    for _ in range(max_rounds):
        dphi = np.angle(val[1:] * np.conj(val[:-1]))
        step = np.diff(t)
        bad = (np.abs(dphi) > _ARG_STEP) | (
            step > _ZERO_SAFETY * np.minimum(dist[:-1], dist[1:])
        )
        short = step < tiny
        if np.any(bad & short):
            on_contour = True
        bad &= ~short
        if not np.any(bad) or t.size > max_points:
            converged = not np.any(bad)
            break
        idx = np.flatnonzero(bad)
        mid = 0.5 * (t[idx] + t[idx + 1])
        v_new, d_new = func(mid)
        on_contour = on_contour or bool(np.any(v_new == 0))
        t = np.insert(t, idx + 1, mid)
        val = np.insert(val, idx + 1, v_new)
        dist = np.insert(dist, idx + 1, d_new)
    total = float(np.sum(np.angle(val[1:] * np.conj(val[:-1]))))
    return total, t, val, on_contour, converged


def _grid(
    lo: float,
    hi: float,
    step: float,
    centers: np.ndarray,
    func: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
) -> np.ndarray:
    """Uniform grid on [lo, hi] plus geometric clusters around ``centers``.

    The cluster around a center (a harmonic, where a pass band sits) has the
    local scale ``|F / F'|`` at the center, i.e. about the distance to the
    near-harmonic root, from 1e-3 to 30 times it.
    """
    n = max(2, math.ceil((hi - lo) / step) + 1)
    parts = [np.linspace(lo, hi, n)]
    if centers.size:
        _, scale = func(centers)
        scale = np.clip(scale, 1e-14 * max(1.0, hi), step)
        off = scale[:, None] * _LOCAL_OFFSETS[None, :]
        parts += [centers, (centers[:, None] + off).ravel()]
        parts.append((centers[:, None] - off).ravel())
    t = np.concatenate(parts)
    return np.unique(np.clip(t, lo, hi))


def _mag2_coeffs(c: np.ndarray) -> np.ndarray:
    """``|P(jw)|^2`` as a polynomial in ``x = w^2`` (descending), ``P`` real."""
    return np.array([c[0] ** 2, c[1] ** 2 - 2.0 * c[0] * c[2], c[2] ** 2])


@dataclass(frozen=True)
class _Count:
    """Result of one argument-principle count (private)."""

    n: int
    on_contour: bool
    reliable: bool
    cutoff: float
    points: int
    w: np.ndarray
    absval: np.ndarray


def _count_right(loop: _Loop, sigma: float) -> _Count:
    """Number of roots of ``h`` with ``Re s > sigma`` (needs sigma > chain).

    Contour: the line ``Re s = sigma`` closed by a half circle at infinity. With
    ``g = h / (s - sigma + 1)^2`` and conjugate symmetry,
    ``N = (1/pi) [Arg g(sigma + jR) - (phi(R) - phi(0))]`` as ``R -> inf``, phi
    the continuous argument of ``g(sigma + jw)``. Beyond the cutoff ``W`` where
    ``|P1| e^{-Pi sigma} <= q |P0|`` (q < 1) the factor ``1 + P1 e / P0`` stays in
    the disc of radius q about 1 and cannot wind, so the tail ``[W, inf)`` is
    added exactly from the roots of ``P0`` instead of being sampled.
    """
    period = loop.period
    e_sig = math.exp(-period * sigma)
    lead = abs(loop.p1) * e_sig
    if lead >= 1.0:  # pragma: no cover - guarded by the callers
        raise ValueError("contour left of the neutral chain")
    q = 0.5 * (1.0 + lead)
    p0s = _pshift(loop.p0, sigma)
    p1s = _pshift(loop.p1q, sigma) * e_sig
    dcoef = q**2 * _mag2_coeffs(p0s) - _mag2_coeffs(p1s)
    xr = np.roots(dcoef) if np.any(dcoef != 0) else np.zeros(0)
    xr = xr[np.abs(xr.imag) <= 1e-9 * np.maximum(1.0, np.abs(xr))].real
    cutoff = math.sqrt(max(float(np.max(xr)), 0.0)) if xr.size else 0.0
    turn = 2.0 * _PI / period
    w_end = 1.05 * cutoff + 2.0 * turn

    def func(w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s = 1j * w
        e = np.exp(-1j * period * w)
        a1 = _pval(p1s, s)
        val = _pval(p0s, s) + a1 * e
        der = _pder(p0s, s) + (_pder(p1s, s) - period * a1) * e
        return val, np.abs(val) / np.maximum(np.abs(der), 1e-300)

    step = turn / _SAMPLES_PER_PERIOD
    centers = np.arange(0.0, w_end, 0.5 * turn)
    w = _grid(0.0, w_end, step, centers, func)
    dphi, w, val, on_contour, converged = _adaptive_arg(func, w)
    s_end = 1j * w_end
    ratio = _pval(p1s, s_end) / _pval(p0s, s_end) * np.exp(-1j * period * w_end)
    a_end = float(np.angle(1.0 + ratio))
    tail = 0.0
    for r in _proots(p0s):
        arg = float(np.angle(s_end - r))
        if (s_end - r).real < 0 and arg < 0:
            arg += 2.0 * _PI  # branch continuous up to +j infinity
        tail += 0.5 * _PI - arg
    n_real = (-dphi - tail + _PI + a_end) / _PI
    n = round(n_real)
    reliable = converged and abs(n_real - n) < 0.05
    return _Count(n, on_contour, reliable, cutoff, w.size, w, np.abs(val))


def _newton(
    func: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]],
    z0: np.ndarray,
    max_step: Callable[[np.ndarray], np.ndarray],
    iters: int = 60,
) -> np.ndarray:
    """Vectorised Newton iteration; returns the starts that converged, refined."""
    z = np.asarray(z0, dtype=complex).copy()
    with np.errstate(all="ignore"):
        for _ in range(iters):
            f, df, _ = func(z)
            step = np.where(df != 0, f / np.where(df != 0, df, 1.0), 0.0)
            lim = max_step(z)
            big = np.abs(step) > lim
            step[big] *= lim[big] / np.abs(step[big])
            step[~np.isfinite(step)] = 0.0
            z = z - step
            if np.all(np.abs(step) <= 1e-14 * (1.0 + np.abs(z))):
                break
        f, _, scale = func(z)
        ok = np.isfinite(z) & (np.abs(f) <= 1e-9 * np.maximum(scale, 1e-300))
    return z[ok]


def _dedupe(roots: np.ndarray) -> np.ndarray:
    """Unique roots with ``Im >= 0`` (conjugates implied), rightmost first."""
    if roots.size == 0:
        return roots
    r = np.where(roots.imag < 0, np.conj(roots), roots)
    r = np.where(np.abs(r.imag) <= 1e-9 * (1.0 + np.abs(r)), r.real + 0j, r)
    scale = 1e-8 * (1.0 + np.abs(r))
    kr, ki = np.round(r.real / scale), np.round(r.imag / scale)
    order = np.lexsort((kr, ki))
    r = r[order]
    tol = 1e-7 * (1.0 + np.abs(r))
    keep = np.ones(r.size, dtype=bool)
    keep[1:] = np.abs(np.diff(r)) > tol[1:]
    r = r[keep]
    return r[np.argsort(-r.real, kind="stable")]


def _multiplicity(roots: np.ndarray, sigma: float) -> int:
    """Number of roots right of ``sigma`` counting the implied conjugates."""
    right = roots[roots.real > sigma]
    return int(np.sum(np.where(right.imag > 0, 2, 1)))


def _find_roots(loop: _Loop, count: _Count) -> np.ndarray:
    """Roots of ``h`` from Newton starts: harmonics, chain, polynomials, minima."""
    period = loop.period
    turn = 2.0 * _PI / period
    w_max = max(count.cutoff * 1.05 + 2.0 * turn, 8.0 * turn)
    half = np.arange(0.0, w_max, 0.5 * turn)
    starts = [1j * half]
    if math.isfinite(loop.chain):
        starts.append(loop.chain + 1j * half)
    for c in (loop.p0, loop.pa, loop.pp, loop.p1q):
        starts.append(_proots(c))
    a = count.absval
    if a.size > 2:
        i = np.flatnonzero((a[1:-1] < a[:-2]) & (a[1:-1] <= a[2:])) + 1
        if i.size > 4000:
            i = i[np.argsort(a[i])[:4000]]
        starts.append(1j * count.w[i])
    z0 = np.concatenate(starts)

    def limit(z: np.ndarray) -> np.ndarray:
        return np.maximum(0.5 * turn, 0.25 * np.abs(z))

    return _dedupe(_newton(loop.h, z0, limit))


# ----------------------------------------------------------------------------
# Input checks
# ----------------------------------------------------------------------------


def _scalar_gain(value: object, name: str) -> float:
    """A gain as a finite float >= 0."""
    if isinstance(value, bool) or np.ndim(value) != 0:
        raise ShapeError(f"{name}: expected a scalar gain, got {value!r}")
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        raise ParameterError(
            f"{name}: expected a number, got {type(value).__name__} {value!r}"
        ) from exc
    if not math.isfinite(x):
        raise NonFiniteError(f"{name}: expected a finite gain, got {value!r}")
    if x < 0:
        raise ParameterError(f"{name}: expected a gain >= 0, got {value!r}")
    return x


def _filter_params(period: object, rho: object) -> tuple[float, float]:
    return positive(period, "period"), positive(rho, "rho")


def _step(dt: object, period: float) -> float:
    h = positive(dt, "dt")
    if h > period:
        raise ParameterError(
            f"dt: expected a step <= period ({period} s), got {dt!r} s"
        )
    return h


def _gain_vectors(
    kpp: ArrayLike, kpv: ArrayLike, kap: ArrayLike, kav: ArrayLike
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Gains as vectors of one common length; scalars broadcast."""
    values = {"kpp": kpp, "kpv": kpv, "kap": kap, "kav": kav}
    n = 1
    for name, v in values.items():
        nd = np.ndim(v)
        if nd > 1:
            raise ShapeError(f"{name}: expected a scalar or a vector, got {nd}-D")
        if nd == 1:
            n = int(np.shape(v)[0])
            break
    out = [gain_vector(v, n, name) for name, v in values.items()]
    return out[0], out[1], out[2], out[3]


# ----------------------------------------------------------------------------
# Results
# ----------------------------------------------------------------------------


@dataclass(frozen=True)
class HurwitzResult:
    """The paper's hypothesis: is ``A + p2 Ap`` Hurwitz?

    Attributes:
        hurwitz: True if every eigenvalue has a negative real part.
        margin: Largest real part of the eigenvalues [1/s]; negative = Hurwitz.
        eigenvalues: Eigenvalues of ``A + p2 Ap`` [1/s].
        p2: PASF coefficient ``p2`` used.
    """

    hurwitz: bool
    margin: float
    eigenvalues: tuple[complex, ...]
    p2: float


@dataclass(frozen=True)
class Theorem1Conditions:
    """Whether the proof's conditions (38)-(41) can be met (reconstructed).

    ``Q`` is normalised so that ``lambda_max(P) = 1``; (41) is invariant under a
    scaling of ``Q``, so the numbers are comparable between gains.

    Attributes:
        hurwitz: Whether ``A + p2 Ap`` is Hurwitz (else (38) has no P > 0).
        met: Whether (41) holds for some admissible ``psi1, psi2`` with the
            best ``Q`` found (or the ``Q`` given).
        requirement: The inequality of (41), in words.
        lambda_min_q: Achieved ``lambda_min(Q)`` (with ``lambda_max(P) = 1``).
        required: Infimum of ``sqrt(3 psi1 + 3 p2^2 psi2)`` over admissible
            ``psi``: (41a) needs ``lambda_min_q > required``.
        missed_by: ``required - lambda_min_q``; positive means (41) is missed.
        factor: ``required / lambda_min_q``; above 1 means missed.
        upper_bound: ``2 min(-Re lambda(A + p2 Ap))``: no ``Q`` at all gives
            ``lambda_min(Q) / lambda_max(P)`` above it.
        provably_unmeetable: ``required >= upper_bound``: (41) fails for every
            ``Q``, whatever the search found.
        gamma: ``lambda_max(P)^2 lambda_max(Ap^T Ap)`` of (41e).
        alpha: ``1 - p1^2`` of (41e).
        psi1: Infimum of admissible ``psi1`` (41c).
        psi2: Infimum of admissible ``psi2`` (41d).
        r: ``psi1 / lambda_min(Q)`` of (41b).
        w: ``psi2 / lambda_min(Q)`` of (41b).
        ap_norm: Spectral norm of ``Ap``.
        q_identity_ratio: ``lambda_min(Q) / lambda_max(P)`` for ``Q = I``.
        q: The ``Q`` used (rows).
        p: The ``P`` of (38) (rows).
        searched: True if ``Q`` was optimised, False if given by the caller.
    """

    hurwitz: bool
    met: bool
    requirement: str
    lambda_min_q: float
    required: float
    missed_by: float
    factor: float
    upper_bound: float
    provably_unmeetable: bool
    gamma: float
    alpha: float
    psi1: float
    psi2: float
    r: float
    w: float
    ap_norm: float
    q_identity_ratio: float
    q: tuple[tuple[float, ...], ...]
    p: tuple[tuple[float, ...], ...]
    searched: bool

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (non-finite numbers as None)."""
        out: dict[str, Any] = {}
        for key, value in self.__dict__.items():
            if isinstance(value, float):
                out[key] = _json_float(value)
            elif key in ("q", "p"):
                out[key] = [[_json_float(x) for x in row] for row in value]
            else:
                out[key] = value
        return out


@dataclass(frozen=True)
class HarmonicCondition:
    """``(Kpp - w^2)(Kap - w^2) + Kpv Kav w^2 > 0`` at ``w_k = 2 pi k / Pi``, k >= 1.

    It is the sign of ``Re(Pp / Pa)`` at the harmonic; the near-harmonic root
    sits near ``j w_k - rho Pp/Pa``, so the condition is necessary to first
    order in ``rho`` (a cheap pre-check; the exact test is the verdict).

    Attributes:
        ok: The condition holds at every harmonic.
        violations: Harmonic numbers ``k`` where it fails.
        worst_value: Smallest value over the harmonics [1/s^4].
        worst_harmonic: ``k`` of the smallest value.
    """

    ok: bool
    violations: tuple[int, ...]
    worst_value: float
    worst_harmonic: int


@dataclass(frozen=True)
class ExactTestResult:
    """Roots of the characteristic quasi-polynomial of one coordinate.

    Attributes:
        stable: No root in the closed right half-plane.
        rhp_roots: Number of roots with ``Re s > 0`` (argument principle).
        rightmost_root: Root with the largest real part [1/s]. When no root
            is right of ``chain_abscissa`` the real parts of the neutral chain's
            roots (at ever higher frequency) accumulate there and no rightmost
            root exists: then ``chain_abscissa + 0j`` is given and
            ``rightmost_is_limit`` is True.
        rightmost_is_limit: ``rightmost_root`` is the chain's accumulation
            abscissa, not a root.
        spectral_abscissa: Supremum of the real parts of the roots,
            ``max(Re of the roots found, chain_abscissa)`` [1/s]; the chain's
            roots approach their abscissa like ``1/w^2``, so roots slightly
            right of it at frequencies beyond the search may be missed by
            that much.
        chain_abscissa: ``ln|p1| / Pi``, where the neutral chain accumulates [1/s].
        slowest_time_constant: ``-1 / spectral_abscissa`` [s]; inf if not < 0.
        on_axis: A root lies on the imaginary axis (to rounding): marginal.
        reliable: The counts came out as integers and the root search agrees.
        cutoff_frequency: Frequency beyond which the loop cannot wind [rad/s].
        samples: Number of points on the imaginary axis.
        harmonic: The harmonic pre-check.
        roots: Roots found (``Im >= 0``, conjugates implied), rightmost first.
    """

    stable: bool
    rhp_roots: int
    rightmost_root: complex
    rightmost_is_limit: bool
    spectral_abscissa: float
    chain_abscissa: float
    slowest_time_constant: float
    on_axis: bool
    reliable: bool
    cutoff_frequency: float
    samples: int
    harmonic: HarmonicCondition
    roots: tuple[complex, ...]


@dataclass(frozen=True)
class SampledTestResult:
    """The loop as sampled at ``dt`` (semi-implicit Euler, discrete PASF).

    Attributes:
        stable: No root on or outside the unit circle.
        unstable_roots: Number of roots with ``|z| > 1``.
        spectral_radius: Largest ``|z|`` of the roots found (Newton from the
            continuous roots) or of the filter chain; an estimate.
        growth_rate: ``ln(spectral_radius) / dt`` [1/s], comparable with
            ``ExactTestResult.spectral_abscissa``.
        dt: Sampling step [s].
        delay_samples: Delay ``Pi / dt`` in samples, as used (integer part).
        fractional_delay: Fraction of a sample, linearly interpolated (0 when
            ``Pi / dt`` is an integer to within 1e-9).
        on_circle: A root lies on the unit circle (to rounding).
        reliable: The count came out as an integer.
    """

    stable: bool
    unstable_roots: int
    spectral_radius: float
    growth_rate: float
    dt: float
    delay_samples: int
    fractional_delay: float
    on_circle: bool
    reliable: bool


@dataclass(frozen=True)
class CoordinateStability:
    """Everything known about the stability of one task coordinate.

    Attributes:
        kpp: Periodic position gain [1/s^2].
        kpv: Periodic velocity gain [1/s].
        kap: Aperiodic position gain [1/s^2].
        kav: Aperiodic velocity gain [1/s].
        hurwitz: ``A + p2 Ap`` Hurwitz (the paper's hypothesis).
        hurwitz_margin: Largest real part of its eigenvalues [1/s].
        theorem1_conditions_met: Whether (41) can be met.
        theorem1: Detail of (38)-(41).
        exact_stable: Verdict of the exact test.
        rhp_roots: Right-half-plane roots of the characteristic equation.
        rightmost_root: Rightmost root [1/s] (see
            :attr:`ExactTestResult.rightmost_root`).
        slowest_time_constant: ``-1 / spectral abscissa`` [s] (inf if unstable).
        harmonic_condition_ok: The harmonic pre-check holds.
        sampled_stable: Verdict for the sampled loop, None without ``dt``.
        exact: Detail of the exact test.
        sampled: Detail of the sampled test, None without ``dt``.
    """

    kpp: float
    kpv: float
    kap: float
    kav: float
    hurwitz: bool
    hurwitz_margin: float
    theorem1_conditions_met: bool
    theorem1: Theorem1Conditions
    exact_stable: bool
    rhp_roots: int
    rightmost_root: complex
    slowest_time_constant: float
    harmonic_condition_ok: bool
    sampled_stable: bool | None
    exact: ExactTestResult
    sampled: SampledTestResult | None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary of the headline numbers of this coordinate."""
        z = self.rightmost_root
        s = self.sampled
        return {
            "kpp": self.kpp,
            "kpv": self.kpv,
            "kap": self.kap,
            "kav": self.kav,
            "hurwitz": self.hurwitz,
            "hurwitz_margin": _json_float(self.hurwitz_margin),
            "theorem1_conditions_met": self.theorem1_conditions_met,
            "theorem1": self.theorem1.to_dict(),
            "exact_stable": self.exact_stable,
            "rhp_roots": self.rhp_roots,
            "rightmost_root": [_json_float(z.real), _json_float(z.imag)],
            "rightmost_is_limit": self.exact.rightmost_is_limit,
            "spectral_abscissa": _json_float(self.exact.spectral_abscissa),
            "slowest_time_constant": _json_float(self.slowest_time_constant),
            "harmonic_condition_ok": self.harmonic_condition_ok,
            "harmonic_violations": list(self.exact.harmonic.violations),
            "sampled_stable": self.sampled_stable,
            "sampled_unstable_roots": None if s is None else s.unstable_roots,
            "sampled_spectral_radius": None if s is None else s.spectral_radius,
        }


@dataclass(frozen=True)
class StabilityReport:
    """Stability of a level (or any set of coordinates), coordinate by coordinate.

    Attributes:
        coordinates: One :class:`CoordinateStability` per task coordinate.
        period: PASF period ``Pi`` [s].
        rho: PASF separation frequency [rad/s].
        dt: Sampling step of the sampled check [s], or None.
        theorem1_matrix: (38)-(41) for the whole matrix form (36) of all
            coordinates together, ``Q`` searched over block-diagonal matrices.
    """

    coordinates: tuple[CoordinateStability, ...]
    period: float
    rho: float
    dt: float | None
    theorem1_matrix: Theorem1Conditions

    @property
    def hurwitz(self) -> bool:
        """``A + p2 Ap`` Hurwitz for every coordinate (the paper's hypothesis)."""
        return all(c.hurwitz for c in self.coordinates)

    @property
    def theorem1_conditions_met(self) -> bool:
        """The proof's conditions (41) can be met for every coordinate."""
        return all(c.theorem1_conditions_met for c in self.coordinates)

    @property
    def exact_stable(self) -> bool:
        """Every coordinate's loop is asymptotically stable (the verdict)."""
        return all(c.exact_stable for c in self.coordinates)

    @property
    def sampled_stable(self) -> bool | None:
        """Every sampled loop is stable; None without ``dt``."""
        if self.dt is None:
            return None
        return all(bool(c.sampled_stable) for c in self.coordinates)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary.

        Keys ``hurwitz``, ``theorem1_conditions_met``, ``exact_stable`` (all
        coordinates), ``rhp_roots`` and ``rightmost_root`` (``[re, im]``) per
        coordinate, plus ``sampled_stable``, margins, time constants, the
        parameters, ``coordinates`` (per-coordinate dictionaries) and ``note``.
        """
        cs = self.coordinates
        return {
            "hurwitz": self.hurwitz,
            "theorem1_conditions_met": self.theorem1_conditions_met,
            "exact_stable": self.exact_stable,
            "sampled_stable": self.sampled_stable,
            "rhp_roots": [c.rhp_roots for c in cs],
            "rightmost_root": [
                [_json_float(c.rightmost_root.real), _json_float(c.rightmost_root.imag)]
                for c in cs
            ],
            "hurwitz_margin": [_json_float(c.hurwitz_margin) for c in cs],
            "slowest_time_constant": [_json_float(c.slowest_time_constant) for c in cs],
            "harmonic_condition_ok": [c.harmonic_condition_ok for c in cs],
            "theorem1_factor": [_json_float(c.theorem1.factor) for c in cs],
            "period": self.period,
            "rho": self.rho,
            "dt": self.dt,
            "theorem1_matrix": self.theorem1_matrix.to_dict(),
            "coordinates": [c.to_dict() for c in cs],
            "note": STATEMENT,
        }

    def format_text(self) -> str:
        """A human-readable report, one line per coordinate, and the verdict."""
        lines = [
            f"Stability of the separated loop (Pi = {self.period:g} s, "
            f"rho = {self.rho:g} rad/s"
            + (f", dt = {self.dt:g} s)" if self.dt is not None else ")"),
            f"Note: {STATEMENT}.",
            "",
            f"{'i':>2} {'Kpp':>8} {'Kpv':>6} {'Kap':>8} {'Kav':>6} | {'Hurwitz':>7} "
            f"{'(41) met':>8} {'x short':>9} | {'exact':>6} {'RHP':>3} "
            f"{'rightmost root':>22} {'T slow [s]':>10} {'harm':>4}"
            + (f" | {'sampled':>7}" if self.dt is not None else ""),
        ]
        for i, c in enumerate(self.coordinates):
            z = c.rightmost_root
            line = (
                f"{i:>2} {c.kpp:>8g} {c.kpv:>6g} {c.kap:>8g} {c.kav:>6g} | "
                f"{_yn(c.hurwitz):>7} {_yn(c.theorem1_conditions_met):>8} "
                f"{_short(c.theorem1.factor):>9} | {_yn(c.exact_stable):>6} "
                f"{c.rhp_roots:>3} {_root_text(z, c.exact.rightmost_is_limit):>22} "
                f"{c.slowest_time_constant:>10.4g} {_yn(c.harmonic_condition_ok):>4}"
            )
            if self.dt is not None:
                line += f" | {_yn(bool(c.sampled_stable)):>7}"
            lines.append(line)
        lines += [
            "",
            f"A + p2 Ap Hurwitz (paper's hypothesis): {_yn(self.hurwitz)}",
            f"Proof's conditions (41) can be met:     "
            f"{_yn(self.theorem1_conditions_met)}"
            f" (matrix form: {_yn(self.theorem1_matrix.met)}, "
            f"missed by a factor {_short(self.theorem1_matrix.factor)})",
            f"Exact test (argument principle):        {_yn(self.exact_stable)}",
        ]
        if self.dt is not None:
            lines.append(
                f"Sampled loop at dt = {self.dt:g} s:        "
                f"{_yn(bool(self.sampled_stable))}"
            )
        lines.append(
            "'x short' = required / achieved lambda_min(Q) in (41a) (> 1: missed); "
            "T slow includes the PASF's own modes (about 1/rho)."
        )
        if any(c.exact.rightmost_is_limit for c in self.coordinates):
            lines.append(
                "* no rightmost root: the real parts of the PASF's root chain "
                "accumulate at ln|p1|/Pi."
            )
        return "\n".join(lines)


def _root_text(z: complex, is_limit: bool) -> str:
    return f"{z.real:+.4g} {z.imag:+.4g}j" + ("*" if is_limit else "")


def _yn(flag: bool) -> str:
    return "yes" if flag else "no"


def _short(x: float) -> str:
    return "-" if not math.isfinite(x) else f"{x:.3g}"


def _json_float(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


# ----------------------------------------------------------------------------
# The paper's hypothesis and the proof's conditions
# ----------------------------------------------------------------------------


def _matrices(
    kpp: np.ndarray, kpv: np.ndarray, kap: np.ndarray, kav: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``A`` and ``Ap`` of (36) for ``xi = [zbar; zbar_dot]``."""
    n = kpp.size
    a = np.zeros((2 * n, 2 * n))
    a[:n, n:] = np.eye(n)
    a[n:, :n] = -np.diag(kap)
    a[n:, n:] = -np.diag(kav)
    ap = np.zeros((2 * n, 2 * n))
    ap[n:, :n] = np.diag(kap - kpp)
    ap[n:, n:] = np.diag(kav - kpv)
    return a, ap


def hurwitz_check(
    kpp: ArrayLike,
    kpv: ArrayLike,
    kap: ArrayLike,
    kav: ArrayLike,
    period: float,
    rho: float,
) -> HurwitzResult:
    """The paper's hypothesis of Theorem 1: is ``A + p2 Ap`` Hurwitz?

    ``A = [[0, I], [-Kap, -Kav]]``, ``Ap = [[0, 0], [Kap - Kpp, Kav - Kpv]]`` (36),
    ``p2 = rho Pi / (2 + rho Pi)``. This is necessary for the constant (DC)
    behaviour but NOT sufficient for stability: use :func:`exact_test`.

    Args:
        kpp: Periodic position gains [1/s^2] (scalar or vector).
        kpv: Periodic velocity gains [1/s].
        kap: Aperiodic position gains [1/s^2].
        kav: Aperiodic velocity gains [1/s].
        period: PASF period ``Pi`` [s].
        rho: PASF separation frequency [rad/s].

    Returns:
        Whether it is Hurwitz, the margin (max real part) and the eigenvalues.

    Raises:
        ShapeError: If gain vectors differ in length or are not 1-D.
        NonFiniteError: If a gain is NaN or infinite.
        ParameterError: If a gain is negative, or period / rho not finite > 0.
    """
    gp, gv, ga, gav = _gain_vectors(kpp, kpv, kap, kav)
    per, rh = _filter_params(period, rho)
    _, p2 = _coefficients(per, rh)
    a, ap = _matrices(gp, gv, ga, gav)
    ev = np.linalg.eigvals(a + p2 * ap)
    margin = float(np.max(ev.real))
    return HurwitzResult(margin < 0, margin, tuple(complex(x) for x in ev), p2)


def _lyapunov(ac: np.ndarray, q: np.ndarray) -> np.ndarray:
    """P of (38): ``Ac^T P + P Ac + Q = 0``."""
    from scipy import linalg  # imported on first use: 0.3 s at import

    p = linalg.solve_continuous_lyapunov(ac.T, -q)
    return 0.5 * (p + p.T)


def _ratio(ac: np.ndarray, q: np.ndarray) -> tuple[float, np.ndarray]:
    """``lambda_min(Q) / lambda_max(P)`` (or -inf if P is not positive definite)."""
    p = _lyapunov(ac, q)
    lp = np.linalg.eigvalsh(p)
    if not np.all(np.isfinite(lp)) or lp[0] <= 0:
        return -math.inf, p
    return float(np.linalg.eigvalsh(q)[0] / lp[-1]), p


def _best_q(ac: np.ndarray) -> tuple[np.ndarray, float]:
    """Search ``Q = L L^T`` (L = [[1, 0], [a, e^b]]) maximising the ratio (2x2)."""

    def q_of(x: np.ndarray) -> np.ndarray:
        lo = np.array([[1.0, 0.0], [x[0], math.exp(min(max(x[1], -30.0), 30.0))]])
        return lo @ lo.T

    def obj(x: np.ndarray) -> float:
        r, _ = _ratio(ac, q_of(x))
        return -r if math.isfinite(r) else 1e300

    from scipy import optimize  # imported on first use

    best_x, best = np.zeros(2), obj(np.zeros(2))
    for x0 in ((0.0, 0.0), (0.0, -4.0), (0.0, 4.0), (1.0, 2.0), (-1.0, 2.0)):
        res = optimize.minimize(
            obj,
            np.array(x0),
            method="Nelder-Mead",
            options={"xatol": 1e-7, "fatol": 1e-12, "maxiter": 600},
        )
        if res.fun < best:
            best, best_x = float(res.fun), np.asarray(res.x)
    return q_of(best_x), -best


def _conditions(
    ac: np.ndarray,
    ap: np.ndarray,
    q: np.ndarray,
    p1: float,
    p2: float,
    upper: float,
    q_identity_ratio: float,
    searched: bool,
) -> Theorem1Conditions:
    """Evaluate (38)-(41) for one ``Q`` (normalised so lambda_max(P) = 1)."""
    p = _lyapunov(ac, q)
    lp = np.linalg.eigvalsh(p)
    alpha = 1.0 - p1**2
    ap_norm = float(np.linalg.norm(ap, 2))
    if lp[0] <= 0 or not np.all(np.isfinite(lp)):
        return _not_hurwitz(p1, ap_norm, upper, hurwitz=True)
    q, p = q / lp[-1], p / lp[-1]
    lq = float(np.linalg.eigvalsh(q)[0])
    gamma = ap_norm**2  # lambda_max(P)^2 = 1 after normalisation
    psi2 = 3.0 * gamma * p1**2 / alpha
    psi1 = 3.0 * gamma * p2**2 + p2**2 * psi2
    required = math.sqrt(3.0 * psi1 + 3.0 * p2**2 * psi2)
    return Theorem1Conditions(
        hurwitz=True,
        met=lq > required,
        requirement=_REQUIREMENT_41,
        lambda_min_q=lq,
        required=required,
        missed_by=required - lq,
        factor=required / lq if lq > 0 else math.inf,
        upper_bound=upper,
        provably_unmeetable=required >= upper,
        gamma=gamma,
        alpha=alpha,
        psi1=psi1,
        psi2=psi2,
        r=psi1 / lq,
        w=psi2 / lq,
        ap_norm=ap_norm,
        q_identity_ratio=q_identity_ratio,
        q=tuple(tuple(float(x) for x in row) for row in q),
        p=tuple(tuple(float(x) for x in row) for row in p),
        searched=searched,
    )


def _not_hurwitz(
    p1: float, ap_norm: float, upper: float, *, hurwitz: bool = False
) -> Theorem1Conditions:
    nan = math.nan
    return Theorem1Conditions(
        hurwitz=hurwitz,
        met=False,
        requirement=_REQUIREMENT_41,
        lambda_min_q=nan,
        required=nan,
        missed_by=nan,
        factor=math.inf,
        upper_bound=upper,
        provably_unmeetable=True,
        gamma=nan,
        alpha=1.0 - p1**2,
        psi1=nan,
        psi2=nan,
        r=nan,
        w=nan,
        ap_norm=ap_norm,
        q_identity_ratio=nan,
        q=(),
        p=(),
        searched=False,
    )


def _theorem1(
    gp: np.ndarray,
    gv: np.ndarray,
    ga: np.ndarray,
    gav: np.ndarray,
    per: float,
    rh: float,
    q: np.ndarray | None,
    per_coordinate: tuple[Theorem1Conditions, ...] | None = None,
) -> Theorem1Conditions:
    p1, p2 = _coefficients(per, rh)
    a, ap = _matrices(gp, gv, ga, gav)
    ac = a + p2 * ap
    ev = np.linalg.eigvals(ac)
    upper = float(2.0 * np.min(-ev.real))
    ap_norm = float(np.linalg.norm(ap, 2))
    if np.max(ev.real) >= 0:
        return _not_hurwitz(p1, ap_norm, upper)
    n = gp.size
    ident_ratio, _ = _ratio(ac, np.eye(2 * n))
    if q is not None:
        return _conditions(ac, ap, q, p1, p2, upper, ident_ratio, searched=False)
    # Best block-diagonal Q: each coordinate's best Q scaled so that its
    # lambda_max(P_i) = 1; then lambda_max(P) = 1, lambda_min(Q) = min ratio_i,
    # which is the optimum over block-diagonal Q.
    blocks: list[np.ndarray] = []
    for i in range(n):
        if per_coordinate is not None and per_coordinate[i].q:
            blocks.append(np.array(per_coordinate[i].q))
            continue
        aci = np.array([[0.0, 1.0], [-(ga[i] + p2 * (gp[i] - ga[i])), 0.0]])
        aci[1, 1] = -(gav[i] + p2 * (gv[i] - gav[i]))
        qi, _ = _best_q(aci)
        _, pi_ = _ratio(aci, qi)
        blocks.append(qi / np.linalg.eigvalsh(pi_)[-1])
    qfull = np.zeros((2 * n, 2 * n))
    for i, b in enumerate(blocks):
        idx = np.array([i, n + i])
        qfull[np.ix_(idx, idx)] = b
    return _conditions(ac, ap, qfull, p1, p2, upper, ident_ratio, searched=True)


def theorem1_conditions(
    kpp: ArrayLike,
    kpv: ArrayLike,
    kap: ArrayLike,
    kav: ArrayLike,
    period: float,
    rho: float,
    q: ArrayLike | None = None,
) -> Theorem1Conditions:
    """Whether the proof's conditions (38)-(41) can be met (reconstructed).

    Solves the Lyapunov equation (38) for ``P`` with scipy, then checks (41a)
    with ``psi1, psi2`` at the infima allowed by (41c)-(41d). Without ``q`` the
    free matrix ``Q`` is searched (per coordinate a Nelder-Mead search over
    ``Q = L L^T``; block-diagonal across coordinates) and the best is
    reported, together with an upper bound that holds for every ``Q``. Even if
    met, (41) would certify nothing: the proof's step (45) is wrong.

    Args:
        kpp: Periodic position gains [1/s^2] (scalar or vector).
        kpv: Periodic velocity gains [1/s].
        kap: Aperiodic position gains [1/s^2].
        kav: Aperiodic velocity gains [1/s].
        period: PASF period ``Pi`` [s].
        rho: PASF separation frequency [rad/s].
        q: Optional symmetric positive definite ``Q`` (2n x 2n, ordering
            ``[zbar; zbar_dot]``) to use instead of the search.

    Returns:
        Requirement, achieved value, shortfall and the intermediate numbers.

    Raises:
        ShapeError: If gain vectors differ in length or ``q`` has the wrong shape.
        NonFiniteError: If a gain or ``q`` holds NaN or infinity.
        ParameterError: If a gain is negative, period / rho not finite > 0, or
            ``q`` is not symmetric positive definite.
    """
    gp, gv, ga, gav = _gain_vectors(kpp, kpv, kap, kav)
    per, rh = _filter_params(period, rho)
    qm = None
    if q is not None:
        n2 = 2 * gp.size
        try:
            qm = np.asarray(q, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ShapeError(f"q: expected a ({n2}, {n2}) matrix, got {q!r}") from exc
        if qm.shape != (n2, n2):
            raise ShapeError(f"q: expected shape ({n2}, {n2}), got {qm.shape}")
        if not np.all(np.isfinite(qm)):
            raise NonFiniteError("q: expected finite values, got NaN or infinity")
        lam = np.linalg.eigvalsh(0.5 * (qm + qm.T))[0]
        if not np.allclose(qm, qm.T, rtol=1e-10, atol=1e-12) or lam <= 0:
            raise ParameterError(
                f"q: expected a symmetric positive definite matrix, got smallest "
                f"eigenvalue {lam:g} (asymmetry {np.max(np.abs(qm - qm.T)):g})"
            )
    return _theorem1(gp, gv, ga, gav, per, rh, qm)


# ----------------------------------------------------------------------------
# The exact test
# ----------------------------------------------------------------------------


def characteristic_function(
    s: ArrayLike,
    kpp: float,
    kpv: float,
    kap: float,
    kav: float,
    period: float,
    rho: float,
    *,
    entire: bool = False,
) -> np.ndarray:
    """Characteristic function of one coordinate's closed loop at complex ``s``.

    ``s^2 + Kav s + Kap + ((Kpp - Kap) + (Kpv - Kav) s) Fp(s)``; with
    ``entire=True`` the entire quasi-polynomial ``P0(s) + P1(s) e^{-Pi s}``
    (the former times Fp's denominator over ``rho Pi + 2``), which has the same
    zeros and no poles.

    Args:
        s: Complex frequencies [1/s].
        kpp: Periodic position gain [1/s^2].
        kpv: Periodic velocity gain [1/s].
        kap: Aperiodic position gain [1/s^2].
        kav: Aperiodic velocity gain [1/s].
        period: PASF period ``Pi`` [s].
        rho: PASF separation frequency [rad/s].
        entire: Return the entire form.

    Returns:
        Complex values, shaped like ``s``.

    Raises:
        ShapeError: If a gain is not a scalar.
        NonFiniteError: If a gain is NaN or infinite.
        ParameterError: If a gain is negative or period / rho not finite > 0.
    """
    loop = _loop(kpp, kpv, kap, kav, period, rho)
    z = np.asarray(s, dtype=complex)
    if entire:
        return loop.h(z)[0]
    return _pval(loop.pa, z) + _pval(loop.dp, z) * _fp(z, loop.period, loop.rho)


def _loop(
    kpp: object, kpv: object, kap: object, kav: object, period: object, rho: object
) -> _Loop:
    per, rh = _filter_params(period, rho)
    return _Loop(
        _scalar_gain(kpp, "kpp"),
        _scalar_gain(kpv, "kpv"),
        _scalar_gain(kap, "kap"),
        _scalar_gain(kav, "kav"),
        per,
        rh,
    )


def harmonic_condition(
    kpp: float, kpv: float, kap: float, kav: float, period: float
) -> HarmonicCondition:
    """The pre-check ``(Kpp - w^2)(Kap - w^2) + Kpv Kav w^2 > 0`` at each harmonic.

    ``w_k = 2 pi k / Pi``, ``k >= 1``. As a polynomial in ``x = w^2`` it can be
    negative only between its two roots, so finitely many harmonics are checked.
    (At ``k = 0`` the value ``Kpp Kap`` is never negative.)

    Args:
        kpp: Periodic position gain [1/s^2].
        kpv: Periodic velocity gain [1/s].
        kap: Aperiodic position gain [1/s^2].
        kav: Aperiodic velocity gain [1/s].
        period: PASF period ``Pi`` [s].

    Returns:
        Whether it holds, the failing harmonics and the worst value.

    Raises:
        ShapeError: If a gain is not a scalar.
        NonFiniteError: If a gain is NaN or infinite.
        ParameterError: If a gain is negative or the period not finite > 0.
    """
    gp, gv = _scalar_gain(kpp, "kpp"), _scalar_gain(kpv, "kpv")
    ga, gav = _scalar_gain(kap, "kap"), _scalar_gain(kav, "kav")
    per = positive(period, "period")
    return _harmonic(gp, gv, ga, gav, per)


def _harmonic(
    kpp: float, kpv: float, kap: float, kav: float, period: float
) -> HarmonicCondition:
    turn = 2.0 * _PI / period
    b = kpp + kap - kpv * kav
    disc = b * b - 4.0 * kpp * kap
    x_hi = 0.5 * (b + math.sqrt(disc)) if disc >= 0 else 0.0
    k_max = max(1, math.ceil(math.sqrt(max(x_hi, 0.0)) / turn) + 1)
    k = np.arange(1, k_max + 1)
    x = (k * turn) ** 2
    val = (kpp - x) * (kap - x) + kpv * kav * x
    i = int(np.argmin(val))
    return HarmonicCondition(
        ok=bool(np.all(val > 0)),
        violations=tuple(int(j) for j in k[val <= 0]),
        worst_value=float(val[i]),
        worst_harmonic=int(k[i]),
    )


def _exact(loop: _Loop) -> ExactTestResult:
    h0 = float(loop.h(np.array([0.0 + 0j]))[0][0].real)  # = 2 p2 Kpp
    origin = h0 == 0.0
    sigma0 = 1e-9 if origin else 0.0  # a root at s = 0 is not counted as RHP
    c0 = _count_right(loop, sigma0)
    roots = _find_roots(loop, c0)
    if origin:
        roots = _dedupe(np.concatenate([roots, [0j]]))
    chain = loop.chain
    reliable = c0.reliable
    sig_star = float(roots[0].real) if roots.size else -math.inf
    spectral = max(sig_star, chain)
    delta = 0.1 * abs(chain) if math.isfinite(chain) else 1e-3 * (1 + abs(sig_star))
    sig_v = spectral + delta
    cv = _count_right(loop, sig_v)
    if cv.n != _multiplicity(roots, sig_v):
        # Roots missed by Newton: bracket the rightmost real part by counting.
        lo, hi = sig_v, sig_v + max(1.0, abs(sig_v))
        for _ in range(60):
            if _count_right(loop, hi).n == 0:
                break
            lo, hi = hi, hi + 2.0 * (hi - lo)
        for _ in range(48):
            mid = 0.5 * (lo + hi)
            if _count_right(loop, mid).n > 0:
                lo = mid
            else:
                hi = mid
            if hi - lo <= 1e-10 * (1.0 + abs(hi)):
                break
        cl = _count_right(loop, lo)
        j = np.argsort(cl.absval)[:50]

        def limit(z: np.ndarray) -> np.ndarray:
            return np.full(z.shape, 0.1 * (1.0 + abs(lo)))

        extra = _newton(loop.h, lo + 1j * cl.w[j], limit)
        roots = _dedupe(np.concatenate([roots, extra]))
        spectral = max(float(roots[0].real) if roots.size else -math.inf, chain)
        reliable = reliable and _count_right(loop, spectral + delta).n == 0
    n_rhp = c0.n
    if _multiplicity(roots, sigma0) != n_rhp:
        reliable = False
    on_axis = (
        origin
        or c0.on_contour
        or bool(
            roots.size and np.any(np.abs(roots.real) <= 1e-10 * (1.0 + np.abs(roots)))
        )
    )
    found = float(roots[0].real) if roots.size else -math.inf
    is_limit = found < chain - 1e-9 * (1.0 + abs(chain))
    rightmost = complex(chain, 0.0) if is_limit else complex(roots[0])
    stable = n_rhp == 0 and not on_axis and spectral < 0
    tau = -1.0 / spectral if spectral < 0 else math.inf
    return ExactTestResult(
        stable=stable,
        rhp_roots=n_rhp,
        rightmost_root=rightmost,
        rightmost_is_limit=is_limit,
        spectral_abscissa=spectral,
        chain_abscissa=chain,
        slowest_time_constant=tau,
        on_axis=on_axis,
        reliable=reliable,
        cutoff_frequency=c0.cutoff,
        samples=c0.points + cv.points,
        harmonic=_harmonic(loop.kpp, loop.kpv, loop.kap, loop.kav, loop.period),
        roots=tuple(complex(z) for z in roots[:64]),
    )


def exact_test(
    kpp: float, kpv: float, kap: float, kav: float, period: float, rho: float
) -> ExactTestResult:
    """Exact stability test of one coordinate's separated loop.

    Counts the roots of ``h(s) = P0(s) + P1(s) e^{-Pi s}`` (see the module) in
    ``Re s > 0`` by the argument principle along the imaginary axis. The axis is
    sampled uniformly (32 points per turn of ``e^{-j Pi w}``) plus geometric
    clusters at every (half-)harmonic ``k pi / Pi``, where the pass bands
    (width about ``rho``) put roots close to the axis, and refined until the
    argument moves less than pi/4 per step and every step is shorter than half
    the local distance to a zero, ``|h / h'|``. Sampling stops at the cutoff
    ``W`` beyond which ``|P1(jw)| <= q |P0(jw)|`` with ``q = (1 + |p1|)/2 < 1``:
    there ``h = P0 (1 + P1 e / P0)`` cannot wind around 0 and the remaining
    change of argument is added in closed form from the roots of ``P0``.

    The rightmost root is refined by Newton's method from ``j w_k`` at every
    harmonic (where the roots sit near ``j w_k - rho Pp/Pa``), from the neutral
    chain, from the roots of ``P0``, ``Pa``, ``Pp`` and ``P1`` and from the
    minima of ``|h|`` on the axis, and checked by a second count right of it
    (bisection on the abscissa if that count finds more).

    Args:
        kpp: Periodic position gain [1/s^2].
        kpv: Periodic velocity gain [1/s].
        kap: Aperiodic position gain [1/s^2].
        kav: Aperiodic velocity gain [1/s].
        period: PASF period ``Pi`` [s].
        rho: PASF separation frequency [rad/s].

    Returns:
        Number of RHP roots, the rightmost root, the slowest time constant and
        the harmonic pre-check.

    Raises:
        ShapeError: If a gain is not a scalar.
        NonFiniteError: If a gain is NaN or infinite.
        ParameterError: If a gain is negative or period / rho not finite > 0.
    """
    return _exact(_loop(kpp, kpv, kap, kav, period, rho))


# ----------------------------------------------------------------------------
# The sampled loop
# ----------------------------------------------------------------------------


class _Sampled:
    """Discrete loop in ``w = z - 1``: ``c = Q0(w) + Q1(w) d``, ``d = z^-L0 (1-f+f/z)``.

    Writing the quadratics in ``w = z - 1`` keeps their small coefficients
    (``K dt^2``, ``D dt``) exact near ``z = 1``, where everything happens.
    """

    def __init__(self, loop: _Loop, dt: float) -> None:
        lf = loop.period / dt
        l0 = round(lf)
        if abs(lf - l0) <= 1e-9 * max(1.0, lf):
            self.l0, self.f = int(l0), 0.0
        else:
            self.l0 = math.floor(lf)
            self.f = lf - self.l0
        self.dt = dt
        self.p1 = loop.p1
        # (z - 1)^2 + K dt^2 z + D dt (z - 1) = w^2 + (K dt^2 + D dt) w + K dt^2
        pa = np.array([1.0, loop.kap * dt * dt + loop.kav * dt, loop.kap * dt * dt])
        dkp, dkv = loop.kpp - loop.kap, loop.kpv - loop.kav
        dp = np.array([0.0, dkp * dt * dt + dkv * dt, dkp * dt * dt])
        self.q0 = pa + loop.p2 * dp
        self.q1 = -loop.p1 * pa + loop.p2 * dp

    def c(
        self, w: np.ndarray, zl: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``c``, ``dc/dz`` and a rounding scale at ``z = 1 + w``.

        ``zl`` is ``z^-L0`` if the caller has it accurately (on a circle).
        """
        z = 1.0 + w
        if zl is None:
            zl = np.exp(-self.l0 * np.log1p(w))
        f = self.f
        d = zl * ((1.0 - f) + f / z) if f else zl
        dd = -self.l0 * d / z - (f * zl / (z * z) if f else 0.0)
        a = _pval(self.q0, w)
        b = _pval(self.q1, w)
        val = a + b * d
        der = _pder(self.q0, w) + _pder(self.q1, w) * d + b * dd
        return val, der, _pabs(self.q0, w) + _pabs(self.q1, w) * np.abs(d)

    def _dense_intervals(self, r: float, q: float) -> list[tuple[float, float]]:
        """Intervals of theta in [0, pi] where ``|Q1 d / Q0| >= q`` may hold.

        With ``u = 1 - cos(theta)`` and ``w = r e^{j theta} - 1``:
        ``|w|^2 = (r-1)^2 + 2 r u`` and ``Re w = (r-1) - r u``, so ``|Q(w)|^2``
        and ``|d|^2`` are polynomials in ``u``; their sign test
        ``q^2 |Q0|^2 - |Q1|^2 |d|^2`` is evaluated on a geometric grid of ``u``
        (1e-40 .. 2) and every cell touching a non-positive value is kept.
        """
        pm = np.polynomial.polynomial
        w2 = np.array([(r - 1.0) ** 2, 2.0 * r])
        rw = np.array([r - 1.0, -r])
        rw2 = pm.polysub(2.0 * pm.polymul(rw, rw), w2)

        def mag2(b: np.ndarray) -> np.ndarray:
            b2, b1, b0 = b
            out = pm.polyadd(b2 * b2 * pm.polymul(w2, w2), b1 * b1 * w2)
            out = pm.polyadd(out, [b0 * b0])
            out = pm.polyadd(out, 2.0 * b2 * b1 * pm.polymul(w2, rw))
            out = pm.polyadd(out, 2.0 * b1 * b0 * rw)
            return pm.polyadd(out, 2.0 * b2 * b0 * rw2)

        f = self.f
        dmag = r ** (-2.0 * self.l0) * np.array(
            [(1 - f) ** 2 + f * f / (r * r) + 2 * f * (1 - f) / r, -2 * f * (1 - f) / r]
        )
        dpoly = pm.polysub(q * q * mag2(self.q0), pm.polymul(mag2(self.q1), dmag))
        u = np.concatenate([[0.0], np.geomspace(1e-40, 2.0, 4000)])
        dense = pm.polyval(u, dpoly) <= 0
        cell = dense[:-1] | dense[1:]
        cell = (
            cell
            | np.concatenate([[False], cell[:-1]])
            | np.concatenate([cell[1:], [False]])
        )
        theta = 2.0 * np.arcsin(np.sqrt(np.clip(u, 0.0, 2.0) / 2.0))
        theta[-1] = _PI
        out: list[tuple[float, float]] = []
        i = 0
        while i < cell.size:
            if not cell[i]:
                i += 1
                continue
            j = i
            while j + 1 < cell.size and cell[j + 1]:
                j += 1
            out.append((float(theta[i]), float(theta[j + 1])))
            i = j + 1
        return out

    def count_outside(self, radius: float = 1.0) -> tuple[int, bool, bool]:
        """Roots of the characteristic polynomial outside ``|z| = radius``.

        The polynomial ``z^m c(z)`` (degree ``m + 2``, ``m = L0`` or ``L0 + 1``)
        has ``m + n_in(Q0) + wind(F)`` zeros inside, ``F = 1 + Q1 d / Q0``, so
        ``n_out(Q0) - wind(F)`` outside. By conjugate symmetry ``wind(F)`` is
        the change of ``arg F`` over ``theta in [0, pi]`` divided by pi. Where
        ``|Q1 d / Q0| < q < 1``, ``F`` stays in the disc of radius ``q`` about 1
        and the change is the principal difference; the other intervals are
        sampled (32 points per turn of ``z^-L``, clusters at every
        half-harmonic ``k pi / L``) and refined as in the continuous test.
        """
        r = radius
        ldelay = self.l0 + self.f
        lead = abs(self.p1) * r ** (-ldelay)
        q = 0.5 * (1.0 + lead) if lead < 1.0 else 0.999

        def func(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            w = (r - 1.0) + r * np.expm1(1j * theta)
            zl = r ** (-self.l0) * np.exp(-1j * self.l0 * theta)
            val, der, _ = self.c(w, zl)
            fval = val / _pval(self.q0, w)
            return fval, np.abs(val) / np.maximum(np.abs(der) * r, 1e-300)

        turn = 2.0 * _PI / ldelay
        step = turn / _SAMPLES_PER_PERIOD
        total, last = 0.0, 0.0
        on_circle, converged = False, True
        for a, b in self._dense_intervals(r, q):
            fa, _ = func(np.array([last, a]))
            total += float(np.angle(fa[1] * np.conj(fa[0])))  # sparse gap
            k0, k1 = math.ceil(a / (0.5 * turn)), math.floor(b / (0.5 * turn))
            centers = np.arange(k0, k1 + 1) * 0.5 * turn
            grid = _grid(a, b, step, centers, func)
            dphi, _, _, onc, conv = _adaptive_arg(func, grid)
            total += dphi
            on_circle = on_circle or onc
            converged = converged and conv
            last = b
        fa, _ = func(np.array([last, _PI]))
        total += float(np.angle(fa[1] * np.conj(fa[0])))
        wind_real = total / _PI
        wind = round(wind_real)
        n_out_q0 = int(np.sum(np.abs(1.0 + _proots(self.q0)) > r))
        reliable = converged and abs(wind_real - wind) < 0.05
        return n_out_q0 - wind, on_circle, reliable

    def spectral_radius(self, s_roots: np.ndarray) -> float:
        """Largest ``|z|`` over Newton-refined ``exp(s dt)`` and the chain."""
        chain = abs(self.p1) ** (1.0 / (self.l0 + self.f)) if self.p1 != 0 else 0.0
        if s_roots.size == 0:
            return chain
        w0 = np.expm1(np.concatenate([s_roots, np.conj(s_roots)]) * self.dt)

        def limit(w: np.ndarray) -> np.ndarray:
            return np.full(w.shape, _PI / (self.l0 + self.f))

        w = _newton(self.c, w0, limit)
        return max(float(np.max(np.abs(1.0 + w))) if w.size else 0.0, chain)


def _sampled(loop: _Loop, dt: float, s_roots: np.ndarray) -> SampledTestResult:
    sd = _Sampled(loop, dt)
    n, on_circle, reliable = sd.count_outside(1.0)
    radius = sd.spectral_radius(s_roots)
    return SampledTestResult(
        stable=n == 0 and not on_circle,
        unstable_roots=n,
        spectral_radius=radius,
        growth_rate=math.log(radius) / dt if radius > 0 else -math.inf,
        dt=dt,
        delay_samples=sd.l0,
        fractional_delay=sd.f,
        on_circle=on_circle,
        reliable=reliable,
    )


def sampled_test(
    kpp: float,
    kpv: float,
    kap: float,
    kav: float,
    period: float,
    rho: float,
    dt: float,
) -> SampledTestResult:
    """Stability of the loop as sampled at ``dt`` (what the simulator runs).

    Per tick: the discrete PASF ``xi_p[n] = p1 xi_p[n-L] + p2 xi[n] + p2 xi[n-L]``
    on ``xi = [z; v]`` with ``L = Pi/dt`` (snapped to an integer within 1e-9,
    otherwise the delayed sample is interpolated linearly), the law (29) with
    zero commands, then ``v+ = v + dt u``, ``z+ = z + dt v+``. The characteristic
    equation ``(z-1)^2 + (Kap + dKp Fp(z)) dt^2 z + (Kav + dKv Fp(z)) dt (z-1) = 0``
    has degree about ``L + 2`` (30002 for the paper), too high to root; its
    roots outside the unit circle are counted by the argument principle (see
    ``count_outside`` in the source) and the spectral radius is estimated by
    Newton's method from ``exp(s dt)`` at the continuous roots.

    Args:
        kpp: Periodic position gain [1/s^2].
        kpv: Periodic velocity gain [1/s].
        kap: Aperiodic position gain [1/s^2].
        kav: Aperiodic velocity gain [1/s].
        period: PASF period ``Pi`` [s].
        rho: PASF separation frequency [rad/s].
        dt: Control and integration step [s], at most ``period``.

    Returns:
        Number of unstable roots and the spectral radius estimate.

    Raises:
        ShapeError: If a gain is not a scalar.
        NonFiniteError: If a gain is NaN or infinite.
        ParameterError: If a gain is negative, period / rho / dt not finite > 0,
            or dt > period.
    """
    loop = _loop(kpp, kpv, kap, kav, period, rho)
    h = _step(dt, loop.period)
    c0 = _count_right(loop, 0.0 if loop.kpp > 0 else 1e-9)
    return _sampled(loop, h, _find_roots(loop, c0))


# ----------------------------------------------------------------------------
# Build-time checks: the verdict a controller needs, and the predicted echo
# ----------------------------------------------------------------------------

_ECHO_MAX_SAMPLES = 200_000  # per period, for the echo simulation
_ECHO_STEP_FRACTION = 0.1  # step <= this / the loop's fastest rate


@jit
def _echo_kernel(kpp, kpv, kap, kav, p1, p2, n, h, n_push):  # pragma: no cover
    """Two periods of the scalar loop after a push; ``(first, echo)`` peaks.

    Per sample (step ``h``, ``n`` samples a period): the discrete PASF on
    ``[z; z']``, the law (29) with zero commands plus a unit acceleration
    during the first ``n_push`` samples, semi-implicit Euler. The same loop
    without separation (``Kpp = Kap``, ``Kpv = Kav``) runs alongside;
    ``first`` is the largest ``|z|`` of the first period, ``echo`` the largest
    difference of the two responses over the second.
    """
    hz = np.zeros(n)
    hv = np.zeros(n)
    pz = np.zeros(n)
    pv = np.zeros(n)
    z = 0.0
    v = 0.0
    y = 0.0
    w = 0.0
    first = 0.0
    echo = 0.0
    for k in range(2 * n):
        i = k % n
        zp = p1 * pz[i] + p2 * (z + hz[i])
        vp = p1 * pv[i] + p2 * (v + hv[i])
        hz[i] = z
        hv[i] = v
        pz[i] = zp
        pv[i] = vp
        push = 1.0 if k < n_push else 0.0
        u = -kpp * zp - kpv * vp - kap * (z - zp) - kav * (v - vp) + push
        v += h * u
        z += h * v
        w += h * (-kap * y - kav * w + push)
        y += h * w
        if k < n:
            first = max(first, abs(z))
        else:
            echo = max(echo, abs(z - y))
    return first, echo


def echo_ratio(
    kpp: float, kpv: float, kap: float, kav: float, period: float, rho: float
) -> float:
    """Predicted echo of a push one period later, relative to the push's effect.

    The scalar closed loop of one coordinate (zero commands) is pushed by a
    constant acceleration during the first half period and released. The PASF
    lets part of the displacement into the periodic part, whose (stiffer)
    gains act on it again one period later through the delay line: the
    *echo* is the largest deviation over the second period that the
    separation adds (the response minus that of the same loop without
    separation, aperiodic gains only), divided by the largest displacement
    over the first. About ``2 p2 |Kpp - Kap| / Kap`` for slow pushes; e.g.
    0.15 for the paper's x, y gains and 0.79 for ``Kpp, Kpv = 400, 40``,
    ``Kap, Kav = 25, 10``, ``Pi = 2 s``, ``rho = 0.05``.

    The loop is sampled at ``h = Pi / ceil(Pi / h0)`` with ``h0`` one tenth of
    the inverse of its fastest rate (at most 1 ms; at most 200000 samples a
    period), semi-implicit Euler.

    Args:
        kpp: Periodic position gain [1/s^2].
        kpv: Periodic velocity gain [1/s].
        kap: Aperiodic position gain [1/s^2].
        kav: Aperiodic velocity gain [1/s].
        period: PASF period ``Pi`` [s].
        rho: PASF separation frequency [rad/s].

    Returns:
        The echo as a fraction of the push's displacement (inf if that is 0).

    Raises:
        ShapeError: If a gain is not a scalar.
        NonFiniteError: If a gain is NaN or infinite.
        ParameterError: If a gain is negative or period / rho not finite > 0.
    """
    loop = _loop(kpp, kpv, kap, kav, period, rho)
    fast = max(math.sqrt(loop.kpp), math.sqrt(loop.kap), loop.kpv, loop.kav, 1e-12)
    h0 = min(1e-3, _ECHO_STEP_FRACTION / fast)
    n = min(max(2, math.ceil(loop.period / h0)), _ECHO_MAX_SAMPLES)
    first, echo = _echo_kernel(
        loop.kpp,
        loop.kpv,
        loop.kap,
        loop.kav,
        loop.p1,
        loop.p2,
        n,
        loop.period / n,
        n // 2,
    )
    return echo / first if first > 0 else math.inf


@dataclass(frozen=True)
class BuildVerdict:
    """The checks a controller runs on one coordinate when it is built.

    Attributes:
        stable: ``exact_stable`` and (with ``dt``) ``sampled_stable``.
        exact_stable: Verdict of :func:`exact_test`.
        rhp_roots: Its right-half-plane roots.
        rightmost_root: Its rightmost root [1/s].
        sampled_stable: Verdict of :func:`sampled_test` at ``dt``, or None.
        sampled_unstable_roots: Its roots outside the unit circle, or None.
        growth_rate: The sampled loop's ``ln(spectral radius) / dt`` [1/s], or
            None.
        echo: :func:`echo_ratio` (NaN when the loop is unstable).
    """

    stable: bool
    exact_stable: bool
    rhp_roots: int
    rightmost_root: complex
    sampled_stable: bool | None
    sampled_unstable_roots: int | None
    growth_rate: float | None
    echo: float


@functools.lru_cache(maxsize=4096)
def _build_verdict(
    kpp: float,
    kpv: float,
    kap: float,
    kav: float,
    period: float,
    rho: float,
    dt: float | None,
) -> BuildVerdict:
    loop = _Loop(kpp, kpv, kap, kav, period, rho)
    ex = _exact(loop)
    sm = None
    if dt is not None:
        sm = _sampled(loop, dt, np.array(ex.roots, dtype=complex))
    stable = ex.stable and (sm is None or sm.stable)
    return BuildVerdict(
        stable=stable,
        exact_stable=ex.stable,
        rhp_roots=ex.rhp_roots,
        rightmost_root=ex.rightmost_root,
        sampled_stable=None if sm is None else sm.stable,
        sampled_unstable_roots=None if sm is None else sm.unstable_roots,
        growth_rate=None if sm is None else sm.growth_rate,
        echo=echo_ratio(kpp, kpv, kap, kav, period, rho) if stable else math.nan,
    )


def build_verdict(
    kpp: float,
    kpv: float,
    kap: float,
    kav: float,
    period: float,
    rho: float,
    dt: float | None = None,
) -> BuildVerdict:
    """The exact test, the sampled test at ``dt`` and the echo of one coordinate.

    What :class:`papc.Controller` checks for every coordinate of a separated
    level when it is built (without the costlier Theorem-1 conditions of
    :func:`check_coordinate`). Results are cached per set of arguments, so
    building many controllers with the same gains costs one test.

    Args:
        kpp: Periodic position gain [1/s^2].
        kpv: Periodic velocity gain [1/s].
        kap: Aperiodic position gain [1/s^2].
        kav: Aperiodic velocity gain [1/s].
        period: PASF period ``Pi`` [s].
        rho: PASF separation frequency [rad/s].
        dt: Sampling step [s] for the sampled test, or None to skip it.

    Returns:
        The :class:`BuildVerdict`.

    Raises:
        ShapeError: If a gain is not a scalar.
        NonFiniteError: If a gain is NaN or infinite.
        ParameterError: If a gain is negative, period / rho / dt not finite > 0,
            or dt > period.
    """
    loop = _loop(kpp, kpv, kap, kav, period, rho)
    h = None if dt is None else _step(dt, loop.period)
    return _build_verdict(
        loop.kpp, loop.kpv, loop.kap, loop.kav, loop.period, loop.rho, h
    )


# ----------------------------------------------------------------------------
# Bundles
# ----------------------------------------------------------------------------


def _coordinate(loop: _Loop, dt: float | None) -> CoordinateStability:
    one = [np.array([x]) for x in (loop.kpp, loop.kpv, loop.kap, loop.kav)]
    a, ap = _matrices(*one)
    ev = np.linalg.eigvals(a + loop.p2 * ap)
    margin = float(np.max(ev.real))
    t1 = _theorem1(*one, loop.period, loop.rho, None)
    ex = _exact(loop)
    sm = None
    if dt is not None:
        sm = _sampled(loop, dt, np.array(ex.roots, dtype=complex))
    return CoordinateStability(
        kpp=loop.kpp,
        kpv=loop.kpv,
        kap=loop.kap,
        kav=loop.kav,
        hurwitz=margin < 0,
        hurwitz_margin=margin,
        theorem1_conditions_met=t1.met,
        theorem1=t1,
        exact_stable=ex.stable,
        rhp_roots=ex.rhp_roots,
        rightmost_root=ex.rightmost_root,
        slowest_time_constant=ex.slowest_time_constant,
        harmonic_condition_ok=ex.harmonic.ok,
        sampled_stable=None if sm is None else sm.stable,
        exact=ex,
        sampled=sm,
    )


def check_coordinate(
    kpp: float,
    kpv: float,
    kap: float,
    kav: float,
    period: float,
    rho: float,
    dt: float | None = None,
) -> CoordinateStability:
    """All stability checks for one task coordinate.

    Args:
        kpp: Periodic position gain [1/s^2].
        kpv: Periodic velocity gain [1/s].
        kap: Aperiodic position gain [1/s^2].
        kav: Aperiodic velocity gain [1/s].
        period: PASF period ``Pi`` [s].
        rho: PASF separation frequency [rad/s].
        dt: Sampling step [s] for the sampled check, or None to skip it.

    Returns:
        The paper's hypothesis, the proof's conditions, the exact verdict and
        (with ``dt``) the sampled verdict.

    Raises:
        ShapeError: If a gain is not a scalar.
        NonFiniteError: If a gain is NaN or infinite.
        ParameterError: If a gain is negative, period / rho / dt not finite > 0,
            or dt > period.
    """
    loop = _loop(kpp, kpv, kap, kav, period, rho)
    h = None if dt is None else _step(dt, loop.period)
    return _coordinate(loop, h)


def check_gains(
    kpp: ArrayLike,
    kpv: ArrayLike,
    kap: ArrayLike,
    kav: ArrayLike,
    period: float,
    rho: float,
    dt: float | None = None,
) -> StabilityReport:
    """All stability checks for every coordinate of a level (scalars broadcast).

    Args:
        kpp: Periodic position gains [1/s^2].
        kpv: Periodic velocity gains [1/s].
        kap: Aperiodic position gains [1/s^2].
        kav: Aperiodic velocity gains [1/s].
        period: PASF period ``Pi`` [s].
        rho: PASF separation frequency [rad/s].
        dt: Sampling step [s] for the sampled check, or None to skip it.

    Returns:
        A :class:`StabilityReport` with one entry per coordinate.

    Raises:
        ShapeError: If gain vectors differ in length or are not 1-D.
        NonFiniteError: If a gain is NaN or infinite.
        ParameterError: If a gain is negative, period / rho / dt not finite > 0,
            or dt > period.
    """
    gp, gv, ga, gav = _gain_vectors(kpp, kpv, kap, kav)
    per, rh = _filter_params(period, rho)
    h = None if dt is None else _step(dt, per)
    coords = tuple(
        _coordinate(
            _Loop(float(gp[i]), float(gv[i]), float(ga[i]), float(gav[i]), per, rh), h
        )
        for i in range(gp.size)
    )
    full = _theorem1(gp, gv, ga, gav, per, rh, None, tuple(c.theorem1 for c in coords))
    return StabilityReport(coords, per, rh, h, full)


# ----------------------------------------------------------------------------
# Maps over a 2-D grid of parameters
# ----------------------------------------------------------------------------

MAP_PARAMETERS = ("kpp", "kpv", "kap", "kav", "period", "rho")
"""The parameters a :func:`stability_map` can put on an axis or hold fixed."""

_MAP_CHUNK = 20  # grid points per task handed to the mapper


@dataclass(frozen=True)
class StabilityMap:
    """The exact test and the paper's hypothesis over a 2-D grid of one coordinate.

    Arrays have shape ``(len(y), len(x))`` (rows follow ``y``).

    Attributes:
        x_name: Parameter on the horizontal axis (one of :data:`MAP_PARAMETERS`).
        x: Its values.
        y_name: Parameter on the vertical axis.
        y: Its values.
        fixed: The other parameters' values.
        spectral_abscissa: Real part of the rightmost root (or of the neutral
            chain's accumulation line when no root is right of it) [1/s].
        rhp_roots: Roots in the right half-plane.
        exact_stable: Verdict of the exact test.
        hurwitz: ``A + p2 Ap`` Hurwitz (Theorem 1's hypothesis).
        hurwitz_margin: Largest real part of its eigenvalues [1/s].
        reliable: The exact test's counts were clean integers.
    """

    x_name: str
    x: np.ndarray
    y_name: str
    y: np.ndarray
    fixed: dict[str, float]
    spectral_abscissa: np.ndarray
    rhp_roots: np.ndarray
    exact_stable: np.ndarray
    hurwitz: np.ndarray
    hurwitz_margin: np.ndarray
    reliable: np.ndarray

    @property
    def counterexamples(self) -> np.ndarray:
        """Where Theorem 1's hypothesis holds but the loop is unstable."""
        return self.hurwitz & ~self.exact_stable

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (arrays as nested lists)."""
        return {
            "x_name": self.x_name,
            "x": self.x.tolist(),
            "y_name": self.y_name,
            "y": self.y.tolist(),
            "fixed": dict(self.fixed),
            "spectral_abscissa": [
                [_json_float(v) for v in row] for row in self.spectral_abscissa
            ],
            "rhp_roots": self.rhp_roots.tolist(),
            "exact_stable": self.exact_stable.tolist(),
            "hurwitz": self.hurwitz.tolist(),
            "counterexamples": int(np.count_nonzero(self.counterexamples)),
        }


def _map_point(params: tuple[float, ...]) -> tuple[float, int, bool, float, bool]:
    """``(spectral abscissa, RHP roots, stable, Hurwitz margin, reliable)``."""
    kpp, kpv, kap, kav, period, rho = params
    loop = _Loop(kpp, kpv, kap, kav, period, rho)
    a, ap = _matrices(*(np.array([g]) for g in (kpp, kpv, kap, kav)))
    margin = float(np.max(np.linalg.eigvals(a + loop.p2 * ap).real))
    ex = _exact(loop)
    return ex.spectral_abscissa, ex.rhp_roots, ex.stable, margin, ex.reliable


def _map_chunk(chunk: list[tuple[float, ...]]) -> list[tuple[Any, ...]]:
    """:func:`_map_point` over a chunk (one task of the mapper)."""
    return [_map_point(p) for p in chunk]


def _map_value(name: str, value: object) -> float:
    """One map parameter: period and rho finite > 0, gains finite >= 0."""
    if name in ("period", "rho"):
        return positive(value, name)
    return _scalar_gain(value, name)


def _map_values(name: str, values: ArrayLike) -> np.ndarray:
    arr = np.asarray(values, dtype=float)
    if arr.ndim != 1 or arr.size < 1:
        raise ShapeError(f"{name}: expected a 1-D array of values, got {arr.shape}")
    for v in arr:
        _map_value(name, float(v))
    return arr


def _map_axes(
    x: tuple[str, ArrayLike], y: tuple[str, ArrayLike], fixed: dict[str, object]
) -> tuple[str, np.ndarray, str, np.ndarray, dict[str, float]]:
    names = []
    for what, axis in (("x", x), ("y", y)):
        if not (isinstance(axis, tuple) and len(axis) == 2):
            raise ParameterError(
                f"{what}: expected (name, values), e.g. ('kap', [100, 400]), "
                f"got {axis!r}"
            )
        if axis[0] not in MAP_PARAMETERS:
            raise ParameterError(
                f"{what}: expected one of {', '.join(MAP_PARAMETERS)}, got {axis[0]!r}"
            )
        names.append(axis[0])
    if names[0] == names[1]:
        raise ParameterError(f"y: expected a parameter other than x, got {names[1]!r}")
    given = {k: v for k, v in fixed.items() if v is not None}
    twice = [k for k in names if k in given]
    if twice:
        raise ParameterError(f"{twice[0]}: expected it on an axis or fixed, got both")
    missing = [k for k in MAP_PARAMETERS if k not in names and k not in given]
    if missing:
        raise ParameterError(
            f"expected a value for each parameter not on an axis; missing "
            f"{', '.join(missing)}"
        )
    values = {k: _map_value(k, v) for k, v in given.items()}
    return (
        names[0],
        _map_values(names[0], x[1]),
        names[1],
        _map_values(names[1], y[1]),
        values,
    )


def stability_map(
    x: tuple[str, ArrayLike],
    y: tuple[str, ArrayLike],
    *,
    kpp: float | None = None,
    kpv: float | None = None,
    kap: float | None = None,
    kav: float | None = None,
    period: float | None = None,
    rho: float | None = None,
    mapper: Callable[[Callable, Any], Any] | None = None,
) -> StabilityMap:
    """The exact test and the Hurwitz hypothesis over a grid of two parameters.

    One scalar loop (one task coordinate) per grid point: the two parameters on
    the axes vary, the others are fixed. For each point the exact test gives
    the rightmost root's real part and the number of right-half-plane roots;
    the hypothesis of Theorem 1 (``A + p2 Ap`` Hurwitz) is checked too. Where
    the hypothesis holds but the loop is unstable, Theorem 1 is wrong.

    Args:
        x: ``(name, values)`` of the horizontal axis, a name of
            :data:`MAP_PARAMETERS`.
        y: ``(name, values)`` of the vertical axis.
        kpp: Periodic position gain [1/s^2] (unless on an axis).
        kpv: Periodic velocity gain [1/s].
        kap: Aperiodic position gain [1/s^2].
        kav: Aperiodic velocity gain [1/s].
        period: PASF period ``Pi`` [s].
        rho: PASF separation frequency [rad/s].
        mapper: ``mapper(fn, chunks)`` returning ``fn(chunk)`` for each chunk,
            in order (default: the built-in :func:`map`);
            :func:`papc.sweeps.dask_mapper` runs the chunks on Dask.

    Returns:
        The :class:`StabilityMap`.

    Raises:
        ParameterError: If an axis name is unknown or repeated, a parameter is
            both on an axis and fixed, or missing, or a value out of range.
        ShapeError: If an axis's values are not a non-empty 1-D array.
    """
    fixed = {
        "kpp": kpp,
        "kpv": kpv,
        "kap": kap,
        "kav": kav,
        "period": period,
        "rho": rho,
    }
    xn, xs, yn, ys, values = _map_axes(x, y, fixed)
    points = []
    for yv in ys:
        for xv in xs:
            p = {**values, xn: float(xv), yn: float(yv)}
            points.append(tuple(p[k] for k in MAP_PARAMETERS))
    chunks = [points[i : i + _MAP_CHUNK] for i in range(0, len(points), _MAP_CHUNK)]
    results = [r for part in (mapper or map)(_map_chunk, chunks) for r in part]
    shape = (ys.size, xs.size)
    cols = list(zip(*results, strict=True))

    def grid(i: int, dtype: type) -> np.ndarray:
        return np.array(cols[i], dtype=dtype).reshape(shape)

    margin = grid(3, float)
    return StabilityMap(
        x_name=xn,
        x=xs,
        y_name=yn,
        y=ys,
        fixed=values,
        spectral_abscissa=grid(0, float),
        rhp_roots=grid(1, int),
        exact_stable=grid(2, bool),
        hurwitz=margin < 0,
        hurwitz_margin=margin,
        reliable=grid(4, bool),
    )
