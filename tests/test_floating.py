"""Floating base and contacts: G1 standing on both feet, checked against Pinocchio.

The controller holds the contacts as a level 0 (``Jc qdd + dJc v = 0``) and
puts torques on the actuated joints only (``M qdd + h = S^T tau + Jc^T f``);
both are checked here with Pinocchio's own dynamics and frame Jacobians, and
the compiled tick against the NumPy reference.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from reference_controller import ReferenceController

import papc
from papc.exceptions import FrameNotFound, ModelError, ParameterError

FEET = ("left_ankle_roll_link", "right_ankle_roll_link")
SOLE = 0.035  # [m] G1's foot spheres: 30 mm below the ankle frame, radius 5 mm
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
DT = 1e-3
pytestmark = pytest.mark.filterwarnings("ignore::papc.ContactWarning")


@pytest.fixture(scope="module")
def g1():
    return papc.load_robot("g1", floating_base=True, geometry=False)


def standing(robot: papc.Robot) -> np.ndarray:
    """Neutral joints, feet flat, pelvis height so that the soles are at z = 0."""
    q = robot.neutral()
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    ankle = data.oMf[robot.frame_id(FEET[0])]
    assert np.allclose(ankle.rotation, np.eye(3))  # feet flat at neutral
    q[2] += SOLE - ankle.translation[2]
    return q


def controller(
    robot,
    q0,
    *,
    pelvis_kp=100.0,
    com_cmd=None,
    size=(0.10, 0.05),
    sway=0.02,
    center=None,
):
    """CoM (separated, a lateral sway), pelvis orientation, posture; two feet."""
    if com_cmd is None:  # robot.data.com is current only once a CoM task asked
        com = pin.centerOfMass(robot.model, robot.model.createData(), q0).copy()
    else:
        com = com_cmd
    sway = papc.Sinusoid(amplitude=[0.0, sway, 0.0], period=2.0, offset=com)
    levels = [
        papc.Level(
            papc.CenterOfMass(),
            periodic=papc.Gains(400.0, 40.0),
            aperiodic=papc.Gains(25.0, 10.0),
            period=2.0,
            rho=2.0,
            periodic_command=sway,
        ),
        papc.Level(
            papc.FrameOrientation("pelvis"),
            gains=papc.Gains(pelvis_kp, 2 * np.sqrt(pelvis_kp)),
        ),
    ]
    contacts = [
        papc.Contact(f, kind="6d", friction=0.7, size=size, center=center) for f in FEET
    ]
    return papc.Controller(
        robot,
        levels,
        DT,
        contacts=contacts,
        null_space=papc.Posture(kp=25.0, kv=10.0, q_ref=q0),
    )


def contact_state(robot, q0, rng, scale=0.2):
    """A random state near ``q0`` whose feet do not move (``Jc v = 0``)."""
    dq = rng.uniform(-scale, scale, robot.nv)
    q = pin.integrate(robot.model, q0, dq)
    data = robot.model.createData()
    pin.computeJointJacobians(robot.model, data, q)
    pin.updateFramePlacements(robot.model, data)
    Jc = np.vstack(
        [pin.getFrameJacobian(robot.model, data, robot.frame_id(f), LWA) for f in FEET]
    )
    v = rng.uniform(-1.0, 1.0, robot.nv)
    v -= np.linalg.pinv(Jc) @ (Jc @ v)
    return q, v


def pinocchio_terms(robot, q, v):
    """M, h, Jc and dJc v from Pinocchio's own functions (a fresh data)."""
    model = robot.model
    data = model.createData()
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    h = pin.nonLinearEffects(model, data, q, v).copy()
    pin.computeJointJacobiansTimeVariation(model, data, q, v)
    pin.updateFramePlacements(model, data)
    fids = [robot.frame_id(f) for f in FEET]
    Jc = np.vstack([pin.getFrameJacobian(model, data, f, LWA) for f in fids])
    dJc = np.vstack(
        [pin.getFrameJacobianTimeVariation(model, data, f, LWA) for f in fids]
    )
    return M, h, Jc, dJc @ v


def test_load_robot_floating_bases():
    """g1, talos, go2, solo12 with floating_base=True: a free-flyer root joint."""
    for name in ("g1", "talos", "go2", "solo12"):
        robot = papc.load_robot(name, floating_base=True, geometry=False)
        assert not robot.is_fixed_base
        assert robot.model.joints[1].shortname() == "JointModelFreeFlyer"
        assert robot.nq == robot.nv + 1
        fixed = papc.load_robot(name, geometry=False)
        assert fixed.is_fixed_base and fixed.nv == robot.nv - 6


def test_dynamics_and_contacts_hold(g1):
    """``M qdd + h = S^T tau + Jc^T f`` and ``Jc qdd + dJc v = 0`` to 1e-9."""
    q0 = standing(g1)
    ctrl = controller(g1, q0)
    rng = np.random.default_rng(1)
    for k in range(6):
        q, v = contact_state(g1, q0, rng)
        res = ctrl.step(q, v, k * DT)
        M, h, Jc, dJv = pinocchio_terms(g1, q, v)
        f, qdd, tau = res.contact_forces, res.qdd, res.tau
        scale = max(1.0, np.abs(h).max(), np.abs(M @ qdd).max())
        assert np.abs(tau[:6]).max() <= 1e-9 * scale  # S^T tau: no base torque
        assert np.abs(M @ qdd + h - tau - Jc.T @ f).max() <= 1e-9 * scale
        acc = Jc @ qdd + dJv
        assert np.abs(acc).max() <= 1e-9 * max(1.0, np.abs(dJv).max())
        assert f.shape == (12,)


def test_standing_forces_carry_the_weight(g1):
    """At rest, standing still: the feet carry m g, inside their cones and feet."""
    q0 = standing(g1)
    ctrl = controller(g1, q0, sway=0.0)
    res = ctrl.step(q0, np.zeros(g1.nv), 0.0)
    f = res.contact_forces.reshape(2, 6)
    weight = g1.data.mass[0] * np.linalg.norm(g1.model.gravity.linear)
    assert abs(f[:, 2].sum() - weight) <= 1e-6 * weight
    assert res.contacts_in_cone.tolist() == [True, True]
    assert res.cop_inside.tolist() == [True, True]


def test_product_equals_reference(g1):
    """The compiled tick gives the NumPy reference's numbers (1e-9)."""
    q0 = standing(g1)
    ctrl = controller(g1, q0)
    ref = ReferenceController.like(ctrl)
    rng = np.random.default_rng(4)
    dq = rng.uniform(-0.05, 0.05, g1.nv)
    for k in range(40):
        t = k * DT
        q = pin.integrate(g1.model, q0, dq * np.sin(3.0 * t))
        v = dq * 3.0 * np.cos(3.0 * t)
        a = ctrl.step(q, v, t)
        b = ref.step(q, v, t)
        scale = max(1.0, np.abs(b.tau).max())
        assert np.abs(a.tau - b.tau).max() <= 1e-9 * scale
        assert np.abs(a.qdd - b.qdd).max() <= 1e-9 * max(1.0, np.abs(b.qdd).max())
        fs = max(1.0, np.abs(ref.contact_forces).max())
        assert np.abs(a.contact_forces - ref.contact_forces).max() <= 1e-9 * fs
        assert (a.contacts_in_cone == ref.contacts_in_cone).all()
        assert (a.cop_inside == ref.cop_inside).all()


def test_strict_priority_under_contacts(g1):
    """Level 2 never moves the contacts nor level 1; level 1 never the contacts."""
    q0 = standing(g1)
    rng = np.random.default_rng(8)
    q, v = contact_state(g1, q0, rng, scale=0.1)
    com = None
    out = {}
    for kp, shift in ((100.0, 0.0), (900.0, 0.0), (100.0, 0.05)):
        g1.update(q0, np.zeros(g1.nv))
        com = g1.data.com[0] + [0.0, 0.0, shift]
        ctrl = controller(g1, q0, pelvis_kp=kp, com_cmd=com)
        out[kp, shift] = ctrl.step(q, v, 0.0).qdd.copy()
    g1.update(q, v)
    Jcom = pin.jacobianCenterOfMass(g1.model, g1.model.createData(), q)
    data = g1.model.createData()
    pin.centerOfMass(g1.model, data, q, v, np.zeros(g1.nv))
    acc0 = data.acom[0].copy()  # dJcom v
    _, _, Jc, dJv = pinocchio_terms(g1, q, v)
    a, b, c = out[100.0, 0.0], out[900.0, 0.0], out[100.0, 0.05]
    for qdd in (a, b, c):
        assert np.abs(Jc @ qdd + dJv).max() <= 1e-9 * max(1.0, np.abs(dJv).max())
    com_a, com_b = Jcom @ a + acc0, Jcom @ b + acc0
    assert np.abs(com_a - com_b).max() <= 1e-9 * max(1.0, np.abs(com_a).max())
    assert np.abs(a - b).max() > 1e-3  # level 2's gains did change qdd
    assert np.abs(Jcom @ c + acc0 - com_a).max() > 1e-3  # level 1 acts


def test_contact_warning_once_per_episode(g1):
    """A foot too small for the CoP: one ContactWarning, flags False."""
    q0 = standing(g1)
    ctrl = controller(g1, q0, size=(1e-4, 1e-4), sway=0.0)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for k in range(5):
            res = ctrl.step(q0, np.zeros(g1.nv), k * DT)
    mine = [w for w in caught if issubclass(w.category, papc.ContactWarning)]
    assert len(mine) == 1 and "centre of pressure outside" in str(mine[0].message)
    assert res.cop_inside.tolist() == [False, False]
    assert res.contacts_in_cone.tolist() == [True, True]


def test_cop_box_about_its_center(g1):
    """The CoP check is about the foot's centre: standing, the CoP sits near the
    ankle frame; a 4 cm box there holds it, the same box centred 5 cm ahead does
    not, and the reference agrees at every state."""
    q0 = standing(g1)
    at_ankle = controller(g1, q0, sway=0.0)  # 10 x 5 cm about the ankle frame
    res = at_ankle.step(q0, np.zeros(g1.nv), 0.0)
    forces = res.contact_forces
    cop_x = at_ankle.workspace["contact_cop"][:, 0]
    assert res.cop_inside.tolist() == [True, True]
    assert (np.abs(cop_x - 0.02) < 0.005).all()  # the CoM is 2 cm ahead
    # the same box 8 cm ahead: the CoP is 6 cm behind its centre, outside
    ahead = controller(g1, q0, sway=0.0, center=(0.08, 0.0))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", papc.ContactWarning)
        res = ahead.step(q0, np.zeros(g1.nv), 0.0)
    assert res.cop_inside.tolist() == [False, False]
    assert res.contacts_in_cone.tolist() == [True, True]
    # same forces: the centre moves the check, not the force distribution
    np.testing.assert_array_equal(res.contact_forces, forces)
    ctrl = controller(g1, q0, size=(0.17, 0.05), center=(0.035, 0.0))
    ref = ReferenceController.like(ctrl)
    rng = np.random.default_rng(12)
    seen = set()
    for k in range(10):
        q, v = contact_state(g1, q0, rng, scale=0.05)
        a = ctrl.step(q, v, k * DT)
        ref.step(q, v, k * DT)
        assert (a.cop_inside == ref.cop_inside).all()
        assert (a.contacts_in_cone == ref.contacts_in_cone).all()
        seen.update(a.cop_inside.tolist())
    assert seen == {False, True}  # both sides of the check compared
    assert "center=(0.035, 0.0)" in repr(ctrl.contacts.contacts[0])


def test_results_without_contacts_are_none():
    robot = papc.load_robot("ur5", geometry=False)
    ctrl = papc.Controller(
        robot, [papc.Level(papc.FramePosition("tool0"), gains=papc.Gains(1, 1))], DT
    )
    res = ctrl.step(robot.neutral(), np.zeros(robot.nv), 0.0)
    assert res.contact_forces is None and res.contacts_in_cone is None
    assert res.cop_inside is None and ctrl.contacts is None


def test_bad_contacts_raise(g1):
    level = [papc.Level(papc.CenterOfMass(), gains=papc.Gains(1, 1))]
    with pytest.raises(FrameNotFound, match=r"did you mean.*left_ankle_roll_link"):
        papc.Controller(g1, level, DT, contacts=[papc.Contact("left_ankle_rol_link")])
    with pytest.raises(ParameterError, match="kind: expected '6d' or 'point', got"):
        papc.Contact(FEET[0], kind="3d")
    with pytest.raises(ParameterError, match="friction: expected a finite number"):
        papc.Contact(FEET[0], friction=-0.1)
    with pytest.raises(ParameterError, match=r"size: expected \(lx, ly\)"):
        papc.Contact(FEET[0], size=0.1)
    with pytest.raises(ParameterError, match="size lx: expected a finite number"):
        papc.Contact(FEET[0], size=(0.0, 0.1))
    with pytest.raises(ParameterError, match=r"center: expected \(cx, cy\)"):
        papc.Contact(FEET[0], size=(0.1, 0.1), center=0.1)
    with pytest.raises(ParameterError, match="center: expected two finite lengths"):
        papc.Contact(FEET[0], size=(0.1, 0.1), center=(np.nan, 0.0))
    with pytest.raises(ParameterError, match="center: expected a size with it"):
        papc.Contact(FEET[0], center=(0.03, 0.0))
    with pytest.raises(ParameterError, match=r"expected papc\.Contact objects"):
        papc.Controller(g1, level, DT, contacts=[FEET[0]])
    with pytest.raises(ParameterError, match="appears in two contacts"):
        papc.Controller(
            g1, level, DT, contacts=[papc.Contact(FEET[0]), papc.Contact(FEET[0])]
        )
    with pytest.raises(ModelError, match="floating base without contacts"):
        papc.Controller(g1, level, DT)
    ur5 = papc.load_robot("ur5", geometry=False)
    with pytest.raises(ModelError, match="contacts need a floating base"):
        papc.Controller(
            ur5,
            [papc.Level(papc.FramePosition("tool0"), gains=papc.Gains(1, 1))],
            DT,
            contacts=[papc.Contact("tool0")],
        )


def test_g1_sway_scenario_runs_briefly():
    """g1_sway in MuJoCo for 0.5 s: standing, feet still, the sway on its command."""
    from papc.scenario import load_scenario

    path = Path(__file__).resolve().parents[1] / "examples/scenarios/g1_sway.toml"
    scn = load_scenario(path, duration=0.5, geometry=False)
    assert scn.simulator.engine == "mujoco" and not scn.robot.is_fixed_base
    assert [c.frame for c in scn.controller.contacts.contacts] == list(FEET)
    assert scn.controller.levels[0].name == "contacts"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        log = scn.run(progress=False)
    assert not [w for w in caught if issubclass(w.category, papc.ContactWarning)]
    assert log.q[:, 2].min() > scn.q0[2] - 0.002  # the pelvis stays up
    feet = log.x[:, :12].reshape(len(log.t), 2, 6)[:, :, :3]  # level 0: the feet
    assert np.abs(feet - feet[0]).max() < 1e-3  # [m]
    a, b = log.level_slices[1]  # the CoM follows its sway within 1 mm
    assert np.abs(log.x[:, a:b] - log.periodic_command[:, a:b]).max() < 1e-3
    # the contacts in the log: forces carry the weight, every check held
    assert log.contact_frames == FEET and log.contact_kinds == ("6d", "6d")
    assert log.contact_forces.shape == (len(log), 12)
    weight = scn.robot.data.mass[0] * 9.81
    fz = log.contact_forces[:, [2, 8]].sum(axis=1)
    assert np.abs(fz - weight).max() < 0.05 * weight
    assert log.contacts_in_cone.all() and log.cop_inside.all()
    assert log.contacts_in_cone.shape == log.cop_inside.shape == (len(log), 2)


def test_floating_log_round_trips_its_contacts(tmp_path):
    """A floating-base log saves, loads and writes CSV with its contact columns
    (one name per velocity entry: the free flyer's six); a log without the
    contact arrays (written before they existed) loads with zero columns."""
    from papc.scenario import load_scenario

    path = Path(__file__).resolve().parents[1] / "examples/scenarios/g1_sway.toml"
    scn = load_scenario(path, duration=0.05, geometry=False)
    log = scn.run(progress=False)
    assert len(log.joint_names) == scn.robot.nv == log.v.shape[1]
    assert log.joint_names[:6] == tuple(f"root_joint[{k}]" for k in range(6))
    back = papc.Log.load(log.save(tmp_path / "g1.npz"))
    for name in ("contact_forces", "contacts_in_cone", "cop_inside"):
        np.testing.assert_array_equal(getattr(back, name), getattr(log, name))
    assert back.contact_frames == FEET and back.contact_kinds == ("6d", "6d")
    heads, data = log.columns()
    assert f"contact_force[{FEET[0]}] mz [N m]" in heads
    assert f"cop_inside[{FEET[1]}] [-]" in heads and data.shape[1] == len(heads)
    assert log.to_csv(tmp_path / "g1.csv").read_text().count("\n") == len(log) + 1
    # an older file: no contact arrays, no contact metadata
    import json

    with np.load(tmp_path / "g1.npz") as z:
        old = {k: z[k] for k in z.files if k not in _LATER_KEYS}
    meta = json.loads(str(old["__meta__"]))
    for key in ("contact_frames", "contact_kinds"):
        meta.pop(key)
    old["__meta__"] = np.array(json.dumps(meta))
    np.savez(tmp_path / "old.npz", **old)
    past = papc.Log.load(tmp_path / "old.npz")
    assert past.contact_forces.shape == (len(log), 0) and past.contact_frames == ()
    assert past.cop_inside.shape == (len(log), 0)
    assert past.bounds_feasible.shape == (len(log),) and past.bounds_feasible.all()
    assert past.level_scale.shape == (len(log), 0) and not past.bounded
    # the contact arrays are checked against the metadata
    bad = dict(old, contact_forces=np.zeros((len(log), 5)))
    bad["__meta__"] = np.array(
        json.dumps(dict(meta, contact_frames=list(FEET), contact_kinds=["6d", "6d"]))
    )
    bad["contacts_in_cone"] = bad["cop_inside"] = np.ones((len(log), 2), bool)
    np.savez(tmp_path / "bad.npz", **bad)
    with pytest.raises(papc.FileFormatError, match=r"contact_forces: expected shape"):
        papc.Log.load(tmp_path / "bad.npz")


_LATER_KEYS = (  # arrays a log written before them lacks
    "contact_forces",
    "contacts_in_cone",
    "cop_inside",
    "joint_saturation",
    "level_scale",
    "bounds_feasible",
)


def test_go2_point_contacts():
    """go2_bob: four point feet; the dynamics, the reference, 0.3 s in MuJoCo."""
    from papc.scenario import load_scenario

    path = Path(__file__).resolve().parents[1] / "examples/scenarios/go2_bob.toml"
    scn = load_scenario(path, duration=0.3, geometry=False)
    robot, ctrl = scn.robot, scn.controller
    assert ctrl.contacts.kinds.tolist() == [3, 3, 3, 3] and sum(ctrl.dims) == 18
    ref = ReferenceController.like(ctrl)
    model = robot.model
    fids = [robot.frame_id(c.frame) for c in ctrl.contacts.contacts]
    rng = np.random.default_rng(5)
    for k in range(4):
        q = pin.integrate(model, scn.q0, rng.uniform(-0.1, 0.1, robot.nv))
        v = rng.uniform(-0.5, 0.5, robot.nv)
        a, b = ctrl.step(q, v, scn.t0 + k * DT), ref.step(q, v, scn.t0 + k * DT)
        scale = max(1.0, np.abs(b.tau).max())
        assert np.abs(a.tau - b.tau).max() <= 1e-9 * scale
        assert np.abs(a.tau[:6]).max() <= 1e-9 * scale
        data = model.createData()
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        h = pin.nonLinearEffects(model, data, q, v)
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        Jc = np.vstack([pin.getFrameJacobian(model, data, f, LWA)[:3] for f in fids])
        res = M @ a.qdd + h - a.tau - Jc.T @ a.contact_forces
        assert np.abs(res).max() <= 1e-9 * scale
    ctrl.reset()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        log = scn.run(progress=False)
    assert not [w for w in caught if issubclass(w.category, papc.ContactWarning)]
    feet = log.x[:, :12].reshape(len(log.t), 4, 3)
    # the contact point is the foot sphere's centre, 23 mm above the floor: as
    # the calf turns (the base bobs down) the sphere rolls it by 1.5 mm in 0.3 s
    assert np.abs(feet - feet[0]).max() < 3e-3  # [m]


def test_bad_contact_tables_raise():
    """``[[contacts]]`` entries are checked like every scenario table."""
    import tomllib

    from papc.exceptions import ScenarioError
    from papc.scenario import scenario_from_dict

    path = Path(__file__).resolve().parents[1] / "examples/scenarios/g1_sway.toml"
    for change, match in (
        ({"kind": "3d"}, r"contacts\[0\]\.kind: expected one of"),
        ({"friction": -1.0}, r"contacts\[0\]\.friction: expected a number >= 0"),
        ({"frame": "left_foot"}, r"contacts\[0\]\.frame: .*did you mean"),
        ({"mu": 0.5}, r"contacts\[0\]\.mu: unknown key"),
    ):
        data = tomllib.loads(path.read_text())
        data["contacts"][0].update(change)
        with pytest.raises(ScenarioError, match=match):
            scenario_from_dict(data, source="s.toml", geometry=False, duration=0.01)


def test_one_point_contact_is_least_squares(g1):
    """3 rows cannot hold the free flyer: f is the least-squares one (reference)."""
    q0 = standing(g1)
    g1.update(q0, np.zeros(g1.nv))
    levels = [papc.Level(papc.FrameOrientation("pelvis"), gains=papc.Gains(100, 20))]
    ctrl = papc.Controller(
        g1, levels, DT, contacts=[papc.Contact(FEET[0], kind="point")]
    )
    ref = ReferenceController.like(ctrl)
    a, b = ctrl.step(q0, np.zeros(g1.nv), 0.0), ref.step(q0, np.zeros(g1.nv), 0.0)
    scale = max(1.0, np.abs(b.tau).max())
    assert np.abs(a.tau - b.tau).max() <= 1e-9 * scale
    assert np.abs(a.contact_forces - ref.contact_forces).max() <= 1e-9 * scale
    assert np.abs(a.tau[:6]).max() > 1.0  # the base rows cannot all vanish


def _short_g1_sway(tmp_path: Path) -> Path:
    """g1_sway from t = 0 to 0.6 s with its 15 N push at 0.2-0.5 s, no figure."""
    text = (ROOT / "examples/scenarios/g1_sway.toml").read_text(encoding="utf-8")
    for old, new in (
        ("t0 = -4.0 ", "t0 = 0.0 "),
        ("t1 = 20.0", "t1 = 0.6"),
        ("start = 8.0", "start = 0.2"),
        ("stop = 9.0", "stop = 0.5"),
        ("figures = true", "figures = false"),
    ):
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / "g1_short.toml"
    path.write_text(text, encoding="utf-8")
    return path


ROOT = Path(__file__).resolve().parents[1]


def test_papc_run_summarizes_a_floating_run(tmp_path, capsys):
    """papc run prints and writes the floating-base summary; --conventional runs
    the unseparated method too and gives both yields per newton."""
    from papc import cli
    from papc.floating import contact_summary, summary_lines

    out = tmp_path / "out"
    argv = ["run", str(_short_g1_sway(tmp_path)), "--out", str(out), "--conventional"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", papc.GainWarning)
        assert cli.main(argv) == 0
    printed = capsys.readouterr().out
    written = (out / "summary.txt").read_text(encoding="utf-8")
    for line in written.splitlines():
        assert line in printed
    assert "fell: no" in written
    assert "conventional method (periodic gains on the whole coordinate):" in written
    ratio = [ln for ln in written.splitlines() if ln.startswith("yield per newton")]
    assert len(ratio) == 1 and "mm/N" in ratio[0]
    log = papc.Log.load(out / "log.npz")
    s = contact_summary(log)
    assert not s.fell and s.samples == len(log) == 60
    assert s.slip < 1e-3 and s.outside_cone == s.outside_foot == 0
    assert s.push == "push" and s.level == 1 and s.since == log.t[0]
    assert abs(s.push_window[0] - 0.2) <= 0.011 and abs(s.push_window[1] - 0.5) <= 0.011
    assert s.displacement > 0 and s.per_newton == pytest.approx(s.displacement / 15)
    assert np.isfinite(s.periodic_rms_before) and np.isfinite(s.periodic_rms_after)
    for line in summary_lines(s):
        assert line in written


def test_contact_summary_refuses_a_log_without_contacts_or_a_bad_level(tmp_path):
    from papc.floating import contact_summary

    robot = papc.load_robot("ur5", geometry=False)
    ctrl = papc.Controller(
        robot, [papc.Level(papc.FramePosition("tool0"), gains=papc.Gains(1, 1))], DT
    )
    log = papc.Simulator(robot, ctrl).run(robot.neutral(), np.zeros(6), 0.0, 0.01)
    with pytest.raises(ParameterError, match="expected a log of a controller with"):
        contact_summary(log)
    from papc.scenario import load_scenario

    scn = load_scenario(
        ROOT / "examples/scenarios/g1_sway.toml", duration=0.02, geometry=False
    )
    g1_log = scn.run(progress=False)
    with pytest.raises(ParameterError, match=r"level: expected an index in \[0, 3\)"):
        contact_summary(g1_log, level=3)
    with pytest.raises(ParameterError, match="level: expected an index"):
        contact_summary(g1_log, level="1")
    assert contact_summary(g1_log).push is None  # the push comes at 8 s


def test_conventional_data_unseparates_every_separated_level():
    import tomllib

    from papc.scenario import conventional_data

    data = tomllib.loads(
        (ROOT / "examples/scenarios/g1_sway.toml").read_text(encoding="utf-8")
    )
    conv = conventional_data(data)
    level = conv["levels"][0]
    assert level["gains"] == data["levels"][0]["periodic"]
    assert level["command"] == data["levels"][0]["periodic_command"]
    for key in ("periodic", "aperiodic", "pasf", "aperiodic_command"):
        assert key not in level and key in data["levels"][0]  # data unchanged
    assert conv["levels"][1] == data["levels"][1]  # conventional already
