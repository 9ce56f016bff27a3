"""The tick's own centre-of-mass terms against Pinocchio's centroidal map.

:func:`papc.tasks.center_of_mass.linear_momentum_map` replaces
``computeCentroidalMapTimeVariation`` in the tick's Pinocchio pass: its rows
0-2 of ``A_g`` and ``dA_g/dt`` and the centre of mass must be Pinocchio's, on
fixed and floating bases, serial and branched trees.
"""

from __future__ import annotations

import warnings

import numpy as np
import pinocchio as pin
import pytest

import papc
from papc.tasks.center_of_mass import com_joint_table, linear_momentum_map

ROBOTS = {
    "panda": {},
    "ur5": {},
    "g1": {},
    "g1 floating": {"floating_base": True},
    "go2 floating": {"floating_base": True},
}


@pytest.fixture(scope="module", params=list(ROBOTS))
def robot(request) -> papc.Robot:
    name = request.param.split()[0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return papc.load_robot(name, geometry=False, **ROBOTS[request.param])


def _state(model: pin.Model, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    q = pin.integrate(model, pin.neutral(model), 0.5 * rng.standard_normal(model.nv))
    return q, rng.standard_normal(model.nv)


def _ours(robot: papc.Robot, q: np.ndarray, v: np.ndarray):
    model = robot.model
    data = model.createData()
    pin.computeJointJacobiansTimeVariation(model, data, q, v)
    pin.updateFramePlacements(model, data)
    joints = com_joint_table(model)
    assert joints is not None and robot.inertias is not None
    oMf = np.array(
        [np.concatenate([f.rotation.T.ravel(), f.translation]) for f in data.oMf]
    )
    Ag = np.full((6, model.nv), np.nan)
    dAg = np.full((6, model.nv), np.nan)
    com = np.full(3, np.nan)
    work = np.full((model.njoints, 13), np.nan)
    linear_momentum_map(
        oMf, data.J, data.dJ, v, joints, robot.inertias, work, Ag, dAg, com
    )
    return Ag, dAg, com, float(work[0, 0])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_matches_pinocchio_centroidal_map(robot, seed):
    model = robot.model
    q, v = _state(model, seed)
    Ag, dAg, com, mass = _ours(robot, q, v)
    ref = model.createData()
    pin.computeCentroidalMapTimeVariation(model, ref, q, v)
    pin.computeTotalMass(model, ref)
    scale = np.abs(ref.Ag[:3]).max()
    assert np.abs(Ag[:3] - ref.Ag[:3]).max() <= 1e-13 * scale
    assert np.abs(dAg[:3] - ref.dAg[:3]).max() <= 1e-13 * np.abs(ref.dAg[:3]).max()
    np.testing.assert_allclose(com, ref.com[0], rtol=0, atol=1e-13)
    assert mass == pytest.approx(ref.mass[0], rel=1e-14)
    assert np.isnan(Ag[3:]).all()  # the angular rows are not written


def test_a_velocity_column_is_the_com_velocity(robot):
    """``A_g[:3] v / m`` is the CoM velocity, ``dA_g[:3] v / m + A_g[:3] a / m``
    its acceleration (Pinocchio's ``centerOfMass`` with ``(q, v, a)``)."""
    model = robot.model
    q, v = _state(model, 7)
    a = np.random.default_rng(8).standard_normal(model.nv)
    Ag, dAg, _com, mass = _ours(robot, q, v)
    ref = model.createData()
    pin.centerOfMass(model, ref, q, v, a)
    np.testing.assert_allclose(Ag[:3] @ v / mass, ref.vcom[0], atol=1e-12)
    acc = (dAg[:3] @ v + Ag[:3] @ a) / mass
    np.testing.assert_allclose(acc, ref.acom[0], atol=1e-11)


def _contacts(robot: papc.Robot) -> list[papc.Contact] | None:
    """Both G1 soles (6-D) or the Go2's four feet (points); None: fixed base."""
    if robot.is_fixed_base:
        return None
    if "go2" in robot.name:
        feet = [f"{leg}_foot" for leg in ("FL", "FR", "RL", "RR")]
        return [papc.Contact(f, kind="point", friction=0.7) for f in feet]
    feet = ("left_ankle_roll_link", "right_ankle_roll_link")
    return [papc.Contact(f, kind="6d", friction=0.7, size=(0.17, 0.05)) for f in feet]


def test_tick_leaves_out_the_centroidal_pass_and_keeps_robot_com(robot):
    """A CoM controller's tick computes the terms itself; ``robot.com()`` and
    ``robot.com_jacobian()`` still read the tick's state afterwards."""
    ctrl = papc.Controller(
        robot,
        [papc.Level(papc.CenterOfMass(), gains=papc.Gains(10.0, 5.0))],
        1e-3,
        contacts=_contacts(robot),
    )
    assert ctrl._ws["com_compiled"] == 1
    q, v = _state(robot.model, 3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", papc.ContactWarning)
        ctrl.compute(q, v, 0.0)
    ref = robot.model.createData()
    pin.computeCentroidalMapTimeVariation(robot.model, ref, q, v)
    np.testing.assert_allclose(robot.com(), ref.com[0], atol=1e-13)
    np.testing.assert_allclose(
        robot.com_jacobian(), ref.Ag[:3] / robot.data.mass[0], atol=1e-12
    )
    np.testing.assert_allclose(ctrl.x[-3:], ref.com[0], atol=1e-13)


def _chain(joint_frames: bool) -> papc.Robot:
    """Three links made in code; with or without Pinocchio's joint frames."""
    model = pin.Model()
    parent = 0
    for k, jm in enumerate(
        [pin.JointModelRZ(), pin.JointModelRY(), pin.JointModelRY()]
    ):
        placement = pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.3 if k else 0.0]))
        jid = model.addJoint(parent, jm, placement, f"j{k}")
        if joint_frames:
            model.addJointFrame(jid)
        body = pin.SE3(np.eye(3), np.array([0.02 * k, 0.0, 0.15]))
        model.appendBodyToJoint(jid, pin.Inertia.FromBox(1.0, 0.05, 0.05, 0.3), body)
        parent = jid
    return papc.Robot(model, name=f"chain{int(joint_frames)}")


def test_a_model_without_joint_frames_keeps_pinocchios_map():
    """No joint frame to read a placement from: the tick asks Pinocchio, with the
    same torques as the tick that computes the terms itself."""
    taus = []
    for frames in (True, False):
        robot = _chain(frames)
        assert (com_joint_table(robot.model) is None) == (not frames)
        ctrl = papc.Controller(
            robot,
            [papc.Level(papc.CenterOfMass(axes="xy"), gains=papc.Gains(50.0, 10.0))],
            1e-3,
        )
        assert ctrl._ws["com_compiled"] == int(frames)
        q = np.array([0.3, -0.7, 0.9])
        taus.append([ctrl.step(q, np.ones(3), 1e-3 * i).tau.copy() for i in range(5)])
    np.testing.assert_allclose(taus[0], taus[1], rtol=0, atol=1e-12)
    assert np.abs(np.array(taus[0])).max() > 1e-2


def test_python_commands_keep_pinocchios_map():
    """A callable command may read robot.com() before the tick's stages: with
    one, the tick keeps Pinocchio's centroidal call."""
    robot = papc.load_robot("panda", geometry=False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ctrl = papc.Controller(
            robot,
            [
                papc.Level(
                    papc.CenterOfMass(axes="x"),
                    gains=papc.Gains(10.0, 5.0),
                    command=papc.FromCallable(lambda t: [0.1 + 0.01 * t], dim=1),
                )
            ],
            1e-3,
        )
    assert ctrl._tick.python_commands
    assert ctrl._ws["com_compiled"] == 0
