"""Robot loading and the per-tick pass: sources, errors, the one-pass cache."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import papc
from papc.exceptions import (
    JointNotFound,
    ModelError,
    NonFiniteError,
    RobotNotFound,
    ShapeError,
)

TWO_LINK = """<?xml version="1.0"?>
<robot name="two_link">
  <link name="base"/>
  <link name="l1">{inertial}<visual><geometry>{geom}</geometry></visual></link>
  <link name="l2">{inertial}</link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10" velocity="5"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.5 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="10" velocity="5"/></joint>
</robot>
"""
INERTIAL = (
    '<inertial><mass value="1"/><origin xyz="0.25 0 0"/>'
    '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>'
)


def write(tmp_path, text, name="robot.urdf"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_load_from_path_bundled_and_example_robot_data(tmp_path):
    path = write(
        tmp_path, TWO_LINK.format(inertial=INERTIAL, geom='<box size="0.1 0.1 0.1"/>')
    )
    robot = papc.load_robot(path)
    assert robot.nv == 2 and robot.joint_names == ("j1", "j2")
    assert "l2" in robot.frame_names
    assert "dual_xyz" in papc.bundled_robots()
    for name in ("panda", "ur5", "baxter", "g1"):
        assert name in papc.example_robot_names()
    ur5 = papc.load_robot("ur5")
    assert (
        ur5.visual_model is not None and ur5.visual_model.ngeoms > 0
    )  # package:// meshes


def test_locked_joints(panda):
    assert panda.nv == 7
    assert "panda_finger_joint1" not in panda.joint_names
    robot = papc.load_robot(
        "panda",
        locked_joints=("panda_finger_joint1", "panda_finger_joint2"),
        locked_positions={"panda_finger_joint1": 0.02},
        geometry=False,
    )
    assert robot.nv == 7


def test_update_is_one_pass_and_matches_pinocchio(panda):
    q = panda.random_configuration(seed=3)
    v = np.random.default_rng(3).normal(size=7)
    panda.update(q, v)
    data = panda.model.createData()
    M = pin.crba(panda.model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    assert np.allclose(panda.M, M, atol=1e-12)
    assert np.allclose(
        panda.h, pin.nonLinearEffects(panda.model, data, q, v), atol=1e-12
    )
    fid = panda.frame_id("panda_hand")
    pin.computeJointJacobians(panda.model, data, q)
    pin.framesForwardKinematics(panda.model, data, q)
    J = pin.getFrameJacobian(panda.model, data, fid, pin.LOCAL_WORLD_ALIGNED)
    assert np.allclose(panda.frame_jacobian(fid), J, atol=1e-12)
    # the cache: the same array object within one update, a fresh one after the next
    assert panda.frame_jacobian(fid) is panda.frame_jacobian(fid)
    before = panda.updates
    panda.update(q, v)
    assert panda.updates == before + 1


def test_missing_file(tmp_path):
    with pytest.raises(ModelError, match=r"nothere\.urdf: no such URDF file"):
        papc.load_robot(tmp_path / "nothere.urdf")


def test_malformed_xml(tmp_path):
    path = write(tmp_path, "<robot name='x'><link name='a'></robot>")
    with pytest.raises(
        ModelError, match=r"robot\.urdf: malformed XML: mismatched tag: line 1"
    ):
        papc.load_robot(path)


def test_missing_mesh(tmp_path):
    geom = '<mesh filename="package://nowhere/meshes/l1.stl"/>'
    path = write(tmp_path, TWO_LINK.format(inertial=INERTIAL, geom=geom))
    with pytest.raises(
        ModelError,
        match=r"link 'l1': visual mesh 'package://nowhere/meshes/l1\.stl' not found",
    ):
        papc.load_robot(path)
    # geometry=False skips meshes: the kinematic model still loads
    assert papc.load_robot(path, geometry=False).nv == 2


def test_unknown_link_in_joint(tmp_path):
    text = TWO_LINK.format(inertial=INERTIAL, geom='<box size="1 1 1"/>').replace(
        '<child link="l2"/>', '<child link="l3"/>'
    )
    with pytest.raises(ModelError, match=r"joint 'j2': child link 'l3' does not exist"):
        papc.load_robot(write(tmp_path, text))


def test_missing_inertia(tmp_path):
    path = write(
        tmp_path, TWO_LINK.format(inertial="", geom='<box size="0.1 0.1 0.1"/>')
    )
    with pytest.raises(
        ModelError, match=r"mass matrix is singular.*expected an <inertial>"
    ):
        papc.load_robot(path)


def test_unknown_joint_to_lock():
    with pytest.raises(
        JointNotFound,
        match=r"cannot lock joint 'panda_finger_joint3'.*"
        r"did you mean 'panda_finger_joint2', 'panda_finger_joint1'",
    ):
        papc.load_robot("panda", locked_joints=("panda_finger_joint3",), geometry=False)


def test_unknown_robot_name_lists_names():
    with pytest.raises(
        RobotNotFound,
        match=r"unknown robot 'pandaa'.*did you mean 'panda'.*known: .*dual_xyz",
    ):
        papc.load_robot("pandaa")


def test_unknown_frame_and_joint(panda):
    with pytest.raises(
        papc.FrameNotFound,
        match=r"no frame 'pand_hand' in panda; did you mean 'panda_hand'",
    ):
        panda.frame_id("pand_hand")
    with pytest.raises(
        JointNotFound, match=r"no joint 'panda_joint9' in panda; did you mean"
    ):
        panda.joint_index("panda_joint9")
    with pytest.raises(papc.FrameNotFound, match="did you mean 'panda_hand'"):
        papc.FramePosition("pand_hand", robot=panda)


@pytest.mark.parametrize(
    ("q", "v", "error", "match"),
    [
        (np.zeros(6), np.zeros(7), ShapeError, r"q: expected shape \(7,\), got \(6,\)"),
        (
            np.zeros(7),
            np.zeros((7, 1)),
            ShapeError,
            r"v: expected shape \(7,\), got \(7, 1\)",
        ),
        (np.full(7, np.nan), np.zeros(7), NonFiniteError, "q: expected finite values"),
        (np.zeros(7), np.full(7, np.inf), NonFiniteError, "v: expected finite values"),
        ("abc", np.zeros(7), ShapeError, "q: expected a vector of numbers"),
    ],
)
def test_bad_state(panda, q, v, error, match):
    with pytest.raises(error, match=match):
        panda.update(q, v)


def test_bad_task_arguments():
    with pytest.raises(
        papc.ParameterError,
        match=r"axes: expected a subset of 'xyz' without repeats, got 'xw'",
    ):
        papc.FramePosition("a", axes="xw")
    with pytest.raises(papc.ParameterError, match="expected a frame other than 'a'"):
        papc.RelativePosition("a", "a")
    with pytest.raises(
        papc.ParameterError, match="expressed: expected 'world' or 'reference'"
    ):
        papc.RelativePosition("a", "b", expressed="body")
    with pytest.raises(
        papc.ParameterError, match="reference: expected a rotation matrix"
    ):
        papc.FrameOrientation("a", reference=np.ones((3, 3)))
    with pytest.raises(papc.ParameterError, match="joints: expected distinct names"):
        papc.JointPosture(["a", "a"])


def test_floating_base_flag():
    robot = papc.load_robot("ur5", floating_base=True, geometry=False)
    assert not robot.is_fixed_base
    assert papc.load_robot("ur5", geometry=False).is_fixed_base
