"""Tests for papc.commands: values and derivatives against closed forms."""

from __future__ import annotations

import doctest
import math

import numpy as np
import pytest

import papc.commands as commands_module
from papc.commands import (
    DEFAULT_STEP,
    Command,
    CommandSample,
    Constant,
    FromCallable,
    Sinusoid,
    Sum,
    as_command,
)
from papc.exceptions import NonFiniteError, ParameterError, ShapeError

# The paper's experiment runs from t = -12 s; include negative and large times.
TIMES = np.concatenate([np.linspace(-12.0, 40.0, 157), [-1e-9, 0.0, 1e-9, 123.456]])


def fd_derivatives(cmd: Command, t: float, h: float = 1e-5) -> tuple:
    """Independent central differences of the *value* of a command."""
    vp = cmd.evaluate(t + h).value
    vm = cmd.evaluate(t - h).value
    v0 = cmd.evaluate(t).value
    return (vp - vm) / (2 * h), (vp - 2 * v0 + vm) / h**2


def paper_command_53(t: float) -> tuple[list[float], list[float], list[float]]:
    """Level-2 periodic command (53) and its derivatives, written out by hand."""
    w = 2 * math.pi / 3
    s, c = math.sin(w * t), math.cos(w * t)
    value = [-0.05 * s, 0.3 - 0.05 * (1 - c), 0.1 * s]
    velocity = [-0.05 * w * c, -0.05 * w * s, 0.1 * w * c]
    acceleration = [0.05 * w * w * s, -0.05 * w * w * c, -0.1 * w * w * s]
    return value, velocity, acceleration


def evaluate_into(cmd: Command, t: float) -> tuple[np.ndarray, ...]:
    out = (np.full(cmd.dim, np.nan), np.full(cmd.dim, np.nan), np.full(cmd.dim, np.nan))
    cmd.evaluate_into(t, *out)
    return out


# --------------------------------------------------------------------- Constant


def test_constant_value_and_zero_derivatives() -> None:
    c = Constant([0.0, 0.0, -0.1])
    assert c.dim == 3
    for t in (-12.0, 0.0, 7.25):
        sample = c(t)
        assert isinstance(sample, CommandSample)
        np.testing.assert_array_equal(sample.value, [0.0, 0.0, -0.1])
        np.testing.assert_array_equal(sample.velocity, np.zeros(3))
        np.testing.assert_array_equal(sample.acceleration, np.zeros(3))


def test_constant_scalar_broadcast_and_sample_read_only() -> None:
    c = Constant(0.25, dim=4)
    sample = c.evaluate(1.0)
    np.testing.assert_array_equal(sample.value, np.full(4, 0.25))
    assert Constant(2.0).dim == 1
    with pytest.raises(ValueError, match="read-only"):
        sample.value[0] = 1.0
    with pytest.raises(AttributeError):
        sample.value = np.zeros(4)  # type: ignore[misc]


def test_constant_copies_its_input() -> None:
    src = np.array([1.0, 2.0])
    c = Constant(src)
    src[0] = 99.0
    np.testing.assert_array_equal(c(0.0).value, [1.0, 2.0])


# --------------------------------------------------------------------- Sinusoid


def test_sinusoid_matches_closed_form_per_coordinate() -> None:
    amp = [0.3, -0.05, 0.0, 1.5]
    period = [3.0, 0.7, 2.0, 11.0]
    phase = [0.0, 1.1, -0.4, math.pi]
    offset = [0.1, -0.2, 0.05, 0.0]
    s = Sinusoid(amp, period=period, phase=phase, offset=offset)
    assert s.dim == 4
    for t in TIMES:
        sample = s(t)
        for i in range(4):
            w = 2 * math.pi / period[i]
            arg = w * t + phase[i]
            assert sample.value[i] == pytest.approx(
                offset[i] + amp[i] * math.sin(arg), abs=1e-13
            )
            assert sample.velocity[i] == pytest.approx(
                amp[i] * w * math.cos(arg), abs=1e-12
            )
            assert sample.acceleration[i] == pytest.approx(
                -amp[i] * w * w * math.sin(arg), abs=1e-11
            )


def test_sinusoid_derivatives_match_finite_differences_of_value() -> None:
    s = Sinusoid([0.3, -0.05, 0.1], period=[3.0, 0.7, 2.0], phase=[0.0, 1.1, -0.4])
    for t in np.linspace(-12.0, 12.0, 41):
        vel_fd, acc_fd = fd_derivatives(s, t)
        sample = s(t)
        np.testing.assert_allclose(sample.velocity, vel_fd, rtol=0, atol=1e-8)
        np.testing.assert_allclose(sample.acceleration, acc_fd, rtol=0, atol=2e-4)


def test_sinusoid_frequency_equals_period_form_and_scalar_broadcast() -> None:
    a = Sinusoid([0.1, 0.2], frequency=0.5, phase=0.3, offset=1.0)
    b = Sinusoid([0.1, 0.2], period=[2.0, 2.0], phase=[0.3, 0.3], offset=[1.0, 1.0])
    np.testing.assert_array_equal(a.period, [2.0, 2.0])
    np.testing.assert_allclose(a.frequency, [0.5, 0.5])
    np.testing.assert_allclose(a.angular_frequency, [math.pi, math.pi])
    for t in (-3.3, 0.0, 5.9):
        sa, sb = a(t), b(t)
        np.testing.assert_allclose(sa.value, sb.value, rtol=0, atol=1e-15)
        np.testing.assert_allclose(sa.velocity, sb.velocity, rtol=0, atol=1e-15)
        np.testing.assert_allclose(sa.acceleration, sb.acceleration, rtol=0, atol=1e-14)
    c = Sinusoid(0.1, period=3.0, dim=3)
    assert c.dim == 3
    np.testing.assert_allclose(c(0.75).value, np.full(3, 0.1), rtol=0, atol=1e-15)


def test_sinusoid_zero_amplitude_is_its_offset() -> None:
    s = Sinusoid([0.0, 0.2], period=1.0, offset=[0.4, 0.0])
    sample = s(0.125)
    assert sample.value[0] == 0.4
    assert sample.velocity[0] == 0.0
    assert sample.acceleration[0] == 0.0
    assert sample.value[1] == pytest.approx(0.2 * math.sin(math.pi / 4), abs=1e-15)


# ------------------------------------------------------------- paper command 53


def test_paper_command_53_with_sinusoid_and_sum() -> None:
    x_d = Constant([0.0, 0.3, 0.0]) + Sinusoid(
        [-0.05, 0.05, 0.1],
        period=3.0,
        phase=[0.0, math.pi / 2, 0.0],
        offset=[0.0, -0.05, 0.0],
    )
    assert isinstance(x_d, Sum)
    # The same command as one sinusoid: 0.3 - 0.05 (1 - cos) = 0.25 + 0.05 cos.
    single = Sinusoid(
        [-0.05, 0.05, 0.1], period=3.0, phase=[0.0, math.pi / 2, 0.0],
        offset=[0.0, 0.25, 0.0],
    )  # fmt: skip
    for t in TIMES:
        value, velocity, acceleration = paper_command_53(float(t))
        for cmd in (x_d, single):
            sample = cmd(t)
            np.testing.assert_allclose(sample.value, value, rtol=0, atol=1e-14)
            np.testing.assert_allclose(sample.velocity, velocity, rtol=0, atol=1e-13)
            np.testing.assert_allclose(
                sample.acceleration, acceleration, rtol=0, atol=1e-13
            )
    # A wrong phase (cos written as plain sin) must be told apart.
    wrong = Constant([0.0, 0.3, 0.0]) + Sinusoid(
        [-0.05, 0.05, 0.1], period=3.0, offset=[0.0, -0.05, 0.0]
    )
    assert not np.allclose(wrong(0.4).value, paper_command_53(0.4)[0], atol=1e-6)


# ------------------------------------------------------------------------- Sum


def test_sum_adds_values_and_derivatives() -> None:
    a = Sinusoid([0.1, 0.2], period=[1.0, 2.5], phase=[0.2, -0.7])
    b = Sinusoid([-0.3, 0.05], frequency=[0.4, 3.0], offset=[1.0, 2.0])
    c = Constant([0.5, -0.5])
    total = Sum(a, b, c)
    for t in (-12.0, -0.3, 0.0, 2.2, 31.0):
        sa, sb, sc, st = a(t), b(t), c(t), total(t)
        np.testing.assert_allclose(st.value, sa.value + sb.value + sc.value, atol=1e-15)
        np.testing.assert_allclose(st.velocity, sa.velocity + sb.velocity, atol=1e-14)
        np.testing.assert_allclose(
            st.acceleration, sa.acceleration + sb.acceleration, atol=1e-13
        )


def test_sum_of_constants_only_and_constant_folding() -> None:
    s = Sum(Constant([1.0, 2.0]), Constant([0.25, 0.5]))
    value, velocity, acceleration = evaluate_into(s, 3.0)
    np.testing.assert_array_equal(value, [1.25, 2.5])
    np.testing.assert_array_equal(velocity, [0.0, 0.0])
    np.testing.assert_array_equal(acceleration, [0.0, 0.0])
    sin = Sinusoid(0.5, period=2.0, dim=2)
    mixed = Sum(Constant([1.0, 2.0]), sin, Constant([0.25, 0.5]), sin)
    np.testing.assert_allclose(
        mixed(0.5).value, [1.25 + 2 * 0.5, 2.5 + 2 * 0.5], rtol=0, atol=1e-15
    )


def test_sum_operator_flattens_and_accepts_numbers() -> None:
    a = Constant([1.0, 2.0])
    b = Constant([10.0, 20.0])
    s = a + b + a
    assert isinstance(s, Sum)
    assert s.terms == (a, b, a)
    np.testing.assert_array_equal(s(0.0).value, [12.0, 24.0])
    np.testing.assert_array_equal((a + 0.5)(0.0).value, [1.5, 2.5])
    np.testing.assert_array_equal((0.5 + a)(0.0).value, [1.5, 2.5])
    np.testing.assert_array_equal((a + [1.0, -1.0])(0.0).value, [2.0, 1.0])  # noqa: RUF005
    np.testing.assert_array_equal(sum([a, b])(0.0).value, [11.0, 22.0])


def test_sum_operator_rejects_other_types() -> None:
    with pytest.raises(TypeError):
        Constant([1.0]) + "x"  # type: ignore[operator]
    with pytest.raises(ShapeError, match=r"expected commands of one dimension"):
        Constant([1.0, 2.0]) + [1.0, 2.0, 3.0]  # noqa: RUF005


# ---------------------------------------------------------------- FromCallable


def _f(t: float) -> np.ndarray:
    return np.array([math.sin(2.0 * t), 0.1 * t**3, math.exp(0.3 * t)])


def _df(t: float) -> np.ndarray:
    return np.array([2.0 * math.cos(2.0 * t), 0.3 * t**2, 0.3 * math.exp(0.3 * t)])


def _ddf(t: float) -> np.ndarray:
    return np.array([-4.0 * math.sin(2.0 * t), 0.6 * t, 0.09 * math.exp(0.3 * t)])


def test_from_callable_value_only_uses_finite_differences() -> None:
    cmd = FromCallable(_f, 3)
    assert cmd.step == DEFAULT_STEP == 1e-4
    h = DEFAULT_STEP
    for t in np.linspace(-12.0, 3.0, 31):
        sample = cmd(t)
        np.testing.assert_array_equal(sample.value, _f(t))
        x = np.abs(_f(t))
        d3 = np.abs([8.0 * math.cos(2.0 * t), 0.6, 0.027 * math.exp(0.3 * t)])
        d4 = np.abs([16.0 * math.sin(2.0 * t), 0.0, 0.0081 * math.exp(0.3 * t)])
        # Documented bounds: truncation h^2/6 |x'''|, h^2/12 |x''''| plus rounding.
        vel_bound = 1.05 * h**2 / 6 * d3 + 1e-11 * (1 + x)
        acc_bound = 1.05 * h**2 / 12 * d4 + 2e-7 * (1 + x)
        assert np.all(np.abs(sample.velocity - _df(t)) <= vel_bound)
        assert np.all(np.abs(sample.acceleration - _ddf(t)) <= acc_bound)


def test_from_callable_step_is_used() -> None:
    coarse = FromCallable(_f, 3, step=0.1)
    # Central difference of sin(2t) with h = 0.1: sin(2h)/h cos(2t) exactly.
    t = 0.4
    expected = math.sin(0.2) / 0.1 * math.cos(0.8)
    assert coarse(t).velocity[0] == pytest.approx(expected, rel=1e-12)
    assert abs(coarse(t).velocity[0] - _df(t)[0]) > 1e-3


def test_from_callable_value_and_velocity() -> None:
    cmd = FromCallable(lambda t: (_f(t), _df(t)), 3)
    for t in (-12.0, -1.0, 0.5, 2.0):
        sample = cmd(t)
        np.testing.assert_array_equal(sample.velocity, _df(t))
        np.testing.assert_allclose(sample.acceleration, _ddf(t), rtol=1e-8, atol=1e-9)


def test_from_callable_all_three_pass_through_with_one_call() -> None:
    calls: list[float] = []

    def fn(t: float) -> tuple:
        calls.append(t)
        return _f(t), _df(t), _ddf(t)

    cmd = FromCallable(fn, 3)
    sample = cmd(1.5)
    assert calls == [1.5]
    np.testing.assert_array_equal(sample.acceleration, _ddf(1.5))


def test_from_callable_scalar_and_tuple_of_numbers() -> None:
    one = FromCallable(math.sin, 1)
    sample = one(1.0)
    assert sample.value.shape == (1,)
    assert sample.velocity[0] == pytest.approx(math.cos(1.0), abs=1e-9)
    # dim 1: a 2-tuple of numbers is (value, velocity).
    pair = FromCallable(lambda t: (math.sin(t), 5.0), 1)
    assert pair(1.0).velocity[0] == 5.0
    # dim 2: a 2-tuple of numbers is the value.
    flat = FromCallable(lambda t: (t, 2.0 * t), 2)
    sample = flat(3.0)
    np.testing.assert_array_equal(sample.value, [3.0, 6.0])
    np.testing.assert_allclose(sample.velocity, [1.0, 2.0], rtol=1e-10)
    np.testing.assert_allclose(sample.acceleration, [0.0, 0.0], atol=1e-6)


# --------------------------------------------------- evaluate_into == evaluate


def _all_commands() -> list[Command]:
    sin = Sinusoid([0.3, -0.05, 0.1], period=[3.0, 0.7, 2.0], phase=[0.0, 1.1, -0.4])
    return [
        Constant([0.0, 0.0, -0.1]),
        sin,
        Sum(sin, Constant([1.0, 2.0, 3.0]), FromCallable(_f, 3)),
        FromCallable(_f, 3),
        FromCallable(lambda t: (_f(t), _df(t)), 3),
        FromCallable(lambda t: (_f(t), _df(t), _ddf(t)), 3),
    ]


@pytest.mark.parametrize("cmd", _all_commands(), ids=repr)
def test_evaluate_into_equals_evaluate(cmd: Command) -> None:
    for t in (-12.0, -0.25, 0.0, 1.75, 35.0):
        sample = cmd.evaluate(t)
        value, velocity, acceleration = evaluate_into(cmd, t)
        np.testing.assert_array_equal(value, sample.value)
        np.testing.assert_array_equal(velocity, sample.velocity)
        np.testing.assert_array_equal(acceleration, sample.acceleration)


def test_evaluate_into_overwrites_stale_outputs() -> None:
    s = Sum(Constant([1.0, 1.0]), Sinusoid(0.5, period=2.0, dim=2))
    out = (np.full(2, 7.0), np.full(2, 7.0), np.full(2, 7.0))
    s.evaluate_into(0.5, *out)
    np.testing.assert_allclose(out[0], [1.5, 1.5], atol=1e-15)
    np.testing.assert_allclose(out[1], [0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(out[2], [-0.5 * math.pi**2] * 2, rtol=1e-14)


def test_module_docstring_examples() -> None:
    result = doctest.testmod(commands_module)
    assert result.attempted >= 10
    assert result.failed == 0


# ------------------------------------------------------------------ as_command


def test_as_command_coerces() -> None:
    s = Sinusoid(0.1, period=3.0, dim=3)
    assert as_command(s, 3, "c") is s
    c = as_command(0.0, 3, "levels[1].aperiodic_command")
    assert isinstance(c, Constant)
    np.testing.assert_array_equal(c(0.0).value, np.zeros(3))
    c = as_command((0.0, 0.0, -0.1), 3, "levels[0].command")
    np.testing.assert_array_equal(c(0.0).value, [0.0, 0.0, -0.1])
    c = as_command(np.array([1.0, 2.0]), 2, "x")
    np.testing.assert_array_equal(c(0.0).value, [1.0, 2.0])
    f = as_command(_f, 3, "levels[1].periodic_command")
    assert isinstance(f, FromCallable)
    assert f.name == "levels[1].periodic_command"
    np.testing.assert_array_equal(f(0.3).value, _f(0.3))


def test_as_command_errors() -> None:
    with pytest.raises(
        ShapeError, match=r"levels\[1\]\.periodic_command: expected dimension 3, got 2"
    ):
        as_command(Constant([0.0, 0.0]), 3, "levels[1].periodic_command")
    with pytest.raises(ShapeError, match=r"^cmd: expected shape \(3,\), got \(2,\)"):
        as_command([0.0, 1.0], 3, "cmd")
    with pytest.raises(ShapeError, match=r"^cmd: expected a scalar or a non-empty"):
        as_command([[0.0, 1.0, 2.0]], 3, "cmd")
    with pytest.raises(ShapeError, match=r"^cmd: expected a number or a vector"):
        as_command(["a", "b", "c"], 3, "cmd")
    with pytest.raises(NonFiniteError, match=r"^cmd: expected finite values"):
        as_command([0.0, math.nan, 1.0], 3, "cmd")
    with pytest.raises(NonFiniteError, match=r"^cmd\.value: expected finite values"):
        as_command(math.inf, 3, "cmd")
    with pytest.raises(ParameterError, match=r"^cmd: expected a Command, .* got str"):
        as_command("sin", 3, "cmd")
    with pytest.raises(
        ParameterError, match=r"^cmd: expected a Command, .* got NoneType"
    ):
        as_command(None, 3, "cmd")
    with pytest.raises(ParameterError, match=r"^cmd: expected a Command, .* got bool"):
        as_command(True, 3, "cmd")
    with pytest.raises(ParameterError, match=r"^cmd\.dim: expected an integer >= 1"):
        as_command(0.0, 0, "cmd")
    # Errors from a callable coerced by as_command carry the caller's name.
    bad = as_command(lambda t: [t, t], 3, "levels[1].periodic_command")
    with pytest.raises(
        ShapeError,
        match=r"^levels\[1\]\.periodic_command: expected the value at t=0\.5 s "
        r"of shape \(3,\), got \(2,\)",
    ):
        bad(0.5)


# ------------------------------------------------------------------ error paths


def test_time_errors() -> None:
    c = Constant([1.0])
    with pytest.raises(
        NonFiniteError, match=r"^t: expected a finite time \[s\], got nan"
    ):
        c(math.nan)
    with pytest.raises(NonFiniteError, match=r"^t: expected a finite time"):
        c.evaluate(math.inf)
    with pytest.raises(
        ParameterError, match=r"^t: expected a real number \[s\], got str"
    ):
        c.evaluate("0")  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match=r"^t: expected a real number"):
        c.evaluate(np.array([0.0]))  # type: ignore[arg-type]


def test_constant_errors() -> None:
    with pytest.raises(
        ShapeError, match=r"^Constant\.value: expected shape \(3,\), got \(2,\)"
    ):
        Constant([1.0, 2.0], dim=3)
    with pytest.raises(
        ShapeError, match=r"^Constant\.value: expected a scalar or a non-empty"
    ):
        Constant([])
    with pytest.raises(ShapeError, match=r"^Constant\.value: expected a scalar"):
        Constant(np.zeros((2, 2)))
    with pytest.raises(
        NonFiniteError, match=r"^Constant\.value: expected finite values"
    ):
        Constant([1.0, math.nan])
    with pytest.raises(
        ParameterError, match=r"^Constant\.dim: expected an integer >= 1, got 0"
    ):
        Constant(1.0, dim=0)
    with pytest.raises(
        ShapeError, match=r"^Constant\.value: expected a number or a vector, got bool"
    ):
        Constant(True)


def test_sinusoid_errors() -> None:
    with pytest.raises(
        ParameterError,
        match=r"^Sinusoid: expected exactly one of period \[s\] or frequency \[Hz\], "
        r"got both",
    ):
        Sinusoid(0.1, period=3.0, frequency=0.5)
    with pytest.raises(ParameterError, match=r"expected exactly one of .* got neither"):
        Sinusoid(0.1)
    with pytest.raises(
        ParameterError,
        match=r"^Sinusoid\.period: expected finite values > 0 \[s\], got \[0\.0\]",
    ):
        Sinusoid(0.1, period=0.0)
    with pytest.raises(
        ParameterError, match=r"^Sinusoid\.period: expected finite values > 0"
    ):
        Sinusoid([0.1, 0.2], period=[3.0, -1.0])
    with pytest.raises(
        ParameterError, match=r"^Sinusoid\.period: expected finite values > 0"
    ):
        Sinusoid(0.1, period=math.inf)
    with pytest.raises(
        ParameterError, match=r"^Sinusoid\.period: expected finite values > 0"
    ):
        Sinusoid(0.1, period=math.nan)
    with pytest.raises(
        ParameterError, match=r"^Sinusoid\.frequency: expected finite values > 0 \[Hz\]"
    ):
        Sinusoid(0.1, frequency=[1.0, 0.0])
    with pytest.raises(
        NonFiniteError,
        match=r"^Sinusoid\.amplitude: expected finite values, got \[nan, 0\.1\]",
    ):
        Sinusoid([math.nan, 0.1], period=3.0)
    with pytest.raises(
        NonFiniteError, match=r"^Sinusoid\.phase: expected finite values"
    ):
        Sinusoid(0.1, period=3.0, phase=math.inf)
    with pytest.raises(
        NonFiniteError, match=r"^Sinusoid\.offset: expected finite values"
    ):
        Sinusoid(0.1, period=3.0, offset=[0.0, math.nan])
    with pytest.raises(
        ShapeError,
        match=r"^Sinusoid: expected scalars or vectors of one length, "
        r"got amplitude \(3,\), phase \(2,\)",
    ):
        Sinusoid([0.1, 0.2, 0.3], period=3.0, phase=[0.0, 1.0])
    with pytest.raises(
        ShapeError, match=r"^Sinusoid: expected shape \(2,\), got amplitude \(3,\)"
    ):
        Sinusoid([0.1, 0.2, 0.3], period=3.0, dim=2)
    with pytest.raises(
        ShapeError, match=r"^Sinusoid\.amplitude: expected a scalar or a non-empty"
    ):
        Sinusoid(np.zeros((3, 1)), period=3.0)
    with pytest.raises(
        ShapeError, match=r"^Sinusoid\.period: expected a number or a vector"
    ):
        Sinusoid(0.1, period="3 s")
    with pytest.raises(
        ParameterError, match=r"^Sinusoid\.dim: expected an integer >= 1"
    ):
        Sinusoid(0.1, period=3.0, dim=2.5)  # type: ignore[arg-type]


def test_sum_errors() -> None:
    with pytest.raises(
        ShapeError,
        match=r"^Sum: expected commands of one dimension, got dimensions \(3, 2\)",
    ):
        Sum(Constant([1.0, 2.0, 3.0]), Constant([1.0, 2.0]))
    with pytest.raises(
        ParameterError, match=r"^Sum: expected at least one command, got 0"
    ):
        Sum()
    with pytest.raises(
        ParameterError,
        match=r"^Sum: expected Command arguments, got list at position 1",
    ):
        Sum(Constant([1.0]), [1.0])  # type: ignore[arg-type]


def test_from_callable_construction_errors() -> None:
    with pytest.raises(
        ParameterError, match=r"expected a callable t -> value, got int"
    ):
        FromCallable(3, 1)  # type: ignore[arg-type]
    with pytest.raises(
        ParameterError, match=r"^FromCallable\(_f\)\.dim: expected an integer >= 1"
    ):
        FromCallable(_f, 0)
    with pytest.raises(
        ParameterError, match=r"^FromCallable\(_f\)\.step: expected a finite number > 0"
    ):
        FromCallable(_f, 3, step=0.0)
    with pytest.raises(
        ParameterError, match=r"^FromCallable\(_f\)\.step: expected a number"
    ):
        FromCallable(_f, 3, step="1e-4")  # type: ignore[arg-type]


def test_from_callable_output_errors() -> None:
    wrong = FromCallable(lambda t: np.zeros(2), 3, name="cmd")
    with pytest.raises(
        ShapeError,
        match=r"^cmd: expected the value at t=1\.0 s of shape \(3,\), got \(2,\)",
    ):
        wrong(1.0)
    wrong_vel = FromCallable(lambda t: (np.zeros(3), np.zeros(4)), 3, name="cmd")
    with pytest.raises(
        ShapeError,
        match=r"^cmd: expected the velocity at t=0\.0 s of shape \(3,\), got \(4,\)",
    ):
        wrong_vel(0.0)
    matrix = FromCallable(lambda t: np.zeros((3, 3)), 3, name="cmd")
    with pytest.raises(
        ShapeError,
        match=r"expected the value at t=0\.0 s of shape \(3,\), got \(3, 3\)",
    ):
        matrix(0.0)
    text = FromCallable(lambda t: "abc", 3, name="cmd")
    with pytest.raises(
        ShapeError, match=r"^cmd: expected the value at t=0\.0 s as numbers, got str"
    ):
        text(0.0)
    nan = FromCallable(lambda t: [0.0, math.nan, 0.0], 3, name="cmd")
    with pytest.raises(
        NonFiniteError,
        match=r"^cmd: expected a finite value at t=2\.0 s, got \[0\.0, nan, 0\.0\]",
    ):
        nan(2.0)
    # NaN only at t + h: caught when the derivative is differenced.
    edge = FromCallable(lambda t: [math.nan if t > 1.0 else t], 1, name="edge")
    with pytest.raises(
        NonFiniteError, match=r"^edge: expected a finite value at t=1\.0001"
    ):
        edge(1.0)
    nan_acc = FromCallable(lambda t: (t, 1.0, math.nan), 1, name="cmd")
    with pytest.raises(NonFiniteError, match=r"^cmd: expected a finite acceleration"):
        nan_acc(0.0)
    switching = FromCallable(lambda t: (t, 1.0) if t == 0.0 else t, 1, name="sw")
    with pytest.raises(
        ShapeError, match=r"^sw: expected the callable to return 2 item"
    ):
        switching(0.0)
    # Inside a Sum the callable is still checked on evaluate().
    in_sum = Sum(Constant([0.0, 0.0, 0.0]), nan)
    with pytest.raises(NonFiniteError, match=r"^cmd: expected a finite value"):
        in_sum(2.0)


def test_user_subclass_nonfinite_output_is_caught() -> None:
    class Broken(Command):
        def __init__(self) -> None:
            super().__init__(2, "broken")

        def evaluate_into(self, t, value_out, velocity_out, acceleration_out) -> None:
            value_out[:] = t
            velocity_out[:] = math.inf
            acceleration_out[:] = 0.0

    with pytest.raises(
        NonFiniteError,
        match=r"^broken: expected a finite velocity at t=0\.5 s, got \[inf, inf\]",
    ):
        Broken()(0.5)
    with pytest.raises(
        ParameterError, match=r"^x\.dim: expected an integer >= 1, got -1"
    ):
        BadDim()


class BadDim(Command):
    def __init__(self) -> None:
        super().__init__(-1, "x")

    def evaluate_into(self, t, value_out, velocity_out, acceleration_out) -> None:
        pass
