"""papc.viz: the stand-alone HTML export (seen in a headless browser), live view."""

from __future__ import annotations

import base64
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import types
from pathlib import Path

import numpy as np
import pytest
import umsgpack
from matplotlib.colors import rgb_to_hsv
from matplotlib.image import imread

import papc
from papc import viz
from papc.exceptions import (
    FrameNotFound,
    ModelError,
    NonFiniteError,
    PapcError,
    PapcWarning,
    ParameterError,
    ShapeError,
)

FPS = 30
PUSH = np.array([3.0, 3.0, 0.0])  # [N], on samples 80..120 (0.8 s to 1.2 s)
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--window-size=800,600",
    "--virtual-time-budget=5000",
    # WebGL in software: without these chromium falls back on its own for now,
    # with a deprecation notice; --use-gl=swiftshader gives no WebGL at all.
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
)


@pytest.fixture(scope="module")
def robot() -> papc.Robot:
    return papc.load_robot("dual_xyz", gravity=False)


def tip_path(robot: papc.Robot, q: np.ndarray, frame: str) -> np.ndarray:
    fid = robot.frame_id(frame)
    out = []
    for qk in q:
        robot.update(qk, np.zeros(robot.nv))
        out.append(robot.placement(fid).translation.copy())
    return np.array(out)


def make_log(robot: papc.Robot) -> types.SimpleNamespace:
    t = np.linspace(0.0, 2.0, 201)
    q0 = np.array([np.pi / 6, np.pi / 3, 0.0, np.pi / 6, np.pi / 3, 0.04])
    amp = np.array([0.5, 0.7, 0.05, -0.4, 0.6, 0.05])
    q = q0 + np.sin(np.pi * t)[:, None] * amp
    push = np.zeros((t.size, 3))
    push[80:121] = PUSH
    command = tip_path(robot, q, "upper_tip") + np.array([0.0, 0.0, 0.02])
    return types.SimpleNamespace(
        t=t,
        q=q,
        robot_name=robot.name,
        forces={"push": push},
        force_frames={"push": "upper_tip"},
        periodic_command=command,
        level_slices=(slice(0, 3),),
        labels=("upper tip",),
    )


@pytest.fixture(scope="module")
def log(robot):
    return make_log(robot)


@pytest.fixture(scope="module")
def page(robot, log, tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("viz") / "motion.html"
    out = viz.export_html(
        robot,
        log,
        path,
        fps=FPS,
        paths=[("upper_tip", log.periodic_command), ("lower_tip", None)],
        title="dual <xyz> & push",
    )
    assert out == path
    return out


def commands(html: str) -> list[dict]:
    m = re.search(r"var commands = (\[.*?\]);", html, re.S)
    assert m, "no meshcat commands in the page"
    return [umsgpack.unpackb(base64.b64decode(c)) for c in json.loads(m.group(1))]


def floats(ext) -> np.ndarray:
    """A meshcat float32 attribute (3, M) packed column-major -> (M, 3)."""
    return np.frombuffer(ext.data, dtype=np.float32).reshape(-1, 3)


def animation(html: str) -> dict[str, dict]:
    anims = [c for c in commands(html) if c["type"] == "set_animation"]
    assert len(anims) == 1
    return {a["path"]: a["clip"] for a in anims[0]["animations"]}


def track(clip: dict, name: str) -> tuple[np.ndarray, list]:
    (tr,) = [tr for tr in clip["tracks"] if tr["name"] == "." + name]
    return np.array([k["time"] for k in tr["keys"]]), [k["value"] for k in tr["keys"]]


# --------------------------------------------------------------------------- #
# the file
# --------------------------------------------------------------------------- #
def test_page_is_standalone(page):
    html = page.read_text(encoding="utf-8")
    assert page.stat().st_size > 500_000  # meshcat's bundle is inlined
    assert "new MeshCat.Viewer" in html
    assert not re.search(r"<script[^>]*\ssrc\s*=", html, re.I)
    assert not re.search(r"""(src|href)\s*=\s*["']?\s*(https?:)?//""", html, re.I)
    assert not re.search(r"""(fetch|import)\s*\(\s*["'`]https?:""", html)
    assert not re.search(r"wss?://[a-z0-9]", html, re.I)
    assert "<title>dual &lt;xyz&gt; &amp; push</title>" in html
    assert "set_animation" in [c["type"] for c in commands(html)]


def test_keyframes_follow_forward_kinematics(robot, log, page):
    clips = animation(page.read_text(encoding="utf-8"))
    root = f"/meshcat/{robot.name}/visuals/"
    moving = {p[len(root) :] for p in clips if p.startswith(root)}
    # every geometry on a moving link is animated, the two columns are not
    assert "upper_link2_2" in moving and "lower_carriage_0" in moving
    assert not {"upper_column_0", "lower_column_0"} & moving
    assert len(moving) == len(robot.visual_model.geometryObjects) - 2
    tip = clips[root + "upper_link2_2"]  # the white sphere on the upper tip
    assert tip["fps"] == FPS
    times, pos = track(tip, "position")
    # 2 s at 30 fps: 61 keyframes, each at the log sample nearest k / 30 s and
    # timed (in frames) by that sample's own time
    assert times.size == 61
    idx = np.array([np.argmin(np.abs(log.t - k / FPS)) for k in range(61)])
    np.testing.assert_allclose(times, log.t[idx] * FPS, atol=1e-12)
    # independent: the tip frame at those samples
    expected = tip_path(robot, log.q[idx], "upper_tip")
    np.testing.assert_allclose(np.array(pos), expected, atol=1e-9)
    _, quat = track(tip, "quaternion")
    np.testing.assert_allclose(np.linalg.norm(quat, axis=1), 1.0, atol=1e-12)


def test_push_arrow_shows_only_while_pushed(robot, log, page):
    clips = animation(page.read_text(encoding="utf-8"))
    clip = clips["/meshcat/papc/pushes/push"]
    times, visible = track(clip, "visible")
    kt = times / FPS
    # a keyframe shows a push if a pushed sample lies within half a frame of it
    pushed = log.t[np.linalg.norm(log.forces["push"], axis=1) > 0]
    expected = [bool(np.any(np.abs(pushed - s) < 0.5 / FPS)) for s in kt]
    assert visible == expected
    assert sum(visible) == 13  # keyframes 24..36: 0.8 s .. 1.2 s
    _, pos = track(clip, "position")
    _, scale = track(clip, "scale")
    k = 30  # t = 1 s: the arrow ends at the pushed tip, along the force
    length = np.linalg.norm(PUSH) * viz.FORCE_SCALE
    assert scale[k][1] == pytest.approx(length)
    direction = PUSH / np.linalg.norm(PUSH)
    end = np.array(pos[k]) + length * direction
    np.testing.assert_allclose(end, tip_path(robot, log.q[[100]], "upper_tip")[0])


def test_short_push_between_keyframes_still_shows(robot, log, tmp_path):
    force = np.zeros_like(log.forces["push"])
    force[14] = PUSH  # t = 0.14 s, between keyframes 4 (0.133 s) and 5 (0.167 s)
    short = types.SimpleNamespace(t=log.t, q=log.q, forces={"upper_tip": force})
    out = viz.export_html(robot, short, tmp_path / "short.html")
    _, visible = track(
        animation(out.read_text())["/meshcat/papc/pushes/upper_tip"], "visible"
    )
    assert [i for i, v in enumerate(visible) if v] == [4]


def test_paths_are_drawn_where_given(robot, log, page):
    objs = {
        c["path"]: c["object"]
        for c in commands(page.read_text(encoding="utf-8"))
        if c["type"] == "set_object" and c["path"].startswith("/meshcat/papc/paths/")
    }
    assert sorted(objs) == [
        "/meshcat/papc/paths/0_upper_tip",
        "/meshcat/papc/paths/1_lower_tip",
    ]
    for path, want in (
        ("/meshcat/papc/paths/0_upper_tip", log.periodic_command),
        ("/meshcat/papc/paths/1_lower_tip", tip_path(robot, log.q, "lower_tip")),
    ):
        obj = objs[path]
        assert obj["object"]["type"] == "Line"
        pts = floats(obj["geometries"][0]["data"]["attributes"]["position"]["array"])
        np.testing.assert_allclose(pts, want, atol=1e-6)


def test_frames_sets_the_keyframe_count(robot, log, tmp_path):
    out = viz.export_html(robot, log, tmp_path / "five.html", frames=5, fps=10)
    clip = animation(out.read_text())[f"/meshcat/{robot.name}/visuals/upper_link2_2"]
    times, _ = track(clip, "position")
    np.testing.assert_allclose(times, [0, 5, 10, 15, 20])  # 0, 0.5, ... 2 s at fps 10


def test_no_pushes_and_default_title(robot, log, tmp_path):
    out = viz.export_html(robot, log, str(tmp_path / "plain.html"), show_pushes=False)
    html = out.read_text()
    assert f"<title>{robot.name}</title>" in html
    assert not any("/pushes/" in c["path"] for c in commands(html))


# --------------------------------------------------------------------------- #
# errors
# --------------------------------------------------------------------------- #
def test_errors(robot, log, tmp_path):
    ok = tmp_path / "x.html"
    bad_q = types.SimpleNamespace(t=log.t, q=log.q[:, :5])
    with pytest.raises(ShapeError, match=r"log\.q: expected shape \(201, 6\)"):
        viz.export_html(robot, bad_q, ok)
    with pytest.raises(ShapeError, match=r"log\.q: expected shape \(201, n\)"):
        viz.export_html(robot, types.SimpleNamespace(t=log.t, q=log.q[:-1]), ok)
    nan_q = log.q.copy()
    nan_q[3, 2] = np.nan
    with pytest.raises(NonFiniteError, match=r"log\.q: expected finite"):
        viz.export_html(robot, types.SimpleNamespace(t=log.t, q=nan_q), ok)
    back = types.SimpleNamespace(t=log.t[::-1], q=log.q)
    with pytest.raises(ParameterError, match=r"log\.t: expected non-decreasing"):
        viz.export_html(robot, back, ok)
    with pytest.raises(ParameterError, match=r"log: expected an object with"):
        viz.export_html(robot, types.SimpleNamespace(t=log.t), ok)
    for fps in (0, -30, float("nan")):
        with pytest.raises(ParameterError, match=r"fps: expected a finite number > 0"):
            viz.export_html(robot, log, ok, fps=fps)
    for frames in (0, 2.5, True):
        with pytest.raises(ParameterError, match=r"frames: expected an integer >= 1"):
            viz.export_html(robot, log, ok, frames=frames)
    missing = tmp_path / "no_such_folder" / "x.html"
    with pytest.raises(ParameterError, match=r"folder .*no_such_folder.* does not"):
        viz.export_html(robot, log, missing)
    with pytest.raises(PapcError, match=r"path: expected a file path, got the folder"):
        viz.export_html(robot, log, tmp_path)
    with pytest.raises(FrameNotFound, match=r"no frame 'upper_tipp'.*'upper_tip'"):
        viz.export_html(robot, log, ok, paths=[("upper_tipp", None)])
    with pytest.raises(ShapeError, match=r"paths\[0\] points: expected shape \(n, 3\)"):
        viz.export_html(robot, log, ok, paths=[(None, np.zeros((10, 2)))])
    with pytest.raises(ShapeError, match=r"paths\[0\] points: expected at least 2"):
        viz.export_html(robot, log, ok, paths=[(None, np.zeros((1, 3)))])
    with pytest.raises(ParameterError, match=r"paths\[0\]: expected points or a"):
        viz.export_html(robot, log, ok, paths=[(None, None)])
    with pytest.raises(ParameterError, match=r"paths\[1\]: expected a pair"):
        viz.export_html(robot, log, ok, paths=[("upper_tip", None), "lower_tip"])
    short_force = types.SimpleNamespace(
        t=log.t, q=log.q, forces={"upper_tip": np.zeros((200, 3))}
    )
    with pytest.raises(ShapeError, match=r"log\.forces\['upper_tip'\]: expected"):
        viz.export_html(robot, short_force, ok)
    unknown = types.SimpleNamespace(
        t=log.t, q=log.q, forces={"push": log.forces["push"]}
    )
    with pytest.warns(PapcWarning, match=r"log\.forces\['push'\]: no frame known"):
        viz.export_html(robot, unknown, ok)
    # ... and an explicit push_frames resolves it
    viz.export_html(robot, unknown, ok, push_frames={"push": "upper_tip"})
    assert "/meshcat/papc/pushes/push" in animation(ok.read_text())
    bare = papc.load_robot("dual_xyz", geometry=False)
    with pytest.raises(ModelError, match=r"expected a robot with visual geometry"):
        viz.export_html(bare, log, ok)
    assert not missing.parent.exists()


# --------------------------------------------------------------------------- #
# in a real browser
# --------------------------------------------------------------------------- #
def chromium() -> str:
    found = shutil.which("chromium") or (CHROMIUM if os.path.exists(CHROMIUM) else None)
    if found is None:
        if os.environ.get("CI") == "true":
            pytest.fail("CI=true but no chromium: run .ci/install-browser.sh first")
        pytest.skip("no chromium browser (run .ci/install-browser.sh as root)")
    return found


def screenshot(html: Path, png: Path, fragment: str, profile: Path) -> np.ndarray:
    cmd = [
        chromium(),
        *CHROMIUM_FLAGS,
        f"--user-data-dir={profile}",
        f"--screenshot={png}",
        html.resolve().as_uri() + fragment,
    ]
    proc = subprocess.Popen(
        cmd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    try:
        _, err = proc.communicate(timeout=90)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        pytest.fail(f"chromium did not finish within 90 s: {' '.join(cmd)}")
    assert proc.returncode == 0 and png.is_file(), err.decode(errors="replace")[-2000:]
    return imread(png)[..., :3]


def colour_counts(rgb: np.ndarray) -> dict[str, int]:
    """Pixels whose colour is near the URDF materials, tolerant to shading."""
    h, s, v = np.moveaxis(rgb_to_hsv(np.clip(rgb, 0, 1)), -1, 0)
    deg = 360 * h
    return {
        # upper robot rgba 0.15 0.35 0.8 (hue 221 deg)
        "blue": int(np.sum((deg > 200) & (deg < 240) & (s > 0.4) & (v > 0.15))),
        # lower robot rgba 0.9 0.5 0.1 (hue 30 deg)
        "orange": int(np.sum((deg > 18) & (deg < 45) & (s > 0.5) & (v > 0.3))),
        # the push arrow 0xd7191c (hue 359 deg)
        "red": int(np.sum(((deg < 8) | (deg > 350)) & (s > 0.6) & (v > 0.3))),
        # anything but the grey background
        "coloured": int(np.sum(s > 0.25)),
    }


@pytest.fixture(scope="module")
def shots(page, robot, tmp_path_factory) -> dict[str, dict[str, int]]:
    chromium()
    work = tmp_path_factory.mktemp("shots")
    # the robot at t = 1 s, while the push acts
    shown = screenshot(page, work / "shown.png", "#t=1.0", work / "profile1")
    # negative control: the same scene, robot hidden, at t = 0.3 s (no push)
    hidden_page = work / "hidden.html"
    hide = (
        f"<script>viewer.scene_tree.find(['meshcat', '{robot.name}', 'visuals'])"
        ".object.visible = false; viewer.set_dirty();</script></body>"
    )
    hidden_page.write_text(page.read_text().replace("</body>", hide))
    hidden = screenshot(hidden_page, work / "hidden.png", "#t=0.3", work / "profile2")
    assert shown.shape == (600, 800, 3)
    return {"shown": colour_counts(shown), "hidden": colour_counts(hidden)}


def test_browser_draws_the_robot(shots):
    shown, hidden = shots["shown"], shots["hidden"]
    assert shown["blue"] > 500, shots
    assert shown["orange"] > 500, shots
    assert shown["red"] > 50, shots  # the push arrow at t = 1 s
    # background only where the robot is hidden: its colours are gone
    assert hidden["blue"] < 20 and hidden["orange"] < 20, shots
    assert hidden["red"] < 5, shots  # no push at t = 0.3 s
    assert hidden["coloured"] < shown["coloured"] / 5, shots


# --------------------------------------------------------------------------- #
# live viewer (a meshcat server on localhost)
# --------------------------------------------------------------------------- #
def test_live_streams_to_a_local_server(robot, log, capsys):
    vis = viz.live(robot, log, realtime=False)
    proc = vis.viewer.window.server_proc
    try:
        assert proc.poll() is None
        assert vis.viewer.url().startswith("http://127.0.0.1:")
        scene = vis.viewer.static_html()  # what the server holds now
        cmds = re.findall(r'base64,([A-Za-z0-9+/=]+)"', scene)
        paths = {umsgpack.unpackb(base64.b64decode(c))["path"] for c in cmds}
        for g in robot.visual_model.geometryObjects:
            assert f"/meshcat/{robot.name}/visuals/{g.name}" in paths
    finally:
        viz.close_viewer(vis)
    assert proc.poll() is not None
    viz.close_viewer(vis)  # harmless twice
    capsys.readouterr()


def test_live_without_server_fails_fast(robot, monkeypatch):
    monkeypatch.setattr(viz, "_SERVER_TIMEOUT", 0.3)
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with pytest.raises(ParameterError, match=r"zmq_url: expected a running meshcat"):
        viz.live(robot, zmq_url=f"tcp://127.0.0.1:{port}")
    with pytest.raises(ParameterError, match=r"fps: expected"):
        viz.live(robot, fps=0)
    with pytest.raises(ShapeError, match=r"log\.q: expected shape"):
        viz.live(robot, types.SimpleNamespace(t=[0.0], q=[[0.0] * 5]))
