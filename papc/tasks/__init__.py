"""Task types: each maps the robot's state to task coordinates.

Every task gives its value ``x``, Jacobian ``J`` (``dx/dt = J v``), the time
derivative ``dJ/dt`` and the drift ``dJ/dt v`` from the robot's per-tick cache.
"""

from .base import Task, TaskValue
from .center_of_mass import CenterOfMass
from .frame_orientation import FrameOrientation
from .frame_pose import FramePose
from .frame_position import FramePosition
from .joint_posture import JointPosture
from .relative_pose import RelativePose
from .relative_position import RelativePosition

__all__ = [
    "CenterOfMass",
    "FrameOrientation",
    "FramePose",
    "FramePosition",
    "JointPosture",
    "RelativePose",
    "RelativePosition",
    "Task",
    "TaskValue",
]

#: Every concrete task type (tests check each one).
TASK_TYPES = (
    CenterOfMass,
    FrameOrientation,
    FramePose,
    FramePosition,
    JointPosture,
    RelativePose,
    RelativePosition,
)
