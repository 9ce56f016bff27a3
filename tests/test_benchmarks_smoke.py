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
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
RUN = ROOT / "benchmarks" / "run.py"
ROBOT_KEYS = ("testbed", "panda", "large")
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
        timeout=600,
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
        "testbed tick, numba",
        "testbed tick, numpy",
        "testbed Pinocchio floor",
        "panda tick, numba",
        "large tick, numba",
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
        for backend in ("numba", "numpy", "floor"):
            s = entry[backend]
            for k in STAT_KEYS:
                assert k in s, (key, backend, k)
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


def test_stats_helper_on_known_samples():
    spec = importlib.util.spec_from_file_location("papc_benchmarks_run", RUN)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    s = bench.stats_us(np.arange(1, 102) * 1000.0)  # 1 .. 101 us
    assert s["median_us"] == 51.0
    assert math.isclose(s["p10_us"], 11.0)
    assert math.isclose(s["p90_us"], 91.0)
    assert s["min_us"] == 1.0 and s["samples"] == 101
