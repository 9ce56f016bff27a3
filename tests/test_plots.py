"""Tests of papc.plots: Bode figure, tracking and comparison figures, errors."""

from __future__ import annotations

import math
import subprocess
import sys
import types

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from papc.exceptions import PapcError, ParameterError, ShapeError
from papc.plots import (
    bode_figure,
    comparison_figure,
    save_bode,
    save_figure,
    tracking_figure,
)

PERIOD = 3.0
W0 = 2 * math.pi / PERIOD
DT = 4e-3
PUSH = (6.0, 7.0)

# ----------------------------------------------------------------- helpers


def fake_log(separated: bool = True, yield_gain: float = 1.0) -> types.SimpleNamespace:
    """Two levels of three coordinates; the second separated; a 1 s push at 6 s."""
    t = np.arange(0.0, 12.0, DT)
    n = t.shape[0]
    cmd = np.zeros((n, 6))
    cmd[:, 2] = -0.1
    cmd[:, 3] = -0.05 * np.sin(W0 * t)
    cmd[:, 4] = 0.3 - 0.05 * (1 - np.cos(W0 * t))
    cmd[:, 5] = 0.1 * np.sin(W0 * t)
    push = np.zeros((n, 3))
    win = (t >= PUSH[0]) & (t <= PUSH[1])
    push[win, 0] = 20.0 * np.sin(np.pi * (t[win] - PUSH[0])) + 1.0
    bump = yield_gain * 0.02 * np.exp(-((t - 6.5) ** 2) / 0.2) * (t > 6.0)
    x = cmd.copy()
    x[:, 2] += 0.01  # the ball
    x[:, 3] += bump
    zbar = x + 1e-4
    periodic = zbar.copy()
    aperiodic = np.zeros_like(zbar)
    if separated:
        periodic[:, 3:] = cmd[:, 3:] + 0.001 * np.cos(3 * W0 * t)[:, None]
        aperiodic[:, 3:] = zbar[:, 3:] - periodic[:, 3:]
    return types.SimpleNamespace(
        t=t,
        x=x,
        zbar=zbar,
        periodic=periodic,
        aperiodic=aperiodic,
        periodic_command=cmd,
        aperiodic_command=np.zeros_like(cmd) + 0.002 * separated,
        level_slices=[(0, 3), (3, 6)],
        level_names=["grasp", "upper position"],
        labels=["x1-x2", "y1-y2", "z1-z2", "x1", "y1", "z1"],
        units=["m", "m", "m", "m", "m", "rad"],
        separated=[False, separated],
        forces={"push": push},
    )


def data_lines(ax):
    return [ln for ln in ax.get_lines() if ln.get_gid() != "harmonic"]


def by_gid(ax, gid):
    (line,) = [ln for ln in ax.get_lines() if ln.get_gid() == gid]
    return np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)


def fp_independent(w, period, rho):
    """Fp(jw) = rho / (rho + j (2/Pi) tan(w Pi / 2)), not the exp form of pasf."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return rho / (rho + 1j * (2 / period) * np.tan(w * period / 2))


def rendered(fig: Figure) -> np.ndarray:
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())


def n_colours(img: np.ndarray) -> int:
    rgb = img[..., :3].reshape(-1, 3).astype(np.uint32)
    return np.unique(rgb[:, 0] << 16 | rgb[:, 1] << 8 | rgb[:, 2]).size


@pytest.fixture(scope="module")
def log():
    return fake_log()


@pytest.fixture(scope="module")
def bode():
    return bode_figure(PERIOD, 0.01, dt=1e-3)


# ------------------------------------------------------------------- Bode


def test_bode_layout(bode):
    ax_mag, ax_ph = bode.axes
    assert isinstance(bode, Figure)
    assert ax_mag.get_xscale() == "log" and ax_ph.get_xscale() == "log"
    assert ax_mag.get_ylabel() == "gain [dB]"
    assert ax_ph.get_ylabel() == "phase [deg]"
    assert "[rad/s]" in ax_ph.get_xlabel()
    gids = sorted(ln.get_gid() for ln in data_lines(ax_mag))
    assert gids == ["Fa", "Fa_discrete", "Fp", "Fp_discrete"]
    marks = [ln for ln in ax_mag.get_lines() if ln.get_gid() == "harmonic"]
    assert np.allclose(sorted(m.get_xdata()[0] for m in marks), W0 * np.arange(1, 6))
    lo, hi = ax_mag.get_xlim()
    assert lo == pytest.approx(W0 / 10) and hi == pytest.approx(5.5 * W0)
    title = bode.get_suptitle()
    assert "3 s" in title and "0.01 rad/s" in title


def test_bode_gain_reaches_0db_at_harmonics_and_floor_between(bode):
    w, db = by_gid(bode.axes[0], "Fp")
    for k in range(1, 6):
        i = np.argmin(np.abs(w - k * W0))
        assert w[i] == pytest.approx(k * W0, rel=1e-12)
        assert abs(db[i]) < 1e-6
    for k in range(5):  # odd half-harmonics (2k + 1) pi / Pi: Fp = 0
        i = np.argmin(np.abs(w - (k + 0.5) * W0))
        assert w[i] == pytest.approx((k + 0.5) * W0, rel=1e-12)
        assert db[i] <= -79.9
    # Fa is complementary: 0 dB midway, floor at the harmonics.
    wa, dba = by_gid(bode.axes[0], "Fa")
    i = np.argmin(np.abs(wa - 2.5 * W0))
    assert abs(dba[i]) < 1e-6
    i = np.argmin(np.abs(wa - 2 * W0))
    assert dba[i] <= -79.9


def test_bode_curve_matches_independent_formula(bode):
    w, db = by_gid(bode.axes[0], "Fp")
    ref = 20 * np.log10(np.maximum(np.abs(fp_independent(w, PERIOD, 0.01)), 1e-4))
    assert np.max(np.abs(db - ref)) < 1e-6
    _, ph = by_gid(bode.axes[1], "Fp")
    ref_ph = np.degrees(np.angle(fp_independent(w, PERIOD, 0.01)))
    ok = np.abs(ref) < 60  # the phase is ill-defined where Fp ~ 0
    assert np.max(np.abs(ph[ok] - ref_ph[ok])) < 1e-6


def test_bode_grid_resolves_narrow_pass_bands(bode):
    rho = 0.01
    hw = (2 / PERIOD) * math.atan(rho * PERIOD / 2)  # -3 dB half-width ~ rho
    w, db = by_gid(bode.axes[0], "Fp")
    assert np.all(np.diff(w) > 0)
    for k in range(1, 6):
        inside = np.abs(w - k * W0) <= hw
        assert inside.sum() >= 50
        for edge in (k * W0 - hw, k * W0 + hw):
            assert np.interp(edge, w, db) == pytest.approx(-3.0103, abs=0.02)


def test_bode_discrete_overlay_matches_whole_delay():
    fig = bode_figure(0.5, 1.0, dt=0.02, n_harmonics=3)  # L = 25 samples exactly
    w, db = by_gid(fig.axes[0], "Fp")
    wd, dbd = by_gid(fig.axes[0], "Fp_discrete")
    assert wd.max() < math.pi / 0.02  # only below Nyquist
    assert np.max(np.abs(np.interp(wd, w, db) - dbd)) < 1e-6
    marks = [ln for ln in fig.axes[0].get_lines() if ln.get_gid() == "harmonic"]
    assert len(marks) == 3


def test_bode_options_and_no_overlay():
    fig = bode_figure(2.0, 0.5, omega_min=0.01, omega_max=20.0)
    assert fig.axes[0].get_xlim() == pytest.approx((0.01, 20.0))
    w, db = by_gid(fig.axes[0], "Fp")
    assert w[0] == pytest.approx(0.01) and w[-1] == pytest.approx(20.0)
    # DC pass band: |Fp(j rho_3dB)| = -3 dB at w = (2/Pi) atan(rho Pi / 2).
    edge = (2 / 2.0) * math.atan(0.5 * 2.0 / 2)
    assert np.interp(edge, w, db) == pytest.approx(-3.0103, abs=0.02)
    assert sorted(ln.get_gid() for ln in data_lines(fig.axes[0])) == ["Fa", "Fp"]


def test_save_bode_png(tmp_path):
    out = save_bode(tmp_path / "sub" / "bode.png", PERIOD, 0.01)
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(data) > 10_000


# --------------------------------------------------------------- tracking


def test_tracking_layout_and_lines(log):
    fig = tracking_figure(log, title="proposed")
    assert fig.get_suptitle() == "proposed"
    axes = fig.axes
    assert len(axes) == 6
    # level 0 (conventional): command + x; level 1 (separated): 4 parts + x
    assert [len(ax.get_lines()) for ax in axes] == [2, 2, 2, 5, 5, 5]
    assert [ax.get_ylabel() for ax in axes] == [
        "x1-x2 [m]",
        "y1-y2 [m]",
        "z1-z2 [m]",
        "x1 [m]",
        "y1 [m]",
        "z1 [rad]",
    ]
    assert [ax.get_xlabel() for ax in axes] == ["", "", "time [s]"] * 2
    assert "grasp" in axes[0].get_title() and "conventional" in axes[0].get_title()
    assert "separated" in axes[3].get_title()
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert {"command", "response $x$", "push", "periodic command"} <= set(labels)
    assert len(labels) == len(set(labels)) == 7


def test_tracking_line_data_is_the_log(log):
    fig = tracking_figure(log)
    ax0, ax3 = fig.axes[0], fig.axes[3]
    by_label = {ln.get_label(): ln for ln in ax3.get_lines()}
    np.testing.assert_array_equal(by_label["response $x$"].get_ydata(), log.x[:, 3])
    np.testing.assert_array_equal(
        by_label[r"periodic part $\bar z_p$"].get_ydata(), log.periodic[:, 3]
    )
    np.testing.assert_array_equal(
        by_label["aperiodic command"].get_ydata(), log.aperiodic_command[:, 3]
    )
    cmd = {ln.get_label(): ln for ln in ax0.get_lines()}["command"]
    np.testing.assert_array_equal(cmd.get_ydata(), log.periodic_command[:, 0])


def test_tracking_push_span(log):
    fig = tracking_figure(log)
    for ax in fig.axes:
        spans = [p for p in ax.patches if p.get_gid() == "push"]
        assert len(spans) == 1
        # axvspan: x in data coordinates (patch transform maps the unit path)
        p = spans[0]
        xs = p.get_patch_transform().transform(p.get_path().vertices)[:, 0]
        assert xs.min() == pytest.approx(PUSH[0], abs=DT)
        assert xs.max() == pytest.approx(PUSH[1], abs=DT)


def test_tracking_without_parts_shows_total_command(log):
    fig = tracking_figure(log, show_parts=False)
    assert [len(ax.get_lines()) for ax in fig.axes] == [2] * 6
    cmd = {ln.get_label(): ln for ln in fig.axes[4].get_lines()}["command"]
    np.testing.assert_allclose(
        cmd.get_ydata(), log.periodic_command[:, 4] + log.aperiodic_command[:, 4]
    )


def test_tracking_t_range_and_decimation(log):
    fig = tracking_figure(log, t_range=(5.0, 8.0), max_points=200)
    ax = fig.axes[3]
    assert ax.get_xlim() == pytest.approx((5.0, 8.0))
    xs = np.asarray(ax.get_lines()[0].get_xdata())
    assert len(xs) <= 201
    assert xs[0] <= 5.0 and xs[-1] >= 8.0 - DT
    assert xs[0] >= 5.0 - 2 * DT and xs[-1] <= 8.0 + 2 * DT


def test_tracking_png_is_not_blank(log, tmp_path):
    fig = tracking_figure(log, title="proposed")
    img = rendered(fig)
    assert img.shape[2] == 4
    assert n_colours(img) > 200
    out = save_figure(fig, tmp_path / "track.png", dpi=100)
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(data) > 10_000
    # A blank figure renders to essentially one colour: the check can fail.
    blank = Figure()
    FigureCanvasAgg(blank)
    assert n_colours(rendered(blank)) < 5


def test_tracking_single_level_single_sample():
    lg = fake_log()
    for name in ("x", "zbar", "periodic", "aperiodic"):
        setattr(lg, name, getattr(lg, name)[:1, :3])
    lg.periodic_command = lg.periodic_command[:1, :3]
    lg.aperiodic_command = lg.aperiodic_command[:1, :3]
    lg.t = lg.t[:1]
    lg.forces = {}
    lg.level_slices, lg.level_names, lg.separated = [(0, 3)], ["a"], [True]
    lg.labels, lg.units = lg.labels[:3], lg.units[:3]
    fig = tracking_figure(lg)
    assert len(fig.axes) == 3


# -------------------------------------------------------------- comparison


def test_comparison_figure():
    a, b = fake_log(separated=False, yield_gain=0.3), fake_log(yield_gain=1.0)
    fig = comparison_figure(a, b)
    axes = fig.axes
    assert len(axes) == 4
    assert [len(ax.get_lines()) for ax in axes] == [3, 3, 3, 2]
    assert [ax.get_ylabel() for ax in axes] == [
        "x1 [m]",
        "y1 [m]",
        "z1 [rad]",
        "push |F| [N]",
    ]
    lo, hi = axes[-1].get_xlim()
    assert lo < PUSH[0] and hi > PUSH[1] and hi - lo < 12.0 - DT
    # Peak deviation in the legend, computed independently.
    inside = (a.t >= lo) & (a.t <= hi)
    dev_a = np.max(np.abs(a.x[inside, 3] - a.periodic_command[inside, 3]))
    cmd_b = b.periodic_command[:, 3] + b.aperiodic_command[:, 3]
    dev_b = np.max(np.abs(b.x[inside, 3] - cmd_b[inside]))
    labels = [ln.get_label() for ln in axes[0].get_lines()]
    assert labels[1] == f"conventional (peak dev. {dev_a:.3g} m)"
    assert labels[2] == f"proposed (peak dev. {dev_b:.3g} m)"
    assert dev_b > dev_a
    f_line = axes[-1].get_lines()[0]
    xs = np.asarray(f_line.get_xdata())
    mag = np.linalg.norm(a.forces["push"], axis=1)
    np.testing.assert_allclose(f_line.get_ydata(), np.interp(xs, a.t, mag))
    assert n_colours(rendered(fig)) > 200


def test_comparison_other_level_and_range(log):
    fig = comparison_figure(log, log, names=("A", "B"), level=0, t_range=(1, 2))
    assert fig.axes[0].get_ylabel() == "x1-x2 [m]"
    assert fig.axes[-1].get_xlim() == pytest.approx((1.0, 2.0))
    assert "A vs B" in fig.axes[0].get_title()


def test_comparison_without_push_shows_whole_run():
    a = fake_log()
    a.forces = {}
    fig = comparison_figure(a, a)
    assert len(fig.axes[-1].get_lines()) == 0
    assert fig.axes[-1].get_xlim() == pytest.approx((0.0, a.t[-1]))


# ------------------------------------------------------------------ misc


def test_no_pyplot_import():
    code = "import sys, papc.plots; print('matplotlib.pyplot' in sys.modules)"
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    )
    assert out.stdout.strip() == "False"


# ----------------------------------------------------------------- errors


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"period": 0.0}, "period: expected a finite number > 0"),
        ({"period": float("nan")}, "period: expected"),
        ({"rho": -1.0}, "rho: expected a finite number > 0"),
        ({"dt": 0.0}, "dt: expected a finite number > 0"),
        ({"dt": 5.0}, "dt: expected dt <= period"),
        ({"omega_min": 10.0, "omega_max": 1.0}, "expected omega_min < omega_max"),
        ({"omega_max": -1.0}, "omega_max: expected"),
        ({"n_harmonics": 0}, "n_harmonics: expected an integer >= 1"),
        ({"n_harmonics": True}, "n_harmonics: expected an integer >= 1"),
        ({"db_floor": 0.0}, "db_floor: expected a finite number < 0"),
        ({"db_floor": "low"}, "db_floor: expected a number < 0"),
    ],
)
def test_bode_errors(kw, match):
    args = {"period": PERIOD, "rho": 0.01}
    args.update(kw)
    period, rho = args.pop("period"), args.pop("rho")
    with pytest.raises(ParameterError, match=match):
        bode_figure(period, rho, **args)


def test_save_errors(tmp_path):
    with pytest.raises(ParameterError, match="fig: expected a matplotlib Figure"):
        save_figure("fig", tmp_path / "a.png")
    with pytest.raises(ParameterError, match="dpi: expected a finite number > 0"):
        save_figure(Figure(), tmp_path / "a.png", dpi=0)
    with pytest.raises(ParameterError, match="rho: expected"):
        save_bode(tmp_path / "b.png", PERIOD, 0.0)


def test_missing_log_field_is_clear():
    lg = fake_log()
    del lg.zbar
    with pytest.raises(
        ParameterError, match="log: expected an object with attribute 'zbar'"
    ):
        tracking_figure(lg)
    with pytest.raises(PapcError, match="log_b: expected an object with attribute"):
        comparison_figure(fake_log(), lg)
    with pytest.raises(ParameterError, match="attribute 't'"):
        tracking_figure(object())


def _broken(**changes):
    lg = fake_log()
    for k, v in changes.items():
        setattr(lg, k, v(lg) if callable(v) else v)
    return lg


@pytest.mark.parametrize(
    ("changes", "exc", "match"),
    [
        ({"t": lambda lg: lg.t[:-1]}, ShapeError, r"log.x: expected shape \(2999, m\)"),
        ({"t": lambda lg: lg.t[::-1].copy()}, ParameterError, "non-decreasing"),
        ({"t": lambda lg: lg.t[:, None]}, ShapeError, r"log.t: expected shape \(N,\)"),
        ({"t": lambda lg: np.where(lg.t > 1, np.nan, lg.t)}, ParameterError, "finite"),
        ({"zbar": lambda lg: lg.zbar[:, :5]}, ShapeError, r"log.zbar: expected shape"),
        ({"x": "abc"}, ShapeError, "log.x: expected a numeric array"),
        ({"level_slices": [(0, 3), (3, 7)]}, ParameterError, "level_slices"),
        ({"level_slices": [3]}, ParameterError, r"\(start, stop\) pairs"),
        ({"level_slices": []}, ParameterError, "expected at least one level"),
        ({"units": None}, ParameterError, "log.units: expected a list, got NoneType"),
        ({"labels": ["a"]}, ShapeError, "log.labels: expected 6 entries, got 1"),
        ({"separated": [True]}, ShapeError, "log.separated: expected 2 entries"),
        ({"forces": [1, 2]}, ParameterError, "log.forces: expected a dict"),
        ({"forces": {"p": np.zeros((5, 3))}}, ShapeError, r"forces\['p'\]"),
        ({"forces": {"p": object()}}, ShapeError, r"forces\['p'\]: expected a numeric"),
    ],
)
def test_malformed_log(changes, exc, match):
    with pytest.raises(exc, match=match):
        tracking_figure(_broken(**changes))


@pytest.mark.parametrize(
    ("t_range", "match"),
    [
        ((2.0, 1.0), "t_range: expected finite t_start < t_stop"),
        ((1.0, 1.0), "t_range: expected finite t_start < t_stop"),
        ((float("nan"), 1.0), "t_range: expected finite"),
        ("ab", r"t_range: expected \(t_start, t_stop\)"),
        ((1.0, 2.0, 3.0), r"t_range: expected \(t_start, t_stop\)"),
        (5.0, r"t_range: expected \(t_start, t_stop\)"),
        ((100.0, 200.0), "overlapping the log's time span"),
    ],
)
def test_t_range_errors(log, t_range, match):
    with pytest.raises(ParameterError, match=match):
        tracking_figure(log, t_range=t_range)
    with pytest.raises(ParameterError, match=match):
        comparison_figure(log, log, t_range=t_range)


def test_comparison_argument_errors(log):
    with pytest.raises(
        ParameterError, match=r"level: expected a level index in \[0, 1\]"
    ):
        comparison_figure(log, log, level=2)
    with pytest.raises(ParameterError, match="level: expected a level index"):
        comparison_figure(log, log, level=True)
    with pytest.raises(ParameterError, match="names: expected two strings"):
        comparison_figure(log, log, names=("a",))
    with pytest.raises(ParameterError, match="names: expected two strings"):
        comparison_figure(log, log, names="ab")
    other = fake_log()
    other.level_slices = [(0, 4), (4, 6)]
    with pytest.raises(ShapeError, match="log_b: expected level 1 with 3 coordinates"):
        comparison_figure(log, other)
    with pytest.raises(ParameterError, match="max_points: expected an integer >= 2"):
        comparison_figure(log, log, max_points=1)
    with pytest.raises(ParameterError, match="max_points: expected an integer >= 2"):
        tracking_figure(log, max_points=2.5)
