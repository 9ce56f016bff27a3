"""The compiled tick (papc.tick) against the NumPy reference, feature by feature.

Each test runs the same stack on the product and on the NumPy reference
(``tests/reference_controller.py``) over many ticks, compares everything the tick
produces, and checks that the compiled path really took the feature.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from reference_controller import ReferenceController

import papc
from papc.commands import Constant, FromCallable, Sinusoid
from papc.controller import Controller, Gains, Level, Posture

_R_REF = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])


def _trajectory(robot, q0, count, dt, seed=0):
    """A smooth joint motion about q0 (q, v per tick)."""
    rng = np.random.default_rng(seed)
    amp = 0.2 * rng.random(robot.nv)
    w = 2 * np.pi * (0.5 + rng.random(robot.nv))
    for i in range(count):
        t = i * dt
        yield q0 + amp * np.sin(w * t), amp * w * np.cos(w * t), t


def _compare(a, b, robot, q0, ticks=400, dt=1e-3, every=None):
    """Run both controllers; compare torques and the tick's quantities."""
    worst = 0.0
    for i, (q, v, t) in enumerate(_trajectory(robot, q0, ticks, dt)):
        if every is not None:
            every(i, a, b)
        ra, rb = a.step(q, v, t), b.step(q, v, t)
        scale = max(1.0, np.abs(ra.tau).max())
        worst = max(worst, np.abs(ra.tau - rb.tau).max() / scale)
        for name in ("x", "zbar", "zbar_dot", "periodic", "aperiodic", "zdd_ref"):
            np.testing.assert_allclose(
                getattr(rb, name), getattr(ra, name), rtol=0, atol=1e-8, err_msg=name
            )
        assert ra.saturated == rb.saturated
        assert ra.separation_active == rb.separation_active
        np.testing.assert_allclose(rb.tau_unsaturated, ra.tau_unsaturated, atol=1e-7)
    assert worst <= 1e-9
    return worst


@pytest.fixture(scope="module")
def panda():
    return papc.load_robot(
        "panda", locked_joints=("panda_finger_joint1", "panda_finger_joint2")
    )


Q0 = np.array([0.1, -0.6, 0.1, -2.2, 0.1, 1.7, 0.7])


def _levels(cmd_kind="sum"):
    if cmd_kind == "sum":  # two sinusoids and a constant: compiled
        cmd = (
            Sinusoid([0.02, 0.01, 0.0], period=0.7)
            + Sinusoid([0.0, 0.01, 0.02], period=0.3, phase=1.0)
            + Constant([0.4, 0.1, 0.5])
        )
    else:  # a callable: evaluated in Python
        cmd = FromCallable(lambda t: [0.4 + 0.02 * np.sin(3 * t), 0.1, 0.5], dim=3)
    return [
        Level(papc.FramePosition("panda_hand"), gains=Gains(400.0, 40.0), command=cmd),
        Level(
            papc.FrameOrientation("panda_hand", reference=_R_REF),
            periodic=Gains(100.0, 20.0),
            aperiodic=Gains(25.0, 10.0),
            period=0.05,
            rho=2.0,
            periodic_command=Sinusoid([0.2, 0.0, 0.1], period=0.05),
            aperiodic_command=Sinusoid([0.0, 0.05, 0.0], period=0.41, offset=0.01),
        ),
    ]


def test_fused_path_is_taken(panda):
    c = Controller(panda, _levels(), 1e-3)
    assert not c._tick.python_tasks
    assert c._tick.python_commands == []  # every command compiled
    # sum: 2 terms x 3 rows; 2 sinusoids
    assert c._ws["sinusoids"].shape[0] == 2 * 3 + 3 + 3
    c2 = Controller(panda, _levels("callable"), 1e-3)
    assert len(c2._tick.python_commands) == 1


@pytest.mark.parametrize("cmd_kind", ["sum", "callable"])
def test_commands_and_separation(panda, cmd_kind):
    kw = dict(null_space=Posture(kp=10.0, kv=3.0), separation_start=0.15)
    a = ReferenceController(panda, _levels(cmd_kind), 1e-3, **kw)
    b = Controller(panda, _levels(cmd_kind), 1e-3, **kw)
    _compare(a, b, panda, Q0)
    assert b.separation_active
    assert np.abs(b.aperiodic).max() > 1e-4  # the filter split something


def test_runtime_changes_reach_the_kernel(panda):
    """rho, zbar_leak and reset() set in Python act on the compiled tick."""
    kw = dict(null_space=Posture(kp=10.0, kv=3.0))

    def levels():
        posture = papc.JointPosture(["panda_joint1"])
        return [*_levels(), Level(posture, gains=Gains(4, 2), command=[0.1])]

    a = ReferenceController(panda, levels(), 1e-3, **kw)
    b = Controller(panda, levels(), 1e-3, **kw)

    def change(i, a, b):
        if i == 100:
            for c in (a, b):
                c.pasf(1).rho = 0.3
                c.zbar_leak = 5.0
        if i == 250:
            for c in (a, b):
                c.reset()

    _compare(a, b, panda, Q0, every=change)
    assert b.pasf(1).ticks == 150  # reset at tick 250 of 400


def test_saturation(panda):
    kw = dict(torque_limit=np.full(7, 3.0))
    a = ReferenceController(panda, _levels(), 1e-3, **kw)
    b = Controller(panda, _levels(), 1e-3, **kw)
    with pytest.warns(papc.SaturationWarning):
        _compare(a, b, panda, Q0, ticks=100)
    assert a.saturation_count == b.saturation_count > 0
    assert np.abs(b._ws["tau"]).max() <= 3.0


class _UserPosition(papc.FramePosition):
    """A task type the kernel does not know (a subclass): filled in Python."""


def test_python_task_between_stages(panda):
    """A user task type is filled in Python between the compiled stages."""

    def levels():
        return [
            Level(_UserPosition("panda_hand"), gains=Gains(100.0, 20.0)),
            Level(papc.FrameOrientation("panda_hand"), gains=Gains(50.0, 10.0)),
        ]

    a = ReferenceController(panda, levels(), 1e-3)
    b = Controller(panda, levels(), 1e-3)
    assert len(b._tick.python_tasks) == 1
    _compare(a, b, panda, Q0, ticks=100)


def _coupled(robot):
    """The robot behind a dense, non-symmetric actuator map (joint couplings)."""
    nv = robot.nv
    S = np.eye(nv) + 0.3 * np.tri(nv, nv, -1) - 0.2 * np.tri(nv, nv, -2).T
    names = tuple(robot.model.names[1:])
    return papc.Robot(robot.model, actuator_map=papc.ActuatorMap(names, S))


@pytest.mark.parametrize("mapped", [False, True])
def test_center_of_mass_rows_compiled(panda, mapped):
    """CoM rows from Pinocchio's centroidal map in the kernel, with and without
    an actuator map."""
    robot = _coupled(panda) if mapped else panda

    def levels():
        return [
            Level(papc.CenterOfMass(axes="xz"), gains=Gains(50.0, 10.0)),
            Level(papc.FramePosition("panda_hand", axes="y"), gains=Gains(9.0, 3.0)),
        ]

    a = ReferenceController(robot, levels(), 1e-3)
    b = Controller(robot, levels(), 1e-3)
    assert not b._tick.python_tasks and b._ws["uses_com"] == 1
    assert b._ws["mapped"] == int(mapped)
    _compare(a, b, robot, Q0, ticks=100)
    assert np.count_nonzero(np.abs(b._ws["J"][:2]) > 1e-6) >= 8  # rows that matter


def test_rank_loss_fallback_and_back(panda):
    """Through a singular stack the fused tick hands the projection to the SVD
    path and takes it back afterwards, with the same numbers as NumPy."""

    def levels():
        return [
            Level(papc.FramePosition("panda_hand", axes="x"), gains=Gains(100.0, 20.0)),
            Level(papc.FramePosition("panda_hand", axes="x"), gains=Gains(50.0, 10.0)),
        ]

    a = ReferenceController(panda, levels(), 1e-3)
    b = Controller(panda, levels(), 1e-3)
    with pytest.warns(papc.RankLossWarning):
        _compare(a, b, panda, Q0, ticks=20)
    assert b.rank_deficient.tolist() == [False, True]
    assert b.diagnostics[1].solver == "svd"  # the SVD path ran


def test_actuator_map_testbed():
    """The testbed (actuator map, two frames, relative task) on the fused path."""
    from papc import experiment

    a = experiment.build("proposed", dt=1e-3, t0=-3.2, t1=1.0)
    a.simulator.controller = ReferenceController.like(a.controller)
    b = experiment.build("proposed", dt=1e-3, t0=-3.2, t1=1.0)
    assert b.controller._ws["mapped"] == 1
    la = a.simulator.run(a.q0, a.v0, a.t0, a.t1)
    lb = b.simulator.run(b.q0, b.v0, b.t0, b.t1)
    np.testing.assert_allclose(lb.q, la.q, rtol=0, atol=1e-9)
    np.testing.assert_allclose(lb.tau, la.tau, rtol=0, atol=1e-7)


def test_frame_placements_view(panda):
    """The (nframes, 12) view of Pinocchio's oMf follows every update."""
    block = panda.placements
    assert block is not None and block.shape == (panda.model.nframes, 12)
    pin.seed(3)
    for _ in range(5):
        q = pin.randomConfiguration(panda.model)
        panda.update(q, np.zeros(panda.nv))
        for f in range(panda.model.nframes):
            M = panda.data.oMf[f]
            np.testing.assert_array_equal(block[f, :9].reshape(3, 3).T, M.rotation)
            np.testing.assert_array_equal(block[f, 9:], M.translation)


def test_frames_read_one_by_one_without_the_view(panda, monkeypatch):
    """Where the placements view is unavailable, frames are read in Python."""
    monkeypatch.setattr(type(panda), "placements", property(lambda self: None))
    a = ReferenceController(panda, _levels(), 1e-3)
    b = Controller(panda, _levels(), 1e-3)
    b.compute(Q0, np.zeros(7), 0.0)
    b.reset()
    assert b._ws["block"] == 0
    _compare(a, b, panda, Q0, ticks=50)


def test_step_result_is_a_snapshot(panda):
    """step()'s result owns its arrays; its levels (built on first access) are
    slices of them and keep this tick's values after later ticks."""
    c = Controller(panda, _levels(), 1e-3)
    q, v = Q0.copy(), np.full(7, 0.1)
    r = c.step(q, v, 0.0)
    before = [lv.zbar.copy() for lv in r.levels]
    diag = [lv.diagnostics for lv in r.levels]
    for i in range(1, 20):
        c.step(q + 0.01 * i, v, 1e-3 * i)
    for i, (lv, sl) in enumerate(zip(r.levels, c.slices, strict=True)):
        np.testing.assert_array_equal(lv.zbar, before[i])
        np.testing.assert_array_equal(lv.x, r.x[sl])
        np.testing.assert_array_equal(lv.periodic_command, r.periodic_command[sl])
        assert lv.diagnostics == diag[i]
        assert (
            lv.diagnostics.solver == "cholesky" and lv.diagnostics.rank == lv.zbar.size
        )
    assert not np.array_equal(r.zbar, c.zbar)  # the controller moved on
    assert not r.rank_deficient


def test_a_result_does_not_keep_the_controller_alive(panda):
    """A result holds its own copy, not the workspace (PASF lines: megabytes)."""
    import gc
    import weakref

    c = Controller(panda, _levels(), 1e-3)
    ws = weakref.ref(c._ws)
    r = c.step(Q0.copy(), np.zeros(7), 0.0)
    tau = r.tau.copy()
    del c
    gc.collect()
    assert ws() is None
    np.testing.assert_array_equal(r.tau, tau)
    assert not r.tau.flags.writeable


def _stack():
    return [
        Level(papc.FramePosition("panda_hand"), gains=Gains(100.0, 20.0)),
        Level(papc.CenterOfMass(axes="x"), gains=Gains(30.0, 8.0)),
    ]


@pytest.mark.parametrize("how", ["deepcopy", "pickle", "new data"])
def test_robot_copies_and_new_data_rebind_the_views(how):
    """The compiled tick reads Pinocchio's arrays in place: a copied robot, or a
    robot given a new ``data``, must read its own, current arrays."""
    import copy
    import pickle

    base = papc.load_robot(
        "panda", locked_joints=("panda_finger_joint1", "panda_finger_joint2")
    )
    if how == "deepcopy":
        robot = copy.deepcopy(base)
    elif how == "pickle":
        robot = pickle.loads(pickle.dumps(base))
    else:
        robot = base
        robot.data = robot.model.createData()
    a = ReferenceController(base if how != "new data" else robot, _stack(), 1e-3)
    b = Controller(robot, _stack(), 1e-3)
    assert b._ws["block"] == 1 and b._ws["uses_com"] == 1
    _compare(a, b, robot, Q0, ticks=30)


def test_controller_refuses_copies(panda):
    import copy
    import pickle

    c = Controller(panda, _levels(), 1e-3)
    for fn in (copy.copy, copy.deepcopy, pickle.dumps):
        with pytest.raises(TypeError, match="cannot be copied or pickled"):
            fn(c)


def test_run_time_limits_start_and_mass_reach_the_kernel(panda):
    """torque_limit (assigned or edited in place), separation_start and the
    robot's mass changed after construction act on both backends alike."""
    robot = papc.load_robot(
        "panda", locked_joints=("panda_finger_joint1", "panda_finger_joint2")
    )
    a = ReferenceController(robot, _stack(), 1e-3, separation_start=1.0)
    b = Controller(robot, _stack(), 1e-3, separation_start=1.0)
    mass0 = robot.model.inertias[7].mass

    def change(i, a, b):
        if i == 10:
            for c in (a, b):
                c.torque_limit = np.full(7, 5.0)
        if i == 20:
            for c in (a, b):
                c.torque_limit[:] = 2.0
        if i == 30:
            for c in (a, b):
                c.torque_limit = None
                c.separation_start = 0.0
        if i == 40:
            robot.model.inertias[7].mass = mass0 + 2.0  # a payload

    try:
        with pytest.warns(papc.SaturationWarning):
            _compare(a, b, robot, Q0, ticks=60, every=change)
    finally:
        robot.model.inertias[7].mass = mass0
    assert a.saturation_count == b.saturation_count >= 20
    assert b.separation_active and b.torque_limit is None
    with pytest.raises(papc.ParameterError, match="separation_start"):
        b.separation_start = float("nan")


def test_posture_reference_with_nq_not_nv():
    """A continuous joint (nq = nv + 1): the compiled tick takes the posture
    error from Pinocchio's difference; a Posture q_ref of length nq is accepted."""
    model = pin.Model()
    parent = 0
    joints = [pin.JointModelRZ(), pin.JointModelRUBY(), pin.JointModelRY()]
    for k, jm in enumerate(joints):
        placement = pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.3 if k else 0.0]))
        jid = model.addJoint(parent, jm, placement, f"j{k}")
        body = pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.15]))
        model.appendBodyToJoint(jid, pin.Inertia.FromBox(1.0, 0.05, 0.05, 0.3), body)
        parent = jid
    tip = pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.3]))
    model.addFrame(pin.Frame("tip", parent, 0, tip, pin.FrameType.OP_FRAME))
    robot = papc.Robot(model, name="continuous")
    assert (robot.nq, robot.nv) == (4, 3)
    q_ref = pin.neutral(model)
    taus = []
    for kind in (ReferenceController, Controller):
        level = Level(
            papc.FramePosition("tip", axes="x"), gains=Gains(100, 20), command=[0.05]
        )
        c = kind(robot, [level], 1e-3, null_space=Posture(10, 3, q_ref))
        q = pin.integrate(model, q_ref, np.array([0.3, -0.7, 0.2]))
        taus.append([c.step(q, np.ones(3), 1e-3 * i).tau for i in range(3)])
    np.testing.assert_allclose(taus[1], taus[0], atol=1e-12)
    assert np.abs(np.array(taus[1])).max() > 1e-3


def test_orientation_references_are_fixed_once_bound(panda):
    """Both backends use the same reference: it cannot change behind the plan."""
    R = np.eye(3)
    task = papc.FrameOrientation("panda_hand", reference=R)
    pose = papc.RelativePose("panda_hand", "panda_link3")
    for t in (task, pose):
        Controller(panda, [Level(t, gains=Gains(10.0, 2.0))], 1e-3)
    assert R.flags.writeable  # the caller's array is left alone
    for t in (task, pose):
        with pytest.raises(AttributeError):
            t.reference = np.eye(3)
        with pytest.raises(ValueError):
            t.reference[0, 0] = 2.0


def test_memory_table_views_the_arrays_it_was_given():
    """papc.tick.memory: the compiled views are the arrays written into the table
    (C and Fortran order), and a wrong layout is refused."""
    from papc.tick import memory

    table = memory.memory_table()
    rng = np.random.default_rng(3)
    given = {
        "robot_buf": rng.normal(size=11),
        "oMf": rng.normal(size=(4, 12)),
        **{n: np.asfortranarray(rng.normal(size=(6, 5))) for n in ("J", "dJ", "Ag")},
        "dAg": np.asfortranarray(rng.normal(size=(6, 5))),
        "M": np.asfortranarray(rng.normal(size=(5, 5))),
        "nle": rng.normal(size=5),
        "com": rng.normal(size=3),
        "tau": rng.normal(size=5),
        "inertias": rng.normal(size=(3, 10)),
    }
    for name, arr in given.items():
        memory.write_row(table, name, arr)
    views = memory.arrays(table)
    for name, view in zip(memory.ROWS, views, strict=True):
        np.testing.assert_array_equal(view, given[name], err_msg=name)
    memory.write_row(table, "oMf", None)
    assert memory.arrays(table)[1].shape == (0, 12)
    with pytest.raises(ValueError, match="expected a float64 array in Fortran order"):
        memory.write_row(table, "J", np.zeros((6, 5)))
    with pytest.raises(ValueError, match="expected a float64 array in C order"):
        memory.write_row(table, "robot_buf", np.zeros(4, dtype=np.float32))


def test_mapped_tick_calls_the_compiled_entry_after_the_first():
    """The testbed's tick and finish_torque skip numba's dispatch after their first
    call (their arguments are papc's own arrays), with the torques of a controller
    that ticks through the dispatcher."""
    from papc import experiment
    from papc.tick import assemble, fused

    b = experiment.build("proposed", dt=1e-3, t0=-3.2, t1=-2.0)
    tick = b.controller._tick
    lb = b.simulator.run(b.q0, b.v0, b.t0, b.t1)
    assert tick._call is not fused.tick and tick._call is not tick._first_call
    assert tick._finish is not fused.finish_torque
    assert tick._call is assemble._compiled_entry(fused.tick)
    # the same run with every call through the dispatchers
    a = experiment.build("proposed", dt=1e-3, t0=-3.2, t1=-2.0)
    a.controller.compute(a.q0, a.v0, a.t0)
    a.controller._tick._call = fused.tick
    a.controller._tick._finish = fused.finish_torque
    a.controller.reset()
    la = a.simulator.run(a.q0, a.v0, a.t0, a.t1)
    assert a.controller._tick._call is fused.tick
    np.testing.assert_array_equal(lb.tau, la.tau)


def test_compiled_entry_needs_exactly_one_signature():
    """papc.tick.assemble._compiled_entry: the one overload's entry, else the
    dispatcher itself."""
    import numba

    from papc.tick.assemble import _compiled_entry

    @numba.njit(cache=False)
    def add(a, b):
        return a + b

    assert _compiled_entry(add) is add  # nothing compiled yet
    add(1.0, 2.0)
    entry = _compiled_entry(add)
    assert entry is not add and entry(1.5, 2.0) == 3.5
    add(1, 2)
    assert _compiled_entry(add) is add  # two signatures: dispatch stays
