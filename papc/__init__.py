"""papc: torque control with prioritized and separated periodic/aperiodic tasks.

The method of Muramatsu & Hino, "Control of Prioritized and Separated
Periodic/Aperiodic Task", IEEE Access 11 (2023), for any robot described by a URDF.

Main entry points: :func:`load_robot`, the task types (:class:`FramePosition`,
...), :class:`Level` and :class:`Controller`, :class:`Simulator`,
:func:`load_scenario`, :func:`check_gains`. The submodules :mod:`papc.plots`,
:mod:`papc.viz` (meshcat) and :mod:`papc.experiment` (the paper's experiment) are
imported on demand.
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
from .commands import Command, CommandSample, Constant, FromCallable, Sinusoid, Sum, as_command
from .controller import (
    ControlResult,
    Controller,
    Gains,
    JointDamping,
    Level,
    LevelResult,
    Posture,
)
from .pasf import PASF, coefficients, discrete_frequency_response, frequency_response
from .priority import LevelDiagnostics, Projection, project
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

from .scenario import Scenario, load_scenario
from .sim import (
    BallContact,
    CallableDisturbance,
    Disturbance,
    Log,
    Push,
    SimulationDiverged,
    Simulator,
)
from .stability import StabilityReport, check_coordinate, check_gains

__version__ = "0.1.0"

__all__ = [
    "PASF",
    "ActuatorMap",
    "BallContact",
    "CallableDisturbance",
    "Command",
    "CommandSample",
    "Constant",
    "ControlResult",
    "Controller",
    "Disturbance",
    "FromCallable",
    "Gains",
    "JointDamping",
    "Level",
    "LevelDiagnostics",
    "LevelResult",
    "Log",
    "Posture",
    "Projection",
    "Push",
    "Scenario",
    "SimulationDiverged",
    "Simulator",
    "Sinusoid",
    "StabilityReport",
    "Sum",
    "as_command",
    "check_coordinate",
    "check_gains",
    "coefficients",
    "discrete_frequency_response",
    "frequency_response",
    "load_scenario",
    "project",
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
