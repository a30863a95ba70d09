"""Browser-studio benchmark (``studio bench --only ui``): input event to scene update, in a real
browser.

``studio serve`` runs in this process over the C-shape example (hub, API app, viser behind the
app's WebSocket proxy, as ``studio serve`` composes them) and headless Chromium (Debian's
``/usr/bin/chromium``, software WebGL, 1280×800) drives it with real input events:

* ``Stiffness`` dragged with the mouse on the example as it opens (``skill.n_components``
  "auto"): the thumb pressed and moved one slider step to the right per input from 100 (the
  step's width calibrated from one arrow key; at least 3 px); the new path of each step is the
  preview at the K the rule chose last (``Session.preview_learn``);
* ``GMM components`` dragged the same way, K (now set by hand) stepping over 3..6 and back, so
  every step refits the mixture;
* ``GMM components`` again with the arrow keys on the focused thumb;
* the goal: a mouse drag of the goal handle's x arrow, a few pixels per step;
* ``GMM components`` dragged with ``Shadows`` ticked (the studio's default is off);
* ``GMM components`` dragged with the canvas's pixel ratio held at 1 (viser lowers it to 0.75
  when frames come slowly; each row's note says the ratio it ended at);
* and so with the canvas antialiased as well (``?antialias=on``): the studio's page leaves
  multisampling out where WebGL is rendered in software, as here (each row's note says which);
* and the first row again (K back to "auto", from 105), with viser's own 250 ms of continuous
  frames after every change (``?settle=250``): in software WebGL the studio's page keeps 50 ms.

One step at a time (closed loop): the next input waits for the previous update. The browser
time is from the input event's own time stamp (``event.timeStamp``: ``keydown`` or
``pointermove``, taken in the page) to the start of the first animation frame that finds the
learned path's scene node (``/plan/path``) changed in the client's scene store, checked every
frame with ``requestAnimationFrame``. That callback runs before the render loop's within a
frame, so the frame that finds the change is the one after the frame that applied and drew it:
the time includes drawing the new path. The
server-side share is, for the same step, from the viser callback that received the change to the
scene update handed to viser and flushed (``studio.ui.app.Latency``): what the hub, the session's
worker (the refit) and the studio's threads add; the rest is the browser (event handling,
sending, decoding, React, drawing) and the WebSocket path through the API process's proxy.

Rows: ``ours_s`` is the browser p95, ``peer_s`` the server-side p95 (so "peer/ours" is the
server's share of the p95); medians in the note. Target p95 ≤ 150 ms.
"""

from __future__ import annotations

import contextlib
import math
import tempfile
import time
from typing import Any

import numpy as np

from studio.bench.table import BenchRow

TARGET = "≤ 150 ms p95"

_INSTRUMENT = """() => {
  if (window.__bench) return;
  const b = window.__bench = {inputs: [], scene: []};
  for (const ev of ['keydown', 'pointermove', 'pointerdown']) {
    document.addEventListener(ev, (e) => b.inputs.push([ev, e.timeStamp]), true);
  }
  // Every animation frame: has the learned path's node in the client's scene store changed?
  // (The store is what the frame draws from.) The frame's time is when it is drawn.
  const st = window.__viserSceneTree;
  const points = () => {
    const n = st.getState()['/plan/path'];
    return n && n.message.props.points;
  };
  let last = points();
  const frame = (t) => {
    const p = points();
    if (p !== last) {
      last = p;
      b.scene.push([t, performance.now()]);
    }
    requestAnimationFrame(frame);
  };
  requestAnimationFrame(frame);
}"""


def _open_learn(page: Any, url: str, query: str = "") -> None:
    """(Re)open the studio at ``url`` + ``query``, instrumented, on its Learn tab."""
    from studio.ui import browser as b

    b.open_studio(page, url.rstrip("/") + "/" + query)
    page.evaluate(_INSTRUMENT)
    b.tab(page, "Learn")
    time.sleep(0.5)


def _skipped(why: str) -> list[BenchRow]:
    return [
        BenchRow(
            "ui", "browser studio (input → scene)", math.nan, target=TARGET, note=f"skipped: {why}"
        )
    ]


def _wait_scene(page: Any, n: int, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if page.evaluate("() => window.__bench.scene.length") > n:
            return True
        time.sleep(0.003)
    return False


def _step(
    page: Any, studio: Any, name: str, act: Any, kinds: tuple[str, ...]
) -> tuple[float, float] | None:
    """One closed-loop step: ``act()``, then the browser and server latencies (s), or None."""
    n_scene = page.evaluate("() => window.__bench.scene.length")
    n_input = page.evaluate("() => window.__bench.inputs.length")
    n_server = len(studio.latencies)
    act()
    if not _wait_scene(page, n_scene, 5.0):
        return None
    time.sleep(0.02)
    inputs, scene = page.evaluate(
        "([a, b]) => [window.__bench.inputs.slice(a), window.__bench.scene.slice(b)]",
        [n_input, n_scene],
    )
    frame_at, _ = scene[0]
    stamps = [t for kind, t in inputs if kind in kinds and t <= frame_at]
    if not stamps:
        return None
    browser_s = (frame_at - stamps[-1]) / 1e3
    server = [x for x in list(studio.latencies)[n_server:] if x.name == name]
    server_s = server[-1].server_s if server else math.nan
    return browser_s, server_s


def _key_steps(
    page: Any, studio: Any, label: str, name: str, keys: list[str]
) -> list[tuple[float, float]]:
    """One :func:`_step` per key pressed on the slider ``label`` (parameter ``name``)."""
    from studio.ui import browser as b

    thumb = b.slider_thumb(page, label)
    thumb.focus()
    samples = []
    for key in keys:
        r = _step(page, studio, name, lambda key=key: thumb.press(key), ("keydown",))
        if r is not None:
            samples.append(r)
    return samples


def _drag_steps(
    page: Any, studio: Any, label: str, name: str, moves: list[int]
) -> list[tuple[float, float]]:
    """One :func:`_step` per mouse move while dragging the thumb of slider ``label``.

    Each move is one slider step along the track (``+1`` right, ``-1`` left), calibrated from
    the thumb's travel for one arrow key, so every move changes the value once. The pointer is
    pressed on the thumb's centre and released at the end.
    """
    from studio.ui import browser as b

    thumb = b.slider_thumb(page, label)

    def centre() -> np.ndarray:
        box = thumb.bounding_box()
        return np.array([box["x"] + box["width"] / 2, box["y"] + box["height"] / 2])

    # Calibrate: the thumb's travel for one step (the step's own update is waited for).
    thumb.focus()
    x0 = centre()
    _step(page, studio, name, lambda: thumb.press("ArrowRight"), ("keydown",))
    px = float(centre()[0] - x0[0])
    _step(page, studio, name, lambda: thumb.press("ArrowLeft"), ("keydown",))
    if not px > 0.0:
        return []
    px = max(px, 3.0)  # a fine slider (many steps per pixel): a few pixels, a few steps
    pos = centre()
    page.mouse.move(float(pos[0]), float(pos[1]))
    page.mouse.down()
    samples = []
    try:
        for sign in moves:
            pos = pos + np.array([sign * px, 0.0])
            r = _step(
                page,
                studio,
                name,
                lambda p=pos: page.mouse.move(float(p[0]), float(p[1])),
                ("pointermove",),
            )
            if r is not None:
                samples.append(r)
    finally:
        page.mouse.up()
    return samples


#: The canvas's pixel ratio (viser lowers it, to 0.75 at least, when frames come slowly),
#: whether its WebGL context multisamples (web_assets/studio_page.js: not in software WebGL) and
#: how long frames keep coming after a change (studio_page.js: 50 ms in software WebGL; None:
#: viser's own 250 ms).
_CANVAS = """() => {
  const c = window.__viserMutable.canvas;
  const gl = c.getContext('webgl2');
  return [c.width / Math.max(c.clientWidth, 1) / window.devicePixelRatio,
          gl ? gl.getContextAttributes().antialias : null,
          (window.__studioRenderer || {}).settleMs ?? null];
}"""


def _row(page: Any, what: str, samples: list[tuple[float, float]], note: str) -> BenchRow:
    """A row of browser latencies; the note says the canvas's pixel ratio at the row's end,
    whether it was antialiased and for how long frames came after a change."""
    with contextlib.suppress(Exception):
        ratio, aa, settle = page.evaluate(_CANVAS)
        aa_ = "on" if aa else "off"
        frames = "250 ms (viser's)" if settle is None else f"{settle:g} ms"
        note = (
            f"{note}; canvas pixel ratio {ratio:.3g} at the end, antialiasing {aa_}, "
            f"frames for {frames} after a change"
        )
    br = np.array([s[0] for s in samples])
    sv = np.array([s[1] for s in samples if math.isfinite(s[1])])
    p95 = float(np.percentile(br, 95)) if len(br) else math.nan
    s95 = float(np.percentile(sv, 95)) if len(sv) else None
    s50 = float(np.median(sv)) * 1e3 if len(sv) else math.nan
    return BenchRow(
        "ui",
        f"{what}: input event → new path drawn in the browser, p95 of {len(br)}",
        p95,
        peer="server side",
        peer_s=s95,
        target=TARGET,
        note=f"median {float(np.median(br)) * 1e3:.1f} ms (server {s50:.1f} ms); {note}",
    )


def run(*, quick: bool = False) -> list[BenchRow]:
    from studio.ui import browser as b

    why = b.missing()
    if why:
        return _skipped(why)
    from studio.hub import Hub
    from studio.serve import StudioService, open_session

    steps = 12 if quick else 40
    # K up three steps, down three, ...
    k_keys = ["ArrowRight" if (i // 3) % 2 == 0 else "ArrowLeft" for i in range(steps)]
    k_moves = [1 if key == "ArrowRight" else -1 for key in k_keys]
    rows: list[BenchRow] = []
    with tempfile.TemporaryDirectory(prefix="studio-bench-ui-") as store:
        hub = Hub(store)
        svc = None
        try:
            sid = open_session(hub, "c_shape")  # as it opens: skill.n_components "auto"
            hub.learn(sid).result()
            svc = StudioService(hub, sid, port=0, api_port=0).start()
            studio = svc.studio
            with b.chromium() as ctx:
                page = ctx.pages[0]
                _open_learn(page, svc.url)

                # Stiffness dragged on the example as it opens (K "auto"): each step's new path
                # is the preview at the K chosen last; the rule's own answer follows (and is
                # cancelled by the next step while the drag goes on).
                samples = _drag_steps(page, studio, "Stiffness", "skill.stiffness", [1] * steps)
                rows.append(
                    _row(
                        page,
                        "Stiffness, dragged, K auto",
                        samples,
                        "one slider step a move from 100, K auto as the example opens (the "
                        "preview at the K chosen last)",
                    )
                )

                # From here K is set by hand, stepping over 3..6.
                hub.patch_params(sid, {"skill.n_components": 3}).result()
                b.wait_for(lambda: b.slider_value(page, "GMM components") == 3)
                time.sleep(0.5)

                # GMM components dragged with the mouse: 3 → 6 → 3 → ..., one step per move.
                samples = _drag_steps(page, studio, "GMM components", "skill.n_components", k_moves)
                rows.append(_row(page, "GMM components, dragged", samples, "K stepping over 3..6"))

                # GMM components with the arrow keys on the focused thumb.
                samples = _key_steps(page, studio, "GMM components", "skill.n_components", k_keys)
                rows.append(
                    _row(page, "GMM components, arrow keys", samples, "K stepping over 3..6")
                )

                # The goal: drag its x arrow a few pixels per step.
                samples = []
                grab = b.screen_point(page, "/handles/goal", (0.3, 0.0, 0.0))
                ahead = b.screen_point(page, "/handles/goal", (0.5, 0.0, 0.0))
                d = np.array(ahead) - np.array(grab)
                d = d / max(float(np.hypot(*d)), 1e-9) * 5.0  # 5 px a step along the arrow
                page.mouse.move(*grab)
                page.mouse.down()
                pos = np.array(grab, dtype=float)
                for _ in range(steps):
                    time.sleep(0.06)  # past the scene's 50 ms drag throttle
                    pos = pos + d
                    r = _step(
                        page,
                        studio,
                        "plan.goal_xy",
                        lambda p=pos: page.mouse.move(float(p[0]), float(p[1])),
                        ("pointermove",),
                    )
                    if r is not None:
                        samples.append(r)
                page.mouse.up()
                rows.append(
                    _row(page, "goal drag", samples, "5 px a step along the handle's x arrow")
                )

                # The same K drags with `Shadows` ticked (off by default): how much of the
                # browser's share is software rendering (SwiftShader draws the key light's
                # three shadow cascades on the CPU every frame).
                studio.scene.set_shadows(True)
                time.sleep(1.0)
                b.tab(page, "Learn")
                samples = _drag_steps(page, studio, "GMM components", "skill.n_components", k_moves)
                rows.append(
                    _row(
                        page,
                        "GMM components, dragged, Shadows ticked",
                        samples,
                        "as the row `GMM components, dragged`, the key light casting shadows",
                    )
                )
                studio.scene.set_shadows(False)

                # The same K drags at full resolution: viser lowers the canvas's pixel ratio
                # (to 0.75 at least) when frames come slowly, which the rows above may have
                # had; its `fixedDpr` setting holds it at 1. Then with viser's own full
                # quality as well: the context antialiased (studio_page.js leaves
                # multisampling out in software WebGL unless asked).
                for query, what in (
                    ("?fixedDpr=1", "pixel ratio held at 1"),
                    ("?fixedDpr=1&antialias=on", "pixel ratio 1 and antialiased"),
                ):
                    _open_learn(page, svc.url, query)
                    samples = _drag_steps(
                        page, studio, "GMM components", "skill.n_components", k_moves
                    )
                    rows.append(
                        _row(
                            page,
                            f"GMM components, dragged, {what}",
                            samples,
                            f"as the row `GMM components, dragged`, the page opened with {query}",
                        )
                    )

                # The first row again with viser's own 250 ms of frames after every change
                # (studio_page.js keeps 50 ms in software WebGL): K back to "auto", the page
                # reopened with ?settle=250, Stiffness dragged over the same range from 105
                # (not 100: values the first row left in the pipeline's caches would not be
                # computed again).
                hub.patch_params(
                    sid, {"skill.n_components": "auto", "skill.stiffness": 105.0}
                ).result()
                hub.learn(sid).result()
                _open_learn(page, svc.url, "?settle=250")
                samples = _drag_steps(page, studio, "Stiffness", "skill.stiffness", [1] * steps)
                rows.append(
                    _row(
                        page,
                        "Stiffness, dragged, K auto, viser's 250 ms of frames",
                        samples,
                        "as the row `Stiffness, dragged, K auto`, the page opened with "
                        "?settle=250 (viser draws for 250 ms after every change)",
                    )
                )
        finally:
            if svc is not None:
                with contextlib.suppress(Exception):
                    svc.stop()
            hub.close()
    setup = "studio serve in-process, headless Chromium 1280×800 with SwiftShader WebGL"
    return [
        BenchRow(r.section, r.what, r.ours_s, r.peer, r.peer_s, r.target, f"{r.note}; {setup}")
        for r in rows
    ]
