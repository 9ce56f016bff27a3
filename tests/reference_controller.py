"""Plain NumPy reference of the controller's tick, the tests' oracle.

:class:`ReferenceController` takes the arguments of :class:`papc.Controller`
and computes the same torques by the straightforward route: Pinocchio through
``Robot.update``, each built-in task's rows from ``reference_tasks`` (user tasks:
their own ``fill``), the projection of
``reference_projection.recursion`` (NumPy/LAPACK), eq. (31) in NumPy, the PASF
of ``reference_pasf.ReferencePASF``, the PD law (29) and ``tau = M qdd + h``
in NumPy. With ``limits=``, the joint accelerations come from the NumPy
viability box and Saturation in the Null Space of ``reference_sns`` instead
(``viable_box``, ``sns``), with the bounds the product resolved; with
contacts, the (weighted) minimum-norm contact forces of the free flyer's rows and
``tau = M qdd + h - Jc^T f``; the impedance law (I2)-(I5) of
``docs/impedance.md``, the aperiodic-event gate (G1) and the holding commands.
The product
(one compiled call after Pinocchio) must give its numbers to round-off. Input
checking and option parsing are the product's (a :class:`papc.Controller` is
built to resolve them); the math is not shared.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import reference_sns
import scipy.linalg
from reference_pasf import ReferencePASF
from reference_projection import recursion
from reference_tasks import ORACLE_TYPES, reference_rows

from papc import BuiltinTask, Controller, Posture
from papc.constraints import INTEGRATOR_COEFFICIENT


class ReferenceController:
    """The NumPy tick; same constructor as :class:`papc.Controller`."""

    def __init__(self, robot, levels, dt, **options) -> None:
        product = Controller(robot, levels, dt, **options)
        self.product = product
        spec = product._tick.spec
        self.robot, self.dt, self.levels = robot, dt, product.levels
        self.slices, self.m, self.n = spec.slices, product.m, product.n
        self.task_slices = spec.task_slices
        self.kpp, self.kpv, self.kap, self.kav, self.ff = spec.gains
        self.command_specs = spec.commands
        self.holds = spec.holds
        self.impedance = spec.impedance
        self.impedance_parts = spec.impedance_parts
        self.threshold = spec.event_threshold
        self.ns_kp, self.ns_kv = spec.null_kp, spec.null_kv
        self.q_ref_given = spec.q_ref
        self.posture = isinstance(product.null_space, Posture)
        self.damping = product.damping
        self.separation_start = product.separation_start
        self.torque_limit = product.torque_limit
        self.leak_dt = product.zbar_leak * dt if len(self.levels) > 1 else 0.0
        self.limits = product.limits
        self.bounds = spec.bounds  # the product's resolution of ``limits``
        self.level_scale, self.bounds_feasible = None, True
        self.contacts = product.contacts
        self.pasfs = [None] * len(self.slices)
        for p in spec.pasfs:
            d = self.slices[p.level].stop - self.slices[p.level].start
            self.pasfs[p.level] = ReferencePASF(p.period, p.rho, dt, 2 * d, p.start)
        self.reset()

    @classmethod
    def like(cls, ctrl: Controller) -> ReferenceController:
        """A reference with a product controller's levels and options."""
        contacts = ctrl.contacts
        return cls(
            ctrl.robot,
            ctrl.levels if contacts is None else ctrl.levels[1:],
            ctrl.dt,
            contacts=None if contacts is None else contacts.contacts,
            null_space=ctrl.null_space,
            separation_start=ctrl.separation_start,
            damping=ctrl.damping,
            torque_limit=ctrl.torque_limit,
            zbar_leak=ctrl.zbar_leak,
            limits=ctrl.limits,
            check="off",  # the product checked (or was told not to)
        )

    def pasf(self, level: int):
        return self.pasfs[level]

    @property
    def zbar_leak(self) -> float:
        return self.leak_dt / self.dt

    @zbar_leak.setter
    def zbar_leak(self, rate: float) -> None:
        self.leak_dt = rate * self.dt if len(self.levels) > 1 else 0.0

    def _contact_forces(self, tau):
        """Weighted minimum-norm forces of the free flyer's rows; ``tau - Jc^T f``."""
        spec, robot = self.contacts, self.robot
        Jc = np.vstack(
            [
                robot.frame_jacobian(fid)[:k]
                for fid, k in zip(spec.frame_ids, spec.kinds, strict=True)
            ]
        )
        D = []  # the metric |f|^2 + |m / L|^2, L half the foot's smaller side
        for k, (lx, ly) in zip(spec.kinds, spec.size, strict=True):
            L = min(lx, ly) / 2 if np.isfinite(lx) else 1.0
            D += [1.0] * 3 + [L] * (k - 3)
        D = np.array(D)
        f = D * (np.linalg.pinv(Jc[:, :6].T * D) @ tau[:6])
        self.contact_forces = f
        cone, inside, o = [], [], 0
        per_contact = (spec.frame_ids, spec.kinds, spec.friction, spec.size)
        for fid, k, mu, (lx, ly), (cx, cy) in zip(
            *per_contact, spec.center, strict=True
        ):
            R = robot.data.oMf[fid].rotation
            fl = R.T @ f[o : o + 3] if k == 6 else f[o : o + 3]  # point: world z
            cone.append(fl[2] >= 0 and np.hypot(fl[0], fl[1]) <= mu * fl[2])
            if k == 6:
                ml = R.T @ f[o + 3 : o + 6]
                p = np.array([-ml[1], ml[0]]) / fl[2] if fl[2] > 0 else np.full(2, 9e9)
                inside.append(abs(p[0] - cx) <= lx / 2 and abs(p[1] - cy) <= ly / 2)
            else:
                inside.append(True)
            o += k
        self.contacts_in_cone, self.cop_inside = np.array(cone), np.array(inside)
        return tau - Jc.T @ f

    def step(self, q, v, t) -> SimpleNamespace:
        """:meth:`compute` and what a ``ControlResult`` holds (copies)."""
        tau = self.compute(np.asarray(q, float), np.asarray(v, float), t)
        return SimpleNamespace(
            t=t,
            tau=tau,
            qdd=self.qdd.copy(),
            tau_unsaturated=self.tau_unsaturated,
            saturated=bool(np.any(tau != self.tau_unsaturated)),
            separation_active=self.separation_active,
            x=self.x.copy(),
            zbar=self.zbar.copy(),
            zbar_dot=self.zbar_dot.copy(),
            periodic=self.periodic.copy(),
            aperiodic=self.aperiodic.copy(),
            zdd_ref=self.zdd_ref.copy(),
            diagnostics=self.projection.diagnostics,
            level_scale=None if self.bounds is None else self.level_scale.copy(),
            bounds_feasible=self.bounds_feasible,
        )

    def reset(self) -> None:
        self.started = False
        self.ticks = 0
        self.saturation_count = 0
        self.q_ref = self.q_ref_given
        self.x_prev = np.zeros(self.m)
        self.C_prev = np.zeros((self.m, self.m))
        self.zbar = np.zeros(self.m)
        self.held = None
        self.events = [False] * len(self.slices)
        for f in self.pasfs:
            if f is not None:
                f.reset()

    def _tasks(self):
        X, J, Jd = (
            np.zeros(self.m),
            np.zeros((self.m, self.n)),
            np.zeros((self.m, self.n)),
        )
        for task, sl in self.task_slices:
            if isinstance(task, BuiltinTask) and type(task) in ORACLE_TYPES:
                X[sl], J[sl], Jd[sl] = reference_rows(task)  # the oracle's rows
            else:
                task.fill(X[sl], J[sl], Jd[sl])  # a user task: its own fill
        return X, J, Jd

    def _project(self, X, J, Jd, v):
        Js = tuple(J[sl] for sl in self.slices)
        dJs = tuple(Jd[sl] for sl in self.slices)
        sumsq = tuple(float(np.sum(A * A)) for A in Js)
        proj = recursion(Js, dJs, self.damping, 1e-8, sumsq)
        self.projection = proj
        C = J @ proj.Gamma_pinv_exact  # eq. (31) couples through the exact ones
        if not self.started:
            self.zbar[:] = X
        else:
            dz = X - self.x_prev
            for sl in self.slices[1:]:
                a = sl.start
                dz[sl] -= 0.5 * (C[sl, :a] + self.C_prev[sl, :a]) @ dz[:a]
            self.zbar += dz
            if self.leak_dt:
                a = self.slices[1].start
                self.zbar[a:] += self.leak_dt * (X[a:] - self.zbar[a:])
        self.C_prev, self.x_prev = C, X.copy()
        return proj, proj.Gamma @ v, proj.Gamma_dot @ v

    def _commands(self, t):
        pc, ac = np.zeros((3, self.m)), np.zeros((3, self.m))
        for (pcmd, acmd), sl, hold in zip(
            self.command_specs, self.slices, self.holds, strict=True
        ):
            for cmd, buf in ((pcmd, pc), (acmd, ac)):
                s = cmd.evaluate(t)
                buf[:, sl] = (s.value, s.velocity, s.acceleration)
            if hold:  # the task value of the first tick, at rest
                pc[:, sl] = 0.0
                pc[0, sl] = self.held[sl]
        return pc, ac

    def _impedance(self, proj, active, pc, ac, zp, zpd, za, zad):
        """(I3): each robot-impedance part's force through Jbar M^-1 Jbar^T."""
        out = np.zeros(self.m)
        Minv = np.linalg.inv(self.robot.M)
        for i, sl in enumerate(self.slices):
            if not self.impedance_parts[:, i].any():
                continue
            G = proj.Gamma[sl]
            S = G @ Minv @ G.T
            for part in (0, 1):
                if not self.impedance_parts[part, i] or (part == 1 and not active):
                    continue
                if part == 0:
                    e0, e1 = pc[0, sl] - zp[sl], pc[1, sl] - zpd[sl]
                    if not active:
                        e0, e1 = e0 + ac[0, sl], e1 + ac[1, sl]
                else:
                    e0, e1 = ac[0, sl] - za[sl], ac[1, sl] - zad[sl]
                K, D, zeta = self.impedance[3 * part : 3 * part + 3, sl]
                if D[0] >= 0:
                    out[sl] += S @ (K * e0 + D * e1)
                    continue
                T = np.real(scipy.linalg.sqrtm(S))
                Omega = np.real(scipy.linalg.sqrtm(T @ np.diag(K) @ T))
                Dm = 2 * zeta[0] * np.linalg.solve(T, np.linalg.solve(T, Omega).T).T
                out[sl] += S @ (K * e0) + S @ Dm @ e1
        return out

    def _split(self, t, zbar_dot, active, ac):
        zp, zpd = self.zbar.copy(), zbar_dot.copy()
        za, zad = np.zeros(self.m), np.zeros(self.m)
        start = self.separation_start
        for i, (f, sl) in enumerate(zip(self.pasfs, self.slices, strict=True)):
            if f is None or not (
                start is None or t >= start - f.period - 0.5 * self.dt
            ):
                continue
            d = sl.stop - sl.start
            xi = np.concatenate([self.zbar[sl], zbar_dot[sl]])
            p, a = np.empty(2 * d), np.empty(2 * d)
            f.gated = self.events[i] and active
            f.step_into(xi, p, a)
            err = np.abs(a[:d] - ac[0, sl])
            self.events[i] = bool(np.any(err > self.threshold[sl]))
            if active:
                zp[sl], zpd[sl], za[sl], zad[sl] = p[:d], p[d:], a[:d], a[d:]
        return zp, zpd, za, zad

    def _bounded(self, q, v, proj, X, J, Gdv, zdd, a_null, use_null):
        """``(qdd, tau)`` inside the joint bounds: reference_sns's box and SNS."""
        b, robot = self.bounds, self.robot
        c = INTEGRATOR_COEFFICIENT["euler"]  # the product's choice for both steps
        lo, hi = reference_sns.viable_box(np.asarray(q), v, b, self.dt, c)
        torque = {}
        if np.isfinite(b.tau_max).any():
            torque = {
                "M": robot.M,
                "h": robot.h,
                "tau_lo": -b.tau_max,
                "tau_hi": np.asarray(b.tau_max),
            }
        offs = np.array([0] + [sl.stop for sl in self.slices])
        qdd, tau, scale, status = reference_sns.sns(
            proj.Gamma,
            proj.Gamma_pinv,
            proj.Gamma_pinv_exact,
            J,
            offs,
            Gdv,
            zdd,
            a_null,
            proj.N[-1],
            lo,
            hi,
            use_null=use_null,
            lam2=self.damping**2,
            rel_tol=max(1e-8, self.n * np.finfo(float).eps),
            **torque,
        )
        self.acc_box, self.level_scale = (lo, hi), scale
        self.bounds_feasible = not status & reference_sns.STATUS_INFEASIBLE
        return qdd, tau if torque else robot.M @ qdd + robot.h

    def compute(self, q, v, t) -> np.ndarray:
        robot = self.robot
        robot.update(q, v)
        X, J, Jd = self._tasks()
        proj, zbar_dot, Gdv = self._project(X, J, Jd, v)
        if not self.started:
            self.started = True
            self.held = X.copy()
            if self.posture and self.q_ref is None:
                self.q_ref = np.array(q, dtype=float)
        pc, ac = self._commands(t)
        start = self.separation_start
        active = start is None or t >= start
        self.separation_active = active
        zp, zpd, za, zad = self._split(t, zbar_dot, active, ac)
        if active:
            zdd = (
                self.kpp * (pc[0] - zp)
                + self.kpv * (pc[1] - zpd)
                + self.kap * (ac[0] - za)
                + self.kav * (ac[1] - zad)
                + self.ff * (pc[2] + ac[2])
            )
        else:
            zdd = (
                self.kpp * (pc[0] + ac[0] - self.zbar)
                + self.kpv * (pc[1] + ac[1] - zbar_dot)
                + self.ff * (pc[2] + ac[2])
            )
        if self.impedance_parts.any():
            zdd = zdd + self._impedance(proj, active, pc, ac, zp, zpd, za, zad)
        lost = any(d.rank_deficient for d in proj.diagnostics)
        use_null = self.m < self.n or lost
        a_null = -self.ns_kv * v
        if self.q_ref is not None:
            a_null += self.ns_kp * robot.difference(np.asarray(q), self.q_ref)
        if self.bounds is None:
            qdd = proj.Gamma_pinv @ (zdd - Gdv)
            if use_null:
                qdd = qdd + proj.N[-1] @ a_null
            tau = robot.M @ qdd + robot.h
        else:
            qdd, tau = self._bounded(q, v, proj, X, J, Gdv, zdd, a_null, use_null)
        if self.contacts is not None:
            tau = self._contact_forces(tau)
        self.x, self.zbar_dot, self.zdd_ref, self.qdd = X, zbar_dot, zdd, qdd
        self.periodic, self.aperiodic = zp, za
        self.commands = (pc[0], ac[0])
        self.rank_deficient = np.array([d.rank_deficient for d in proj.diagnostics])
        self.tau_unsaturated = tau.copy()
        if self.torque_limit is not None:
            tau = np.clip(tau, -self.torque_limit, self.torque_limit)
            self.saturation_count += bool(np.any(tau != self.tau_unsaturated))
        self.saturated = bool(np.any(tau != self.tau_unsaturated))
        self.ticks += 1
        return tau
