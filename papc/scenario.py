"""Scenario files: a TOML description of a robot, its task stack and a simulation.

A scenario names a robot, its initial state, the priority levels (tasks, gains,
commands, PASF), the null-space term, disturbances (pushes, a grasped ball) and
what to write. :func:`load_scenario` turns a file into a ready :class:`Scenario`
(robot, controller, simulator); :meth:`Scenario.run` simulates it. The schema is
documented in ``docs/scenarios.md``.

Every problem in a file raises :class:`~papc.exceptions.ScenarioError` naming the
file and the key path, e.g.::

    panda.toml: levels[1].tasks[0].frame: no frame 'pand_hand' in panda; did you
    mean 'panda_hand'?

Example:
    >>> from papc.scenario import bundled_scenarios, load_scenario
    >>> "panda_wiggle" in bundled_scenarios()
    True
    >>> scn = load_scenario("panda_wiggle", duration=0.01)  # doctest: +SKIP
    >>> log = scn.run()  # doctest: +SKIP
"""

from __future__ import annotations

import copy
import difflib
import importlib.resources
import math
import numbers
import os
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ._checks import check_budget
from ._io import plain_name
from .exceptions import PapcError, ScenarioError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

if TYPE_CHECKING:
    from .commands import Command
    from .controller import Controller
    from .robot import Robot
    from .sim import Log, Simulator
    from .tasks.base import Task

__all__ = [
    "HOLD",
    "OutputOptions",
    "Scenario",
    "bundled_scenarios",
    "conventional_data",
    "load_scenario",
    "scenario_from_dict",
    "scenario_path",
    "task_table",
]

HOLD = "hold"
"""The command value (or offset) that means "the task's value at ``q0``"."""

# --------------------------------------------------------------------------- #
# the schema: allowed keys per table
# --------------------------------------------------------------------------- #
_TOP_KEYS = (
    "name",
    "description",
    "robot",
    "simulation",
    "controller",
    "levels",
    "contacts",
    "disturbances",
    "output",
)
_ROBOT_KEYS = (
    "name",
    "locked_joints",
    "locked_positions",
    "gravity",
    "q0",
    "v0",
    "package_dirs",
)
_SIM_KEYS = ("dt", "t0", "t1", "integrator", "record_every", "engine", "mujoco")
_ENGINES = ("papc", "mujoco")
#: ``[simulation.mujoco]``: keyword arguments of :func:`papc.mujoco_engine.build_mujoco`
_MUJOCO_KEYS = (
    "floor",
    "friction",
    "floor_height",
    "joint_limits",
    "joint_dynamics",
    "self_collision",
)
#: ``[[contacts]]``: a :class:`papc.Contact` each; their presence loads the robot
#: with a floating base (a free-flyer root joint)
_CONTACT_KEYS = ("frame", "kind", "friction", "size", "center")
_CONTROLLER_KEYS = (
    "separation_start",
    "damping",
    "torque_limit",
    "null_space",
    "zbar_leak",
    "limits",
    "check",
)
_NULL_SPACE_KEYS = {
    "posture": ("type", "kp", "kv", "q_ref"),
    "damping": ("type", "kv"),
}
_LEVEL_KEYS = (
    "name",
    "tasks",
    "gains",
    "command",
    "periodic",
    "aperiodic",
    "pasf",
    "periodic_command",
    "aperiodic_command",
    "feedforward",
    "pasf_start",
    "event_threshold",
)
_SEPARATED_KEYS = (
    "periodic",
    "aperiodic",
    "pasf",
    "periodic_command",
    "aperiodic_command",
    "event_threshold",
)
_IMPEDANCE_KEYS = ("stiffness", "damping", "inertia", "damping_ratio")
#: How a task table's keys are read. A table's keys are its type's constructor
#: keywords (papc.tasks.registry.parameters); each is read by the method named
#: here, and a keyword whose constructor default is None has its scenario
#: default shown as given here in docs/scenarios.md (registry.task_table).
_TASK_FIELDS: dict[str, tuple[str, str | None]] = {
    "frame": ("_task_frame", None),
    "reference_frame": ("_task_frame", None),
    "axes": ("_task_axes", None),
    "position_axes": ("_task_axes", None),
    "orientation_axes": ("_task_axes", None),
    "reference": ("_task_reference", '`reference = "q0"`'),
    "expressed": ("_task_expressed", None),
    "joints": ("_task_joints", "`joints` (default: all)"),
}


def task_table() -> str:
    """The Markdown table of the scenario task types (``docs/scenarios.md``).

    Rendered from :data:`papc.tasks.registry.BUILTIN`: keys from each type's
    constructor, descriptions from its docstring.
    """
    from .tasks import registry

    return registry.task_table(
        {key: doc for key, (_, doc) in _TASK_FIELDS.items() if doc is not None}
    )


_COMMAND_KEYS = {
    "constant": ("type", "value"),
    "sinusoid": ("type", "amplitude", "period", "frequency", "phase", "offset"),
    "sum": ("type", "terms"),
}
_DISTURBANCE_KEYS = {
    "push": ("type", "name", "frame", "force", "start", "stop", "ramp"),
    "ball": (
        "type",
        "name",
        "frame_a",
        "frame_b",
        "diameter",
        "stiffness",
        "damping",
        "axis",
    ),
}
_DISTURBANCE_REQUIRED = {
    "push": ("frame", "force", "start", "stop"),
    "ball": ("frame_a", "frame_b", "diameter", "stiffness", "damping"),
}
_OUTPUT_KEYS = ("dir", "csv", "npz", "html", "figures")
_INTEGRATORS = ("euler", "rk4")
_PASF_STARTS = ("passthrough", "hold", "zero")


# --------------------------------------------------------------------------- #
# results
# --------------------------------------------------------------------------- #
@dataclass(frozen=True)
class OutputOptions:
    """What ``papc run`` writes for a scenario (``[output]`` table).

    Attributes:
        dir: Output folder below the current working directory (a relative path
            without ``..``), or None for ``papc_out/<scenario name>``.
        csv: Write the log as CSV (``log.csv``).
        npz: Write the log as NumPy ``.npz`` (``log.npz``).
        html: Write a stand-alone meshcat animation (``animation.html``).
        figures: Write the task-tracking figure (``tracking.png``).
    """

    dir: Path | None = None
    csv: bool = False
    npz: bool = True
    html: bool = False
    figures: bool = True


@dataclass(frozen=True)
class Scenario:
    """A loaded scenario: everything needed to simulate it.

    Build one with :func:`load_scenario` or :func:`scenario_from_dict`. The
    controller and simulator are live objects; :meth:`run` resets the controller
    before each simulation so that a scenario can be run more than once.

    Attributes:
        name: Scenario name (the ``name`` key, else the file stem).
        description: Free text from the file ("" if none).
        source: The file it came from, or None for a dictionary.
        robot: The robot (its cache holds the state of the last update).
        controller: The controller (levels, gains, commands, PASFs).
        simulator: The simulator (integrator, disturbances).
        q0: Initial configuration (control coordinates).
        v0: Initial velocity.
        t0: Start time [s].
        t1: End time [s].
        dt: Control and integration step [s].
        output: Output options.
        hold: Per level, the task values at ``q0`` that ``"hold"`` stands for.
        data: The parsed TOML (plain dictionaries and lists).
    """

    name: str
    description: str
    source: Path | None
    robot: Robot
    controller: Controller
    simulator: Simulator
    q0: np.ndarray
    v0: np.ndarray
    t0: float
    t1: float
    dt: float
    output: OutputOptions
    hold: tuple[np.ndarray, ...] = ()
    data: Mapping[str, Any] = field(default_factory=dict, repr=False)

    @property
    def duration(self) -> float:
        """Simulated time ``t1 - t0`` [s]."""
        return self.t1 - self.t0

    @property
    def level_names(self) -> tuple[str, ...]:
        """Names of the priority levels, highest first."""
        return tuple(lv.name for lv in self.controller.levels)

    def run(self, progress: bool | None = None) -> Log:
        """Simulate from ``(q0, v0)`` at ``t0`` to ``t1`` (the controller is reset).

        Args:
            progress: Show a progress bar (None: only when stderr is a terminal).

        Returns:
            The simulation's :class:`papc.sim.Log`.

        Raises:
            SimulationDiverged: If the state becomes non-finite.
        """
        return self.simulator.run(
            self.q0, self.v0, self.t0, self.t1, progress=progress, reset=True
        )

    def describe(self) -> str:
        """A few lines: robot, degrees of freedom, levels and their dimensions."""
        ctrl = self.controller
        lines = [
            f"scenario {self.name!r}: {self.robot.name}, n = {self.robot.nv}, "
            f"t = {self.t0:g} .. {self.t1:g} s, dt = {self.dt:g} s"
            + (", MuJoCo" if self.simulator.engine == "mujoco" else ""),
        ]
        for i, (lv, d) in enumerate(zip(ctrl.levels, ctrl.dims, strict=True)):
            kind = "separated" if lv.separated else "conventional"
            extra = (
                f", PASF period {lv.period:g} s, rho {lv.rho:g} rad/s"
                if lv.separated
                else ""
            )
            lines.append(f"  level {i + 1}: {lv.name} ({d}-D, {kind}{extra})")
        free = self.robot.nv - ctrl.m
        if free:
            ns = type(ctrl.null_space).__name__
            lines.append(f"  null space: {free} DOF, {ns}")
        lim = getattr(ctrl, "limits", None)
        if lim is not None:
            kinds = [
                k
                for k in ("position", "velocity", "acceleration", "torque")
                if getattr(lim, k) not in (False, None)
            ]
            lines.append(f"  joint bounds in the stack: {', '.join(kinds) or 'none'}")
        return "\n".join(lines)


# --------------------------------------------------------------------------- #
# bundled scenarios
# --------------------------------------------------------------------------- #
def _bundled_dir() -> Path:
    """The bundled scenarios folder.

    ``papc.scenarios`` when installed, else the source tree's ``examples/scenarios/``
    (a checkout used without installing).
    """
    try:
        return Path(str(importlib.resources.files("papc.scenarios")))
    except ModuleNotFoundError:
        return Path(__file__).resolve().parents[1] / "examples" / "scenarios"


def bundled_scenarios() -> tuple[str, ...]:
    """Names of the example scenarios shipped with papc (``examples/scenarios``).

    Returns:
        Sorted names without the ``.toml`` suffix, e.g. ``("panda_wiggle", ...)``.
    """
    root = _bundled_dir()
    return tuple(sorted(p.stem for p in root.glob("*.toml")))


def scenario_path(name: str | os.PathLike) -> Path:
    """Resolve a scenario file path or a bundled scenario name to a file.

    An existing file wins; otherwise ``name`` (with or without ``.toml``) is
    looked up among :func:`bundled_scenarios`.

    Raises:
        ScenarioError: If it is neither an existing file nor a bundled name (the
            message lists the bundled names and close matches).
    """
    text = os.fspath(name)
    path = Path(text).expanduser()
    if path.is_file():
        return path
    stem = text[:-5] if text.endswith(".toml") else text
    bundled = _bundled_dir() / f"{stem}.toml"
    if os.sep not in text and "/" not in text and bundled.is_file():
        return bundled
    known = bundled_scenarios()
    close = difflib.get_close_matches(stem, known, n=3, cutoff=0.5)
    hint = f"; did you mean {', '.join(repr(c) for c in close)}?" if close else ""
    raise ScenarioError(
        f"{text}: no such scenario file, nor a bundled scenario{hint} "
        f"(bundled: {', '.join(known) or 'none'})"
    )


# --------------------------------------------------------------------------- #
# loading
# --------------------------------------------------------------------------- #
def load_scenario(
    path: str | os.PathLike,
    *,
    t1: float | None = None,
    duration: float | None = None,
    geometry: bool = True,
    engine: str | None = None,
) -> Scenario:
    """Load a scenario file (or a bundled scenario by name).

    Args:
        path: A TOML file, or a bundled name such as ``"panda_wiggle"``.
        t1: Override the end time [s].
        duration: Override the simulated time [s]: ``t1 = t0 + duration``
            (exclusive with ``t1``). Tests use it to run shipped scenarios briefly.
        geometry: Load the robot's visual and collision meshes (needed for the
            meshcat viewer and HTML export; without them loading is faster).
        engine: Override ``[simulation] engine``: ``"papc"`` or ``"mujoco"``.

    Returns:
        The scenario, ready to :meth:`~Scenario.run`.

    Raises:
        ScenarioError: If the file does not exist or cannot be read, is not valid
            TOML (the message gives line and column), or anything in it is
            invalid (the message gives the key path).
    """
    resolved = scenario_path(path)
    source = os.fspath(path)
    try:
        with open(resolved, "rb") as fh:
            data = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{source}: invalid TOML: {exc}") from None
    except OSError as exc:
        raise ScenarioError(f"{source}: cannot read: {exc.strerror or exc}") from None
    return scenario_from_dict(
        data,
        source=source,
        base_dir=resolved.resolve().parent,
        t1=t1,
        duration=duration,
        geometry=geometry,
        engine=engine,
        default_name=resolved.stem,
        source_path=resolved.resolve(),
    )


def conventional_data(data: Mapping[str, Any]) -> dict[str, Any]:
    """The scenario's data with every separated level made conventional.

    The paper's comparison: a separated level's periodic gains act on its whole
    coordinate (``gains = periodic``) and its periodic command is its command
    (``command = periodic_command``, "hold" when it had none); its aperiodic
    gains, PASF, aperiodic command and event threshold are dropped. Everything
    else is kept, so the two runs differ only there.

    Args:
        data: A scenario's parsed TOML (:attr:`Scenario.data`).

    Returns:
        A new dictionary (``data`` is not changed).
    """
    out = copy.deepcopy(dict(data))
    for level in out.get("levels", []) or []:
        if not isinstance(level, dict) or "periodic" not in level:
            continue
        level["gains"] = level.pop("periodic")
        level["command"] = level.pop("periodic_command", HOLD)
        for key in _SEPARATED_KEYS:
            level.pop(key, None)
    return out


def scenario_from_dict(
    data: Mapping[str, Any],
    source: str = "<dict>",
    *,
    base_dir: str | os.PathLike | None = None,
    t1: float | None = None,
    duration: float | None = None,
    geometry: bool = True,
    default_name: str | None = None,
    source_path: str | os.PathLike | None = None,
    engine: str | None = None,
) -> Scenario:
    """Build a scenario from an already parsed dictionary (the TOML schema).

    Args:
        data: The scenario as nested dictionaries and lists.
        source: Name used in error messages (e.g. the file name).
        base_dir: Folder that relative URDF and package paths resolve against
            (default: the current directory).
        t1: Override the end time [s].
        duration: Override the simulated time [s] (``t1 = t0 + duration``).
        geometry: Load visual and collision meshes.
        default_name: Scenario name when the data has no ``name`` key.
        source_path: The file the data came from, stored in
            :attr:`Scenario.source`.
        engine: Override ``[simulation] engine``: ``"papc"`` or ``"mujoco"``.

    Returns:
        The scenario.

    Raises:
        ScenarioError: If anything is invalid; the message names ``source`` and
            the key path.
    """
    ctx = _Ctx(source, Path(base_dir) if base_dir is not None else Path.cwd())
    return _Builder(ctx).build(
        data,
        t1=t1,
        duration=duration,
        geometry=geometry,
        default_name=default_name,
        source_path=None if source_path is None else Path(source_path),
        engine=engine,
    )


# --------------------------------------------------------------------------- #
# validation helpers
# --------------------------------------------------------------------------- #
def _show(value: object) -> str:
    """A short description of a TOML value for messages."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, Mapping):
        return "a table"
    if isinstance(value, (list, tuple)):
        text = repr(list(value))
        return text if len(text) <= 60 else f"a list of {len(value)} items"
    return repr(value)


def _is_number(value: object) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def _is_hold(value: object) -> bool:
    return isinstance(value, str) and value == HOLD


def _as_list(value: object) -> object:
    """Tuples and NumPy vectors (from Python dicts) are read like TOML arrays."""
    if isinstance(value, tuple):
        return list(value)
    if isinstance(value, np.ndarray) and value.ndim >= 1:
        return value.tolist()
    return value


class _Ctx:
    """Error context: the source name and helpers that raise ScenarioError."""

    def __init__(self, source: str, base_dir: Path) -> None:
        self.source = source
        self.base_dir = base_dir

    def error(self, path: str, message: str) -> ScenarioError:
        where = f"{path}: " if path else ""
        return ScenarioError(f"{self.source}: {where}{message}")

    def wrap(self, path: str, exc: PapcError) -> ScenarioError:
        text = str(exc)
        if isinstance(exc, ScenarioError):
            return exc
        if path and text.startswith((path + ":", path + ".", path + "[")):
            return ScenarioError(f"{self.source}: {text}")
        return self.error(path, text)

    def call(self, path: str, fn: Callable[..., Any], *args: Any, **kw: Any) -> Any:
        """Call ``fn``; turn any PapcError into a ScenarioError at ``path``."""
        try:
            return fn(*args, **kw)
        except PapcError as exc:
            raise self.wrap(path, exc) from exc

    # ----------------------------------------------------------- structure
    def table(
        self,
        value: object,
        path: str,
        allowed: Sequence[str],
        required: Sequence[str] = (),
    ) -> Mapping[str, Any]:
        if not isinstance(value, Mapping):
            raise self.error(path, f"expected a table, got {_show(value)}")
        for key in value:
            if key not in allowed:
                close = difflib.get_close_matches(str(key), allowed, n=1, cutoff=0.6)
                hint = f"; did you mean {close[0]!r}?" if close else ""
                raise self.error(
                    _join(path, key),
                    f"unknown key {key!r}{hint} "
                    f"(expected one of {', '.join(repr(a) for a in allowed)})",
                )
        for key in required:
            if key not in value:
                raise self.error(_join(path, key), "missing required key")
        return value

    def array(self, value: object, path: str, *, nonempty: bool = False) -> list:
        value = _as_list(value)
        if not isinstance(value, list):
            raise self.error(path, f"expected an array, got {_show(value)}")
        if nonempty and not value:
            raise self.error(path, "expected at least one entry, got an empty array")
        return value

    def choice(self, value: object, path: str, choices: Sequence[str]) -> str:
        if not isinstance(value, str) or value not in choices:
            close = (
                difflib.get_close_matches(value, choices, n=1, cutoff=0.6)
                if isinstance(value, str)
                else []
            )
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise self.error(
                path,
                f"expected one of {', '.join(repr(c) for c in choices)}, "
                f"got {_show(value)}{hint}",
            )
        return value

    # ------------------------------------------------------------- scalars
    def string(self, value: object, path: str) -> str:
        if not isinstance(value, str):
            raise self.error(path, f"expected a string, got {_show(value)}")
        return value

    def boolean(self, value: object, path: str) -> bool:
        if not isinstance(value, bool):
            raise self.error(path, f"expected true or false, got {_show(value)}")
        return value

    def number(
        self,
        value: object,
        path: str,
        *,
        minimum: float | None = None,
        strict: bool = False,
        unit: str = "",
    ) -> float:
        u = f" {unit}" if unit else ""
        if minimum is None:
            want = "a number"
        else:
            want = f"a number {'>' if strict else '>='} {minimum:g}"
        if not _is_number(value):
            raise self.error(path, f"expected {want}{u}, got {_show(value)}")
        x = float(value)  # type: ignore[arg-type]
        if not math.isfinite(x):
            raise self.error(path, f"expected a finite number{u}, got {value!r}")
        if minimum is not None and (x < minimum or (strict and x == minimum)):
            raise self.error(path, f"expected {want}{u}, got {value!r}")
        return x

    def integer(self, value: object, path: str, *, minimum: int = 1) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
            raise self.error(
                path, f"expected an integer >= {minimum}, got {_show(value)}"
            )
        return value

    def names(self, value: object, path: str) -> tuple[str, ...]:
        items = self.array(value, path)
        for i, item in enumerate(items):
            if not isinstance(item, str):
                raise self.error(f"{path}[{i}]", f"expected a name, got {_show(item)}")
        return tuple(items)

    def vector(
        self,
        value: object,
        path: str,
        size: int,
        *,
        hold: np.ndarray | None = None,
        what: str = "numbers",
    ) -> np.ndarray:
        """A list of ``size`` numbers (entries may be "hold" when ``hold`` given)."""
        holds = hold is not None
        want = f"a list of {size} {what}" + (' (or "hold")' if holds else "")
        value = _as_list(value)
        if not isinstance(value, list):
            raise self.error(path, f"expected {want}, got {_show(value)}")
        if len(value) != size:
            raise self.error(
                path, f"expected {want}, got a list of {len(value)}: {_show(value)}"
            )
        out = np.empty(size)
        for i, item in enumerate(value):
            if holds and _is_hold(item):
                out[i] = hold[i]  # type: ignore[index]
            elif _is_number(item) and math.isfinite(float(item)):
                out[i] = float(item)
            else:
                raise self.error(
                    f"{path}[{i}]",
                    "expected a finite number"
                    + (' or "hold"' if holds else "")
                    + f", got {_show(item)}",
                )
        return out

    def scalar_or_vector(
        self,
        value: object,
        path: str,
        size: int,
        *,
        hold: np.ndarray | None = None,
    ) -> np.ndarray:
        """A number (broadcast), "hold" (if allowed) or a list of ``size``."""
        value = _as_list(value)
        if hold is not None and _is_hold(value):
            return hold.copy()
        if _is_number(value):
            return np.full(size, self.number(value, path))
        if isinstance(value, list):
            return self.vector(value, path, size, hold=hold)
        want = f"a number or a list of {size} numbers"
        if hold is not None:
            want = f'a number, "hold" or a list of {size} numbers'
        raise self.error(path, f"expected {want}, got {_show(value)}")

    def gains(self, value: object, path: str, dim: int) -> Any:
        """A gains table: ``{ kp, kv }`` or an impedance ``{ stiffness, ... }``.

        ``{ kp, kv }`` is a :class:`Gains`; ``{ stiffness }`` an
        :class:`Impedance` (``damping``, ``inertia``, ``damping_ratio``
        optional).
        """
        from .levels import Gains, Impedance

        if isinstance(value, Mapping) and "stiffness" in value:
            tab = self.table(value, path, _IMPEDANCE_KEYS, ("stiffness",))
            kw: dict[str, Any] = {}
            for key in ("stiffness", "damping"):
                if key in tab:
                    kw[key] = self._nonnegative(tab[key], _join(path, key), dim)
            if "inertia" in tab:
                inertia = tab["inertia"]
                kw["inertia"] = (
                    inertia
                    if isinstance(inertia, str)
                    else self._nonnegative(inertia, _join(path, "inertia"), dim)
                )
            if "damping_ratio" in tab:
                kw["damping_ratio"] = self.number(
                    tab["damping_ratio"], _join(path, "damping_ratio"), minimum=0
                )
            imp = Impedance(**kw)
            self.call(path, imp.parts, dim, path)
            return imp
        tab = self.table(value, path, ("kp", "kv"), ("kp", "kv"))
        kp, kv = (self._nonnegative(tab[k], _join(path, k), dim) for k in ("kp", "kv"))
        return Gains(kp, kv)

    def _nonnegative(self, value: object, path: str, dim: int) -> np.ndarray:
        vec = self.scalar_or_vector(value, path, dim)
        if np.any(vec < 0):
            raise self.error(path, f"expected gains >= 0, got {_show(value)}")
        return vec


def _join(path: str, key: object) -> str:
    return f"{path}.{key}" if path else str(key)


# --------------------------------------------------------------------------- #
# the builder
# --------------------------------------------------------------------------- #
class _Builder:
    def __init__(self, ctx: _Ctx) -> None:
        self.ctx = ctx

    # ------------------------------------------------------------------ top
    def build(
        self,
        data: Mapping[str, Any],
        *,
        t1: float | None,
        duration: float | None,
        geometry: bool,
        default_name: str | None,
        source_path: Path | None,
        engine: str | None = None,
    ) -> Scenario:
        ctx = self.ctx
        top = ctx.table(data, "", _TOP_KEYS, ("robot", "simulation", "levels"))
        name = ctx.string(top.get("name", default_name or "scenario"), "name")
        ctx.call("name", plain_name, name, "name")  # papc_out/<name> stays inside
        description = ctx.string(top.get("description", ""), "description")
        robot = self.robot(top["robot"], geometry, floating="contacts" in top)
        rtab = top["robot"]
        q0 = self.configuration(rtab.get("q0"), "robot.q0", robot)
        v0 = self.velocity(rtab.get("v0"), "robot.v0", robot)
        sim = self.simulation(top["simulation"], t1, duration, engine)
        # tasks are bound (and their "hold" values and orientation references
        # taken) at the initial state
        ctx.call("robot.q0", robot.update, q0, v0)
        levels, holds = self.levels(top["levels"], robot)
        self.check_delay_lines(levels, sim["dt"])
        controller = self.controller(
            top.get("controller", {}),
            robot,
            levels,
            sim["dt"],
            q0,
            self.contacts(top.get("contacts"), robot),
        )
        disturbances = self.disturbances(top.get("disturbances", []), robot)
        output = self.output(top.get("output", {}))
        from .sim import Simulator

        simulator = ctx.call(
            "simulation",
            Simulator,
            robot,
            controller,
            dt=sim["dt"],
            integrator=sim["integrator"],
            disturbances=tuple(disturbances),
            record_every=sim["record_every"],
            engine=self.engine(sim, robot),
        )
        ctx.call("simulation", simulator.check_budget, sim["t0"], sim["t1"])
        return Scenario(
            name=name,
            description=description,
            source=source_path,
            robot=robot,
            controller=controller,
            simulator=simulator,
            q0=q0,
            v0=v0,
            t0=sim["t0"],
            t1=sim["t1"],
            dt=sim["dt"],
            output=output,
            hold=tuple(holds),
            data=data,
        )

    def check_delay_lines(self, levels: Sequence[Any], dt: float) -> None:
        """Refuse PASF delay lines above the memory budget, before building them.

        A PASF holds ``ceil(period / dt)`` samples of its input and its periodic
        output per coordinate (float64).
        """
        for i, lv in enumerate(levels):
            if not lv.separated:
                continue
            dim = sum(t.dim for t in lv.tasks)
            samples = float(lv.period) / float(dt)
            self.ctx.call(
                f"levels[{i}].pasf.period",
                check_budget,
                samples * 2.0 * dim * 8.0,
                f"PASF delay line: period {lv.period:g} s / dt {dt:g} s = "
                f"{samples:.3g} samples x {dim} coordinates x 2 (input, periodic "
                "part) of float64",
                "raise simulation.dt or shorten the period",
            )

    # ---------------------------------------------------------------- robot
    def robot(self, value: object, geometry: bool, floating: bool = False) -> Robot:
        from .robot import load_robot

        ctx = self.ctx
        tab = ctx.table(value, "robot", _ROBOT_KEYS, ("name",))
        spec = ctx.string(tab["name"], "robot.name")
        if spec.lower().endswith((".urdf", ".xml")) or "/" in spec or os.sep in spec:
            p = Path(spec).expanduser()
            spec = os.fspath(p if p.is_absolute() else ctx.base_dir / p)
        locked = ctx.names(tab.get("locked_joints", []), "robot.locked_joints")
        positions = None
        if "locked_positions" in tab:
            raw = tab["locked_positions"]
            if not isinstance(raw, Mapping):
                raise ctx.error(
                    "robot.locked_positions", f"expected a table, got {_show(raw)}"
                )
            positions = {
                str(k): ctx.number(v, f"robot.locked_positions.{k}")
                for k, v in raw.items()
            }
        gravity = ctx.boolean(tab.get("gravity", True), "robot.gravity")
        dirs = []
        for i, d in enumerate(
            ctx.names(tab.get("package_dirs", []), "robot.package_dirs")
        ):
            p = Path(d).expanduser()
            p = p if p.is_absolute() else ctx.base_dir / p
            if not p.is_dir():
                raise ctx.error(f"robot.package_dirs[{i}]", f"no such folder {d!r}")
            dirs.append(p)
        try:
            return load_robot(
                spec,
                locked_joints=locked,
                locked_positions=positions,
                package_dirs=dirs,
                gravity=gravity,
                geometry=geometry,
                floating_base=floating,
            )
        except PapcError as exc:
            from .exceptions import JointNotFound, ParameterError

            where = "robot.name"
            if isinstance(exc, JointNotFound):
                where = "robot.locked_joints"
            elif isinstance(exc, ParameterError):
                where = "robot.locked_positions"
            raise ctx.wrap(where, exc) from exc

    def configuration(
        self, value: object, path: str, robot: Robot, default: np.ndarray | None = None
    ) -> np.ndarray:
        """``q0``-like values: a list of nq numbers or a table {joint = value}.

        In a table a continuous joint takes its angle [rad].
        """
        ctx = self.ctx
        q = robot.neutral().copy() if default is None else default.copy()
        if value is None:
            return q
        if isinstance(value, Mapping):
            for joint, x in value.items():
                sub = _join(path, joint)
                number = ctx.number(x, sub, unit="[rad] or [m]")
                # a continuous joint takes its angle and stores (cos, sin)
                ctx.call(sub, robot.set_joint_position, q, str(joint), number)
            return q
        if isinstance(_as_list(value), list):
            return ctx.vector(value, path, robot.nq)
        raise ctx.error(
            path,
            f"expected a list of {robot.nq} numbers or a table {{joint = value}}, "
            f"got {_show(value)}",
        )

    def velocity(self, value: object, path: str, robot: Robot) -> np.ndarray:
        ctx = self.ctx
        v = np.zeros(robot.nv)
        if value is None:
            return v
        if isinstance(value, Mapping):
            for joint, x in value.items():
                sub = _join(path, joint)
                idx = ctx.call(sub, robot.joint_index, str(joint))
                v[idx] = ctx.number(x, sub, unit="[rad/s] or [m/s]")
            return v
        if isinstance(_as_list(value), list):
            return ctx.vector(value, path, robot.nv)
        raise ctx.error(
            path,
            f"expected a list of {robot.nv} numbers or a table {{joint = value}}, "
            f"got {_show(value)}",
        )

    # ------------------------------------------------------------ simulation
    def simulation(
        self,
        value: object,
        t1: float | None,
        duration: float | None,
        engine: str | None = None,
    ) -> dict[str, Any]:
        ctx = self.ctx
        tab = ctx.table(value, "simulation", _SIM_KEYS, ("t1",))
        dt = ctx.number(
            tab.get("dt", 1e-3), "simulation.dt", minimum=0, strict=True, unit="[s]"
        )
        t0 = ctx.number(tab.get("t0", 0.0), "simulation.t0", unit="[s]")
        end = ctx.number(tab["t1"], "simulation.t1", unit="[s]")
        if t1 is not None and duration is not None:
            raise ScenarioError("load_scenario: expected t1 or duration, got both")
        if t1 is not None:
            end = ctx.number(t1, "t1 (override)", unit="[s]")
        if duration is not None:
            end = t0 + ctx.number(
                duration, "duration (override)", minimum=0, strict=True, unit="[s]"
            )
        if not end > t0:
            raise ctx.error(
                "simulation.t1", f"expected t1 > t0 = {t0:g} s, got {end:g} s"
            )
        if end - t0 < dt:
            raise ctx.error(
                "simulation.t1",
                f"expected at least one step: t1 - t0 = {end - t0:g} s < dt = {dt:g} s",
            )
        integrator = ctx.choice(
            tab.get("integrator", "euler"), "simulation.integrator", _INTEGRATORS
        )
        record_every = ctx.integer(
            tab.get("record_every", 1), "simulation.record_every"
        )
        if engine is not None:
            engine = ctx.choice(engine, "engine (override)", _ENGINES)
        else:
            engine = ctx.choice(
                tab.get("engine", "papc"), "simulation.engine", _ENGINES
            )
        mujoco = ctx.table(tab.get("mujoco", {}), "simulation.mujoco", _MUJOCO_KEYS)
        return {
            "dt": dt,
            "t0": t0,
            "t1": end,
            "integrator": integrator,
            "record_every": record_every,
            "engine": engine,
            "mujoco": mujoco,
        }

    def engine(self, sim: Mapping[str, Any], robot: Robot) -> Any:
        """The Simulator's ``engine``: a name, or a MuJoCo model built as asked."""
        opts = sim["mujoco"]
        if sim["engine"] != "mujoco" or not opts:
            return sim["engine"]
        ctx = self.ctx
        kw: dict[str, Any] = {}
        for key in ("floor", "joint_limits", "joint_dynamics", "self_collision"):
            if key in opts:
                kw[key] = ctx.boolean(opts[key], f"simulation.mujoco.{key}")
        if "friction" in opts:
            kw["friction"] = ctx.number(
                opts["friction"], "simulation.mujoco.friction", minimum=0, strict=True
            )
        if "floor_height" in opts:
            kw["floor_height"] = ctx.number(
                opts["floor_height"], "simulation.mujoco.floor_height", unit="[m]"
            )
        from .mujoco_engine import build_mujoco

        return ctx.call("simulation.mujoco", build_mujoco, robot, **kw)

    # ---------------------------------------------------------------- tasks
    def _frame(self, robot: Robot, value: object, path: str) -> str:
        name = self.ctx.string(value, path)
        self.ctx.call(path, robot.frame_id, name)
        return name

    def _task_frame(self, value: object, path: str, robot: Robot) -> str:
        return self._frame(robot, value, path)

    def _task_axes(self, value: object, path: str, robot: Robot) -> str:
        from .tasks.base import parse_axes

        self.ctx.string(value, path)
        self.ctx.call(path, parse_axes, value, path)
        return value

    def _task_reference(
        self, value: object, path: str, robot: Robot
    ) -> np.ndarray | None:
        value = _as_list(value)
        if isinstance(value, str) and value == "q0":
            return None
        if isinstance(value, str) and value == "identity":
            return np.eye(3)
        if isinstance(value, list) and len(value) == 3:
            from .tasks.frame_orientation import check_rotation

            rows = [self.ctx.vector(r, f"{path}[{i}]", 3) for i, r in enumerate(value)]
            return self.ctx.call(path, check_rotation, np.array(rows), path)
        raise self.ctx.error(
            path,
            'expected "q0" (the orientation at q0), "identity" or a 3x3 rotation '
            f"matrix (a list of 3 rows), got {_show(value)}",
        )

    def _task_expressed(self, value: object, path: str, robot: Robot) -> str:
        from .tasks.relative_position import EXPRESSED

        return self.ctx.choice(value, path, EXPRESSED)

    def _task_joints(self, value: object, path: str, robot: Robot) -> tuple[str, ...]:
        from .tasks.joint_posture import joint_coordinate

        ctx = self.ctx
        joints = ctx.names(value, path)
        if not joints:
            raise ctx.error(path, "expected at least one joint, got none")
        for i, j in enumerate(joints):
            ctx.call(f"{path}[{i}]", joint_coordinate, robot, j)
        if len(set(joints)) != len(joints):
            raise ctx.error(path, f"expected distinct names, got {list(joints)}")
        return joints

    def task(self, value: object, path: str, robot: Robot) -> Task:
        from .tasks import registry

        ctx = self.ctx
        if not isinstance(value, Mapping):
            raise ctx.error(path, f"expected a task table, got {_show(value)}")
        keys = registry.keys()
        if "type" not in value:
            raise ctx.error(
                _join(path, "type"),
                f"missing required key (one of {', '.join(repr(t) for t in keys)})",
            )
        kind = registry.by_key(ctx.choice(value["type"], _join(path, "type"), keys))
        params = registry.parameters(kind)
        required = [p.name for p in params if p.default is p.empty]
        allowed = ("type", "name", *(p.name for p in params))
        tab = ctx.table(value, path, allowed, required)
        label = ctx.string(tab["name"], _join(path, "name")) if "name" in tab else None
        kwargs: dict[str, Any] = {}
        for p in params:
            if p.name in tab:
                read = getattr(self, _TASK_FIELDS[p.name][0])
                kwargs[p.name] = read(tab[p.name], _join(path, p.name), robot)
            if p.name == "reference_frame" and kwargs.get("frame") == tab.get(p.name):
                raise ctx.error(
                    _join(path, p.name),
                    f"expected a frame other than frame = {kwargs['frame']!r}, "
                    "got the same",
                )
        task = ctx.call(path, kind.cls, **kwargs, name=label)
        return ctx.call(path, task.bind, robot)

    # --------------------------------------------------------------- commands
    def command(self, value: object, path: str, dim: int, hold: np.ndarray) -> Command:
        from .commands import Constant, Sinusoid, Sum

        ctx = self.ctx
        if isinstance(value, Mapping):
            if "type" not in value:
                raise ctx.error(
                    _join(path, "type"),
                    "missing required key (one of "
                    f"{', '.join(repr(t) for t in _COMMAND_KEYS)})",
                )
            kind = ctx.choice(value["type"], _join(path, "type"), tuple(_COMMAND_KEYS))
            required = {
                "constant": ("value",),
                "sinusoid": ("amplitude",),
                "sum": ("terms",),
            }[kind]
            tab = ctx.table(value, path, _COMMAND_KEYS[kind], required)
            if kind == "constant":
                vec = ctx.scalar_or_vector(
                    tab["value"], _join(path, "value"), dim, hold=hold
                )
                return Constant(vec, name=path)
            if kind == "sum":
                terms = ctx.array(tab["terms"], _join(path, "terms"), nonempty=True)
                parts = [
                    self.command(t, f"{path}.terms[{i}]", dim, hold)
                    for i, t in enumerate(terms)
                ]
                return Sum(*parts, name=path)
            # sinusoid
            if ("period" in tab) == ("frequency" in tab):
                given = "both" if "period" in tab else "neither"
                raise ctx.error(
                    path,
                    f"expected exactly one of 'period' [s] or 'frequency' [Hz], "
                    f"got {given}",
                )
            amp = ctx.scalar_or_vector(tab["amplitude"], _join(path, "amplitude"), dim)
            phase = ctx.scalar_or_vector(
                tab.get("phase", 0.0), _join(path, "phase"), dim
            )
            offset = ctx.scalar_or_vector(
                tab.get("offset", 0.0), _join(path, "offset"), dim, hold=hold
            )
            rate_key = "period" if "period" in tab else "frequency"
            unit = "[s]" if rate_key == "period" else "[Hz]"
            rate = ctx.scalar_or_vector(tab[rate_key], _join(path, rate_key), dim)
            if np.any(rate <= 0):
                raise ctx.error(
                    _join(path, rate_key),
                    f"expected a number > 0 {unit}, got {_show(tab[rate_key])}",
                )
            return ctx.call(
                path,
                Sinusoid,
                amp,
                **{rate_key: rate},
                phase=phase,
                offset=offset,
                name=path,
            )
        vec = ctx.scalar_or_vector(value, path, dim, hold=hold)
        return Constant(vec, name=path)

    # ----------------------------------------------------------------- levels
    def levels(self, value: object, robot: Robot) -> tuple[list[Any], list[np.ndarray]]:
        from .controller import Level

        ctx = self.ctx
        entries = ctx.array(value, "levels", nonempty=True)
        levels, holds = [], []
        for i, entry in enumerate(entries):
            path = f"levels[{i}]"
            tab = ctx.table(entry, path, _LEVEL_KEYS, ("tasks",))
            task_list = ctx.array(tab["tasks"], f"{path}.tasks", nonempty=True)
            tasks = [
                self.task(t, f"{path}.tasks[{j}]", robot)
                for j, t in enumerate(task_list)
            ]
            dim = sum(t.dim for t in tasks)
            hold = np.concatenate([t.value() for t in tasks])
            holds.append(hold)
            label = ctx.string(tab["name"], f"{path}.name") if "name" in tab else None
            feedforward = ctx.boolean(
                tab.get("feedforward", True), f"{path}.feedforward"
            )
            pasf_start = ctx.choice(
                tab.get("pasf_start", "passthrough"), f"{path}.pasf_start", _PASF_STARTS
            )
            separated = [k for k in _SEPARATED_KEYS if k in tab]
            conventional = [k for k in ("gains", "command") if k in tab]
            if separated and conventional:
                raise ctx.error(
                    path,
                    "expected either a conventional level (gains, command) or a "
                    "separated one (periodic, aperiodic, pasf, periodic_command, "
                    f"aperiodic_command), got {', '.join(conventional + separated)}",
                )
            kw: dict[str, Any] = {
                "name": label,
                "feedforward": feedforward,
                "pasf_start": pasf_start,
            }
            if separated:
                for key in ("periodic", "aperiodic", "pasf"):
                    if key not in tab:
                        raise ctx.error(
                            f"{path}.{key}",
                            "missing required key (a separated level needs "
                            "periodic, aperiodic and pasf)",
                        )
                kw["periodic"] = ctx.gains(tab["periodic"], f"{path}.periodic", dim)
                kw["aperiodic"] = ctx.gains(tab["aperiodic"], f"{path}.aperiodic", dim)
                if "event_threshold" in tab:
                    thr = ctx.scalar_or_vector(
                        tab["event_threshold"], f"{path}.event_threshold", dim
                    )
                    if np.any(thr <= 0):
                        raise ctx.error(
                            f"{path}.event_threshold",
                            "expected thresholds > 0, got "
                            f"{_show(tab['event_threshold'])}",
                        )
                    kw["event_threshold"] = thr
                pasf = ctx.table(
                    tab["pasf"], f"{path}.pasf", ("period", "rho"), ("period", "rho")
                )
                kw["period"] = ctx.number(
                    pasf["period"],
                    f"{path}.pasf.period",
                    minimum=0,
                    strict=True,
                    unit="[s]",
                )
                kw["rho"] = ctx.number(
                    pasf["rho"],
                    f"{path}.pasf.rho",
                    minimum=0,
                    strict=True,
                    unit="[rad/s]",
                )
                kw["periodic_command"] = self.command(
                    tab.get("periodic_command", HOLD),
                    f"{path}.periodic_command",
                    dim,
                    hold,
                )
                kw["aperiodic_command"] = self.command(
                    tab.get("aperiodic_command", 0.0),
                    f"{path}.aperiodic_command",
                    dim,
                    hold,
                )
            else:
                if "gains" not in tab:
                    raise ctx.error(
                        f"{path}.gains",
                        "missing required key (a conventional level needs gains = "
                        "{ kp = ..., kv = ... }; a separated one periodic, aperiodic "
                        "and pasf)",
                    )
                kw["gains"] = ctx.gains(tab["gains"], f"{path}.gains", dim)
                kw["command"] = self.command(
                    tab.get("command", HOLD), f"{path}.command", dim, hold
                )
            levels.append(ctx.call(path, Level, tasks, **kw))
        return levels, holds

    # ------------------------------------------------------------- controller
    def contacts(self, value: object, robot: Robot) -> list[Any] | None:
        """``[[contacts]]``: one :class:`papc.Contact` per entry (None if absent)."""
        from .constraints.contacts import Contact

        if value is None:
            return None
        ctx = self.ctx
        out = []
        for i, entry in enumerate(ctx.array(value, "contacts", nonempty=True)):
            path = f"contacts[{i}]"
            tab = ctx.table(entry, path, _CONTACT_KEYS, ("frame",))
            size = tab.get("size")
            if size is not None:
                size = ctx.vector(size, f"{path}.size", 2)
            center = tab.get("center")
            if center is not None:
                center = ctx.vector(center, f"{path}.center", 2)
            out.append(
                ctx.call(
                    path,
                    Contact,
                    self._frame(robot, tab["frame"], f"{path}.frame"),
                    kind=ctx.choice(
                        tab.get("kind", "6d"), f"{path}.kind", ("6d", "point")
                    ),
                    friction=ctx.number(
                        tab.get("friction", 0.7), f"{path}.friction", minimum=0
                    ),
                    size=size,
                    center=center,
                )
            )
        return out

    def controller(
        self,
        value: object,
        robot: Robot,
        levels: list[Any],
        dt: float,
        q0: np.ndarray,
        contacts: list[Any] | None = None,
    ) -> Controller:
        from .controller import Controller, JointDamping, Posture

        ctx = self.ctx
        tab = ctx.table(value, "controller", _CONTROLLER_KEYS)
        kw: dict[str, Any] = {}
        if "separation_start" in tab:
            kw["separation_start"] = ctx.number(
                tab["separation_start"], "controller.separation_start", unit="[s]"
            )
        kw["damping"] = ctx.number(
            tab.get("damping", 0.0), "controller.damping", minimum=0
        )
        kw["zbar_leak"] = ctx.number(
            tab.get("zbar_leak", 0.0), "controller.zbar_leak", minimum=0
        )
        kw["check"] = ctx.choice(
            tab.get("check", "raise"), "controller.check", ("raise", "warn", "off")
        )
        lim = tab.get("torque_limit", False)
        path = "controller.torque_limit"
        if isinstance(lim, bool):
            kw["torque_limit"] = lim or None
            if lim and not np.all(np.isfinite(robot.effort_limit)):
                bad = [
                    j
                    for j, e in zip(robot.joint_names, robot.effort_limit, strict=True)
                    if not np.isfinite(e)
                ]
                raise ctx.error(
                    path,
                    f"true needs effort limits in the URDF; joints without: {bad} "
                    "(give a number or a list instead)",
                )
        else:
            vec = ctx.scalar_or_vector(lim, path, robot.nv)
            if np.any(vec <= 0):
                raise ctx.error(path, f"expected limits > 0, got {_show(lim)}")
            kw["torque_limit"] = vec
        if "limits" in tab:
            kw["limits"] = self.limits(tab["limits"], robot)
        if "null_space" in tab:
            ns = tab["null_space"]
            npath = "controller.null_space"
            if not isinstance(ns, Mapping):
                raise ctx.error(npath, f"expected a table, got {_show(ns)}")
            kind = ctx.choice(
                ns.get("type", "posture"), f"{npath}.type", tuple(_NULL_SPACE_KEYS)
            )
            ctx.table(ns, npath, _NULL_SPACE_KEYS[kind])
            kv = ctx.scalar_or_vector(
                ns.get("kv", 10.0 if kind == "posture" else 1.0),
                f"{npath}.kv",
                robot.nv,
            )
            if np.any(kv < 0):
                raise ctx.error(
                    f"{npath}.kv", f"expected gains >= 0, got {_show(ns['kv'])}"
                )
            if kind == "damping":
                kw["null_space"] = JointDamping(kv)
            else:
                kp = ctx.scalar_or_vector(ns.get("kp", 25.0), f"{npath}.kp", robot.nv)
                if np.any(kp < 0):
                    raise ctx.error(
                        f"{npath}.kp", f"expected gains >= 0, got {_show(ns['kp'])}"
                    )
                q_ref = self.configuration(
                    ns.get("q_ref"), f"{npath}.q_ref", robot, default=q0
                )
                kw["null_space"] = Posture(kp, kv, q_ref)
        if contacts is not None:
            kw["contacts"] = contacts
        return ctx.call("levels", Controller, robot, levels, dt, **kw)

    def limits(self, value: object, robot: Robot) -> Any:
        """``[controller] limits``: a boolean or a table of JointLimits fields.

        The joint bounds are resolved against the robot here, so that a URDF
        limit at fault or an explicit value of the wrong length is reported at
        ``controller.limits``.
        """
        from .constraints.joint_limits import JointLimits

        path = "controller.limits"
        if not isinstance(value, (bool, Mapping)):
            raise self.ctx.error(
                path,
                "expected true, false or a table of JointLimits fields "
                f"(position, velocity, acceleration, torque, margin, "
                f"brake_fraction), got {_show(value)}",
            )
        limits = self.ctx.call(
            path,
            JointLimits.coerce,
            dict(value) if isinstance(value, Mapping) else value,
        )
        if limits is not None:
            self.ctx.call(path, limits.resolve, robot)
        return limits

    # ----------------------------------------------------------- disturbances
    def disturbances(self, value: object, robot: Robot) -> list[Any]:
        from . import sim

        ctx = self.ctx
        entries = ctx.array(value, "disturbances")
        kinds = []
        for i, entry in enumerate(entries):
            path = f"disturbances[{i}]"
            if not isinstance(entry, Mapping):
                raise ctx.error(path, f"expected a table, got {_show(entry)}")
            if "type" not in entry:
                raise ctx.error(
                    f"{path}.type", "missing required key (one of 'push', 'ball')"
                )
            kinds.append(
                ctx.choice(entry["type"], f"{path}.type", tuple(_DISTURBANCE_KEYS))
            )
        out, names = [], {}
        for i, (entry, kind) in enumerate(zip(entries, kinds, strict=True)):
            path = f"disturbances[{i}]"
            tab = ctx.table(
                entry, path, _DISTURBANCE_KEYS[kind], _DISTURBANCE_REQUIRED[kind]
            )
            if "name" in tab:
                name = ctx.string(tab["name"], f"{path}.name")
            else:  # "push" if it is the only push, else "push1", "push2", ...
                name = kind
                if kinds.count(kind) > 1:
                    name = f"{kind}{kinds[: i + 1].count(kind)}"
            if name in names:
                raise ctx.error(
                    f"{path}.name",
                    f"expected a unique name, got {name!r} (also disturbances"
                    f"[{names[name]}])",
                )
            names[name] = i
            if kind == "push":
                frame = self._frame(robot, tab["frame"], f"{path}.frame")
                force = ctx.vector(tab["force"], f"{path}.force", 3)
                start = ctx.number(tab["start"], f"{path}.start", unit="[s]")
                stop = ctx.number(tab["stop"], f"{path}.stop", unit="[s]")
                if not stop > start:
                    raise ctx.error(
                        f"{path}.stop",
                        f"expected stop > start = {start:g} s, got {stop:g} s",
                    )
                ramp = ctx.number(
                    tab.get("ramp", 0.2), f"{path}.ramp", minimum=0, unit="[s]"
                )
                if 2 * ramp > stop - start:
                    raise ctx.error(
                        f"{path}.ramp",
                        f"expected ramp <= (stop - start)/2 = "
                        f"{(stop - start) / 2:g} s, got {ramp:g} s",
                    )
                out.append(
                    ctx.call(
                        path, sim.Push, frame, force, start, stop, ramp=ramp, name=name
                    )
                )
            else:
                fa = self._frame(robot, tab["frame_a"], f"{path}.frame_a")
                fb = self._frame(robot, tab["frame_b"], f"{path}.frame_b")
                if fa == fb:
                    raise ctx.error(
                        f"{path}.frame_b",
                        f"expected a frame other than frame_a = {fa!r}, got the same",
                    )
                diameter = ctx.number(
                    tab["diameter"],
                    f"{path}.diameter",
                    minimum=0,
                    strict=True,
                    unit="[m]",
                )
                stiffness = ctx.number(
                    tab["stiffness"], f"{path}.stiffness", minimum=0, unit="[N/m]"
                )
                damping = ctx.number(
                    tab["damping"], f"{path}.damping", minimum=0, unit="[N s/m]"
                )
                axis = ctx.choice(
                    tab.get("axis", "z"), f"{path}.axis", ("x", "y", "z", "line")
                )
                out.append(
                    ctx.call(
                        path,
                        sim.BallContact,
                        fa,
                        fb,
                        diameter,
                        stiffness,
                        damping,
                        axis=None if axis == "line" else axis,
                        name=name,
                    )
                )
        return out

    # ----------------------------------------------------------------- output
    def output(self, value: object) -> OutputOptions:
        ctx = self.ctx
        tab = ctx.table(value, "output", _OUTPUT_KEYS)
        kw: dict[str, Any] = {}
        for key in ("csv", "npz", "html", "figures"):
            if key in tab:
                kw[key] = ctx.boolean(tab[key], f"output.{key}")
        if "dir" in tab:
            text = ctx.string(tab["dir"], "output.dir")
            folder = Path(text)
            escapes = folder.is_absolute() or ".." in folder.parts
            if not text.strip() or not folder.name or escapes:
                raise ctx.error(
                    "output.dir",
                    "expected a folder below the current directory (a relative path "
                    f"without '..'; write elsewhere with papc run --out), got {text!r}",
                )
            if text.startswith("~"):
                raise ctx.error(
                    "output.dir",
                    f"expected a relative folder, got {text!r} (a home folder: use "
                    "papc run --out)",
                )
            kw["dir"] = folder
        return OutputOptions(**kw)
