"""The bundled testbed matches the paper's kinematics (51) and inertia (52a)."""

from __future__ import annotations

import numpy as np

import papc


def psi(a: float, b: float) -> np.ndarray:
    return np.array(
        [
            [-0.3 * np.sin(a), -0.3 * np.cos(b), 0.0],
            [0.3 * np.cos(a), -0.3 * np.sin(b), 0.0],
            [0.0, 0.0, 1.0],
        ]
    )


def test_jacobians_and_mass_matrix_equal_the_paper(dual_xyz):
    rel = papc.RelativePosition("upper_tip", "lower_tip").bind(dual_xyz)
    up = papc.FramePosition("upper_tip").bind(dual_xyz)
    rng = np.random.default_rng(7)
    M_paper = np.diag([3.8e-3, 3.8e-3, 0.16, 3.8e-3, 3.8e-3, 0.16])
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, 6)
        q[[2, 5]] = rng.uniform(-0.2, 0.2, 2)
        dual_xyz.update(q, np.zeros(6))
        th1, th2, z1, th3, th4, z2 = q
        J1 = np.hstack([psi(th1, th2), -psi(th3, th4)])
        J2 = np.hstack([psi(th1, th2), np.zeros((3, 3))])
        assert np.abs(rel.jacobian() - J1).max() <= 1e-12
        assert np.abs(up.jacobian() - J2).max() <= 1e-12
        assert np.abs(dual_xyz.M - M_paper).max() <= 1e-12
        # positions: the paper's coordinates, the lower tip 0.1 m below its stage z
        x_up = [
            0.3 * (np.cos(th1) - np.sin(th2)),
            0.3 * (np.sin(th1) + np.cos(th2)),
            z1,
        ]
        assert np.allclose(up.value(), x_up, atol=1e-12)
        x_lo = [
            0.3 * (np.cos(th3) - np.sin(th4)),
            0.3 * (np.sin(th3) + np.cos(th4)),
            z2 - 0.1,
        ]
        assert np.allclose(rel.value(), np.array(x_up) - x_lo, atol=1e-12)


def test_actuator_coordinates(dual_xyz):
    assert dual_xyz.joint_names == ("th1", "th2", "z1", "th3", "th4", "z2")
    assert dual_xyz.nv == 6
    # no gravity torque on the rotary joints; the stages carry 0.16 kg each
    robot = papc.load_robot("dual_xyz", gravity=True)
    robot.update(np.zeros(6), np.zeros(6))
    assert np.allclose(robot.h, [0, 0, 0.16 * 9.81, 0, 0, 0.16 * 9.81], atol=1e-3)
