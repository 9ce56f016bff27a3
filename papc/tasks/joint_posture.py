"""Joint posture: the joint coordinates themselves [rad] or [m]."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from .._checks import names as check_names
from ..exceptions import ModelError, ParameterError
from .base import Task

if TYPE_CHECKING:
    from ..robot import Robot

__all__ = ["JointPosture"]


class JointPosture(Task):
    """Selected joint coordinates (control coordinates: actuators if mapped).

    Its Jacobian is a constant selection matrix and its drift is zero. Only
    1-DOF joints (revolute, prismatic) can be selected.

    Args:
        joints: Joint (or actuator) names; None selects every coordinate.
        robot: Bind at once to this robot.
        name: Label.

    Raises:
        ParameterError: If ``joints`` is empty or repeats a name.
        JointNotFound: If bound and a joint does not exist.
        ModelError: If bound with ``joints=None`` to a robot with multi-DOF joints.
    """

    def __init__(
        self,
        joints: Sequence[str] | None = None,
        *,
        robot: Robot | None = None,
        name: str | None = None,
    ) -> None:
        super().__init__(name or "posture")
        if joints is not None:
            joints = check_names(joints, "joints")
            if not joints:
                raise ParameterError("joints: expected at least one joint, got none")
            if len(set(joints)) != len(joints):
                raise ParameterError(
                    f"joints: expected distinct names, got {list(joints)}"
                )
        self.joints = joints
        if joints is not None:
            self.dim = len(joints)
            self.labels = tuple(joints)
        if robot is not None:
            self.bind(robot)

    def _bind(self, robot: Robot) -> None:
        if self.joints is None:
            if robot.nq != robot.nv:
                raise ModelError(
                    f"JointPosture: {robot.name} has joints with nq != nv; "
                    "name the 1-DOF joints to control"
                )
            self.joints = robot.joint_names
            self.dim = robot.nv
            self.labels = tuple(self.joints)
        self.indices = np.array([robot.joint_index(j) for j in self.joints])
        self._q_indices = self.indices  # nq = nv for the selected 1-DOF joints
        if robot.nq != robot.nv:
            qidx = []
            for j in self.joints:
                qidx.append(robot.model.joints[robot.model.getJointId(j)].idx_q)
            self._q_indices = np.array(qidx)
        self.units = tuple(self._unit(robot, j) for j in self.joints)
        self._S = np.zeros((self.dim, robot.nv))
        self._S[np.arange(self.dim), self.indices] = 1.0

    @staticmethod
    def _unit(robot: Robot, joint: str) -> str:
        if robot.actuator_map is not None:
            # an actuator is linear if it drives only prismatic joints
            col = robot.actuator_map.S[:, robot.joint_index(joint)]
            rows = np.flatnonzero(col)
            kinds = {
                robot.model.joints[j].shortname()
                for j in range(1, robot.model.njoints)
                if robot.model.joints[j].idx_v in rows
            }
        else:
            kinds = {robot.model.joints[robot.model.getJointId(joint)].shortname()}
        linear = all(
            "Prismatic" in k or k in ("JointModelPX", "JointModelPY", "JointModelPZ")
            for k in kinds
        )
        return "m" if kinds and linear else "rad"

    def fill(self, x: np.ndarray, J: np.ndarray, J_dot: np.ndarray) -> None:
        """Write value, Jacobian and its time derivative (see :class:`Task`)."""
        x[:] = self._robot.q[self._q_indices]
        J[:] = self._S
        J_dot[:] = 0.0
