"""Smoke test of the speed suite: it runs, prints its table, writes valid JSON.

Nothing here is about time: the machine may be shared, so only the structure and
the internal consistency of the figures are checked.
"""

from __future__ import annotations

import importlib.util
import json
import math
import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import papc
from papc import Controller, FramePosition, Gains, Level
from papc.exceptions import RankLossWarning

ROOT = Path(__file__).resolve().parents[1]
RUN = ROOT / "benchmarks" / "run.py"
ROBOT_KEYS = ("testbed", "panda", "large", "floating")
STAT_KEYS = ("median_us", "p10_us", "p90_us", "best_round_median_us", "samples")


def _strict(text: str) -> dict:
    def bad(token: str) -> float:
        raise ValueError(f"non-strict JSON constant {token}")

    return json.loads(text, parse_constant=bad)


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory) -> tuple[subprocess.CompletedProcess, dict]:
    out = tmp_path_factory.mktemp("bench") / "sub" / "bench.json"
    env = dict(os.environ, MPLBACKEND="Agg")
    env.pop("DISPLAY", None)
    proc = subprocess.run(
        [sys.executable, str(RUN), "--quick", "--json", str(out)],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=1200,
        stdin=subprocess.DEVNULL,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc, _strict(out.read_text())


def test_prints_the_table(quick_run):
    proc, _ = quick_run
    text = proc.stdout
    for needle in (
        "median us",
        "p10",
        "p90",
        "x floor",
        "target",
        "met?",
        "testbed tick, numba (papc.tick)",
        "testbed tick, NumPy reference (tests/)",
        "x compute)",
        "testbed Pinocchio floor",
        "panda tick, numba",
        "large tick, numba",
        "floating tick, numba",
        "panda tick, numba, limits=True",
        "large tick, numba, limits=True",
        "limits on / off:",
        "PASF L=30000 / L=300",
        "simulator",
        "tracemalloc",
        "targets met:",
        "machine:",
    ):
        assert needle in text, f"{needle!r} missing from:\n{text}"


def test_json_has_every_section(quick_run):
    _, res = quick_run
    assert res["schema"] == 1
    assert res["quick"] is True
    assert res["ticks"] == 1000
    for key in ("cpu", "cores", "python", "numpy", "pinocchio", "numba", "blas_env"):
        assert key in res["machine"]
    assert res["machine"]["cores"] == os.cpu_count()
    assert res["machine"]["python"] == ".".join(map(str, sys.version_info[:3]))
    assert res["machine"]["numpy"] == np.__version__
    for key in ("ticks_us", "pasf", "simulator", "memory", "targets"):
        assert key in res


def test_tick_figures_are_consistent(quick_run):
    _, res = quick_run
    for key in ROBOT_KEYS:
        entry = res["ticks_us"][key]
        assert entry["info"]["frames"], key
        floor = entry["floor"]
        for row in ("numba", "numpy", "floor", "step_numba"):
            s = entry[row]
            for k in STAT_KEYS:
                assert k in s, (key, row, k)
            assert s["samples"] == res["ticks"]
            assert 0 < s["min_us"] <= s["p10_us"] <= s["median_us"] <= s["p90_us"]
            assert s["p90_us"] <= s["p99_us"]
            assert (
                s["min_us"] <= s["best_round_median_us"] <= s["worst_round_median_us"]
            )
        for backend in ("numba", "numpy"):
            s = entry[backend]
            assert math.isclose(
                s["ratio_to_floor"], s["median_us"] / floor["median_us"], rel_tol=1e-12
            )
            # ticks whose projection took the SVD path: a count of timed ticks
            assert 0 <= s["fallback_ticks"] <= res["ticks"]
        assert entry["numba"]["label"] == "numba (papc.tick)"
        assert entry["numpy"]["label"] == "NumPy reference (tests/)"
        step, tick = entry["step_numba"], entry["numba"]
        assert math.isclose(
            entry["step_over_compute"], step["median_us"] / tick["median_us"]
        )
        assert step["ratio_to_compute"] == entry["step_over_compute"]
        assert math.isclose(
            entry["numpy_over_numba"],
            entry["numpy"]["median_us"] / tick["median_us"],
        )
    for key in ("panda", "large"):  # the same tick with limits=True (issue 12)
        entry = res["ticks_us"][key]
        s, tick = entry["limits_on"], entry["numba"]
        for k in STAT_KEYS:
            assert k in s, (key, k)
        assert s["samples"] == res["ticks"] and s["label"] == "numba, limits=True"
        assert 0 < s["min_us"] <= s["p10_us"] <= s["median_us"] <= s["p90_us"]
        assert math.isclose(
            entry["limits_over_off"], s["median_us"] / tick["median_us"]
        )
        assert s["ratio_to_limits_off"] == entry["limits_over_off"]
        assert 0 <= s["scaled_ticks"] <= s["bounds_active_ticks"] <= res["ticks"]
    assert "limits_on" not in res["ticks_us"]["testbed"]  # its law has none
    levels = res["ticks_us"]["testbed"]["info"]["levels"]
    assert [lv["dim"] for lv in levels] == [3, 3]
    assert [lv["separated"] for lv in levels] == [False, True]
    panda = res["ticks_us"]["panda"]["info"]
    assert panda["nv"] == 7 and len(panda["levels"]) == 2
    assert panda["null_space"] == "Posture"
    large = res["ticks_us"]["large"]["info"]
    assert large["nv"] >= 19 and len(large["levels"]) == 4


def test_pasf_memory_and_simulator_figures(quick_run):
    _, res = quick_run
    p = res["pasf"]
    assert p["L300"]["delay"] == 300 and p["L30000"]["delay"] == 30000
    assert math.isclose(
        p["ratio_step_into"],
        p["L30000"]["step_into_median_us"] / p["L300"]["step_into_median_us"],
    )
    mem = res["memory"]
    # the testbed level-2 PASF: 30 000 rows x (input, output) x 6 coordinates
    assert math.isclose(mem["pasf_delay_lines_mb"], 30000 * 2 * 6 * 8 / 2**20)
    assert mem["tracemalloc_peak_mb"] >= mem["pasf_delay_lines_mb"]
    sim = res["simulator"]
    assert isinstance(sim["available"], bool)
    if sim["available"]:
        assert sim["steps"] == round(sim["simulated_s"] / sim["dt"])
        tick = res["ticks_us"]["testbed"]["numba"]["median_us"]
        assert sim["controller_tick_us"] == tick
        assert math.isclose(sim["overhead_us_per_step"], sim["step_us"] - tick)
        assert math.isclose(sim["rtf"], sim["simulated_s"] / sim["wall_s"])
        assert math.isclose(
            sim["full_run_wall_s_projected"], sim["full_run_simulated_s"] / sim["rtf"]
        )
    else:
        assert sim["reason"]


def test_targets_are_evaluated(quick_run):
    _, res = quick_run
    rows = {r["name"]: r for r in res["targets"]}
    tick = res["ticks_us"]["testbed"]["numba"]["median_us"]
    assert rows["testbed tick (numba)"]["met"] is (tick <= 12.0)
    assert rows["panda tick (numba), stretch"]["target"] == "<= 9 us"
    for key in ROBOT_KEYS:
        row = rows[f"{key} step / compute (numba)"]
        ratio = res["ticks_us"][key]["step_over_compute"]
        assert row["value"] == ratio and row["met"] is (ratio <= 1.15)
    for key in ("panda", "large"):
        row = rows[f"{key} tick limits on / off (numba)"]
        ratio = res["ticks_us"][key]["limits_over_off"]
        assert row["value"] == ratio and row["met"] is (ratio <= 1.5)
    mem = res["memory"]["tracemalloc_peak_mb"]
    assert rows["testbed controller memory (tracemalloc peak)"]["met"] is (mem <= 10)
    for r in res["targets"]:
        assert set(r) >= {"name", "value", "unit", "target", "met"}


def test_rejects_too_few_ticks():
    proc = subprocess.run(
        [sys.executable, str(RUN), "--ticks", "5"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
        stdin=subprocess.DEVNULL,
    )
    assert proc.returncode == 2
    assert "--ticks: expected at least 10, got 5" in proc.stderr


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("papc_benchmarks_run", RUN)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_stats_helper_on_known_samples(bench):
    s = bench.stats_us(np.arange(1, 102) * 1000.0)  # 1 .. 101 us
    assert s["median_us"] == 51.0
    assert math.isclose(s["p10_us"], 11.0)
    assert math.isclose(s["p90_us"], 91.0)
    assert s["min_us"] == 1.0 and s["samples"] == 101


def test_fallback_counter_counts_svd_ticks(bench):
    """A level of two copies of one task has rank 3 < 6: every tick takes the
    SVD path, in the product and in the NumPy reference."""
    robot = papc.load_robot("dual_xyz", gravity=False, geometry=False)
    tasks = [FramePosition("upper_tip", name="a"), FramePosition("upper_tip", name="b")]
    level = Level(tasks, gains=Gains(10.0, 5.0), command=np.zeros(6))
    q = robot.neutral() + 0.1
    for cls in (Controller, bench.ReferenceController):
        ctrl = cls(robot, [level], 1e-3)
        after, count = bench._fallback_counter(ctrl)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RankLossWarning)
            for k in range(3):
                ctrl.compute(q, np.zeros(robot.nv), k * 1e-3)
                after()
        assert count == [3], cls.__name__


def test_stage_calls_give_the_fused_torques(bench):
    """The profile's stage-by-stage ``fused.tick`` runs the same tick."""
    plain, q0, _ = bench.build_testbed()
    staged = bench.build_testbed()[0]
    wraps = bench._stage_wraps(staged, bench._Parts())
    qs, vs, ts = bench.smooth_trajectory(plain.robot, q0, 5, 1.0, bench.DT)
    for q, v, t in zip(qs, vs, ts, strict=True):
        tau = plain.compute(q, v, t).copy()
        wraps.install()
        try:
            tau_staged = staged.compute(q, v, t).copy()
        finally:
            wraps.uninstall()
        np.testing.assert_array_equal(tau_staged, tau)


def test_profile_times_the_tick_path_and_restores_it(bench):
    from papc.tick import assemble, fused

    originals = (fused.tick, assemble.copy_inputs)
    made = []

    def make():
        ctrl, q0, _ = bench.build_testbed()
        made.append(ctrl)
        return ctrl, q0, 1.0

    prof = bench.profile_controller(make, 20, 5, block=10)
    parts = prof["parts"]
    for name in (
        "inputs.copy_inputs (actuator map)",  # the testbed has one
        "Pinocchio pass (robot.tick_calls)",
        "fused.tick (stages 1-3, compiled)",
        *(name for _bit, name in bench.STAGES),
        "glue (compute, CompiledTick.run)",
    ):
        assert name in parts, name
    for _bit, name in bench.STAGES:
        assert parts[name]["median_us"] > 0, name
    assert prof["tick"]["samples"] == prof["staged_tick"]["samples"] == 20
    assert (fused.tick, assemble.copy_inputs) == originals
    ctrl = made[0]
    assert ctrl._tick._pass.__name__ == "pass_"  # the robot's own, put back
    assert "evaluate_commands" not in vars(ctrl._tick)
    # the controller's own call, put back (mapped: the compiled entry itself)
    assert ctrl._tick._call is assemble._compiled_entry(fused.tick)
    assert ctrl._tick._copy is assemble.copy_inputs
