"""Position of a frame's origin in the world [m]."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .base import Task, parse_axes

if TYPE_CHECKING:
    from ..robot import Robot

__all__ = ["FramePosition"]


class FramePosition(Task):
    """World position of a frame's origin, optionally some axes only.

    Args:
        frame: URDF frame name (link, joint or fixed frame).
        axes: Which world axes to control, e.g. ``"xy"`` (default ``"xyz"``).
        robot: Bind at once to this robot (else :meth:`bind` later).
        name: Label (default: ``"<frame> position"``).

    Raises:
        ParameterError: If ``axes`` is not a subset of ``"xyz"``.
        FrameNotFound: If bound and the frame does not exist.
    """

    def __init__(
        self,
        frame: str,
        *,
        axes: str = "xyz",
        robot: Robot | None = None,
        name: str | None = None,
    ) -> None:
        super().__init__(name or f"{frame} position")
        self.frame = frame
        self.axes = parse_axes(axes)
        self.dim = len(self.axes)
        self.labels = tuple("xyz"[i] for i in self.axes)
        self.units = ("m",) * self.dim
        if robot is not None:
            self.bind(robot)

    def _bind(self, robot: Robot) -> None:
        self.frame_id = robot.frame_id(self.frame)
        self._rows = np.array(self.axes)

    def fill(self, x: np.ndarray, J: np.ndarray, J_dot: np.ndarray) -> None:
        """Write value, Jacobian and its time derivative (see :class:`Task`)."""
        robot = self._robot
        rows = self._rows
        x[:] = robot.data.oMf[self.frame_id].translation[rows]
        J[:] = robot.frame_jacobian(self.frame_id)[rows]
        J_dot[:] = robot.frame_jacobian_dot(self.frame_id)[rows]
