"""What a control tick returns: :class:`ControlResult` and :class:`LevelResult`."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np

from . import priority
from .tick.fused import ACTIVE as _ACTIVE
from .tick.fused import SATURATED as _SATURATED

if TYPE_CHECKING:
    from .tick.workspace import Workspace

__all__ = [
    "RESULT_FIELDS",
    "ControlResult",
    "LevelResult",
    "ResultBit",
    "ResultLayout",
    "WorkspaceView",
    "level_diagnostics",
    "result_spans",
    "snapshot",
]


@dataclass(frozen=True)
class LevelResult:
    """One level's quantities at a tick (arrays of the level's dimension).

    Attributes:
        name: Level label.
        separated: Whether the level separates periodic and aperiodic parts.
        x: Task values.
        zbar: Prioritized coordinates, eq. (31).
        zbar_dot: Their velocity, ``Gamma v`` (32).
        periodic: Periodic part of ``zbar`` (``zbar`` itself for a conventional
            level).
        aperiodic: Aperiodic part (zeros for a conventional level).
        periodic_command: Periodic (or the whole) command value.
        aperiodic_command: Aperiodic command value (zeros if none).
        zdd_ref: Commanded prioritized acceleration.
        diagnostics: Rank and conditioning of the level.
    """

    name: str
    separated: bool
    x: np.ndarray
    zbar: np.ndarray
    zbar_dot: np.ndarray
    periodic: np.ndarray
    aperiodic: np.ndarray
    periodic_command: np.ndarray
    aperiodic_command: np.ndarray
    zdd_ref: np.ndarray
    diagnostics: priority.LevelDiagnostics


class ResultLayout:
    """Where a :class:`ControlResult` finds its arrays in one copy of the tick.

    The result fields of the workspace (:data:`RESULT_FIELDS`) are contiguous,
    so a result is one copy of that span (floats) and of the ranks and solvers
    (ints). Built once per controller.

    Args:
        ws: The controller's workspace.
        names: The levels' names.
        separated: Per level, whether it is separated.
        slices: The levels' rows in the stacked task vector.
        damped: Whether the projection is damped.
        contacts: Whether the controller has contacts.
    """

    def __init__(
        self,
        ws: Workspace,
        names: tuple[str, ...],
        separated: tuple[bool, ...],
        slices: tuple[slice, ...],
        damped: bool,
        contacts: bool = False,
    ) -> None:
        self.contacts = contacts
        self.names, self.separated, self.slices = names, separated, slices
        self.dims = tuple(sl.stop - sl.start for sl in slices)
        self.damped = damped
        self.span = ws.span(RESULT_FIELDS[0], RESULT_FIELDS[-1])
        self.ispan = ws.span("rank", "bound_status")
        self.offsets = {
            name: (ws.offset(name) - self.span.start, ws[name].shape)
            for name in RESULT_FIELDS
        }
        self.ioffsets = {
            name: (ws.offset(name) - self.ispan.start, ws[name].shape)
            for name in ("rank", "solver", "joint_sat", "contact_flags", "bound_status")
        }
        self.bounded = ws["has_bounds"] != 0


RESULT_FIELDS = (
    "tau",
    "qdd",
    "tau_raw",
    "x",
    "zbar",
    "zbar_dot",
    "parts",
    "zdd_ref",
    "periodic_cmd",
    "aperiodic_cmd",
    "sigma_min",
    "sigma_max",
    "level_scale",
    "contact_forces",
    "contact_cop",
)
"""Workspace fields a result holds, in table order (contiguous)."""


_frombuffer = np.frombuffer


def _view(buf: np.ndarray, where: tuple[int, tuple[int, ...]]) -> np.ndarray:
    o, shape = where
    return buf[o : o + int(np.prod(shape))].reshape(shape)


class ControlResult:
    """The output of one control tick.

    Made by :meth:`Controller.step`, not by hand. It holds one copy of the
    tick's outputs; its arrays are read-only views of that copy (owned by the
    result, not overwritten by later ticks), and ``levels`` is built on first
    access.

    Attributes:
        t: Time [s].
        tau: Joint torques [N m] / forces [N] (control coordinates), after
            saturation.
        qdd: Joint accelerations the law asks for.
        tau_unsaturated: Torques before saturation.
        saturated: Whether any torque was clipped.
        separation_active: Whether the separated law ran (False during start-up).
        x, zbar, zbar_dot, periodic, aperiodic, zdd_ref: All levels stacked.
        periodic_command, aperiodic_command: The command values, levels stacked.
        levels: Per-level results.
        level_scale, joint_saturation, bounds_feasible: The joint bounds'
            effect (see :class:`papc.Controller`).
        contact_forces, contacts_in_cone, cop_inside: The contacts' forces and
            checks (None without contacts).
    """

    __slots__ = (
        "__dict__",
        "_floats",
        "_ints",
        "_layout",
        "saturated",
        "separation_active",
        "t",
    )

    def __init__(
        self,
        t: float,
        saturated: bool,
        separation_active: bool,
        floats: np.ndarray,
        ints: np.ndarray,
        layout: ResultLayout,
    ) -> None:
        self.t = t
        self.saturated = saturated
        self.separation_active = separation_active
        # read-only copies: arrays on immutable bytes (cheaper than a copy and a
        # writeable flag set afterwards: 1.0 against 1.3 us each here)
        self._floats = _frombuffer(floats.tobytes(), np.float64)
        self._ints = _frombuffer(ints.tobytes(), np.int64)
        self._layout = layout

    def _get(self, name: str) -> np.ndarray:
        return _view(self._floats, self._layout.offsets[name])

    tau = property(lambda self: self._get("tau"), doc="Joint torques [N m], [N].")
    qdd = property(lambda self: self._get("qdd"), doc="Joint accelerations.")
    tau_unsaturated = property(
        lambda self: self._get("tau_raw"), doc="Torques before saturation."
    )
    x = property(lambda self: self._get("x"), doc="Task values, levels stacked.")
    zbar = property(lambda self: self._get("zbar"), doc="Prioritized coordinates.")
    zbar_dot = property(lambda self: self._get("zbar_dot"), doc="``Gamma v``.")
    periodic = property(lambda self: self._get("parts")[0], doc="Periodic parts.")
    aperiodic = property(lambda self: self._get("parts")[2], doc="Aperiodic parts.")
    zdd_ref = property(lambda self: self._get("zdd_ref"), doc="Commanded ``zdd``.")
    periodic_command = property(
        lambda self: self._get("periodic_cmd")[0], doc="Periodic command values."
    )
    aperiodic_command = property(
        lambda self: self._get("aperiodic_cmd")[0], doc="Aperiodic command values."
    )

    @cached_property
    def diagnostics(self) -> tuple[priority.LevelDiagnostics, ...]:
        """Per-level rank diagnostics of the tick."""
        lay = self._layout
        return level_diagnostics(
            lay.dims,
            self._get("sigma_min"),
            self._get("sigma_max"),
            _view(self._ints, lay.ioffsets["rank"]),
            _view(self._ints, lay.ioffsets["solver"]),
            lay.damped,
        )

    @cached_property
    def levels(self) -> tuple[LevelResult, ...]:
        """Per-level results (built once, on first access)."""
        lay = self._layout
        diags = self.diagnostics
        return tuple(
            LevelResult(
                name=lay.names[i],
                separated=lay.separated[i],
                x=self.x[sl],
                zbar=self.zbar[sl],
                zbar_dot=self.zbar_dot[sl],
                periodic=self.periodic[sl],
                aperiodic=self.aperiodic[sl],
                periodic_command=self.periodic_command[sl],
                aperiodic_command=self.aperiodic_command[sl],
                zdd_ref=self.zdd_ref[sl],
                diagnostics=diags[i],
            )
            for i, sl in enumerate(lay.slices)
        )

    @property
    def level_scale(self) -> np.ndarray | None:
        """Scale factor per level, then of the null-space term (1: fully met).

        None for a controller without joint limits.
        """
        return self._get("level_scale") if self._layout.bounded else None

    @property
    def joint_saturation(self) -> np.ndarray | None:
        """Per joint, +1 / -1 where ``qdd`` sat on its upper / lower bound, else 0.

        None for a controller without joint limits.
        """
        if not self._layout.bounded:
            return None
        return _view(self._ints, self._layout.ioffsets["joint_sat"])

    @property
    def bounds_feasible(self) -> bool:
        """Whether the tick met every joint bound (True without limits)."""
        status = _view(self._ints, self._layout.ioffsets["bound_status"])
        return not int(status) & 2  # papc.constraints.sns.STATUS_INFEASIBLE

    @property
    def contact_forces(self) -> np.ndarray | None:
        """Contact forces [N] (and moments [N m] of 6-D contacts), stacked.

        World-aligned at each contact frame's origin, acting on the robot
        (:mod:`papc.constraints.contacts`); None without contacts.
        """
        return self._get("contact_forces") if self._layout.contacts else None

    @property
    def contacts_in_cone(self) -> np.ndarray | None:
        """Per contact, whether its force lies in its friction cone (bool)."""
        if not self._layout.contacts:
            return None
        return _view(self._ints, self._layout.ioffsets["contact_flags"])[0] != 0

    @property
    def cop_inside(self) -> np.ndarray | None:
        """Per contact, whether its centre of pressure lies inside its foot.

        True for point contacts and 6-D contacts without a size; None without
        contacts.
        """
        if not self._layout.contacts:
            return None
        return _view(self._ints, self._layout.ioffsets["contact_flags"])[1] != 0

    @property
    def rank_deficient(self) -> bool:
        """True if any level lost rank at this tick."""
        rank = _view(self._ints, self._layout.ioffsets["rank"])
        return bool((rank < np.asarray(self._layout.dims)).any())

    def __repr__(self) -> str:
        return (
            f"ControlResult(t={self.t!r}, tau={np.array2string(self.tau)}, "
            f"saturated={self.saturated}, "
            f"separation_active={self.separation_active})"
        )


def level_diagnostics(
    dims: tuple[int, ...],
    smin: np.ndarray,
    smax: np.ndarray,
    rank: np.ndarray,
    solver: np.ndarray,
    damped: bool,
) -> tuple[priority.LevelDiagnostics, ...]:
    """Per-level diagnostics from the tick's arrays (see :mod:`papc.tick.project`).

    Args:
        dims: Level dimensions.
        smin: Smallest singular value of each ``Jbar_i``.
        smax: Largest singular value of each ``Jbar_i``.
        rank: Rank of each ``Jbar_i``.
        solver: 0 (Cholesky) or 1 (SVD) per level.
        damped: Whether the projection is damped.
    """
    out = []
    for i, d in enumerate(dims):
        lo, hi = float(smin[i]), float(smax[i])
        out.append(
            priority.LevelDiagnostics(
                dim=d,
                rank=int(rank[i]),
                sigma_min=lo,
                sigma_max=hi,
                condition=hi / lo if lo > 0 else float("inf"),
                rank_deficient=bool(rank[i] < d),
                damped=damped,
                solver="cholesky" if solver[i] == 0 else "svd",
            )
        )
    return tuple(out)


def result_spans(ws: Workspace, layout: ResultLayout) -> tuple[np.ndarray, np.ndarray]:
    """The workspace's result spans as two views, for :func:`snapshot`.

    Made once by the controller (not kept in ``layout``, which every result
    holds: a result must not keep the workspace alive).
    """
    return ws.floats[layout.span], ws.ints[layout.ispan]


def snapshot(
    t: float, spans: tuple[np.ndarray, np.ndarray], layout: ResultLayout, code: int
) -> ControlResult:
    """A :class:`ControlResult` of the tick just made: one copy of its outputs.

    Args:
        t: Time of the tick [s].
        spans: The workspace's result spans (:func:`result_spans`).
        layout: Where the result's arrays are.
        code: The tick's result bits (:mod:`papc.tick.fused`).
    """
    return ControlResult(
        t, code & _SATURATED != 0, code & _ACTIVE != 0, spans[0], spans[1], layout
    )


class ResultBit:
    """A read-only bool attribute: one bit of the last tick's result code.

    Args:
        bit: The bit (:mod:`papc.tick.fused`'s result bits).
        doc: The attribute's docstring.
    """

    def __init__(self, bit: int, doc: str) -> None:
        self.bit = bit
        self.__doc__ = doc

    def __get__(self, obj: object, owner: type | None = None) -> bool:
        if obj is None:
            return self  # type: ignore[return-value]
        return bool(obj.last_code & self.bit)  # type: ignore[attr-defined]


class WorkspaceView:
    """A read-only attribute that is a view of a field of the controller's tick.

    The value is the last tick's, overwritten by the next one (copy it to keep
    it); do not write to it.

    Args:
        field: The workspace field (:data:`papc.tick.workspace.FIELDS`).
        row: A row of a 2-D field, or None for the whole field.
        doc: The attribute's docstring.
        bounded: The field exists only with joint limits (None without).
    """

    def __init__(
        self, field: str, row: int | None = None, *, doc: str, bounded: bool = False
    ) -> None:
        self.field, self.row, self.bounded = field, row, bounded
        self.__doc__ = doc + " A view of the tick's workspace."

    def __get__(self, obj: object, owner: type | None = None) -> np.ndarray | None:
        if obj is None:
            return self  # type: ignore[return-value]
        if self.bounded and obj.limits is None:  # type: ignore[attr-defined]
            return None
        view = obj.workspace[self.field]  # type: ignore[attr-defined]
        return view if self.row is None else view[self.row]
