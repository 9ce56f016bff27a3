"""What a floating-base run did: stood or fell, feet, contacts, periodic part, yield.

:func:`contact_summary` reads a :class:`papc.sim.Log` of a controller with
contacts (``log.contact_frames`` not empty) and a floating base (``q`` starts
with the base position) and returns a :class:`ContactSummary`; ``papc run``
prints its :func:`summary_lines` and writes them to ``summary.txt``.

The push figures use the run's disturbance with the largest force (a
:class:`papc.Push`): its plateau is the samples at 99 % of its peak magnitude or
more; the displacement under it is the mean of the separated level's first
three coordinates (a position [m]: the CoM, a base or frame position) over the
plateau's last 30 % minus their mean over as long a window before the push
starts, projected on the force's direction; divided by the peak force it is
the yield per newton [m/N].
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .exceptions import ParameterError

__all__ = ["ContactSummary", "contact_summary", "summary_lines"]

FALL_FRACTION = 0.75
"""The base has fallen when its height drops below this fraction of its start."""


class ContactSummary(NamedTuple):
    """A floating-base run's figures (lengths [m], forces [N]).

    Attributes:
        fell: Whether the base height dropped below :data:`FALL_FRACTION` of its
            start.
        base_start: Base height at the first sample [m].
        base_lowest: Lowest base height [m].
        slip: Largest horizontal displacement of a contact frame from its
            first sample [m].
        lift: Largest rise of a contact frame above its first sample [m].
        samples: Number of samples.
        outside_cone: Samples with a contact force outside its friction cone.
        outside_foot: Samples with a centre of pressure outside its foot.
        push: The push's name (None without a disturbance force).
        push_window: ``(start, stop)`` of the push's force [s].
        level: The level measured below (None without a separated level).
        since: Start of the "before the push" window [s].
        periodic_rms_before: RMS of that level's periodic part against its
            command, from ``since`` to the push [m] (nan without a push or a
            level).
        periodic_rms_after: The same after the push.
        displacement: The separated level's shift along the push [m] (nan when
            it has no position coordinates or there is no push).
        per_newton: ``displacement`` per newton of the push's peak [m/N].
    """

    fell: bool
    base_start: float
    base_lowest: float
    slip: float
    lift: float
    samples: int
    outside_cone: int
    outside_foot: int
    push: str | None
    push_window: tuple[float, float]
    level: int | None
    since: float
    periodic_rms_before: float
    periodic_rms_after: float
    displacement: float
    per_newton: float


def contact_summary(
    log, level: int | None = None, since: float | None = None
) -> ContactSummary:
    """The figures of a floating-base run with contacts.

    Args:
        log: A :class:`papc.sim.Log` of a controller with contacts.
        level: The level whose periodic part and yield are measured (0-based,
            the contacts' level 0 included; default: the first separated one).
            A conventional run compared with a separated one passes the
            separated run's level: a conventional level's periodic part is its
            whole ``zbar``.
        since: Start of the "before the push" window [s] (default: the first
            sample where the separated law ran, else the first sample).

    Returns:
        Its :class:`ContactSummary`.

    Raises:
        ParameterError: If the log has no contacts or no samples, or ``level``
            is not one of its levels.
    """
    if not log.contact_frames or len(log) == 0:
        raise ParameterError(
            "contact_summary: expected a log of a controller with contacts and at "
            f"least one sample, got contact_frames={log.contact_frames!r} and "
            f"{len(log)} samples"
        )
    base = np.asarray(log.q)[:, 2]
    slip, lift = _feet(log)
    name, window, direction, peak, plateau = _push(log)
    before, after, disp = np.nan, np.nan, np.nan
    if level is None:
        level = next((i for i, s in enumerate(log.separated) if s), None)
    elif (
        isinstance(level, bool)
        or not isinstance(level, (int, np.integer))
        or not 0 <= level < len(log.level_slices)
    ):
        raise ParameterError(
            f"contact_summary: level: expected an index in "
            f"[0, {len(log.level_slices)}), got {level!r}"
        )
    if since is None:
        active = np.flatnonzero(np.asarray(log.separation_active, dtype=bool))
        since = float(log.t[active[0]] if len(active) else log.t[0])
    if level is not None and name is not None:
        before, after = _periodic_rms(log, level, window, since)
        disp = _displacement(log, level, window, direction, plateau)
    return ContactSummary(
        fell=bool(base.min() < FALL_FRACTION * base[0]),
        base_start=float(base[0]),
        base_lowest=float(base.min()),
        slip=slip,
        lift=lift,
        samples=len(log),
        outside_cone=int((~np.asarray(log.contacts_in_cone)).any(axis=1).sum()),
        outside_foot=int((~np.asarray(log.cop_inside)).any(axis=1).sum()),
        push=name,
        push_window=window,
        level=level,
        since=since,
        periodic_rms_before=before,
        periodic_rms_after=after,
        displacement=disp,
        per_newton=disp / peak if name is not None else np.nan,
    )


def _feet(log) -> tuple[float, float]:
    """Largest horizontal slip and lift of the contact frames [m].

    Level 0 holds the contacts' rows: per contact its position first.
    """
    a, _b = log.level_slices[0]
    x = np.asarray(log.x)
    slip = lift = 0.0
    row = a
    for kind in log.contact_kinds:
        p = x[:, row : row + 3] - x[0, row : row + 3]
        slip = max(slip, float(np.hypot(p[:, 0], p[:, 1]).max()))
        lift = max(lift, float(p[:, 2].max()))
        row += 6 if kind == "6d" else 3
    return slip, lift


def _push(log) -> tuple:
    """The strongest disturbance: name, window, direction, peak, plateau mask."""
    best, peak = None, 0.0
    for name, mag in log.force_magnitude.items():
        m = float(np.max(mag)) if len(mag) else 0.0
        if m > peak:
            best, peak = name, m
    if best is None:
        return None, (np.nan, np.nan), None, np.nan, None
    mag = np.asarray(log.force_magnitude[best])
    on = np.flatnonzero(mag > 0.0)
    t = np.asarray(log.t)
    window = (float(t[on[0]]), float(t[on[-1]]))
    plateau = mag >= 0.99 * peak
    force = np.asarray(log.forces[best])[np.argmax(mag)]
    return best, window, force / np.linalg.norm(force), peak, plateau


def _periodic_rms(
    log, level: int, window: tuple[float, float], since: float
) -> tuple[float, float]:
    """RMS of the level's periodic part against its command, before and after."""
    a, b = log.level_slices[level]
    err = np.asarray(log.periodic)[:, a:b] - np.asarray(log.periodic_command)[:, a:b]
    t = np.asarray(log.t)

    def rms(mask: np.ndarray) -> float:
        if not mask.any():
            return np.nan
        return float(np.sqrt(np.mean(np.sum(err[mask] ** 2, axis=1))))

    return rms((t >= since) & (t < window[0])), rms(t > window[1])


def _displacement(log, level, window, direction, plateau) -> float:
    """The level's position shift along the push [m], or nan without positions."""
    a, b = log.level_slices[level]
    if b - a < 3 or any(u != "m" for u in log.units[a : a + 3]):
        return np.nan
    t = np.asarray(log.t)
    idx = np.flatnonzero(plateau)
    last = idx[int(0.7 * len(idx)) :]
    span = t[idx[-1]] - t[idx[0]] if len(idx) > 1 else 0.0
    rest = (t < window[0]) & (t >= window[0] - max(span, log.sample_period))
    if not rest.any():
        return np.nan
    x = np.asarray(log.x)[:, a : a + 3]
    shift = x[last].mean(axis=0) - x[rest].mean(axis=0)
    return float(shift @ direction)


def summary_lines(s: ContactSummary) -> list[str]:
    """Human-readable lines of a :class:`ContactSummary` (lengths in mm)."""
    lines = [
        f"fell: {'yes' if s.fell else 'no'} (base from {s.base_start:.4f} m, lowest "
        f"{s.base_lowest:.4f} m; fallen below {FALL_FRACTION:g} of the start)",
        f"feet: largest slip {s.slip * 1e3:.2f} mm, lift {s.lift * 1e3:.2f} mm",
        f"contacts: a force outside its cone in {s.outside_cone} of {s.samples} "
        f"samples, a centre of pressure outside its foot in {s.outside_foot}",
    ]
    if s.push is None or s.level is None:
        return lines
    a, b = s.push_window
    lines.append(
        f"periodic part, RMS error to its command: {s.periodic_rms_before * 1e3:.3f}"
        f" mm before the push {s.push!r} ({a:g}-{b:g} s), "
        f"{s.periodic_rms_after * 1e3:.3f} mm after"
    )
    if np.isfinite(s.displacement):
        lines.append(
            f"under the push: {s.displacement * 1e3:.2f} mm along it, "
            f"{s.per_newton * 1e3:.3f} mm/N"
        )
    return lines
