"""Pose of one frame relative to another: position [m] and rotation vector [rad]."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ..exceptions import ParameterError
from ._so3 import orientation_terms
from .base import Task, parse_axes
from .frame_orientation import check_rotation
from .relative_position import relative_position_terms

if TYPE_CHECKING:
    from ..robot import Robot

__all__ = ["RelativePose"]


class RelativePose(Task):
    """Pose of ``frame`` in ``reference_frame`` (6-D), e.g. two hands holding a box.

    Rows: the relative position ``R_b^T (p_a - p_b)`` in the reference frame [m],
    then the rotation vector ``log3(R0^T R_b^T R_a)`` of the relative orientation
    from a fixed reference ``R0`` [rad].

    Args:
        frame: URDF frame name (``a``).
        reference_frame: URDF frame name (``b``).
        position_axes: Position components to control (default ``"xyz"``).
        orientation_axes: Rotation-vector components to control (default
            ``"xyz"``).
        reference: ``R0``, the reference relative orientation; default: the
            relative orientation when the task is bound.
        robot: Bind at once to this robot.
        name: Label.

    Raises:
        ParameterError: If an axes selection or the reference is invalid, or both
            frames are the same.
        FrameNotFound: If bound and a frame does not exist.
    """

    def __init__(
        self,
        frame: str,
        reference_frame: str,
        *,
        position_axes: str = "xyz",
        orientation_axes: str = "xyz",
        reference: np.ndarray | None = None,
        robot: Robot | None = None,
        name: str | None = None,
    ) -> None:
        super().__init__(name or f"{frame} pose relative to {reference_frame}")
        if frame == reference_frame:
            raise ParameterError(
                f"reference_frame: expected a frame other than {frame!r}, got the same"
            )
        self.frame = frame
        self.reference_frame = reference_frame
        self._pa = parse_axes(position_axes, "position_axes")
        self._oa = parse_axes(orientation_axes, "orientation_axes")
        self._reference = (
            None
            if reference is None
            else _read_only(check_rotation(reference, "reference"))
        )
        self.dim = len(self._pa) + len(self._oa)
        self.labels = tuple("xyz"[i] for i in self._pa) + tuple(
            "r" + "xyz"[i] for i in self._oa
        )
        self.units = ("m",) * len(self._pa) + ("rad",) * len(self._oa)
        if robot is not None:
            self.bind(robot)

    @property
    def reference(self) -> np.ndarray | None:
        """The reference relative orientation ``R0`` (3x3), read-only.

        Fixed once bound (a controller compiles it into its tick); None until
        then when not given. To change it, build a new task and controller.
        """
        return self._reference

    def _bind(self, robot: Robot) -> None:
        self.frame_id = robot.frame_id(self.frame)
        self.reference_frame_id = robot.frame_id(self.reference_frame)
        if self._reference is None:
            Ra = robot.data.oMf[self.frame_id].rotation
            Rb = robot.data.oMf[self.reference_frame_id].rotation
            self._reference = _read_only(Rb.T @ Ra)
        self._pr = np.array(self._pa)
        self._or = np.array(self._oa)

    def fill(self, x: np.ndarray, J: np.ndarray, J_dot: np.ndarray) -> None:
        """Write value, Jacobian and its time derivative (see :class:`Task)`."""
        robot, data, v = self._robot, self._robot.data, self._robot.v
        fa, fb = self.frame_id, self.reference_frame_id
        y, Jy, dJy = relative_position_terms(robot, fa, fb, "reference")
        k = len(self._pa)
        x[:k] = y[self._pr]
        J[:k] = Jy[self._pr]
        J_dot[:k] = dJy[self._pr]
        Ra = data.oMf[fa].rotation
        Rb = data.oMf[fb].rotation
        Ja = robot.frame_jacobian(fa)[3:]
        Jb = robot.frame_jacobian(fb)[3:]
        dJa = robot.frame_jacobian_dot(fa)[3:]
        dJb = robot.frame_jacobian_dot(fb)[3:]
        # relative body angular velocity R_a^T (w_a - w_b)
        Jw = Ja - Jb
        dJw = dJa - dJb
        r = pin.log3(self._reference.T @ Rb.T @ Ra)
        Jr, Jd = orientation_terms(Ra, Jw, dJw, v, r, Ja @ v)
        x[k:] = r[self._or]
        J[k:] = Jr[self._or]
        J_dot[k:] = Jd[self._or]


def _read_only(R: np.ndarray) -> np.ndarray:
    """A read-only copy of ``R`` (in-place edits would bypass the compiled tick)."""
    R = np.array(R, dtype=float)
    R.setflags(write=False)
    return R
