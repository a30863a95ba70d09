"""The browser studio's Arm mode end to end (issue 9 §4, §7): ``studio serve`` on the
``arm_gestures`` example, driven in headless Chromium (one server and one page for the module;
the tests run in file order and each leaves the session as the next expects).

Scrub ``Frame`` and the Sawyer mimics the recording; ``Reproduce`` plays the learned trajectory;
joint sliders + ``Add keyframe`` + ``Record correction`` add a kinesthetic demonstration (in the
page and in the hub); ``Stream to robot`` sends datagrams to a UDP socket the test opens.
Screenshots: ``docs/img/ui_arm.png``, ``ui_arm_plots.png`` and ``ui_arm_correction.png``.
The first tests need no browser: the Arm mode's pure parts and the Studio on a real hub and
viser server (what the page would show is the handles' state).
"""

from __future__ import annotations

import json
import socket
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest

from studio.errors import ConfigError
from studio.robot.sawyer import load_sawyer
from studio.skeleton.model import JOINT_INDEX as J
from studio.ui import arm
from studio.ui import browser as b

ROOT = Path(__file__).resolve().parents[2]
IMG = ROOT / "docs" / "img"

HAND = "/arm/sawyer/right_hand"


# ---------------------------------------------------------------------------- no browser


def test_the_stage_stands_the_demonstrator_up_facing_x() -> None:
    from studio.skeleton.synth_arm import synthesize_gesture

    rec, _ = synthesize_gesture("up", seed=3)
    p = rec.bodies[0].positions  # the Kinect's camera frame (y up, z out of the lens)
    R, o = arm.stage_transform(p)
    assert np.allclose(R @ R.T, np.eye(3)) and np.isclose(np.linalg.det(R), 1.0)
    s = np.nanmedian((p - o) @ R, axis=0)
    assert s[J["SpineShoulder"], 2] > s[J["SpineBase"], 2] + 0.3  # z up
    assert s[J["ShoulderLeft"], 1] > s[J["ShoulderRight"], 1] + 0.2  # y left
    assert abs(min(s[J["FootLeft"], 2], s[J["FootRight"], 2])) < 0.05  # on the floor
    assert np.hypot(*s[J["SpineBase"], :2]) < 0.05  # at the origin


def test_dropped_frames_hold_the_last_valid_pose() -> None:
    q = np.array([[np.nan] * 7, [1.0] * 7, [np.nan] * 7, [2.0] * 7])
    held = arm.hold_last_valid(q, neutral=[0.5] * 7)
    assert held[:, 0].tolist() == [0.5, 1.0, 1.0, 2.0]


def test_the_joint_plot_never_sends_a_nan() -> None:
    # One NaN in any series left viser's many-series uPlot with a NaN y range for good (seen in
    # the browser): unused series repeat the mean.
    t = np.linspace(0.0, 2.0, 50)
    demos = [{"t": t.tolist(), "q": np.outer(np.sin(t), np.ones(7)).tolist()}] * 2
    learned = {"t": t.tolist(), "mean": np.zeros((50, 7)).tolist(), "band": np.ones((50, 7))}
    for lrn in (learned, None):
        data = arm.joint_plot_data(3, demos, lrn)
        assert len(data) == 1 + arm.MAX_DEMO_SERIES + 4
        assert all(np.isfinite(a).all() and len(a) == len(data[0]) > 2 for a in data)
    played = {"t": t, "q": np.full((50, 7), 0.1)}
    data = arm.joint_plot_data(0, demos, learned, played)
    assert np.allclose(data[arm.MAX_DEMO_SERIES + 1], np.degrees(0.1))
    assert np.allclose(data[-1], 0.0) and np.allclose(data[-3], np.degrees(1.0))  # mean, +2σ
    assert len(arm.joint_plot_data(0, [], None)[0]) == 2  # nothing: two x values
    # a kinesthetic demonstration goes to the kinesthetic (orange) slots
    kin = {"t": t.tolist(), "q": np.full((50, 7), 0.3).tolist(), "origin": "kinesthetic"}
    data = arm.joint_plot_data(0, [*demos, kin], learned)
    assert np.allclose(data[1 + arm.VISION_SERIES], np.degrees(0.3))
    assert np.allclose(data[2], np.degrees(np.sin(t)))


def test_the_robot_address_is_host_and_port() -> None:
    assert arm.parse_address(" 127.0.0.1:9000 ") == ("127.0.0.1", 9000)
    assert arm.parse_address("[::1]:5005") == ("::1", 5005)
    for bad in ("127.0.0.1", "host:", ":9000", "h:70000", "h:x1"):
        with pytest.raises(ConfigError):
            arm.parse_address(bad)


def test_the_pca_plane_image() -> None:
    blank = arm.pca_image(None)
    assert blank.shape == (300, 400, 3) and blank.dtype == np.uint8
    s = np.linspace(0, 1, 30)
    pca = {"path": np.column_stack([s, s**2]).tolist(), "demos": [np.column_stack([s, s]).tolist()]}
    img = arm.pca_image(pca, kept=0.9, origins=["kinesthetic"])
    assert (img != blank).any(axis=2).sum() > 500
    r, g, bl = (img[..., k].astype(int) for k in range(3))
    assert ((r > 180) & (g > 80) & (g < 160) & (bl < 90)).sum() > 20  # the kinesthetic orange


class _Tab:
    """Stands in for a browser tab: records notifications."""

    def __init__(self) -> None:
        self.notes: list[tuple[str, str, str]] = []

    def add_notification(self, title: str, body: str, **kw: Any) -> None:
        self.notes.append((title, body, str(kw.get("color"))))


def test_the_studio_enters_and_leaves_arm_mode(tmp_path: Path) -> None:
    import viser

    from studio.hub import Hub
    from studio.ui.app import Studio

    hub = Hub(tmp_path, save_delay_s=0.05)
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        sid = hub.create_session(example="arm_gestures")["id"]
        st = Studio(hub, sid, server)
        a = st.arm
        b.wait_for(lambda: a.active and isinstance(a.frames.get(st.rid), arm.ArmFrames))
        b.wait_for(lambda: st.rid in a.bodies)
        assert not st.panels.folders["Learning"].visible and a.panel.folders["Arm"].visible
        assert not st.scene.layers["plan"].visible and a.sawyer.root.visible
        # scrubbing poses the links by FK of the frame's angles (the UI thread draws)
        fr = a.frames[st.rid]
        st.panels.frame.value = 90
        st.post(st._scrubbed)
        model = load_sawyer()
        want = model.forward(fr.held[90])
        b.wait_for(lambda: np.allclose(a.sawyer.links["right_hand"].position, want[7, :3, 3]))
        assert np.allclose(a.sawyer.links["right_l2"].position, want[2, :3, 3])
        assert [round(float(h.value), 2) for h in a.panel.joints] == [
            round(float(x), 2) for x in fr.held[90]
        ]
        assert "frame 90 of" in st.panels.time.content
        # a PATCH of arm.time_warp moves the Time warp dropdown and the learning follows
        assert a.panel.time_warp.value == "DTW (aligned to the medoid take)"
        hub.patch_params(sid, {"arm.time_warp": "normalised"}).result(timeout=30)
        b.wait_for(lambda: a.panel.time_warp.value == "normalised time (start to end)")
        b.wait_for(lambda: "on normalised time" in a.panel.learn_status.content)
        # a refused stream address is a notification, nothing raised
        tab = _Tab()
        a.panel.address.value = "nowhere"
        st._act(a._start_stream, tab)
        b.wait_for(lambda: tab.notes)
        assert tab.notes[0][0] == "Not done" and "host:port" in tab.notes[0][1]
        # another session, a mobile one: the mobile panels and scene come back
        mobile = hub.create_session(example="straight_line")["id"]
        st.post(lambda: st._switch(mobile))
        b.wait_for(lambda: not a.active)
        assert st.panels.folders["Learning"].visible and not a.panel.folders["Arm"].visible
        assert st.scene.layers["plan"].visible and not a.sawyer.root.visible
        st.close()
    finally:
        hub.close()
        server.stop()


# ---------------------------------------------------------------------------- in the browser


def shot(page: Any, name: str) -> None:
    b.screenshot(page, IMG / f"{name}.png")


@pytest.fixture(scope="module")
def arm_service(ui_hub: Any) -> Iterator[Any]:
    """``studio serve arm_gestures`` on free ports (no token: loopback)."""
    from studio.serve import StudioService, open_session

    sid = open_session(ui_hub, "arm_gestures", fresh=True)
    svc = StudioService(ui_hub, sid, port=0, api_port=0).start()
    yield svc
    svc.stop()


@pytest.fixture(scope="module")
def arm_api(arm_service: Any) -> Iterator[httpx.Client]:
    with httpx.Client(base_url=arm_service.api_url, timeout=60.0) as c:
        yield c


@pytest.fixture(scope="module")
def page(browser: Any, arm_service: Any) -> Any:
    pg = browser.pages[0] if browser.pages else browser.new_page()
    b.watch_errors(pg)
    b.open_arm(pg, arm_service.url)
    return pg


def flange_in_page(page: Any) -> np.ndarray:
    pose = b.node_pose(page, HAND)
    assert pose is not None
    return np.asarray(pose[0])


def note_text(page: Any) -> str:
    """The label over the Sawyer (what it shows), as the page has it."""
    return str(
        page.evaluate(
            "() => window.__viserSceneTree.getState()['/arm/note']?.message.props.text ?? ''"
        )
    )


@pytest.mark.slow
def test_arm_mode_shows_the_skeleton_beside_the_sawyer(page: Any, arm_service: Any) -> None:
    # the mobile-only scene is hidden, the Sawyer's links and the skeleton are there
    for layer in ("/plan", "/demos", "/robot", "/sensor", "/gmm"):
        assert b.node_visible(page, layer) is False, layer
    for link in ("right_arm_base_link", "right_l0", "right_l3", "right_l6", "right_hand"):
        assert b.node_pose(page, f"/arm/sawyer/{link}") is not None, link
    page.wait_for_function("() => !!window.__viserSceneTree.getState()['/skeleton/joints']")
    b.tab(page, "Arm")
    for label in ("Gesture", "GMM components", "PCA", "Joint", "right_j0", "right_j6"):
        assert b.control(page, label).count() == 1, label
    for name in ("Auto", "Reproduce", "Add keyframe", "Record correction", "Stream to robot"):
        assert b.button(page, name).count() == 1, name
    # the gesture's three vision demonstrations, marked as such
    for k in (1, 2, 3):
        assert b.control(page, f"right_{k}/0 · vision").count() == 1
    assert "joint trajectory" in b.wait_for(lambda: b.uplot_lengths(page))
    # the Learn tab says where an arm session's learning is (its panel hidden)
    b.tab(page, "Learn")
    b.wait_for(lambda: page.get_by_text("This is an arm session", exact=False).count() == 1)
    assert page.get_by_text("Model selection", exact=True).count() == 0
    assert page.studio_errors == []


@pytest.mark.slow
def test_scrubbing_frame_poses_the_sawyer_as_the_recording(
    page: Any, arm_service: Any, ui_hub: Any
) -> None:
    st = arm_service.studio
    rid = st.rid
    frames = ui_hub.arm_frames(st.sid, rid).result(timeout=60)
    q = np.array([[np.nan if x is None else x for x in row] for row in frames["q"]])
    b.tab(page, "Teach")
    before = flange_in_page(page)
    target = int(np.argmax(q[:, 1] < q[0, 1] - 0.8))  # the arm well raised (j1 up)
    assert target > 0
    box = b.slider_box(page, "Frame")
    box.click()
    box.press("Control+a")
    box.fill(str(target))
    box.press("Enter")
    b.wait_for(lambda: b.slider_value(page, "Frame") == target, timeout=30)
    model = load_sawyer()
    want = np.asarray(model.forward(q[target])[7, :3, 3])
    b.wait_for(lambda: np.abs(flange_in_page(page) - want).max() < 1e-3, timeout=30)
    assert np.abs(flange_in_page(page) - before).max() > 0.05  # it moved
    # every link follows FK, not only the flange
    F = model.forward(q[target])
    for k, link in enumerate(("right_l0", "right_l1", "right_l2", "right_l3", "right_l4")):
        pos = np.asarray(b.node_pose(page, f"/arm/sawyer/{link}")[0])
        assert np.abs(pos - F[k, :3, 3]).max() < 1e-3, link
    assert f"frame {target} of" in page.inner_text("body")
    b.tab(page, "Arm")
    shot(page, "ui_arm")
    assert page.studio_errors == []


@pytest.mark.slow
def test_reproduce_plays_the_learned_trajectory_and_pauses(
    page: Any, arm_service: Any, arm_api: httpx.Client
) -> None:
    b.tab(page, "Arm")
    b.click(b.button(page, "Reproduce"))
    page.get_by_text("Reproduction of right", exact=False).first.wait_for(timeout=60_000)
    b.wait_for(lambda: b.button(page, "Pause").count() == 1, timeout=30)
    p1 = flange_in_page(page)
    b.wait_for(lambda: np.abs(flange_in_page(page) - p1).max() > 0.01, timeout=30)  # it plays
    time.sleep(1.0)
    b.click(b.button(page, "Pause"))
    b.wait_for(lambda: b.button(page, "Reproduce").count() == 1, timeout=30)
    b.wait_for(lambda: "reproduction paused" in note_text(page), timeout=30)
    p2 = flange_in_page(page)
    time.sleep(0.6)
    assert np.abs(flange_in_page(page) - p2).max() < 1e-9  # paused: it holds
    run = arm_api.get(f"/api/sessions/{arm_service.studio.sid}").json()["run"]
    assert run is not None and run["summary"]["within_limits"] is True
    # the flange path played is drawn, and the plot has the played trajectory beside the GMR
    page.wait_for_function("() => !!window.__viserSceneTree.getState()['/arm/sawyer/ee_path']")
    # the joint plot: demonstrations, the GMR band and the played trajectory, on a finite scale
    y = page.evaluate(
        """() => Object.values(window.__viserTestpoints.uplots).map((u) => u.chart)
            .filter((c) => c.root.querySelector('.u-title').textContent === 'joint trajectory')
            .map((c) => [c.scales.y.min, c.scales.y.max, c.data.length])[0]"""
    )
    assert np.isfinite(y[:2]).all() and y[0] < y[1] and y[2] == 17
    page.get_by_text("Arm plots", exact=True).first.scroll_into_view_if_needed()
    page.get_by_role("img").last.scroll_into_view_if_needed()
    shot(page, "ui_arm_plots")
    assert page.studio_errors == []


@pytest.mark.slow
def test_correction_with_sliders_and_the_handle_adds_a_kinesthetic_demonstration(
    page: Any, arm_service: Any, arm_api: httpx.Client, ui_hub: Any
) -> None:
    st = arm_service.studio
    sid = st.sid
    b.tab(page, "Arm")
    l0 = "/arm/sawyer/right_l0"
    before = b.node_pose(page, l0)
    v0 = b.slider_value(page, "right_j0")
    box = b.slider_box(page, "right_j0")  # typed: one update (a key press re-renders each)
    box.click()
    box.press("Control+a")
    box.fill(f"{v0 + 0.2:.2f}")
    box.press("Enter")
    b.wait_for(lambda: abs(b.slider_value(page, "right_j0") - (v0 + 0.2)) < 1e-6, timeout=30)
    b.wait_for(lambda: b.node_pose(page, l0) != before, timeout=30)
    q = np.array([b.slider_value(page, f"right_j{i}") for i in range(7)])
    want = load_sawyer().forward(q)
    assert np.abs(flange_in_page(page) - want[7, :3, 3]).max() < 1e-3  # the sliders' pose
    b.click(b.button(page, "Add keyframe"))
    page.get_by_text("1 keyframe(s)", exact=False).first.wait_for()

    # the drag handle on the flange: its z arrow dragged up in the page → IK → the sliders
    up = flange_in_page(page)[2]
    grab = b.screen_point(page, "/arm/sawyer/ee", (0.0, 0.0, 0.14))
    ahead = b.screen_point(page, "/arm/sawyer/ee", (0.0, 0.0, 0.3))
    d = np.array(ahead) - np.array(grab)
    d = d / max(float(np.hypot(*d)), 1e-9) * 6.0
    page.mouse.move(*grab)
    page.mouse.down()
    pos = np.array(grab, dtype=float)
    for _ in range(8):
        pos = pos + d
        page.mouse.move(float(pos[0]), float(pos[1]))
        time.sleep(0.08)  # past the handle's 50 ms throttle
    page.mouse.up()
    b.wait_for(lambda: flange_in_page(page)[2] > up + 0.01, timeout=30)
    q2 = np.array([b.slider_value(page, f"right_j{i}") for i in range(7)])
    b.wait_for(
        lambda: (
            np.abs(
                load_sawyer().forward(
                    np.array([b.slider_value(page, f"right_j{i}") for i in range(7)])
                )[7, :3, 3]
                - flange_in_page(page)
            ).max()
            < 0.02
        ),
        timeout=30,
    )
    assert np.abs(q2 - q).max() > 1e-3  # IK moved the joints
    # a second keyframe at the same (paused) time replaces the first: one pose per instant
    keys = st.arm.panel.keyframes_note.content
    b.click(b.button(page, "Add keyframe"))
    b.wait_for(lambda: st.arm.panel.keyframes_note.content != keys, timeout=30)
    page.get_by_text("1 keyframe(s)", exact=False).first.wait_for()
    assert np.abs(st.arm.keyframes[0][1] - q2).max() < 0.006  # the handle's pose (slider step)
    arm_service.studio.reset_camera()  # the drag may have turned this tab's camera
    time.sleep(0.5)
    shot(page, "ui_arm_correction")
    # a second keyframe earlier on: Reproduction time moves the paused reproduction there, and
    # the pose kept as it is anchors the trajectory at that time
    t_first = st.arm.keyframes[0][0]
    box = b.slider_box(page, "Reproduction time")
    box.click()
    box.press("Control+a")
    box.fill("0.5")
    box.press("Enter")
    b.wait_for(lambda: "reproduction paused at 0.50 s" in note_text(page), timeout=30)
    b.click(b.button(page, "Add keyframe"))
    page.get_by_text("2 keyframe(s)", exact=False).first.wait_for()
    assert [round(k[0] - st.arm.run["t"][0], 2) for k in st.arm.keyframes] == [
        0.5,
        round(t_first - st.arm.run["t"][0], 2),
    ]

    n0 = len(arm_api.get(f"/api/sessions/{sid}").json()["demos"]["demos"])
    b.click(b.button(page, "Record correction"))
    page.get_by_text("· kinesthetic", exact=False).first.wait_for(timeout=60_000)
    demos = arm_api.get(f"/api/sessions/{sid}").json()["demos"]["demos"]
    assert len(demos) == n0 + 1
    kin = [d for d in demos if d["origin"] == "kinesthetic"]
    assert len(kin) == 1 and kin[0]["gesture"] == "right" and kin[0]["selected"]
    assert b.control(page, f"{kin[0]['id']} · kinesthetic").count() == 1
    page.get_by_text("No keyframe.", exact=True).first.wait_for()
    # the kinesthetic demonstration is a recording of joint angles: scrubbing it moves the arm
    # alone (no body), through the same hub.arm_frames
    rid = kin[0]["recording"]
    frames = ui_hub.arm_frames(sid, rid).result(timeout=60)
    b.tab(page, "Teach")
    b.choose(page, "Recording", rid)
    b.wait_for(lambda: st.rid == rid and rid in st.arm.frames, timeout=30)
    box = b.slider_box(page, "Frame")
    box.click()
    box.press("Control+a")
    box.fill("60")
    box.press("Enter")
    hand = load_sawyer().forward(np.asarray(frames["q"][60]))[7, :3, 3]
    b.wait_for(lambda: np.abs(flange_in_page(page) - hand).max() < 1e-3, timeout=30)
    assert b.node_visible(page, "/skeleton/joints") is False
    assert page.studio_errors == []


@pytest.mark.slow
def test_stream_to_robot_sends_datagrams_until_stopped(page: Any, arm_service: Any) -> None:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(0.2)
    port = sock.getsockname()[1]
    got: list[dict[str, Any]] = []
    done = threading.Event()

    def receive() -> None:
        while not done.is_set():
            try:
                data, _ = sock.recvfrom(65536)
            except TimeoutError:
                continue
            got.append(json.loads(data))

    th = threading.Thread(target=receive, daemon=True)
    th.start()
    try:
        b.tab(page, "Arm")
        panel = arm_service.studio.arm.panel
        box = b.control(page, "Robot address")
        box.click()
        box.press("Control+a")
        box.fill(f"127.0.0.1:{port}")
        box.press("Enter")
        b.wait_for(lambda: panel.address.value == f"127.0.0.1:{port}", timeout=30)
        rate = b.control(page, "Rate")
        rate.click()
        rate.press("Control+a")
        rate.fill("50")
        rate.press("Enter")
        b.wait_for(lambda: panel.rate.value == 50, timeout=30)
        b.click(b.button(page, "Stream to robot"))

        def count() -> int:
            import re

            m = re.search(r"Streaming: (\d+) datagrams sent", page.inner_text("body"))
            return int(m.group(1)) if m else 0

        first = b.wait_for(count, timeout=60)
        b.wait_for(lambda: count() > first + 5, timeout=30)  # it grows
        b.click(b.button(page, "Stop stream"))
        page.get_by_text("Stream cancelled", exact=False).first.wait_for(timeout=30_000)
        n_stopped = len(got)
        time.sleep(0.5)
        assert len(got) - n_stopped <= 2  # nothing more after the stop (one in flight)
    finally:
        done.set()
        th.join(timeout=2)
        sock.close()
    assert len(got) >= first
    model = load_sawyer()
    seqs = [g["seq"] for g in got]
    assert seqs == sorted(seqs) and seqs[0] == 0
    assert got[0]["names"] == [f"right_j{i}" for i in range(7)]
    q = np.array([g["q"] for g in got])
    assert model.within_limits(q).all()
    assert page.studio_errors == []


@pytest.mark.slow
def test_the_gesture_dropdown_shows_and_learns_another_gesture(
    page: Any, arm_service: Any, arm_api: httpx.Client
) -> None:
    sid = arm_service.studio.sid
    b.tab(page, "Arm")
    b.choose(page, "Gesture", "up")
    b.wait_for(lambda: b.control(page, "up_1/0 · vision").count() == 1, timeout=30)
    assert page.locator("label", has_text="right_1/0 · vision").count() == 0
    b.wait_for(
        lambda: arm_api.get(f"/api/sessions/{sid}").json()["params"]["arm"]["gesture"] == "up"
    )
    page.get_by_text("Learnt up from 3", exact=False).first.wait_for(timeout=60_000)
    learned = arm_api.get(f"/api/sessions/{sid}").json()["learned"]
    assert learned["gesture"] == "up" and not learned["stale"]
    # Time warp in the page: normalised time is learnt, and shown
    b.choose(page, "Time warp", "normalised time (start to end)")
    b.wait_for(
        lambda: (
            arm_api.get(f"/api/sessions/{sid}").json()["params"]["arm"]["time_warp"] == "normalised"
        )
    )
    b.wait_for(
        lambda: (
            (arm_api.get(f"/api/sessions/{sid}").json().get("learned") or {}).get("time_warp")
            == "normalised"
        ),
        timeout=30,
    )
    page.get_by_text("on normalised time", exact=False).first.wait_for(timeout=30_000)
    assert page.studio_errors == []
