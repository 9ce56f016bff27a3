"""Centre of mass of the whole robot in the world [m]."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .base import Task, parse_axes

if TYPE_CHECKING:
    from ..robot import Robot

__all__ = ["CenterOfMass"]


class CenterOfMass(Task):
    """World position of the robot's centre of mass [m].

    The Jacobian and its time derivative come from Pinocchio's centroidal map
    (``J_com = A_g[:3] / m``, ``dJ_com/dt = dA_g[:3]/dt / m``); binding asks the
    robot to compute them in its per-tick pass.

    Args:
        axes: Which components to control (default ``"xyz"``).
        robot: Bind at once to this robot.
        name: Label.

    Raises:
        ParameterError: If ``axes`` is invalid.
    """

    def __init__(
        self, *, axes: str = "xyz", robot: Robot | None = None, name: str | None = None
    ) -> None:
        super().__init__(name or "center of mass")
        self.axes = parse_axes(axes)
        self.dim = len(self.axes)
        self.labels = tuple("xyz"[i] for i in self.axes)
        self.units = ("m",) * self.dim
        if robot is not None:
            self.bind(robot)

    def _bind(self, robot: Robot) -> None:
        robot.require_com()
        self._rows = np.array(self.axes)

    def fill(self, x: np.ndarray, J: np.ndarray, J_dot: np.ndarray) -> None:
        """Write value, Jacobian and its time derivative (see :class:`Task`)."""
        robot = self._robot
        rows = self._rows
        x[:] = robot.com()[rows]
        J[:] = robot.com_jacobian()[rows]
        J_dot[:] = robot.com_jacobian_dot()[rows]
