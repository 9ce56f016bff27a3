"""Per-tick time of the PASF for a short and a long delay line.

Run: ``python benchmarks/bench_pasf.py``. Prints measured figures, asserts nothing
about time. ``measure`` is importable by a benchmark runner.
"""

from __future__ import annotations

import time

import numpy as np

from papc.pasf import PASF

DT = 1e-4


def _median_tick_us(tick, xs: np.ndarray) -> tuple[float, float]:
    clock = time.perf_counter_ns
    times = np.empty(len(xs))
    for k in range(len(xs)):
        t0 = clock()
        tick(xs[k])
        times[k] = clock() - t0
    return float(np.median(times)) * 1e-3, float(np.percentile(times, 99)) * 1e-3


def measure(
    L: int,
    size: int,
    ticks: int,
    *,
    fractional: bool = False,
    warmup: int | None = None,
    seed: int = 0,
) -> dict:
    """Time ``PASF.step`` and ``PASF.step_into`` per tick.

    The filter has ``period = L * 1e-4`` s and ``dt = 1e-4`` s (``L`` snapped to a
    whole number of samples), or ``L + 0.37`` samples if ``fractional``. It is
    warmed up past its first period (start mode ``"zero"``), then each of
    ``ticks`` calls is timed separately.

    Args:
        L: Delay line length in samples.
        size: Number of filtered coordinates.
        ticks: Number of timed ticks per method.
        fractional: Use an interpolated (fractional) delay.
        warmup: Untimed ticks before timing (default ``L + 1000``).
        seed: Seed of the random input.

    Returns:
        Dict with ``L``, ``size``, ``ticks``, ``delay``, ``fractional``,
        ``step_median_us``, ``step_p99_us``, ``step_into_median_us``,
        ``step_into_p99_us``.
    """
    delay = L + 0.37 if fractional else L
    f = PASF(period=delay * DT, rho=1.0, dt=DT, size=size, start="zero")
    rng = np.random.default_rng(seed)
    n_warm = L + 1000 if warmup is None else warmup
    xs = rng.standard_normal((n_warm + ticks, size))
    for k in range(n_warm):
        f.step(xs[k])
    step_med, step_p99 = _median_tick_us(f.step, xs[n_warm:])
    out_p = np.empty(size)
    out_a = np.empty(size)

    def fast(x: np.ndarray) -> None:
        f.step_into(x, out_p, out_a)

    into_med, into_p99 = _median_tick_us(fast, xs[n_warm:])
    return {
        "L": L,
        "size": size,
        "ticks": ticks,
        "delay": f.delay,
        "fractional": f.is_fractional,
        "step_median_us": step_med,
        "step_p99_us": step_p99,
        "step_into_median_us": into_med,
        "step_into_p99_us": into_p99,
    }


def main() -> None:
    for fractional in (False, True):
        for L in (300, 30000):
            r = measure(L, 12, 20000, fractional=fractional)
            print(
                f"PASF L={r['delay']:.2f} size={r['size']} "
                f"({'fractional' if r['fractional'] else 'whole'}): "
                f"step {r['step_median_us']:.2f} us "
                f"(p99 {r['step_p99_us']:.2f}), "
                f"step_into {r['step_into_median_us']:.2f} us "
                f"(p99 {r['step_into_p99_us']:.2f}) median over {r['ticks']} ticks"
            )


if __name__ == "__main__":
    main()
