"""The papc speed suite: one run, one table, one JSON file.

Run::

    python benchmarks/run.py [--json FILE] [--ticks N] [--quick] [--profile]

Measured in one run (per-tick medians, 10th and 90th percentiles over ``--ticks``
timed ticks after a warm-up, pooled over interleaved rounds so that a burst of
load from another process hits every configuration alike):

* the full control tick ``Controller.compute`` (the hot path: no input checks,
  no result object; ``Controller.step``, which adds both, is timed too, and the
  ratio step / compute) along a smooth moving trajectory (q, v, t precomputed)
  for the testbed (``papc.experiment.build("proposed")``), the Panda (3 levels),
  the G1 humanoid on a fixed pelvis (4 levels + posture) and the free-floating
  G1 on both feet (``"floating"``: two 6-D contacts, 3 levels + posture, issue
  13; its floor has the contact frames' Jacobians too). The JSON key
  ``"numba"`` is the product's compiled tick (:mod:`papc.tick`, the only one);
  ``"numpy"`` is the plain NumPy oracle of the tests
  (``tests/reference_controller.ReferenceController``, same levels), so that
  the ratio product / reference stays visible;
* the Panda and G1 ticks again with ``limits=True`` (every joint limit the
  URDF gives kept inside the stack, issue 12) along the same trajectory, and
  the ratio limits on / off (target <= 1.5x); ``bounds_active_ticks`` and
  ``scaled_ticks`` say how many timed ticks the bounds changed;
* the Pinocchio floor of the same robot and frames (only the Pinocchio calls a
  tick makes), and the ratio tick / floor;
* the PASF tick for delay lines of 300 and 30 000 samples
  (:func:`bench_pasf.measure`);
* the simulator's real-time factor on the testbed experiment at T = 1e-4 s, and
  its own cost per step (wall per step minus this run's testbed tick);
* the testbed controller's memory (tracemalloc peak, RSS growth);
* the machine (CPU, cores, versions, BLAS threading variables, load average).

With ``--profile`` it also times the parts of a tick by wrapping them on the
live objects (``papc.tick.inputs.copy_inputs``, the robot's Pinocchio pass, the
Python commands and task fills, ``papc.tick.fused.tick``) and, in separate
blocks, the fused tick's three stages (``task_rows``, ``projection``,
``control_law``) by calling ``fused.tick`` with one stage bit at a time: the
stages are compiled functions called from compiled code, which Python cannot
wrap.

JSON since the one tick (issue 11): per robot, ``"numba"`` and ``"numpy"`` keep
their keys (with a ``label``); ``fallback_ticks`` counts the timed ticks in which
some level's projection took the SVD path; new are ``step_over_compute``
(``step_numba.ratio_to_compute``), ``numpy_over_numba``, the simulator's
``overhead_us_per_step`` and the profile's ``staged_tick``; gone are
``machine.have_numba`` (numba is a dependency) and the ``"<robot>/numpy"``
profiles (the reference is a test oracle; ``"large/numba"`` is new).

It prints measured figures and compares them with the targets; it asserts nothing
about time (the machine may be shared: read the load average and the p10-p90
spread next to the medians).
"""

from __future__ import annotations

import argparse
import gc
import math
import os
import platform
import resource
import sys
import time
import tracemalloc
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
for _dir in (HERE, HERE.parent / "tests"):  # bench_pasf; the NumPy reference
    if str(_dir) not in sys.path:
        sys.path.insert(0, str(_dir))

import pinocchio as pin  # noqa: E402
from jsonfile import write_json  # noqa: E402
from reference_controller import ReferenceController  # noqa: E402

import papc  # noqa: E402
from papc.commands import Sinusoid  # noqa: E402
from papc.constraints import Contact  # noqa: E402
from papc.controller import Controller, Gains, Level, Posture  # noqa: E402
from papc.tasks import (  # noqa: E402
    CenterOfMass,
    FrameOrientation,
    FramePose,
    FramePosition,
)
from papc.tick import fused  # noqa: E402
from papc.tick.project import SVD  # noqa: E402

SCHEMA = 1
DT = 1e-4
FLOATING_DT = 1e-3  # the floating G1 runs at g1_sway's step
#: JSON keys of the timed controllers (kept from the two-backend days): the
#: product's compiled tick and the tests' NumPy oracle
BACKENDS = ("numba", "numpy")
LABELS = {"numba": "numba (papc.tick)", "numpy": "NumPy reference (tests/)"}
PANDA_FINGERS = ("panda_finger_joint1", "panda_finger_joint2")
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_CLOCK = time.perf_counter_ns

#: (key, label, (target median [us] or None, stretch [us] or None), ratio target)
ROBOTS = (
    ("testbed", "testbed (dual_xyz, 2 levels, L=30000)", (12.0, None), 2.5),
    ("panda", "Panda (3 levels, L=20000)", (15.0, 9.0), 2.5),
    ("large", "G1 29 DOF (4 levels, L=20000)", (40.0, None), None),
    (
        "floating",
        "G1 floating base, 2 feet in contact (3 levels + posture, L=2000)",
        (None, None),
        2.5,
    ),
    (
        "anchor",
        "Panda 9 DOF, hand pose + posture (TSID's workload)",
        (None, None),
        None,
    ),
)
#: robots whose tick is timed again with ``limits=True`` (issue 12)
LIMITED = ("panda", "large")
TARGETS = {
    "limits_over_off": 1.5,  # issue 12
    "step_over_compute": 1.15,  # issue 17
    "pasf_ratio": 1.10,
    "simulator_rtf": 2.0,
    "memory_mb": 10.0,
}


# --------------------------------------------------------------------------- #
# statistics and timing
# --------------------------------------------------------------------------- #
def stats_us(ns: np.ndarray) -> dict:
    """Summary of per-call times given in nanoseconds, in microseconds."""
    us = np.asarray(ns, dtype=float) * 1e-3
    return {
        "median_us": float(np.median(us)),
        "p10_us": float(np.percentile(us, 10)),
        "p90_us": float(np.percentile(us, 90)),
        "p99_us": float(np.percentile(us, 99)),
        "mean_us": float(np.mean(us)),
        "min_us": float(np.min(us)),
        "samples": int(us.size),
    }


def bench_stats(bench: TickBench) -> dict:
    """:func:`stats_us` of all samples, plus the best (lowest) and worst round
    medians: under load from other processes whole rounds run slower, and the
    best round is the closest to a quiet machine."""
    s = stats_us(bench.ns())
    meds = [float(np.median(r)) * 1e-3 for r in bench.samples if r.size]
    s["best_round_median_us"] = min(meds)
    s["worst_round_median_us"] = max(meds)
    s["rounds"] = len(meds)
    s["round_medians_us"] = meds
    return s


def timer_overhead_ns(n: int = 20000) -> float:
    """Median cost of one ``perf_counter_ns`` pair around nothing [ns]."""
    clock = _CLOCK
    out = np.empty(n)
    for k in range(n):
        a = clock()
        out[k] = clock() - a
    return float(np.median(out))


def smooth_trajectory(robot, q0: np.ndarray, count: int, t_start: float, dt: float):
    """States along a smooth joint motion about ``q0``, precomputed.

    Each joint moves by ``0.02 sin(w_j t + phi_j)`` rad (w_j around 2 pi 0.5 rad/s),
    so the task values, Jacobians and the PASF input change every tick as on a
    moving robot.

    Returns:
        ``(qs, vs, ts)``: lists of (nq,) and (nv,) arrays and of float times.
    """
    n = robot.nv
    j = np.arange(n)
    w = 2.0 * np.pi * 0.5 * (1.0 + 0.1 * j / max(n, 1))
    phi = 2.0 * np.pi * j / max(n, 1)
    amp = 0.02
    t = t_start + dt * np.arange(count)
    arg = np.outer(t - t_start, w) + phi
    dq = amp * (np.sin(arg) - np.sin(phi))
    V = amp * w * np.cos(arg)
    if robot.nq == robot.nv:
        Q = q0 + dq
    else:  # a floating base: the free flyer's quaternion stays unit
        Q = np.array([robot.integrate(q0, d) for d in dq])
    return (
        [np.ascontiguousarray(r) for r in Q],
        [np.ascontiguousarray(r) for r in V],
        [float(x) for x in t],
    )


class TickBench:
    """A callable ``fn(q, v, t)`` timed tick by tick along a precomputed path.

    ``run(n)`` times the next ``n`` states and keeps every sample; the cursor goes
    on between calls so interleaved rounds continue the same motion.
    """

    def __init__(self, fn: Callable, qs, vs, ts, after: Callable | None = None):
        self.fn = fn
        self.qs, self.vs, self.ts = qs, vs, ts
        self.after = after
        self.cursor = 0
        self.samples: list[np.ndarray] = []

    def skip(self, n: int) -> None:
        """Run ``n`` states untimed (warm-up)."""
        fn, qs, vs, ts = self.fn, self.qs, self.vs, self.ts
        for k in range(self.cursor, self.cursor + n):
            fn(qs[k], vs[k], ts[k])
            if self.after is not None:
                self.after()
        self.cursor += n

    def run(self, n: int) -> None:
        """Time ``n`` states, one sample per call [ns]."""
        fn, qs, vs, ts, after = self.fn, self.qs, self.vs, self.ts, self.after
        clock = _CLOCK
        out = np.empty(n)
        c0 = self.cursor
        for i in range(n):
            k = c0 + i
            q, v, t = qs[k], vs[k], ts[k]
            a = clock()
            fn(q, v, t)
            out[i] = clock() - a
            if after is not None:
                after()
        self.cursor += n
        self.samples.append(out)

    def ns(self) -> np.ndarray:
        """All timed samples [ns]."""
        return np.concatenate(self.samples) if self.samples else np.empty(0)


# --------------------------------------------------------------------------- #
# the three robots
# --------------------------------------------------------------------------- #
def make_controller(kind: str, robot, levels, dt: float, **options):
    """The product's :class:`Controller` (``kind`` ``"numba"``) or the tests'
    NumPy :class:`ReferenceController` (``"numpy"``) on the same arguments."""
    cls = ReferenceController if kind == "numpy" else Controller
    return cls(robot, levels, dt, **options)


def build_testbed(kind: str = "numba"):
    """The testbed controller of ``papc.experiment.build("proposed", dt=1e-4)``.

    Args:
        kind: ``"numba"`` for that controller, ``"numpy"`` for the NumPy
            reference with its levels and options.

    Returns:
        ``(controller, q0, source)``; ``source`` is ``"experiment.build"``.
    """
    from papc import experiment

    setup = experiment.build("proposed", dt=DT)
    ctrl = setup.controller
    if kind == "numpy":
        ctrl = ReferenceController.like(ctrl)
    return ctrl, np.asarray(setup.q0, float), "experiment.build"


def _panda_q0() -> np.ndarray:
    return np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])


def build_panda(kind: str = "numba", robot=None, limits=None):
    """Panda: hand position (conventional), hand orientation (separated), posture.

    Level dimensions 3 + 3 = 6 < 7: the posture term acts in ``N_3``.
    ``limits`` is the controller's (None: the paper's law).
    """
    robot = robot or papc.load_robot(
        "panda", locked_joints=PANDA_FINGERS, geometry=False
    )
    q0 = _panda_q0()
    robot.update(q0, np.zeros(robot.nv))
    frame = "panda_hand_tcp"
    p0 = robot.placement(robot.frame_id(frame)).translation.copy()
    pos = FramePosition(frame, name="hand position")
    ori = FrameOrientation(frame, name="hand orientation")  # reference: now
    levels = [
        Level(
            pos,
            gains=Gains(400.0, 40.0),
            command=Sinusoid([0.05, 0.05, 0.03], period=2.0, offset=p0),
            name="L1 hand position",
        ),
        Level(
            ori,
            periodic=Gains(400.0, 40.0),
            aperiodic=Gains(100.0, 20.0),
            period=2.0,
            rho=0.5,
            periodic_command=Sinusoid([0.1, 0.0, 0.0], period=2.0),
            aperiodic_command=[0.0, 0.0, 0.0],
            name="L2 hand orientation",
        ),
    ]
    ctrl = make_controller(
        kind, robot, levels, DT, null_space=Posture(25.0, 10.0), limits=limits
    )
    return ctrl, q0


#: the anchors' Panda state (../shared/anchors/common.py: Q_READY, fingers kept)
ANCHOR_Q0 = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785, 0.02, 0.02])


def build_anchor(kind: str = "numba", robot=None, limits=None):
    """The papc side of ``../shared/anchors/``: the work of TSID's step there.

    The 9-DOF Panda (fingers kept), level 1 ``FramePose("panda_hand")`` with
    ``Gains(100, 20)`` holding the pose at ``ANCHOR_Q0``, ``Posture(kp=10)`` in
    the null space. (The anchors time TSID and papc on their own trajectory at
    1 ms; this row times papc on this suite's trajectory, next to its floor.)
    """
    robot = robot or papc.load_robot("panda", geometry=False)
    q0 = ANCHOR_Q0.copy()
    robot.update(q0, np.zeros(robot.nv))
    task = FramePose("panda_hand", robot=robot)
    level = Level(task, gains=Gains(100.0, 20.0), command=task.value(), name="pose")
    posture = Posture(kp=10.0, kv=2.0 * math.sqrt(10.0))
    ctrl = make_controller(kind, robot, [level], DT, null_space=posture, limits=limits)
    return ctrl, q0


def _g1_q0(robot) -> np.ndarray:
    pose = {
        "left_hip_pitch_joint": -0.2,
        "right_hip_pitch_joint": -0.2,
        "left_knee_joint": 0.4,
        "right_knee_joint": 0.4,
        "left_ankle_pitch_joint": -0.2,
        "right_ankle_pitch_joint": -0.2,
        "waist_yaw_joint": 0.1,
        "left_shoulder_pitch_joint": 0.2,
        "right_shoulder_pitch_joint": 0.2,
        "left_shoulder_roll_joint": 0.25,
        "right_shoulder_roll_joint": -0.25,
        "left_elbow_joint": 0.9,
        "right_elbow_joint": 0.9,
        "left_wrist_pitch_joint": 0.1,
        "right_wrist_pitch_joint": 0.1,
    }
    q = robot.neutral().copy()
    for name, val in pose.items():
        q[robot.joint_index(name)] = val
    return q


def build_large(kind: str = "numba", robot=None, limits=None):
    """G1 (29 DOF, fixed pelvis): 4 levels and a posture null space.

    L1 left hand position, L2 right hand position, L3 left hand orientation
    (separated, period 2 s, rho 0.5 rad/s), L4 centre of mass x, y. ``limits``
    is the controller's (None: the paper's law).
    """
    robot = robot or papc.load_robot("g1", geometry=False)
    q0 = _g1_q0(robot)
    robot.update(q0, np.zeros(robot.nv))
    lh, rh = "left_rubber_hand", "right_rubber_hand"
    pl = robot.placement(robot.frame_id(lh)).translation.copy()
    pr = robot.placement(robot.frame_id(rh)).translation.copy()
    com = CenterOfMass(axes="xy", name="com xy")
    com.bind(robot)
    c0 = robot.com()[:2].copy()
    levels = [
        Level(
            FramePosition(lh, name="left hand"),
            gains=Gains(400.0, 40.0),
            command=Sinusoid([0.03, 0.03, 0.02], period=2.0, offset=pl),
            name="L1 left hand position",
        ),
        Level(
            FramePosition(rh, name="right hand"),
            gains=Gains(400.0, 40.0),
            command=pr,
            name="L2 right hand position",
        ),
        Level(
            FrameOrientation(lh, name="left hand orientation"),
            periodic=Gains(400.0, 40.0),
            aperiodic=Gains(100.0, 20.0),
            period=2.0,
            rho=0.5,
            periodic_command=[0.0, 0.0, 0.0],
            aperiodic_command=[0.0, 0.0, 0.0],
            name="L3 left hand orientation",
        ),
        Level(com, gains=Gains(100.0, 20.0), command=c0, name="L4 com xy"),
    ]
    ctrl = make_controller(
        kind, robot, levels, DT, null_space=Posture(25.0, 10.0), limits=limits
    )
    return ctrl, q0


#: q0 of examples/scenarios/g1_sway.toml: knees bent, soles on the floor z = 0
FLOATING_Q0 = np.array(
    [0.0, 0.0, 0.763431, 0.0, 0.0, 0.0, 1.0]
    + [-0.3, 0.0, 0.0, 0.6, -0.3, 0.0] * 2
    + [0.0, 0.0, 0.0]
    + [0.0, 0.0, 0.0, 0.9, 0.0, 0.0, 0.0] * 2
)
FEET = ("left_ankle_roll_link", "right_ankle_roll_link")


def build_floating(kind: str = "numba", robot=None, limits=None):
    """Free-floating G1 on both feet (issue 13): 2 contacts, 3 levels, posture.

    Contacts: both soles, 6-D (``size`` 0.17 x 0.05 m, ``center`` 3.5 cm ahead
    of the ankle, mu 0.7) as in ``g1_sway``. L1 centre of mass (3-D,
    separated: a 2 cm lateral sway of period 2 s tracked by ``Gains(400, 40)``,
    the aperiodic part ``Gains(25, 10)``, rho 0.1), L2 pelvis orientation
    (held), L3 left hand position (held), posture in the null space. The PASF
    delay line is 2000 samples (period 2 s at dt = 1 ms, the scenario's step).
    ``limits`` is the controller's (None: the paper's law).
    """
    robot = robot or papc.load_robot("g1", floating_base=True, geometry=False)
    q0 = FLOATING_Q0.copy()
    robot.update(q0, np.zeros(robot.nv))
    com = CenterOfMass(name="com")
    com.bind(robot)
    c0 = robot.com().copy()
    hand = FramePosition("left_rubber_hand", name="left hand")
    hand.bind(robot)
    levels = [
        Level(
            com,
            periodic=Gains(400.0, 40.0),
            aperiodic=Gains(25.0, 10.0),
            period=2.0,
            rho=0.1,
            periodic_command=Sinusoid(
                [0.0, 0.02, 0.0], period=2.0, phase=-0.5 * math.pi, offset=c0
            ),
            aperiodic_command=[0.0, 0.0, 0.0],
            name="L1 com",
        ),
        Level(
            FrameOrientation("pelvis", name="pelvis"),
            gains=Gains(100.0, 20.0),
            command="hold",
            name="L2 pelvis orientation",
        ),
        Level(
            hand,
            gains=Gains(100.0, 20.0),
            command=hand.value().copy(),
            name="L3 left hand position",
        ),
    ]
    contacts = [
        Contact(f, kind="6d", friction=0.7, size=(0.17, 0.05), center=(0.035, 0.0))
        for f in FEET
    ]
    with warnings.catch_warnings():  # the sway's echo warning (rho 0.1)
        warnings.simplefilter("ignore", papc.GainWarning)
        ctrl = make_controller(
            kind,
            robot,
            levels,
            FLOATING_DT,
            null_space=Posture(25.0, 10.0),
            limits=limits,
            contacts=contacts,
            separation_start=0.0,
        )
    return ctrl, q0


def task_frames(ctrl) -> tuple[tuple[int, ...], bool]:
    """Unique frame ids the tasks read, and whether a CoM task is present."""
    fids: list[int] = []
    com = False
    for lv in ctrl.levels:
        for task in lv.tasks:
            if isinstance(task, CenterOfMass):
                com = True
            for attr in ("frame_id", "reference_frame_id"):
                fid = getattr(task, attr, None)
                if fid is not None and fid not in fids:
                    fids.append(int(fid))
    return tuple(fids), com


def pinocchio_floor(
    robot, fids: tuple[int, ...], com: bool, frame_jacobians: bool = True
) -> Callable:
    """The Pinocchio calls of one tick, on their own data: ``fn(qm, vm, t)``.

    The floor: the kinematics with Jacobians and their time variation, frame
    placements, crba, nonlinear effects (and CoM terms), then each task frame's
    Jacobian and its derivative read with ``getFrameJacobian`` /
    ``getFrameJacobianTimeVariation``, as a plain Pinocchio loop does. With
    ``frame_jacobians=False``, only the pass (the compiled tick reads
    ``data.J``/``data.dJ`` in place instead of the per-frame calls). The CoM
    terms are Pinocchio's ``computeCentroidalMapTimeVariation``, what a plain
    loop calls; the compiled tick computes their linear rows from the joint
    Jacobians instead (:func:`papc.tasks.center_of_mass.linear_momentum_map`),
    so for a CoM robot its own pass is shorter than this one.
    """
    model = robot.model
    data = model.createData()
    jtv = pin.computeJointJacobiansTimeVariation
    ufp = pin.updateFramePlacements
    crba = pin.crba
    nle = pin.nonLinearEffects
    gfj = pin.getFrameJacobian
    gfjd = pin.getFrameJacobianTimeVariation
    cmtv = pin.computeCentroidalMapTimeVariation
    ctm = pin.computeTotalMass
    lwa = _LWA

    def tick(qm, vm, t):
        jtv(model, data, qm, vm)
        ufp(model, data)
        crba(model, data, qm)
        nle(model, data, qm, vm)
        if com:
            cmtv(model, data, qm, vm)
            ctm(model, data)
        if frame_jacobians:
            for f in fids:
                gfj(model, data, f, lwa)
                gfjd(model, data, f, lwa)

    return tick


def _fallback_counter(ctrl) -> tuple[Callable, list[int]]:
    """Count the ticks in which some level's projection took the SVD path (rank
    loss or bad conditioning) instead of the Cholesky one: the product's
    per-level ``solver`` field, or the reference's diagnostics."""
    count = [0]
    if isinstance(ctrl, ReferenceController):

        def after():
            if any(d.solver == "svd" for d in ctrl.projection.diagnostics):
                count[0] += 1

        return after, count
    solver = ctrl._ws["solver"]  # a view: the tick writes it in place

    def after():
        if (solver == SVD).any():
            count[0] += 1

    return after, count


def _bounds_counter(ctrl) -> tuple[Callable, list[int]]:
    """Count the ticks in which the joint bounds changed the law (SNS active)
    and those in which they scaled a level down: ``[active, scaled]``."""
    from papc.constraints import STATUS_ACTIVE

    count = [0, 0]
    status, scale = ctrl._ws["bound_status"], ctrl._ws["level_scale"]

    def after():
        if int(status) & STATUS_ACTIVE:
            count[0] += 1
            if (scale < 1.0).any():
                count[1] += 1

    return after, count


def prime(ctrl, q0: np.ndarray, t0: float) -> None:
    """One tick at rest at ``(q0, t0)``, then each running PASF stepped past its
    start phase with that tick's ``[zbar; zbar_dot]``, so that the timed ticks run
    the steady filter (passthrough lasts one period: 20 000-30 000 ticks here)
    with a delay line that holds a signal close to the one that follows."""
    ctrl.compute(q0, np.zeros(ctrl.robot.nv), t0)
    for i, sl in enumerate(ctrl.slices):
        f = ctrl.pasf(i)
        if f is None:
            continue
        xi = np.concatenate([ctrl.zbar[sl], ctrl.zbar_dot[sl]])
        out_p = np.empty_like(xi)
        out_a = np.empty_like(xi)
        for _ in range(math.ceil(f.delay) + 2):
            f.step_into(xi, out_p, out_a)


# --------------------------------------------------------------------------- #
# sections
# --------------------------------------------------------------------------- #
def _build(key: str, kind: str, robots: dict, limits=None) -> tuple:
    """Controller ``kind`` of robot ``key``: ``(ctrl, q0, t_start, extra info)``.

    The Panda and G1 models are loaded once into ``robots`` and shared;
    ``limits`` (Panda and G1 only) is the controller's.
    """
    if key == "testbed":
        ctrl, q0, source = build_testbed(kind)
        return ctrl, q0, 1.0, {"source": source}  # separated law on, PASF running
    if key not in robots:
        robots[key] = {
            "panda": lambda: papc.load_robot(
                "panda", locked_joints=PANDA_FINGERS, geometry=False
            ),
            "anchor": lambda: papc.load_robot("panda", geometry=False),
            "floating": lambda: papc.load_robot(
                "g1", floating_base=True, geometry=False
            ),
        }.get(key, lambda: papc.load_robot("g1", geometry=False))()
    build = {
        "panda": build_panda,
        "anchor": build_anchor,
        "floating": build_floating,
    }.get(key, build_large)
    ctrl, q0 = build(kind, robots[key], limits=limits)
    return ctrl, q0, 0.0, {}


def _robot_info(ctrl, fids, com: bool, t_start: float, extra: dict) -> dict:
    """What a tick row measured: robot, levels, frames, options."""
    robot = ctrl.robot
    return {
        "robot": robot.name,
        "nv": robot.nv,
        "levels": [
            {
                "name": lv.name,
                "dim": lv.dim,
                "separated": lv.separated,
                "period_s": lv.period,
                "rho": lv.rho,
            }
            for lv in ctrl.levels
        ],
        "null_space": type(ctrl.null_space).__name__,
        "frames": [robot.model.frames[f].name for f in fids],
        "com": com,
        "dt": ctrl.dt,
        "t_start": t_start,
        **extra,
    }


def _robot_benches(key: str, robots: dict, total: int, warmup: int):
    """The benches of one robot: ``{name: TickBench}``, fallback counters, info.

    Names: the :data:`BACKENDS` (``compute``), ``"step"``
    (``Controller.step``), ``"floor"`` and ``"pass"`` (:func:`pinocchio_floor`),
    and for the :data:`LIMITED` robots ``"limits"`` (``compute`` of the same
    controller with ``limits=True``).
    """
    benches: dict[str, TickBench] = {}
    counters: dict[str, list[int]] = {}
    for kind in BACKENDS:
        ctrl, q0, t_start, extra = _build(key, kind, robots)
        prime(ctrl, q0, t_start)
        qs, vs, ts = smooth_trajectory(ctrl.robot, q0, total, t_start + DT, DT)
        after, counters[kind] = _fallback_counter(ctrl)
        benches[kind] = TickBench(ctrl.compute, qs, vs, ts, after=after)
        if kind == "numba":
            product, states = ctrl, (q0, t_start, extra, qs, vs, ts)
    q0, t_start, extra, qs, vs, ts = states
    # Controller.step: input checks and the result object on top
    sctrl = _build(key, "numba", robots)[0]
    prime(sctrl, q0, t_start)
    benches["step"] = TickBench(sctrl.step, qs, vs, ts)
    if key in LIMITED:  # the same tick with the joint bounds in the stack
        lctrl = _build(key, "numba", robots, limits=True)[0]
        prime(lctrl, q0, t_start)
        after, counters["limits"] = _bounds_counter(lctrl)
        benches["limits"] = TickBench(lctrl.compute, qs, vs, ts, after=after)
    robot = product.robot
    fids, com = task_frames(product)
    pairs = [robot.to_model(q, v) for q, v in zip(qs, vs, strict=True)]
    qms = [np.ascontiguousarray(p[0], float) for p in pairs]
    vms = [np.ascontiguousarray(p[1], float) for p in pairs]
    benches["floor"] = TickBench(pinocchio_floor(robot, fids, com), qms, vms, ts)
    benches["pass"] = TickBench(pinocchio_floor(robot, fids, com, False), qms, vms, ts)
    for bench in benches.values():
        bench.skip(warmup)
    for count in counters.values():
        count[:] = [0] * len(count)
    return benches, counters, _robot_info(product, fids, com, t_start, extra)


def _tick_entry(benches: dict, counters: dict, info: dict) -> dict:
    """One robot's JSON entry from its timed benches."""
    floor = bench_stats(benches["floor"])
    bare = bench_stats(benches["pass"])
    step = bench_stats(benches["step"])
    step["ratio_to_floor"] = step["median_us"] / floor["median_us"]
    entry = {"info": info, "floor": floor, "pinocchio_pass": bare, "step_numba": step}
    for kind in BACKENDS:
        s = bench_stats(benches[kind])
        s["label"] = LABELS[kind]
        s["ratio_to_floor"] = s["median_us"] / floor["median_us"]
        s["ratio_to_pass"] = s["median_us"] / bare["median_us"]
        s["best_round_ratio_to_floor"] = (
            s["best_round_median_us"] / floor["best_round_median_us"]
        )
        s["fallback_ticks"] = counters[kind][0]
        entry[kind] = s
    tick = entry["numba"]
    step["ratio_to_compute"] = step["median_us"] / tick["median_us"]
    step["best_round_ratio_to_compute"] = (
        step["best_round_median_us"] / tick["best_round_median_us"]
    )
    entry["step_over_compute"] = step["ratio_to_compute"]
    entry["numpy_over_numba"] = entry["numpy"]["median_us"] / tick["median_us"]
    if "limits" in benches:
        s = bench_stats(benches["limits"])
        s["label"] = "numba, limits=True"
        s["ratio_to_floor"] = s["median_us"] / floor["median_us"]
        s["ratio_to_limits_off"] = s["median_us"] / tick["median_us"]
        s["best_round_ratio_to_limits_off"] = (
            s["best_round_median_us"] / tick["best_round_median_us"]
        )
        s["bounds_active_ticks"], s["scaled_ticks"] = counters["limits"]
        entry["limits_on"] = s
        entry["limits_over_off"] = s["ratio_to_limits_off"]
    return entry


def measure_ticks(ticks: int, warmup: int, rounds: int, log) -> dict:
    """Control ticks of the three robots (product, NumPy reference,
    ``Controller.step``) and their floors, timed in interleaved rounds."""
    robots: dict = {}
    rows = {
        key: _robot_benches(key, robots, warmup + ticks, warmup) for key, *_ in ROBOTS
    }
    every = [bench for benches, _c, _i in rows.values() for bench in benches.values()]
    log(f"  built {len(every)} tick benches; timing {rounds} round(s)")
    per_round = [
        ticks // rounds + (1 if r < ticks % rounds else 0) for r in range(rounds)
    ]
    gc_was = gc.isenabled()
    gc.disable()
    try:
        for n in per_round:
            for bench in every:
                bench.run(n)
    finally:
        if gc_was:
            gc.enable()
    return {key: _tick_entry(*row) for key, row in rows.items()}


def measure_pasf(ticks: int, repeats: int) -> dict:
    """PASF tick for L = 300 and L = 30 000 (size 12) via bench_pasf.measure,
    alternated ``repeats`` times (``ticks`` timed ticks in all per length); the
    figures are the medians over the repeats, the ratio theirs."""
    from bench_pasf import measure

    n = max(ticks // repeats, 10)
    runs: dict[int, list[dict]] = {300: [], 30000: []}
    for _ in range(repeats):
        for L in runs:
            runs[L].append(measure(L, 12, n))
    out: dict = {"repeats": repeats, "ticks_per_repeat": n}
    for L, rs in runs.items():
        d = dict(rs[0])
        for k in (
            "step_median_us",
            "step_p99_us",
            "step_into_median_us",
            "step_into_p99_us",
        ):
            d[k] = float(np.median([r[k] for r in rs]))
        d["step_into_best_us"] = float(min(r["step_into_median_us"] for r in rs))
        d["step_into_repeats_us"] = [r["step_into_median_us"] for r in rs]
        d["ticks"] = n * repeats
        out[f"L{L}"] = d
    a, b = out["L300"], out["L30000"]
    out["ratio_step_into"] = b["step_into_median_us"] / a["step_into_median_us"]
    out["ratio_step_into_best"] = b["step_into_best_us"] / a["step_into_best_us"]
    out["ratio_step"] = b["step_median_us"] / a["step_median_us"]
    return out


def measure_simulator(seconds: float) -> dict:
    """Real-time factor of the testbed experiment (proposed, T = 1e-4 s)."""
    try:
        import papc.sim  # noqa: F401
        from papc import experiment
    except Exception as exc:  # the simulator may not exist yet
        return {"available": False, "reason": f"{type(exc).__name__}: {exc}"}
    try:
        warm = experiment.build("proposed", dt=DT, t0=0.0, t1=0.01)
        warm.simulator.run(warm.q0, warm.v0, 0.0, 0.01, progress=False)
        setup = experiment.build("proposed", dt=DT, t0=0.0, t1=seconds)
        gc.collect()
        start, cpu0 = time.perf_counter(), time.process_time()
        setup.simulator.run(setup.q0, setup.v0, 0.0, seconds, progress=False)
        wall, cpu = time.perf_counter() - start, time.process_time() - cpu0
    except Exception as exc:
        return {"available": False, "reason": f"{type(exc).__name__}: {exc}"}
    steps = round(seconds / DT)
    full = experiment.PAPER.t1 - experiment.PAPER.t0
    rtf = seconds / wall
    return {
        "available": True,
        "dt": DT,
        "t0": 0.0,
        "simulated_s": seconds,
        "steps": steps,
        "wall_s": wall,
        "cpu_s": cpu,
        "rtf": rtf,
        "rtf_cpu": seconds / cpu if cpu > 0 else None,
        "step_us": wall / steps * 1e6,
        "full_run_simulated_s": full,
        "full_run_wall_s_projected": full / rtf,
    }


def simulator_overhead(sim: dict, tick: dict) -> None:
    """Add the simulator's own cost per step to ``sim``: wall per step minus the
    testbed tick's median of the same run (the same controller, timed alone)."""
    if not sim.get("available"):
        return
    sim["controller_tick_us"] = tick["median_us"]
    sim["overhead_us_per_step"] = sim["step_us"] - tick["median_us"]
    sim["overhead_note"] = (
        "step_us minus ticks_us.testbed.numba.median_us: the simulator's "
        "integration, disturbances and logging per step (approximate)"
    )


def _rss_bytes() -> int | None:
    try:
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return None


def measure_memory(ticks: int) -> dict:
    """tracemalloc peak and RSS growth of building the testbed controller and
    running ``ticks`` ticks (robot model loaded before; kernels warmed up)."""
    warm, q0w, _ = build_testbed()
    warm.compute(q0w, np.zeros(warm.robot.nv), 1.0)
    del warm
    gc.collect()
    rss0 = _rss_bytes()
    maxrss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    tracemalloc.start()
    ctrl, q0, source = build_testbed()
    prime(ctrl, q0, 1.0)
    qs, vs, ts = smooth_trajectory(ctrl.robot, q0, ticks, 1.0 + DT, DT)
    traj_bytes = sum(a.nbytes for a in qs) + sum(a.nbytes for a in vs)
    for q, v, t in zip(qs, vs, ts, strict=True):
        ctrl.compute(q, v, t)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    rss1 = _rss_bytes()
    maxrss1 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    delay = sum(
        f._buf.nbytes
        for f in (ctrl.pasf(i) for i in range(len(ctrl.levels)))
        if f is not None and hasattr(f, "_buf")
    )
    return {
        "ticks": ticks,
        "source": source,
        "tracemalloc_peak_mb": peak / 2**20,
        "trajectory_arrays_mb": traj_bytes / 2**20,
        "pasf_delay_lines_mb": delay / 2**20,
        "rss_delta_mb": None if rss0 is None else (rss1 - rss0) / 2**20,
        "maxrss_delta_mb": (maxrss1 - maxrss0) / 1024.0,
        "note": "tracemalloc covers experiment.build (robot, controller, "
        "simulator) and the ticks, and the benchmark's own trajectory arrays: "
        "an upper bound for the controller",
    }


def machine_info() -> dict:
    """CPU, cores, versions, BLAS threading variables, load average."""
    cpu = platform.processor() or "unknown"
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        affinity = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        affinity = None
    try:
        import numba

        numba_version = numba.__version__
    except ImportError:  # pragma: no cover
        numba_version = None
    env = {
        k: v
        for k, v in os.environ.items()
        if any(s in k for s in ("OPENBLAS", "OMP_", "MKL_", "BLAS", "NUMBA_"))
    }
    virtual = None
    try:
        with open("/proc/cpuinfo") as fh:
            virtual = " hypervisor" in fh.read()
    except OSError:
        pass
    try:
        load = list(os.getloadavg())
    except OSError:  # pragma: no cover
        load = None
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "cores_usable": affinity,
        "platform": platform.platform(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "pinocchio": pin.__version__,
        "numba": numba_version,
        "papc": papc.__version__,
        "virtual_machine": virtual,
        "blas_env": env,
        "loadavg_start": load,
    }


# --------------------------------------------------------------------------- #
# profile: the parts of a tick
# --------------------------------------------------------------------------- #
class _Parts:
    """Accumulates per-tick time per part name [ns]."""

    def __init__(self) -> None:
        self.current: dict[str, int] = {}
        self.rows: list[dict[str, int]] = []

    def add(self, name: str, ns: int) -> None:
        self.current[name] = self.current.get(name, 0) + ns

    def wrap(self, name: str, fn: Callable) -> Callable:
        clock = _CLOCK
        add = self.add

        def timed(*args, **kwargs):
            a = clock()
            try:
                return fn(*args, **kwargs)
            finally:
                add(name, clock() - a)

        return timed

    def next_tick(self) -> None:
        self.rows.append(self.current)
        self.current = {}

    def table(self) -> dict[str, dict]:
        """Per part: median, p10 and p90 over the ticks [us] (0 when not called)."""
        names: list[str] = []
        for row in self.rows:
            names += [k for k in row if k not in names]
        out = {}
        for k in names:
            s = stats_us(np.array([row.get(k, 0) for row in self.rows], float))
            out[k] = {key: s[key] for key in ("median_us", "p10_us", "p90_us")}
        return out


class _Wraps:
    """Attributes of live objects or modules replaced while installed."""

    def __init__(self) -> None:
        self.items: list[tuple[object, str, Callable, object]] = []

    def add(self, obj, attr: str, wrapper: Callable) -> None:
        # an instance's or module's own attribute to put back, or None
        own = vars(obj).get(attr)
        self.items.append((obj, attr, wrapper, own))

    def install(self) -> None:
        for obj, attr, w, _own in self.items:
            setattr(obj, attr, w)

    def uninstall(self) -> None:
        for obj, attr, _w, own in self.items:
            if own is not None:
                setattr(obj, attr, own)
            elif attr in vars(obj):
                delattr(obj, attr)


#: the fused tick's stages, timed one by one (:func:`papc.tick.fused.tick`)
STAGES = (
    (fused.TASKS, "  stage 1 task_rows (fused.tick TASKS alone)"),
    (fused.PROJECT, "  stage 2 projection (fused.tick PROJECT alone)"),
    (fused.LAW, "  stage 3 control_law (fused.tick LAW alone)"),
)
#: what the profile cannot wrap: compiled functions called from compiled code
NOT_WRAPPED = (
    "inside the stages (compiled callees of compiled code): "
    "inputs.finish_dynamics, fused.frame_placements, tasks._compiled."
    "frame_jacobians and fill_tasks, fused._com_rows (task_rows); "
    "project.project_levels and integrate_zbar (projection); "
    "commands.sinusoid_terms, separation.separate, law.pd_law, "
    "joint_accelerations, torques, saturate (control_law)"
)


def _part_wraps(ctrl, parts: _Parts) -> _Wraps:
    """Wrappers for every Python-level call of ``CompiledTick.run``."""
    tick = ctrl._tick
    targets = [
        (tick, "_copy", "inputs.copy_inputs (actuator map)"),
        (tick, "_pass", "Pinocchio pass (robot.tick_calls)"),
        (tick, "evaluate_commands", "Python commands (evaluate_commands)"),
        (tick, "_frames_one_by_one", "frame placements from Python"),
        (tick, "_posture_error", "posture error (robot.difference)"),
    ]
    for task, _sl in tick.python_tasks:
        targets.append((task, "fill", f"fill: {type(task).__name__} ({task.name})"))
    targets.append((tick, "_call", "fused.tick (stages 1-3, compiled)"))
    targets.append((tick, "_torque", "rnea (robot.tick_calls)"))
    targets.append((tick, "_finish", "fused.finish_torque (compiled)"))
    w = _Wraps()
    for obj, attr, name in targets:
        w.add(obj, attr, parts.wrap(name, getattr(obj, attr)))
    return w


def _stage_wraps(ctrl, parts: _Parts) -> _Wraps:
    """The controller's ``fused.tick`` call replaced by its stages called one at a
    time, each timed.

    Same result as one call (the stages run in order on the same workspace);
    each call pays the compiled entry, the input check and the buffer split once
    more.
    """
    whole = fused.tick
    clock = _CLOCK
    add = parts.add

    def staged(stages, t, floats, ints, memory, q, v):
        result = 0
        for bit, name in STAGES:
            if stages & bit:
                a = clock()
                r = whole(bit, t, floats, ints, memory, q, v)
                add(name, clock() - a)
                if bit == fused.LAW:
                    result = r
        return result

    w = _Wraps()
    w.add(ctrl._tick, "_call", staged)
    return w


def profile_controller(
    make: Callable, ticks: int, warmup: int, block: int = 50
) -> dict:
    """Time the parts of ``Controller.compute`` by wrapping them on live objects.

    Wrapped (blocks "parts"): ``papc.tick.inputs.copy_inputs`` (as
    ``papc.tick.assemble`` calls it), the Pinocchio pass and ``rnea``
    (``robot.tick_calls``), the compiled tick's Python commands, Python frame
    placements and posture error (``nq != nv``), each user task's ``fill``, and
    ``papc.tick.fused.tick``.
    In blocks "stages", ``fused.tick`` runs its stages ``task_rows``,
    ``projection``, ``control_law`` one call each (:data:`STAGES`); what is
    compiled inside them cannot be wrapped (:data:`NOT_WRAPPED`). Blocks of
    ``block`` plain ticks alternate with wrapped ones along the same trajectory,
    so that load from other processes hits them alike. "glue" is the plain
    tick's median minus the sum of the parts' medians: ``Controller.compute``
    and ``CompiledTick.run`` themselves (approximate: medians do not add).
    """
    ctrl, q0, t_start = make()
    prime(ctrl, q0, t_start)
    qs, vs, ts = smooth_trajectory(ctrl.robot, q0, warmup + 3 * ticks, t_start + DT, DT)
    parts, stages = _Parts(), _Parts()
    modes = (
        (
            _part_wraps(ctrl, parts),
            TickBench(ctrl.compute, qs, vs, ts, parts.next_tick),
        ),
        (
            _stage_wraps(ctrl, stages),
            TickBench(ctrl.compute, qs, vs, ts, stages.next_tick),
        ),
    )
    plain = TickBench(ctrl.compute, qs, vs, ts)
    plain.skip(warmup)
    done = 0
    gc.disable()
    try:
        while done < ticks:
            n = min(block, ticks - done)
            plain.run(n)
            for wraps, bench in modes:
                bench.cursor = plain.cursor
                wraps.install()
                try:
                    bench.run(n)
                finally:
                    wraps.uninstall()
                plain.cursor = bench.cursor
            done += n
    finally:
        gc.enable()
    table = parts.table()
    tick = stats_us(plain.ns())
    top = sum(s["median_us"] for s in table.values())
    table.update(stages.table())
    table["  (sum of the stages called one by one)"] = {
        "median_us": sum(s["median_us"] for s in stages.table().values()),
        "p10_us": None,
        "p90_us": None,
    }
    table["glue (compute, CompiledTick.run)"] = {
        "median_us": tick["median_us"] - top,
        "p10_us": None,
        "p90_us": None,
    }
    return {
        "backend": "numba",
        "tick": tick,
        "wrapped_tick": stats_us(modes[0][1].ns()),
        "staged_tick": stats_us(modes[1][1].ns()),
        "parts": table,
        "not_wrapped": NOT_WRAPPED,
    }


def profile_simulator(seconds: float) -> dict:
    """Share of ``Controller.compute`` in the simulator's wall time (the rest is
    the simulator: disturbances, ABA, integration, recording)."""
    try:
        import papc.sim  # noqa: F401
        from papc import experiment
    except Exception as exc:
        return {"available": False, "reason": f"{type(exc).__name__}: {exc}"}
    setup = experiment.build("proposed", dt=DT, t0=0.0, t1=seconds)
    ctrl = setup.controller
    spent: list[int] = []
    inner = ctrl.compute
    clock = _CLOCK
    append = spent.append

    def compute(q, v, t):
        a = clock()
        tau = inner(q, v, t)
        append(clock() - a)
        return tau

    ctrl.compute = compute
    ctrl.compute(setup.q0, setup.v0, 0.0)  # kernels loaded, not timed
    spent.clear()
    gc.collect()
    cpu0 = time.process_time()
    setup.simulator.run(setup.q0, setup.v0, 0.0, seconds, progress=False)
    cpu = time.process_time() - cpu0
    steps = round(seconds / DT)
    per = np.array(spent, dtype=float) * 1e-3
    step_cpu = cpu / steps * 1e6
    ctrl_med = float(np.median(per))
    return {
        "available": True,
        "simulated_s": seconds,
        "cpu_s": cpu,
        "step_cpu_us": step_cpu,
        "controller_calls": int(per.size),
        "controller_median_us": ctrl_med,
        "simulator_us_per_step": step_cpu - ctrl_med,
        "controller_share": ctrl_med / step_cpu,
        "note": "per-step CPU time; the simulator's own part is that minus the "
        "controller's median tick",
    }


def measure_profile(ticks: int, warmup: int) -> dict:
    """Part breakdowns of the product's testbed, Panda and G1 ticks (keys
    ``"<robot>/numba"``; the NumPy reference is not profiled)."""

    def testbed():
        c, q0, _ = build_testbed()
        return c, q0, 1.0

    def panda():
        return (*build_panda(), 0.0)

    def large():
        return (*build_large(), 0.0)

    return {
        f"{key}/numba": profile_controller(make, ticks, warmup)
        for key, make in (("testbed", testbed), ("panda", panda), ("large", large))
    }


# --------------------------------------------------------------------------- #
# report
# --------------------------------------------------------------------------- #
def _f(x, fmt="{:.2f}") -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return fmt.format(x)


def evaluate_targets(res: dict) -> list[dict]:
    """One row per target: name, value, target text, met."""
    rows = []
    ticks = res["ticks_us"]
    for key, _label, (tgt, stretch), rt in ROBOTS:
        s = ticks[key]["numba"]
        if tgt is not None:
            rows.append(
                {
                    "name": f"{key} tick (numba)",
                    "value": s["median_us"],
                    "unit": "us",
                    "target": f"<= {tgt:g} us",
                    "met": bool(s["median_us"] <= tgt),
                }
            )
        if stretch is not None:
            rows.append(
                {
                    "name": f"{key} tick (numba), stretch",
                    "value": s["median_us"],
                    "unit": "us",
                    "target": f"<= {stretch:g} us",
                    "met": bool(s["median_us"] <= stretch),
                }
            )
        if rt is not None:
            rows.append(
                {
                    "name": f"{key} tick / floor (numba)",
                    "value": s["ratio_to_floor"],
                    "unit": "x",
                    "target": f"<= {rt:g}",
                    "met": bool(s["ratio_to_floor"] <= rt),
                }
            )
        if "limits_on" in ticks[key]:
            r = ticks[key]["limits_over_off"]
            rows.append(
                {
                    "name": f"{key} tick limits on / off (numba)",
                    "value": r,
                    "unit": "x",
                    "target": f"<= {TARGETS['limits_over_off']:g}",
                    "met": bool(r <= TARGETS["limits_over_off"]),
                }
            )
        r = ticks[key]["step_over_compute"]
        rows.append(
            {
                "name": f"{key} step / compute (numba)",
                "value": r,
                "unit": "x",
                "target": f"<= {TARGETS['step_over_compute']:g}",
                "met": bool(r <= TARGETS["step_over_compute"]),
            }
        )
    r = res["pasf"]["ratio_step_into"]
    rows.append(
        {
            "name": "PASF L=30000 / L=300 (step_into)",
            "value": r,
            "unit": "x",
            "target": f"<= {TARGETS['pasf_ratio']:.2f}",
            "met": bool(r <= TARGETS["pasf_ratio"]),
        }
    )
    sim = res["simulator"]
    rows.append(
        {
            "name": "simulator real-time factor",
            "value": sim.get("rtf"),
            "unit": "x",
            "target": f">= {TARGETS['simulator_rtf']:g}",
            "met": None if not sim.get("available") else bool(sim["rtf"] >= 2.0),
        }
    )
    mem = res["memory"]["tracemalloc_peak_mb"]
    rows.append(
        {
            "name": "testbed controller memory (tracemalloc peak)",
            "value": mem,
            "unit": "MB",
            "target": f"<= {TARGETS['memory_mb']:g} MB",
            "met": bool(mem <= TARGETS["memory_mb"]),
        }
    )
    return rows


def format_report(res: dict) -> str:
    """The printed tables."""
    m = res["machine"]
    lines = [
        f"papc speed suite  ({'quick' if res['quick'] else 'full'}: "
        f"{res['ticks']} timed ticks per row in {res['rounds']} round(s), "
        f"warm-up {res['warmup']})",
        f"machine: {m['cpu']}, {m['cores']} cores ({m['cores_usable']} usable); "
        f"python {m['python']}, numpy {m['numpy']}, pinocchio {m['pinocchio']}, "
        f"numba {m['numba']}",
        f"BLAS env: {m['blas_env'] or 'none'}; load average "
        f"{_f(m['loadavg_start'][0]) if m['loadavg_start'] else '-'} at start, "
        f"{_f(res['loadavg_end'][0]) if res.get('loadavg_end') else '-'} at end; "
        f"timer overhead {res['timer_overhead_us']:.3f} us (not subtracted)",
        "",
    ]
    for key, label, *_ in ROBOTS:
        info = res["ticks_us"][key]["info"]
        frames = ", ".join(info["frames"]) + (" + CoM" if info["com"] else "")
        lines.append(f"  {key}: {label}; frames {frames}")
    lines.append("")
    head = (
        f"{'name':<42} {'median us':>10} {'p10':>8} {'p90':>8} {'best rnd':>9} "
        f"{'x floor':>8} {'target':>14} {'met?':>5}"
    )
    lines += [head, "-" * len(head)]

    def row(name, s, ratio=None, target="", met=None):
        lines.append(
            f"{name:<42} {_f(s.get('median_us')):>10} {_f(s.get('p10_us')):>8} "
            f"{_f(s.get('p90_us')):>8} {_f(s.get('best_round_median_us')):>9} "
            f"{_f(ratio):>8} {target:>14} "
            f"{'' if met is None else ('yes' if met else 'NO'):>5}"
        )

    for key, _label, (tgt, stretch), rt in ROBOTS:
        e = res["ticks_us"][key]
        for kind in BACKENDS:
            s = e[kind]
            texts: list[str] = []
            met = None
            if kind == "numba" and tgt is not None:
                texts.append(f"<={tgt:g}" + (f" ({stretch:g})" if stretch else ""))
                met = s["median_us"] <= tgt
            if kind == "numba" and rt is not None:
                texts.append(f"x<={rt:g}")
                met = (met is None or met) and s["ratio_to_floor"] <= rt
            tt = ", ".join(texts)
            note = f" [{s['fallback_ticks']} svd]" if s["fallback_ticks"] else ""
            row(f"{key} tick, {LABELS[kind]}{note}", s, s["ratio_to_floor"], tt, met)
            if kind == "numba":
                st = e["step_numba"]
                r = e["step_over_compute"]
                lim = TARGETS["step_over_compute"]
                row(
                    f"  (Controller.step: {r:.2f}x compute)",
                    st,
                    st["ratio_to_floor"],
                    f"step<={lim:g}x",
                    r <= lim,
                )
        if "limits_on" in e:
            s = e["limits_on"]
            r, lim = e["limits_over_off"], TARGETS["limits_over_off"]
            row(
                f"{key} tick, numba, limits=True",
                s,
                s["ratio_to_floor"],
                f"<={lim:g}x off",
                r <= lim,
            )
            lines.append(
                f"  (limits on / off: {r:.2f}x; bounds active in "
                f"{s['bounds_active_ticks']} of {s['samples']} ticks, a level "
                f"scaled in {s['scaled_ticks']})"
            )
        lines.append(
            f"  (NumPy reference / numba: {e['numpy_over_numba']:.1f}x; "
            "a test oracle, no target)"
        )
        row(f"{key} Pinocchio floor", e["floor"], 1.0)
        bare = e["pinocchio_pass"]
        row(
            "  (pass only, no frame reads)",
            bare,
            bare["median_us"] / e["floor"]["median_us"],
        )
    p = res["pasf"]
    for k in ("L300", "L30000"):
        d = p[k]
        s = {
            "median_us": d["step_into_median_us"],
            "best_round_median_us": d["step_into_best_us"],
        }
        row(f"PASF step_into {k}, size 12", s)
    ok = p["ratio_step_into"] <= TARGETS["pasf_ratio"]
    row(
        "PASF L=30000 / L=300",
        {},
        p["ratio_step_into"],
        f"x<={TARGETS['pasf_ratio']:.2f}",
        ok,
    )
    lines += ["", f"{'other figures':<46} {'value':>12} {'target':>12} {'met?':>5}"]
    lines.append("-" * 78)
    sim = res["simulator"]
    if sim.get("available"):
        lines.append(
            f"{'simulator RTF, testbed T=1e-4 s':<46} {sim['rtf']:>12.2f} {'>=2':>12} "
            f"{'yes' if sim['rtf'] >= 2 else 'NO':>5}"
        )
        lines.append(
            f"{'  simulated / wall [s]':<46} "
            f"{sim['simulated_s']:>5.2f} / {sim['wall_s']:<6.2f}"
        )
        lines.append(f"{'  per step [us]':<46} {sim['step_us']:>12.2f}")
        lines.append(
            f"{'  of which the simulator (minus testbed tick)':<46} "
            f"{_f(sim.get('overhead_us_per_step')):>12}"
        )
        lines.append(
            f"{'  RTF on CPU time (less sensitive to load)':<46} "
            f"{_f(sim['rtf_cpu']):>12}"
        )
        lines.append(
            f"{'  projected wall, full 72 s run [s]':<46} "
            f"{sim['full_run_wall_s_projected']:>12.1f}"
        )
    else:
        lines.append(f"{'simulator RTF':<46} {'unavailable':>12}  ({sim['reason']})")
    mem = res["memory"]
    lines.append(
        f"{'testbed controller memory, tracemalloc [MB]':<46} "
        f"{mem['tracemalloc_peak_mb']:>12.2f} {'<=10':>12} "
        f"{'yes' if mem['tracemalloc_peak_mb'] <= 10 else 'NO':>5}"
    )
    lines.append(
        f"{'  of which PASF delay lines [MB]':<46} {mem['pasf_delay_lines_mb']:>12.2f}"
    )
    lines.append(
        f"{'  of which trajectory arrays (bench) [MB]':<46} "
        f"{mem['trajectory_arrays_mb']:>12.2f}"
    )
    lines.append(
        f"{'  RSS growth / max-RSS growth [MB]':<46} "
        f"{_f(mem['rss_delta_mb']):>5} / {_f(mem['maxrss_delta_mb'])}"
    )
    met = [r for r in res["targets"] if r["met"] is not None]
    lines += [
        "",
        f"targets met: {sum(r['met'] for r in met)} of {len(met)}"
        + (
            f" ({len(res['targets']) - len(met)} not measurable)"
            if len(met) < len(res["targets"])
            else ""
        ),
    ]
    if "profile" in res:
        lines += [
            "",
            "where the time goes (median us per tick; wrappers add ~0.1 us each)",
        ]
        for key, prof in res["profile"].items():
            lines.append(
                f"  {key}: tick {prof['tick']['median_us']:.2f} us "
                f"(parts wrapped {prof['wrapped_tick']['median_us']:.2f}, "
                f"stages called one by one {prof['staged_tick']['median_us']:.2f})"
            )
            for name, s in prof["parts"].items():
                lines.append(f"    {name:<52} {_f(s['median_us']):>8}")
        lines.append(f"  not wrapped: {NOT_WRAPPED}")
        sp = res.get("simulator_profile", {})
        if sp.get("available"):
            lines.append(
                f"  simulator step {sp['step_cpu_us']:.2f} us CPU: controller "
                f"{sp['controller_median_us']:.2f} us (median, "
                f"{100 * sp['controller_share']:.0f} %), simulator itself "
                f"{sp['simulator_us_per_step']:.2f} us"
            )
    return "\n".join(lines)


def run(ticks: int, quick: bool, profile: bool, log) -> dict:
    """All sections; returns the JSON-ready result."""
    warmup = 200 if quick else 2000
    rounds = 4 if quick else 20
    res: dict = {
        "schema": SCHEMA,
        "quick": quick,
        "ticks": ticks,
        "warmup": warmup,
        "rounds": rounds,
        "dt": DT,
    }
    res["machine"] = machine_info()
    res["timer_overhead_us"] = timer_overhead_ns() * 1e-3
    log("memory ...")
    res["memory"] = measure_memory(1000)
    log("control ticks ...")
    res["ticks_us"] = measure_ticks(ticks, warmup, rounds, log)
    log("PASF ...")
    res["pasf"] = measure_pasf(ticks, 1 if quick else 5)
    log("simulator ...")
    res["simulator"] = measure_simulator(0.2 if quick else 2.0)
    simulator_overhead(res["simulator"], res["ticks_us"]["testbed"]["numba"])
    if profile:
        log("profile ...")
        res["profile"] = measure_profile(max(ticks // 5, 500), warmup)
        res["simulator_profile"] = profile_simulator(0.1 if quick else 0.5)
    try:
        res["loadavg_end"] = list(os.getloadavg())
    except OSError:  # pragma: no cover
        res["loadavg_end"] = None
    res["targets"] = evaluate_targets(res)
    return res


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", metavar="FILE", help="write all figures to FILE")
    ap.add_argument("--ticks", type=int, default=None, help="timed ticks per row")
    ap.add_argument("--quick", action="store_true", help="~1000 ticks, short runs")
    ap.add_argument("--profile", action="store_true", help="time the parts of a tick")
    args = ap.parse_args(argv)
    ticks = args.ticks if args.ticks is not None else (1000 if args.quick else 10000)
    if ticks < 10:
        ap.error(f"--ticks: expected at least 10, got {ticks}")

    def log(msg: str) -> None:
        print(msg, file=sys.stderr, flush=True)

    res = run(ticks, args.quick, args.profile, log)
    print(format_report(res))
    if args.json:
        log(f"wrote {write_json(args.json, res)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
