"""The fused tick: every stage after the Pinocchio pass in one compiled call.

:func:`tick` composes the stages, each a small compiled function of its own
module, in the order of the paper (sections II-III):

1. :func:`task_rows`: ``M`` and ``h`` in control coordinates
   (:mod:`papc.tick.inputs`), the frame placements and Jacobians, every
   built-in task's rows (the tasks' own compiled fills, :mod:`papc.tasks`);
2. :func:`projection`: the k-level projection with ``dGamma`` and eq. (31)
   (:mod:`papc.tick.project`), the ``zbar_leak`` pull and the start of the
   integral;
3. :func:`control_law`: the commands (:mod:`papc.tick.commands`), the PASFs
   (:mod:`papc.tick.separation`), the PD law (29), the impedance law of the
   levels that have one (:mod:`papc.tick.impedance`: their task-space inertia
   and (I3)), the joint accelerations and the torque with its saturation
   (:mod:`papc.tick.law`).

The method, in the paper's words (sections II-III):

1. ``Robot.update(q, v)``: one Pinocchio pass.
2. Each level's tasks give ``x_i``, ``J_i`` and ``dJ_i/dt`` (several tasks in a
   level stack their rows).
3. The k-level null-space projection (:mod:`papc.priority`): ``Jbar_i``,
   ``Gamma``, ``Gamma^+``, ``dGamma/dt``, the remaining null space ``N_{k+1}``.
4. The prioritized coordinates ``zbar`` by eq. (31), integrated with the exact
   increments of the higher levels' coordinates, and ``zbar_dot = Gamma v`` (32).
5. Per separated level, the PASF splits ``[zbar_i; zbar_dot_i]`` into periodic
   and aperiodic parts (35b).
6. The PD law (29) per level gives ``zdd_ref``: periodic gains on the periodic
   part, aperiodic gains on the aperiodic part (a conventional level has one set
   of gains on the whole ``zbar_i``). By default the commands' accelerations are
   fed forward (the paper's (29) has no feed-forward; set ``feedforward=False``
   for the paper's law).
7. ``qdd = Gamma^+ (zdd_ref - dGamma/dt v) + N_{k+1} a_null`` and
   ``tau = M qdd + h`` (the general form of (23)-(24), with ``h = C v + g``).
   ``a_null`` is the null-space term: joint damping by default, or a posture.

Its buffers are the fields of :mod:`papc.tick.workspace`. User task types
(Python ``fill``) are filled between stages 1 and 2: the caller runs
:data:`TASKS` alone, fills them, then :data:`PROJECT` | :data:`LAW`.
"""

from __future__ import annotations

import math

from .._jit import jit
from ..constraints.contacts import contact_torques
from ..constraints.joint_limits import viable_box
from ..constraints.sns import STATUS_ACTIVE, STATUS_INFEASIBLE, sns_stage
from ..tasks import _compiled
from ..tasks.center_of_mass import linear_momentum_map
from . import impedance, law, memory
from .commands import hold_commands, sinusoid_terms
from .inputs import apply_map, finish_dynamics, robot_split, take_inputs
from .project import integrate_zbar, project_levels
from .separation import separate
from .workspace import F, cube, imat, iscalar, ivec, mat, scalar, set_iscalar, vec

__all__ = [
    "ACTIVE",
    "ALL",
    "BAD_INPUT",
    "BOUNDED",
    "CONTACT",
    "INFEASIBLE",
    "LAW",
    "NONFINITE",
    "PROJECT",
    "RANK_LOST",
    "SATURATED",
    "SCALED",
    "TASKS",
    "TORQUE_PENDING",
    "WATCHED",
    "finish_torque",
    "tick",
]

# stages (bits of tick's first argument)
TASKS = 1
PROJECT = 2
LAW = 4
ALL = TASKS | PROJECT | LAW
# result bits
SATURATED = 1
ACTIVE = 2  # the separated law ran (t >= separation_start)
NONFINITE = 4  # a torque came out NaN or infinite
RANK_LOST = 8  # a level lost rank (its pseudo-inverse is truncated)
BOUNDED = 16  # a joint or torque bound acted (Saturation in the Null Space ran)
SCALED = 32  # a level was scaled down to stay within the bounds
INFEASIBLE = 64  # the bounds could not all be met this tick
CONTACT = 128  # a contact force left its friction cone or a CoP its foot
BAD_INPUT = 256  # q or v had a wrong length or a non-finite value: nothing ran
TORQUE_PENDING = 512  # qdd is ready: rnea, then finish_torque (no M in the tick)
WATCHED = RANK_LOST | NONFINITE | SATURATED | SCALED | INFEASIBLE | CONTACT
"""Result bits the controller's monitor reads (:mod:`papc.monitor`)."""


@jit
def frame_placements(floats, ints, oMf):  # pragma: no cover - compiled
    """The tasks' frame placements from Pinocchio's ``oMf`` memory, in place.

    ``oMf`` (nframes, 12): per frame a column-major rotation, then the
    translation. Without ``block`` the caller wrote ``frames`` itself.
    """
    if not iscalar(ints, F.block):
        return
    H = cube(floats, ints, F.frames)
    fids = ivec(ints, F.frame_ids)
    for f in range(H.shape[0]):
        src = oMf[fids[f]]
        for r in range(3):
            for c in range(3):
                H[f, r, c] = src[3 * c + r]
            H[f, r, 3] = src[9 + r]
            H[f, 3, r] = 0.0
        H[f, 3, 3] = 1.0


@jit
def task_rows(
    floats,
    ints,
    q,
    v,
    vm,
    M,
    h,
    S,
    oMf,
    Jdata,
    dJdata,
    M_raw,
    nle,
    Ag,
    dAg,
    com,
    inertias,
):  # pragma: no cover - compiled
    """Stage 1: dynamics in control coordinates and every built-in task's rows.

    With ``com_compiled`` the CoM rows' inputs (the linear rows of ``Ag`` and
    ``dAg``, ``com``, the total mass) come from the joint Jacobians and the
    model's live ``inertias`` (:func:`linear_momentum_map`), not from Pinocchio.
    """
    mapped = iscalar(ints, F.mapped) != 0
    if iscalar(ints, F.uses_mass):
        finish_dynamics(M_raw, nle, S, mapped, M, h)
    frame_placements(floats, ints, oMf)
    if iscalar(ints, F.com_compiled):  # in place of Pinocchio's centroidal map
        linear_momentum_map(
            oMf,
            Jdata,
            dJdata,
            vm,
            imat(ints, F.com_joints),
            inertias,
            mat(floats, ints, F.com_work),
            Ag,
            dAg,
            com,
        )
        vec(floats, ints, F.mass)[0] = mat(floats, ints, F.com_work)[0, 0]
    H = cube(floats, ints, F.frames)
    J6 = cube(floats, ints, F.frame_J)
    dJ6 = cube(floats, ints, F.frame_dJ)
    _compiled.frame_jacobians(
        Jdata, dJdata, H, mat(floats, ints, F.masks), S, mapped, vm, J6, dJ6
    )
    rows = imat(ints, F.task_rows)
    X = vec(floats, ints, F.x)
    J = mat(floats, ints, F.J)
    Jd = mat(floats, ints, F.Jd)
    _compiled.fill_tasks(
        rows,
        mat(floats, ints, F.task_refs),
        H,
        J6,
        dJ6,
        q,
        v,
        X,
        J,
        Jd,
        S,
        mapped,
        Ag,
        dAg,
        com,
        scalar(floats, ints, F.mass),
    )


@jit
def projection(floats, ints, q, v):  # pragma: no cover - compiled
    """Stage 2: the projection, eq. (31)-(32), the leak and the integral's start.

    At the integral's start (the first tick after build or reset) the holding
    commands take the task values and the posture its reference.
    """
    offs = ivec(ints, F.level_offsets)
    J = mat(floats, ints, F.J)
    X = vec(floats, ints, F.x)
    zbar = vec(floats, ints, F.zbar)
    Gamma = mat(floats, ints, F.Gamma)
    Gp0 = mat(floats, ints, F.Gamma_pinv_exact)
    empty3 = cube(floats, ints, F.frames)[:0]
    empty2 = mat(floats, ints, F.J)[:0]
    project_levels(
        J,
        mat(floats, ints, F.Jd),
        v,
        offs,
        scalar(floats, ints, F.damping2),
        scalar(floats, ints, F.rank_tol),
        scalar(floats, ints, F.cond2_max),
        Gamma,
        mat(floats, ints, F.Gamma_pinv),
        Gp0,
        vec(floats, ints, F.Gamma_dot_v),
        mat(floats, ints, F.N),
        vec(floats, ints, F.sigma_min),
        vec(floats, ints, F.sigma_max),
        ivec(ints, F.rank),
        ivec(ints, F.solver),
        vec(floats, ints, F.scratch),
        False,
        empty3,
        empty3,
        empty2,
        empty2,
    )
    started = iscalar(ints, F.started) != 0
    integrate_zbar(
        J,
        X,
        v,
        Gamma,
        Gp0,
        offs,
        started,
        vec(floats, ints, F.x_prev),
        mat(floats, ints, F.C_prev),
        zbar,
        vec(floats, ints, F.zbar_dot),
        mat(floats, ints, F.C),
        vec(floats, ints, F.dz),
    )
    if started:
        leak = scalar(floats, ints, F.leak_dt)
        if leak > 0.0:
            for r in range(offs[1], X.shape[0]):
                zbar[r] += leak * (X[r] - zbar[r])
    else:
        set_iscalar(ints, F.started, 1)
        hold_commands(floats, ints)
        if iscalar(ints, F.take_qref):
            ns = mat(floats, ints, F.null_space)
            for j in range(ns.shape[1]):
                ns[2, j] = q[j]


@jit
def control_law(t, floats, ints, q, v, M, h, S):  # pragma: no cover - compiled
    """Stage 3: commands, PASFs, PD law (29), ``qdd``, ``tau``; the result bits.

    Without ``uses_mass`` it stops at ``qdd`` (written in the model's coordinates
    too) and returns :data:`TORQUE_PENDING`: the caller runs Pinocchio's
    ``rnea`` (``M qdd + h`` in one pass) and :func:`finish_torque`.
    """
    sinusoid_terms(t, floats, ints)
    start = scalar(floats, ints, F.separation_start)
    has_start = iscalar(ints, F.has_start) != 0
    active = (not has_start) or t >= start
    separate(t, floats, ints, start if has_start else -math.inf)
    zdd = vec(floats, ints, F.zdd_ref)
    pc = mat(floats, ints, F.periodic_cmd)
    ac = mat(floats, ints, F.aperiodic_cmd)
    parts = mat(floats, ints, F.parts)
    law.pd_law(
        active,
        imat(ints, F.pasf_index),
        ivec(ints, F.pasf_split),
        vec(floats, ints, F.pasf_periodic),
        vec(floats, ints, F.pasf_aperiodic),
        mat(floats, ints, F.gains),
        pc,
        ac,
        vec(floats, ints, F.zbar),
        vec(floats, ints, F.zbar_dot),
        parts,
        zdd,
    )
    rank = ivec(ints, F.rank)
    offs = ivec(ints, F.level_offsets)
    if iscalar(ints, F.uses_impedance):
        flags = imat(ints, F.impedance_parts)
        lam = mat(floats, ints, F.Lambda_inv)
        impedance.task_mobility(M, mat(floats, ints, F.Gamma), offs, flags, lam)
        impedance.impedance_law(
            active, flags, offs, mat(floats, ints, F.impedance), pc, ac, parts, lam, zdd
        )
    lost = False
    for i in range(rank.shape[0]):
        if rank[i] < offs[i + 1] - offs[i]:
            lost = True
    use_null = lost or offs[offs.shape[0] - 1] < v.shape[0]
    a_null = vec(floats, ints, F.a_null)
    law.null_acceleration(
        mat(floats, ints, F.null_space),
        iscalar(ints, F.manifold) != 0,
        vec(floats, ints, F.posture_error),
        q,
        v,
        a_null,
    )
    result = ACTIVE if active else 0
    if lost:
        result |= RANK_LOST
    if iscalar(ints, F.has_bounds):
        result |= bounded_accelerations(floats, ints, q, v, M, h, use_null)
    else:
        qdd = vec(floats, ints, F.qdd)
        law.joint_accelerations(
            vec(floats, ints, F.zdd_ref),
            vec(floats, ints, F.Gamma_dot_v),
            mat(floats, ints, F.Gamma_pinv),
            mat(floats, ints, F.N),
            a_null,
            use_null,
            qdd,
        )
        if not iscalar(ints, F.uses_mass):
            mapped = iscalar(ints, F.mapped) != 0
            apply_map(S, qdd, vec(floats, ints, F.qdd_model), mapped, False)
            return result | TORQUE_PENDING
        law.torques(M, qdd, h, vec(floats, ints, F.tau_raw))
    return result | torque_stage(floats, ints)


@jit
def torque_stage(floats, ints):  # pragma: no cover - compiled
    """After ``tau_raw``: the contact forces, the finiteness check, saturation."""
    result = 0
    if iscalar(ints, F.has_contacts):
        result |= contact_wrenches(floats, ints)
    return result | torque_output(floats, ints)


@jit
def finish_torque(floats, ints, memory_table):  # pragma: no cover - compiled
    """Stage 3 after Pinocchio's ``rnea``: ``tau_raw``, then :func:`torque_stage`.

    ``tau_raw`` is ``data.tau`` (``S^T data.tau`` when the robot has an actuator
    map); returns :func:`torque_stage`'s result bits.
    """
    table = memory.arrays(memory_table)
    S = robot_split(
        table[0],
        iscalar(ints, F.nq),
        iscalar(ints, F.nv),
        iscalar(ints, F.mq),
        iscalar(ints, F.mv),
    )[6]
    mapped = iscalar(ints, F.mapped) != 0
    apply_map(S, table[9], vec(floats, ints, F.tau_raw), mapped, True)
    return torque_stage(floats, ints)


@jit
def contact_wrenches(floats, ints):  # pragma: no cover - compiled
    """Stage 3b: contact forces and torques on the actuated joints only.

    ``tau_raw`` (``M qdd + h``) becomes ``M qdd + h - Jc^T f`` with ``f`` the
    weighted minimum-norm solution of the free flyer's rows
    (:func:`papc.constraints.contacts.contact_torques`); :data:`CONTACT` when a
    force left its cone or a centre of pressure its foot.
    """
    bad = contact_torques(
        vec(floats, ints, F.tau_raw),
        cube(floats, ints, F.frame_J),
        cube(floats, ints, F.frames),
        imat(ints, F.contact_meta),
        mat(floats, ints, F.contact_par),
        vec(floats, ints, F.contact_weight),
        mat(floats, ints, F.contact_J),
        vec(floats, ints, F.contact_forces),
        mat(floats, ints, F.contact_cop),
        imat(ints, F.contact_flags),
    )
    return CONTACT if bad else 0


@jit
def bounded_accelerations(floats, ints, q, v, M, h, use_null):  # pragma: no cover
    """``qdd`` and ``tau`` inside the joint bounds (papc.constraints), in priority.

    The viability box of the position, velocity and acceleration limits, then
    Saturation in the Null Space with the torque bounds; :data:`BOUNDED` and
    :data:`SCALED` bits, the SNS status in ``bound_status``.
    """
    lo = vec(floats, ints, F.acc_lo)
    hi = vec(floats, ints, F.acc_hi)
    viable_box(
        q,
        v,
        ivec(ints, F.bound_q_index),
        vec(floats, ints, F.bound_q_min),
        vec(floats, ints, F.bound_q_max),
        vec(floats, ints, F.bound_v_max),
        vec(floats, ints, F.bound_a_max),
        vec(floats, ints, F.bound_a_box),
        scalar(floats, ints, F.dt),
        scalar(floats, ints, F.bound_c),
        lo,
        hi,
    )
    scale = vec(floats, ints, F.level_scale)
    status = sns_stage(
        mat(floats, ints, F.Gamma),
        mat(floats, ints, F.Gamma_pinv),
        mat(floats, ints, F.Gamma_pinv_exact),
        mat(floats, ints, F.J),
        ivec(ints, F.level_offsets),
        vec(floats, ints, F.Gamma_dot_v),
        vec(floats, ints, F.zdd_ref),
        vec(floats, ints, F.a_null),
        mat(floats, ints, F.N),
        use_null,
        lo,
        hi,
        M,
        h,
        vec(floats, ints, F.bound_tau_lo),
        vec(floats, ints, F.bound_tau_hi),
        iscalar(ints, F.torque_bounds) != 0,
        scalar(floats, ints, F.damping2),
        scalar(floats, ints, F.rank_tol),
        vec(floats, ints, F.qdd),
        vec(floats, ints, F.tau_raw),
        scale,
        ivec(ints, F.joint_sat),
        ivec(ints, F.torque_sat),
        vec(floats, ints, F.sns_work),
        ivec(ints, F.sns_iwork),
    )
    set_iscalar(ints, F.bound_status, status)
    result = BOUNDED if status & STATUS_ACTIVE else 0
    for i in range(scale.shape[0]):
        if scale[i] < 1.0:
            result |= SCALED
    if status & STATUS_INFEASIBLE:
        result |= INFEASIBLE
    return result


@jit
def torque_output(floats, ints):  # pragma: no cover - compiled
    """``tau`` from ``tau_raw``: the finiteness check and the saturation clip."""
    tau = vec(floats, ints, F.tau)
    raw = vec(floats, ints, F.tau_raw)
    result = 0
    finite = 0.0
    for j in range(raw.shape[0]):
        tau[j] = raw[j]
        finite += raw[j] * 0.0
    if finite != 0.0:  # NaN * 0 and inf * 0 are NaN
        result |= NONFINITE
    if iscalar(ints, F.has_limit) and law.saturate(
        tau, vec(floats, ints, F.torque_limit)
    ):
        result |= SATURATED
    return result


@jit
def tick(stages, t, floats, ints, memory_table, q_in, v_in):  # pragma: no cover
    """The stages ``stages`` (bits) of one tick; returns the result bits.

    Args:
        stages: :data:`TASKS`, :data:`PROJECT`, :data:`LAW` or a union.
        t: Time [s].
        floats: The workspace's float array (:class:`papc.tick.workspace.Workspace`).
        ints: The workspace's int array.
        memory_table: The robot's :attr:`papc.robot.Robot.tick_memory`: its
            buffers and Pinocchio's arrays (:mod:`papc.tick.memory`), after the
            Pinocchio pass at ``(q_in, v_in)``.
        q_in: Configuration (control coordinates), checked and copied first
            (with an actuator map, the robot's own buffer after
            :func:`~papc.tick.inputs.copy_inputs`, which also wrote the model's
            coordinates).
        v_in: Velocity.

    Returns:
        The result bits; :data:`BAD_INPUT` alone, with nothing written, when
        ``q_in`` or ``v_in`` has a wrong length or a non-finite value.
    """
    robot_buf, oMf, Jdata, dJdata, M_raw, nle, Ag, dAg, com, _, inertias = (
        memory.arrays(memory_table)
    )
    n = mat(floats, ints, F.J).shape[1]
    q, v, qm, vm, M, h, S = robot_split(
        robot_buf, iscalar(ints, F.nq), n, iscalar(ints, F.mq), iscalar(ints, F.mv)
    )
    if not take_inputs(q_in, v_in, q, v):
        return BAD_INPUT
    if not iscalar(ints, F.mapped):  # mapped: copy_inputs wrote S q, S v already
        apply_map(S, q, qm, False, False)
        apply_map(S, v, vm, False, False)
    if stages & TASKS:
        task_rows(
            floats,
            ints,
            q,
            v,
            vm,
            M,
            h,
            S,
            oMf,
            Jdata,
            dJdata,
            M_raw,
            nle,
            Ag,
            dAg,
            com,
            inertias,
        )
    if stages & PROJECT:
        projection(floats, ints, q, v)
    result = 0
    if stages & LAW:
        result = control_law(t, floats, ints, q, v, M, h, S)
    return result
