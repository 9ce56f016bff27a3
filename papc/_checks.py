"""Input checks shared by every module: shapes, finiteness, ranges.

Each check raises a :class:`~papc.exceptions.PapcError` subclass whose message
names the argument and says what was expected and what was given.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Sequence

import numpy as np

from .exceptions import BudgetError, NonFiniteError, ParameterError, ShapeError

#: Environment variable that sets the memory budget (bytes, or with a suffix
#: k, M, G, T: powers of 1024).
BUDGET_ENV = "PAPC_MEMORY_BUDGET"
_UNITS = {"": 1, "k": 1024, "m": 1024**2, "g": 1024**3, "t": 1024**4}


def as_vector(value: object, size: int | None, name: str) -> np.ndarray:
    """Return ``value`` as a finite float64 vector of length ``size``.

    Args:
        value: Anything ``numpy.asarray`` accepts.
        size: Expected length, or None for any length.
        name: Argument name used in error messages.

    Raises:
        ShapeError: If the value is not 1-D of the expected length.
        NonFiniteError: If it holds NaN or infinity.
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ShapeError(
            f"{name}: expected a vector of numbers, got {type(value).__name__}"
        ) from exc
    if arr.ndim != 1 or (size is not None and arr.shape[0] != size):
        want = f"({size},)" if size is not None else "(n,)"
        raise ShapeError(f"{name}: expected shape {want}, got {arr.shape}")
    # for the short vectors of a control tick a Python scan is 4x cheaper than
    # np.isfinite (0.3 against 1.4 us for 7 entries)
    if not (
        all(map(math.isfinite, arr.tolist()))
        if arr.shape[0] <= 64
        else np.all(np.isfinite(arr))
    ):
        raise NonFiniteError(f"{name}: expected finite values, got {arr.tolist()}")
    return arr


def as_matrix(
    value: object, shape: tuple[int | None, int | None], name: str
) -> np.ndarray:
    """Return ``value`` as a finite float64 matrix of the given shape.

    Args:
        value: Anything ``numpy.asarray`` accepts.
        shape: Expected (rows, cols); None in a place accepts any size.
        name: Argument name used in error messages.

    Raises:
        ShapeError: If the value is not 2-D of the expected shape.
        NonFiniteError: If it holds NaN or infinity.
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ShapeError(
            f"{name}: expected a matrix of numbers, got {type(value).__name__}"
        ) from exc
    ok = arr.ndim == 2 and all(
        want is None or got == want for want, got in zip(shape, arr.shape, strict=True)
    )
    if not ok:
        want = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ")"
        raise ShapeError(f"{name}: expected shape {want}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise NonFiniteError(f"{name}: expected finite values")
    return arr


def positive(value: object, name: str, *, allow_zero: bool = False) -> float:
    """Return ``value`` as a finite float that is > 0 (or >= 0 with ``allow_zero``).

    Raises:
        ParameterError: If it is not a real number, not finite or out of range.
    """
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        raise ParameterError(
            f"{name}: expected a number, got {type(value).__name__} {value!r}"
        ) from exc
    if isinstance(value, bool):
        raise ParameterError(f"{name}: expected a number, got bool {value!r}")
    if not math.isfinite(x) or x < 0 or (x == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ParameterError(f"{name}: expected a finite number {bound}, got {value!r}")
    return x


def gain_vector(
    value: object, size: int, name: str, *, what: str = "gains", strict: bool = False
) -> np.ndarray:
    """Return a gain as a vector of ``size`` finite, non-negative entries.

    Args:
        value: A scalar (applied to every coordinate) or a sequence of ``size``.
        size: Number of task coordinates.
        name: Argument name used in error messages.
        what: What the values are, for messages (e.g. ``"limits"``).
        strict: Require entries > 0 instead of >= 0.

    Raises:
        ShapeError: If a sequence has the wrong length or is not numeric.
        NonFiniteError: If an entry is NaN or infinite.
        ParameterError: If an entry is negative (or zero with ``strict``).
    """
    if isinstance(value, bool):
        raise ParameterError(
            f"{name}: expected a number or {size} numbers, got {value!r}"
        )
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ShapeError(
            f"{name}: expected a number or a vector of {size} numbers, got {value!r}"
        ) from exc
    if arr.ndim == 0:
        arr = np.full(size, float(arr))
    arr = as_vector(arr, size, name)
    if np.any(arr <= 0) if strict else np.any(arr < 0):
        bound = "> 0" if strict else ">= 0"
        raise ParameterError(f"{name}: expected {what} {bound}, got {arr.tolist()}")
    return arr


def names(value: Sequence[str] | str, name: str) -> tuple[str, ...]:
    """Return a tuple of strings, accepting one string as a one-element tuple.

    Raises:
        ParameterError: If an entry is not a string.
    """
    if isinstance(value, str):
        return (value,)
    out = tuple(value)
    for item in out:
        if not isinstance(item, str):
            raise ParameterError(f"{name}: expected names (str), got {item!r}")
    return out


def warn_user(message: str, category: type[Warning]) -> None:
    """Emit a warning attributed to the first caller outside papc.

    Warnings raised deep in a tick (rank loss, saturation) then point at the
    user's line, whichever entry point (``step``, ``compute``, a simulator) led
    there.
    """
    import os
    import sys
    import warnings

    pkg = os.path.dirname(os.path.abspath(__file__))
    level = 2  # stacklevel 2 is the caller of this function
    frame = sys._getframe(1)
    while frame is not None and os.path.abspath(frame.f_code.co_filename).startswith(
        pkg
    ):
        frame = frame.f_back
        level += 1
    warnings.warn(message, category, stacklevel=level)


def is_float_vector(x: object) -> bool:
    """Whether ``x`` is a writable, contiguous 1-D float64 NumPy array.

    The compiled tick's type for ``q`` and ``v``: anything else needs a
    conversion (a read-only or strided array is another numba type).
    """
    return (
        type(x) is np.ndarray
        and x.dtype == np.float64
        and x.ndim == 1
        and x.flags.c_contiguous
        and x.flags.writeable
    )


def format_bytes(nbytes: float) -> str:
    """``1.5 GiB``-style text for a byte count (any float, also inf)."""
    if not math.isfinite(nbytes):
        return f"{nbytes} bytes"
    for unit, size in (("TiB", 1024**4), ("GiB", 1024**3), ("MiB", 1024**2)):
        if abs(nbytes) >= size:
            return f"{nbytes / size:.3g} {unit}"
    return f"{nbytes:.0f} bytes" if abs(nbytes) < 1024 else f"{nbytes / 1024:.3g} KiB"


def memory_budget() -> tuple[float, str]:
    """The memory budget [bytes] and where it comes from.

    ``PAPC_MEMORY_BUDGET`` (e.g. ``"8G"``, ``"500M"``, ``"2e9"``) if set, else half
    of this machine's physical memory (8 GiB where that cannot be read).

    Raises:
        ParameterError: If ``PAPC_MEMORY_BUDGET`` is not a size.
    """
    text = os.environ.get(BUDGET_ENV, "").strip()
    if text:
        match = re.fullmatch(r"([0-9.eE+-]+)\s*([kKmMgGtT]?)(?:i?[bB])?", text)
        try:
            value = float(match[1]) * _UNITS[match[2].lower()] if match else math.nan
        except ValueError:
            value = math.nan
        if not (math.isfinite(value) and value > 0):
            raise ParameterError(
                f"{BUDGET_ENV}: expected a size in bytes such as 8G, 500M or 2e9, "
                f"got {text!r}"
            )
        return value, f"{BUDGET_ENV}={text}"
    try:
        total = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, OSError, ValueError):  # pragma: no cover - not POSIX
        total = 0
    if total <= 0:  # pragma: no cover - not POSIX
        return 8.0 * 1024**3, "the default"
    return 0.5 * total, "half of this machine's memory"


def check_budget(nbytes: float, what: str, how_to_raise: str) -> None:
    """Refuse a request whose memory need exceeds the budget, before allocating.

    Args:
        nbytes: Estimated need [bytes] (a float: products of huge counts do not
            overflow; NaN or inf count as too large).
        what: What needs it, with the figures it is made of (e.g. ``"log: 1e12
            samples x 40 columns of float64"``).
        how_to_raise: What the user can change to need less (e.g. ``"raise
            record_every or shorten t1 - t0"``).

    Raises:
        BudgetError: If ``nbytes`` is above :func:`memory_budget`; the message
            gives both figures, ``how_to_raise`` and the variable that raises the
            budget.
    """
    limit, source = memory_budget()
    if nbytes <= limit:
        return
    raise BudgetError(
        f"{what}: needs {format_bytes(nbytes)}, expected at most the memory budget "
        f"of {format_bytes(limit)} ({source}); {how_to_raise}, or raise the budget "
        f"with {BUDGET_ENV} (e.g. {BUDGET_ENV}=64G)"
    )
