"""The robot's memory a tick reads, handed to the compiled tick as one table.

Every tick reads eleven arrays that belong to the robot: its buffer array
(:mod:`papc.tick.inputs`), nine of Pinocchio's data (``data.oMf`` as one block,
``data.J``, ``data.dJ``, ``data.M``, ``data.nle``, ``data.Ag``, ``data.dAg``,
``data.com[0]``, ``data.tau``) and the model's body inertias
(``model.inertias`` as one (njoints, 10) block: mass, centre, rotational
inertia; read live, so that a payload set after a controller's construction
acts on its next tick). Passed one by one, each costs the compiled
call's entry about 0.15 us (numba unboxes every array argument); instead the
robot keeps their addresses and shapes in one int64 table
(:attr:`papc.robot.Robot.tick_memory`, rewritten whenever its ``data`` or
buffers are replaced) and :func:`arrays` rebuilds the arrays inside the
compiled code, without a copy.

The table's rows are :data:`ROWS`; each is ``[address, rows, cols, order]``
(order 0: C, 1: Fortran; a 1-D array has ``cols = 1``). An address of 0 means
"absent" (no placement block): the array is then empty.
"""

from __future__ import annotations

import numba
import numpy as np
from numba import types
from numba.extending import intrinsic

from .._jit import jit

__all__ = ["ROWS", "arrays", "memory_table", "write_row"]

ROWS = (
    "robot_buf",
    "oMf",
    "J",
    "dJ",
    "M",
    "nle",
    "Ag",
    "dAg",
    "com",
    "tau",
    "inertias",
)
"""The table's rows, in order: what :func:`arrays` returns."""

_C, _FORTRAN = 0, 1


@intrinsic
def _as_pointer(typingctx, address):  # pragma: no cover - compiled
    """An int64 address as a float64 pointer (for ``numba.carray``)."""
    sig = types.CPointer(types.float64)(types.int64)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(
            args[0], context.get_value_type(types.CPointer(types.float64))
        )

    return sig, codegen


@jit
def _vector(table, row):  # pragma: no cover - compiled
    return numba.carray(_as_pointer(table[row, 0]), (table[row, 1],))


@jit
def _c_matrix(table, row):  # pragma: no cover - compiled
    return numba.carray(_as_pointer(table[row, 0]), (table[row, 1], table[row, 2]))


@jit
def _f_matrix(table, row):  # pragma: no cover - compiled
    return numba.farray(_as_pointer(table[row, 0]), (table[row, 1], table[row, 2]))


@jit
def arrays(table):  # pragma: no cover - compiled
    """The arrays of :data:`ROWS` from their table (views, nothing copied).

    Pinocchio's matrices are column-major (Fortran order), the placement block
    row-major, like the inertia block.
    """
    return (
        _vector(table, 0),
        _c_matrix(table, 1),
        _f_matrix(table, 2),
        _f_matrix(table, 3),
        _f_matrix(table, 4),
        _vector(table, 5),
        _f_matrix(table, 6),
        _f_matrix(table, 7),
        _vector(table, 8),
        _vector(table, 9),
        _c_matrix(table, 10),
    )


_ORDERS = {
    "robot_buf": _C,
    "oMf": _C,
    "nle": _C,
    "com": _C,
    "tau": _C,
    "inertias": _C,
}


def write_row(table: np.ndarray, name: str, array: np.ndarray | None) -> None:
    """Write ``array``'s address and shape into its row of ``table``.

    Args:
        table: A table of :func:`memory_table`.
        name: One of :data:`ROWS`.
        array: A float64 array with the row's layout (C for ``robot_buf``,
            ``oMf``, ``nle``, ``com``, ``tau``, ``inertias``; Fortran for the
            matrices), or None for an absent placement or inertia block.

    Raises:
        ValueError: If the array is not float64 or not laid out as the row needs
            (a programming error: the robot hands over Pinocchio's own memory).
    """
    row = ROWS.index(name)
    if array is None:
        table[row] = (0, 0, 12, _C)
        return
    order = _ORDERS.get(name, _FORTRAN)
    flag = "C_CONTIGUOUS" if order == _C else "F_CONTIGUOUS"
    if array.dtype != np.float64 or not array.flags[flag] or array.ndim > 2:
        raise ValueError(
            f"tick memory {name!r}: expected a float64 array in "
            f"{'C' if order == _C else 'Fortran'} order of at most 2 dimensions, got "
            f"{array.dtype} {array.shape} strides {array.strides}"
        )
    rows, cols = (*array.shape, 1, 1)[:2]
    table[row] = (array.ctypes.data, rows, cols, order)


def memory_table() -> np.ndarray:
    """A new, empty table (every array absent)."""
    table = np.zeros((len(ROWS), 4), dtype=np.int64)
    table[:, 2] = 1
    return table
