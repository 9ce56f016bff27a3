"""Nothing lost: atomic files, staged run folders, full disks and interrupts.

The guarantees (``papc/_io.py``): every file papc writes appears complete under
its name or not at all; a run's folder replaces an earlier one only as a whole
and only once the new run is complete; an error or an interrupt leaves every
earlier file byte for byte and no temporary file or folder; the error names the
file as the user knows it.
"""

from __future__ import annotations

import errno
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import papc
import papc._io as pio
import papc.plots
from papc import cli
from papc.exceptions import BudgetError, OutputError, ParameterError
from papc.sim import Log, Simulator

HERE = Path(__file__).resolve().parent
SCENARIO = """\
name = "held"
[robot]
name = "ur5"
[simulation]
dt = 1e-3
t1 = {t1}
[[levels]]
name = "tip"
tasks = [{{ type = "frame_position", frame = "tool0" }}]
gains = {{ kp = 100.0, kv = 20.0 }}
"""


def snapshot(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` (hidden ones too) with its bytes."""
    return {
        str(p.relative_to(folder)): p.read_bytes()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def scenario(tmp_path: Path, t1: float = 0.02) -> Path:
    path = tmp_path / "held.toml"
    path.write_text(SCENARIO.format(t1=t1))
    return path


@pytest.fixture(scope="module")
def log() -> Log:
    robot = papc.load_robot("dual_xyz", gravity=False, geometry=False)
    return Simulator(robot, None, dt=1e-3).run(np.zeros(6), np.zeros(6), 0.0, 0.01)


class FullDisk:
    """``open`` for papc._io whose files take ``room`` bytes, then ENOSPC.

    Writes that fit go through; the first that does not writes what fits (as a
    real disk would) and raises ``OSError(ENOSPC)``. ``only`` limits it to files
    whose path holds that text.
    """

    def __init__(self, room: int, only: str = "") -> None:
        self.room = room
        self.only = only
        self.hits: list[str] = []

    def __call__(self, file, mode="r", **kw):
        fh = open(file, mode, **kw)
        name = os.readlink(f"/proc/self/fd/{file}") if isinstance(file, int) else file
        if self.only and self.only not in str(name):
            return fh
        return _Limited(fh, self, str(name))


class _Limited:
    """A file whose ``write`` draws on a :class:`FullDisk`'s room."""

    def __init__(self, fh, disk: FullDisk, name: str) -> None:
        self._fh, self._disk, self._name = fh, disk, name

    def write(self, data):
        disk = self._disk
        if len(data) > disk.room:
            self._fh.write(data[: disk.room])
            disk.room = 0
            disk.hits.append(self._name)
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        disk.room -= len(data)
        return self._fh.write(data)

    def __getattr__(self, name):
        return getattr(self._fh, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return self._fh.__exit__(*exc)


# --------------------------------------------------------------------------- #
# one file
# --------------------------------------------------------------------------- #
def test_full_disk_keeps_the_earlier_log_and_names_the_file(log, tmp_path, monkeypatch):
    path = log.save(tmp_path / "log.npz")
    before = snapshot(tmp_path)
    monkeypatch.setattr(pio, "open", FullDisk(room=1000), raising=False)
    with pytest.raises(OutputError) as info:
        log.save(path)
    assert str(info.value).startswith(f"{path}: cannot write: ")
    assert "(ENOSPC)" in str(info.value) and "nothing was changed" in str(info.value)
    assert info.value.errno == errno.ENOSPC
    assert isinstance(info.value, OSError)
    assert snapshot(tmp_path) == before  # same bytes, no temporary file
    assert len(Log.load(path)) == len(log)


@pytest.mark.parametrize("writer", ["csv", "figure", "html", "json"])
def test_every_writer_is_atomic(log, tmp_path, monkeypatch, writer):
    target = tmp_path / {"csv": "a.csv", "figure": "a.png", "html": "a.html"}.get(
        writer, "a.json"
    )
    target.write_bytes(b"earlier run")

    def write():
        if writer == "csv":
            log.to_csv(target)
        elif writer == "figure":
            papc.plots.save_bode(target, 3.0, 0.01)
        elif writer == "html":
            pio.write_text(target, "<html>" + "x" * 100_000)
        else:
            pio.write_json(target, {"x": list(range(50_000))})

    monkeypatch.setattr(pio, "open", FullDisk(room=500), raising=False)
    with pytest.raises(OutputError, match=rf"^{target}: cannot write: .*ENOSPC"):
        write()
    assert snapshot(tmp_path) == {target.name: b"earlier run"}
    monkeypatch.undo()
    write()
    assert target.read_bytes() != b"earlier run"
    assert snapshot(tmp_path).keys() == {target.name}


def test_interrupt_while_writing_keeps_the_earlier_file(tmp_path):
    path = pio.write_text(tmp_path / "a.txt", "old")
    with pytest.raises(KeyboardInterrupt), pio.atomic_open(path, "w") as fh:
        fh.write("half of the new")
        raise KeyboardInterrupt
    assert snapshot(tmp_path) == {"a.txt": b"old"}


def test_written_files_have_the_usual_mode(tmp_path):
    mask = os.umask(0o022)
    os.umask(mask)
    path = pio.write_bytes(tmp_path / "a.bin", b"x")
    assert path.stat().st_mode & 0o777 == 0o666 & ~mask


def test_save_appends_npz_like_numpy(log, tmp_path):
    assert log.save(tmp_path / "run") == tmp_path / "run.npz"
    assert (tmp_path / "run.npz").is_file()


# --------------------------------------------------------------------------- #
# Log.load: a corrupt byte, a lying header
# --------------------------------------------------------------------------- #
def test_load_refuses_a_flipped_byte(log, tmp_path):
    path = log.save(tmp_path / "log.npz")
    data = bytearray(path.read_bytes())
    data[len(data) // 3] ^= 0xFF  # inside the stored arrays
    path.write_bytes(bytes(data))
    with pytest.raises(papc.FileFormatError, match=rf"^{path}: "):
        Log.load(path)


def test_load_round_trip_is_exact(log, tmp_path):
    back = Log.load(log.save(tmp_path / "log.npz"))
    for name in ("t", "q", "v", "tau", "x", "saturated", "rank_deficient"):
        assert np.array_equal(getattr(back, name), getattr(log, name))
    assert back.level_slices == log.level_slices


def test_load_refuses_arrays_above_the_budget(log, tmp_path, monkeypatch):
    path = log.save(tmp_path / "log.npz")
    monkeypatch.setenv("PAPC_MEMORY_BUDGET", "1k")
    with pytest.raises(BudgetError, match=rf"^{path}: arrays of \d+ members: needs"):
        Log.load(path)


def test_budget_variable(monkeypatch):
    from papc._checks import memory_budget

    monkeypatch.setenv("PAPC_MEMORY_BUDGET", "2G")
    assert memory_budget() == (2 * 1024**3, "PAPC_MEMORY_BUDGET=2G")
    monkeypatch.setenv("PAPC_MEMORY_BUDGET", "lots")
    with pytest.raises(ParameterError, match=r"^PAPC_MEMORY_BUDGET: expected a size"):
        memory_budget()


# --------------------------------------------------------------------------- #
# a run's folder
# --------------------------------------------------------------------------- #
def test_default_folder_is_fresh_each_run(tmp_path, monkeypatch, capsys):
    path = scenario(tmp_path)
    monkeypatch.chdir(tmp_path)
    for _ in range(3):
        assert cli.main(["run", str(path), "--quiet", "--no-figures"]) == 0
    names = sorted(p.name for p in (tmp_path / "papc_out").iterdir())
    assert names == ["held", "held-2", "held-3"]
    assert cli.main(["run", str(path), "--no-figures", "--overwrite"]) == 0
    assert "papc_out/held/log.npz" in capsys.readouterr().out
    assert sorted(p.name for p in (tmp_path / "papc_out").iterdir()) == names


def test_overwrite_replaces_the_folder_as_a_whole(tmp_path, capsys):
    path = scenario(tmp_path)
    out = tmp_path / "out"
    assert cli.main(["run", str(path), "--quiet", "--out", str(out), "--csv"]) == 0
    (out / "notes.txt").write_text("mine")
    assert cli.main(["run", str(path), "--quiet", "--out", str(out)]) == 1
    assert "expected a new or empty output folder" in capsys.readouterr().err
    argv = ["run", str(path), "--quiet", "--out", str(out), "--overwrite"]
    assert cli.main([*argv, "--no-figures"]) == 0
    # the new run only: no CSV, figure or notes of the earlier one
    names = {p.name for p in out.iterdir()}
    assert names == {".papc-run", "scenario.toml", "log.npz", "summary.txt"}
    assert {p.name for p in tmp_path.iterdir()} == {"held.toml", "out"}


def test_overwrite_never_replaces_a_folder_papc_did_not_write(tmp_path, capsys):
    path = scenario(tmp_path)
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("years of work")
    argv = ["run", str(path), "--quiet", "--no-figures", "--overwrite"]
    assert cli.main([*argv, "--out", str(mine)]) == 1
    err = capsys.readouterr().err
    assert "expected a papc output folder to overwrite (one with a .papc-run" in err
    assert snapshot(mine) == {"thesis.tex": b"years of work"}


@pytest.mark.parametrize("out", [".", "..", "sub/.."])
def test_the_current_folder_is_never_an_output_folder(tmp_path, monkeypatch, out):
    monkeypatch.chdir(tmp_path)
    path = scenario(tmp_path)
    before = snapshot(tmp_path)
    argv = ["run", str(path), "--quiet", "--no-figures", "--overwrite", "--out", out]
    assert cli.main(argv) == 1
    assert snapshot(tmp_path) == before


def test_failed_run_leaves_the_earlier_run_intact(tmp_path, monkeypatch, capsys):
    path = scenario(tmp_path)
    out = tmp_path / "out"
    assert cli.main(["run", str(path), "--quiet", "--out", str(out), "--csv"]) == 0
    before = snapshot(tmp_path)
    disk = FullDisk(room=2000, only="tracking.png")
    monkeypatch.setattr(pio, "open", disk, raising=False)
    argv = ["run", str(path), "--quiet", "--out", str(out), "--overwrite", "--csv"]
    assert cli.main(argv) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert disk.hits  # the figure hit the full disk, after the log and CSV
    assert len(err) == 1
    # named as the user knows it, not as its staged copy
    assert err[0].startswith(f"papc: error: {out / 'tracking.png'}: cannot write: ")
    assert "ENOSPC" in err[0] and ".papc-" not in err[0]
    assert snapshot(tmp_path) == before


def test_interrupted_run_leaves_the_earlier_run_intact(tmp_path, monkeypatch, capsys):
    path = scenario(tmp_path)
    out = tmp_path / "out"
    assert cli.main(["run", str(path), "--quiet", "--out", str(out)]) == 0
    before = snapshot(tmp_path)
    real = Log.to_csv

    def interrupted(self, p):
        real(self, p)
        raise KeyboardInterrupt  # Ctrl-C right after a file is complete

    monkeypatch.setattr(Log, "to_csv", interrupted)
    argv = ["run", str(path), "--quiet", "--out", str(out), "--overwrite", "--csv"]
    assert cli.main(argv) == 130
    assert capsys.readouterr().err.strip() == "papc: interrupted"
    assert snapshot(tmp_path) == before


def test_unwritable_folder_fails_before_simulating(tmp_path, monkeypatch, capsys):
    import papc.scenario

    path = scenario(tmp_path)
    ran = []
    monkeypatch.setattr(papc.scenario.Scenario, "run", lambda *a, **k: ran.append(1))
    blocker = tmp_path / "file"
    blocker.write_text("x")
    argv = ["run", str(path), "--quiet", "--out", str(blocker / "sub")]
    assert cli.main(argv) == 1
    err = capsys.readouterr().err
    assert f"{blocker / 'sub'}: cannot create the output folder" in err
    assert ran == []


def test_fresh_folder_taken_meanwhile_publishes_under_the_next_name(tmp_path):
    final = tmp_path / "run"
    with pio.RunFolder(final, fresh=True) as run:
        pio.write_text(run.path("a.txt"), "new")
        final.mkdir()
        (final / "other.txt").write_text("someone else's")
    assert run.final == tmp_path / "run-2"
    assert (tmp_path / "run-2" / "a.txt").read_text() == "new"
    assert (final / "other.txt").read_text() == "someone else's"


def test_taken_meanwhile_without_fresh_is_refused(tmp_path):
    final = tmp_path / "run"
    with pytest.raises(OutputError, match="expected a new or empty output folder"):
        with pio.RunFolder(final) as run:
            pio.write_text(run.path("a.txt"), "new")
            final.mkdir()
            (final / "other.txt").write_text("someone else's")
    assert snapshot(tmp_path) == {"run/other.txt": b"someone else's"}


def test_staged_paths_stay_inside(tmp_path):
    with pio.RunFolder(tmp_path / "run") as run:
        for bad in ("../x", "/etc/passwd", "a/../../x"):
            with pytest.raises(OutputError, match="expected a file name inside"):
                run.path(bad)
    assert snapshot(tmp_path).keys() == {"run/.papc-run"}  # nothing else written


def test_experiment_folder_is_replaced_only_when_complete(tmp_path, monkeypatch):
    import papc.experiment as exp

    out = tmp_path / "demo"
    with pio.RunFolder(out) as run:  # an earlier run
        pio.write_text(run.path("summary.json"), "{}")
    before = snapshot(tmp_path)

    def failing(*args, **kwargs):
        raise RuntimeError("the simulation failed")

    monkeypatch.setattr(exp, "build", failing)
    with pytest.raises(RuntimeError):
        exp.run_experiment(out, quick=True, overwrite=True)
    assert snapshot(tmp_path) == before


# --------------------------------------------------------------------------- #
# a real Ctrl-C and SIGTERM
# --------------------------------------------------------------------------- #
@pytest.mark.parametrize("sig, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_during_a_run_leaves_the_earlier_run_intact(tmp_path, sig, status):
    path = scenario(tmp_path, t1=0.02)
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": str(HERE.parent), "PYTHONUNBUFFERED": "1"}
    cmd = [sys.executable, "-m", "papc.cli", "run", str(path), "--out", str(out)]
    first = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)
    assert first.returncode == 0, first.stderr
    before = snapshot(tmp_path)
    path.write_text(SCENARIO.format(t1=600.0))  # long enough to be interrupted
    proc = subprocess.Popen(
        [*cmd, "--overwrite"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    for line in proc.stdout:  # wait until the simulation runs
        if line.startswith("  level 1"):
            break
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == status, err
    assert "Traceback" not in err
    assert err.strip().splitlines()[-1] in ("papc: interrupted", "papc: terminated")
    path.write_text(SCENARIO.format(t1=0.02))
    assert snapshot(tmp_path) == before  # no staged folder left, nothing changed
