"""The ``papc`` command: subcommands, outputs, exit codes, one-line errors."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from papc import cli
from papc.sim import Log

HERE = Path(__file__).resolve().parent
BAD = HERE / "scenarios_bad"
SUBCOMMANDS = ("demo", "run", "bode", "stability", "frames")


def one_error_line(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("papc: error: "), err
    assert "Traceback" not in err
    return lines[0]


def write(tmp_path: Path, text: str, name: str = "s.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


UR5_CONVENTIONAL = """
[robot]
name = "ur5"
q0 = [0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0]

[simulation]
t1 = 0.05
record_every = 5

[[levels]]
name = "tip"
tasks = [{ type = "frame_position", frame = "tool0" }]
gains = { kp = 400.0, kv = 40.0 }
"""


# --------------------------------------------------------------------------- #
# help and usage
# --------------------------------------------------------------------------- #
def test_help_lists_every_subcommand(capsys):
    assert cli.main(["--help"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: papc")
    for name in SUBCOMMANDS:
        assert f"\n    {name} " in out
    assert "examples:" in out and "exit status" in out


@pytest.mark.parametrize("name", SUBCOMMANDS)
def test_subcommand_help_has_description_and_examples(name, capsys):
    assert cli.main([name, "--help"]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"usage: papc {name}")
    assert "examples:" in out and f"papc {name}" in out.split("examples:")[1]


def test_run_help_lists_bundled_scenarios(capsys):
    assert cli.main(["run", "--help"]) == 0
    out = capsys.readouterr().out
    assert "panda_wiggle" in out and "ur5_circle" in out and "baxter_dual_arm" in out


def test_version(capsys):
    assert cli.main(["--version"]) == 0
    assert capsys.readouterr().out.startswith("papc ")


@pytest.mark.parametrize(
    "argv",
    [[], ["run"], ["bode", "--period", "3"], ["frobnicate"], ["run", "x", "--bogus"]],
)
def test_usage_errors_exit_2(argv, capsys):
    assert cli.main(argv) == 2
    assert "usage: papc" in capsys.readouterr().err


# --------------------------------------------------------------------------- #
# papc run
# --------------------------------------------------------------------------- #
BAD_MESSAGES = {
    "unknown_key.toml": "levels[0].gainz: unknown key 'gainz'; did you mean 'gains'?",
    "wrong_type.toml": (
        "levels[0].gains.kp: expected a number or a list of 3 numbers, got 'abc'"
    ),
    "unknown_frame.toml": (
        "levels[1].tasks[0].frame: no frame 'pand_hand' in panda; "
        "did you mean 'panda_hand'"
    ),
    "unknown_robot.toml": "robot.name: unknown robot 'pandaa'",
    "negative_gains.toml": "levels[0].aperiodic.kv: expected gains >= 0",
    "too_many_dims.toml": (
        "levels: task dimensions add up to 12 (3 + 3 + 6), expected at most n = 6"
    ),
    "malformed.toml": "invalid TOML: Expected ']' at the end of a table declaration "
    "(at line 2, column 7)",
    "missing_key.toml": "robot.name: missing required key",
    "bad_command_dim.toml": "levels[0].command: expected a list of 3 numbers",
    "bad_dt.toml": "simulation.dt: expected a number > 0 [s], got 0.0",
}


@pytest.mark.parametrize("name", sorted(BAD_MESSAGES))
def test_run_broken_scenarios_exit_1_with_one_line(name, tmp_path, capsys):
    path = BAD / name
    assert cli.main(["run", str(path), "--quiet", "--out", str(tmp_path)]) == 1
    cap = capsys.readouterr()
    line = one_error_line(cap.err)
    assert line.startswith(f"papc: error: {path}: ")
    assert BAD_MESSAGES[name] in line
    assert cap.out == ""
    assert not any(tmp_path.iterdir())  # nothing written


def test_every_broken_file_has_a_cli_test():
    assert {p.name for p in BAD.glob("*.toml")} == set(BAD_MESSAGES)


def test_run_missing_file(capsys):
    assert cli.main(["run", "no_such_file.toml"]) == 1
    line = one_error_line(capsys.readouterr().err)
    assert "no_such_file.toml: no such scenario file" in line


def test_run_writes_log_figure_and_csv(tmp_path, capsys):
    out = tmp_path / "out"
    argv = ["run", "ur5_circle", "--duration", "0.2", "--out", str(out), "--csv"]
    assert cli.main([*argv, "--quiet"]) == 0
    cap = capsys.readouterr()
    assert cap.out == "" and cap.err == ""
    names = {p.name for p in out.iterdir()} - {".papc-run"}
    want = {"log.npz", "log.csv", "tracking.png", "scenario.toml", "summary.txt"}
    assert names == want
    log = Log.load(out / "log.npz")
    assert len(log) == 20  # 0.2 s at dt = 1 ms, every 10th step
    assert log.t[0] == -8.0 and math.isclose(log.t[-1], -8.0 + 0.19)
    assert log.level_names == ("tool position",)
    header = (out / "log.csv").read_text().splitlines()[0]
    assert header.startswith("t [s],q[shoulder_pan_joint] [rad]")
    assert len((out / "log.csv").read_text().splitlines()) == 21
    assert (out / "tracking.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (out / "scenario.toml").read_text() == (
        HERE.parent / "examples" / "scenarios" / "ur5_circle.toml"
    ).read_text()


def test_run_prints_a_summary(tmp_path, capsys):
    path = write(tmp_path, UR5_CONVENTIONAL)
    out = tmp_path / "o"
    assert cli.main(["run", str(path), "--out", str(out), "--no-figures"]) == 0
    text = capsys.readouterr().out
    assert "scenario 's': ur5, n = 6, t = 0 .. 0.05 s, dt = 0.001 s" in text
    assert "10 samples, t = 0 .. 0.045 s" in text
    assert "level 1 'tip' (conventional): final error" in text
    assert f"wrote:\n  {out / 'scenario.toml'}\n  {out / 'log.npz'}" in text
    names = {p.name for p in out.iterdir()}
    assert names == {".papc-run", "scenario.toml", "log.npz", "summary.txt"}
    assert (out / "summary.txt").read_text().splitlines()[0] in text
    # the printed final error is the log's |command - x| (held still: tiny)
    log = Log.load(out / "log.npz")
    err = np.linalg.norm(log.periodic_command[-1] - log.x[-1])
    assert f"final error {err:.3g} m" in text


def test_run_default_output_folder(tmp_path, monkeypatch, capsys):
    path = write(tmp_path, UR5_CONVENTIONAL, "held.toml")
    monkeypatch.chdir(tmp_path)
    assert cli.main(["run", str(path), "--quiet", "--no-figures"]) == 0
    assert (tmp_path / "papc_out" / "held" / "log.npz").is_file()
    path = write(tmp_path, UR5_CONVENTIONAL + '\n[output]\ndir = "mine"\ncsv = true\n')
    assert cli.main(["run", str(path), "--quiet", "--no-figures"]) == 0
    assert {p.name for p in (tmp_path / "mine").iterdir()} == {
        ".papc-run",
        "scenario.toml",
        "log.npz",
        "log.csv",
        "summary.txt",
    }


def test_run_html(tmp_path, capsys):
    out = tmp_path / "h"
    argv = ["run", "ur5_circle", "--duration", "0.05", "--html", "--quiet"]
    assert cli.main([*argv, "--no-figures", "--out", str(out)]) == 0
    cap = capsys.readouterr()
    assert cap.err == ""  # the push is drawn on its frame: no warning
    page = (out / "animation.html").read_text()
    assert page.lstrip().lower().startswith("<!doctype html")
    assert len(page) > 10_000


def test_run_output_folder_is_a_file(tmp_path, capsys):
    path = write(tmp_path, UR5_CONVENTIONAL)
    blocker = write(tmp_path, "x", "blocker")
    assert cli.main(["run", str(path), "--quiet", "--out", str(blocker)]) == 1
    line = one_error_line(capsys.readouterr().err)
    assert str(blocker) in line


def test_run_warnings_are_one_line(tmp_path, capsys):
    text = UR5_CONVENTIONAL.replace(
        "[[levels]]", "[controller]\ntorque_limit = 1.0\n\n[[levels]]"
    )
    path = write(tmp_path, text)
    out = tmp_path / "o"
    assert (
        cli.main(["run", str(path), "--quiet", "--no-figures", "--out", str(out)]) == 0
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert err[0].startswith("papc: warning: t = 0.0000 s: torque saturated on joints")
    assert Log.load(out / "log.npz").saturated.all()


def test_run_interrupted_exits_130(monkeypatch, capsys):
    import papc.scenario

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(papc.scenario, "load_scenario", interrupted)
    assert cli.main(["run", "ur5_circle"]) == 130
    assert capsys.readouterr().err.strip() == "papc: interrupted"


def _fake_viewer(monkeypatch, calls):
    import papc.viz

    class Viewer:
        window = SimpleNamespace(zmq_url="tcp://127.0.0.1:6000")

        def url(self):
            return "http://127.0.0.1:7000/static/"

    def live(robot, log=None, **kw):
        calls.append(("live", robot.name, None if log is None else len(log), kw))
        return SimpleNamespace(viewer=Viewer())

    def play(viz, robot, log, **kw):
        calls.append(("play", robot.name, len(log), sorted(kw)))

    monkeypatch.setattr(papc.viz, "live", live)
    monkeypatch.setattr(papc.viz, "play", play)
    monkeypatch.setattr(papc.viz, "close_viewer", lambda viz: calls.append("close"))
    monkeypatch.setattr(sys, "stdin", SimpleNamespace(isatty=lambda: False))


def test_run_live_plays_the_log(tmp_path, monkeypatch, capsys):
    calls = []
    _fake_viewer(monkeypatch, calls)
    argv = ["run", "ur5_circle", "--duration", "0.05", "--live", "--no-figures"]
    argv += ["--exit-after-playback"]
    assert cli.main([*argv, "--out", str(tmp_path)]) == 0
    assert calls == [
        ("live", "ur5", None, {"host": "127.0.0.1"}),
        ("play", "ur5", 5, ["push_frames"]),
        "close",
    ]
    out = capsys.readouterr().out
    assert out.count("http://127.0.0.1:7000/static/") == 1  # the URL once
    assert "serving" not in out


def test_run_live_serves_until_ctrl_c(tmp_path, monkeypatch, capsys):
    import time

    calls = []
    _fake_viewer(monkeypatch, calls)

    def sleep(seconds):
        calls.append("sleep")
        raise KeyboardInterrupt  # the user's Ctrl-C while serving

    monkeypatch.setattr(time, "sleep", sleep)
    argv = ["run", "ur5_circle", "--duration", "0.05", "--live", "--no-figures"]
    argv += ["--host", "0.0.0.0", "--out", str(tmp_path)]
    assert cli.main(argv) == 0  # Ctrl-C is the normal end of serving
    assert calls[0] == ("live", "ur5", None, {"host": "0.0.0.0"})
    assert calls[-2:] == ["sleep", "close"]
    assert "serving the viewer until Ctrl-C" in capsys.readouterr().out


def test_log_summary_numbers():
    t = np.arange(4) * 0.5
    x = np.zeros((4, 3))
    pc = np.tile([3.0, 4.0, 0.0], (4, 1))
    pc[:, 2] = [0.0, 0.0, 2.0, 1.0]
    log = SimpleNamespace(
        t=t,
        x=x,
        periodic_command=pc,
        aperiodic_command=np.zeros((4, 3)),
        periodic=x,
        units=("m", "m", "rad"),
        level_names=("a",),
        level_slices=((0, 3),),
        separated=(True,),
    )
    lines = cli.log_summary(log)
    assert lines[0] == "4 samples, t = 0 .. 1.5 s"
    rms_rad = math.sqrt((4 + 1) / 4)
    assert lines[1] == (
        f"level 1 'a' (separated): final error 5 m, 1 rad; RMS 5 m, {rms_rad:.3g} rad; "
        f"periodic-part RMS 5 m, {rms_rad:.3g} rad"
    )


# --------------------------------------------------------------------------- #
# papc bode / stability / frames / demo
# --------------------------------------------------------------------------- #
def test_bode_writes_a_figure(tmp_path, capsys):
    out = tmp_path / "b.png"
    argv = ["bode", "--period", "3", "--rho", "0.01", "--dt", "1e-3", "--out", str(out)]
    assert cli.main(argv) == 0
    assert capsys.readouterr().out.strip() == f"wrote {out}"
    assert out.read_bytes()[:4] == b"\x89PNG"


def test_bode_bad_rho(tmp_path, capsys):
    argv = ["bode", "--period", "3", "--rho", "-1", "--out", str(tmp_path / "b.png")]
    assert cli.main(argv) == 1
    assert "rho" in one_error_line(capsys.readouterr().err)


def harmonic_condition(kpp, kpv, kap, kav, period, k_max=50) -> bool:
    """Necessary condition (METHOD.md): > 0 at every harmonic w_k = 2 pi k / Pi."""
    w2 = (2 * math.pi * np.arange(1, k_max) / period) ** 2
    return bool(np.all((kpp - w2) * (kap - w2) + kpv * kav * w2 > 0))


def test_stability_from_gains_json(capsys):
    # the harmonic condition fails at w = 2 pi (k = 2): the loop must be unstable
    assert not harmonic_condition(400, 40, 9, 6, 2.0)
    argv = ["stability", "--kpp", "400", "--kpv", "40", "--kap", "9", "--kav", "6"]
    assert cli.main([*argv, "--period", "2", "--rho", "0.1", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["hurwitz"] is True
    assert data["exact_stable"] is False
    assert data["theorem1_conditions_met"] is False
    assert data["rhp_roots"][0] > 0 and data["rightmost_root"][0][0] > 0


def test_stability_from_gains_text(capsys):
    assert harmonic_condition(100, 20, 25, 10, 2.0)
    argv = ["stability", "--kpp", "100,100", "--kpv", "20", "--kap", "25", "--kav"]
    assert (
        cli.main([*argv, "10", "--period", "2", "--rho", "0.02", "--dt", "1e-3"]) == 0
    )
    out = capsys.readouterr().out
    assert out.count("   100     20       25     10 |") == 2  # two coordinates
    assert "Exact test (argument principle):        yes" in out
    assert "Sampled loop at dt = 0.001 s:" in out


def test_stability_of_a_scenario(capsys):
    assert cli.main(["stability", "ur5_circle", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["exact_stable"] is True and data["hurwitz"] is True
    (lv,) = data["levels"]
    assert lv["level"] == 0 and lv["name"] == "tool position"
    assert lv["period"] == 4.0 and lv["rho"] == 0.01 and lv["dt"] == 1e-3
    assert [c["kpp"] for c in lv["coordinates"]] == [100.0] * 3
    assert [c["kav"] for c in lv["coordinates"]] == [10.0] * 3
    assert lv["sampled_stable"] is True
    assert cli.main(["stability", "panda_wiggle"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("== level 2 'hand orientation'")


def test_stability_errors(tmp_path, capsys):
    assert cli.main(["stability", "--kpp", "400"]) == 2
    err = capsys.readouterr().err
    assert "missing --kpv --kap --kav --period --rho" in err
    assert cli.main(["stability", "ur5_circle", "--kpp", "1"]) == 2
    assert "not both" in capsys.readouterr().err
    assert cli.main(["stability", "--kpp", "a,b"]) == 2
    assert "expected a number or comma-separated numbers" in capsys.readouterr().err
    path = write(tmp_path, UR5_CONVENTIONAL)
    assert cli.main(["stability", str(path)]) == 1
    assert "no separated level" in one_error_line(capsys.readouterr().err)
    argv = ["stability", "--kpp", "1", "--kpv", "1", "--kap", "-1", "--kav", "1"]
    assert cli.main([*argv, "--period", "1", "--rho", "0.1"]) == 1
    one_error_line(capsys.readouterr().err)


def test_frames_text_and_json(capsys):
    assert cli.main(["frames", "ur5"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("ur5: nq = 6, nv = 6")
    assert "shoulder_pan_joint   revolute z" in out
    assert "  tool0 " in out
    assert cli.main(["frames", "ur5", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["nv"] == 6 and len(data["joints"]) == 6
    assert data["joints"][2]["name"] == "elbow_joint"
    assert data["joints"][2]["type"] == "revolute y"
    assert data["joints"][0]["effort"] == [150.0]
    tool = next(f for f in data["frames"] if f["name"] == "tool0")
    assert tool["parent_joint"] == "wrist_3_joint"


def test_frames_locked_joints_and_actuators(capsys):
    argv = ["frames", "panda", "--json", "--locked-joints"]
    assert cli.main([*argv, "panda_finger_joint1", "panda_finger_joint2"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["nv"] == 7
    assert all("finger_joint" not in j["name"] for j in data["joints"])
    assert cli.main(["frames", "dual_xyz"]) == 0
    out = capsys.readouterr().out
    assert "control coordinates (actuators): th1, th2, z1, th3, th4, z2" in out
    assert "prismatic z" in out


def test_frames_errors(capsys):
    assert cli.main(["frames", "pandaa"]) == 1
    assert "did you mean 'panda'" in one_error_line(capsys.readouterr().err)
    assert cli.main(["frames", "ur5", "--locked-joints", "elbow"]) == 1
    assert "did you mean 'elbow_joint'" in one_error_line(capsys.readouterr().err)


def test_demo_prints_headline_numbers(tmp_path, monkeypatch, capsys):
    import papc.experiment

    seen = {}

    def fake(out_dir, *, quick=False, progress=None, overwrite=False):
        seen.update(out_dir=out_dir, quick=quick, progress=progress)
        seen["overwrite"] = overwrite
        tasks = [
            {"task": "L1 relative x", "measured": 1e-4, "realized": True},
            {"task": "L2 upper z", "realized": False, "note": "not exercised"},
        ]
        return {
            "methods": {
                "conventional": {"tasks_realized": 6, "tasks_evaluated": 10},
                "proposed": {
                    "tasks_realized": 9,
                    "tasks_evaluated": 10,
                    "tasks": tasks,
                },
            },
            "files": [str(Path(out_dir) / "summary.json")],
        }

    monkeypatch.setattr(papc.experiment, "run_experiment", fake)
    assert cli.main(["demo", "--quick", "--out", str(tmp_path), "--quiet"]) == 0
    assert seen == {
        "out_dir": tmp_path,
        "quick": True,
        "progress": False,
        "overwrite": False,
    }
    out = capsys.readouterr().out
    assert out.splitlines() == [
        "conventional: 6 of 10 tasks realized",
        "proposed: 9 of 10 tasks realized",
    ]
    assert cli.main(["demo", "--out", str(tmp_path)]) == 0
    assert seen["quick"] is False and seen["progress"] is True
    out = capsys.readouterr().out
    assert "  [x] L1 relative x (0.0001)" in out
    assert "  [ ] L2 upper z - not exercised" in out
    assert f"wrote:\n  {tmp_path / 'summary.json'}" in out


def test_demo_defensive_about_the_summary(monkeypatch, tmp_path, capsys):
    import papc.experiment

    monkeypatch.setattr(
        papc.experiment,
        "run_experiment",
        lambda out, **kw: {"methods": {"odd": {}}},
    )
    assert cli.main(["demo", "--out", str(tmp_path), "--quiet"]) == 0
    assert capsys.readouterr().out.strip() == "odd: ? tasks realized"


# --------------------------------------------------------------------------- #
# the installed command
# --------------------------------------------------------------------------- #
def test_console_script_and_module():
    proc = subprocess.run(
        [sys.executable, "-m", "papc.cli", "--help"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("usage: papc")
    exe = shutil.which("papc") or str(Path(sys.executable).parent / "papc")
    if not Path(exe).exists():
        pytest.skip("the papc console script is not installed")
    proc = subprocess.run(
        [exe, "frames", "nosuchrobot"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 1
    one_error_line(proc.stderr)
