"""Tests of papc.priority: the k-level strict-priority projection (section II)."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from papc.exceptions import (
    NonFiniteError,
    ParameterError,
    RankLossWarning,
    ShapeError,
    TaskStackError,
)
from papc.priority import (
    CHOLESKY_MAX_CONDITION,
    IdentityResiduals,
    Projection,
    identity_residuals,
    project,
)

SETTINGS = settings(
    max_examples=40,
    derandomize=True,
    deadline=None,
    suppress_health_check=[HealthCheck.filter_too_much],
)


@st.composite
def stacks(draw, max_k: int = 4):
    """(n, dims, seed): k levels of 1..3 rows, n = sum(dims) + 0..3."""
    k = draw(st.integers(1, max_k))
    dims = draw(st.lists(st.integers(1, 3), min_size=k, max_size=k))
    extra = draw(st.sampled_from([0, 0, 1, 2, 3]))  # sum m_i = n often
    seed = draw(st.integers(0, 2**31 - 1))
    return sum(dims) + extra, dims, seed


def random_stack(n, dims, seed):
    rng = np.random.default_rng(seed)
    return [rng.standard_normal((m, n)) for m in dims]


def reference(Js):
    """Independent recursion (4b)-(5) with numpy's SVD pseudo-inverse."""
    n = Js[0].shape[1]
    N = np.eye(n)
    Ns, Jbs, Ps = [N], [], []
    for J in Js:
        Jb = J @ N
        P = np.linalg.pinv(Jb)
        N = N - P @ Jb
        Jbs.append(Jb)
        Ps.append(P)
        Ns.append(N)
    return Jbs, Ps, Ns


def check_identities(Js, p, atol):
    k = len(Js)
    for i in range(k):
        mi = Js[i].shape[0]
        for j in range(k):
            eye = np.eye(mi) if i == j else np.zeros((mi, Js[j].shape[0]))
            # (6a)
            np.testing.assert_allclose(p.Jbar[i] @ p.Jbar_pinv[j], eye, atol=atol)
            # (6b)
            if i <= j:
                np.testing.assert_allclose(Js[i] @ p.Jbar_pinv[j], eye, atol=atol)
    m = sum(J.shape[0] for J in Js)
    np.testing.assert_allclose(p.Gamma @ p.Gamma_pinv, np.eye(m), atol=atol)
    for N in p.N:
        np.testing.assert_allclose(N, N.T, atol=atol)
        np.testing.assert_allclose(N @ N, N, atol=atol)
    for i in range(k):
        # N_{i+1} annihilates every level <= i (both J and Jbar)
        for j in range(i + 1):
            np.testing.assert_allclose(Js[j] @ p.N[i + 1], 0.0, atol=atol)
            np.testing.assert_allclose(p.Jbar[j] @ p.N[i + 1], 0.0, atol=atol)


# ----------------------------------------------------------------- identities


@SETTINGS
@given(stacks())
def test_identities_on_random_stacks(case):
    n, dims, seed = case
    Js = random_stack(n, dims, seed)
    p = project(Js)
    cond = max(d.condition for d in p.diagnostics)
    assume(cond < 1e4)
    atol = 1e-12 * cond**2 + 1e-11
    check_identities(Js, p, atol)
    np.testing.assert_allclose(
        p.Gamma_pinv, np.linalg.pinv(p.Gamma), atol=1e-12 * cond**2 + 1e-11
    )
    Jbs, Ps, Ns = reference(Js)
    for i in range(len(dims)):
        np.testing.assert_allclose(p.Jbar[i], Jbs[i], atol=1e-11)
        np.testing.assert_allclose(p.Jbar_pinv[i], Ps[i], atol=atol)
    for a, b in zip(p.N, Ns, strict=True):
        np.testing.assert_allclose(a, b, atol=atol)
    assert not p.rank_deficient
    assert p.ranks == tuple(dims)
    # N_{k+1} keeps n - m dimensions
    assert np.trace(p.null_space) == pytest.approx(n - sum(dims), abs=1e-9)
    # singular values in the diagnostics are those of Jbar_i
    for d, Jb in zip(p.diagnostics, p.Jbar, strict=True):
        s = np.linalg.svd(Jb, compute_uv=False)
        assert d.sigma_min == pytest.approx(s[-1], rel=1e-6)
        assert d.sigma_max == pytest.approx(s[0], rel=1e-9)
    assert identity_residuals(p, Js).worst < atol


@pytest.mark.parametrize(
    ("n", "dims"),
    [(6, [3, 3]), (7, [3, 3, 1]), (7, [3, 3]), (3, [1, 1, 1]), (10, [2, 3, 1, 4])],
)
def test_identities_fixed_shapes(n, dims):
    Js = random_stack(n, dims, 12345)
    p = project(Js)
    assert p.dims == tuple(dims)
    assert p.k == len(dims) and p.n == n
    check_identities(Js, p, 1e-10)
    np.testing.assert_allclose(p.Gamma_pinv, np.linalg.pinv(p.Gamma), atol=1e-10)
    if sum(dims) == n:
        # square case: Gamma^+ is the inverse and the last null space is empty
        np.testing.assert_allclose(p.Gamma_pinv @ p.Gamma, np.eye(n), atol=1e-10)
        np.testing.assert_allclose(p.null_space, 0.0, atol=1e-10)


def test_projection_layout():
    Js = random_stack(7, [2, 3], 3)
    p = project(Js)
    assert p.slices == (slice(0, 2), slice(2, 5))
    for sl, Jb, P in zip(p.slices, p.Jbar, p.Jbar_pinv, strict=True):
        np.testing.assert_array_equal(p.Gamma[sl], Jb)
        np.testing.assert_array_equal(p.Gamma_pinv[:, sl], P)
    assert len(p.N) == 3
    np.testing.assert_array_equal(p.N[0], np.eye(7))
    assert not p.has_derivatives
    assert p.Gamma_dot is None and p.N_dot is None and p.Jbar_dot is None
    assert p.Gamma_pinv_dot is None and p.Jbar_pinv_dot is None
    assert all(d.solver == "cholesky" for d in p.diagnostics)
    assert not p.damped
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.Gamma = None  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.diagnostics[0].rank = 0  # type: ignore[misc]


def test_inputs_not_modified_and_lists_accepted():
    Js = random_stack(5, [2, 2], 7)
    dJs = random_stack(5, [2, 2], 8)
    copies = [J.copy() for J in Js + dJs]
    p = project([J.tolist() for J in Js], [dJ.tolist() for dJ in dJs])
    q = project(Js, dJs)
    for a, b in zip(Js + dJs, copies, strict=True):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(p.Gamma_pinv, q.Gamma_pinv)
    np.testing.assert_array_equal(p.Gamma_pinv_dot, q.Gamma_pinv_dot)
    # a 3-D array is a stack of equal-shape levels
    r = project(np.stack(Js))
    np.testing.assert_array_equal(r.Gamma_pinv, q.Gamma_pinv)


def test_identity_residuals_detects_a_wrong_projection():
    Js = random_stack(6, [2, 2], 11)
    p = project(Js)
    good = identity_residuals(p, Js)
    assert isinstance(good, IdentityResiduals)
    assert good.worst < 1e-12
    bad = dataclasses.replace(p, Jbar_pinv=(p.Jbar_pinv[0], 2 * p.Jbar_pinv[1]))
    res = identity_residuals(bad, Js)
    assert res.orthogonality == pytest.approx(1.0, rel=1e-9)
    assert res.triangularity == pytest.approx(1.0, rel=1e-9)
    with pytest.raises(ShapeError, match=r"jacobians: expected shapes \[\(2, 6\)"):
        identity_residuals(p, Js[:1])


# ----------------------------------------------------------------- derivatives


def trajectory(n, dims, seed):
    """J_i(t) = J0 + t J1 + t^2 J2 with its exact derivative."""
    rng = np.random.default_rng(seed)
    coef = [[rng.standard_normal((m, n)) for _ in range(3)] for m in dims]

    def at(t):
        Js = [c[0] + t * c[1] + t * t * c[2] for c in coef]
        dJs = [c[1] + 2 * t * c[2] for c in coef]
        return Js, dJs

    return at


def fd_check(at, t0=0.3, h=1e-4, rtol=1e-6, **kw):
    """Compare the exact derivatives with 4th-order central differences."""
    Js, dJs = at(t0)
    p = project(Js, dJs, **kw)
    pts = {c: project(at(t0 + c * h)[0], **kw) for c in (-2, -1, 1, 2)}

    def rel(exact, get, floor=1e-300):
        f = {c: get(q) for c, q in pts.items()}
        fd = (8 * (f[1] - f[-1]) - (f[2] - f[-2])) / (12 * h)
        return np.linalg.norm(fd - exact) / max(np.linalg.norm(exact), floor)

    assert rel(p.Gamma_dot, lambda q: q.Gamma) <= rtol
    assert rel(p.Gamma_pinv_dot, lambda q: q.Gamma_pinv) <= rtol
    # N_dot vanishes when sum m_i = n; relative to |N| ~ 1 then
    assert rel(np.stack(p.N_dot), lambda q: np.stack(q.N), floor=1.0) <= rtol
    for i in range(len(Js)):
        assert rel(p.Jbar_dot[i], lambda q, i=i: q.Jbar[i]) <= rtol
    np.testing.assert_array_equal(p.N_dot[0], 0.0)
    return p


@SETTINGS
@given(stacks())
def test_derivatives_match_finite_differences(case):
    n, dims, seed = case
    at = trajectory(n, dims, seed)
    p0 = project(at(0.3)[0])
    assume(max(d.condition for d in p0.diagnostics) < 100)
    assume(min(d.sigma_min for d in p0.diagnostics) > 1e-2)
    p = fd_check(at)
    assert p.has_derivatives
    # Gamma_pinv_dot blocks are the per-level derivatives
    for sl, dP in zip(p.slices, p.Jbar_pinv_dot, strict=True):
        np.testing.assert_array_equal(p.Gamma_pinv_dot[:, sl], dP)
    # the full-rank square case obeys the paper's dGamma^+ = -Gamma^+ dGamma Gamma^+
    if sum(dims) == n:
        np.testing.assert_allclose(
            p.Gamma_pinv_dot,
            -p.Gamma_pinv @ p.Gamma_dot @ p.Gamma_pinv,
            atol=1e-8 * np.abs(p.Gamma_pinv_dot).max(),
        )


def test_derivatives_on_the_svd_path():
    # level 1 with singular values ~1 and ~1e-4: full rank but ill conditioned
    at0 = trajectory(6, [2, 2], 21)

    def at(t):
        Js, dJs = at0(t)
        Js[0][1] *= 1e-4
        dJs[0][1] *= 1e-4
        return Js, dJs

    p = fd_check(at, rtol=1e-5)
    assert p.diagnostics[0].solver == "svd"
    assert p.diagnostics[0].condition > CHOLESKY_MAX_CONDITION
    assert not p.rank_deficient


def test_derivatives_on_a_constant_rank_deficient_level():
    # level 2 = [a multiple of a level-1 row; a free row]: rank 1 of 2 for all t
    at0 = trajectory(6, [2, 2], 5)

    def at(t):
        Js, dJs = at0(t)
        c, dc = 1.5 + np.sin(t), np.cos(t)
        Js[1][0] = c * Js[0][0]
        dJs[1][0] = dc * Js[0][0] + c * dJs[0][0]
        return Js, dJs

    p = fd_check(at, warn=False)
    d = p.diagnostics[1]
    assert d.rank_deficient and d.rank == 1 and d.solver == "svd"
    assert p.ranks == (2, 1)
    # the truncated level keeps N_3 a true projector of rank 6 - 3
    N3 = p.N[2]
    np.testing.assert_allclose(N3 @ N3, N3, atol=1e-12)
    assert np.trace(N3) == pytest.approx(3.0, abs=1e-10)


def rank_one_first_level(seed):
    """Level 1 = u(t) r(t)^T (rank 1 of 2, left null space rotating), level 2 free."""
    at0 = trajectory(6, [1, 2], seed)

    def at(t):
        Js, dJs = at0(t)
        u = np.array([[np.cos(2 * t)], [np.sin(2 * t)]])
        du = 2 * np.array([[-np.sin(2 * t)], [np.cos(2 * t)]])
        return [u @ Js[0], Js[1]], [du @ Js[0] + u @ dJs[0], dJs[1]]

    return at


@pytest.mark.parametrize("damping", [0.0, 0.2])
def test_derivatives_with_a_rotating_lost_direction(damping):
    # exercises the P P^T dJ^T (I - J P) term of the constant-rank derivative
    # (undamped) and the 1/lambda^2 weight of the lost direction (damped)
    p = fd_check(rank_one_first_level(17), damping=damping, warn=False)
    assert p.ranks == (1, 2)
    assert p.diagnostics[0].rank_deficient and p.diagnostics[0].solver == "svd"


@pytest.mark.parametrize("damping", [0.05, 1.0])
def test_damped_derivatives(damping):
    p = fd_check(trajectory(7, [3, 2, 1], 9), damping=damping)
    assert p.damped and all(d.damped for d in p.diagnostics)


def test_damped_derivatives_on_a_singular_stack():
    # level 1 has two parallel rows for all t: rank 1 of 2, damped and truncated
    at0 = trajectory(6, [2, 2], 13)

    def at(t):
        Js, dJs = at0(t)
        Js[0][1] = 2.0 * Js[0][0]
        dJs[0][1] = 2.0 * dJs[0][0]
        return Js, dJs

    p = fd_check(at, damping=0.1, warn=False)
    assert p.diagnostics[0].rank_deficient and p.diagnostics[0].damped
    assert p.ranks == (1, 2)


# ----------------------------------------------------------------- rank loss


def assert_finite(p):
    arrays = [*p.Jbar, *p.Jbar_pinv, *p.N, p.Gamma, p.Gamma_pinv]
    if p.has_derivatives:
        arrays += [*p.N_dot, p.Gamma_dot, p.Gamma_pinv_dot]
    for a in arrays:
        assert np.all(np.isfinite(a))


def test_exactly_dependent_level():
    rng = np.random.default_rng(1)
    J1 = rng.standard_normal((2, 6))
    J2 = np.array([[2.0, -1.0]]) @ J1  # inside J1's row space
    dJs = [rng.standard_normal((2, 6)), rng.standard_normal((1, 6))]
    with pytest.warns(RankLossWarning, match=r"priority level 2 lost rank.*sigma_min"):
        p = project([J1, J2], dJs)
    assert_finite(p)
    d = p.diagnostics[1]
    assert d.rank_deficient and d.rank == 0 and d.solver == "svd"
    assert d.sigma_min < 1e-14
    assert not p.diagnostics[0].rank_deficient
    assert p.rank_deficient
    np.testing.assert_array_equal(p.Jbar_pinv[1], 0.0)
    np.testing.assert_allclose(p.N[2], p.N[1], atol=1e-14)


def test_partially_dependent_level_matches_truncated_pinv():
    rng = np.random.default_rng(2)
    J1 = rng.standard_normal((2, 7))
    J2 = np.vstack([J1[:1] - 3 * J1[1:], rng.standard_normal((2, 7))])
    with pytest.warns(RankLossWarning, match="level 2"):
        p = project([J1, J2])
    assert_finite(p)
    assert p.ranks == (2, 2)
    np.testing.assert_allclose(
        p.Gamma_pinv, np.linalg.pinv(p.Gamma, rcond=1e-10), atol=1e-12
    )
    # (6a) on the retained part: Gamma Gamma^+ is an orthogonal projector of rank 4
    G = p.Gamma @ p.Gamma_pinv
    np.testing.assert_allclose(G @ G, G, atol=1e-12)
    assert np.trace(G) == pytest.approx(4.0, abs=1e-12)
    N = p.null_space
    np.testing.assert_allclose(N @ N, N, atol=1e-12)
    np.testing.assert_allclose(N, N.T, atol=1e-12)
    assert np.trace(N) == pytest.approx(3.0, abs=1e-12)


def test_zero_row_and_zero_jacobian():
    rng = np.random.default_rng(3)
    J1 = np.vstack([rng.standard_normal((1, 5)), np.zeros((1, 5))])
    J2 = rng.standard_normal((2, 5))
    with pytest.warns(RankLossWarning, match="level 1") as rec:
        p = project([J1, J2], [np.zeros((2, 5)), np.ones((2, 5))])
    assert len(rec) == 1
    assert_finite(p)
    assert p.ranks == (1, 2)
    assert p.diagnostics[0].sigma_min == 0.0
    assert p.diagnostics[0].condition == np.inf
    np.testing.assert_array_equal(p.Jbar_pinv[0][:, 1], 0.0)
    # level 2 is still exact
    np.testing.assert_allclose(p.Jbar[1] @ p.Jbar_pinv[1], np.eye(2), atol=1e-12)
    with pytest.warns(RankLossWarning, match="level 1"):
        z = project([np.zeros((2, 4))], [np.ones((2, 4))])
    assert_finite(z)
    assert z.ranks == (0,)
    np.testing.assert_array_equal(z.Gamma_pinv, 0.0)
    np.testing.assert_array_equal(z.null_space, np.eye(4))


def test_nearly_singular_level():
    rng = np.random.default_rng(4)
    J1 = rng.standard_normal((3, 7))
    J2 = J1[:1] + 1e-12 * rng.standard_normal((1, 7))
    with pytest.warns(RankLossWarning, match="level 2"):
        p = project([J1, J2], [np.ones((3, 7)), np.ones((1, 7))])
    assert_finite(p)
    assert p.diagnostics[1].rank == 0
    # the truncated inverse is not blown up by 1/sigma ~ 1e12
    assert np.abs(p.Gamma_pinv).max() < 1e3
    assert np.abs(p.Gamma_pinv_dot).max() < 1e6


def test_ill_conditioned_level_is_accurate():
    # sigma = (1, 1e-6): full rank for rank_tol = 1e-8, solved by SVD. The normal
    # equations would lose ~cond^2 * eps = 1e-4 relative accuracy here.
    rng = np.random.default_rng(5)
    U, _ = np.linalg.qr(rng.standard_normal((2, 2)))
    V, _ = np.linalg.qr(rng.standard_normal((6, 2)))
    J = U @ np.diag([1.0, 1e-6]) @ V.T
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        p = project([J])
    d = p.diagnostics[0]
    assert d.solver == "svd" and not d.rank_deficient
    assert d.condition == pytest.approx(1e6, rel=1e-6)
    exact = V @ np.diag([1.0, 1e6]) @ U.T
    err = np.abs(p.Gamma_pinv - exact).max() / np.abs(exact).max()
    assert err < 1e-8
    naive = J.T @ np.linalg.inv(J @ J.T)
    assert np.abs(naive - exact).max() / np.abs(exact).max() > 1e-8  # test has teeth
    # a looser tolerance declares the same level rank deficient
    q = project([J], rank_tol=1e-5, warn=False)
    assert q.diagnostics[0].rank == 1 and q.diagnostics[0].rank_deficient


def test_warn_false_and_full_rank_are_silent():
    rng = np.random.default_rng(6)
    J1 = rng.standard_normal((2, 6))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        p = project([J1, 3.0 * J1], warn=False)
        project([J1, rng.standard_normal((2, 6))])
    assert p.rank_deficient
    assert_finite(p)


def test_damping():
    rng = np.random.default_rng(7)
    J1 = rng.standard_normal((3, 6))
    lam = 0.3
    p = project([J1], damping=lam)
    expected = J1.T @ np.linalg.solve(J1 @ J1.T + lam**2 * np.eye(3), np.eye(3))
    np.testing.assert_allclose(p.Gamma_pinv, expected, atol=1e-13)
    d = p.diagnostics[0]
    assert d.damped and not d.rank_deficient
    # singular stack with damping: finite, bounded, flagged
    Js = [np.vstack([J1[:2], J1[0] - J1[1]]), rng.standard_normal((2, 6))]
    with pytest.warns(RankLossWarning, match="level 1.*damped"):
        q = project(Js, Js, damping=lam)
    assert_finite(q)
    assert q.damped and q.diagnostics[0].damped and q.diagnostics[0].rank_deficient
    assert q.ranks == (2, 2)
    assert np.abs(q.Gamma_pinv).max() < 1.0 / lam
    # with damping too, N_2 is an exact projector: a task inside the row space of
    # level 1 is removed exactly (strict priority is kept)
    J2 = J1[:2].copy()
    with pytest.warns(RankLossWarning, match="level 2"):
        p2 = project([J1, J2], [0.0 * J1, 0.0 * J2 + 1.0], damping=lam)
    assert p2.diagnostics[1].rank_deficient and p2.diagnostics[1].rank == 0
    assert np.abs(p2.Jbar_pinv[1]).max() == 0.0
    assert np.abs(J1 @ p2.N[1]).max() < 1e-12
    np.testing.assert_allclose(p2.N[1] @ p2.N[1], p2.N[1], atol=1e-12)
    # tiny damping on an exactly singular stack does not amplify round-off
    r = project([J1, J2], damping=1e-9, warn=False)
    assert r.diagnostics[1].rank == 0
    assert_finite(r)
    assert np.abs(r.Jbar_pinv[1]).max() < 1e-6


# ----------------------------------------------------------------- errors


def test_error_too_many_task_dimensions():
    Js = random_stack(7, [3, 3, 3], 0)
    with pytest.raises(
        TaskStackError,
        match=r"task dimensions add up to 9 \(3 \+ 3 \+ 3\), expected at most n = 7",
    ):
        project(Js)


def test_error_empty_stack():
    with pytest.raises(TaskStackError, match="expected at least one task Jacobian"):
        project([])


def test_error_mismatched_columns():
    with pytest.raises(
        ShapeError, match=r"jacobians\[1\]: expected shape \(2, 7\).*got \(2, 6\)"
    ):
        project([np.ones((2, 7)), np.ones((2, 6))])


def test_error_not_two_dimensional():
    with pytest.raises(ShapeError, match=r"jacobians\[0\]: expected shape"):
        project([np.ones(7)])
    with pytest.raises(ShapeError, match="wrap a single level as"):
        project(np.ones((2, 7)))
    with pytest.raises(ShapeError, match="jacobians: expected a sequence of matrices"):
        project(5)  # type: ignore[arg-type]
    with pytest.raises(ShapeError, match="jacobians: expected a sequence"):
        project(np.ones((2, 2, 2, 2)))
    with pytest.raises(ShapeError, match=r"jacobians\[0\]: expected at least one row"):
        project([np.ones((0, 7))])


def test_error_non_finite():
    J = np.ones((2, 7))
    bad = J.copy()
    bad[1, 3] = np.nan
    with pytest.raises(NonFiniteError, match=r"jacobians\[1\]: expected finite"):
        project([J, bad])
    with pytest.raises(NonFiniteError, match=r"jacobian_dots\[0\]: expected finite"):
        project([J], [np.full((2, 7), np.inf)])


def test_error_bad_parameters():
    J = [np.eye(2, 4)]
    with pytest.raises(ParameterError, match="damping: expected a finite number >= 0"):
        project(J, damping=-0.1)
    with pytest.raises(ParameterError, match="damping: expected a finite number"):
        project(J, damping=float("nan"))
    with pytest.raises(ParameterError, match="rank_tol: expected a finite number >= 0"):
        project(J, rank_tol=-1e-8)


def test_error_bad_dots():
    Js = random_stack(7, [2, 3], 1)
    with pytest.raises(ShapeError, match=r"jacobian_dots: expected 2 matrices.*got 1"):
        project(Js, [np.zeros((2, 7))])
    with pytest.raises(
        ShapeError, match=r"jacobian_dots\[1\]: expected shape \(3, 7\).*got \(3, 6\)"
    ):
        project(Js, [np.zeros((2, 7)), np.zeros((3, 6))])
    with pytest.raises(ShapeError, match=r"jacobian_dots\[0\]: expected shape"):
        project(Js, [np.zeros(7), np.zeros((3, 7))])


def test_result_types():
    p = project([np.eye(2, 3)])
    assert isinstance(p, Projection)
    np.testing.assert_allclose(p.Gamma_pinv, np.eye(3, 2))
    np.testing.assert_allclose(p.null_space, np.diag([0.0, 0.0, 1.0]))
