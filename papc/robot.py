"""Robot models: loading, frame lookup, and the one Pinocchio pass of a tick.

A :class:`Robot` wraps a Pinocchio model of a fixed-base robot. It is built by
:func:`load_robot` from a URDF path, a bundled model name (``"dual_xyz"``) or an
example-robot-data name (``"panda"``, ``"ur5"``, ``"baxter"``, ``"g1"``, ...).

Control coordinates: by default the model's own joint coordinates. A robot may
also carry a constant linear :class:`ActuatorMap` ``q_model = S q`` (the bundled
testbed does: its motors drive absolute link angles while the URDF chain has
relative joint angles). Everything a :class:`Robot` returns (Jacobians, mass
matrix, nonlinear effects, torques) is then in actuator coordinates, and torques
are motor torques ``tau = S^T tau_model``.

One tick: :meth:`Robot.update` makes a single Pinocchio pass (frame placements,
joint Jacobians and their time variation, mass matrix, nonlinear effects
``h = C v + g``; centre-of-mass terms only when a task asked for them). Tasks read
the cached data; nothing is computed twice in a tick.
"""

from __future__ import annotations

import difflib
import importlib.resources
import os
import sys
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from . import _urdf
from ._checks import as_vector, check_budget
from .exceptions import (
    FrameNotFound,
    JointNotFound,
    ModelError,
    ParameterError,
    RobotNotFound,
)
from .tick import memory as tick_memory
from .tick.inputs import finish_dynamics, robot_buffer_size, robot_buffer_views
from .tick.memory import write_row

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = [
    "ActuatorMap",
    "Robot",
    "bundled_robots",
    "check_urdf_limits",
    "example_robot_names",
    "load_robot",
]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

#: example-robot-data names -> URDF path inside its ``robots`` folder.
_ERD_ROBOTS: dict[str, str] = {
    "panda": "panda_description/urdf/panda.urdf",
    "ur3": "ur_description/urdf/ur3_robot.urdf",
    "ur5": "ur_description/urdf/ur5_robot.urdf",
    "ur10": "ur_description/urdf/ur10_robot.urdf",
    "ur5_gripper": "ur_description/urdf/ur5_gripper.urdf",
    "baxter": "baxter_description/urdf/baxter.urdf",
    "g1": "g1_description/urdf/g1_29dof_rev_1_0.urdf",
    "g1_with_hands": "g1_description/urdf/g1_29dof_with_hand_rev_1_0.urdf",
    "go2": "go2_description/urdf/go2.urdf",
    "solo12": "solo_description/robots/solo12.urdf",
    "talos": "talos_data/robots/talos_reduced.urdf",
    "talos_full": "talos_data/robots/talos_full_v2.urdf",
    "talos_arm": "talos_data/robots/talos_left_arm.urdf",
    "tiago": "tiago_description/robots/tiago.urdf",
    "tiago_dual": "tiago_description/robots/tiago_dual.urdf",
    "kinova": "kinova_description/robots/kinova.urdf",
    "xarm7": "xarm_description/urdf/xarm7.urdf",
    "z1": "z1_description/urdf/z1.urdf",
    "so100": "so_arm_description/urdf/so100.urdf",
    "so101": "so_arm_description/urdf/so101.urdf",
    "double_pendulum": "double_pendulum_description/urdf/double_pendulum.urdf",
    "romeo": "romeo_description/urdf/romeo.urdf",
    "icub": "icub_description/robots/icub_reduced.urdf",
    "pr2": "pr2_description/urdf/pr2.urdf",
    "centauro": "centauro_description/urdf/centauro.urdf",
    "allegro_right": "allegro_hand_description/urdf/allegro_right_hand.urdf",
    "finger_edu": "finger_edu_description/robots/finger_edu.urdf",
}


def _close(name: str, candidates: Iterable[str], n: int = 5) -> list[str]:
    cands = list(candidates)
    close = difflib.get_close_matches(name, cands, n=n, cutoff=0.5)
    if not close:
        low = name.lower()
        close = [c for c in cands if low in c.lower() or c.lower() in low][:n]
    return close


def _did_you_mean(name: str, candidates: Iterable[str]) -> str:
    close = _close(name, candidates)
    return f"; did you mean {', '.join(repr(c) for c in close)}?" if close else ""


def _joint_kind(joint: pin.JointModel) -> str:
    """``"a continuous joint (configuration cos q, sin q)"`` and the like."""
    short = joint.shortname()
    if short.startswith("JointModelRUB"):
        return "a continuous joint (configuration cos q, sin q)"
    if short == "JointModelFreeFlyer":
        return "a free-flyer"
    return f"a {short.removeprefix('JointModel')} joint"


# --------------------------------------------------------------------------- #
# where models live
# --------------------------------------------------------------------------- #
def _erd_share() -> Path | None:
    """The installed example-robot-data share folder (holding ``robots/``)."""
    env = os.environ.get("EXAMPLE_ROBOT_DATA_MODEL_DIR")
    if env and Path(env).is_dir():
        p = Path(env)
        return p.parent if p.name == "robots" else p
    for entry in sys.path:
        cand = Path(entry) / "cmeel.prefix" / "share" / "example-robot-data"
        if (cand / "robots").is_dir():
            return cand
    try:
        from importlib.metadata import PackageNotFoundError, distribution

        dist = distribution("example-robot-data")
        cand = Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data")))
        if (cand / "robots").is_dir():
            return cand
    except (PackageNotFoundError, OSError):  # pragma: no cover
        pass
    return None


def _bundled_dir() -> Path:
    """The bundled ``robots/`` folder.

    ``papc.robots`` when installed, else the source tree's top-level ``robots/``
    (a checkout used without installing).
    """
    try:
        return Path(str(importlib.resources.files("papc.robots")))
    except ModuleNotFoundError:
        return Path(__file__).resolve().parents[1] / "robots"


def bundled_robots() -> tuple[str, ...]:
    """Names of the robot models shipped with papc (e.g. ``"dual_xyz"``)."""
    root = _bundled_dir()
    return tuple(
        sorted(p.name for p in root.iterdir() if (p / f"{p.name}.urdf").is_file())
    )


def example_robot_names() -> tuple[str, ...]:
    """Names of the example-robot-data robots papc can load (if installed)."""
    share = _erd_share()
    if share is None:
        return ()
    return tuple(
        n for n, rel in _ERD_ROBOTS.items() if (share / "robots" / rel).is_file()
    )


# --------------------------------------------------------------------------- #
# actuator map
# --------------------------------------------------------------------------- #
@dataclass(frozen=True)
class ActuatorMap:
    """A constant linear map from actuator coordinates to model joints.

    ``q_model = S q_actuator`` and ``v_model = S v_actuator``; torques map back as
    ``tau_actuator = S^T tau_model``. ``S`` must be square and invertible.

    Attributes:
        names: Actuator coordinate names, in control order.
        S: The (nv, nv) matrix, rows in the model's joint order.
        effort: Actuator effort limits [N m] or [N], or None.
    """

    names: tuple[str, ...]
    S: np.ndarray
    effort: np.ndarray | None = None

    @classmethod
    def from_dict(
        cls, spec: dict, model: pin.Model, source: str = "actuator map"
    ) -> ActuatorMap:
        """Build from ``{"actuators": [...], "joints": {joint: {act: coeff}}}``.

        Args:
            spec: The parsed mapping (as in ``robots/dual_xyz/actuators.toml``).
            model: The Pinocchio model whose joints are mapped.
            source: Name used in error messages (e.g. the file).

        Raises:
            ModelError: If the map is malformed, names unknown joints or
                actuators, misses a joint, or is singular.
        """
        try:
            names = tuple(str(n) for n in spec["actuators"])
            joints = dict(spec["joints"])
        except (KeyError, TypeError) as exc:
            raise ModelError(
                f"{source}: expected keys 'actuators' and 'joints', got {sorted(spec)}"
            ) from exc
        if model.nq != model.nv or len(names) != model.nv:
            raise ModelError(
                f"{source}: expected {model.nv} actuators for a model with "
                f"nv = {model.nv} (and nq = nv), got {len(names)}"
            )
        S = np.zeros((model.nv, model.nv))
        seen = set()
        for jname, combo in joints.items():
            if not model.existJointName(jname):
                raise ModelError(
                    f"{source}: joints.{jname}: no joint {jname!r} in the model"
                    + _did_you_mean(jname, list(model.names)[1:])
                )
            jid = model.getJointId(jname)
            if model.joints[jid].nv != 1:
                raise ModelError(f"{source}: joints.{jname}: only 1-DOF joints map")
            row = model.joints[jid].idx_v
            seen.add(jname)
            for act, coeff in dict(combo).items():
                if act not in names:
                    raise ModelError(
                        f"{source}: joints.{jname}.{act}: unknown actuator; "
                        f"expected one of {list(names)}"
                    )
                S[row, names.index(act)] = float(coeff)
        missing = [n for n in list(model.names)[1:] if n not in seen]
        if missing:
            raise ModelError(
                f"{source}: joints: expected every joint, missing {missing}"
            )
        if abs(np.linalg.det(S)) < 1e-12:
            raise ModelError(f"{source}: expected an invertible map, S is singular")
        effort = None
        if "effort" in spec:
            eff = dict(spec["effort"])
            try:
                effort = np.array([float(eff[n]) for n in names])
            except KeyError as exc:
                raise ModelError(f"{source}: effort: missing actuator {exc}") from exc
        return cls(names=names, S=S, effort=effort)


# --------------------------------------------------------------------------- #
# URDF validation
# --------------------------------------------------------------------------- #
def check_urdf_limits(path: str | os.PathLike) -> None:
    """Check a URDF file's joints (limits included) and name the element at fault.

    urdfdom (Pinocchio's URDF parser) rejects ``nan``/``inf`` text with a message
    that does not reach Python and takes inverted limits as they are; this runs
    the checks :func:`load_robot` runs on every URDF it loads (also exported as
    :func:`papc.constraints.check_urdf_limits`).

    Args:
        path: The URDF file.

    Raises:
        ModelError: If a limit is not a finite number, ``lower > upper``, or
            ``velocity``/``effort`` is negative (or another check of
            :mod:`papc._urdf` fails); the message names the file and the joint.
    """
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise ModelError(f"{path}: cannot read the URDF: {exc}") from exc
    _urdf.check_urdf(root, path)


def _validate_urdf(
    path: Path,
    package_dirs: Sequence[Path],
    check_meshes: bool,
    allow_outside: bool = False,
) -> tuple[int, dict[str, str]]:
    """Check the URDF before Pinocchio reads it (see :mod:`papc._urdf`).

    With ``check_meshes``, every mesh the URDF names must exist and, unless
    ``allow_outside``, lie inside the URDF's folder or a package folder.

    Returns:
        The number of velocity coordinates of its moving joints, and its
        ``<mimic>`` joints (name -> the joint it mimics).

    Raises:
        ModelError: Naming the file and the element at fault.
    """
    size = path.stat().st_size
    check_budget(
        40.0 * size,  # an ElementTree takes tens of bytes per byte of XML
        f"{path}: parsing a URDF of {size} bytes",
        "check the file (robot descriptions are kilobytes to a few megabytes)",
    )
    try:
        tree = ET.parse(path)
    except ET.ParseError as exc:
        raise ModelError(f"{path}: malformed XML: {exc}") from exc
    root = tree.getroot()
    if root.tag != "robot":
        raise ModelError(f"{path}: expected a <robot> root element, got <{root.tag}>")
    dofs, mimic = _urdf.check_urdf(root, path)
    if not check_meshes:
        # papc's own check covers the structure Pinocchio reads; yourdfpy (2.3 s
        # to import: trimesh, scipy.spatial) is for the meshes
        return dofs, mimic
    import yourdfpy

    try:
        urdf = yourdfpy.URDF.load(
            str(path),
            build_scene_graph=False,
            load_meshes=False,
            load_collision_meshes=False,
        )
    except Exception as exc:  # yourdfpy raises many kinds; name them all here
        raise ModelError(f"{path}: invalid URDF: {exc}") from exc
    roots = [path.parent, *package_dirs]
    for link in urdf.robot.links:
        for kind, elems in (("visual", link.visuals), ("collision", link.collisions)):
            for elem in elems:
                mesh = elem.geometry.mesh if elem.geometry is not None else None
                if mesh is None:
                    continue
                found = _urdf.resolve_uri(mesh.filename, path, package_dirs)
                if found is None:
                    raise ModelError(
                        f"{path}: link {link.name!r}: {kind} mesh {mesh.filename!r} "
                        "not found (searched package dirs "
                        f"{[str(p) for p in package_dirs] or 'none'})"
                    )
                if not allow_outside:
                    where = f"{path}: link {link.name!r}: {kind} mesh"
                    _refuse_outside(found, roots, where, mesh.filename)
    return dofs, mimic


def _refuse_outside(file: Path, roots: Sequence[Path], where: str, named: str) -> None:
    """Raise unless ``file`` and the files it names lie inside ``roots``."""
    for item in (file, *_urdf.mesh_references(file)):
        if _urdf.outside(item, roots):
            shown = named if item == file else f"{item} (named by {named!r})"
            raise ModelError(
                f"{where} {shown}: resolves to {Path(item).resolve()}, outside the "
                f"model's folders {[str(r) for r in roots]}; expected model files "
                "inside them (pass package_dirs=[...] holding it, or "
                "allow_outside=True to read it anyway)"
            )


def _is_primitive(gobj: pin.GeometryObject) -> bool:
    """A box, sphere, cylinder... (its ``meshPath`` names a shape, not a file)."""
    try:
        import coal
    except ImportError:  # pragma: no cover - Pinocchio without coal
        return not Path(gobj.meshPath).suffix
    return isinstance(gobj.geometry, coal.ShapeBase)


#: Bytes of one Pinocchio Data per velocity coordinate: ``a nv^3 + b nv^2``
#: (measured with Pinocchio 3.x: its second-order derivative tensors dominate).
_DATA_BYTES = (34.0, 1024.0)


def _check_model_budget(nv: int, name: str) -> None:
    """Refuse a model whose Pinocchio data (two of them) would not fit."""
    a, b = _DATA_BYTES
    check_budget(
        2.0 * (a * float(nv) ** 3 + b * float(nv) ** 2),
        f"{name}: nv = {nv} degrees of freedom (two Pinocchio data of about "
        f"{a:g} nv^3 bytes each)",
        "lock joints (locked_joints=[...]) to make the model smaller",
    )


# the per-tick Pinocchio calls, looked up once
_JACOBIANS_TV = pin.computeJointJacobiansTimeVariation
_FRAME_PLACEMENTS = pin.updateFramePlacements
_CRBA = pin.crba
_NLE = pin.nonLinearEffects
_RNEA = pin.rnea


def _pinocchio_calls(
    model: pin.Model,
    data: pin.Data,
    qm: np.ndarray,
    vm: np.ndarray,
    dynamics: bool,
    com: bool,
    centroidal: bool = True,
) -> None:
    """A tick's Pinocchio pass at model coordinates ``(qm, vm)``.

    Jacobians and their time variation, frame placements, with ``dynamics``
    crba (upper triangle in ``data.M``) and nonlinear effects, with ``com`` the
    total mass and, unless ``centroidal`` is False (the compiled tick then
    computes the CoM rows itself), the centroidal map and its time variation.
    """
    _JACOBIANS_TV(model, data, qm, vm)
    _FRAME_PLACEMENTS(model, data)
    if dynamics:
        _CRBA(model, data, qm)
        _NLE(model, data, qm, vm)
    if com:
        # Ag, dAg and the CoM data.com[0]; the total mass into data.mass[0]
        # (centerOfMass would compute the CoM again: 3.2 against 0.3 us on G1)
        if centroidal:
            pin.computeCentroidalMapTimeVariation(model, data, qm, vm)
        pin.computeTotalMass(model, data)


def _view2(a: np.ndarray, rows: int, cols: int) -> np.ndarray:
    """``a`` as a (rows, cols) view of the same memory (never a copy)."""
    if a.shape == (rows, cols):
        return a
    out = a.reshape(rows, cols)
    if not np.shares_memory(out, a):  # pragma: no cover - reshape copied
        raise ModelError(f"cannot view a {a.shape} array as ({rows}, {cols})")
    return out


class _Memory:
    """Memory owned by another object, as NumPy sees it; keeps the owner alive.

    The array made from it (``np.asarray``) has this object as its base, so the
    owner (a ``pin.Data``) lives as long as any view of its memory.
    """

    def __init__(self, owner: object, address: int, shape: tuple[int, ...]) -> None:
        self.owner = owner
        self.__array_interface__ = {
            "data": (address, False),
            "shape": shape,
            "typestr": "<f8",
            "version": 3,
        }


def _placements_view(data: pin.Data, nframes: int) -> np.ndarray | None:
    """All frame placements ``data.oMf`` as one (nframes, 12) NumPy view, or None.

    Reading ``data.oMf[f]`` from Python builds an SE3 wrapper and a 4x4 array
    (about 0.9 us a frame); the compiled tick reads the placements in place
    instead. Pinocchio stores ``oMf`` as a contiguous vector of SE3: per frame a
    column-major 3x3 rotation, then the translation (12 doubles). The view is
    returned only if the memory of every frame's rotation and translation
    (as Pinocchio's own accessors expose it) is exactly at that place, so any
    other layout gives None and the caller reads frame by frame.
    """
    if nframes == 0:
        return None
    item = np.dtype(np.float64).itemsize
    base = data.oMf[0].rotation.__array_interface__["data"][0]
    for f in range(nframes):
        se3 = data.oMf[f]
        rot, trans = se3.rotation, se3.translation
        if (
            rot.__array_interface__["data"][0] != base + 12 * item * f
            or rot.strides != (item, 3 * item)
            or trans.__array_interface__["data"][0] != base + (12 * f + 9) * item
            or trans.strides != (item,)
        ):
            return None
    view = np.asarray(_Memory(data, base, (nframes, 12)))
    for f in range(nframes):  # and the values agree
        H = data.oMf[f].homogeneous
        if not (
            np.array_equal(view[f, :9].reshape(3, 3).T, H[:3, :3])
            and np.array_equal(view[f, 9:], H[:3, 3])
        ):
            return None
    return view


_INERTIA_DOUBLES = 10  # mass, centre (3), rotational inertia (6 of a Symmetric3)


def _inertias_view(model: pin.Model) -> np.ndarray | None:
    """All body inertias ``model.inertias`` as one (njoints, 10) view, or None.

    Per joint: mass [kg], centre of mass in the joint frame [m], then the six
    entries of the rotational inertia. Pinocchio stores ``model.inertias`` as a
    contiguous vector of inertias of 10 doubles each (mass first); the view is
    returned only if every inertia's centre (as Pinocchio's accessor exposes
    it) sits where that layout puts it and every mass and centre read through
    the view equals Pinocchio's, so any other layout gives None (the tick then
    asks Pinocchio for the centre-of-mass terms).
    """
    nj = model.njoints
    item = np.dtype(np.float64).itemsize
    lever0 = model.inertias[0].lever
    base = lever0.__array_interface__["data"][0] - item
    for i in range(nj):
        lever = model.inertias[i].lever
        if lever.__array_interface__["data"][0] != base + (
            _INERTIA_DOUBLES * i + 1
        ) * item or lever.strides != (item,):
            return None
    view = np.asarray(_Memory(model, base, (nj, _INERTIA_DOUBLES)))
    for i in range(nj):
        inertia = model.inertias[i]
        if view[i, 0] != inertia.mass or not np.array_equal(
            view[i, 1:4], inertia.lever
        ):
            return None
    return view


# --------------------------------------------------------------------------- #
# the robot
# --------------------------------------------------------------------------- #
class Robot:
    """A fixed-base (or floating-base) robot model with the per-tick cache.

    Build one with :func:`load_robot`; constructing one from a Pinocchio model
    directly is supported for models made in code.

    Args:
        model: The Pinocchio model.
        visual_model: Visual geometry (for meshcat), or None.
        collision_model: Collision geometry, or None.
        name: A short name for messages (e.g. ``"panda"``).
        urdf_path: The URDF file the model came from, if any.
        actuator_map: Optional linear map to actuator coordinates.
        package_dirs: Folders that ``package://`` URIs resolve against.
        locked_joints: URDF joints the model has locked, with their positions
            [rad] or [m] (another engine built from the URDF locks them too).
        gravity: Whether the dynamics include gravity.
        allow_outside: Accept model files (meshes, textures) outside the URDF's
            folder and ``package_dirs`` (see :meth:`check_model_files`).

    Attributes:
        model: The Pinocchio model (model coordinates).
        data: The Pinocchio data the last :meth:`update` filled.
        nq: Size of the configuration vector in control coordinates.
        nv: Size of the velocity vector in control coordinates (degrees of freedom).
        M: Joint-space mass matrix at the last update [kg m^2, kg] (nv, nv): after
            :meth:`update`, and after a control tick whose stages need it
            (impedance, joint bounds; a plain tick takes ``M qdd + h`` from one
            ``rnea`` and leaves ``M`` and ``h`` as they were).
        h: Nonlinear effects ``C v + g`` at the last update [N m, N] (nv,), as
            ``M``.
        gravity: Whether gravity is on in the dynamics (``h`` includes ``g``).
        locked_joints: Locked URDF joint -> its position [rad] or [m].
        model_dirs: The folders model files must lie in: the URDF's folder and
            ``package_dirs`` (empty for a model made in code without them).
        allow_outside: Whether model files outside ``model_dirs`` are accepted.
        mimic_joints: Joints the URDF couples by ``<mimic>`` that the model
            still holds, name -> the joint it mimics; papc controls them as
            independent joints (:func:`load_robot` warns).

    Raises:
        BudgetError: If the model's Pinocchio data would not fit the memory
            budget (a model of about a thousand joints).
    """

    def __init__(
        self,
        model: pin.Model,
        *,
        visual_model: pin.GeometryModel | None = None,
        collision_model: pin.GeometryModel | None = None,
        name: str = "robot",
        urdf_path: str | os.PathLike | None = None,
        actuator_map: ActuatorMap | None = None,
        package_dirs: Sequence[str | os.PathLike] = (),
        gravity: bool = True,
        locked_joints: dict[str, float] | None = None,
        allow_outside: bool = False,
    ) -> None:
        _check_model_budget(model.nv, name)
        self.model = model
        self.locked_joints = dict(locked_joints or {})
        self.visual_model = visual_model
        self.collision_model = collision_model
        self.name = name
        self.urdf_path = Path(urdf_path) if urdf_path is not None else None
        self.package_dirs = tuple(Path(p) for p in package_dirs)
        here = () if self.urdf_path is None else (self.urdf_path.parent,)
        self.model_dirs = tuple(dict.fromkeys((*here, *self.package_dirs)))
        self.allow_outside = bool(allow_outside)
        self.mimic_joints: dict[str, str] = {}
        self.actuator_map = actuator_map
        self._S = actuator_map.S if actuator_map is not None else None
        self._S_inv = np.linalg.inv(self._S) if self._S is not None else None
        self._model_gravity = model.gravity.linear.copy()
        self.gravity = gravity
        self.nq = model.nq
        self.nv = model.nv
        self._frame_names = tuple(f.name for f in model.frames)
        self._need_com = False
        # the per-tick buffers, views of one array that the controller's fused
        # tick reads whole: [q v qm vm M h S] (papc._tick reads the same layout)
        nq, nv, mq, mv = self.nq, self.nv, model.nq, model.nv
        self._ws = np.zeros(robot_buffer_size(nq, nv, mq, mv))
        self._tick_memory = tick_memory.memory_table()
        self._bind_buffers()
        self._S_or_eye[:] = np.eye(mv) if self._S is None else self._S
        self._qm[:] = pin.neutral(model)
        self.q = pin.neutral(model) if self._S is None else np.zeros(self.nq)
        self.v = np.zeros(self.nv)
        self.data = model.createData()
        self.updates = 0
        self._jac_cache: dict[int, np.ndarray] = {}
        self._jacdot_cache: dict[int, np.ndarray] = {}
        self.update(self.neutral(), np.zeros(self.nv))

    # ------------------------------------------------------------- buffers
    @property
    def data(self) -> pin.Data:
        """Pinocchio's data for the control pass.

        Assigning a new one rebinds the views that the compiled tick reads.
        """
        return self._data

    @data.setter
    def data(self, data: pin.Data) -> None:
        self._data = data
        # Pinocchio's buffers as NumPy views (filled in place by every pass); the
        # compiled tick reads them, so they follow the data object
        # (eigenpy hands a one-column matrix over as 1-D: shapes made explicit,
        # still views of Pinocchio's memory)
        nv = self.model.nv
        self._data_views = (
            _view2(data.J, 6, nv),
            _view2(data.dJ, 6, nv),
            _view2(data.M, nv, nv),
            data.nle.reshape(nv),
        )
        self._com_views = (_view2(data.Ag, 6, nv), _view2(data.dAg, 6, nv), data.com[0])
        self._data_views_com = self._data_views + self._com_views
        self._oMf_block = _placements_view(data, self.model.nframes)
        table = self._tick_memory
        write_row(table, "oMf", self._oMf_block)
        for name, view in zip(tick_memory.ROWS[2:9], self._data_views_com, strict=True):
            write_row(table, name, view)
        write_row(table, "tau", data.tau.reshape(nv))
        self._inertia_block = _inertias_view(self.model)
        write_row(table, "inertias", self._inertia_block)

    def _bind_buffers(self) -> None:
        """The per-tick buffers as views of ``_ws`` (:mod:`papc.tick.inputs`)."""
        nq, nv, mq, mv = self.nq, self.nv, self.model.nq, self.model.nv
        ws_views = robot_buffer_views(self._ws, nq, nv, mq, mv)
        self._q_buf, self._v_buf, self._qm, self._vm, self.M, self.h = ws_views[:6]
        self._S_or_eye = ws_views[6]
        write_row(self._tick_memory, "robot_buf", self._ws)

    def __getstate__(self) -> dict:
        # views are re-derived on unpickling: copied, they would stop aliasing
        state = dict(self.__dict__)
        for key in (
            "_data_views",
            "_com_views",
            "_data_views_com",
            "_oMf_block",
            "_inertia_block",
        ):
            state.pop(key, None)
        for key in ("q", "v", "M", "h"):
            state.pop(key, None)
        for key in ("_q_buf", "_v_buf", "_qm", "_vm", "_S_or_eye"):
            state.pop(key, None)
        state["_jac_cache"] = {}
        state["_jacdot_cache"] = {}
        return state

    def __setstate__(self, state: dict) -> None:
        data = state.pop("_data")
        self.__dict__.update(state)
        self._bind_buffers()
        self.q, self.v = self._q_buf, self._v_buf
        self.data = data

    # ----------------------------------------------------------------- names
    @property
    def frame_names(self) -> tuple[str, ...]:
        """All frame names of the model (bodies, joints, fixed frames)."""
        return self._frame_names

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Names of the control coordinates' joints (actuator names if mapped)."""
        if self.actuator_map is not None:
            return self.actuator_map.names
        return tuple(self.model.names)[1:]

    @property
    def is_fixed_base(self) -> bool:
        """True when no joint is a free-flyer (the controller needs a fixed base)."""
        return all(j.shortname() != "JointModelFreeFlyer" for j in self.model.joints)

    @property
    def gravity(self) -> bool:
        """Whether the dynamics include gravity (``h = C v + g``)."""
        return self._gravity

    @gravity.setter
    def gravity(self, on: bool) -> None:
        self._gravity = bool(on)
        self.model.gravity.linear = self._model_gravity if on else np.zeros(3)

    def frame_id(self, name: str) -> int:
        """Return the Pinocchio index of the frame ``name``.

        Raises:
            FrameNotFound: If there is no such frame; the message lists close matches.
        """
        if not isinstance(name, str) or not self.model.existFrame(name):
            raise FrameNotFound(
                f"no frame {name!r} in {self.name}"
                + _did_you_mean(str(name), self._frame_names),
                name=str(name),
                candidates=tuple(_close(str(name), self._frame_names)),
            )
        return self.model.getFrameId(name)

    def joint_index(self, name: str) -> int:
        """Return the control-coordinate index of a 1-DOF joint or actuator.

        Raises:
            JointNotFound: If there is no such joint; the message lists close matches.
            ModelError: If the joint has more than one degree of freedom.
        """
        names = self.joint_names
        if name not in names:
            raise JointNotFound(
                f"no joint {name!r} in {self.name}" + _did_you_mean(str(name), names),
                name=str(name),
                candidates=tuple(_close(str(name), names)),
            )
        if self.actuator_map is not None:
            return names.index(name)
        joint = self.model.joints[self.model.getJointId(name)]
        if joint.nq != 1 or joint.nv != 1:
            raise ModelError(
                f"joint {name!r}: expected a 1-DOF joint (nq = nv = 1), got "
                f"{_joint_kind(joint)} with nq = {joint.nq}, nv = {joint.nv}"
            )
        return joint.idx_v

    # ------------------------------------------------------ coordinates
    def neutral(self) -> np.ndarray:
        """The neutral configuration in control coordinates."""
        qm = pin.neutral(self.model)
        return qm if self._S is None else self._S_inv @ qm

    def random_configuration(self, seed: int | None = None) -> np.ndarray:
        """A random configuration within joint limits (control coordinates).

        Args:
            seed: Seeds Pinocchio's generator when given (reproducible).
        """
        if seed is not None:
            pin.seed(int(seed))
        lo = np.where(
            np.isfinite(self.model.lowerPositionLimit),
            self.model.lowerPositionLimit,
            -np.pi,
        )
        hi = np.where(
            np.isfinite(self.model.upperPositionLimit),
            self.model.upperPositionLimit,
            np.pi,
        )
        qm = pin.randomConfiguration(
            self.model, np.maximum(lo, -10.0), np.minimum(hi, 10.0)
        )
        return qm if self._S is None else self._S_inv @ qm

    def to_model(self, q: np.ndarray, v: np.ndarray | None = None):
        """Map control coordinates to model coordinates: ``(q_model, v_model)``."""
        if self._S is None:
            return q, v
        return self._S @ q, (None if v is None else self._S @ v)

    def from_model(self, q_model: np.ndarray, v_model: np.ndarray | None = None):
        """Map model coordinates to control coordinates: ``(q, v)``."""
        if self._S is None:
            return q_model, v_model
        return self._S_inv @ q_model, (
            None if v_model is None else self._S_inv @ v_model
        )

    def torque_to_model(self, tau: np.ndarray) -> np.ndarray:
        """Map a control-coordinate torque to model joints: ``S^-T tau``."""
        return tau if self._S is None else self._S_inv.T @ tau

    def torque_from_model(self, tau_model: np.ndarray) -> np.ndarray:
        """Map a model-joint torque to control coordinates: ``S^T tau_model``."""
        return tau_model if self._S is None else self._S.T @ tau_model

    def integrate(self, q: np.ndarray, dv: np.ndarray) -> np.ndarray:
        """Return ``q (+) dv`` on the configuration manifold (control coordinates)."""
        if self._S is None:
            return pin.integrate(self.model, q, dv)
        return q + dv

    def difference(self, q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
        """Return the tangent vector ``q1 (-) q0`` (control coordinates)."""
        if self._S is None:
            return pin.difference(self.model, q0, q1)
        return q1 - q0

    def resolve_mesh(self, uri: str) -> Path | None:
        """The file a URDF mesh URI names, or None if it is not found.

        ``package://pkg/rel`` is looked up in :attr:`package_dirs`; ``file://``
        and plain paths are relative to the URDF's folder.
        """
        base = self.urdf_path if self.urdf_path is not None else Path.cwd() / "_"
        return _urdf.resolve_uri(uri, base, self.package_dirs)

    @property
    def effort_limit(self) -> np.ndarray:
        """Torque limits in control coordinates [N m] or [N] (inf where none)."""
        if self.actuator_map is not None:
            if self.actuator_map.effort is not None:
                return self.actuator_map.effort.copy()
            return np.full(self.nv, np.inf)
        eff = np.asarray(self.model.effortLimit, dtype=float).copy()
        eff[eff <= 0] = np.inf
        return eff

    @property
    def position_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """Joint position limits ``(lower, upper)`` of the model's configuration.

        In model coordinates (``model.nq`` entries, [rad] or [m]); ``-inf`` and
        ``inf`` where a joint has no limit: continuous joints (whose two entries
        are ``cos q, sin q``, not angles), free-flyers and planar joints, and
        limits the model gives as infinite or beyond 1e300.
        """
        model = self.model
        lo = np.asarray(model.lowerPositionLimit, dtype=float).copy()
        hi = np.asarray(model.upperPositionLimit, dtype=float).copy()
        for jid in range(1, model.njoints):
            jm = model.joints[jid]
            if jm.nq != jm.nv or jm.shortname().startswith("JointModelRUB"):
                lo[jm.idx_q : jm.idx_q + jm.nq] = -np.inf
                hi[jm.idx_q : jm.idx_q + jm.nq] = np.inf
        far = (np.abs(lo) >= 1e300) | (np.abs(hi) >= 1e300) | (lo > hi)
        lo[far], hi[far] = -np.inf, np.inf
        return lo, hi

    def set_joint_position(self, q: np.ndarray, name: str, value: float) -> None:
        """Write one joint's (or actuator's) position into ``q`` in place.

        A continuous joint takes its angle [rad] and stores ``(cos, sin)``.

        Args:
            q: A configuration in control coordinates (nq,).
            name: A joint (or actuator) name.
            value: Its position [rad] or [m].

        Raises:
            JointNotFound: If there is no such joint.
            ModelError: If the joint has several degrees of freedom (give the
                whole configuration instead).
        """
        names = self.joint_names
        if name not in names:
            raise JointNotFound(
                f"no joint {name!r} in {self.name}" + _did_you_mean(str(name), names),
                name=str(name),
                candidates=tuple(_close(str(name), names)),
            )
        if self.actuator_map is not None:
            q[names.index(name)] = value
            return
        jm = self.model.joints[self.model.getJointId(name)]
        if jm.nq == 1:
            q[jm.idx_q] = value
        elif jm.nq == 2 and jm.nv == 1:  # continuous: (cos, sin)
            q[jm.idx_q : jm.idx_q + 2] = (np.cos(value), np.sin(value))
        else:
            raise ModelError(
                f"joint {name!r}: expected a joint with one coordinate, got "
                f"{_joint_kind(jm)} with nq = {jm.nq}, nv = {jm.nv} (give the whole "
                "configuration as a list of nq numbers)"
            )

    def check_model_files(self) -> None:
        """Refuse model files that lie outside :attr:`model_dirs`.

        The files are the visual and collision meshes of the geometry models and
        the files those meshes name (COLLADA images, OBJ material libraries):
        what a viewer would read and embed. Nothing is checked when
        :attr:`allow_outside` is set or :attr:`model_dirs` is empty.

        Raises:
            ModelError: Naming the geometry, the file and the folders.
        """
        if self.allow_outside or not self.model_dirs:
            return
        for kind, gmodel in (
            ("visual", self.visual_model),
            ("collision", self.collision_model),
        ):
            if gmodel is None:
                continue
            for gobj in gmodel.geometryObjects:
                mesh = getattr(gobj, "meshPath", "")
                if mesh and not _is_primitive(gobj):
                    where = f"{self.name}: {kind} geometry {gobj.name!r}: mesh"
                    _refuse_outside(Path(mesh), self.model_dirs, where, mesh)

    # ------------------------------------------------------- the tick pass
    def require_com(self) -> None:
        """Ask :meth:`update` to compute centre-of-mass terms (CoM tasks do)."""
        self._need_com = True
        self.update(self.q, self.v)

    def check_state(self, q: object, v: object) -> tuple[np.ndarray, np.ndarray]:
        """Validate ``q`` and ``v`` and return them as float arrays.

        Raises:
            ShapeError: If a vector has the wrong shape.
            NonFiniteError: If a vector holds NaN or infinity.
        """
        return as_vector(q, self.nq, "q"), as_vector(v, self.nv, "v")

    def update(self, q: object, v: object) -> None:
        """Run the one Pinocchio pass of a tick at ``(q, v)`` (control coordinates).

        Fills frame placements, joint Jacobians and their time variation, the mass
        matrix ``M`` and the nonlinear effects ``h``, plus centre-of-mass terms when
        a task asked for them. Tasks then read this cache.

        Raises:
            ShapeError: If ``q`` or ``v`` has the wrong shape.
            NonFiniteError: If ``q`` or ``v`` holds NaN or infinity.
        """
        q, v = self.check_state(q, v)
        self.update_unchecked(q, v)

    def update_unchecked(self, q: np.ndarray, v: np.ndarray) -> None:
        """:meth:`update` without input checks, for a hot loop that checked already."""
        data = self.data
        # copies: the caller may reuse its arrays (a simulator's double buffer)
        self.q = self._q_buf
        self.v = self._v_buf
        self.q[:] = q
        self.v[:] = v
        q, v = self.q, self.v
        self._jac_cache.clear()
        self._jacdot_cache.clear()
        if self._S is not None:
            qm = np.dot(self._S, q, out=self._qm)
            vm = np.dot(self._S, v, out=self._vm)
        else:
            qm, vm = q, v
        self._pinocchio_pass(qm, vm)
        # crba fills the upper triangle only: mirror it (and map to actuators)
        finish_dynamics(
            data.M, data.nle, self._S_or_eye, self._S is not None, self.M, self.h
        )
        self.updates += 1

    def _pinocchio_pass(
        self, qm: np.ndarray, vm: np.ndarray, dynamics: bool = True
    ) -> None:
        """The Pinocchio calls of a tick at model coordinates ``(qm, vm)``.

        Jacobians and their time variation, frame placements, crba (upper
        triangle in ``data.M``), nonlinear effects and, when a task asks, the
        centre-of-mass terms. :meth:`update_unchecked` and the controller's fused
        tick both call it; the caller clears the Jacobian caches and finishes
        ``M`` and ``h``.
        """
        _pinocchio_calls(self.model, self._data, qm, vm, dynamics, self._need_com)

    # ------------------------------------------------ the compiled tick's view
    @property
    def tick_buffers(self) -> np.ndarray:
        """The per-tick buffers ``[q, v, qm, vm, M, h, S]`` as one array.

        Laid out by :func:`papc.tick.inputs.robot_buffer_views`; the compiled
        tick copies ``(q, v)`` into it and reads ``M``, ``h`` and ``S``.
        """
        return self._ws

    @property
    def pinocchio_arrays(self) -> tuple[np.ndarray, ...]:
        """Pinocchio's arrays a tick reads, views of :attr:`data`.

        ``(J, dJ, M, nle, Ag, dAg, com)``: joint Jacobians and their time
        variation, crba's upper triangle, nonlinear effects, the centroidal map,
        its time variation and the centre of mass (the last three are current
        only when a task asked for them, :meth:`require_com`; a controller's
        compiled tick refreshes only their linear rows 0-2 and the CoM, the
        angular rows are those of the last :meth:`update`).
        """
        return self._data_views_com

    @property
    def tick_memory(self) -> np.ndarray:
        """The addresses and shapes of what a tick reads, (11, 4) int64.

        Rows :data:`papc.tick.memory.ROWS`: :attr:`tick_buffers`, then
        :attr:`placements`, :attr:`pinocchio_arrays`, ``data.tau`` and
        :attr:`inertias`; rewritten in place when :attr:`data` is replaced, so
        the compiled tick always reads live memory.
        """
        return self._tick_memory

    @property
    def inertias(self) -> np.ndarray | None:
        """All body inertias ``model.inertias`` as one (njoints, 10) view, or None.

        Per joint: mass [kg], centre of mass in the joint frame [m], the six
        entries of the rotational inertia [kg m^2]; a view of the model's own
        memory (a payload assigned to ``model.inertias[i]`` shows at once), or
        None when Pinocchio's memory does not have that layout.
        """
        return self._inertia_block

    @property
    def placements(self) -> np.ndarray | None:
        """All frame placements ``data.oMf`` as one (nframes, 12) view, or None.

        Per frame a column-major rotation, then the translation; None when
        Pinocchio's memory does not have that layout (read frame by frame).
        """
        return self._oMf_block

    def pinocchio_pass(
        self,
        qm: np.ndarray | None = None,
        vm: np.ndarray | None = None,
        dynamics: bool = True,
    ) -> None:
        """Run the tick's Pinocchio calls; ``M`` and ``h`` are finished by the tick.

        Clears the Jacobian caches and counts an update. The compiled tick copies
        ``(q, v)`` into :attr:`tick_buffers` itself, after checking them.

        Args:
            qm: Configuration in the model's coordinates (default: the one in
                :attr:`tick_buffers`).
            vm: Velocity in the model's coordinates (default: likewise).
            dynamics: Run ``crba`` and ``nonLinearEffects`` (``M``, ``h``). A tick
                whose stages do not need them passes False and takes
                ``M qdd + h`` from one :meth:`torque_pass` instead; :attr:`M` and
                :attr:`h` are then left as they were.
        """
        self._jac_cache.clear()
        self._jacdot_cache.clear()
        self.updates += 1
        self._pinocchio_pass(
            self._qm if qm is None else qm, self._vm if vm is None else vm, dynamics
        )

    def tick_calls(
        self, dynamics: bool, com: bool = True
    ) -> tuple[Callable[[np.ndarray, np.ndarray], None], Callable[[np.ndarray], None]]:
        """The tick's Pinocchio calls as two plain functions, for a hot loop.

        ``pass_(qm, vm)`` is :meth:`pinocchio_pass` (``dynamics`` fixed) and
        ``torque(a)`` is :meth:`torque_pass`, without their method and property
        lookups (about 0.5 us a tick); both read the robot's current :attr:`data`.

        Args:
            dynamics: Whether the pass runs ``crba`` and ``nonLinearEffects``.
            com: Whether it runs Pinocchio's centroidal map when a task asked
                for the centre-of-mass terms (:meth:`require_com`); False when
                the caller computes their linear rows from the joint Jacobians
                itself (the compiled tick does). The total mass is computed
                either way.

        Returns:
            ``(pass_, torque)``.
        """
        model, robot = self.model, self
        jac, jacdot = self._jac_cache, self._jacdot_cache
        qm_buf, vm_buf = self._qm, self._vm
        rnea = _RNEA

        def pass_(qm: np.ndarray, vm: np.ndarray) -> None:
            if jac:
                jac.clear()
            if jacdot:
                jacdot.clear()
            robot.updates += 1
            _pinocchio_calls(model, robot._data, qm, vm, dynamics, robot._need_com, com)

        def torque(a: np.ndarray) -> None:
            rnea(model, robot._data, qm_buf, vm_buf, a)

        return pass_, torque

    def torque_pass(self, a: np.ndarray) -> None:
        """``M qdd + h`` into ``data.tau`` by one ``rnea`` at the tick's state.

        Args:
            a: The joint accelerations in the model's coordinates (mv,).
        """
        _RNEA(self.model, self.data, self._qm, self._vm, a)

    # ----------------------------------------------------- cached readers
    def _map(self, J: np.ndarray) -> np.ndarray:
        return J if self._S is None else J @ self._S

    def placement(self, frame_id: int) -> pin.SE3:
        """World placement of a frame at the last update."""
        return self.data.oMf[frame_id]

    def frame_jacobian(self, frame_id: int) -> np.ndarray:
        """Frame Jacobian (6, nv), world-aligned at the frame origin.

        Rows ``[linear; angular]``, [m/rad] and [-]; control coordinates.

        Computed once per update and cached (tasks sharing a frame share it);
        treat the array as read-only.
        """
        J = self._jac_cache.get(frame_id)
        if J is None:
            J = self._map(pin.getFrameJacobian(self.model, self.data, frame_id, _LWA))
            self._jac_cache[frame_id] = J
        return J

    def frame_jacobian_dot(self, frame_id: int) -> np.ndarray:
        """Time derivative of :meth:`frame_jacobian` at the last ``(q, v)``.

        Cached per update like it.
        """
        J = self._jacdot_cache.get(frame_id)
        if J is None:
            J = self._map(
                pin.getFrameJacobianTimeVariation(self.model, self.data, frame_id, _LWA)
            )
            self._jacdot_cache[frame_id] = J
        return J

    def com(self) -> np.ndarray:
        """Centre of mass in the world [m] (call :meth:`require_com` first)."""
        return self.data.com[0]

    def com_jacobian(self) -> np.ndarray:
        """Centre-of-mass Jacobian (3, nv) (call :meth:`require_com` first)."""
        return self._map(self.data.Ag[:3] / self.data.mass[0])

    def com_jacobian_dot(self) -> np.ndarray:
        """Time derivative of :meth:`com_jacobian` (3, nv)."""
        return self._map(self.data.dAg[:3] / self.data.mass[0])

    # -------------------------------------------------------- dynamics
    def forward_dynamics(
        self, q: np.ndarray, v: np.ndarray, tau: np.ndarray
    ) -> np.ndarray:
        """Joint accelerations by Pinocchio's ABA (control coordinates)."""
        qm, vm = self.to_model(q, v)
        a = pin.aba(self.model, self.data_sim, qm, vm, self.torque_to_model(tau))
        return a if self._S is None else self._S_inv @ a

    def inverse_dynamics(
        self, q: np.ndarray, v: np.ndarray, a: np.ndarray
    ) -> np.ndarray:
        """Torques by Pinocchio's RNEA (control coordinates)."""
        qm, vm = self.to_model(q, v)
        am = a if self._S is None else self._S @ a
        return self.torque_from_model(pin.rnea(self.model, self.data_sim, qm, vm, am))

    @property
    def data_sim(self) -> pin.Data:
        """A second Pinocchio data for the simulator.

        So that it never overwrites the controller's cache.
        """
        if not hasattr(self, "_data_sim"):
            self._data_sim = self.model.createData()
        return self._data_sim

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, nq={self.nq}, nv={self.nv})"


# --------------------------------------------------------------------------- #
# loading
# --------------------------------------------------------------------------- #
def _find_spec(spec: str | os.PathLike) -> tuple[Path, str, list[Path]]:
    """Resolve a robot spec to (urdf path, name, package dirs)."""
    text = os.fspath(spec)
    path = Path(text).expanduser()
    share = _erd_share()
    erd_dirs = [share.parent, share / "robots"] if share is not None else []
    if path.suffix.lower() in (".urdf", ".xml") or os.sep in text or path.exists():
        if not path.is_file():
            raise ModelError(f"{path}: no such URDF file")
        return path.resolve(), path.stem, [path.parent.resolve(), *erd_dirs]
    bundled = _bundled_dir() / text / f"{text}.urdf"
    if bundled.is_file():
        return bundled, text, [bundled.parent]
    if share is not None and text in _ERD_ROBOTS:
        p = share / "robots" / _ERD_ROBOTS[text]
        if p.is_file():
            return p, text, erd_dirs
    known = list(bundled_robots()) + list(example_robot_names())
    raise RobotNotFound(
        f"unknown robot {text!r}: not a file, a bundled model or an example-robot-data "
        f"robot{_did_you_mean(text, known)} (known: {', '.join(known)})",
        name=text,
        candidates=tuple(_close(text, known)),
    )


def load_robot(
    spec: str | os.PathLike,
    *,
    locked_joints: Sequence[str] = (),
    locked_positions: dict[str, float] | None = None,
    package_dirs: Sequence[str | os.PathLike] = (),
    floating_base: bool = False,
    gravity: bool = True,
    geometry: bool = True,
    actuator_map: ActuatorMap | dict | None = None,
    allow_outside: bool = False,
) -> Robot:
    """Load a robot from a URDF path, a bundled name or an example-robot-data name.

    The URDF is checked before Pinocchio reads it (:mod:`papc._urdf`: names,
    numbers, limits, the tree), and model files are read only from the URDF's
    own folder and the package folders (``package_dirs``, and for files and
    example-robot-data robots that package's folders) unless ``allow_outside``.

    Args:
        spec: A URDF file path, a bundled model name (see :func:`bundled_robots`) or
            an example-robot-data name (see :func:`example_robot_names`).
        locked_joints: Joints to remove by locking them (Pinocchio reduced model),
            e.g. the Panda's ``("panda_finger_joint1", "panda_finger_joint2")``.
        locked_positions: Positions [rad] or [m] at which to lock joints (default:
            the neutral configuration).
        package_dirs: Extra folders for ``package://`` mesh URIs.
        floating_base: Attach a free-flyer root joint (``q`` starts with the
            base position and quaternion ``x, y, z, w``, ``v`` with its twist in
            the base frame); :class:`~papc.Controller` accepts such a robot
            with ``contacts`` and refuses it without. Without it, legged
            example-robot-data models (g1, talos, go2, solo12) load with their
            root link fixed to the world.
        gravity: Whether the dynamics include gravity.
        geometry: Load visual and collision geometry (needed for meshcat).
        actuator_map: A linear actuator map (or its dict form); the bundled models
            ship theirs (``<name>/actuators.toml``).
        allow_outside: Read meshes (and the files they name) from anywhere, not
            only from the URDF's folder and the package folders.

    Returns:
        The robot, with its cache filled at the neutral configuration.

    Raises:
        RobotNotFound: If ``spec`` is neither a file nor a known name.
        ModelError: If the URDF is missing, malformed (the element is named:
            duplicate names, a kinematic loop, a ``<mimic>`` joint, a missing
            ``<limit>``, inverted limits, a non-finite number, a negative mass, a
            zero axis, ...), references a missing mesh or one outside its
            folders, has no inertia where one is needed, or the actuator map is
            invalid.
        BudgetError: If the model is too large for the memory budget.
        JointNotFound: If a joint to lock does not exist.
    """
    path, name, dirs = _find_spec(spec)
    dirs = [Path(p) for p in package_dirs] + dirs
    dofs, mimic = _validate_urdf(
        path, dirs, check_meshes=geometry, allow_outside=allow_outside
    )
    _check_model_budget(dofs + (6 if floating_base else 0), name)
    root = pin.JointModelFreeFlyer() if floating_base else None
    try:
        if geometry:
            args = (str(path), [str(d) for d in dirs])
            if root is not None:
                model, cmodel, vmodel = pin.buildModelsFromUrdf(*args, root)
            else:
                model, cmodel, vmodel = pin.buildModelsFromUrdf(*args)
        else:
            model = (
                pin.buildModelFromUrdf(str(path), root)
                if root is not None
                else pin.buildModelFromUrdf(str(path))
            )
            cmodel = vmodel = None
    except (RuntimeError, ValueError) as exc:
        raise ModelError(f"{path}: Pinocchio could not build the model: {exc}") from exc
    if model.nv == 0:
        raise ModelError(f"{path}: the model has no moving joint")
    locked: dict[str, float] = {}
    if locked_joints:
        model, vmodel, cmodel, locked = _lock(
            model, vmodel, cmodel, locked_joints, locked_positions
        )
    amap: ActuatorMap | None
    if isinstance(actuator_map, ActuatorMap):
        amap = actuator_map
    elif isinstance(actuator_map, dict):
        amap = ActuatorMap.from_dict(actuator_map, model)
    else:
        amap = None
        side = path.parent / "actuators.toml"
        if (
            path.parent.parent == _bundled_dir()
            and side.is_file()
            and not locked_joints
        ):
            with open(side, "rb") as fh:
                amap = ActuatorMap.from_dict(tomllib.load(fh), model, str(side))
    robot = Robot(
        model,
        visual_model=vmodel,
        collision_model=cmodel,
        name=name,
        urdf_path=path,
        actuator_map=amap,
        package_dirs=dirs,
        gravity=gravity,
        locked_joints=locked,
        allow_outside=allow_outside,
    )
    _report_mimic(robot, mimic)
    robot.check_model_files()  # the files Pinocchio actually resolved
    _check_inertia(robot, path)
    return robot


def _report_mimic(robot: Robot, mimic: dict[str, str]) -> None:
    """Record the ``<mimic>`` joints the model still holds, and warn once."""
    model = robot.model
    robot.mimic_joints = {j: m for j, m in mimic.items() if model.existJointName(j)}
    if robot.mimic_joints:
        from ._checks import warn_user
        from .exceptions import ModelWarning

        pairs = ", ".join(f"{j!r} mimics {m!r}" for j, m in robot.mimic_joints.items())
        warn_user(
            f"{robot.name}: the URDF couples joints by <mimic> ({pairs}); papc "
            "controls them as independent joints (lock them with locked_joints to "
            "remove them)",
            ModelWarning,
        )


def _lock(model, vmodel, cmodel, locked, positions):
    names = list(model.names)[1:]
    ids = []
    for jn in locked:
        if not isinstance(jn, str) or not model.existJointName(jn):
            raise JointNotFound(
                f"cannot lock joint {jn!r}: no such joint in the model"
                + _did_you_mean(str(jn), names),
                name=str(jn),
                candidates=tuple(_close(str(jn), names)),
            )
        ids.append(model.getJointId(jn))
    q0 = pin.neutral(model)
    for jn, val in (positions or {}).items():
        if jn not in locked:
            raise ParameterError(
                f"locked_positions: joint {jn!r} is not in locked_joints {list(locked)}"
            )
        j = model.joints[model.getJointId(jn)]
        if j.nq != 1:
            raise ParameterError(f"locked_positions: joint {jn!r} is not a 1-DOF joint")
        try:
            value = float(val)
        except (TypeError, ValueError):
            value = float("nan")
        if not np.isfinite(value):
            raise ParameterError(
                f"locked_positions[{jn!r}]: expected a finite position, got {val!r}"
            )
        q0[j.idx_q] = value
    locked = {jn: _joint_position(model, jn, q0) for jn in locked}
    if vmodel is not None and cmodel is not None:
        model_r, (cm, vm) = pin.buildReducedModel(model, [cmodel, vmodel], ids, q0)
        return model_r, vm, cm, locked
    return pin.buildReducedModel(model, ids, q0), None, None, locked


def _joint_position(model: pin.Model, name: str, q: np.ndarray) -> float:
    """A joint's scalar position in ``q``: [rad] or [m]; NaN for multi-DOF joints.

    An unbounded revolute joint (``cos``, ``sin``) gives its angle.
    """
    j = model.joints[model.getJointId(name)]
    seg = q[j.idx_q : j.idx_q + j.nq]
    if j.nq == 1:
        return float(seg[0])
    if j.nq == 2 and j.nv == 1:
        return float(np.arctan2(seg[1], seg[0]))
    return float("nan")


def _check_inertia(robot: Robot, path: Path) -> None:
    try:
        np.linalg.cholesky(robot.M)
    except np.linalg.LinAlgError:
        bare = [
            robot.model.names[i]
            for i in range(1, robot.model.njoints)
            if robot.model.inertias[i].mass == 0
            and np.allclose(robot.model.inertias[i].inertia, 0)
        ]
        raise ModelError(
            f"{path}: the mass matrix is singular at the neutral configuration: "
            f"expected an <inertial> with mass and inertia for every moving link; "
            f"joints whose child link has none: {bare}"
        ) from None
