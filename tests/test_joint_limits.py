"""Joint limits (papc.constraints): URDF bounds, the viable box, the SNS stage.

Physics and math are checked against identities and against independent code:
the viable box in a 1-D double-integrator simulation, the compiled SNS stage
against the NumPy reference (tests/reference_sns.py) and against papc's
unconstrained law (papc.priority.project) on random chains.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
import reference_sns
from conftest import PANDA_FINGERS
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from test_random_robots import random_chain

import papc
from papc.constraints import JointBounds, JointLimits, check_urdf_limits
from papc.constraints.sns import (
    STATUS_ACTIVE,
    STATUS_INFEASIBLE,
    STATUS_LEVEL_DROPPED,
    STATUS_TORQUE_DROPPED,
    saturate,
)
from papc.exceptions import ModelError, NonFiniteError, ParameterError, ShapeError
from papc.priority import project

LINK = (
    '<link name="{0}"><inertial><mass value="1"/><origin xyz="0 0 0.1"/>'
    '<inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/>'
    "</inertial></link>"
)


def write_urdf(tmp_path, joints: list[tuple[str, str, str]]) -> str:
    """A serial chain: one (name, type, limit element) per joint."""
    links = ['<link name="base"/>'] + [LINK.format(f"l{i}") for i in range(len(joints))]
    body = []
    parent = "base"
    for i, (name, kind, limit) in enumerate(joints):
        body.append(
            f'<joint name="{name}" type="{kind}"><parent link="{parent}"/>'
            f'<child link="l{i}"/><origin xyz="0 0 0.2"/><axis xyz="0 1 0"/>'
            f"{limit}</joint>"
        )
        parent = f"l{i}"
    path = tmp_path / "chain.urdf"
    path.write_text('<robot name="t">' + "".join(links + body) + "</robot>")
    return str(path)


# --------------------------------------------------------------------------- #
# URDF limits
# --------------------------------------------------------------------------- #
def test_panda_limits_come_from_its_urdf(panda):
    b = JointLimits().resolve(panda)
    m = panda.model
    assert isinstance(b, JointBounds)
    assert b.names == tuple(f"panda_joint{i}" for i in range(1, 8))
    assert b.n == panda.nv == 7
    np.testing.assert_array_equal(b.q_index, np.arange(7))
    np.testing.assert_array_equal(b.q_min, m.lowerPositionLimit)
    np.testing.assert_array_equal(b.q_max, m.upperPositionLimit)
    np.testing.assert_array_equal(b.v_max, m.velocityLimit)
    np.testing.assert_array_equal(b.tau_max, [87, 87, 87, 87, 12, 12, 12])
    # no acceleration limit given: braking derived from torque, no bound imposed
    assert b.a_max_derived.all() and np.all(np.isfinite(b.a_max) & (b.a_max > 0))
    assert np.all(np.isinf(b.a_box))
    assert b.unbounded == ()
    assert not b.q_min.flags.writeable
    # the derivation: brake_fraction * tau_max / max M_jj; M_jj at q0 is below
    panda.update(panda.neutral(), np.zeros(7))
    assert np.all(b.a_max <= 0.5 * b.tau_max / np.diag(panda.M) + 1e-12)
    assert "braking deceleration derived" in b.summary()


def test_explicit_values_and_margin(panda):
    b = JointLimits(acceleration=10.0, velocity=1.0, torque=False, margin=0.05)
    r = b.resolve(panda)
    np.testing.assert_allclose(r.q_min, panda.model.lowerPositionLimit + 0.05)
    np.testing.assert_allclose(r.q_max, panda.model.upperPositionLimit - 0.05)
    np.testing.assert_array_equal(r.v_max, np.ones(7))
    np.testing.assert_array_equal(r.a_max, np.full(7, 10.0))
    np.testing.assert_array_equal(r.a_box, np.full(7, 10.0))
    assert np.all(np.isinf(r.tau_max)) and not r.a_max_derived.any()
    lo, hi = -np.ones(7), np.ones(7)
    r = JointLimits(position=(lo, hi), velocity=False).resolve(panda)
    np.testing.assert_array_equal(r.q_min, lo)
    assert np.all(np.isinf(r.v_max))


def test_continuous_and_unlimited_joints_have_no_bound(tmp_path):
    path = write_urdf(
        tmp_path,
        [
            ("spin", "continuous", '<limit effort="10" velocity="2"/>'),
            ("free", "revolute", '<limit effort="0" velocity="0"/>'),
            (
                "arm",
                "revolute",
                '<limit lower="-1" upper="1" effort="5" velocity="3"/>',
            ),
        ],
    )
    robot = papc.load_robot(path, geometry=False)
    b = JointLimits().resolve(robot)
    assert b.names == ("spin", "free", "arm")
    assert b.q_index[0] == -1  # (cos, sin): no scalar position
    assert b.unbounded == ("spin", "free")
    np.testing.assert_array_equal(b.q_min, [-np.inf, -np.inf, -1.0])
    np.testing.assert_array_equal(b.v_max, [2.0, np.inf, 3.0])
    np.testing.assert_array_equal(b.tau_max, [10.0, np.inf, 5.0])
    lo, hi, bad = b.acceleration_box(pin.neutral(robot.model), np.zeros(3), 1e-3)
    assert bad == 0 and hi[1] == np.inf and lo[1] == -np.inf
    assert np.isfinite(hi[0])  # velocity bound only
    assert " -" in b.summary().splitlines()[1]


def test_inverted_limit_is_a_model_error_naming_the_joint(tmp_path):
    path = write_urdf(
        tmp_path,
        [
            (
                "good",
                "revolute",
                '<limit lower="-1" upper="1" effort="5" velocity="3"/>',
            ),
            (
                "bad",
                "revolute",
                '<limit lower="1" upper="-1" effort="5" velocity="3"/>',
            ),
        ],
    )
    with pytest.raises(ModelError, match=r"joint 'bad'.*inverted"):
        check_urdf_limits(path)
    with pytest.raises(ModelError, match=r"joint 'bad'.*inverted"):
        papc.load_robot(path, geometry=False)  # refused at load
    # a model made in code is checked when the limits are resolved
    fine = '<limit lower="-1" upper="1" effort="5" velocity="3"/>'
    good = write_urdf(tmp_path, [("good", "revolute", fine), ("bad", "revolute", fine)])
    model = papc.load_robot(good, geometry=False).model
    model.lowerPositionLimit[1], model.upperPositionLimit[1] = 1.0, -1.0
    robot = papc.Robot(model, name="chain")
    ok = write_urdf(
        tmp_path,
        [("bad", "revolute", '<limit lower="-1" upper="1" effort="5" velocity="3"/>')],
    )
    robot = papc.load_robot(ok, geometry=False)
    robot.model.lowerPositionLimit[0], robot.model.upperPositionLimit[0] = 1.0, -1.0
    with pytest.raises(ModelError, match=r"joint 'bad'.*inverted"):
        JointLimits().resolve(robot)  # a model edited in code
    with pytest.raises(ModelError, match="joint 'bad'"):  # checked even if unused
        JointLimits(position=False).resolve(robot)


@pytest.mark.parametrize("text", ["nan", "inf", "-inf", "abc"])
def test_non_finite_urdf_limit_is_a_model_error_naming_the_joint(tmp_path, text):
    path = write_urdf(
        tmp_path,
        [
            (
                "elbow",
                "revolute",
                f'<limit lower="{text}" upper="1" effort="5" velocity="3"/>',
            )
        ],
    )
    with pytest.raises(
        ModelError, match=r"joint 'elbow'.*lower: expected a finite number"
    ):
        check_urdf_limits(path)
    with pytest.raises(ModelError, match=r"joint 'elbow'.*lower"):
        papc.load_robot(path, geometry=False)


def test_non_finite_or_negative_model_limit_is_a_model_error(tmp_path):
    path = write_urdf(
        tmp_path,
        [
            (
                "wrist",
                "revolute",
                '<limit lower="-1" upper="1" effort="5" velocity="3"/>',
            )
        ],
    )
    robot = papc.load_robot(path, geometry=False)
    robot.model.lowerPositionLimit[0] = np.nan
    with pytest.raises(ModelError, match=r"joint 'wrist'.*finite"):
        JointLimits().resolve(robot)
    robot.model.lowerPositionLimit[0] = -1.0
    robot.model.velocityLimit[0] = -2.0
    with pytest.raises(ModelError, match=r"joint 'wrist'.*velocity"):
        JointLimits().resolve(robot)


def test_models_built_in_code_without_limits_have_none():
    robot = random_chain(3, 4)
    robot.model.lowerPositionLimit[:] = -np.finfo(float).max  # Pinocchio's default
    robot.model.upperPositionLimit[:] = np.finfo(float).max
    b = JointLimits().resolve(robot)
    assert np.all(np.isinf(b.q_min)) and np.all(np.isinf(b.v_max))
    assert np.all(np.isinf(b.tau_max)) and np.all(np.isinf(b.a_max))


def test_coupled_actuator_map_needs_explicit_limits(dual_xyz):
    with pytest.raises(ModelError, match=r"actuator 'th1'.*couples"):
        JointLimits().resolve(dual_xyz)
    b = JointLimits(position=False, velocity=False).resolve(dual_xyz)
    np.testing.assert_array_equal(b.tau_max, [5, 5, 50, 5, 5, 50])
    assert b.names == ("th1", "th2", "z1", "th3", "th4", "z2")


def test_user_input_is_checked():
    with pytest.raises(ParameterError, match="velocity"):
        JointLimits(velocity=-1.0)
    with pytest.raises(NonFiniteError):
        JointLimits(acceleration=[1.0, np.nan])
    with pytest.raises(ParameterError, match="margin"):
        JointLimits(margin=-0.1)
    with pytest.raises(ParameterError, match="brake_fraction"):
        JointLimits(brake_fraction=2.0)
    with pytest.raises(ParameterError, match="lower < upper"):
        JointLimits(position=([0.0], [0.0]))
    with pytest.raises(ParameterError, match="did you mean 'velocity'"):
        JointLimits.coerce({"velocty": True})
    assert JointLimits.coerce(True) == JointLimits()
    assert JointLimits.coerce(False) is None and JointLimits.coerce(None) is None
    assert JointLimits.coerce({"margin": 0.1}).margin == 0.1
    with pytest.raises(ParameterError):
        JointLimits.coerce("yes")


def test_resolve_checks_sizes_and_margin(panda):
    with pytest.raises(ShapeError, match=r"velocity: expected shape \(7,\)"):
        JointLimits(velocity=[1.0, 2.0]).resolve(panda)
    with pytest.raises(ParameterError, match="panda_joint4"):
        JointLimits(margin=1.6).resolve(panda)  # joint 4 spans 3.0 rad
    with pytest.raises(ParameterError, match="integrator"):
        JointLimits().resolve(panda).acceleration_box(
            np.zeros(7), np.zeros(7), 1e-3, integrator="rk2"
        )


# --------------------------------------------------------------------------- #
# the viable box, one joint
# --------------------------------------------------------------------------- #
def one_joint(q_max=1.0, v_max=2.0, a_max=10.0):
    return JointBounds(
        names=("j",),
        q_index=np.array([0]),
        q_min=np.array([-q_max]),
        q_max=np.array([q_max]),
        v_max=np.array([v_max]),
        a_max=np.array([a_max]),
        a_box=np.array([a_max]),
        tau_max=np.array([np.inf]),
        a_max_derived=np.array([False]),
        limits=JointLimits(acceleration=a_max),
    )


def step(q, v, a, dt, integrator):
    if integrator == "euler":
        v = v + dt * a
        return q + dt * v, v
    return q + dt * v + 0.5 * dt * dt * a, v + dt * a


@pytest.mark.parametrize("integrator", ["exact", "euler"])
def test_viability_stops_a_joint_at_its_position_limit(integrator):
    """A 1-D double integrator pushed at full acceleration toward its limit."""
    dt, A, V, q_max = 1e-3, 10.0, 2.0, 1.0
    b = one_joint(q_max, V, A)
    q, v = np.array([-0.5]), np.array([0.0])
    worst, fastest, hardest = -np.inf, 0.0, 0.0
    for _ in range(3000):
        lo, hi, bad = b.acceleration_box(q, v, dt, integrator=integrator)
        assert bad == 0 and lo[0] <= hi[0]
        a = min(max(1e3, lo[0]), hi[0])  # the command wants far more
        hardest = max(hardest, abs(a))
        q, v = step(q, v, a, dt, integrator)
        worst = max(worst, q[0] - q_max)
        fastest = max(fastest, abs(v[0]))
    assert worst <= 1e-12  # never beyond the limit
    assert fastest <= V * (1 + 1e-12) and hardest <= A * (1 + 1e-12)
    assert q[0] > q_max - 1e-4 and abs(v[0]) < 1e-3  # parked at the limit


@pytest.mark.parametrize("integrator", ["exact", "euler"])
def test_naive_one_step_bound_brakes_too_late(integrator):
    """The same run with (L2) and |a| <= A only: the joint overshoots."""
    dt, A, q_max = 1e-3, 10.0, 1.0
    c = 0.5 if integrator == "exact" else 1.0
    q, v, worst = -0.5, 0.0, -np.inf
    for _ in range(3000):
        hi = min((q_max - q - dt * v) / (c * dt * dt), A)
        a = max(min(1e3, hi), -A)
        (q,), (v,) = step(np.array([q]), np.array([v]), a, dt, integrator)
        worst = max(worst, q - q_max)
    assert worst > 0.1


@settings(max_examples=200, deadline=None)
@given(
    frac=st.floats(-0.999, 0.999),
    vel=st.floats(-1.0, 1.0),
    pick=st.floats(0.0, 1.0),
    integrator=st.sampled_from(["exact", "euler"]),
)
def test_any_acceleration_in_the_box_keeps_the_joint_viable(
    frac, vel, pick, integrator
):
    """From a viable state, every a in [lo, hi] leads to a viable state."""
    dt, A, V, q_max = 1e-3, 10.0, 2.0, 1.0
    b = one_joint(q_max, V, A)
    q = frac * q_max
    room = math.sqrt(2 * A * (q_max - q)) if vel > 0 else math.sqrt(2 * A * (q + q_max))
    v = vel * min(V, room)
    lo, hi, bad = b.acceleration_box(
        np.array([q]), np.array([v]), dt, integrator=integrator
    )
    assert bad == 0 and lo[0] <= hi[0]
    a = lo[0] + pick * (hi[0] - lo[0])
    (q1,), (v1,) = step(np.array([q]), np.array([v]), a, dt, integrator)
    tol = 1e-9
    assert (
        -q_max - tol <= q1 <= q_max + tol and abs(v1) <= V + tol and abs(a) <= A + tol
    )
    assert v1 <= math.sqrt(max(0.0, 2 * A * (q_max - q1))) + 1e-6
    assert v1 >= -math.sqrt(max(0.0, 2 * A * (q1 + q_max))) - 1e-6


def test_box_outside_the_range_forbids_moving_further_out():
    b = one_joint(1.0, 2.0, 10.0)
    lo, hi, _ = b.acceleration_box(np.array([1.2]), np.array([0.5]), 1e-3)
    assert hi[0] == pytest.approx(-10.0) and lo[0] <= hi[0]  # brakes at A
    lo, hi, _ = b.acceleration_box(np.array([1.2]), np.array([-0.5]), 1e-3)
    assert hi[0] == pytest.approx(10.0)  # -v/dt = 500 (no turning out), then A
    lo, hi, bad = b.acceleration_box(np.array([0.99]), np.array([2.0]), 1e-3)
    assert bad == 1 and lo[0] == hi[0]  # too fast to stop: position wins
    assert np.isfinite(lo[0])


# --------------------------------------------------------------------------- #
# the SNS stage on random chains
# --------------------------------------------------------------------------- #
def chain_problem(seed: int, n: int, dims: tuple[int, ...], damping: float = 0.0):
    """A random chain's stack: tip position rows, then rows of frames p<i>."""
    robot = random_chain(seed, n)
    rng = np.random.default_rng(seed + 1000)
    q = rng.uniform(-2.0, 2.0, n)
    v = rng.normal(size=n)
    robot.update(q, v)
    frames = ["tip"] + [f"p{i}" for i in range(n - 1, -1, -1)]
    Js, Jds = [], []
    for lv, d in enumerate(dims):
        fid = robot.frame_id(frames[lv])
        Js.append(robot.frame_jacobian(fid)[:d].copy())
        Jds.append(robot.frame_jacobian_dot(fid)[:d].copy())
    P = project(Js, Jds, damping=damping, warn=False)
    m = sum(dims)
    return {
        "robot": robot,
        "proj": P,
        "Gamma": P.Gamma,
        "Gp": P.Gamma_pinv,
        "Gp0": P.Gamma_pinv_exact,
        "J": np.vstack(Js),
        "offs": np.cumsum((0, *dims)),
        "Gdv": P.Gamma_dot @ v,
        "zdd": rng.normal(size=m) * 3.0,
        "a_null": rng.normal(size=n) * 2.0,
        "N": P.N[-1],
        "M": robot.M.copy(),
        "h": robot.h.copy(),
        "lam2": damping * damping,
        "rng": rng,
    }


def unconstrained(pb):
    return pb["Gp"] @ (pb["zdd"] - pb["Gdv"]) + pb["N"] @ pb["a_null"]


def run(pb, lo, hi, torque=None, use_null=True, impl=saturate):
    kw = {"use_null": use_null, "lam2": pb["lam2"]}
    if torque is not None:
        kw.update(M=pb["M"], h=pb["h"], tau_lo=-torque, tau_hi=torque)
    args = [
        pb[k] for k in ("Gamma", "Gp", "Gp0", "J", "offs", "Gdv", "zdd", "a_null", "N")
    ]
    return impl(*args, lo, hi, **kw)


def random_bounds(pb, rng, tight=0.6):
    q = unconstrained(pb)
    span = tight * np.abs(q).max()
    lo = -np.abs(rng.normal(size=q.size)) * span
    hi = np.abs(rng.normal(size=q.size)) * span
    return lo, hi


STACKS = [(4, (2,)), (6, (3, 2)), (7, (3, 2, 1)), (8, (3, 3)), (5, (1, 1, 1))]


@pytest.mark.parametrize("n, dims", STACKS)
@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("damping", [0.0, 0.05])
def test_without_an_active_bound_the_stage_is_papcs_law(n, dims, seed, damping):
    pb = chain_problem(seed, n, dims, damping)
    q = unconstrained(pb)
    tau = pb["M"] @ q + pb["h"]
    inf = np.full(n, np.inf)
    for lo, hi, torque in (
        (-inf, inf, None),
        (-np.abs(q) - 1.0, np.abs(q) + 1.0, np.abs(tau) + 1.0),  # finite, not binding
    ):
        res = run(pb, lo, hi, torque)
        np.testing.assert_allclose(res.qdd, q, rtol=0, atol=1e-12)
        assert res.status == 0 and res.feasible and not res.active
        np.testing.assert_array_equal(res.scale, np.ones(len(dims) + 1))
        assert not res.saturated.any()
        if torque is not None:
            np.testing.assert_allclose(res.tau, tau, rtol=0, atol=1e-10)


@pytest.mark.parametrize("n, dims", STACKS)
@pytest.mark.parametrize("seed", range(10))
def test_compiled_stage_matches_the_numpy_reference(n, dims, seed):
    pb = chain_problem(seed, n, dims)
    rng = pb["rng"]
    lo, hi = random_bounds(pb, rng)
    q = unconstrained(pb)
    torque = None
    if seed % 2:
        torque = (
            np.abs(pb["M"] @ q + pb["h"]).max() * rng.uniform(0.4, 1.2) * np.ones(n)
        )
    res = run(pb, lo, hi, torque)
    qdd, _, scale, status = run(pb, lo, hi, torque, impl=reference_sns.sns)
    size = max(1.0, np.abs(qdd).max())
    np.testing.assert_allclose(res.qdd, qdd, rtol=0, atol=1e-9 * size)
    np.testing.assert_allclose(res.scale, scale, rtol=0, atol=1e-9)
    assert res.status == status


def level_residuals(pb, qdd, scale):
    """Per level: |Jbar_i qdd - (s_i zdd_i - Gdv_i)|_inf and its scale."""
    out = []
    offs = pb["offs"]
    for i in range(len(offs) - 1):
        sl = slice(offs[i], offs[i + 1])
        want = scale[i] * pb["zdd"][sl] - pb["Gdv"][sl]
        got = pb["Gamma"][sl] @ qdd
        size = 1 + np.abs(pb["zdd"][sl]).max() + np.abs(pb["Gdv"][sl]).max()
        size += np.abs(pb["Gamma"][sl]).max() * np.abs(qdd).max()
        out.append((np.abs(got - want).max(), size))
    return out


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 10_000),
    stack=st.sampled_from(STACKS[1:]),
    tight=st.floats(0.2, 1.0),
    torque=st.booleans(),
)
# pinned joints leave sub-problems worse conditioned than Gamma: here the NumPy
# reference itself meets level 1 to 4.8e-9 of its size (the compiled stage 2.3e-9)
@example(seed=4767, stack=(7, (3, 2, 1)), tight=0.5, torque=False)
def test_strict_priority_with_bounds(seed, stack, tight, torque):
    """A lower level never disturbs a higher one the bounds leave feasible (to
    1e-8 of the level's size: the SNS solves each level with the joints pinned
    so far, whose conditioning the residual carries)."""
    n, dims = stack
    pb = chain_problem(seed, n, dims)
    if pb["proj"].rank_deficient:
        return  # truncated levels meet their retained directions only
    rng = pb["rng"]
    lo, hi = random_bounds(pb, rng, tight)
    tq = None
    if torque:
        q = unconstrained(pb)
        tq = np.abs(pb["M"] @ q + pb["h"]).max() * rng.uniform(0.5, 1.5) * np.ones(n)
    res = run(pb, lo, hi, tq)
    # met levels exactly, scaled ones along their direction (not distorted)
    for i, (err, size) in enumerate(level_residuals(pb, res.qdd, res.scale)):
        dropped = res.scale[i] == 0 and res.status & STATUS_LEVEL_DROPPED
        if not dropped:
            assert err <= 1e-8 * size, (i, res.scale)
    if res.feasible:
        assert np.all(res.qdd >= lo - 1e-8) and np.all(res.qdd <= hi + 1e-8)
    # a different command of the lowest level (or null space): higher levels
    # come out the same, whether met or scaled
    pb2 = dict(pb)
    last = slice(pb["offs"][-2], pb["offs"][-1])
    pb2["zdd"] = pb["zdd"].copy()
    pb2["zdd"][last] = rng.normal(size=last.stop - last.start) * 10.0
    pb2["a_null"] = rng.normal(size=n) * 10.0
    res2 = run(pb2, lo, hi, tq)
    if res.active and res2.active:
        k = len(dims)
        np.testing.assert_array_equal(res.scale[: k - 1], res2.scale[: k - 1])
        for i in range(k - 1):
            sl = slice(pb["offs"][i], pb["offs"][i + 1])
            a1 = pb["Gamma"][sl] @ res.qdd
            a2 = pb["Gamma"][sl] @ res2.qdd
            np.testing.assert_allclose(
                a1, a2, rtol=0, atol=1e-9 * (1 + np.abs(a1).max())
            )


def test_level_one_met_exactly_while_level_two_is_scaled():
    """Bounds that leave level 1 feasible: it is met as without limits (1e-9)."""
    pb = chain_problem(5, 6, (3, 2))
    offs = pb["offs"]
    pb["zdd"][offs[1] :] *= 40.0  # a level-2 command the bounds cannot follow
    pb["a_null"][:] = 0.0
    sl1 = slice(offs[0], offs[1])
    q1 = pb["Gp"][:, sl1] @ (pb["zdd"][sl1] - pb["Gdv"][sl1])  # level 1 alone
    q = unconstrained(pb)
    width = 1.5 * np.abs(q1).max()
    assert np.abs(q).max() > width  # the full law crosses the box
    lo, hi = np.full(6, -width), np.full(6, width)
    res = run(pb, lo, hi)
    assert res.active and res.feasible
    assert res.scale[0] == 1.0 and 0.0 < res.scale[1] < 1.0
    J1 = pb["J"][sl1]
    np.testing.assert_allclose(J1 @ res.qdd, J1 @ q, rtol=0, atol=1e-9)
    assert np.all(np.abs(res.qdd) <= width * (1 + 1e-9))
    assert res.saturated.any()
    err, size = level_residuals(pb, res.qdd, res.scale)[1]
    assert err <= 1e-9 * size  # level 2 shrunk along its direction


def test_torque_bounds_are_honoured_in_the_solve():
    pb = chain_problem(2, 7, (3, 2))
    q = unconstrained(pb)
    tau = pb["M"] @ q + pb["h"]
    limit = 0.6 * np.abs(tau).max() * np.ones(7)
    inf = np.full(7, np.inf)
    res = run(pb, -inf, inf, limit)
    assert res.active and res.feasible
    assert np.all(np.abs(res.tau) <= limit * (1 + 1e-9))
    np.testing.assert_allclose(res.tau, pb["M"] @ res.qdd + pb["h"], atol=1e-10)
    assert np.abs(res.saturated_torque).sum() >= 1
    assert res.scale[0] > 0.0


def test_empty_box_and_infeasible_torque_are_reported():
    pb = chain_problem(1, 6, (3, 2))
    lo, hi = np.full(6, -1.0), np.full(6, 1.0)
    lo[2], hi[2] = 2.0, 1.0  # inverted: its midpoint
    res = run(pb, lo, hi)
    assert res.status & STATUS_INFEASIBLE and res.qdd[2] == pytest.approx(1.5)
    tight = np.abs(pb["h"]) * 0.1 + 1e-3  # cannot even hold against h
    res = run(pb, np.full(6, -1e-3), np.full(6, 1e-3), tight)
    assert res.status & STATUS_TORQUE_DROPPED and res.status & STATUS_INFEASIBLE
    assert res.status & STATUS_ACTIVE
    assert np.all(np.abs(res.qdd) <= 1e-3 * (1 + 1e-9))  # the box still holds


# --------------------------------------------------------------------------- #
# the Panda case, the stages wired by hand
# --------------------------------------------------------------------------- #
def panda_run(panda, limits_on: bool, seconds: float = 1.0):
    """Hand to start + (-0.3, 0, -0.3) m, Gains(100, 20), posture (1, 2)."""
    b = JointLimits().resolve(panda)
    tau_lo, tau_hi = b.torque_box()
    dt = 1e-3
    q = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
    q0, v = q.copy(), np.zeros(7)
    fid = panda.frame_id("panda_hand")
    panda.update(q, v)
    target = panda.placement(fid).translation + np.array([-0.3, 0.0, -0.3])
    excess, speed = 0.0, 0.0
    for _ in range(round(seconds / dt)):
        panda.update(q, v)
        J = panda.frame_jacobian(fid)[:3].copy()
        P = project([J], [panda.frame_jacobian_dot(fid)[:3].copy()], warn=False)
        zdd = 100.0 * (target - panda.placement(fid).translation) - 20.0 * (J @ v)
        args = (P.Gamma, P.Gamma_pinv, P.Gamma_pinv_exact, J, [0, 3])
        a_null = (q0 - q) - 2.0 * v
        if limits_on:
            lo, hi, _ = b.acceleration_box(q, v, dt, integrator="euler")
            res = saturate(
                *args, P.Gamma_dot @ v, zdd, a_null, P.N[-1], lo, hi,
                M=panda.M, h=panda.h, tau_lo=tau_lo, tau_hi=tau_hi,
            )  # fmt: skip
            tau = res.tau
        else:
            qdd = P.Gamma_pinv @ (zdd - P.Gamma_dot @ v) + P.N[-1] @ a_null
            tau = panda.M @ qdd + panda.h
        v = v + dt * panda.forward_dynamics(q, v, tau)
        q = q + dt * v
        excess = max(excess, np.maximum(q - b.q_max, b.q_min - q).max())
        speed = max(speed, (np.abs(v) / b.v_max).max())
    return excess, speed


def test_panda_case_stays_inside_its_bounds():
    panda = papc.load_robot("panda", locked_joints=PANDA_FINGERS, geometry=False)
    excess, speed = panda_run(panda, limits_on=False)
    assert excess > 0.1 and speed > 1.3  # the failure, reproduced
    excess, speed = panda_run(panda, limits_on=True)
    assert excess <= 1e-3 and speed <= 1.01
