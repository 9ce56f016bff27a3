"""The built-in task types as one compiled pass (numba), for the control tick.

The controller's numba backend fills every built-in task's rows in one call from
the raw Pinocchio data of the tick: the world joint Jacobians ``data.J`` and their
time variation ``data.dJ`` (views, read in place), the frame placements, and the
actuator map. The formulas are those of the task modules (which stay the
reference and the path for any other task): a frame's world-aligned Jacobian at
its origin ``p`` is ``[Jv - [p]x Jw; Jw]`` over the joints supporting it, and its
time derivative ``[dJv - [p]x dJw - [dp/dt]x Jw; dJw]``. The backend-agreement
tests check both paths against each other.

Plan rows (int64): ``[code, frame_a, frame_b, row, nrows, ax0, ax1, ax2, flag]``
with codes :data:`POSITION`, :data:`ORIENTATION`, :data:`RELATIVE_POSITION`,
:data:`RELATIVE_ORIENTATION`, :data:`POSTURE`, :data:`PYTHON` (filled in Python).
Float plan rows hold a 3x3 reference rotation (row-major) per entry.
"""

from __future__ import annotations

import numpy as np

from .._kernel import _jit
from ._so3 import log3, orientation_terms, skew
from .relative_position import _relative_terms

POSITION = 0
ORIENTATION = 1
RELATIVE_POSITION = 2
RELATIVE_ORIENTATION = 3
POSTURE = 4
PYTHON = 9


@_jit
def frame_jacobians(
    Jdata, dJdata, H, masks, S, mapped, vm, J6, dJ6
):  # pragma: no cover
    """World-aligned frame Jacobians and their derivatives (control coordinates)."""
    nf = H.shape[0]
    nvm = Jdata.shape[1]
    for f in range(nf):
        p = H[f, :3, 3].copy()
        Jm = np.zeros((6, nvm))
        dJm = np.zeros((6, nvm))
        for k in range(nvm):
            if masks[f, k] != 0.0:
                for r in range(6):
                    Jm[r, k] = Jdata[r, k]
                    dJm[r, k] = dJdata[r, k]
        Jw = Jm[3:].copy()
        dJw = dJm[3:].copy()
        Sp = skew(p)
        Jlin = Jm[:3] - Sp @ Jw
        p_dot = Jlin @ vm
        dJlin = dJm[:3] - Sp @ dJw - skew(p_dot) @ Jw
        Jm[:3] = Jlin
        dJm[:3] = dJlin
        if mapped:
            J6[f] = Jm @ S
            dJ6[f] = dJm @ S
        else:
            J6[f] = Jm
            dJ6[f] = dJm


@_jit
def fill_tasks(plan, refs, H, J6, dJ6, q, v, X, J, Jd):  # pragma: no cover - compiled
    """Fill the rows of every compiled task entry (see the module docstring)."""
    for e in range(plan.shape[0]):
        code = plan[e, 0]
        if code == PYTHON:
            continue
        a = plan[e, 1]
        b = plan[e, 2]
        row = plan[e, 3]
        nrows = plan[e, 4]
        if code == POSTURE:
            idx = plan[e, 5]
            X[row] = q[plan[e, 6]]
            J[row, :] = 0.0
            J[row, idx] = 1.0
            Jd[row, :] = 0.0
            continue
        if code == POSITION:
            val = H[a, :3, 3].copy()
            Jr = J6[a, :3].copy()
            Jdr = dJ6[a, :3].copy()
        elif code == RELATIVE_POSITION:
            d = H[a, :3, 3] - H[b, :3, 3]
            Rb = H[b, :3, :3].copy()
            val, Jr, Jdr = _relative_terms(
                d, J6[a], J6[b], dJ6[a], dJ6[b], Rb, v, plan[e, 8] != 0
            )
        elif code == ORIENTATION:
            R = H[a, :3, :3].copy()
            Rref = refs[e].reshape(3, 3)
            val = log3(Rref.T @ R)
            Jw = J6[a, 3:].copy()
            Jr, Jdr = orientation_terms(R, Jw, dJ6[a, 3:].copy(), v, val, Jw @ v)
        else:  # RELATIVE_ORIENTATION
            Ra = H[a, :3, :3].copy()
            Rb = H[b, :3, :3].copy()
            R0 = refs[e].reshape(3, 3)
            val = log3(R0.T @ (Rb.T @ Ra))
            Jwa = J6[a, 3:].copy()
            Jw = Jwa - J6[b, 3:]
            dJw = dJ6[a, 3:] - dJ6[b, 3:]
            Jr, Jdr = orientation_terms(Ra, Jw, dJw, v, val, Jwa @ v)
        for k in range(nrows):
            ax = plan[e, 5 + k]
            X[row + k] = val[ax]
            J[row + k, :] = Jr[ax]
            Jd[row + k, :] = Jdr[ax]


def build_plan(robot, task_slices):
    """Compile the built-in tasks of a stack into plan arrays.

    Args:
        robot: The bound robot.
        task_slices: ``(task, row slice)`` pairs, in stacking order.

    Returns:
        ``(plan, refs, frame_ids, masks, python_tasks)``: the int plan, the float
        references, the frames whose placements the tick reads, their support
        masks over the model's velocity coordinates, and the ``(task, slice)``
        pairs filled in Python (task types the kernel does not know).
    """
    from .frame_orientation import FrameOrientation
    from .frame_pose import FramePose
    from .frame_position import FramePosition
    from .joint_posture import JointPosture
    from .relative_pose import RelativePose
    from .relative_position import RelativePosition

    frames: list[int] = []

    def fidx(fid: int) -> int:
        if fid not in frames:
            frames.append(fid)
        return frames.index(fid)

    plan: list[list[int]] = []
    refs: list[np.ndarray] = []
    python_tasks = []
    eye = np.eye(3).reshape(-1)

    def add(code, a, b, row, axes, flag=0, ref=None):
        ax = list(axes) + [0] * (3 - len(axes))
        plan.append([code, a, b, row, len(axes), *ax, flag])
        refs.append(eye if ref is None else np.asarray(ref, dtype=float).reshape(-1))

    for task, sl in task_slices:
        r0 = sl.start
        kind = type(task)
        if kind is FramePosition:
            add(POSITION, fidx(task.frame_id), 0, r0, task.axes)
        elif kind is FrameOrientation:
            add(ORIENTATION, fidx(task.frame_id), 0, r0, task.axes, ref=task.reference)
        elif kind is FramePose:
            k = task._pos.dim
            add(POSITION, fidx(task._pos.frame_id), 0, r0, task._pos.axes)
            add(
                ORIENTATION,
                fidx(task._rot.frame_id),
                0,
                r0 + k,
                task._rot.axes,
                ref=task._rot.reference,
            )
        elif kind is RelativePosition:
            add(
                RELATIVE_POSITION,
                fidx(task.frame_id),
                fidx(task.reference_frame_id),
                r0,
                task.axes,
                flag=int(task.expressed == "reference"),
            )
        elif kind is RelativePose:
            a, b = fidx(task.frame_id), fidx(task.reference_frame_id)
            k = len(task._pa)
            add(RELATIVE_POSITION, a, b, r0, task._pa, flag=1)
            add(RELATIVE_ORIENTATION, a, b, r0 + k, task._oa, ref=task.reference)
        elif kind is JointPosture:
            for k in range(task.dim):
                plan.append(
                    [
                        POSTURE,
                        0,
                        0,
                        r0 + k,
                        1,
                        int(task.indices[k]),
                        int(task._q_indices[k]),
                        0,
                        0,
                    ]
                )
                refs.append(eye)
        else:
            plan.append([PYTHON, 0, 0, r0, task.dim, 0, 0, 0, 0])
            refs.append(eye)
            python_tasks.append((task, sl))
    model = robot.model
    masks = np.zeros((max(len(frames), 1), model.nv))
    for k, fid in enumerate(frames):
        joint = model.frames[fid].parentJoint
        for j in model.supports[joint]:
            if j == 0:
                continue
            jm = model.joints[j]
            masks[k, jm.idx_v : jm.idx_v + jm.nv] = 1.0
    return (
        np.array(plan, dtype=np.int64).reshape(-1, 9),
        np.array(refs, dtype=float).reshape(-1, 9),
        tuple(frames),
        masks,
        python_tasks,
    )
