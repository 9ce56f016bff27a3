"""Orientation of a frame as a rotation vector relative to a fixed reference [rad]."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from .._checks import as_matrix
from ..exceptions import ParameterError
from ._so3 import orientation_terms
from .base import Task, parse_axes

if TYPE_CHECKING:
    from ..robot import Robot

__all__ = ["FrameOrientation", "check_rotation"]


def check_rotation(R: object, name: str) -> np.ndarray:
    """Return ``R`` as a 3x3 rotation matrix.

    Raises:
        ShapeError: If it is not 3x3.
        NonFiniteError: If it holds NaN or infinity.
        ParameterError: If it is not orthonormal with determinant +1.
    """
    R = as_matrix(R, (3, 3), name)
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-9) or np.linalg.det(R) < 0:
        raise ParameterError(f"{name}: expected a rotation matrix (R^T R = I, det = 1)")
    return R


class FrameOrientation(Task):
    """Orientation of a frame as the rotation vector ``log3(R_ref^T R)`` [rad].

    A true 3-D coordinate (the PASF and eq. (31) act on coordinates): the
    rotation vector of the frame's orientation ``R`` relative to a fixed reference
    ``R_ref``. Its Jacobian is exact, ``J = Jlog3 R^T J_w`` (``J_w`` the world
    angular Jacobian), so ``dx/dt = J v``. The coordinate is smooth while the
    rotation from the reference stays below pi; choose the reference near the
    working orientation.

    Args:
        frame: URDF frame name.
        axes: Which rotation-vector components to control (default ``"xyz"``).
        reference: The reference orientation (3x3 rotation, world frame). Default:
            the frame's orientation when the task is bound (the robot's last
            update).
        robot: Bind at once to this robot.
        name: Label.

    Raises:
        ParameterError: If ``axes`` is invalid or ``reference`` is not a rotation.
        FrameNotFound: If bound and the frame does not exist.
    """

    def __init__(
        self,
        frame: str,
        *,
        axes: str = "xyz",
        reference: np.ndarray | None = None,
        robot: Robot | None = None,
        name: str | None = None,
    ) -> None:
        super().__init__(name or f"{frame} orientation")
        self.frame = frame
        self.axes = parse_axes(axes)
        self.dim = len(self.axes)
        self.labels = tuple("r" + "xyz"[i] for i in self.axes)
        self.units = ("rad",) * self.dim
        self._reference = (
            None
            if reference is None
            else _read_only(check_rotation(reference, "reference"))
        )
        if robot is not None:
            self.bind(robot)

    @property
    def reference(self) -> np.ndarray | None:
        """The reference orientation ``R_ref`` (3x3, world frame), read-only.

        Fixed once bound (a controller compiles it into its tick); None until
        then when not given. To change it, build a new task and controller.
        """
        return self._reference

    def _bind(self, robot: Robot) -> None:
        self.frame_id = robot.frame_id(self.frame)
        if self._reference is None:
            self._reference = _read_only(robot.data.oMf[self.frame_id].rotation.copy())
        self._rows = np.array(self.axes)

    def fill(self, x: np.ndarray, J: np.ndarray, J_dot: np.ndarray) -> None:
        """Write value, Jacobian and its time derivative (see :class:`Task`)."""
        robot = self._robot
        R = robot.data.oMf[self.frame_id].rotation
        Jw = robot.frame_jacobian(self.frame_id)[3:]
        dJw = robot.frame_jacobian_dot(self.frame_id)[3:]
        r = pin.log3(self._reference.T @ R)
        # J = Jlog3 R^T Jw; dJ = dJlog3 R^T Jw + Jlog3 (d(R^T) Jw + R^T dJw),
        # d(R^T)/dt X = -R^T (w x X), w = Jw v the world angular velocity
        Jr, Jd = orientation_terms(R, Jw, dJw, robot.v, r, Jw @ robot.v)
        rows = self._rows
        x[:] = r[rows]
        J[:] = Jr[rows]
        J_dot[:] = Jd[rows]


def _read_only(R: np.ndarray) -> np.ndarray:
    """A read-only copy of ``R`` (in-place edits would bypass the compiled tick)."""
    R = np.array(R, dtype=float)
    R.setflags(write=False)
    return R
