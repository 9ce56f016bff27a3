"""The ``papc`` command: run scenarios, the paper's experiment, and checks.

Subcommands:

- ``papc demo``: the paper's experiment (both methods), figures, logs, summary.
- ``papc run SCENARIO``: simulate a scenario file (or a bundled scenario) and
  write its log, figures and, optionally, an HTML animation or a live view.
- ``papc bode``: the PASF Bode plot (the paper's Fig. 2) for a period and rho.
- ``papc stability``: the stability checks of a scenario's separated levels, or
  of gains given on the command line; with ``--map``, the exact test over a 2-D
  gain grid on Dask, drawn as a map.
- ``papc sweep SCENARIO --set PATH=SPEC ...``: a scenario over a grid (or random
  samples) of its fields, each point a Dask task (a local cluster, or
  ``--scheduler ADDRESS``), streamed to ``results.csv`` with resume.
- ``papc frames ROBOT``: the joints and frames of a robot, to write tasks with.

Exit status: 0 on success, 1 on an error (one line on stderr,
``papc: error: <message>``), 2 on a usage error, 130 when interrupted, 143 on
SIGTERM.

Outputs: a run writes into a fresh folder (``papc_out/<name>``, then
``<name>-2``, ...); ``--out DIR`` must be new or empty unless ``--overwrite``,
which replaces it as a whole once the new run is complete. Every file is written
to a temporary name and renamed, so an interrupt or an error (a full disk)
leaves earlier files intact and no half-written file.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import threading
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .exceptions import PapcError, PapcWarning

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["build_parser", "log_summary", "main"]

_PROG = "papc"
#: ``papc demo``'s default output folder (then ``demo-2``, ``demo-3``, ...).
_DEMO_OUT = Path("papc_out") / "demo"


# --------------------------------------------------------------------------- #
# small helpers
# --------------------------------------------------------------------------- #
def _say(args: argparse.Namespace, *lines: str) -> None:
    """Print unless --quiet."""
    if not getattr(args, "quiet", False):
        for line in lines:
            print(line)


def _one_line(text: str) -> str:
    return " ".join(part.strip() for part in str(text).splitlines() if part.strip())


def _os_message(exc: OSError) -> str:
    what = exc.strerror or str(exc)
    name = exc.filename
    return f"{name}: {what}" if name else what


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """Print papc's warnings as one line, others the usual way."""
    if issubclass(category, PapcWarning):
        print(f"{_PROG}: warning: {_one_line(str(message))}", file=sys.stderr)
    else:
        sys.stderr.write(
            warnings.formatwarning(message, category, filename, lineno, line)
        )


def _progress(args: argparse.Namespace) -> bool | None:
    """None (a bar only on a terminal) unless --quiet."""
    return False if getattr(args, "quiet", False) else None


def _floats(text: str) -> list[float]:
    """Parse "400" or "400,400,100" into floats (argparse type).

    Every comma-separated item must be a number: ``"1,,2"`` and ``"1,"`` are
    refused, not read as ``[1, 2]`` and ``[1]``.
    """
    items = text.replace(" ", "").split(",")
    try:
        values = [float(x) for x in items]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a number or comma-separated numbers, got {text!r}"
        ) from None
    return values


def _folder(text: str) -> str:
    """An output folder argument: not empty (argparse type)."""
    if not text.strip():
        raise argparse.ArgumentTypeError(f"expected a folder, got {text!r}")
    return text


def _file(text: str) -> str:
    """An output file argument: not empty (argparse type)."""
    if not text.strip():
        raise argparse.ArgumentTypeError(f"expected a file name, got {text!r}")
    return text


def _unit_groups(err: np.ndarray, units: Sequence[str]) -> str:
    """``"1.2e-04 m, 3.0e-03 rad"``: the norm of the errors of each unit."""
    parts = []
    for unit in dict.fromkeys(units):
        cols = [i for i, u in enumerate(units) if u == unit]
        parts.append(f"{float(np.linalg.norm(err[..., cols])):.3g} {unit}")
    return ", ".join(parts)


def _rms_groups(err: np.ndarray, units: Sequence[str]) -> str:
    """RMS over time of the error norm, per unit."""
    parts = []
    for unit in dict.fromkeys(units):
        cols = [i for i, u in enumerate(units) if u == unit]
        sq = np.sum(err[:, cols] ** 2, axis=1)
        parts.append(f"{float(np.sqrt(np.mean(sq))):.3g} {unit}")
    return ", ".join(parts)


def log_summary(log: Any) -> list[str]:
    """Lines summarizing a simulation log: final and RMS task errors per level.

    The error is ``command - x`` (the sum of the periodic and aperiodic
    commands minus the task value); for a separated level also the RMS error of
    the periodic part ``periodic_command - zbar_p``. Norms are taken per unit
    (metres and radians are not added).

    Args:
        log: A :class:`papc.sim.Log` (or an object with the same attributes).

    Returns:
        Human-readable lines.
    """
    lines: list[str] = []
    t = np.asarray(log.t)
    if t.size == 0:
        return ["no samples recorded"]
    x = np.asarray(log.x)
    cmd = np.asarray(log.periodic_command) + np.asarray(log.aperiodic_command)
    err = cmd - x
    units = list(getattr(log, "units", ()) or [""] * x.shape[1])
    names = list(getattr(log, "level_names", ()))
    separated = list(getattr(log, "separated", ()))
    lines.append(f"{len(t)} samples, t = {t[0]:g} .. {t[-1]:g} s")
    for i, (a, b) in enumerate(getattr(log, "level_slices", ())):
        name = names[i] if i < len(names) else f"level {i + 1}"
        sep = bool(separated[i]) if i < len(separated) else False
        u = units[a:b]
        e = err[:, a:b]
        line = (
            f"level {i + 1} {name!r} ({'separated' if sep else 'conventional'}): "
            f"final error {_unit_groups(e[-1], u)}; RMS {_rms_groups(e, u)}"
        )
        if sep:
            ep = (
                np.asarray(log.periodic_command)[:, a:b]
                - np.asarray(log.periodic)[:, a:b]
            )
            line += f"; periodic-part RMS {_rms_groups(ep, u)}"
        lines.append(line)
    sat = np.asarray(getattr(log, "saturated", np.zeros(0)), dtype=bool)
    if sat.any():
        lines.append(f"torque saturated in {int(sat.sum())} of {sat.size} samples")
    rank = np.asarray(getattr(log, "rank_deficient", np.zeros(0)), dtype=bool)
    if rank.any():
        per = rank.reshape(len(t), -1).sum(axis=0)
        lost = ", ".join(f"level {i + 1}: {int(n)}" for i, n in enumerate(per) if n)
        lines.append(f"rank lost in samples ({lost})")
    lines.extend(_bound_lines(log, names))
    lim = getattr(log, "limit_violations", {}) or {}
    if lim.get("position_ticks") or lim.get("velocity_ticks"):
        lines.append(
            f"joint limits exceeded: position {lim.get('position_ticks', 0)} steps, "
            f"velocity {lim.get('velocity_ticks', 0)} steps"
        )
    return lines


def _bound_lines(log: Any, names: Sequence[str]) -> list[str]:
    """Lines on the joint bounds: each scaled level (how long, how far).

    Also one line for the samples whose bounds could not all be met.
    """
    if not getattr(log, "bounded", False):
        return []
    scale = np.asarray(log.level_scale)
    episodes = log.scaled_episodes()
    lines = []
    for i in range(scale.shape[1]):
        mine = [(t0, d) for lv, t0, d in episodes if lv == i]
        if not mine:
            continue
        what = (
            "null-space term"
            if i == len(names)
            else f"level {i + 1} {names[i] if i < len(names) else ''!r}"
        )
        t0, longest = max(mine, key=lambda e: e[1])
        lines.append(
            f"joint bounds: {what} scaled for {sum(d for _, d in mine):.3g} s in "
            f"{len(mine)} episode(s) (longest {longest:.3g} s from t = {t0:g} s), "
            f"lowest scale {scale[:, i].min():.3g}"
        )
    bad = ~np.asarray(log.bounds_feasible, dtype=bool)
    if bad.any():
        lines.append(
            f"joint bounds could not all be met in {int(bad.sum())} of {bad.size} "
            "samples"
        )
    return lines


# --------------------------------------------------------------------------- #
# subcommands
# --------------------------------------------------------------------------- #
def _cmd_demo(args: argparse.Namespace) -> int:
    from ._io import fresh_folder
    from .experiment import run_experiment

    if args.out is not None:
        out = Path(args.out)
    elif args.overwrite:
        out = _DEMO_OUT
    else:
        out = fresh_folder(_DEMO_OUT)  # papc_out/demo, then demo-2, ...
    _say(
        args,
        f"running the paper's experiment ({'quick' if args.quick else 'full'}) "
        f"into {out}/ ...",
    )
    # a bar per method on a terminal, a line per 10 % otherwise
    summary = run_experiment(
        out, quick=args.quick, progress=not args.quiet, overwrite=args.overwrite
    )
    methods = summary.get("methods", {}) if isinstance(summary, dict) else {}
    files: list[str] = []
    if isinstance(summary, dict):
        files.extend(str(f) for f in summary.get("files", []) or [])
    for name, info in methods.items():
        if isinstance(info, dict):
            files.extend(str(f) for f in (info.get("files") or []))
        realized = info.get("tasks_realized") if isinstance(info, dict) else None
        total = info.get("tasks_evaluated") if isinstance(info, dict) else None
        of = f" of {total}" if total is not None else ""
        print(f"{name}: {realized if realized is not None else '?'}{of} tasks realized")
        if not args.quiet and isinstance(info, dict):
            for task in info.get("tasks", []) or []:
                if not isinstance(task, dict):
                    continue
                mark = "x" if task.get("realized") else " "
                measured = task.get("measured")
                num = f" ({measured:.3g})" if isinstance(measured, float) else ""
                note = f" - {task['note']}" if task.get("note") else ""
                print(f"  [{mark}] {task.get('task', '?')}{num}{note}")
    if files:
        _say(args, "wrote:", *(f"  {f}" for f in dict.fromkeys(files)))
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    from ._io import RunFolder, write_text
    from .scenario import load_scenario

    # meshes only when something will draw the robot (they take a while to load)
    geometry = bool(args.html or args.live)
    kw = {"duration": args.duration, "engine": args.engine}
    scn = load_scenario(args.scenario, geometry=geometry, **kw)
    if scn.output.html and not geometry:
        scn = load_scenario(args.scenario, geometry=True, **kw)
    if args.out is not None:  # the user's folder: new, empty or --overwrite
        folder = RunFolder(args.out, overwrite=args.overwrite)
    else:  # the scenario's default: a fresh folder unless --overwrite
        default = scn.output.dir or Path("papc_out") / scn.name
        folder = RunFolder(default, overwrite=args.overwrite, fresh=not args.overwrite)
    _say(args, scn.describe())
    # the folder is staged before simulating: an unwritable one fails now
    with folder as run:
        log = scn.run(progress=_progress(args))
        lines = log_summary(log) + _contact_lines(log)
        if args.conventional:
            lines += _conventional_lines(scn, log, args)
        names = _write_run(run, scn, log, args)
        write_text(run.path("summary.txt"), "\n".join(lines) + "\n")
        names.append("summary.txt")
    _say(args, *lines)
    _say(args, "wrote:", *(f"  {folder.final / n}" for n in names))
    if args.live:
        _live(scn.robot, log, args, _push_frames(scn))
    return 0


def _contact_lines(log: Any) -> list[str]:
    """A floating-base run's lines (:mod:`papc.floating`); none without contacts."""
    if not getattr(log, "contact_frames", ()) or len(log) == 0:
        return []
    from .floating import contact_summary, summary_lines

    return summary_lines(contact_summary(log))


def _conventional_lines(scn: Any, log: Any, args: argparse.Namespace) -> list[str]:
    """The same scenario with its separated levels conventional, run and summed up.

    With contacts, also the yield per newton of both methods and their ratio.
    """
    from .scenario import conventional_data, scenario_from_dict

    if not any(log.separated):
        return ["conventional: the scenario has no separated level to compare"]
    _say(args, "running the conventional method (separated levels unseparated) ...")
    conv = scenario_from_dict(
        conventional_data(scn.data),
        source=f"{scn.name} (conventional)",
        base_dir=scn.source.parent if scn.source is not None else None,
        duration=args.duration,
        geometry=False,
        engine=args.engine,
        default_name=scn.name,
    )
    other = conv.run(progress=_progress(args))
    lines = ["conventional method (periodic gains on the whole coordinate):"]
    lines += [f"  {line}" for line in log_summary(other)]
    if log.contact_frames and len(log) and len(other):
        from .floating import contact_summary, summary_lines

        mine = contact_summary(log)
        theirs = contact_summary(other, level=mine.level, since=mine.since)
        lines += [f"  {line}" for line in summary_lines(theirs)]
        if np.isfinite(mine.per_newton) and np.isfinite(theirs.per_newton):
            ratio = mine.per_newton / theirs.per_newton
            lines.append(
                f"yield per newton, proposed / conventional: {ratio:.2f}x "
                f"({mine.per_newton * 1e3:.3f} against "
                f"{theirs.per_newton * 1e3:.3f} mm/N)"
            )
    return lines


def _push_frames(scn: Any) -> dict[str, str]:
    """Disturbance name -> the frame its arrow is drawn on."""
    frames = {
        d.name: getattr(d, "frame", None) or getattr(d, "frame_a", None)
        for d in scn.simulator.disturbances
    }
    return {k: f for k, f in frames.items() if isinstance(f, str)}


def _write_run(run: Any, scn: Any, log: Any, args: argparse.Namespace) -> list[str]:
    """Write a run's files into its staged folder; return their names."""
    opts = scn.output
    names: list[str] = []
    if scn.source is not None:
        from ._io import copy_file

        copy_file(scn.source, run.path("scenario.toml"))
        names.append("scenario.toml")
    if opts.npz or not (opts.csv or args.csv):
        log.save(run.path("log.npz"))
        names.append("log.npz")
    if opts.csv or args.csv:
        log.to_csv(run.path("log.csv"))
        names.append("log.csv")
    if opts.figures and not args.no_figures:
        from .plots import save_figure, tracking_figure

        fig = tracking_figure(log, title=scn.description or scn.name)
        save_figure(fig, run.path("tracking.png"))
        names.append("tracking.png")
    if opts.html or args.html:
        from .viz import export_html

        export_html(
            scn.robot,
            log,
            run.path("animation.html"),
            title=scn.name,
            push_frames=_push_frames(scn),
        )
        names.append("animation.html")
    return names


def _live(robot: Any, log: Any, args: argparse.Namespace, push_frames: dict) -> None:
    """Play the log in a meshcat viewer; serve it until Ctrl-C unless told not to.

    The viewer's server is stopped on every way out (the end, an error, Ctrl-C,
    SIGTERM); the URL is printed once.
    """
    from .viz import close_viewer, live, play

    interactive = sys.stdin.isatty()
    viz = live(robot, host=args.host)
    try:
        print(f"meshcat viewer: {viz.viewer.url()}", flush=True)
        if interactive:
            input("open it, then press Enter to play the motion ")
        play(viz, robot, log, push_frames=push_frames)
        if not args.exit_after_playback:
            _serve_until_interrupted()
    finally:
        close_viewer(viz)


def _serve_until_interrupted() -> None:
    """Sleep until Ctrl-C (a normal end here); SIGTERM still ends papc."""
    import time

    try:  # from the message on, Ctrl-C ends normally
        print("serving the viewer until Ctrl-C (reload the page to replay)", flush=True)
        while True:
            time.sleep(3600)
    except _Terminated:
        raise
    except KeyboardInterrupt:
        print()


def _cmd_bode(args: argparse.Namespace) -> int:
    from .plots import save_bode

    path = save_bode(args.out, args.period, args.rho, dt=args.dt)
    print(f"wrote {path}")
    return 0


def _stability_levels(args: argparse.Namespace) -> list[tuple[Any, ...]]:
    """``(label, report, index, level, dim)`` per separated level of a scenario."""
    from .scenario import load_scenario
    from .stability import check_gains

    scn = load_scenario(args.scenario, geometry=False)
    ctrl = scn.controller
    dt = args.dt if args.dt is not None else ctrl.dt
    out = []
    for i, (lv, dim) in enumerate(zip(ctrl.levels, ctrl.dims, strict=True)):
        if not lv.separated:
            continue
        kpp, kpv = lv.periodic.vectors(dim, f"levels[{i}].periodic")
        kap, kav = lv.aperiodic.vectors(dim, f"levels[{i}].aperiodic")
        _check_stability_request(
            {"kpp": kpp, "kpv": kpv, "kap": kap, "kav": kav},
            lv.period,
            lv.rho,
            f"{args.scenario}: levels[{i}]: ",
        )
        report = check_gains(kpp, kpv, kap, kav, lv.period, lv.rho, dt=dt)
        out.append((f"level {i + 1} {lv.name!r}", report, i, lv, dim))
    if not out:
        raise PapcError(
            f"{args.scenario}: no separated level (periodic/aperiodic gains) to check"
        )
    return out


#: Largest gain the stability test takes [1/s^2] or [1/s]: beyond, its
#: matrices overflow float64 (a gain of 1e308 gave inf in the Lyapunov solve).
_MAX_GAIN = 1e12
#: Range of ``x = rho * period`` the test takes: outside, the PASF coefficient
#: ``p1 = (2 - x) / (2 + x)`` rounds to +-1 and the conditions divide by zero.
_X_RANGE = (1e-12, 1e12)
#: Bytes per frequency sample of the exact test's contour (about ten float and
#: complex arrays are evaluated on it).
_CONTOUR_BYTES = 160.0


def _check_stability_request(
    gains: dict[str, Any], period: float, rho: float, where: str = ""
) -> None:
    """Refuse stability checks the test cannot do, before it allocates.

    The exact test samples the line ``Re s = sigma`` up to a cutoff of the order
    of the loop's natural frequencies ``w_n`` (at most ``2 max(kv, sqrt(kp))``),
    56 samples per ``2 pi / period``: about ``56 (1.05 w_n period / (2 pi) +
    2)`` samples, each ``_CONTOUR_BYTES`` (an estimate from outside the test;
    measured grids were 0.002 to 1 times it).

    Raises:
        ParameterError: If a gain exceeds ``_MAX_GAIN`` or ``rho * period`` is
            outside ``_X_RANGE``.
        BudgetError: If the contour would not fit the memory budget.
    """
    import math

    from ._checks import check_budget
    from .exceptions import ParameterError

    if not (isinstance(period, float) and isinstance(rho, float)):
        return  # the test's own checks name what is wrong
    if not (math.isfinite(period) and math.isfinite(rho) and period > 0 < rho):
        return
    for name, value in gains.items():
        arr = np.abs(np.asarray(value, dtype=float))
        if arr.size and np.all(np.isfinite(arr)) and float(arr.max()) > _MAX_GAIN:
            raise ParameterError(
                f"{where}{name}: expected gains <= {_MAX_GAIN:g} (larger ones "
                f"overflow the stability test), got {float(arr.max()):g}"
            )
    x = rho * period
    if not _X_RANGE[0] <= x <= _X_RANGE[1]:
        raise ParameterError(
            f"{where}rho * period: expected {_X_RANGE[0]:g} .. {_X_RANGE[1]:g} "
            f"(rho = {rho:g} rad/s, period = {period:g} s), got {x:g}: beyond, the "
            "PASF coefficient p1 = (2 - x)/(2 + x) rounds to +-1 in float64"
        )
    kp = max(float(np.max(gains["kpp"])), float(np.max(gains["kap"])))
    kv = max(float(np.max(gains["kpv"])), float(np.max(gains["kav"])))
    wn = 2.0 * max(kv, math.sqrt(max(kp, 0.0)), 1.0 / period)
    samples = 56.0 * (1.05 * wn * period / (2.0 * math.pi) + 2.0)
    check_budget(
        samples * _CONTOUR_BYTES,
        f"{where}exact stability test: period {period:g} s x natural frequency "
        f"about {wn:.3g} rad/s = {samples:.3g} contour samples",
        "shorten --period or lower the gains",
    )


def _cmd_stability(args: argparse.Namespace) -> int:
    from .stability import check_gains

    gains = (args.kpp, args.kpv, args.kap, args.kav, args.period, args.rho)
    if args.scenario is not None:
        if any(g is not None for g in gains):
            raise _UsageError(
                "give a scenario or --kpp/--kpv/--kap/--kav/--period/--rho, not both"
            )
        levels = _stability_levels(args)
        if args.json:
            data = {
                "scenario": args.scenario,
                "hurwitz": all(r.hurwitz for _, r, *_ in levels),
                "theorem1_conditions_met": all(
                    r.theorem1_conditions_met for _, r, *_ in levels
                ),
                "exact_stable": all(r.exact_stable for _, r, *_ in levels),
                "levels": [
                    {"level": i, "name": lv.name, **r.to_dict()}
                    for _, r, i, lv, _ in levels
                ],
            }
            print(json.dumps(data, indent=2))
        else:
            for label, report, *_ in levels:
                print(f"== {label}")
                print(report.format_text())
                print()
        return 0
    missing = [
        f"--{n}"
        for n, g in zip(
            ("kpp", "kpv", "kap", "kav", "period", "rho"), gains, strict=True
        )
        if g is None
    ]
    if missing:
        raise _UsageError(
            f"expected a scenario file, or all of --kpp --kpv --kap --kav --period "
            f"--rho; missing {' '.join(missing)}"
        )

    def gain(values: list[float]) -> float | np.ndarray:
        # one number applies to every coordinate
        return values[0] if len(values) == 1 else np.array(values)

    _check_stability_request(
        {"kpp": args.kpp, "kpv": args.kpv, "kap": args.kap, "kav": args.kav},
        args.period,
        args.rho,
    )
    report = check_gains(
        gain(args.kpp),
        gain(args.kpv),
        gain(args.kap),
        gain(args.kav),
        args.period,
        args.rho,
        dt=args.dt,
    )
    if args.json:
        print(json.dumps(report.to_dict(), indent=2))
    else:
        print(report.format_text())
    return 0


def _joint_kind(short: str) -> str:
    """``JointModelRZ`` -> ``revolute z`` (and so on)."""
    name = short.removeprefix("JointModel")
    special = {
        "FreeFlyer": "free-flyer",
        "Spherical": "spherical",
        "SphericalZYX": "spherical (zyx)",
        "Planar": "planar",
        "RevoluteUnaligned": "revolute (unaligned axis)",
        "RevoluteUnboundedUnaligned": "continuous (unaligned axis)",
        "PrismaticUnaligned": "prismatic (unaligned axis)",
        "Translation": "translation",
        "Composite": "composite",
        "Mimic": "mimic",
        "Helical": "helical",
        "HelicalUnaligned": "helical (unaligned axis)",
        "Universal": "universal",
    }
    if name in special:
        return special[name]
    for prefix in ("RUB", "R", "P", "H"):
        if name.startswith(prefix) and name[len(prefix) :].lower() in ("x", "y", "z"):
            kind = {"RUB": "continuous", "R": "revolute", "P": "prismatic"}.get(
                prefix, "helical"
            )
            return f"{kind} {name[len(prefix) :].lower()}"
    return name


def _cmd_frames(args: argparse.Namespace) -> int:
    import pinocchio as pin

    from .robot import load_robot

    robot = load_robot(args.robot, locked_joints=args.locked_joints, geometry=False)
    model = robot.model
    lower, upper = robot.position_limits  # no fake limits (continuous joints)
    joints = []
    for jid in range(1, model.njoints):
        jm = model.joints[jid]
        lo = lower[jm.idx_q : jm.idx_q + jm.nq]
        hi = upper[jm.idx_q : jm.idx_q + jm.nq]
        eff = model.effortLimit[jm.idx_v : jm.idx_v + jm.nv]
        joints.append(
            {
                "name": model.names[jid],
                "type": _joint_kind(jm.shortname()),
                "nq": jm.nq,
                "nv": jm.nv,
                "index_v": jm.idx_v,
                "lower": [float(x) if np.isfinite(x) else None for x in lo],
                "upper": [float(x) if np.isfinite(x) else None for x in hi],
                "effort": [float(x) if np.isfinite(x) else None for x in eff],
            }
        )
    kinds = {
        pin.FrameType.BODY: "body",
        pin.FrameType.JOINT: "joint",
        pin.FrameType.FIXED_JOINT: "fixed joint",
        pin.FrameType.OP_FRAME: "operational",
        pin.FrameType.SENSOR: "sensor",
    }
    frames = []
    for f in model.frames:
        if f.name == "universe":
            continue
        frames.append(
            {
                "name": f.name,
                "type": kinds.get(f.type, str(f.type)),
                "parent_joint": model.names[f.parentJoint],
            }
        )
    if args.json:
        data = {
            "robot": robot.name,
            "urdf": str(robot.urdf_path) if robot.urdf_path else None,
            "nq": robot.nq,
            "nv": robot.nv,
            "control_coordinates": list(robot.joint_names),
            "joints": joints,
            "frames": frames,
        }
        print(json.dumps(data, indent=2))
        return 0
    print(f"{robot.name}: nq = {robot.nq}, nv = {robot.nv} ({robot.urdf_path})")
    if robot.actuator_map is not None:
        print(f"control coordinates (actuators): {', '.join(robot.joint_names)}")
    print()
    print(f"joints ({len(joints)}):")
    w = max(len(j["name"]) for j in joints)
    for j in joints:
        rng = ", ".join(
            "unbounded" if lo is None and hi is None else f"[{lo:.4g}, {hi:.4g}]"
            for lo, hi in zip(j["lower"], j["upper"], strict=True)
        )
        rng = "unbounded" if set(rng.split(", ")) == {"unbounded"} else rng
        eff = ", ".join("none" if e is None else f"{e:.4g}" for e in j["effort"])
        print(
            f"  {j['index_v']:>3}  {j['name']:<{w}}  {j['type']:<14} limits {rng}  "
            f"effort {eff}"
        )
    print()
    print(f"frames ({len(frames)}):")
    w = max(len(f["name"]) for f in frames)
    for f in frames:
        print(f"  {f['name']:<{w}}  {f['type']:<12} on joint {f['parent_joint']}")
    return 0


# --------------------------------------------------------------------------- #
# sweeps and stability maps (on Dask)
# --------------------------------------------------------------------------- #
def _default_plots(metrics: Sequence[str]) -> list[str]:
    """The last level's compliance and echo if it has them, else its RMS error."""
    levels = [m.split("_", 1)[0] for m in metrics if m.startswith("L")]
    last = levels[-1] if levels else ""
    wanted = [f"{last}_compliance", f"{last}_echo"]
    chosen = [m for m in wanted if m in metrics]
    if chosen:
        return chosen
    return [m for m in metrics if m.startswith(f"{last}_rms")][:1]


def _sweep_where(args: argparse.Namespace) -> str:
    from .sweeps import default_workers

    if args.scheduler:
        return f"on the Dask cluster at {args.scheduler}"
    n = args.workers or default_workers()
    return f"on a local Dask cluster of {n} worker process{'es' if n > 1 else ''}"


def _cmd_sweep(args: argparse.Namespace) -> int:
    import time

    from .sweeps import plan_sweep, run_sweep, sweep_figure
    from .sweeps._store import save_figure_atomic

    if args.list_metrics:
        from .scenario import load_scenario
        from .sweeps import scenario_metrics

        scn = load_scenario(args.scenario, geometry=False)
        for m in scenario_metrics(scn):
            unit = f" [{m.unit}]" if m.unit else ""
            print(f"{m.name}{unit}: {m.description}")
        return 0
    if not args.set:
        raise _UsageError("expected at least one --set PATH=SPEC")
    if args.seed is not None and args.samples is None:
        raise _UsageError("--seed needs --samples N")
    plan = plan_sweep(
        args.scenario,
        args.set,
        samples=args.samples,
        seed=args.seed or 0,
        duration=args.duration,
    )
    plots = args.plot or _default_plots(plan.metric_names)
    for name in plots:
        plan.check_metric(name)
    out = (
        Path(args.out) if args.out else Path("papc_out") / f"sweep_{plan.scenario.name}"
    )
    kind = "random samples" if plan.samples is not None else "grid points"
    fields = " x ".join(ax.path for ax in plan.axes if ax.varies) or "one point"
    fixed = [ax.path for ax in plan.axes if not ax.varies]
    if fixed:
        fields += f" ({', '.join(fixed)} set)"
    _say(
        args,
        f"sweep of {plan.scenario.name!r}: {len(plan.points)} {kind} of "
        f"{fields}, {_sweep_where(args)}, into {out}/",
    )
    t0 = time.perf_counter()
    result = run_sweep(
        plan,
        out=out,
        workers=args.workers,
        scheduler=args.scheduler,
        progress=_progress(args),
    )
    counts = result.status_counts()
    resumed = len(result) - result.computed
    print(
        f"{len(result)} points: {counts['ok']} ok, {counts['diverged']} diverged, "
        f"{counts['failed']} failed; {result.computed} computed now"
        + (f", {resumed} read back from an earlier run" if resumed else "")
        + f" ({time.perf_counter() - t0:.1f} s)"
    )
    written = [out / "results.csv"]
    if sum(ax.varies for ax in plan.axes) <= 2:
        for name in plots:
            path = out / f"fig_{name}.png"
            save_figure_atomic(sweep_figure(result, name), path)
            written.append(path)
    else:
        _say(args, "no figure: a figure shows 1 or 2 fields with several values")
    _say(args, "wrote:", *(f"  {p}" for p in written))
    return 0


def _map_axis(text: str) -> tuple[str, Any]:
    from .sweeps import parse_set

    axis = parse_set(text)
    if axis.distribution is not None:
        raise PapcError(f"--map {text}: expected a list or a range, not a distribution")
    return axis.path, np.array(axis.values, dtype=float)


def _cmd_stability_map(args: argparse.Namespace) -> int:
    import time

    from .stability import stability_map
    from .sweeps import dask_client, dask_mapper, stability_map_figure
    from .sweeps._store import atomic_write, save_figure_atomic

    if args.scenario is not None or args.dt is not None:
        raise _UsageError(
            "--map takes the fixed gains as --kpp/--kpv/--kap/--kav/--period/--rho "
            "(no scenario, no --dt: the map is of the exact continuous test)"
        )
    if len(args.map) != 2:
        raise _UsageError(f"expected --map twice (x and y axes), got {len(args.map)}")
    fixed: dict[str, Any] = {}
    for name in ("kpp", "kpv", "kap", "kav"):
        values = getattr(args, name)
        if values is not None and len(values) != 1:
            raise _UsageError(
                f"--{name}: a map is of one coordinate; expected one number"
            )
        fixed[name] = None if values is None else values[0]
    x, y = (_map_axis(t) for t in args.map)
    t0 = time.perf_counter()
    with dask_client(workers=args.workers, scheduler=args.scheduler) as client:
        smap = stability_map(
            x, y, period=args.period, rho=args.rho, mapper=dask_mapper(client), **fixed
        )
    seconds = time.perf_counter() - t0
    out = Path(args.out or "stability_map.png")
    save_figure_atomic(stability_map_figure(smap), out)
    data = json.dumps({**smap.to_dict(), "seconds": seconds}, indent=1)
    atomic_write(out.with_suffix(".json"), lambda fh: fh.write(data + "\n"))
    if args.json:
        print(data)
        return 0
    n = smap.exact_stable.size
    print(
        f"{x[0]} x {y[0]}: {len(x[1])} x {len(y[1])} points in {seconds:.1f} s: "
        f"{int(smap.exact_stable.sum())} stable, {n - int(smap.exact_stable.sum())} "
        f"unstable, {int(smap.counterexamples.sum())} of them with A + p2 Ap "
        "Hurwitz (Theorem 1's hypothesis holds, the loop is unstable)"
    )
    print(f"wrote {out} and {out.with_suffix('.json')}")
    return 0


def _cmd_stability_or_map(args: argparse.Namespace) -> int:
    if args.map:
        return _cmd_stability_map(args)
    if args.workers is not None or args.scheduler is not None or args.out:
        raise _UsageError("--workers, --scheduler and --out go with --map")
    return _cmd_stability(args)


def _add_map_arguments(p: argparse.ArgumentParser) -> None:
    """``papc stability --map``: the exact test over a 2-D grid, on Dask."""
    p.add_argument(
        "--map",
        action="append",
        metavar="NAME=SPEC",
        help="a map axis, twice: NAME one of kpp kpv kap kav period rho, SPEC "
        "LO:HI:N, log:LO:HI:N or a list (the other parameters fixed by flags)",
    )
    _add_engine_arguments(p)
    p.add_argument(
        "--out",
        metavar="FILE",
        help="map figure (default: stability_map.png; the data next to it, .json)",
    )
    p.epilog = (p.epilog or "") + (
        "\n  papc stability --map kap=log:10:10000:40 --map kav=log:0.1:1000:40 \\\n"
        "                 --kpp 6400 --kpv 480 --period 3 --rho 0.01"
    )
    p.set_defaults(func=_cmd_stability_or_map)


def _add_engine_arguments(p: argparse.ArgumentParser) -> None:
    group = p.add_mutually_exclusive_group()
    group.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help="worker processes of the local Dask cluster (default: one per core)",
    )
    group.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on an existing Dask cluster, e.g. tcp://host:8786",
    )


def _add_sweep_parser(sub: Any) -> None:
    p = sub.add_parser(
        "sweep",
        formatter_class=_Formatter,
        help="run a scenario over a grid or samples of its fields (Dask)",
        description=(
            "Run a scenario at every point of a grid (the product of the --set "
            "axes) or of\nN random samples, each point a Dask task (a local "
            "cluster by default, or\n--scheduler ADDRESS). Per point: each "
            "level's RMS and final error, periodic-part\nRMS, aperiodic "
            "compliance and echo per push, max torque, saturated / rank-loss\n"
            "samples, limit ticks, diverged, wall time. Results stream to "
            "DIR/results.csv;\nthe same command again computes only the "
            "missing points. Figures: the metric\nagainst one field (line) or "
            "two (heatmap), diverged points marked.\n\n"
            "SPEC: a list 0.01,0.05,0.1 (or [3,0,0],[5,0,0]); a range "
            "100:2000:8 or\nlog:1:1000:7; with --samples, uniform:LO:HI, "
            "loguniform:LO:HI or normal:MEAN:SD."
        ),
        epilog=(
            "examples:\n"
            "  papc sweep dual_xyz_grasp --set levels[1].pasf.rho=log:0.01:1:5 "
            "--duration 20\n"
            "  papc sweep my.toml --set levels[1].aperiodic.kp=100:2000:8 \\\n"
            "             --set levels[1].pasf.rho=0.01,0.1,1 --plot L2_compliance\n"
            "  papc sweep my.toml --set disturbances[1].force[0]=uniform:0:10 "
            "--samples 100\n"
            "  papc sweep my.toml --set controller.zbar_leak=0,0.1,1 "
            "--scheduler tcp://host:8786\n"
            "  papc sweep my.toml --list-metrics"
        ),
    )
    p.add_argument("scenario", metavar="SCENARIO", help="a .toml file or bundled name")
    p.add_argument(
        "--set",
        action="append",
        metavar="PATH=SPEC",
        help="a field by its TOML key path and its values (repeat for a grid)",
    )
    p.add_argument("--samples", type=int, metavar="N", help="N random samples")
    p.add_argument("--seed", type=int, metavar="S", help="seed of the samples (0)")
    _add_engine_arguments(p)
    p.add_argument(
        "--out", metavar="DIR", help="output folder (default: papc_out/sweep_<name>)"
    )
    p.add_argument(
        "--duration", type=float, metavar="S", help="simulate S seconds per point"
    )
    p.add_argument(
        "--plot",
        action="append",
        metavar="METRIC",
        help="metric of a figure (repeatable; default: the last level's "
        "compliance and echo, else its RMS error)",
    )
    p.add_argument(
        "--list-metrics", action="store_true", help="list the metrics and exit"
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_sweep)


# --------------------------------------------------------------------------- #
# the parser
# --------------------------------------------------------------------------- #
class _UsageError(Exception):
    """A combination of arguments argparse cannot express (exit status 2)."""


class _Terminated(KeyboardInterrupt):
    """SIGTERM, raised where papc is so that every cleanup runs (exit 143).

    A KeyboardInterrupt: no ``except Exception`` swallows it.
    """


def _on_sigterm(signum: int, frame: Any) -> None:
    raise _Terminated


def _overwrite_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--overwrite",
        action="store_true",
        help="replace the output folder if it holds files (as a whole, once the "
        "new run is complete)",
    )


class _Formatter(argparse.RawDescriptionHelpFormatter):
    def __init__(self, prog: str) -> None:
        super().__init__(prog, max_help_position=32)
        # argparse under-measures indented subcommand names ("stability"), which
        # would wrap their help onto the next line
        self._action_max_length = 14


def _bundled_list() -> str:
    try:
        from .scenario import bundled_scenarios

        names = bundled_scenarios()
    except Exception:  # pragma: no cover - help must never fail
        names = ()
    return ", ".join(names) if names else "none"


def build_parser() -> argparse.ArgumentParser:
    """The ``papc`` argument parser (all subcommands)."""
    from . import __version__

    parser = argparse.ArgumentParser(
        prog=_PROG,
        formatter_class=_Formatter,
        description=(
            "Torque control of redundant robots with prioritized and separated "
            "periodic/aperiodic tasks\n(Muramatsu & Hino, IEEE Access 11, 2023)."
        ),
        epilog=(
            "examples:\n"
            "  papc demo --quick                 the paper's experiment, shortened\n"
            "  papc run panda_wiggle --html      a bundled scenario, with animation\n"
            "  papc run my.toml --duration 2     a scenario file, first 2 s\n"
            "  papc bode --period 3 --rho 0.01   the PASF Bode plot (Fig. 2)\n"
            "  papc stability my.toml            stability of its separated levels\n"
            "  papc stability --map kap=log:10:1e4:40 --map kav=log:0.1:1e3:40 \\\n"
            "      --kpp 6400 --kpv 480 --period 3 --rho 0.01\n"
            "                                    the exact test over a gain grid\n"
            "  papc sweep my.toml --set 'levels[1].pasf.rho=log:0.01:1:8'\n"
            "                                    a gain sweep on a local Dask cluster\n"
            "  papc frames panda                 frames and joints to write tasks\n"
            "\n"
            "exit status: 0 ok, 1 error, 2 usage error, 130 interrupted, 143 "
            "terminated.\n"
            "scenario files: see docs/scenarios.md."
        ),
    )
    parser.add_argument("--version", action="version", version=f"papc {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", title="commands")

    # demo ------------------------------------------------------------------
    p = sub.add_parser(
        "demo",
        formatter_class=_Formatter,
        help="run the paper's experiment (conventional vs proposed)",
        description=(
            "Run the paper's experiment on the bundled dual_xyz testbed with both "
            "methods\n(conventional priority control and the proposed "
            "periodic/aperiodic separation),\nwrite logs, figures, an HTML "
            "animation and summary.json, and print how many\ntasks each method "
            "realizes."
        ),
        epilog=(
            "examples:\n"
            "  papc demo --quick            dt = 1 ms, -4 s .. 45 s (a minute or so)\n"
            "  papc demo --out results/     the full run, dt = 0.1 ms, -12 s .. 60 s"
        ),
    )
    p.add_argument(
        "--out",
        metavar="DIR",
        type=_folder,
        help="output folder, new or empty (default: papc_out/demo, then demo-2, ...)",
    )
    _overwrite_arg(p)
    p.add_argument("--quick", action="store_true", help="shorter, coarser run")
    p.add_argument(
        "--quiet", action="store_true", help="no progress bars, headline numbers only"
    )
    p.set_defaults(func=_cmd_demo)

    # run -------------------------------------------------------------------
    p = sub.add_parser(
        "run",
        formatter_class=_Formatter,
        help="simulate a scenario file",
        description=(
            "Load a scenario (a TOML file, see docs/scenarios.md, or the name of a "
            "bundled\nscenario), simulate it, write the log (log.npz, log.csv), "
            "the tracking figure\n(tracking.png) and optionally an HTML animation, "
            "and print the final and RMS\ntask errors per level.\n\n"
            f"bundled scenarios: {_bundled_list()}"
        ),
        epilog=(
            "examples:\n"
            "  papc run panda_wiggle\n"
            "  papc run examples/scenarios/ur5_circle.toml --out out/ur5 --html\n"
            "  papc run my.toml --duration 1 --quiet --csv\n"
            "  papc run panda_wiggle --engine mujoco   simulated in MuJoCo\n"
            "  papc run baxter_dual_arm --live      meshcat viewer in the browser"
        ),
    )
    p.add_argument("scenario", metavar="SCENARIO", help="a .toml file or bundled name")
    p.add_argument(
        "--out",
        metavar="DIR",
        type=_folder,
        help="output folder, new or empty (default: [output] dir, else "
        "papc_out/<name>, then <name>-2, ...)",
    )
    _overwrite_arg(p)
    p.add_argument(
        "--html", action="store_true", help="also write animation.html (meshcat)"
    )
    p.add_argument("--csv", action="store_true", help="also write log.csv")
    p.add_argument(
        "--no-figures", action="store_true", help="do not write tracking.png"
    )
    p.add_argument(
        "--conventional",
        action="store_true",
        help="also run the conventional method (each separated level's periodic "
        "gains on its whole coordinate) and compare: its summary, and with "
        "contacts the yield per newton of both",
    )
    p.add_argument(
        "--live",
        action="store_true",
        help="play the motion in a meshcat viewer, then serve it until Ctrl-C",
    )
    p.add_argument(
        "--host",
        metavar="ADDR",
        default="127.0.0.1",
        help="address the live viewer listens on (default: 127.0.0.1, this "
        "machine only; 0.0.0.0 for every interface)",
    )
    p.add_argument(
        "--exit-after-playback",
        action="store_true",
        help="with --live: stop the viewer when the playback ends",
    )
    p.add_argument(
        "--duration",
        metavar="S",
        type=float,
        help="simulate only S seconds from t0 [s]",
    )
    p.add_argument(
        "--engine",
        choices=("papc", "mujoco"),
        help="simulation engine (default: [simulation] engine, else papc)",
    )
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p.set_defaults(func=_cmd_run)

    # bode ------------------------------------------------------------------
    p = sub.add_parser(
        "bode",
        formatter_class=_Formatter,
        help="plot the PASF frequency response (Fig. 2)",
        description=(
            "Plot gain and phase of the periodic-pass filter Fp and the "
            "aperiodic-pass\nfilter Fa = 1 - Fp of the PASF (eq. 26) against "
            "angular frequency [rad/s];\nwith --dt also the sampled filter."
        ),
        epilog=(
            "examples:\n"
            "  papc bode --period 3 --rho 0.01                  the paper's Fig. 2\n"
            "  papc bode --period 2 --rho 0.1 --dt 1e-3 --out bode.pdf"
        ),
    )
    p.add_argument(
        "--period", type=float, required=True, metavar="P", help="PASF period [s]"
    )
    p.add_argument(
        "--rho",
        type=float,
        required=True,
        metavar="R",
        help="separation frequency [rad/s]",
    )
    p.add_argument(
        "--dt", type=float, metavar="DT", help="also draw the sampled filter [s]"
    )
    p.add_argument(
        "--out",
        metavar="FILE",
        type=_file,
        default="pasf_bode.png",
        help="output image (default: pasf_bode.png; format from the suffix)",
    )
    p.set_defaults(func=_cmd_bode)

    # stability -------------------------------------------------------------
    p = sub.add_parser(
        "stability",
        formatter_class=_Formatter,
        help="check the stability of separated gains",
        description=(
            "Check the stability of the separated periodic/aperiodic loop, "
            "coordinate by\ncoordinate: the paper's hypothesis (A + p2 Ap "
            "Hurwitz), the proof's conditions\n(41), the exact test on the "
            "characteristic quasi-polynomial, and the sampled\nloop. Give a "
            "scenario (every separated level is checked, at its dt) or the\ngains "
            "and PASF parameters. Note: Theorem 1 of the paper is false as "
            "stated;\nthe exact test is the verdict."
        ),
        epilog=(
            "examples:\n"
            "  papc stability panda_wiggle\n"
            "  papc stability --kpp 6400,6400,100 --kpv 480,480,80 "
            "--kap 900,900,400 \\\n"
            "                 --kav 450,450,40 --period 3 --rho 0.01 --dt 1e-4\n"
            "  papc stability my.toml --json"
        ),
    )
    p.add_argument(
        "scenario", nargs="?", metavar="SCENARIO", help="a .toml file or bundled name"
    )
    for name, what in (
        ("kpp", "periodic position gain(s) [1/s^2]"),
        ("kpv", "periodic velocity gain(s) [1/s]"),
        ("kap", "aperiodic position gain(s) [1/s^2]"),
        ("kav", "aperiodic velocity gain(s) [1/s]"),
    ):
        p.add_argument(
            f"--{name}",
            type=_floats,
            metavar="K[,K...]",
            help=f"{what}, per coordinate",
        )
    p.add_argument("--period", type=float, metavar="P", help="PASF period [s]")
    p.add_argument(
        "--rho", type=float, metavar="R", help="separation frequency [rad/s]"
    )
    p.add_argument(
        "--dt",
        type=float,
        metavar="DT",
        help="sampling step of the sampled check [s] (default: the scenario's)",
    )
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=_cmd_stability)
    _add_map_arguments(p)

    # sweep -----------------------------------------------------------------
    _add_sweep_parser(sub)

    # frames ----------------------------------------------------------------
    p = sub.add_parser(
        "frames",
        formatter_class=_Formatter,
        help="list a robot's joints and frames",
        description=(
            "List the joints (type, limits, effort) and frames (type, parent "
            "joint) of a robot:\na bundled model (dual_xyz), an "
            "example-robot-data name (panda, ur5, baxter, ...)\nor a URDF file. "
            "Tasks name these frames; q0 and posture tables name the joints."
        ),
        epilog=(
            "examples:\n"
            "  papc frames panda --locked-joints panda_finger_joint1 "
            "panda_finger_joint2\n"
            "  papc frames robots/dual_xyz/dual_xyz.urdf\n"
            "  papc frames ur5 --json"
        ),
    )
    p.add_argument("robot", metavar="ROBOT", help="robot name or URDF path")
    p.add_argument(
        "--locked-joints",
        nargs="+",
        default=[],
        metavar="JOINT",
        help="joints to lock (removed from the model)",
    )
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=_cmd_frames)
    return parser


# --------------------------------------------------------------------------- #
# entry point
# --------------------------------------------------------------------------- #
def _error(message: str) -> None:
    print(f"{_PROG}: error: {_one_line(message)}", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``papc`` command.

    Args:
        argv: Arguments without the program name (default: ``sys.argv[1:]``).

    Returns:
        The exit status: 0 on success, 1 on an error (a :class:`PapcError`, a
        file that cannot be read or written), 2 on a usage error, 130 when
        interrupted (Ctrl-C, also while starting up), 143 on SIGTERM. An
        interrupted or failed run leaves no partial output folder and earlier
        output intact; a live viewer is stopped on every way out.
    """
    previous = _install_sigterm()
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.default_int_handler)  # KeyboardInterrupt
    try:
        return _main(argv)
    except _Terminated:
        print(f"{_PROG}: terminated", file=sys.stderr)
        return 143
    except KeyboardInterrupt:
        print(f"{_PROG}: interrupted", file=sys.stderr)
        return 130
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _install_sigterm() -> Any:
    """Turn SIGTERM into :class:`_Terminated` (main thread only); the old handler."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        return None
    try:
        return signal.signal(signal.SIGTERM, _on_sigterm)
    except (ValueError, OSError):  # pragma: no cover - no signals here
        return None


def _main(argv: Sequence[str] | None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version, usage errors
        code = exc.code
        return code if isinstance(code, int) else (0 if code is None else 2)
    if getattr(args, "func", None) is None:
        parser.print_usage(sys.stderr)
        _error("expected a command (demo, run, bode, stability, frames)")
        return 2
    try:
        with warnings.catch_warnings():
            warnings.showwarning = _show_warning
            return int(args.func(args))
    except BrokenPipeError:  # e.g. `papc frames panda | head`: stop quietly
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        except (OSError, ValueError):  # pragma: no cover - stdout not a real file
            pass
        return 1
    except _UsageError as exc:
        parser.print_usage(sys.stderr)
        _error(str(exc))
        return 2
    except PapcError as exc:
        _error(str(exc))
        return 1
    except OSError as exc:
        _error(_os_message(exc))
        return 1
    except tomllib.TOMLDecodeError as exc:  # one that escaped wrapping
        _error(f"malformed TOML: {exc}")
        return 1


if __name__ == "__main__":
    raise SystemExit(main())
