"""papc: torque control with prioritized and separated periodic/aperiodic tasks.

The method of Muramatsu & Hino, "Control of Prioritized and Separated
Periodic/Aperiodic Task", IEEE Access 11 (2023), for any robot described by a URDF.
"""

from .exceptions import (
    FrameNotFound,
    InputError,
    JointNotFound,
    LimitWarning,
    ModelError,
    NonFiniteError,
    NotFoundError,
    PapcError,
    PapcWarning,
    ParameterError,
    RankLossWarning,
    RobotNotFound,
    SaturationWarning,
    ScenarioError,
    ShapeError,
    TaskStackError,
)
from .robot import ActuatorMap, Robot, bundled_robots, example_robot_names, load_robot
from .tasks import (
    CenterOfMass,
    FrameOrientation,
    FramePose,
    FramePosition,
    JointPosture,
    RelativePose,
    RelativePosition,
    Task,
    TaskValue,
)

__version__ = "0.1.0"

__all__ = [
    "ActuatorMap",
    "CenterOfMass",
    "FrameNotFound",
    "FrameOrientation",
    "FramePose",
    "FramePosition",
    "InputError",
    "JointNotFound",
    "JointPosture",
    "LimitWarning",
    "ModelError",
    "NonFiniteError",
    "NotFoundError",
    "PapcError",
    "PapcWarning",
    "ParameterError",
    "RankLossWarning",
    "RelativePose",
    "RelativePosition",
    "Robot",
    "RobotNotFound",
    "SaturationWarning",
    "ScenarioError",
    "ShapeError",
    "Task",
    "TaskStackError",
    "TaskValue",
    "bundled_robots",
    "example_robot_names",
    "load_robot",
]
