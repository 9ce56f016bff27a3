"""The README's g1_sway table: the proposed and the conventional method, measured.

Runs ``examples/scenarios/g1_sway.toml`` in MuJoCo twice, every tick recorded:
as shipped (the CoM level separated) and conventional (the periodic gains on the
whole CoM, its periodic command as the command). Prints per method: the lowest
pelvis height, the largest foot slip (horizontal, before the push and overall)
and lift, the ticks with a contact force outside its cone or a centre of
pressure outside its foot (from the ``Log``), the periodic part's RMS error to
its command in 2-8 s and 12-20 s, and the CoM's x shift under the 15 N push
(8.7-9 s against 7-8 s) per newton, then the wall time of the run.

Run from the project root: ``python benchmarks/g1_sway_table.py``.
"""

from __future__ import annotations

import copy
import time
import warnings
from pathlib import Path

import numpy as np
import tomllib

from papc.scenario import scenario_from_dict

SCENARIO = Path(__file__).resolve().parents[1] / "examples/scenarios/g1_sway.toml"
PUSH_N = 15.0


def conventional(data: dict) -> dict:
    """The scenario with its CoM level conventional: periodic gains, one command."""
    out = copy.deepcopy(data)
    level = out["levels"][0]
    level["gains"] = level.pop("periodic")
    level["command"] = level.pop("periodic_command")
    for key in ("aperiodic", "pasf", "aperiodic_command"):
        level.pop(key)
    return out


def measure(data: dict) -> dict:
    """Run one variant and return its figures (lengths in mm)."""
    scn = scenario_from_dict(data, str(SCENARIO), base_dir=SCENARIO.parent)
    wall = time.perf_counter()
    log = scn.run(progress=False)
    wall = time.perf_counter() - wall
    t = log.t
    feet = log.x[:, :12].reshape(len(t), 2, 6)[:, :, :3]  # level 0: the feet
    d = feet - feet[0]
    slip = np.hypot(d[..., 0], d[..., 1])
    a, b = log.level_slices[1]
    err = log.periodic[:, a:b] - log.periodic_command[:, a:b]

    def rms(mask: np.ndarray) -> float:
        return float(np.sqrt(np.mean(np.sum(err[mask] ** 2, axis=1))) * 1e3)

    x = log.x[:, a]
    shift = x[(t >= 8.7) & (t < 9.0)].mean() - x[(t >= 7.0) & (t < 8.0)].mean()
    return {
        "lowest pelvis [m]": float(log.q[:, 2].min()),
        "start pelvis [m]": float(log.q[0, 2]),
        "slip before push": float(slip[t < 8.0].max() * 1e3),
        "slip": float(slip.max() * 1e3),
        "lift": float(d[..., 2].max() * 1e3),
        "ticks": len(t),
        "force outside cone": int((~log.contacts_in_cone).any(axis=1).sum()),
        "CoP outside foot": int((~log.cop_inside).any(axis=1).sum()),
        "periodic RMS 2-8 s": rms((t >= 2.0) & (t < 8.0)),
        "periodic RMS 12-20 s": rms(t >= 12.0),
        "CoM x under push": float(shift * 1e3),
        "per newton [mm/N]": float(shift * 1e3 / PUSH_N),
        "wall [s]": wall,
    }


def main() -> int:
    """Measure both variants and print them."""
    data = tomllib.loads(SCENARIO.read_text(encoding="utf-8"))
    data["simulation"]["record_every"] = 1
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the GainWarning of the echo, reported
        res = {"proposed": measure(data), "conventional": measure(conventional(data))}
    for name, figures in res.items():
        print(name)
        for key, value in figures.items():
            shown = f"{value:.4g}" if isinstance(value, float) else str(value)
            print(f"  {key}: {shown}")
    per_n = "per newton [mm/N]"
    ratio = res["proposed"][per_n] / res["conventional"][per_n]
    print(f"yield per newton, proposed / conventional: {ratio:.2f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
