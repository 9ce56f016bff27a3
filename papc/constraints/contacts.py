"""Contacts of a floating-base robot: constraints above every priority level.

A :class:`Contact` names a frame that stays fixed in the world (a foot flat on
the floor, 6-D; a point foot, 3-D). The controller stacks the contacts' rows
(the rows of the built-in :class:`~papc.tasks.FramePose` /
:class:`~papc.tasks.FramePosition` tasks of the contact frames) as a level 0
with zero gains and zero command, so that the projection gives

    Jc qdd + dJc v = 0                                          (C1)

exactly, and every task level acts in the contacts' null space (the projected
dynamics of Aghili 2005; Mistry & Righetti 2011).

The torques then come from :func:`contact_torques`: with ``b = M qdd + h``
(n,), the free flyer's 6 rows of the dynamics
``M qdd + h = S^T tau + Jc^T f`` give

    Jc_base^T f = b_base                                        (C2)

(``Jc_base`` the 6 base columns of the contacts' world-aligned frame
Jacobians, (nfc, 6)); ``f`` is its weighted minimum-norm solution, the one
that minimises ``sum |f_c|^2 + |m_c / L_c|^2`` over the contacts (force
``f_c``, moment ``m_c``; ``L_c`` half the smaller side of a 6-D contact's
foot, 1 m without a size): the internal forces between the contacts, which
(C2) does not determine, are set to zero in that metric. The weight makes a
moment as costly as the force that would move the centre of pressure to the
foot's edge; the plain minimum norm (``L = 1 m``) carries a G1's lateral sway
on ankle moments (a centre of pressure 0.2 m outside its foot) instead of
shifting the weight between the feet. Then

    tau = b - Jc^T f                                            (C3)

whose base rows are zero to round-off. ``f`` stacks per contact the force [N]
(and, 6-D, the moment [N m] about the frame's origin), world-aligned, acting
on the robot.

Each tick checks every contact's force against its friction cone
(``|f_t| <= mu f_n``, ``f_n >= 0``; the normal is a 6-D contact frame's z axis,
and the world's z axis, a flat floor, for a point contact) and, for a 6-D
contact, whether the centre of pressure (on the plane through the frame's
origin normal to its z axis) lies inside the foot's rectangle
``|p_x - c_x| <= lx / 2``, ``|p_y - c_y| <= ly / 2`` (``c`` the foot's centre
in the frame's x, y; the frame's origin by default). The
cones are reported, not enforced: a controller whose forces leave them warns
(:class:`~papc.exceptions.ContactWarning`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from .._checks import positive
from .._jit import jit
from ..exceptions import ModelError, ParameterError

if TYPE_CHECKING:
    from ..levels import Level
    from ..robot import Robot
    from ..tasks.base import Task

__all__ = [
    "CONTACT_KINDS",
    "Contact",
    "ContactSpec",
    "contact_level",
    "contact_torques",
    "resolve_contacts",
]

CONTACT_KINDS = {"6d": 6, "point": 3}
"""Contact kinds and their number of constraint rows."""


class Contact:
    """A frame held fixed in the world: a constraint above every level.

    Args:
        frame: URDF frame name (checked when the controller is built; an
            unknown name lists close matches).
        kind: ``"6d"`` (a flat foot: position and orientation, a force and a
            moment) or ``"point"`` (position only, a force).
        friction: Friction coefficient mu [-] of the cone ``|f_t| <= mu f_n``.
        size: Foot size ``(lx, ly)`` [m] along the frame's x and y axes, for
            the centre-of-pressure check of a 6-D contact (None: not checked).
        center: The foot rectangle's centre ``(cx, cy)`` [m] in the frame's x
            and y (default ``(0, 0)``, the frame's origin). An ankle frame sits
            behind its sole's centre: G1's sole spans -5 to +12 cm in x about
            ``left_ankle_roll_link``, i.e. ``size=(0.17, 0.05)``,
            ``center=(0.035, 0.0)``.

    Raises:
        ParameterError: If ``kind`` is unknown, ``friction`` is negative or not
            finite, ``size`` is not two positive lengths, or ``center`` is not
            two finite lengths (or is given without ``size``).
    """

    def __init__(
        self,
        frame: str,
        kind: str = "6d",
        friction: float = 0.7,
        size: Sequence[float] | None = None,
        center: Sequence[float] | None = None,
    ) -> None:
        if not isinstance(frame, str) or not frame:
            raise ParameterError(
                f"Contact: frame: expected a frame name, got {frame!r}"
            )
        if kind not in CONTACT_KINDS:
            raise ParameterError(
                f"Contact {frame!r}: kind: expected '6d' or 'point', got {kind!r}"
            )
        self.frame = frame
        self.kind = kind
        self.friction = positive(
            friction, f"Contact {frame!r}: friction", allow_zero=True
        )
        self.size = None if size is None else _foot_size(size, frame)
        if center is not None and self.size is None:
            raise ParameterError(
                f"Contact {frame!r}: center: expected a size with it (the foot's "
                f"rectangle), got center={center!r} and no size"
            )
        self.center = (0.0, 0.0) if center is None else _foot_center(center, frame)

    @property
    def dim(self) -> int:
        """Number of constraint rows (6 or 3)."""
        return CONTACT_KINDS[self.kind]

    def task(self) -> Task:
        """The built-in task whose rows are this contact's constraint rows."""
        from ..tasks import FramePose, FramePosition

        name = f"contact {self.frame}"
        if self.kind == "6d":
            return FramePose(self.frame, name=name)
        return FramePosition(self.frame, name=name)

    def __repr__(self) -> str:
        return (
            f"Contact({self.frame!r}, kind={self.kind!r}, friction={self.friction}, "
            f"size={self.size}, center={self.center})"
        )


def _foot_size(size: object, frame: str) -> tuple[float, float]:
    try:
        lx, ly = size  # type: ignore[misc]
    except (TypeError, ValueError) as exc:
        raise ParameterError(
            f"Contact {frame!r}: size: expected (lx, ly) [m], got {size!r}"
        ) from exc
    return (
        positive(lx, f"Contact {frame!r}: size lx"),
        positive(ly, f"Contact {frame!r}: size ly"),
    )


def _foot_center(center: object, frame: str) -> tuple[float, float]:
    try:
        cx, cy = center  # type: ignore[misc]
        out = (float(cx), float(cy))
    except (TypeError, ValueError) as exc:
        raise ParameterError(
            f"Contact {frame!r}: center: expected (cx, cy) [m], got {center!r}"
        ) from exc
    if not all(math.isfinite(c) for c in out) or any(
        isinstance(c, bool) for c in (cx, cy)
    ):
        raise ParameterError(
            f"Contact {frame!r}: center: expected two finite lengths [m], got "
            f"{center!r}"
        )
    return out


class ContactSpec(NamedTuple):
    """The contacts resolved for a controller's tick.

    Attributes:
        contacts: The contacts, in row order.
        tasks: Their tasks (bound), the rows of level 0.
        frame_ids: Pinocchio frame id per contact.
        kinds: Rows per contact (6 or 3).
        friction: mu per contact.
        size: ``(lx, ly)`` per contact [m] (inf: no CoP check).
        center: ``(cx, cy)`` per contact [m], the foot rectangle's centre.
    """

    contacts: tuple[Contact, ...]
    tasks: tuple[Task, ...]
    frame_ids: tuple[int, ...]
    kinds: np.ndarray
    friction: np.ndarray
    size: np.ndarray
    center: np.ndarray

    @property
    def weights(self) -> np.ndarray:
        """Per force component, its scale ``D`` (1 for a force, ``L`` a moment)."""
        out = []
        for k, (lx, ly) in zip(self.kinds, self.size, strict=True):
            L = 0.5 * min(lx, ly) if math.isfinite(lx) else 1.0
            out += [1.0, 1.0, 1.0] + ([L, L, L] if k == 6 else [])
        return np.array(out)

    @property
    def rows(self) -> int:
        """Number of constraint rows (and of contact-force components)."""
        return int(self.kinds.sum())


def resolve_contacts(robot: Robot, contacts: object) -> ContactSpec | None:
    """Check a controller's ``contacts`` against its robot.

    Args:
        robot: The robot.
        contacts: None, or a sequence of :class:`Contact`.

    Returns:
        The resolved contacts, or None without any.

    Raises:
        ParameterError: If an entry is not a :class:`Contact` or a frame is in
            two contacts.
        FrameNotFound: If a contact names a frame the robot does not have.
        ModelError: If the robot has contacts but no free-flyer root joint, or
            a floating base without contacts, or an actuator map.
    """
    items = () if contacts is None else tuple(contacts)
    for c in items:
        if not isinstance(c, Contact):
            raise ParameterError(
                f"contacts: expected papc.Contact objects, got {type(c).__name__}"
            )
    floating = not robot.is_fixed_base
    if not items:
        if floating:
            raise ModelError(
                f"{robot.name}: expected a fixed-base robot, got a floating base "
                "without contacts (pass contacts=[papc.Contact(frame), ...]: the "
                "free flyer is not actuated, only contacts can hold it)"
            )
        return None
    if not floating or robot.model.joints[1].shortname() != "JointModelFreeFlyer":
        raise ModelError(
            f"{robot.name}: contacts need a floating base with a free-flyer root "
            "joint, got a fixed-base robot (load_robot(..., floating_base=True))"
        )
    if robot.actuator_map is not None:
        raise ModelError(
            f"{robot.name}: expected no actuator map on a floating-base robot"
        )
    frames = [c.frame for c in items]
    for f in frames:
        if frames.count(f) > 1:
            raise ParameterError(f"contacts: frame {f!r} appears in two contacts")
    tasks = tuple(c.task() for c in items)
    ids = tuple(robot.frame_id(c.frame) for c in items)  # FrameNotFound
    for t in tasks:
        t.bind(robot)
    inf = math.inf
    return ContactSpec(
        contacts=items,
        tasks=tasks,
        frame_ids=ids,
        kinds=np.array([c.dim for c in items], dtype=np.int64),
        friction=np.array([c.friction for c in items]),
        size=np.array([c.size if c.size else (inf, inf) for c in items], float),
        center=np.array([c.center for c in items], float),
    )


def contact_level(spec: ContactSpec) -> Level:
    """Level 0 of a controller with contacts: their rows, zero gains and command."""
    from ..levels import Gains, Level

    return Level(list(spec.tasks), gains=Gains(0.0, 0.0), name="contacts")


@jit
def contact_torques(
    tau, frame_J, frames, meta, par, weight, Jc, forces, cop, flags
):  # pragma: no cover - compiled
    """Torques on the actuated joints and the contact forces, eq. (C2)-(C3).

    Args:
        tau: (n,) in: ``b = M qdd + h``; out: ``b - Jc^T f`` (base rows ~0).
        frame_J: (nf, 6, n) world-aligned frame Jacobians of the tick's frames.
        frames: (nf, 4, 4) their placements.
        meta: int (nc, 3) per contact: rows (6 or 3), frame index in
            ``frames``, first force component.
        par: (nc, 5) per contact: mu, lx, ly, cx, cy [m].
        weight: (nfc,) the metric's scales ``D`` (:attr:`ContactSpec.weights`).
        Jc: (nfc, n) out: the contacts' Jacobian.
        forces: (nfc,) out: ``f`` [N], [N m] (world-aligned, on the robot).
        cop: (nc, 2) out: centre of pressure in the contact frame [m] (0 for a
            point contact).
        flags: int (2, nc) out: in the friction cone; CoP inside the foot.

    Returns:
        True when a force left its cone or a CoP its foot.
    """
    n = tau.shape[0]
    for c in range(meta.shape[0]):
        rows, fi, o = meta[c, 0], meta[c, 1], meta[c, 2]
        for r in range(rows):
            for j in range(n):
                Jc[o + r, j] = frame_J[fi, r, j]
    nfc = Jc.shape[0]
    y = _min_norm(Jc, weight, tau)
    if y is None:  # fewer than 6 independent rows (e.g. one point contact)
        A = np.empty((6, nfc))
        for r in range(nfc):
            for j in range(6):
                A[j, r] = Jc[r, j] * weight[r]
        forces[:] = np.linalg.lstsq(A, tau[:6], rcond=1e-12)[0] * weight
    else:  # f = D A^T y, A = (Jc D)[:, :6]^T
        for r in range(nfc):
            s = 0.0
            for i in range(6):
                s += Jc[r, i] * y[i]
            forces[r] = weight[r] * weight[r] * s
    for r in range(nfc):  # tau -= Jc^T f
        f = forces[r]
        for j in range(n):
            tau[j] -= Jc[r, j] * f
    bad = False
    for c in range(meta.shape[0]):
        inside = _contact_checks(c, frames, meta, par, forces, cop, flags)
        bad = bad or not inside
    return bad


@jit
def _min_norm(Jc, weight, tau):  # pragma: no cover - compiled
    """``y = (A A^T)^-1 b`` by a 6x6 Cholesky; None when ``A A^T`` is not PD.

    ``A = (Jc D)[:, :6]^T`` (6, nfc), ``D = diag(weight)``, ``b = tau[:6]``: the
    minimum-norm solution of ``A g = b`` is ``g = A^T y``. Loops, no BLAS call:
    the matrices are 6 x 12 at most for two feet.
    """
    G = np.empty((6, 6))
    for i in range(6):
        for j in range(i + 1):
            s = 0.0
            for r in range(Jc.shape[0]):
                w = weight[r]
                s += Jc[r, i] * Jc[r, j] * (w * w)
            G[i, j] = s
    tr = 0.0
    for i in range(6):
        tr += G[i, i]
    L = np.zeros((6, 6))
    tol = 1e-12 * (tr + 1e-300)
    for i in range(6):
        for j in range(i + 1):
            s = G[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            if i == j:
                if s <= tol:
                    return None
                L[i, i] = math.sqrt(s)
            else:
                L[i, j] = s / L[j, j]
    y = np.empty(6)
    for i in range(6):  # L y = b
        s = tau[i]
        for k in range(i):
            s -= L[i, k] * y[k]
        y[i] = s / L[i, i]
    for i in range(5, -1, -1):  # L^T x = y
        s = y[i]
        for k in range(i + 1, 6):
            s -= L[k, i] * y[k]
        y[i] = s / L[i, i]
    return y


@jit
def _contact_checks(c, frames, meta, par, forces, cop, flags):  # pragma: no cover
    """Cone and CoP flags of contact ``c``; True when both hold."""
    rows, fi, o = meta[c, 0], meta[c, 1], meta[c, 2]
    if rows == 6:
        fl = _to_local(frames, fi, forces, o)
    else:  # a point foot's normal is the floor's: the world z axis
        fl = forces[o : o + 3]
    fn = fl[2]
    cone = fn >= 0.0 and math.hypot(fl[0], fl[1]) <= par[c, 0] * fn
    flags[0, c] = 1 if cone else 0
    inside = True
    cop[c, 0] = 0.0
    cop[c, 1] = 0.0
    if rows == 6:
        ml = _to_local(frames, fi, forces, o + 3)
        if fn > 0.0:
            cop[c, 0] = -ml[1] / fn
            cop[c, 1] = ml[0] / fn
            inside = abs(cop[c, 0] - par[c, 3]) <= 0.5 * par[c, 1] and (
                abs(cop[c, 1] - par[c, 4]) <= 0.5 * par[c, 2]
            )
        else:
            inside = False
    flags[1, c] = 1 if inside else 0
    return cone and inside


@jit
def _to_local(frames, fi, x, o):  # pragma: no cover - compiled
    """``R^T x[o:o+3]``: a world-aligned 3-vector in frame ``fi``'s axes."""
    out = np.zeros(3)
    for a in range(3):
        s = 0.0
        for b in range(3):
            s += frames[fi, b, a] * x[o + b]
        out[a] = s
    return out
