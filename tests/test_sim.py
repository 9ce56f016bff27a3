"""Tests of papc.sim: integration, disturbances, limits, divergence and logs."""

from __future__ import annotations

import csv
import math
import warnings

import numpy as np
import pinocchio as pin
import pytest

import papc
from papc.controller import Controller, Gains, Level
from papc.exceptions import (
    FrameNotFound,
    LimitWarning,
    NonFiniteError,
    PapcError,
    ParameterError,
    ShapeError,
)
from papc.sim import (
    BallContact,
    CallableDisturbance,
    Log,
    Push,
    SimulationDiverged,
    Simulator,
)

FINGERS = ("panda_finger_joint1", "panda_finger_joint2")
Q_BALL = np.array([np.pi / 6, np.pi / 3, 0.0, np.pi / 6, np.pi / 3, 0.04])
Q_PANDA = np.array([0.1, -0.4, 0.2, -1.8, 0.1, 1.5, 0.6])
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


# --------------------------------------------------------------------------- #
# fixtures: own robot instances (the simulator may switch their gravity)
# --------------------------------------------------------------------------- #
@pytest.fixture
def panda() -> papc.Robot:
    return papc.load_robot("panda", locked_joints=FINGERS, geometry=False)


@pytest.fixture
def dual() -> papc.Robot:
    return papc.load_robot("dual_xyz", gravity=False, geometry=False)


def paper_controller(robot: papc.Robot, dt: float) -> Controller:
    """The paper's level 1 (relative tip position) and level 2 (upper tip)."""
    l1 = Level(
        papc.RelativePosition("upper_tip", "lower_tip"),
        gains=Gains((6400, 6400, 100), (480, 480, 80)),
        command=(0.0, 0.0, 0.0),
    )
    l2 = Level(
        papc.FramePosition("upper_tip"),
        gains=Gains(6400, 480),
        command=(0.0, 0.3, 0.0),
    )
    return Controller(robot, [l1, l2], dt)


def posture_controller(robot: papc.Robot, dt: float, q_ref) -> Controller:
    level = Level(papc.JointPosture(), gains=Gains(25.0, 10.0), command=q_ref)
    return Controller(robot, [level], dt)


def psi(a: float, b: float) -> np.ndarray:
    """The paper's (51c): Jacobian of the testbed's tip position."""
    return np.array(
        [
            [-0.3 * math.sin(a), -0.3 * math.cos(b), 0.0],
            [0.3 * math.cos(a), -0.3 * math.sin(b), 0.0],
            [0.0, 0.0, 1.0],
        ]
    )


def frame_position(robot: papc.Robot, q: np.ndarray, frame: str) -> np.ndarray:
    """World position of a frame from control coordinates, on a fresh data."""
    data = robot.model.createData()
    qm, _ = robot.to_model(q, None)
    pin.framesForwardKinematics(robot.model, data, qm)
    return data.oMf[robot.model.getFrameId(frame)].translation.copy()


def fd_jacobian(robot: papc.Robot, q: np.ndarray, frame: str) -> np.ndarray:
    """d(frame position)/d(q control), central differences (vector-space q)."""
    J = np.zeros((3, robot.nv))
    h = 1e-6
    for i in range(robot.nv):
        e = np.zeros(robot.nv)
        e[i] = h
        J[:, i] = (
            frame_position(robot, q + e, frame) - frame_position(robot, q - e, frame)
        ) / (2 * h)
    return J


def energy(robot: papc.Robot, q: np.ndarray, v: np.ndarray) -> float:
    data = robot.model.createData()
    qm, vm = robot.to_model(q, v)
    return pin.computeKineticEnergy(
        robot.model, data, qm, vm
    ) + pin.computePotentialEnergy(robot.model, data, qm)


# --------------------------------------------------------------------------- #
# integration
# --------------------------------------------------------------------------- #
@pytest.mark.filterwarnings("ignore::papc.LimitWarning")
def test_free_fall_energy_rk4_fourth_order_euler_first_order(panda):
    """Zero torque under gravity: kinetic + potential energy (computed with
    Pinocchio on a fresh data) is conserved; the drift shrinks like dt^4 (RK4) and
    dt (semi-implicit Euler)."""
    v0 = np.array([0.5, -0.3, 0.4, 0.2, -0.5, 0.3, 0.6])
    e0 = energy(panda, Q_PANDA, v0)
    drift = {}
    for integ in ("rk4", "euler"):
        for dt in (1e-3, 5e-4):
            sim = Simulator(panda, None, dt=dt, integrator=integ, gravity=True)
            log = sim.run(Q_PANDA, v0, 0.0, 0.2, progress=False)
            e = np.array(
                [energy(panda, q, v) for q, v in zip(log.q, log.v, strict=True)]
            )
            drift[integ, dt] = np.max(np.abs(e - e0))
            # gravity did work: about 10 J moved from potential to kinetic energy
            assert np.ptp(e - e[0]) < 1.0 and np.max(np.abs(log.q[-1] - Q_PANDA)) > 0.3
    assert drift["rk4", 1e-3] < 1e-9
    assert 10.0 < drift["rk4", 1e-3] / drift["rk4", 5e-4] < 24.0
    assert drift["euler", 1e-3] < 0.1
    assert 1.7 < drift["euler", 1e-3] / drift["euler", 5e-4] < 2.3


def test_euler_and_rk4_agree_to_first_order(panda):
    q_ref = Q_PANDA + 0.3
    err = {}
    for dt in (2e-3, 1e-3):
        ends = {}
        for integ in ("euler", "rk4"):
            ctrl = posture_controller(panda, dt, q_ref)
            sim = Simulator(panda, ctrl, integrator=integ)
            log = sim.run(Q_PANDA, np.zeros(7), 0.0, 0.2, progress=False)
            ends[integ] = log.q
            assert log.q.shape == (round(0.2 / dt), 7)
        err[dt] = np.max(np.abs(ends["euler"] - ends["rk4"]))
    assert err[1e-3] < 1e-3
    assert 1.6 < err[2e-3] / err[1e-3] < 2.5


def test_euler_step_satisfies_the_dynamics_with_actuator_map(dual):
    """(v[k+1] - v[k])/dt solves M qdd + h = tau + tau_ext (RNEA, model coords)."""
    ctrl = paper_controller(dual, 1e-3)
    push = Push("upper_tip", (3.0, -2.0, 1.0), 0.0, 0.05, ramp=0.01)
    ball = BallContact("upper_tip", "lower_tip", 0.06, 2000, 5)
    sim = Simulator(dual, ctrl, disturbances=[push, ball])
    dt = sim.dt
    log = sim.run(Q_BALL, np.zeros(6), 0.0, 0.04, progress=False)
    S = dual.actuator_map.S
    data = dual.model.createData()
    for k in (3, 17, 30):
        qdd = (log.v[k + 1] - log.v[k]) / dt
        np.testing.assert_allclose(
            log.q[k + 1], log.q[k] + dt * log.v[k + 1], atol=1e-15
        )
        tau_m = pin.rnea(dual.model, data, S @ log.q[k], S @ log.v[k], S @ qdd)
        np.testing.assert_allclose(
            S.T @ tau_m, log.tau[k] + log.tau_ext[k], rtol=1e-6, atol=1e-9
        )
    assert np.any(log.tau_ext[20] != 0)


def test_fast_euler_path_equals_general_path(dual):
    ball = BallContact("upper_tip", "lower_tip", 0.06, 2000, 5)
    push = Push("upper_tip", (1.0, 2.0, 0.0), 0.0, 0.03, ramp=0.01)
    logs = []
    for vector in (True, False):
        sim = Simulator(dual, paper_controller(dual, 1e-3), disturbances=[ball, push])
        sim._vector = vector
        logs.append(sim.run(Q_BALL, np.zeros(6), 0.0, 0.03, progress=False))
    np.testing.assert_allclose(logs[0].q, logs[1].q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(logs[0].v, logs[1].v, rtol=0, atol=1e-10)
    np.testing.assert_allclose(
        logs[0].forces["ball"], logs[1].forces["ball"], atol=1e-9
    )
    np.testing.assert_allclose(logs[0].q_end, logs[1].q_end, atol=1e-12)


def test_lie_group_joint_uses_the_general_path():
    """A pendulum on an unbounded revolute joint (nq = 2, nv = 1) matches the same
    pendulum on a plain revolute joint."""
    results = []
    for joint in (pin.JointModelRUBY(), pin.JointModelRY()):
        model = pin.Model()
        jid = model.addJoint(0, joint, pin.SE3.Identity(), "hinge")
        inertia = pin.Inertia.FromSphere(1.0, 0.05)
        inertia.lever = np.array([0.0, 0.0, -0.5])
        model.appendBodyToJoint(jid, inertia, pin.SE3.Identity())
        robot = papc.Robot(model, name="pendulum")
        q0 = pin.neutral(model)
        v0 = np.array([2.0])
        sim = Simulator(robot, None, dt=1e-3)
        assert sim._vector == (robot.nq == 1)
        log = sim.run(q0, v0, 0.0, 0.5, progress=False)
        if robot.nq == 2:
            angle = np.arctan2(log.q[:, 1], log.q[:, 0])
            np.testing.assert_allclose(np.hypot(log.q[:, 0], log.q[:, 1]), 1.0)
            assert log.q_names == ("hinge[0]", "hinge[1]")
        else:
            angle = log.q[:, 0]
        results.append(angle)
    np.testing.assert_allclose(results[0], results[1], atol=1e-9)
    assert np.ptp(results[0]) > 0.3


def test_acceleration_matches_robot_forward_dynamics(dual):
    push = Push("upper_tip", (1.0, 0.5, -2.0), 0.0, 1.0, ramp=0.0)
    sim = Simulator(dual, None, dt=1e-3, disturbances=[push])
    q = Q_BALL + 0.1
    v = np.linspace(-0.2, 0.3, 6)
    tau = np.linspace(0.1, -0.4, 6)
    ext = push.torque(dual, 0.5, q, v)
    np.testing.assert_allclose(
        sim.acceleration(q, v, tau, 0.5),
        dual.forward_dynamics(q, v, tau + ext),
        rtol=1e-12,
        atol=1e-12,
    )


def test_controller_slower_than_simulation_holds_the_torque(dual):
    ctrl = paper_controller(dual, 2e-3)
    sim = Simulator(dual, ctrl, dt=1e-3)
    log = sim.run(Q_BALL + 0.01, np.zeros(6), 0.0, 0.01, progress=False)
    assert len(log) == 10
    np.testing.assert_array_equal(log.tau[0], log.tau[1])
    assert not np.array_equal(log.tau[1], log.tau[2])
    with pytest.raises(ParameterError, match=r"dt: expected controller.dt / k"):
        Simulator(dual, ctrl, dt=1.5e-3)
    with pytest.raises(ParameterError, match=r"dt: expected controller.dt / k"):
        Simulator(dual, ctrl, dt=4e-3)


def test_gravity_switch_free_and_controlled(panda):
    sim = Simulator(panda, None, dt=1e-3, gravity=False)
    assert panda.gravity is False
    log = sim.run(Q_PANDA, np.zeros(7), 0.0, 0.05, progress=False)
    np.testing.assert_allclose(log.q_end, Q_PANDA, atol=1e-14)
    sim = Simulator(panda, None, dt=1e-3, gravity=True)
    log = sim.run(Q_PANDA, np.zeros(7), 0.0, 0.05, progress=False)
    assert np.max(np.abs(log.q_end - Q_PANDA)) > 1e-3
    # with a controller, h cancels gravity: the same motion either way
    ends = []
    for g in (True, False):
        ctrl = posture_controller(panda, 1e-3, Q_PANDA + 0.2)
        log = Simulator(panda, ctrl, gravity=g).run(
            Q_PANDA, np.zeros(7), 0.0, 0.05, progress=False
        )
        ends.append(log.q)
    np.testing.assert_allclose(ends[0], ends[1], atol=1e-9)
    with pytest.raises(ParameterError, match="gravity: expected None, True or False"):
        Simulator(panda, None, dt=1e-3, gravity="on")


# --------------------------------------------------------------------------- #
# Push
# --------------------------------------------------------------------------- #
def test_push_ramp_profile():
    p = Push("upper_tip", (3.0, 3.0, 0.0), start=30.0, stop=35.0, ramp=0.2)
    assert p.profile(29.9) == 0.0
    assert p.profile(30.0) == 0.0
    assert p.profile(30.05) == pytest.approx(0.5 * (1 - math.cos(math.pi / 4)))
    assert p.profile(30.1) == pytest.approx(0.5)
    assert p.profile(30.2) == pytest.approx(1.0)
    assert p.profile(32.5) == 1.0
    assert p.profile(34.85) == pytest.approx(0.5 * (1 - math.cos(math.pi * 0.75)))
    assert p.profile(34.9) == pytest.approx(0.5)
    assert p.profile(35.0) == pytest.approx(0.0, abs=1e-15)
    assert p.profile(35.1) == 0.0
    np.testing.assert_allclose(p.force_at(30.1), [1.5, 1.5, 0.0])
    step = Push("upper_tip", (1.0, 0.0, 0.0), start=1.0, stop=2.0, ramp=0.0)
    assert [step.profile(t) for t in (0.99, 1.0, 1.5, 2.0)] == [0.0, 1.0, 1.0, 0.0]


def test_push_torque_is_psi_transpose_force_on_the_testbed(dual):
    F = np.array([3.0, -1.5, 2.0])
    push = Push("upper_tip", F, start=0.0, stop=1.0, ramp=0.2)
    q = np.array([0.4, 1.1, 0.05, -0.3, 0.7, -0.02])
    tau = push.torque(dual, 0.5, q, np.zeros(6))
    expected = np.concatenate([psi(q[0], q[1]).T @ F, np.zeros(3)])
    np.testing.assert_allclose(tau, expected, atol=1e-12)
    np.testing.assert_allclose(push.force, F)
    # during the ramp, scaled by the profile; outside the window, zero
    np.testing.assert_allclose(push.torque(dual, 0.1, q, np.zeros(6)), 0.5 * expected)
    np.testing.assert_array_equal(push.torque(dual, 1.5, q, np.zeros(6)), np.zeros(6))
    np.testing.assert_array_equal(push.force, np.zeros(3))


def test_push_torque_is_fd_jacobian_transpose_force_on_panda(panda):
    F = np.array([2.0, -1.0, 4.0])
    push = Push("panda_hand_tcp", F, start=0.0, stop=1.0, ramp=0.0)
    tau = push.torque(panda, 0.5, Q_PANDA, np.zeros(7))
    J = fd_jacobian(panda, Q_PANDA, "panda_hand_tcp")
    np.testing.assert_allclose(tau, J.T @ F, rtol=1e-7, atol=1e-8)


def test_push_is_logged(dual):
    push = Push("upper_tip", (3.0, 3.0, 0.0), start=0.01, stop=0.05, ramp=0.01)
    sim = Simulator(dual, paper_controller(dual, 1e-3), disturbances=[push])
    log = sim.run(Q_BALL, np.zeros(6), 0.0, 0.06, progress=False)
    expected = np.array([push.force_at(t) for t in log.t])
    np.testing.assert_allclose(log.forces["push"], expected, atol=1e-12)
    np.testing.assert_allclose(
        log.force_magnitude["push"], np.linalg.norm(expected, axis=1), atol=1e-12
    )
    k = 30
    np.testing.assert_allclose(
        log.tau_ext[k], push.torque(dual, log.t[k], log.q[k], log.v[k]), atol=1e-12
    )
    assert np.all(log.tau_ext[:10] == 0) and np.any(log.tau_ext[20] != 0)
    # the push moved the upper tip away from its command
    assert np.max(np.abs(log.x[:, 3:5] - [0.0, 0.3])) > 1e-5


@pytest.mark.parametrize(
    ("kwargs", "exc", "match"),
    [
        ({"start": 2.0, "stop": 1.0}, ParameterError, r"Push.stop: expected stop >"),
        ({"start": 1.0, "stop": 1.0}, ParameterError, r"Push.stop: expected stop >"),
        ({"ramp": -0.1}, ParameterError, r"Push.ramp: expected a finite number >= 0"),
        ({"ramp": 0.6}, ParameterError, r"Push.ramp: expected ramp <= \(stop"),
        ({"force": (1.0, 2.0)}, ShapeError, r"Push.force: expected shape \(3,\)"),
        ({"force": (1.0, np.nan, 0)}, NonFiniteError, r"Push.force: expected finite"),
        ({"start": np.inf}, ParameterError, r"Push.start: expected a finite number"),
        ({"frame": 3}, ParameterError, r"Push.frame: expected a frame name"),
    ],
)
def test_push_rejects_bad_arguments(kwargs, exc, match):
    args = {"frame": "upper_tip", "force": (1.0, 0.0, 0.0), "start": 0.0, "stop": 1.0}
    args.update(kwargs)
    with pytest.raises(exc, match=match):
        Push(**args)


def test_unknown_frame_is_reported_at_construction(dual):
    with pytest.raises(FrameNotFound, match=r"no frame 'upper_tipp'.*upper_tip"):
        Simulator(
            dual, None, dt=1e-3, disturbances=[Push("upper_tipp", (1, 0, 0), 0, 1)]
        )


# --------------------------------------------------------------------------- #
# BallContact
# --------------------------------------------------------------------------- #
def test_ball_contact_force_law(dual):
    ball = BallContact("upper_tip", "lower_tip", 0.06, 2000.0, 5.0)
    # separated: lower tip at z2 - 0.1 = -0.1, gap 0.1 > D
    q = Q_BALL.copy()
    q[5] = 0.0
    tau = ball.torque(dual, 0.0, q, np.array([0, 0, -1.0, 0, 0, 1.0]))
    np.testing.assert_array_equal(tau, np.zeros(6))
    assert ball.magnitude == 0.0 and ball.penetration == pytest.approx(-0.04)
    # penetrating and closing: gap = z1 - z2 + 0.1 = 0.05, p = 0.01, dp/dt = 0.3
    q[5] = 0.05
    v = np.array([0, 0, -0.1, 0, 0, 0.2])
    tau = ball.torque(dual, 0.0, q, v)
    f = 2000.0 * 0.01 + 5.0 * 0.3
    assert ball.penetration == pytest.approx(0.01)
    assert ball.penetration_rate == pytest.approx(0.3)
    assert ball.magnitude == pytest.approx(f)
    np.testing.assert_allclose(ball.force, [0, 0, f])
    np.testing.assert_allclose(tau, [0, 0, f, 0, 0, -f], atol=1e-12)
    # penetrating but separating fast: the spring-damper would pull; clamped at 0
    q[5] = 0.041  # p = 0.001
    v = np.array([0, 0, 0.5, 0, 0, -0.5])  # dp/dt = -1: 2 - 5 < 0
    tau = ball.torque(dual, 0.0, q, v)
    assert ball.penetration == pytest.approx(0.001)
    assert ball.magnitude == 0.0
    np.testing.assert_array_equal(tau, np.zeros(6))


def test_ball_contact_along_the_line_between_frames(dual):
    ball = BallContact("upper_tip", "lower_tip", 0.08, 1000.0, 2.0, axis=None)
    q = np.array([0.5, 1.2, 0.0, 0.55, 1.1, 0.05])
    v = np.array([0.1, -0.2, -0.05, 0.3, 0.1, 0.02])
    tau = ball.torque(dual, 0.0, q, v)
    d = frame_position(dual, q, "upper_tip") - frame_position(dual, q, "lower_tip")
    gap = np.linalg.norm(d)
    n = d / gap
    Jrel = fd_jacobian(dual, q, "upper_tip") - fd_jacobian(dual, q, "lower_tip")
    p = 0.08 - gap
    pdot = -n @ (Jrel @ v)
    f = 1000.0 * p + 2.0 * pdot
    assert p > 0 and f > 0
    assert ball.magnitude == pytest.approx(f, rel=1e-7)
    np.testing.assert_allclose(ball.force, f * n, rtol=1e-7)
    np.testing.assert_allclose(tau, f * (n @ Jrel), rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize(
    ("args", "kwargs", "match"),
    [
        (("a", "b", 0.0, 1.0, 1.0), {}, r"BallContact.diameter: expected a finite"),
        (("a", "b", 0.1, -1.0, 1.0), {}, r"BallContact.stiffness: expected a finite"),
        (("a", "b", 0.1, 1.0, -1.0), {}, r"BallContact.damping: expected a finite"),
        (("a", "a", 0.1, 1.0, 1.0), {}, r"expected two different frames"),
        (("a", "b", 0.1, 1.0, 1.0), {"axis": "w"}, r"BallContact.axis: expected"),
        (("a", "b", 0.1, 1.0, 1.0), {"name": ""}, r"name: expected a non-empty"),
    ],
)
def test_ball_contact_rejects_bad_arguments(args, kwargs, match):
    with pytest.raises(ParameterError, match=match):
        BallContact(*args, **kwargs)


def test_testbed_ball_force_settles(dual):
    """Paper levels 1 and 2 squeezing the ball: equilibrium of the z loop.

    Level-1 z: zdd_ref = -kp_z g (command 0) with g the tip gap; Gamma^+ splits it
    over z1 and z2 (0.16 kg each), so the controller's z torques are -+0.08 kp_z g
    and at rest they balance the ball force: f = 0.08 kp_z g with g = D - f/k,
    f = 0.08 kp_z D / (1 + 0.08 kp_z / k) = 0.47809 N (about 0.48 N).
    """
    D, k = 0.06, 2000.0
    ball = BallContact("upper_tip", "lower_tip", D, k, 5.0)
    sim = Simulator(dual, paper_controller(dual, 1e-3), disturbances=[ball])
    log = sim.run(Q_BALL, np.zeros(6), 0.0, 2.0, progress=False)
    f = log.force_magnitude["ball"]
    expected = 0.08 * 100 * D / (1 + 0.08 * 100 / k)
    assert np.all(f >= 0.0)
    assert f[0] == 0.0 and f[100] > 0.4
    tail = f[log.t >= 1.5]
    assert np.ptp(tail) < 1e-6
    assert tail[-1] == pytest.approx(0.48, rel=0.05)
    assert tail[-1] == pytest.approx(expected, rel=1e-3)
    gap = log.x[-1, 2]
    assert gap == pytest.approx(D - tail[-1] / k, abs=1e-7)
    np.testing.assert_allclose(log.forces["ball"][-1], [0, 0, tail[-1]])
    # the upper tip holds its level-2 command in x, y
    np.testing.assert_allclose(log.x[-1, 3:5], [0.0, 0.3], atol=1e-6)


# --------------------------------------------------------------------------- #
# callables, divergence, bad input
# --------------------------------------------------------------------------- #
def test_callable_disturbance(dual):
    def spring(t, q, v):
        return -10.0 * (q - Q_BALL)

    sim = Simulator(dual, None, dt=1e-3, disturbances=[spring])
    log = sim.run(Q_BALL + 0.01, np.zeros(6), 0.0, 0.01, progress=False)
    np.testing.assert_allclose(log.tau_ext[0], -0.1 * np.ones(6))
    np.testing.assert_array_equal(log.forces["spring"], np.zeros((10, 3)))
    assert sim.disturbances[0].name == "spring"
    assert CallableDisturbance(lambda t, q, v: q).name == "callable"


def test_callable_disturbance_bad_output(dual):
    nan = Simulator(
        dual, None, dt=1e-3, disturbances=[lambda t, q, v: np.full(6, np.nan)]
    )
    with pytest.raises(NonFiniteError, match=r"disturbance 'callable' output at t = 0"):
        nan.run(Q_BALL, np.zeros(6), 0.0, 0.01, progress=False)

    def short(t, q, v):
        return np.zeros(5)

    bad = Simulator(dual, None, dt=1e-3, disturbances=[short])
    with pytest.raises(ShapeError, match=r"disturbance 'short'.*expected shape \(6,\)"):
        bad.run(Q_BALL, np.zeros(6), 0.0, 0.01, progress=False)

    def late_nan(t, q, v):
        return np.full(6, np.nan) if t > 0.004 else np.zeros(6)

    late = Simulator(dual, None, dt=1e-3, disturbances=[late_nan], integrator="rk4")
    with pytest.raises(NonFiniteError, match=r"disturbance 'late_nan'"):
        late.run(Q_BALL, np.zeros(6), 0.0, 0.01, progress=False)


@pytest.mark.filterwarnings("ignore::papc.LimitWarning")
@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_unstable_setup_diverges(dual, integrator):
    level = Level(papc.JointPosture(), gains=Gains(1e8, 1e5), command=Q_BALL)
    ctrl = Controller(dual, [level], 1e-2)
    sim = Simulator(dual, ctrl, integrator=integrator)
    with pytest.raises(
        SimulationDiverged, match=r"simulation diverged at t = "
    ) as info:
        sim.run(Q_BALL + 0.01, np.zeros(6), 0.0, 5.0, progress=False)
    assert 0.0 < info.value.t < 5.0
    assert isinstance(info.value, PapcError)
    assert 0 < len(info.value.log) < 500
    assert np.all(np.isfinite(info.value.log.q))


def test_run_rejects_bad_input(dual):
    sim = Simulator(dual, None, dt=1e-3)
    with pytest.raises(ShapeError, match=r"q0: expected shape \(6,\), got \(5,\)"):
        sim.run(np.zeros(5), np.zeros(6), 0.0, 1.0)
    with pytest.raises(NonFiniteError, match=r"v0: expected finite values"):
        sim.run(Q_BALL, np.full(6, np.nan), 0.0, 1.0)
    with pytest.raises(
        ParameterError, match=r"t1: expected t1 > t0 = 1.0 s, got 1.0 s"
    ):
        sim.run(Q_BALL, np.zeros(6), 1.0, 1.0)
    with pytest.raises(ParameterError, match=r"t1: expected t1 > t0"):
        sim.run(Q_BALL, np.zeros(6), 1.0, 0.5)
    with pytest.raises(
        ParameterError,
        match=r"t1: expected t1 - t0 to span at least one step \(dt = 0.001 s\)",
    ):
        sim.run(Q_BALL, np.zeros(6), 0.0, 1e-4)
    with pytest.raises(ParameterError, match=r"t0: expected a finite number"):
        sim.run(Q_BALL, np.zeros(6), np.nan, 1.0)


def test_simulator_rejects_bad_arguments(dual, panda):
    ctrl = paper_controller(dual, 1e-3)
    with pytest.raises(ParameterError, match=r"dt: expected a step \[s\]"):
        Simulator(dual, None)
    with pytest.raises(ParameterError, match=r"dt: expected a finite number > 0"):
        Simulator(dual, None, dt=-1e-3)
    with pytest.raises(ParameterError, match=r"integrator: expected 'euler' or 'rk4'"):
        Simulator(dual, ctrl, integrator="rk45")
    with pytest.raises(ParameterError, match=r"record_every: expected an integer >= 1"):
        Simulator(dual, ctrl, record_every=0)
    with pytest.raises(ParameterError, match=r"controller: expected a controller of"):
        Simulator(panda, ctrl)
    with pytest.raises(ParameterError, match=r"disturbances: expected Disturbance"):
        Simulator(dual, ctrl, disturbances=[3.0])
    with pytest.raises(ParameterError, match=r"expected unique names, got duplicates"):
        Simulator(
            dual,
            ctrl,
            disturbances=[
                Push("upper_tip", (1, 0, 0), 0, 1),
                Push("lower_tip", (1, 0, 0), 0, 1),
            ],
        )
    with pytest.raises(ParameterError, match=r"disturbance: expected a callable"):
        CallableDisturbance(3)


# --------------------------------------------------------------------------- #
# limits, progress
# --------------------------------------------------------------------------- #
def test_position_limit_counted_and_warned_once(dual):
    q0 = Q_BALL.copy()
    q0[2] = 0.3905  # z1; upper_z's limit is 0.4 m
    v0 = np.zeros(6)
    v0[2] = 1.0  # free carriage, no gravity: z1 = 0.3905 + k dt after step k
    sim = Simulator(dual, None, dt=1e-3)
    with pytest.warns(
        LimitWarning, match=r"upper_z q = 0.4005 outside \[-0.4, 0.4\]"
    ) as rec:
        log = sim.run(q0, v0, 0.0, 0.02, progress=False)
    assert len([w for w in rec if issubclass(w.category, LimitWarning)]) == 1
    lim = log.limit_violations
    assert lim["position"] == {"upper_z": 11}  # states after steps 10..20
    assert lim["position_ticks"] == 11 and lim["velocity_ticks"] == 0
    assert lim["velocity"] == {}


def test_velocity_limit_counted(panda):
    v0 = np.zeros(7)
    v0[0] = 3.0  # limit 2.175 rad/s
    sim = Simulator(panda, None, dt=1e-3, gravity=False)
    with pytest.warns(LimitWarning, match=r"panda_joint1 \|v\| = 3 > 2.175"):
        log = sim.run(Q_PANDA, v0, 0.0, 0.01, progress=False)
    assert log.limit_violations["velocity"] == {"panda_joint1": 11}
    assert log.limit_violations["position_ticks"] == 0


def test_progress_false_is_silent_and_true_draws_a_bar(dual, capsys):
    sim = Simulator(dual, None, dt=1e-3)
    sim.run(Q_BALL, np.zeros(6), 0.0, 0.05, progress=False)
    out = capsys.readouterr()
    assert out.out == "" and out.err == ""
    sim.run(Q_BALL, np.zeros(6), 0.0, 0.05)  # None: stderr is not a TTY here
    out = capsys.readouterr()
    assert out.out == "" and out.err == ""
    sim.run(Q_BALL, np.zeros(6), 0.0, 0.05, progress=True)
    out = capsys.readouterr()
    assert out.out == "" and "50/50" in out.err


# --------------------------------------------------------------------------- #
# the log
# --------------------------------------------------------------------------- #
@pytest.fixture
def testbed_log(dual) -> Log:
    ball = BallContact("upper_tip", "lower_tip", 0.06, 2000, 5)
    push = Push("upper_tip", (3.0, 3.0, 0.0), 0.005, 0.02, ramp=0.005)
    sim = Simulator(
        dual, paper_controller(dual, 1e-3), disturbances=[ball, push], record_every=2
    )
    return sim.run(Q_BALL, np.zeros(6), 0.0, 0.031, progress=False)


def test_log_shapes_and_metadata(testbed_log):
    log = testbed_log
    assert len(log) == 16  # 31 steps, every 2nd
    np.testing.assert_allclose(log.t, 2e-3 * np.arange(16), atol=1e-15)
    assert log.q.shape == log.v.shape == log.tau.shape == log.tau_ext.shape == (16, 6)
    for name in ("x", "zbar", "zbar_dot", "periodic", "aperiodic", "zdd_ref"):
        assert getattr(log, name).shape == (16, 6)
    assert log.rank_deficient.shape == (16, 2) and log.rank_deficient.dtype == bool
    assert log.saturated.dtype == bool and log.separation_active.all()
    assert log.forces["ball"].shape == (16, 3) and set(log.forces) == {"ball", "push"}
    assert log.joint_names == ("th1", "th2", "z1", "th3", "th4", "z2")
    assert log.joint_units == ("rad", "rad", "m", "rad", "rad", "m")
    assert log.labels[2] == "L1 upper_tip relative to lower_tip z"
    assert log.units == ("m",) * 6
    assert log.level_slices == ((0, 3), (3, 6)) and log.separated == (False, False)
    assert log.dt == 1e-3 and log.record_every == 2 and log.robot_name == "dual_xyz"
    assert log.t_end == pytest.approx(0.031)
    np.testing.assert_allclose(log.periodic_command[:, 3:], [[0.0, 0.3, 0.0]] * 16)
    lv = log.level(1)
    assert lv.name == log.level_names[1] and lv.labels == log.labels[3:]
    np.testing.assert_array_equal(lv.x, log.x[:, 3:6])
    np.testing.assert_array_equal(lv.rank_deficient, log.rank_deficient[:, 1])
    np.testing.assert_array_equal(log.level(-1).zbar, lv.zbar)
    part = log.between(0.004, 0.0101)
    np.testing.assert_allclose(part.t, [0.004, 0.006, 0.008, 0.010])
    np.testing.assert_array_equal(part.forces["push"], log.forces["push"][2:6])
    with pytest.raises(ParameterError, match=r"level: expected an index in \[0, 2\)"):
        log.level(2)
    with pytest.raises(ParameterError, match=r"t1: expected t1 >= t0"):
        log.between(0.02, 0.01)


def test_log_save_load_round_trip(testbed_log, tmp_path):
    log = testbed_log
    path = tmp_path / "run.npz"
    log.save(path)
    back = Log.load(path)
    for name in (
        "t", "q", "v", "tau", "tau_ext", "x", "zbar", "zbar_dot", "periodic",
        "aperiodic", "periodic_command", "aperiodic_command", "zdd_ref",
        "saturated", "rank_deficient", "separation_active", "q_end", "v_end",
    ):  # fmt: skip
        a, b = getattr(log, name), getattr(back, name)
        assert a.dtype == b.dtype and np.array_equal(a, b), name
    for name in log.forces:
        assert np.array_equal(log.forces[name], back.forces[name])
        assert np.array_equal(log.force_magnitude[name], back.force_magnitude[name])
    for name in (
        "joint_names", "joint_units", "q_names", "q_units", "labels", "units",
        "level_names", "level_slices", "separated", "dt", "record_every",
        "integrator", "robot_name", "limit_violations", "t_end",
    ):  # fmt: skip
        assert getattr(log, name) == getattr(back, name), name
    assert list(back.forces) == ["ball", "push"]
    bad = tmp_path / "other.npz"
    np.savez(bad, a=np.zeros(3))
    with pytest.raises(PapcError, match="expected a papc log"):
        Log.load(bad)


def test_log_csv(testbed_log, tmp_path):
    log = testbed_log
    path = tmp_path / "run.csv"
    log.to_csv(path)
    with open(path, newline="") as fh:
        header = next(csv.reader(fh))
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    assert data.shape == (len(log), len(header))
    assert all(h.endswith("]") and " [" in h for h in header)
    assert len(set(header)) == len(header)
    for h in (
        "t [s]",
        "q[th1] [rad]",
        "v[z2] [m/s]",
        "tau[z1] [N]",
        "tau[th2] [N m]",
        "x[L1 upper_tip relative to lower_tip x] [m]",
        "zbar_dot[L2 upper_tip position y] [m/s]",
        "zdd_ref[L2 upper_tip position z] [m/s^2]",
        "force[push] x [N]",
        "force_magnitude[ball] [N]",
        "saturated [-]",
    ):
        assert h in header, h
    width = 1 + 6 * 4 + 6 * 8 + 2 + 2 + 4 * 2
    assert len(header) == width
    col = header.index
    np.testing.assert_array_equal(data[:, col("t [s]")], log.t)
    np.testing.assert_array_equal(data[:, col("q[z1] [m]")], log.q[:, 2])
    np.testing.assert_array_equal(
        data[:, col("x[L2 upper_tip position y] [m]")], log.x[:, 4]
    )
    np.testing.assert_array_equal(
        data[:, col("force[push] y [N]")], log.forces["push"][:, 1]
    )
    np.testing.assert_array_equal(
        data[:, col("rank_deficient[" + log.level_names[0] + "] [-]")],
        log.rank_deficient[:, 0].astype(float),
    )


def test_zero_controller_log_has_empty_task_arrays(dual):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        log = Simulator(dual, None, dt=1e-3).run(Q_BALL, np.zeros(6), 0.0, 0.003)
    assert log.x.shape == (3, 0) and log.rank_deficient.shape == (3, 0)
    assert log.labels == () and log.level_names == ()
    np.testing.assert_array_equal(log.tau, np.zeros((3, 6)))
