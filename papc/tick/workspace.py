"""The tick's workspace, declared once by name.

Every buffer of the control tick is a field of one table, :data:`FIELDS`: a
name, a shape in terms of the stack's sizes (``m`` task rows, ``n`` joints,
``k`` levels, ...) and a kind (``"f"``: float64, in ``floats``; ``"i"``: int64, in
``ints``). :class:`Workspace` allocates both arrays once and gives the named NumPy
views the controller reads; the compiled stages read the same fields through
:data:`F` (an ``IntEnum`` made from the table, so ``F.zbar`` is a compile-time
constant) and the accessors :func:`vec`, :func:`mat`, :func:`cube`,
:func:`scalar`, :func:`ivec`, :func:`imat`.

The header of ``ints`` holds, per field, ``[offset, d0, d1, d2]`` (offset into
``floats`` or ``ints``; the shape with missing dimensions 1). Adding a buffer is one
line in :data:`FIELDS`.
"""

from __future__ import annotations

from collections.abc import Mapping
from enum import IntEnum
from typing import NamedTuple

import numpy as np

from .._jit import jit

__all__ = [
    "FIELDS",
    "F",
    "Field",
    "Workspace",
    "cube",
    "imat",
    "iscalar",
    "ivec",
    "mat",
    "scalar",
    "set_iscalar",
    "vec",
]


class Field(NamedTuple):
    """One buffer of the tick: its name, symbolic shape and kind."""

    name: str
    shape: tuple[str | int, ...]
    kind: str  # "f": float64 in floats, "i": int64 in ints
    doc: str


FIELDS: tuple[Field, ...] = (
    # the outputs a ControlResult copies: contiguous, in this order
    Field("tau", ("n",), "f", "torques after saturation [N m]"),
    Field("qdd", ("n",), "f", "joint accelerations"),
    Field("tau_raw", ("n",), "f", "torques before saturation [N m]"),
    Field("x", ("m",), "f", "task values, levels stacked"),
    Field("zbar", ("m",), "f", "prioritized coordinates, eq. (31)"),
    Field("zbar_dot", ("m",), "f", "Gamma v, eq. (32)"),
    Field("parts", (4, "m"), "f", "zp, zp_dot, za, za_dot"),
    Field("zdd_ref", ("m",), "f", "commanded prioritized accelerations"),
    Field("periodic_cmd", (3, "m"), "f", "periodic command value, vel., acc."),
    Field("aperiodic_cmd", (3, "m"), "f", "aperiodic command value, vel., acc."),
    Field("sigma_min", ("k",), "f", "smallest singular value per level"),
    Field("sigma_max", ("k",), "f", "largest singular value per level"),
    Field("level_scale", ("kb",), "f", "joint bounds: scale per level, then null"),
    Field("contact_forces", ("nfc",), "f", "contacts: forces [N], moments [N m]"),
    Field("contact_cop", ("ncon", 2), "f", "contacts: centre of pressure [m]"),
    # tasks
    Field("J", ("m", "n"), "f", "task Jacobians"),
    Field("Jd", ("m", "n"), "f", "their time derivatives [1/s]"),
    Field("frames", ("nf", 4, 4), "f", "placements of the tasks' frames"),
    Field("masks", ("nf", "mv"), "f", "per frame, the joints that move it"),
    Field("frame_J", ("nf", 6, "n"), "f", "frame Jacobians, world aligned"),
    Field("frame_dJ", ("nf", 6, "n"), "f", "their time derivatives"),
    Field("task_refs", ("ne", 9), "f", "per task entry, its reference"),
    Field("task_rows", ("ne", 9), "i", "per task entry, its plan row"),
    Field("frame_ids", ("nf",), "i", "Pinocchio ids of the tasks' frames"),
    Field("mass", (), "f", "total mass [kg] (centre-of-mass rows)"),
    Field("com_joints", ("nj", 4), "i", "CoM terms: parent, frame row, idx_v, nv"),
    Field("com_work", ("nj", 13), "f", "CoM terms: subtree sums, body velocity"),
    # projection and eq. (31)
    Field("level_offsets", ("k1",), "i", "row offsets of the levels"),
    Field("Gamma", ("m", "n"), "f", "[Jbar_1; ...; Jbar_k]"),
    Field("Gamma_pinv", ("n", "m"), "f", "Gamma^+ (damped when damping > 0)"),
    Field("Gamma_pinv_exact", ("n", "m"), "f", "exact pseudo-inverses"),
    Field("Gamma_dot_v", ("m",), "f", "dGamma/dt v"),
    Field("N", ("n", "n"), "f", "null space left by the levels, N_{k+1}"),
    Field("rank", ("k",), "i", "rank per level"),
    Field("solver", ("k",), "i", "CHOLESKY or SVD per level"),
    Field("joint_sat", ("nb",), "i", "joint bounds: +1/-1 where qdd is on one"),
    Field("torque_sat", ("nb",), "i", "joint bounds: +1/-1 where tau is on one"),
    Field("contact_flags", (2, "ncon"), "i", "contacts: in cone; CoP in foot"),
    Field("bound_status", (), "i", "joint bounds: SNS status bits of the tick"),
    Field("scratch", ("nscratch",), "f", "projection work array"),
    Field("x_prev", ("m",), "f", "task values of the previous tick"),
    Field("C_prev", ("m", "m"), "f", "J Gamma^+ of the previous tick, below diag."),
    Field("C", ("m", "m"), "f", "J Gamma^+ (work)"),
    Field("dz", ("m",), "f", "increments of eq. (31) (work)"),
    Field("damping2", (), "f", "squared damping lambda^2"),
    Field("rank_tol", (), "f", "relative rank tolerance"),
    Field("cond2_max", (), "f", "largest cond(A_i) of the Cholesky path"),
    Field("leak_dt", (), "f", "zbar_leak * dt"),
    Field("started", (), "i", "1 once the integral of eq. (31) started"),
    Field("hold_rows", ("m",), "i", "1: the periodic command holds the first x"),
    # commands
    Field("sinusoids", ("nc", 4), "f", "per sinusoid term: omega, phase, A, offset"),
    Field("sinusoid_rows", ("nc", 3), "i", "per term: buffer, row, first term"),
    # PASF
    Field("pasf_in", ("nxi",), "f", "[zbar_i; zbar_dot_i] of the separated levels"),
    Field("pasf_periodic", ("nxi",), "f", "their periodic parts"),
    Field("pasf_aperiodic", ("nxi",), "f", "their aperiodic parts"),
    Field("pasf_ring", ("nring",), "f", "the PASFs' delay lines"),
    Field("pasf_par", ("nsep", 3), "f", "per PASF: frac, p1, p2"),
    Field("pasf_period", ("nsep",), "f", "per PASF: period [s]"),
    Field("pasf_levels", ("nsep", 5), "i", "per PASF: level, input, size, ring, rows"),
    Field("pasf_state", ("nsep", 5), "i", "per PASF: slot, ticks, filled, pass, rows"),
    Field("pasf_pack", (3, "npack"), "i", "row, value slot, velocity slot"),
    Field("pasf_index", (3, "m"), "i", "per row: value slot, velocity slot, level"),
    Field("pasf_split", ("k",), "i", "per level: 1 when its PASF stepped"),
    Field("event_threshold", ("m",), "f", "aperiodic-event gate thresholds"),
    Field("pasf_gate", ("nsep", 2), "i", "per PASF: has a gate, in an event"),
    Field("separation_start", (), "f", "time the separated law starts [s]"),
    Field("has_start", (), "i", "1 when separation_start is set"),
    Field("dt", (), "f", "control period [s]"),
    # law and torque
    Field("gains", (5, "m"), "f", "kpp, kpv, kap, kav, feed-forward"),
    Field("impedance", (6, "m"), "f", "K, D, zeta: periodic, aperiodic [N/m..]"),
    Field("impedance_parts", (2, "k"), "i", "per level: periodic/aperiodic flags"),
    Field("uses_impedance", (), "i", "1 when a level has a robot impedance"),
    Field("Lambda_inv", ("m", "m"), "f", "Jbar_i M^-1 Jbar_i^T blocks [1/kg]"),
    Field("null_space", (3, "n"), "f", "null-space kp, kv, q_ref"),
    Field("posture_error", ("n",), "f", "q_ref (-) q when nq != nv"),
    Field("manifold", (), "i", "1 when nq != nv (posture_error is given)"),
    Field("take_qref", (), "i", "1: the posture takes q_ref at the first tick"),
    Field("torque_limit", ("n",), "f", "per-joint torque limits [N m]"),
    Field("has_limit", (), "i", "1 when torque_limit applies"),
    # joint bounds (papc.constraints), sized 0 without limits
    Field("a_null", ("n",), "f", "null-space acceleration before projection"),
    Field("has_bounds", (), "i", "1 when joint bounds act in the stack"),
    Field("torque_bounds", (), "i", "1 when torque bounds take part"),
    Field("bound_c", (), "f", "position update coefficient of the viability box"),
    Field("bound_q_index", ("nb",), "i", "position index per coordinate (-1: none)"),
    Field("bound_q_min", ("nb",), "f", "lower position bounds"),
    Field("bound_q_max", ("nb",), "f", "upper position bounds"),
    Field("bound_v_max", ("nb",), "f", "velocity limits"),
    Field("bound_a_max", ("nb",), "f", "braking decelerations"),
    Field("bound_a_box", ("nb",), "f", "acceleration limits"),
    Field("bound_tau_lo", ("nb",), "f", "lower torque bounds"),
    Field("bound_tau_hi", ("nb",), "f", "upper torque bounds"),
    Field("acc_lo", ("nb",), "f", "lower joint acceleration bounds of the tick"),
    Field("acc_hi", ("nb",), "f", "upper joint acceleration bounds of the tick"),
    Field("sns_work", ("nsw",), "f", "SNS work array"),
    Field("sns_iwork", ("nsiw",), "i", "SNS int work array"),
    # contacts (papc.constraints.contacts), sized 0 without contacts
    Field("has_contacts", (), "i", "1 when contacts hold the floating base"),
    Field("contact_meta", ("ncon", 3), "i", "per contact: rows, frame, first row"),
    Field("contact_par", ("ncon", 5), "f", "per contact: mu, lx, ly, cx, cy [m]"),
    Field("contact_J", ("nfc", "n"), "f", "contacts' world-aligned Jacobian"),
    Field("contact_weight", ("nfc",), "f", "contacts: force metric scales"),
    # robot
    Field("nq", (), "i", "configuration size, control coordinates"),
    Field("nv", (), "i", "velocity size, control coordinates"),
    Field("mq", (), "i", "the model's configuration size"),
    Field("mv", (), "i", "the model's velocity size"),
    Field("mapped", (), "i", "1 when the robot has an actuator map"),
    Field("block", (), "i", "1 when placements are read in Pinocchio's memory"),
    Field("uses_com", (), "i", "1 when a task needs the centroidal map"),
    Field("com_compiled", (), "i", "1 when the tick computes the CoM terms itself"),
    Field("uses_mass", (), "i", "1 when a stage needs M, h (else tau by one rnea)"),
    Field("qdd_model", ("mv",), "f", "qdd in the model's coordinates (for rnea)"),
)
"""The table: one line per buffer."""

F = IntEnum("F", [f.name for f in FIELDS], start=0)
"""Field indices by name (``F.zbar``), constants in compiled code."""

_HEADER = 4 * len(FIELDS)


class Workspace:
    """The two arrays ``floats`` (float64) and ``ints`` (int64) and their named views.

    Args:
        sizes: The symbolic sizes of :data:`FIELDS` (``m``, ``n``, ``k``, ...).

    Raises:
        KeyError: If a size the table uses is missing (a programming error).
    """

    def __init__(self, sizes: Mapping[str, int]) -> None:
        shapes = [
            tuple(int(sizes[d]) if isinstance(d, str) else d for d in f.shape)
            for f in FIELDS
        ]
        counts = [int(np.prod(s)) for s in shapes]
        n_f = sum(c for c, f in zip(counts, FIELDS, strict=True) if f.kind == "f")
        n_i = sum(c for c, f in zip(counts, FIELDS, strict=True) if f.kind == "i")
        self.floats = np.zeros(n_f)
        self.ints = np.zeros(_HEADER + n_i, dtype=np.int64)
        self._views: dict[str, np.ndarray] = {}
        o_f, o_i = 0, _HEADER
        for j, (f, shape, count) in enumerate(zip(FIELDS, shapes, counts, strict=True)):
            dims = (*shape, 1, 1, 1)[:3]
            if f.kind == "f":
                view, off = self.floats[o_f : o_f + count], o_f
                o_f += count
            else:
                view, off = self.ints[o_i : o_i + count], o_i
                o_i += count
            self.ints[4 * j : 4 * j + 4] = (off, *dims)
            self._views[f.name] = view.reshape(shape)

    def __getitem__(self, name: str) -> np.ndarray:
        """The view of field ``name`` (0-d for a scalar: read ``ws[name][()]``)."""
        return self._views[name]

    def offset(self, name: str) -> int:
        """Offset of field ``name`` in its array (``floats`` or ``ints``)."""
        return int(self.ints[4 * int(F[name])])

    def span(self, first: str, last: str) -> slice:
        """The slice of one array from field ``first`` to the end of ``last``.

        The fields between them in :data:`FIELDS` of the same kind are inside.
        """
        end = self.offset(last) + self._views[last].size
        return slice(self.offset(first), end)

    def set(self, name: str, value: object) -> None:
        """Write ``value`` into field ``name`` (broadcast like NumPy)."""
        self._views[name][...] = value


@jit
def vec(floats, ints, f):  # pragma: no cover - compiled
    """1-D float field ``f``."""
    o = ints[4 * f]
    return floats[o : o + ints[4 * f + 1]]


@jit
def mat(floats, ints, f):  # pragma: no cover - compiled
    """2-D float field ``f``."""
    o = ints[4 * f]
    r = ints[4 * f + 1]
    c = ints[4 * f + 2]
    return floats[o : o + r * c].reshape((r, c))


@jit
def cube(floats, ints, f):  # pragma: no cover - compiled
    """3-D float field ``f``."""
    o = ints[4 * f]
    a = ints[4 * f + 1]
    b = ints[4 * f + 2]
    c = ints[4 * f + 3]
    return floats[o : o + a * b * c].reshape((a, b, c))


@jit
def scalar(floats, ints, f):  # pragma: no cover - compiled
    """Float scalar field ``f``."""
    return floats[ints[4 * f]]


@jit
def ivec(ints, f):  # pragma: no cover - compiled
    """1-D int field ``f``."""
    o = ints[4 * f]
    return ints[o : o + ints[4 * f + 1]]


@jit
def imat(ints, f):  # pragma: no cover - compiled
    """2-D int field ``f``."""
    o = ints[4 * f]
    r = ints[4 * f + 1]
    c = ints[4 * f + 2]
    return ints[o : o + r * c].reshape((r, c))


@jit
def iscalar(ints, f):  # pragma: no cover - compiled
    """Int scalar field ``f``."""
    return ints[ints[4 * f]]


@jit
def set_iscalar(ints, f, value):  # pragma: no cover - compiled
    """Write int scalar field ``f``."""
    ints[ints[4 * f]] = value
