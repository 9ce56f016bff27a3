"""Pose of a frame: world position [m] and rotation vector [rad] (6-D)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .base import Task, parse_axes
from .frame_orientation import FrameOrientation
from .frame_position import FramePosition

if TYPE_CHECKING:
    from ..robot import Robot

__all__ = ["FramePose"]


class FramePose(Task):
    """Position and orientation of a frame: ``[p; log3(R_ref^T R)]`` (6-D).

    The rows are those of :class:`FramePosition` followed by those of
    :class:`FrameOrientation`.

    Args:
        frame: URDF frame name.
        position_axes: Position components to control (default ``"xyz"``).
        orientation_axes: Rotation-vector components to control (default
            ``"xyz"``).
        reference: Reference orientation (see :class:`FrameOrientation`).
        robot: Bind at once to this robot.
        name: Label.

    Raises:
        ParameterError: If an axes selection or the reference is invalid.
        FrameNotFound: If bound and the frame does not exist.
    """

    def __init__(
        self,
        frame: str,
        *,
        position_axes: str = "xyz",
        orientation_axes: str = "xyz",
        reference: np.ndarray | None = None,
        robot: Robot | None = None,
        name: str | None = None,
    ) -> None:
        super().__init__(name or f"{frame} pose")
        self.frame = frame
        parse_axes(position_axes, "position_axes")
        parse_axes(orientation_axes, "orientation_axes")
        self._pos = FramePosition(frame, axes=position_axes)
        self._rot = FrameOrientation(frame, axes=orientation_axes, reference=reference)
        self.dim = self._pos.dim + self._rot.dim
        self.labels = self._pos.labels + self._rot.labels
        self.units = self._pos.units + self._rot.units
        if robot is not None:
            self.bind(robot)

    @property
    def reference(self) -> np.ndarray | None:
        """The reference orientation of the rotation-vector rows."""
        return self._rot.reference

    def _bind(self, robot: Robot) -> None:
        self._pos.bind(robot)
        self._rot.bind(robot)
        self.frame_id = self._pos.frame_id

    def fill(self, x: np.ndarray, J: np.ndarray, J_dot: np.ndarray) -> None:
        """Write value, Jacobian and its time derivative (see :class:`Task`)."""
        k = self._pos.dim
        self._pos.fill(x[:k], J[:k], J_dot[:k])
        self._rot.fill(x[k:], J[k:], J_dot[k:])
