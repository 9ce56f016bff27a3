"""One robot's tick / floor, in many short interleaved rounds: an A/B of two trees.

``benchmarks/run.py`` times every row of the suite in a few long rounds; on this
machine, whose speed changes by up to 2.5x within minutes, one robot's ratio then
moves by 10-20 % from run to run. This script times one robot's tick
(``Controller.compute``) and its Pinocchio floor (``run.pinocchio_floor``) in 60
rounds of 400 ticks each, alternating, and reports the median of the 60
per-round ratios: a regime change lands inside one round, where it moves both.

It reads the tree it measures from the working folder (its ``papc`` and its
``benchmarks/run.py``), so the same file measures an older checkout too::

    cd OLD && PYTHONPATH=$PWD taskset -c 1 python NEW/benchmarks/tick_ratio.py \\
        --robot testbed --json old.json
    cd NEW && taskset -c 1 python benchmarks/tick_ratio.py --robot testbed \\
        --json new.json

Alternate the two a few times and compare the medians; the floor [us] is
printed next to each figure.

With ``--step`` it times ``Controller.step`` (a second controller built alike,
on the same states) against ``Controller.compute`` instead, the same way: the
median of the per-round ratios step / compute (issue 17's target: <= 1.15).
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import sys
from pathlib import Path

import numpy as np

ROUNDS = 60
PER_ROUND = 400
WARMUP = 2000


def _bench_module():
    """``benchmarks/run.py`` of the tree in the working folder."""
    sys.path.insert(0, str(Path.cwd() / "benchmarks"))
    import run  # the measured tree's own module

    return run


def _build(run, robot: str):
    """The robot's product controller and start, as ``run.py`` builds it."""
    make = {
        "testbed": run.build_testbed,
        "panda": run.build_panda,
        "large": run.build_large,
        "floating": run.build_floating,
        "anchor": run.build_anchor,
    }[robot]
    try:
        built = make("numba")
    except TypeError:  # pragma: no cover - a tree whose builders take no kind
        built = make()
    return built[0], np.asarray(built[1], float)


def _interleaved(robot: str, top, bottom) -> dict:
    """Median per-round ratio ``top`` / ``bottom`` (two :class:`TickBench`)."""
    top.skip(WARMUP)
    bottom.skip(WARMUP)
    ratios = np.empty(ROUNDS)
    gc.disable()
    try:
        for r in range(ROUNDS):
            top.run(PER_ROUND)
            bottom.run(PER_ROUND)
            ratios[r] = np.median(top.samples[-1]) / np.median(bottom.samples[-1])
    finally:
        gc.enable()
    return {
        "robot": robot,
        "tree": os.getcwd(),
        "rounds": ROUNDS,
        "ticks_per_round": PER_ROUND,
        "ratio_median": float(np.median(ratios)),
        "ratio_p25": float(np.percentile(ratios, 25)),
        "ratio_p75": float(np.percentile(ratios, 75)),
        "top_median_us": float(np.median(np.concatenate(top.samples)) / 1e3),
        "bottom_median_us": float(np.median(np.concatenate(bottom.samples)) / 1e3),
    }


def measure(robot: str) -> dict:
    """Median per-round tick / floor of ``robot`` and the medians [us]."""
    run = _bench_module()
    ctrl, q0 = _build(run, robot)
    t0 = 0.0
    run.prime(ctrl, q0, t0)
    total = ROUNDS * PER_ROUND + WARMUP
    qs, vs, ts = run.smooth_trajectory(ctrl.robot, q0, total, t0 + run.DT, run.DT)
    tick = run.TickBench(ctrl.compute, qs, vs, ts)
    fids, com = run.task_frames(ctrl)
    pairs = [ctrl.robot.to_model(q, v) for q, v in zip(qs, vs, strict=True)]
    qms = [np.ascontiguousarray(p[0], float) for p in pairs]
    vms = [np.ascontiguousarray(p[1], float) for p in pairs]
    floor = run.TickBench(run.pinocchio_floor(ctrl.robot, fids, com), qms, vms, ts)
    res = _interleaved(robot, tick, floor)
    res["tick_median_us"] = res.pop("top_median_us")
    res["floor_median_us"] = res.pop("bottom_median_us")
    return res


def measure_step(robot: str) -> dict:
    """Median per-round ``Controller.step`` / ``Controller.compute`` of ``robot``."""
    run = _bench_module()
    ctrl, q0 = _build(run, robot)
    sctrl, _ = _build(run, robot)
    t0 = 0.0
    run.prime(ctrl, q0, t0)
    run.prime(sctrl, q0, t0)
    total = ROUNDS * PER_ROUND + WARMUP
    qs, vs, ts = run.smooth_trajectory(ctrl.robot, q0, total, t0 + ctrl.dt, ctrl.dt)
    step = run.TickBench(sctrl.step, qs, vs, ts)
    tick = run.TickBench(ctrl.compute, qs, vs, ts)
    res = _interleaved(robot, step, tick)
    res["step_over_compute_median"] = res.pop("ratio_median")
    res["step_median_us"] = res.pop("top_median_us")
    res["compute_median_us"] = res.pop("bottom_median_us")
    return res


def main(argv: list[str] | None = None) -> int:
    """Measure, print one line, write ``--json`` (temporary name, then rename)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--robot", choices=("testbed", "panda", "large", "floating", "anchor")
    )
    parser.add_argument("--json", type=Path, help="write the figures to this file")
    parser.add_argument(
        "--step", action="store_true", help="time step against compute instead"
    )
    args = parser.parse_args(argv)
    robot = args.robot or "testbed"
    if args.step:
        res = measure_step(robot)
        print(
            f"{robot}: step / compute {res['step_over_compute_median']:.3f} "
            f"(p25 {res['ratio_p25']:.3f}, p75 {res['ratio_p75']:.3f}); compute "
            f"{res['compute_median_us']:.2f} us, step {res['step_median_us']:.2f} us"
        )
    else:
        res = measure(robot)
        print(
            f"{robot}: tick / floor {res['ratio_median']:.3f} "
            f"(p25 {res['ratio_p25']:.3f}, p75 {res['ratio_p75']:.3f}); tick "
            f"{res['tick_median_us']:.2f} us, floor {res['floor_median_us']:.2f} us"
        )
    if args.json is not None:
        tmp = args.json.with_name(args.json.name + ".tmp")
        tmp.write_text(json.dumps(res, indent=2) + "\n", encoding="utf-8")
        tmp.replace(args.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
