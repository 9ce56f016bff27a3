"""The tick's guarantees on hostile input: finite torques or a named error,
no read past a short array, one thread per controller, time that moves on."""

from __future__ import annotations

import threading

import numpy as np
import pytest

import papc
from papc.exceptions import (
    ConcurrencyError,
    NonFiniteError,
    ParameterError,
    ShapeError,
    TimingWarning,
)

FINGERS = ("panda_finger_joint1", "panda_finger_joint2")
Q0 = np.array([0.1, -0.6, 0.1, -2.2, 0.1, 1.7, 0.7])


@pytest.fixture(scope="module")
def panda():
    return papc.load_robot("panda", locked_joints=FINGERS, geometry=False)


def _ctrl(robot, command=(0.3, 0.0, 0.5), period=2.0, **kw):
    hand = papc.FramePosition("panda_hand")
    wiggle = papc.Sinusoid([0.0, 0.01, 0.0], period=period)
    level = papc.Level(
        hand,
        gains=papc.Gains(100.0, 20.0),
        command=papc.Sum(papc.Constant(command), wiggle),
    )
    return papc.Controller(robot, [level], 1e-3, **kw)


@pytest.mark.parametrize("call", ["compute", "step"])
@pytest.mark.parametrize(
    ("case", "stage"),
    [
        ("command 1e308", "PD law"),
        ("sinusoid period 1e-300", "commands"),
        ("v 1e200", "the dynamics"),
    ],
)
def test_finite_inputs_never_give_silent_nan(panda, call, case, stage):
    """Finite inputs that overflow raise NonFiniteError naming the stage."""
    v = np.zeros(7)
    if case == "command 1e308":
        c = _ctrl(panda, command=(1e308, 1e308, 1e308))
    elif case == "sinusoid period 1e-300":
        c = _ctrl(panda, period=1e-300)
    else:
        c = _ctrl(panda)
        v = np.full(7, 1e200)
    with pytest.raises(NonFiniteError, match=stage):
        getattr(c, call)(Q0, v, 0.0)


def test_torque_limit_never_passes_nan(panda):
    c = _ctrl(panda, command=(1e308, 1e308, 1e308), torque_limit=True)
    with pytest.raises(NonFiniteError):
        c.compute(Q0, np.zeros(7), 0.0)
    assert not np.isnan(c.workspace["tau"]).any()


def test_short_state_is_refused_not_read_past(panda):
    c = _ctrl(panda)
    with pytest.raises(ShapeError, match=r"^q: expected shape \(7,\), got \(6,\)$"):
        c.compute(Q0[:6], np.zeros(7), 0.0)
    with pytest.raises(ShapeError):
        c.compute(Q0, np.zeros(3), 0.0)
    with pytest.raises(NonFiniteError, match=r"^v: expected finite values"):
        c.compute(Q0, np.full(7, np.nan), 0.0)  # refused before any state changes
    assert c.ticks == 0 and c.workspace["started"] == 0
    tau = c.compute(Q0, np.zeros(7), 0.0)  # and the controller still works
    assert np.isfinite(tau).all()


def test_two_threads_on_one_controller_raise(panda):
    """A call while another thread is inside the tick raises ConcurrencyError."""
    c = _ctrl(panda)
    c.compute(Q0, np.zeros(7), 0.0)
    inside, release = threading.Event(), threading.Event()
    real = c._tick.run

    def slow_run(*args):
        inside.set()
        release.wait(10)
        return real(*args)

    c._tick.run = slow_run
    worker = threading.Thread(target=c.compute, args=(Q0, np.zeros(7), 1e-3))
    worker.start()
    assert inside.wait(10)
    try:
        with pytest.raises(ConcurrencyError, match="one thread per controller"):
            c.compute(Q0, np.zeros(7), 2e-3)
    finally:
        release.set()
        worker.join(10)
    c._tick.run = real
    assert np.isfinite(c.compute(Q0, np.zeros(7), 3e-3)).all()


def test_time_must_move_forward_in_step(panda):
    c = _ctrl(panda)
    c.step(Q0, np.zeros(7), 0.0)
    c.step(Q0, np.zeros(7), 1e-3)
    for t in (1e-3, 0.5e-3):
        with pytest.raises(ParameterError, match="later than the previous"):
            c.step(Q0, np.zeros(7), t)
    c.reset()
    c.step(Q0, np.zeros(7), 0.0)  # a reset restarts the clock


def test_irregular_calls_warn_once(panda):
    c = _ctrl(panda)
    c.step(Q0, np.zeros(7), 0.0)
    with pytest.warns(TimingWarning, match="expected dt = 0.001 s") as record:
        c.step(Q0, np.zeros(7), 3e-3)
        c.step(Q0, np.zeros(7), 9e-3)
    assert len([w for w in record if w.category is TimingWarning]) == 1


def test_regular_calls_do_not_warn(panda, recwarn):
    c = _ctrl(panda)
    for i in range(20):
        c.step(Q0, np.zeros(7), i * 1e-3)
    assert not [w for w in recwarn if w.category is TimingWarning]


def test_huge_delay_line_refused_before_allocating(panda):
    """dt = 1e-12 with a 2 s PASF: refused with the figure, nothing allocated."""
    hand = papc.FramePosition("panda_hand")
    level = papc.Level(
        hand,
        periodic=papc.Gains(100, 20),
        aperiodic=papc.Gains(25, 10),
        period=2.0,
        rho=0.5,
    )
    with pytest.raises(papc.BudgetError, match=r"PASF delay line.*TiB.*raise dt"):
        papc.Controller(panda, [level], 1e-12)
    with pytest.raises(papc.BudgetError, match="PASF delay line"):
        papc.PASF(2.0, 0.5, 1e-12, 6)


def test_two_threads_on_one_simulator_raise(panda):
    c = _ctrl(panda)
    sim = papc.Simulator(panda, c)
    inside, release = threading.Event(), threading.Event()
    real = sim._run

    def slow_run(*args):
        inside.set()
        release.wait(10)
        return real(*args)

    sim._run = slow_run
    worker = threading.Thread(target=sim.run, args=(Q0, np.zeros(7), 0.0, 0.01))
    worker.start()
    assert inside.wait(10)
    try:
        with pytest.raises(ConcurrencyError, match="one thread per simulator"):
            sim.run(Q0, np.zeros(7), 0.0, 0.01)
    finally:
        release.set()
        worker.join(10)


def test_ctrl_c_while_the_command_loads_is_quiet():
    """SIGINT while ``papc`` imports its modules: exit 130, no traceback."""
    import shutil
    import signal
    import subprocess
    import time

    exe = shutil.which("papc")
    if exe is None:
        pytest.skip("the papc command is not installed")
    proc = subprocess.Popen(
        [exe, "frames", "panda"], stderr=subprocess.PIPE, stdout=subprocess.PIPE
    )
    time.sleep(0.4)  # inside `import papc` (it takes seconds)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert b"Traceback" not in err


@pytest.mark.parametrize(
    "kind",
    ["list", "int dtype", "float32", "strided", "read-only", "int time", "numpy time"],
)
def test_inputs_of_other_types_give_the_same_tick(panda, kind):
    """The hot path takes float64 vectors as they are; anything else numpy can
    read as one is converted once, gives the same torque, and compiles nothing."""
    from papc.tick import fused

    q = np.round(Q0 * 4) / 4  # exact in float32
    ref, got = _ctrl(panda), _ctrl(panda)
    for c in (ref, got):  # a first tick (compiled, then strict), then the odd one
        c.compute(q, np.zeros(7), -1e-3)
    tau = ref.compute(q, np.zeros(7), 0.0).copy()
    signatures = len(fused.tick.signatures)
    t: object = 0.0
    qq: object = q
    vv: object = np.zeros(7)
    if kind == "list":
        qq, vv = q.tolist(), [0.0] * 7
    elif kind == "int dtype":
        vv = np.zeros(7, dtype=np.int64)
    elif kind == "float32":
        qq = q.astype(np.float32)
    elif kind == "strided":
        qq = np.repeat(q, 2)[::2]
    elif kind == "read-only":  # e.g. a row of a recorded log, np.frombuffer
        qq = q.copy()
        qq.flags.writeable = False
    elif kind == "int time":
        t = 0
    else:
        t = np.float64(0.0)
    np.testing.assert_allclose(got.compute(qq, vv, t), tau, rtol=0, atol=1e-9)
    assert len(fused.tick.signatures) == signatures


def test_replaced_pinocchio_data_is_read_live(panda):
    """Assigning robot.data rebinds what the compiled tick reads (no stale
    memory): the next tick equals a fresh controller's."""
    robot = papc.load_robot("panda", locked_joints=FINGERS, geometry=False)
    c, ref = _ctrl(robot), _ctrl(panda)
    q, v = Q0, np.full(7, 0.1)
    c.compute(q, v, 0.0)
    ref.compute(q, v, 0.0)
    robot.data = robot.model.createData()
    np.testing.assert_array_equal(c.compute(q, v, 1e-3), ref.compute(q, v, 1e-3))


def test_rejected_state_leaves_the_robot_as_it_was(panda):
    """A non-finite state is refused before the robot's q, v change."""
    robot = papc.load_robot("panda", locked_joints=FINGERS, geometry=False)
    c = _ctrl(robot)
    c.compute(Q0, np.zeros(7), 0.0)
    q_before, v_before = robot.q.copy(), robot.v.copy()
    bad = Q0.copy()
    bad[3] = np.inf
    with pytest.raises(NonFiniteError, match=r"^q: expected finite values"):
        c.compute(bad, np.full(7, 0.5), 1e-3)
    np.testing.assert_array_equal(robot.q, q_before)
    np.testing.assert_array_equal(robot.v, v_before)
    assert c.ticks == 1
