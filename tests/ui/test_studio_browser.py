"""The browser studio end to end: ``studio serve`` on the c_shape example, driven in headless
Chromium (one server and one page for the whole module; the tests run in file order and each
leaves the session as the next expects).

Screenshots of each state go to ``docs/img/ui_*.png``.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest

from studio.ui import browser as b
from studio.ui.panels import TABS

ROOT = Path(__file__).resolve().parents[2]
IMG = ROOT / "docs" / "img"
REAL = ROOT / "sessions" / "real"
BVH = REAL / "pymo_AV_8Walk_Meredith_HVHA_Rep1.bvh.gz"
KINECTRON = REAL / "kinectron_kinect_v2_recorded_skeleton.json.gz"

pytestmark = pytest.mark.slow

#: tab -> labels of its inputs (label[for]) and its buttons.
CONTROLS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "Teach": (
        ("Shadows", "Name", "Example", "Recording", "Frame", "Replay speed", "Demonstrator"),
        (
            "Open example",
            "New",
            "Upload recording",
            "Upload session file",
            "Save",
            "Download",
            "Play",
            "Mark start",
            "Mark end",
            "Auto-segment",
            "Reset view",
        ),
    ),
    "Learn": (
        (
            "Method",
            "GMM components",
            "Stiffness",
            "Critical damping",
            "Damping",
            "Phase decay",
            "Basis functions",
        ),
        ("Auto",),
    ),
    "Drive": (
        ("Scenario", "Compensator", "Speed", "Offset start", "Playback speed"),
        ("Run tracking", "Stop"),
    ),
}
RUN_PLOTS = ("x error", "y error", "heading error", "speed", "steering", "control-step time")


def shot(page: Any, name: str) -> None:
    b.screenshot(page, IMG / f"ui_{name}.png")


@pytest.fixture(scope="module")
def page(browser: Any, service: Any) -> Any:
    pg = browser.pages[0] if browser.pages else browser.new_page()
    b.watch_errors(pg)
    b.open_studio(pg, service.url)
    return pg


def session(api: httpx.Client, service: Any) -> dict[str, Any]:
    r = api.get(f"/api/sessions/{service.studio.sid}")
    r.raise_for_status()
    return r.json()  # type: ignore[no-any-return]


def test_the_page_connects_with_no_console_errors(page: Any, service: Any) -> None:
    assert "Connected" in page.inner_text("body")
    page.wait_for_function("() => !!window.__viserSceneTree.getState()['/skeleton/joints']")
    page.wait_for_function("() => !!window.__viserSceneTree.getState()['/demos/selected']")
    assert page.studio_errors == []
    shot(page, "start")


def test_every_panel_and_labelled_control_exists(page: Any) -> None:
    for tab_name, panels in TABS.items():
        b.tab(page, tab_name)
        for panel in panels:
            assert page.get_by_text(panel, exact=True).first.is_visible(), panel
        inputs, buttons = CONTROLS[tab_name]
        for label in inputs:
            assert b.control(page, label).count() == 1, label
        for label in buttons:
            assert page.get_by_role("button", name=label, exact=True).count() == 1, label
    b.tab(page, "Teach")
    for i in range(5):
        assert b.control(page, f"c_shape/{i}").count() == 1
    b.tab(page, "Learn")
    assert "Model selection" in b.wait_for(lambda: b.uplot_lengths(page))
    b.tab(page, "Drive")
    titles = b.wait_for(
        lambda: set(b.uplot_lengths(page)) >= set(RUN_PLOTS) and b.uplot_lengths(page)
    )
    assert set(RUN_PLOTS) <= set(titles)
    b.tab(page, "Teach")
    b.click(page.get_by_text("Video", exact=True).first)  # folded by default
    page.get_by_text("No colour video for this recording", exact=False).wait_for()
    assert page.get_by_role("button", name="Upload video", exact=True).count() == 1
    assert page.get_by_role("img").count() >= 1
    b.click(page.get_by_text("Video", exact=True).first)


@pytest.fixture(scope="module")
def small(browser: Any) -> Any:
    """A second, small tab (a software-rendered page is slow to take input while it draws)."""
    pg = browser.new_page()
    pg.set_viewport_size({"width": 480, "height": 320})
    yield pg
    pg.close()


def test_two_tabs_stay_in_step_and_a_reconnecting_tab_gets_the_state(
    page: Any, small: Any, api: httpx.Client, service: Any
) -> None:
    other = small
    b.open_studio(other, service.url)
    page.bring_to_front()  # a background tab hardly paints: its input waits
    b.tab(page, "Teach")
    f0 = b.slider_value(page, "Frame")
    b.press(page, "Frame", "ArrowRight", times=3)
    b.wait_for(lambda: b.slider_value(other, "Frame") == f0 + 3, timeout=30)
    b.tab(page, "Learn")
    path0 = b.node_props(other, "/plan/path", "points")
    b.press(page, "GMM components", "ArrowLeft")
    b.wait_for(
        lambda: (
            (p := b.node_props(other, "/plan/path", "points")) != path0
            and p == b.node_props(page, "/plan/path", "points")
        ),
        timeout=30,
    )
    # Each tab has its own camera: orbiting one leaves the other where it was.
    cam = "() => window.__viserMutable.camera.position.toArray()"
    before = other.evaluate(cam)
    mine = page.evaluate(cam)
    box = page.locator("canvas").first.bounding_box()
    page.mouse.move(box["x"] + 300, box["y"] + 450)
    page.mouse.down()
    page.mouse.move(box["x"] + 420, box["y"] + 390, steps=3)
    page.mouse.up()
    b.wait_for(lambda: page.evaluate(cam) != mine, timeout=30)
    time.sleep(0.3)
    assert other.evaluate(cam) == before
    # The other tab reconnects (a reload is a new connection): it gets the current state.
    other.reload()
    b.open_studio(other, service.url)
    b.wait_for(
        lambda: (
            b.node_props(other, "/plan/path", "points")
            == b.node_props(page, "/plan/path", "points")
        ),
        timeout=30,
    )
    assert b.slider_value(other, "Frame") == f0 + 3
    page.bring_to_front()
    other.goto("about:blank")  # it draws no more
    service.studio.reset_camera()  # the first view again, for the screenshots that follow
    assert page.studio_errors == []


_CONTEXT_AA = (
    "() => window.__viserMutable.canvas.getContext('webgl2').getContextAttributes().antialias"
)


def test_software_webgl_draws_without_multisampling_unless_asked(
    page: Any, small: Any, service: Any
) -> None:
    """web_assets/studio_page.js: the 3D view's context has no 4× samples where WebGL is
    rendered in software (this headless Chromium: SwiftShader); ?antialias=on keeps them."""
    info = page.evaluate("() => window.__studioRenderer")
    assert "swiftshader" in info["renderer"].lower()
    assert info["antialias"] is False and page.evaluate(_CONTEXT_AA) is False
    b.open_studio(small, service.url + "?antialias=on")
    assert small.evaluate(_CONTEXT_AA) is True
    assert small.evaluate("() => window.__studioRenderer.antialias") is True
    # the renderer is still asked (it also decides the frames kept after a change)
    assert small.evaluate("() => window.__studioRenderer.software") is True
    b.wait_for(lambda: small.evaluate("() => window.__studioRenderer.settleMs") == 50)
    small.goto("about:blank")
    page.bring_to_front()


_BACKGROUND_QUAD = """() => {
    const m = window.__viserMutable;
    const quad = m.scene.children.find((c) => c.material === m.backgroundMaterial);
    return quad ? quad.visible : null;
}"""

#: After one render request (the page quiet for 0.5 s first): when each frame drawn within the
#: next second started, in ms from the request (R3F's frame counter, checked every animation
#: frame).
_FRAMES_AFTER_ONE_REQUEST = """async () => {
    const m = window.__viserMutable;
    const info = m.scene.__r3f.root.getState().gl.info.render;
    await new Promise((r) => setTimeout(r, 500));
    const times = [];
    let seen = info.frame;
    const t0 = performance.now();
    const watch = (t) => {
        if (info.frame !== seen) { seen = info.frame; times.push(t - t0); }
        if (performance.now() - t0 < 1000) requestAnimationFrame(watch);
    };
    m.requestRender();
    requestAnimationFrame(watch);
    await new Promise((r) => setTimeout(r, 1100));
    return times;
}"""


def _burst_ms(times: list[float]) -> float:
    """When the burst of frames after a request ended: the last frame before a 150 ms gap."""
    end = times[0]
    for t in times[1:]:
        if t - end > 150.0:
            break
        end = t
    return end


def test_software_webgl_draws_only_what_shows_and_stops_drawing_soon(
    page: Any, small: Any, service: Any
) -> None:
    """web_assets/studio_page.js: viser's background-image quad is drawn only with an image,
    and in software WebGL a render request keeps frames coming for 50 ms, not viser's 250 ms
    (?settle=MS chooses)."""
    import numpy as np

    b.wait_for(lambda: page.evaluate(_BACKGROUND_QUAD) is False)
    scene = service.studio.scene.server.scene
    scene.set_background_image(np.full((12, 16, 3), 90, np.uint8))
    b.wait_for(lambda: page.evaluate(_BACKGROUND_QUAD) is True)
    scene.set_background_image(None)
    b.wait_for(lambda: page.evaluate(_BACKGROUND_QUAD) is False)

    assert page.evaluate("() => window.__studioRenderer.settleMs") == 50
    assert page.evaluate("() => window.__viserMutable.requestRender.__studio") is True
    # At least the frame that applies a change and the one after it; then drawing stops soon
    # after 50 ms (a frame takes about 33 ms here). viser's 1 Hz heartbeat may fall just after
    # the burst and seem to lengthen it: the shortest of three tries.
    tries = [page.evaluate(_FRAMES_AFTER_ONE_REQUEST) for _ in range(3)]
    assert all(len(t) >= 2 for t in tries), tries
    assert min(_burst_ms(t) for t in tries) < 240.0, tries
    # viser's own window draws for 250 ms after the request whatever the load
    small.bring_to_front()  # a tab behind another draws no frames
    b.open_studio(small, service.url + "?settle=250")
    b.wait_for(lambda: small.evaluate("() => window.__studioRenderer.settleMs") == 250)
    times = small.evaluate(_FRAMES_AFTER_ONE_REQUEST)
    assert len(times) >= 2 and _burst_ms(times) >= 230.0, times
    small.goto("about:blank")
    page.bring_to_front()


def test_with_a_token_the_browser_opens_the_page_once_with_it(
    small: Any, browser: Any, ui_hub: Any
) -> None:
    from studio.serve import StudioService, open_session

    sid = open_session(ui_hub, "c_shape")
    with StudioService(ui_hub, sid, port=0, api_port=0, token="tok-3141") as svc:
        small.bring_to_front()
        r = small.goto(svc.url)
        assert r is not None and r.status == 401
        # Once with ?token=T: the cookie then carries the page's WebSocket too.
        b.open_studio(small, svc.url + "?token=tok-3141")
        assert "Connected" in small.inner_text("body")
        cookie = {c["name"]: c for c in browser.cookies(svc.url)}["studio_token"]
        assert cookie["httpOnly"] and cookie["sameSite"] == "Strict"
        small.goto("about:blank")


def test_gmm_components_changes_the_path_in_the_scene_and_the_api(
    page: Any, api: httpx.Client, service: Any
) -> None:
    b.tab(page, "Learn")
    before = session(api, service)
    k0 = int(b.slider_value(page, "GMM components"))
    assert k0 == before["learned"]["skill"]["n_components"]
    path0 = b.node_props(page, "/plan/path", "points")
    b.press(page, "GMM components", "ArrowRight")
    k1 = k0 + 1
    after = b.wait_for(
        lambda: (
            (s := session(api, service))["learned"]
            and s["params"]["skill"]["n_components"] == k1
            and s["learned"]["skill"]["n_components"] == k1
            and s
        )
    )
    assert after["learned"]["path"] != before["learned"]["path"]
    b.wait_for(lambda: b.node_props(page, "/plan/path", "points") != path0)
    page.wait_for_function(f"() => document.body.innerText.includes('K = {k1}, set by hand')")
    shot(page, "learning")


_SHADOW_LIGHTS = """() => {
    let n = 0;
    window.__viserMutable.scene.traverse((o) => { if (o.isLight && o.castShadow) n += 1; });
    return n;
}"""


def test_shadows_are_off_until_ticked(page: Any) -> None:
    assert page.evaluate(_SHADOW_LIGHTS) == 0
    b.click(b.control(page, "Shadows"))
    b.wait_for(lambda: page.evaluate(_SHADOW_LIGHTS) > 0)
    b.click(b.control(page, "Shadows"))
    b.wait_for(lambda: page.evaluate(_SHADOW_LIGHTS) == 0)


def test_arrow_keys_on_a_slider_step_it_and_leave_the_camera_alone(
    page: Any, api: httpx.Client, service: Any
) -> None:
    """viser's camera takes the arrow keys from the document unless an <input> has them; a
    slider thumb is a <div>, so without web_assets/studio_page.js a held arrow key both steps
    the slider and drives the camera."""
    b.tab(page, "Learn")
    k0 = int(b.slider_value(page, "GMM components"))
    camera = "() => window.__viserMutable.camera.position.toArray()"
    before = page.evaluate(camera)
    thumb = b.slider_thumb(page, "GMM components")
    thumb.focus()
    page.keyboard.down("ArrowRight")
    time.sleep(0.5)  # held: the camera would move every frame
    page.keyboard.up("ArrowRight")
    b.wait_for(lambda: session(api, service)["params"]["skill"]["n_components"] == k0 + 1)
    assert int(b.slider_value(page, "GMM components")) == k0 + 1
    np.testing.assert_allclose(page.evaluate(camera), before, atol=1e-9)
    thumb.press("ArrowLeft")
    b.wait_for(
        lambda: (
            (s := session(api, service))["learned"] and s["learned"]["skill"]["n_components"] == k0
        )
    )


def test_a_patch_from_the_api_moves_the_sliders(page: Any, api: httpx.Client, service: Any) -> None:
    b.tab(page, "Learn")
    sid = service.studio.sid
    path0 = b.node_props(page, "/plan/path", "points")
    r = api.patch(
        f"/api/sessions/{sid}/params", json={"skill.n_components": 7, "skill.stiffness": 250.0}
    )
    r.raise_for_status()
    b.wait_for(lambda: b.slider_value(page, "GMM components") == 7)
    b.wait_for(lambda: b.slider_value(page, "Stiffness") == 250)
    assert b.slider_box(page, "GMM components").input_value() == "7"
    b.wait_for(lambda: b.node_props(page, "/plan/path", "points") != path0)
    time.sleep(0.5)  # nothing is sent back: the values set from the event stay as patched
    s = session(api, service)
    assert s["params"]["skill"]["n_components"] == 7
    assert s["params"]["skill"]["stiffness"] == 250.0
    shot(page, "patched")
    api.patch(f"/api/sessions/{sid}/params", json={"skill.stiffness": 100.0}).raise_for_status()
    b.wait_for(lambda: b.slider_value(page, "Stiffness") == 100)


def test_toggling_a_demonstration(page: Any, api: httpx.Client, service: Any) -> None:
    b.tab(page, "Teach")
    box = b.control(page, "c_shape/2")
    assert box.is_checked()
    b.click(box)
    s = b.wait_for(
        lambda: (
            (s := session(api, service))["demos"]["excluded"] == ["c_shape/2"]
            and s["learned"]
            and "c_shape/2" not in s["learned"]["skill"]["demonstrations"]
            and s
        )
    )
    assert len(s["learned"]["skill"]["demonstrations"]) == 4
    b.wait_for(lambda: b.node_visible(page, "/demos/other"))
    assert not box.is_checked()
    shot(page, "demos")
    b.click(box)
    b.wait_for(lambda: session(api, service)["demos"]["excluded"] == [])
    b.wait_for(lambda: box.is_checked())


def test_scrubbing_the_frame_moves_the_skeleton(page: Any) -> None:
    b.tab(page, "Teach")
    joints0 = b.node_props(page, "/skeleton/joints", "points")
    box = b.slider_box(page, "Frame")
    b.click(box)
    box.press("Control+a")
    box.fill("400")
    box.press("Enter")
    page.wait_for_function("() => document.body.innerText.includes('frame 400 of')")
    joints1 = b.wait_for(
        lambda: (j := b.node_props(page, "/skeleton/joints", "points")) != joints0 and j
    )
    assert len(joints1) == len(joints0)
    cog = b.node_props(page, "/cog/marker", "position")
    b.press(page, "Frame", "ArrowRight", times=5)
    page.wait_for_function("() => document.body.innerText.includes('frame 405 of')")
    b.wait_for(lambda: b.node_props(page, "/skeleton/joints", "points") != joints1)
    shot(page, "frame")
    del cog
    # Play replays the recording (the Frame slider moves); Pause stops it.
    b.click(b.button(page, "Play"))
    b.button(page, "Pause").wait_for()
    b.wait_for(lambda: b.slider_value(page, "Frame") > 410)
    b.click(b.button(page, "Pause"))
    b.button(page, "Play").wait_for()
    stopped = b.slider_value(page, "Frame")
    time.sleep(0.4)
    assert b.slider_value(page, "Frame") == stopped


def test_the_video_panel_follows_the_frame(
    page: Any, api: httpx.Client, service: Any, tmp_path: Path
) -> None:
    import cv2
    import numpy as np

    path = tmp_path / "c_shape.avi"
    out = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (320, 240))
    for i in range(40):  # 4 s: a gradient that shifts with the frame
        img = np.zeros((240, 320, 3), np.uint8)
        img[:, :, 0] = np.linspace(0, 255, 320, dtype=np.uint8)[None, :]
        img[:, :, 1] = (i * 6) % 256
        out.write(img)
    out.release()
    sid = service.studio.sid
    with path.open("rb") as f:
        r = api.post(
            f"/api/sessions/{sid}/recordings/c_shape/video", files={"file": (path.name, f)}
        )
    assert r.status_code in (200, 201), r.text
    b.tab(page, "Teach")
    b.click(page.get_by_text("Video", exact=True).first)  # unfold
    box = b.slider_box(page, "Frame")
    b.click(box)
    box.press("Control+a")
    box.fill("45")
    box.press("Enter")
    page.wait_for_function("() => document.body.innerText.includes('Colour video at 1.50 s')")
    page.get_by_text("Colour video at 1.50 s").scroll_into_view_if_needed()
    shot(page, "video")
    b.click(page.get_by_text("Video", exact=True).first)  # fold again


def test_the_classic_dmp_and_its_basis_functions(
    page: Any, api: httpx.Client, service: Any
) -> None:
    b.tab(page, "Learn")
    bf = service.studio.panels.basis_functions
    assert bf.disabled
    path0 = b.node_props(page, "/plan/path", "points")
    b.choose(page, "Method", "classic DMP (basis functions)")
    b.wait_for(lambda: session(api, service)["params"]["skill"]["method"] == "dmp")
    b.wait_for(lambda: not bf.disabled)
    b.press(page, "Basis functions", "ArrowRight")
    b.wait_for(lambda: session(api, service)["params"]["skill"]["n_basis"] == 31)
    b.wait_for(
        lambda: (
            (s := session(api, service))["learned"]
            and s["learned"]["skill"]["method"] == "dmp"
            and not s["learned"]["stale"]
        )
    )
    b.wait_for(lambda: b.node_props(page, "/plan/path", "points") != path0)
    sid = service.studio.sid
    api.patch(
        f"/api/sessions/{sid}/params", json={"skill.method": "dmp_gmr", "skill.n_basis": 30}
    ).raise_for_status()
    b.wait_for(lambda: bf.disabled)


def test_the_mpc_horizons_and_weights_are_session_parameters(
    page: Any, api: httpx.Client, service: Any
) -> None:
    b.tab(page, "Drive")
    b.click(page.get_by_text("MPC", exact=True).first)  # unfold
    b.wait_for(lambda: b.control(page, "Prediction horizon").count() == 1)
    b.press(page, "Prediction horizon", "ArrowRight")
    b.wait_for(lambda: session(api, service)["params"]["run"]["horizon"] == 26)
    sid = service.studio.sid
    api.patch(f"/api/sessions/{sid}/params", json={"run.q_y": 1e6}).raise_for_status()
    b.wait_for(lambda: b.slider_value(page, "Lateral weight (log₁₀)") == 6)
    shot(page, "mpc")
    api.patch(
        f"/api/sessions/{sid}/params", json={"run.q_y": 2e5, "run.horizon": 25}
    ).raise_for_status()
    b.wait_for(lambda: b.slider_value(page, "Prediction horizon") == 25)
    b.click(page.get_by_text("MPC", exact=True).first)  # fold again


def test_run_tracking_fills_the_plots_then_stop(page: Any, api: httpx.Client, service: Any) -> None:
    b.tab(page, "Drive")
    b.choose(page, "Playback speed", "8x")
    b.click(b.button(page, "Run tracking"))
    # The whole run streams: the plots fill (every row shown) and the robot drives.
    done = b.wait_for(
        lambda: (
            (s := session(api, service))["job"] and s["job"]["status"] == "done" and s["run"] and s
        ),
        timeout=60,
    )
    rows = done["run"]["samples"]
    lengths = b.wait_for(
        lambda: (n := b.uplot_lengths(page)) and all(n.get(t) == rows for t in RUN_PLOTS) and n,
        timeout=30,
    )
    assert all(lengths[t] == rows for t in RUN_PLOTS)
    assert b.node_visible(page, "/robot/base")
    b.wait_for(
        lambda: (
            "Last run **done**" in service.studio.panels.run_status.content
            or "Last run done" in page.inner_text("body")
        )
    )
    page.get_by_text("heading error", exact=True).first.scroll_into_view_if_needed()
    shot(page, "tracking")
    # A second run at 1x: it streams, then Stop cancels it at once and the plots stop.
    b.choose(page, "Playback speed", "1x")
    api.patch(f"/api/sessions/{service.studio.sid}/params", json={"run.seed": 1}).raise_for_status()
    b.click(b.button(page, "Run tracking"))
    b.wait_for(lambda: 20 < b.uplot_lengths(page).get("x error", 0) < rows, timeout=30)
    job = session(api, service)["job"]
    running = job["status"] in ("queued", "running")
    b.click(b.button(page, "Stop"))
    final = b.wait_for(
        lambda: (
            (j := api.get(f"/api/jobs/{job['id']}").json())["status"] not in ("queued", "running")
            and j
        )
    )
    # The simulation runs faster than the 1x playback, so it may just have finished between
    # the look and the click; either way Stop must end the playback (checked below).
    assert final["status"] in ("cancelled", "done"), final
    if running and final["status"] == "cancelled":  # stopped mid-simulation: no result
        assert final.get("result") is None, final
    b.wait_for(lambda: service.studio.run_stream.job is None)  # the click has landed
    time.sleep(0.3)
    plot = service.studio.panels.plots["x error"]
    n = len(plot.data[0])  # what the server shows: the page catches up with it, then stays
    b.wait_for(lambda: b.uplot_lengths(page)["x error"] == n, timeout=30)
    time.sleep(0.8)
    assert len(plot.data[0]) == n < rows
    assert b.uplot_lengths(page)["x error"] == n


def test_the_papers_bounds_on_the_error_plots(page: Any, service: Any) -> None:
    b.tab(page, "Drive")
    assert service.studio.run_stream.n > 0  # the run of the test before is shown

    def bound(title: str) -> float | None:
        return page.evaluate(
            """(title) => {
                const ups = (window.__viserTestpoints || {}).uplots || {};
                for (const k of Object.keys(ups)) {
                    const c = ups[k].chart;
                    const t = c && (c.root.querySelector('.u-title') || {}).textContent;
                    const ok = (v) => v != null && !Number.isNaN(v);
                    if (t === title && c.data[2] && c.series[2].show) {
                        return c.data[2].find(ok) ?? null;
                    }
                }
                return null;
            }""",
            title,
        )

    def y_range(title: str) -> list[float] | None:
        return page.evaluate(
            """(title) => {
                const ups = (window.__viserTestpoints || {}).uplots || {};
                for (const k of Object.keys(ups)) {
                    const c = ups[k].chart;
                    const t = c && (c.root.querySelector('.u-title') || {}).textContent;
                    if (t === title) return [c.scales.y.min, c.scales.y.max];
                }
                return null;
            }""",
            title,
        )

    assert bound("x error") is None  # off by default
    # ... and the error plots are drawn: their y range is finite (a hidden series of NaN made
    # it NaN, and the plots stayed empty)
    for title in ("x error", "y error", "heading error"):
        lo, hi = y_range(title) or (None, None)
        assert lo is not None and hi is not None and lo < hi, (title, lo, hi)
    b.choose(page, "Paper bounds", "C-shape (Fig. 5: ±6 cm, ±2°)")
    b.wait_for(lambda: bound("x error") == 6.0 and bound("heading error") == 2.0)
    page.get_by_text("heading error", exact=True).first.scroll_into_view_if_needed()
    shot(page, "bounds")
    b.choose(page, "Paper bounds", "off")
    b.wait_for(lambda: bound("x error") is None)


def test_uploading_real_recordings(page: Any, api: httpx.Client, service: Any) -> None:
    b.tab(page, "Teach")
    old = service.studio.sid
    b.click(b.button(page, "New"))  # an empty session, in every tab
    b.wait_for(lambda: service.studio.sid != old)
    b.wait_for(lambda: b.control(page, "Name").input_value() == "untitled")
    upload = page.locator("input[type=file]").first  # Upload recording's (Session panel order)
    upload.set_input_files(str(BVH))
    walk = "pymo_AV_8Walk_Meredith_HVHA_Rep1/0"
    b.wait_for(lambda: b.control(page, walk).count() == 1, timeout=60)
    page.wait_for_function(
        "(w) => document.body.innerText.includes('1 demonstration(s): ' + w)", arg=walk
    )
    # One demonstration: auto takes the smallest K that reproduces it.
    b.wait_for(
        lambda: (
            (session(api, service).get("learned") or {}).get("skill", {}).get("demonstrations")
            == [walk]
        ),
        timeout=60,
    )
    # Nothing selected cannot be learnt: the failure is a notification, not a dead page.
    sid = service.studio.sid
    api.put(f"/api/sessions/{sid}/demos", json={"selected": []}).raise_for_status()
    page.get_by_text("Learning failed", exact=True).first.wait_for(timeout=60_000)
    assert "demonstration" in page.inner_text("body")
    api.put(f"/api/sessions/{sid}/demos", json={"selected": [walk]}).raise_for_status()
    b.wait_for(lambda: not session(api, service)["learned"]["stale"], timeout=60)
    upload.set_input_files(str(KINECTRON))
    rid = "kinectron_kinect_v2_recorded_skeleton"
    page.wait_for_function(
        "(rid) => document.body.innerText.includes(rid + ': no demonstration.')",
        arg=rid,
        timeout=60_000,
    )
    assert rid not in [d["recording"] for d in session(api, service)["demos"]["demos"]]
    text = page.inner_text("body")
    assert "no demonstration found: no walk between standing or turning phases" in text
    b.button(page, "Auto-segment").scroll_into_view_if_needed()  # the Demos panel in view
    shot(page, "upload")
    assert page.studio_errors == []
