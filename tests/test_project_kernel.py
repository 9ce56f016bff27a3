"""Tests of papc.tick.project: the projection stage and eq. (31).

References (``tests/reference_projection.py``): the first compiled kernel for
the fast path and eq. (31) (every output, over ticks), and the NumPy/LAPACK
recursion for rank-deficient and ill-conditioned stacks (the stage's SVD
path). The Jacobi eigenvalue routine is checked against ``numpy.linalg.eigvalsh``.
"""

from __future__ import annotations

import numpy as np
import pytest
import reference_projection

from papc.priority import CHOLESKY_MAX_CONDITION, project
from papc.tick import project as pk

EPS = float(np.finfo(float).eps)
COND2 = CHOLESKY_MAX_CONDITION**2
DAMPINGS = (0.0, 0.05**2)
OUTPUTS = (
    "Gamma",
    "Gp",
    "Gp0",
    "Gdv",
    "N",
    "zbar_dot",
    "zbar",
    "smin",
    "smax",
    "C_prev",
    "X_prev",
)
STATE = ("zbar", "X_prev", "C_prev")

# (n, level dimensions): k = 1..4, square and redundant, m_i = 3 (the
# specialised path) and other sizes (the generic one)
STACKS = [
    (3, [3]),
    (4, [1]),
    (7, [6]),
    (30, [2]),
    (3, [1, 1]),
    (5, [2, 1]),
    (6, [3, 3]),
    (7, [3, 3]),
    (14, [6, 6]),
    (8, [2, 3, 1]),
    (12, [3, 3, 3]),
    (20, [4, 5, 6]),
    (12, [1, 2, 3, 4]),
    (29, [3, 3, 3, 2]),
    (30, [3, 3, 3, 3]),
]


def _offs(dims):
    return np.concatenate(([0], np.cumsum(dims))).astype(np.int64)


def _rel_tol(n):
    return max(1e-8, n * EPS)  # the controller's (project()'s default rank_tol)


def _well_conditioned(rng, n, dims, max_cond=100.0):
    """Random J (m, n) whose levels all have cond(Jbar_i) <= max_cond."""
    offs = _offs(dims)
    for _ in range(500):
        J = rng.standard_normal((int(offs[-1]), n))
        proj = project([J[offs[i] : offs[i + 1]] for i in range(len(dims))], warn=False)
        if all(d.condition <= max_cond for d in proj.diagnostics):
            return J
    raise AssertionError("no well-conditioned stack drawn")  # pragma: no cover


def _state(m, n, k):
    return {
        "X_prev": np.zeros(m),
        "C_prev": np.zeros((m, m)),
        "zbar": np.zeros(m),
        "Gamma": np.zeros((m, n)),
        "Gp": np.zeros((n, m)),
        "Gp0": np.zeros((n, m)),
        "Gdv": np.zeros(m),
        "N": np.zeros((n, n)),
        "zbar_dot": np.zeros(m),
        "smin": np.zeros(k),
        "smax": np.zeros(k),
    }


def _args(st, J, Jd, v, X, offs, lam2, started):
    n = J.shape[1]
    return (
        J,
        Jd,
        v,
        X,
        offs,
        lam2,
        _rel_tol(n),
        COND2,
        started,
        st["X_prev"],
        st["C_prev"],
        st["zbar"],
        st["Gamma"],
        st["Gp"],
        st["Gp0"],
        st["Gdv"],
        st["N"],
        st["zbar_dot"],
        st["smin"],
        st["smax"],
    )


def _reference(st, J, Jd, v, X, offs, lam2, started):
    return bool(
        reference_projection.project_and_integrate(
            *_args(st, J, Jd, v, X, offs, lam2, started)
        )
    )


def _new(st, J, Jd, v, X, offs, lam2, started, scratch=None):
    """Run the two stages; True when every level took the Cholesky path."""
    m, n = J.shape
    k = offs.shape[0] - 1
    if scratch is None:
        scratch = np.full(pk.scratch_size(m, n), np.nan)
    st["rank"] = np.zeros(k, dtype=np.int64)
    st["solver"] = np.zeros(k, dtype=np.int64)
    e3, e2 = np.zeros((0, n, n)), np.zeros((0, n))
    pk.project_levels(
        J,
        Jd,
        v,
        offs,
        lam2,
        _rel_tol(n),
        COND2,
        st["Gamma"],
        st["Gp"],
        st["Gp0"],
        st["Gdv"],
        st["N"],
        st["smin"],
        st["smax"],
        st["rank"],
        st["solver"],
        scratch,
        False,
        e3,
        e3,
        e2,
        e2,
    )
    pk.integrate_zbar(
        J,
        X,
        v,
        st["Gamma"],
        st["Gp0"],
        offs,
        started,
        st["X_prev"],
        st["C_prev"],
        st["zbar"],
        st["zbar_dot"],
        np.zeros((m, m)),
        np.zeros(m),
    )
    return bool((st["solver"] == pk.CHOLESKY).all())


def _assert_same(new, ref, where):
    for name in OUTPUTS:
        r = ref[name]
        atol = 1e-12 * max(1.0, float(np.max(np.abs(r)))) if r.size else 0.0
        np.testing.assert_allclose(
            new[name], r, rtol=1e-10, atol=atol, err_msg=f"{name}, {where}"
        )


# ------------------------------------------------------------ full-rank stacks
@pytest.mark.parametrize("lam2", DAMPINGS)
@pytest.mark.parametrize(("n", "dims"), STACKS)
def test_matches_reference_over_ticks(n, dims, lam2):
    rng = np.random.default_rng(1000 * n + 10 * len(dims) + int(lam2 > 0))
    offs = _offs(dims)
    m, k = int(offs[-1]), len(dims)
    J0 = _well_conditioned(rng, n, dims)
    dJ = rng.standard_normal((m, n))
    Jd = rng.standard_normal((m, n))
    ref, new = _state(m, n, k), _state(m, n, k)
    scratch = np.full(pk.scratch_size(m, n), np.nan)
    for tick in range(5):  # started False, then True: eq. (31) carries state
        J = J0 + 0.01 * tick * dJ
        v = rng.standard_normal(n)
        X = rng.standard_normal(m)
        ok_ref = _reference(ref, J, Jd, v, X, offs, lam2, tick > 0)
        ok_new = _new(new, J, Jd, v, X, offs, lam2, tick > 0, scratch)
        assert ok_ref and ok_new
        _assert_same(new, ref, f"tick {tick}")


def test_identities_on_one_case():
    rng = np.random.default_rng(7)
    n, dims = 7, [3, 2]
    offs = _offs(dims)
    m = int(offs[-1])
    J = _well_conditioned(rng, n, dims)
    Jd = rng.standard_normal((m, n))
    v, X = rng.standard_normal(n), rng.standard_normal(m)
    for lam2 in DAMPINGS:
        st = _state(m, n, len(dims))
        assert _new(st, J, Jd, v, X, offs, lam2, False)
        G, N = st["Gamma"], st["N"]
        np.testing.assert_allclose(G @ st["Gp0"], np.eye(m), atol=1e-12)
        np.testing.assert_allclose(N, N.T, atol=1e-13)
        np.testing.assert_allclose(N @ N, N, atol=1e-12)
        np.testing.assert_allclose(G @ N, 0.0, atol=1e-12)
        np.testing.assert_allclose(st["zbar"], X)
        np.testing.assert_allclose(st["zbar_dot"], G @ v, atol=1e-13)
        if lam2 > 0.0:  # damped least squares for the command only
            assert np.max(np.abs(G @ st["Gp"] - np.eye(m))) > 1e-6
        else:
            np.testing.assert_array_equal(st["Gp"], st["Gp0"])


# ------------------------------------------------------- rank-deficient stacks
def _dup_row(J):
    J[1] = J[0]


def _dup_row_level2(J):
    J[4] = J[3]


def _zero_row(J):
    J[2] = 0.0


def _dependent_levels(J):
    J[3] = 0.3 * J[0] - 0.7 * J[1]  # inside level 1's row space


def _ill_conditioned(J):
    # cond(J_1) = 1e4 > CHOLESKY_MAX_CONDITION, full rank
    u, _, vt = np.linalg.svd(J[:3], full_matrices=False)
    J[:3] = (u * np.array([1.0, 0.5, 1e-4])) @ vt


@pytest.mark.parametrize("lam2", DAMPINGS)
@pytest.mark.parametrize(
    "spoil",
    [_dup_row, _dup_row_level2, _zero_row, _dependent_levels, _ill_conditioned],
)
def test_rank_deficient_takes_the_svd_path(spoil, lam2):
    """A level that loses rank or is ill conditioned is computed by SVD, with
    the NumPy recursion's numbers; eq. (31) integrates with them."""
    rng = np.random.default_rng(3)
    n, dims = 8, [3, 3]
    offs = _offs(dims)
    m, k = int(offs[-1]), len(dims)
    J = _well_conditioned(rng, n, dims)
    Jd = rng.standard_normal((m, n))
    v, X = rng.standard_normal(n), rng.standard_normal(m)
    new = _state(m, n, k)
    assert _new(new, J, Jd, v, X, offs, lam2, False)
    zbar0, C0 = new["zbar"].copy(), new["C_prev"].copy()
    Jbad = J.copy()
    spoil(Jbad)
    X2 = X + 0.1
    assert not _new(new, Jbad, Jd, v, X2, offs, lam2, True)
    Js = tuple(Jbad[offs[i] : offs[i + 1]] for i in range(k))
    dJs = tuple(Jd[offs[i] : offs[i + 1]] for i in range(k))
    ref = reference_projection.recursion(
        Js, dJs, float(np.sqrt(lam2)), 1e-8, tuple(float((A * A).sum()) for A in Js)
    )
    for name, want in (
        ("Gamma", ref.Gamma),
        ("Gp", ref.Gamma_pinv),
        ("Gp0", ref.Gamma_pinv_exact),
        ("Gdv", ref.Gamma_dot @ v),
        ("N", ref.N[-1]),
        ("zbar_dot", ref.Gamma @ v),
    ):
        scale = max(1.0, float(np.abs(want).max()))  # conditioning amplifies
        np.testing.assert_allclose(
            new[name], want, rtol=0, atol=1e-9 * scale, err_msg=name
        )
    for i, d in enumerate(ref.diagnostics):
        assert new["rank"][i] == d.rank
        assert new["solver"][i] == (pk.CHOLESKY if d.solver == "cholesky" else pk.SVD)
        np.testing.assert_allclose(new["smin"][i], d.sigma_min, rtol=1e-9, atol=1e-12)
    # eq. (31) with the SVD path's coupling C = J Gamma^+ (exact)
    C = Jbad @ ref.Gamma_pinv_exact
    dz = X2 - X
    for i in range(1, k):
        a, b = offs[i], offs[i + 1]
        dz[a:b] -= 0.5 * (C[a:b, :a] + C0[a:b, :a]) @ dz[:a]
    np.testing.assert_allclose(new["zbar"], zbar0 + dz, atol=1e-9)
    assert new["solver"].tolist() != [pk.CHOLESKY] * k


def test_condition_below_the_limit_passes():
    rng = np.random.default_rng(4)
    n, dims = 8, [3, 3]
    offs = _offs(dims)
    m = int(offs[-1])
    J = _well_conditioned(rng, n, dims)
    u, _, vt = np.linalg.svd(J[:3], full_matrices=False)
    J[:3] = (u * np.array([1.0, 0.5, 2e-3])) @ vt  # cond 500 < 1e3
    Jd = rng.standard_normal((m, n))
    v, X = rng.standard_normal(n), rng.standard_normal(m)
    ref, new = _state(m, n, 2), _state(m, n, 2)
    assert _reference(ref, J, Jd, v, X, offs, 0.0, False)
    assert _new(new, J, Jd, v, X, offs, 0.0, False)
    np.testing.assert_allclose(new["smin"][0], 2e-3, rtol=1e-9)
    np.testing.assert_allclose(new["smax"][0], 1.0, rtol=1e-12)


def test_non_finite_jacobian_gives_nan_not_an_error():
    """A NaN or infinite Jacobian entry: the stage returns NaN outputs (rank 0)
    rather than raising inside the SVD, so that the tick reports the bad input."""
    rng = np.random.default_rng(5)
    n, dims = 6, [3, 3]
    offs = _offs(dims)
    m = int(offs[-1])
    J = _well_conditioned(rng, n, dims)
    Jd = rng.standard_normal((m, n))
    v, X = rng.standard_normal(n), rng.standard_normal(m)
    for bad in (np.nan, np.inf):
        for row in (1, 4):
            st = _state(m, n, 2)
            Jbad = J.copy()
            Jbad[row, 2] = bad
            assert not _new(st, Jbad, Jd, v, X, offs, 0.0, False)
            level = 0 if row < 3 else 1
            assert st["rank"][level] == 0
            assert np.isnan(st["Gp"][:, offs[level] : offs[level + 1]]).all()


def test_short_scratch_raises():
    rng = np.random.default_rng(6)
    n, dims = 6, [3, 3]
    offs = _offs(dims)
    m = int(offs[-1])
    J = _well_conditioned(rng, n, dims)
    st = _state(m, n, 2)
    short = np.zeros(pk.scratch_size(m, n) - 1)
    with pytest.raises(ValueError, match="scratch"):
        _new(st, J, J, np.zeros(n), np.zeros(m), offs, 0.0, False, short)


def test_no_allocation_in_a_compiled_loop():
    numba = pytest.importorskip("numba")
    try:
        from numba.core.runtime import _nrt_python as nrt
    except ImportError:  # pragma: no cover - numba internals moved
        pytest.skip("numba NRT statistics unavailable")
    project, integrate = pk.project_levels, pk.integrate_zbar

    @numba.njit
    def loop(reps, J, Jd, v, X, offs, st, scratch):
        Xp, Cp, zb, G, Gp, Gp0, Gdv, N, zd, smin, smax = st
        k = offs.shape[0] - 1
        m, n = J.shape
        rank = np.zeros(k, dtype=np.int64)
        solver = np.zeros(k, dtype=np.int64)
        e3 = np.zeros((0, n, n))
        e2 = np.zeros((0, n))
        C = np.zeros((m, m))
        dz = np.zeros(m)
        ok = True
        for _ in range(reps):
            project(
                J,
                Jd,
                v,
                offs,
                0.0025,
                1e-8,
                1e6,
                G,
                Gp,
                Gp0,
                Gdv,
                N,
                smin,
                smax,
                rank,
                solver,
                scratch,
                False,
                e3,
                e3,
                e2,
                e2,
            )
            integrate(J, X, v, G, Gp0, offs, True, Xp, Cp, zb, zd, C, dz)
            ok &= solver.sum() == 0
        return ok

    rng = np.random.default_rng(8)
    n, dims = 7, [3, 2]
    offs = _offs(dims)
    m = int(offs[-1])
    J = _well_conditioned(rng, n, dims)
    st = tuple(_state(m, n, 2)[name] for name in ("X_prev", "C_prev", "zbar"))
    st += tuple(
        _state(m, n, 2)[name]
        for name in ("Gamma", "Gp", "Gp0", "Gdv", "N", "zbar_dot", "smin", "smax")
    )
    args = (
        J,
        J.copy(),
        np.ones(n),
        np.ones(m),
        offs,
        st,
        np.zeros(pk.scratch_size(m, n)),
    )
    assert loop(1, *args)
    was_enabled = nrt.memsys_stats_enabled()
    nrt.memsys_enable_stats()
    try:
        a0 = nrt.memsys_get_stats_alloc() + nrt.memsys_get_stats_mi_alloc()
        loop(1, *args)
        a1 = nrt.memsys_get_stats_alloc() + nrt.memsys_get_stats_mi_alloc()
        loop(200, *args)
        a2 = nrt.memsys_get_stats_alloc() + nrt.memsys_get_stats_mi_alloc()
    finally:
        if not was_enabled:
            nrt.memsys_disable_stats()
    # the call itself allocates its small arrays; the 200 stage calls add nothing
    assert a2 - a1 == a1 - a0


# ---------------------------------------------------------------- eigenvalues
def _eig_case(rng, m, kind):
    if kind == "spd":
        B = rng.standard_normal((m, m + 3))
        return B @ B.T
    if kind == "rank_deficient":
        B = rng.standard_normal((m, max(m - 1, 0)))
        return B @ B.T
    if kind == "duplicate_row":
        B = rng.standard_normal((m, m + 2))
        B[-1] = B[0]
        return B @ B.T
    Q, _ = np.linalg.qr(rng.standard_normal((m, m)))
    if kind == "nearly_singular":
        d = 10.0 ** rng.uniform(-14.0, 0.0, m)
        d[0] = 1e-15
    elif kind == "clustered":
        d = 1.0 + 1e-9 * rng.standard_normal(m)
    elif kind == "indefinite":
        d = rng.standard_normal(m)
    elif kind == "huge":
        d = 1e200 * rng.uniform(0.1, 1.0, m)
    elif kind == "tiny":
        d = 1e-200 * rng.uniform(0.1, 1.0, m)
    else:  # zero
        return np.zeros((m, m))
    A = (Q * d) @ Q.T
    return 0.5 * (A + A.T)


EIG_KINDS = (
    "spd",
    "rank_deficient",
    "duplicate_row",
    "nearly_singular",
    "clustered",
    "indefinite",
    "huge",
    "tiny",
    "zero",
)


@pytest.mark.parametrize("kind", EIG_KINDS)
@pytest.mark.parametrize("m", [1, 2, 3, 4, 6, 12])
def test_sym_eig_extremes_matches_eigvalsh(m, kind):
    rng = np.random.default_rng(100 * m + EIG_KINDS.index(kind))
    for _ in range(20):
        A = _eig_case(rng, m, kind)
        ev = np.linalg.eigvalsh(A)
        lo, hi = pk._sym_eig_extremes(A.ravel().copy(), m, np.full(m * m, np.nan))
        scale = float(np.max(np.abs(ev)))
        assert abs(lo - ev[0]) <= 1e-14 * scale
        assert abs(hi - ev[-1]) <= 1e-14 * scale


@pytest.mark.parametrize("m", [4, 6, 12])
def test_sym_eig_extremes_with_entries_at_underflow(m):
    """Entries far below the largest (1e-160 against 1) are dropped by the
    Householder steps, not reflected: u^T u would underflow and give NaN."""
    A = np.diag(np.arange(1.0, m + 1.0))
    A[2:, 0] = A[0, 2:] = 1e-160
    lo, hi = pk._sym_eig_extremes(A.ravel().copy(), m, np.zeros(m * m))
    ev = np.linalg.eigvalsh(A)
    assert abs(lo - ev[0]) <= 1e-14 * ev[-1] and abs(hi - ev[-1]) <= 1e-14 * ev[-1]


@pytest.mark.parametrize("m", [2, 3, 5])
def test_sym_eig_extremes_reads_the_lower_triangle_only(m):
    rng = np.random.default_rng(m)
    A = _eig_case(rng, m, "spd")
    a = A.copy()
    a[np.triu_indices(m, 1)] = np.nan
    lo, hi = pk._sym_eig_extremes(a.ravel(), m, np.zeros(m * m))
    ev = np.linalg.eigvalsh(A)
    np.testing.assert_allclose([lo, hi], [ev[0], ev[-1]], rtol=0, atol=1e-14 * ev[-1])


@pytest.mark.parametrize("m", [1, 3, 4])
def test_sym_eig_extremes_non_finite_gives_nan(m):
    A = np.eye(m)
    A[-1, 0] = np.inf if m > 1 else np.nan
    lo, hi = pk._sym_eig_extremes(A.ravel(), m, np.zeros(m * m))
    assert np.isnan(lo) and np.isnan(hi)
