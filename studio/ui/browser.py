"""Driving the studio in a real browser (playwright + Debian's chromium): tests and the bench.

Not used by the studio itself. ``playwright`` is a test dependency (the ``test`` extra); the
browser is ``/usr/bin/chromium`` (never ``playwright install``). The launch flags and the ways
to reach viser's controls are those of ``../shared/notes/viser.md`` §3.

The page's own test hooks (viser 1.1.1's client): ``window.__viserSceneTree.getState()`` (the
scene nodes with their props, e.g. a line's ``points`` as a Float32Array) and
``window.__viserTestpoints.uplots[uuid].chart`` (each uPlot; ``chart.data[0].length`` is its
number of points).
"""

from __future__ import annotations

import contextlib
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
]


def missing() -> str | None:
    """Why a real browser cannot run here, or None."""
    if not CHROMIUM.exists():
        return f"{CHROMIUM} is missing (Debian's chromium package; .ci/run installs it)"
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "the playwright package is missing (pip install -e '.[test]')"
    return None


@contextlib.contextmanager
def chromium(width: int = 1280, height: int = 800) -> Iterator[Any]:
    """A headless Chromium context with a fresh profile (playwright's BrowserContext)."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        ctx = p.chromium.launch_persistent_context(
            tempfile.mkdtemp(prefix="studio-chromium-"),
            executable_path=str(CHROMIUM),
            headless=True,
            args=CHROMIUM_ARGS,
            viewport={"width": width, "height": height},
        )
        ctx.set_default_timeout(30_000)
        try:
            yield ctx
        finally:
            ctx.close()


def open_studio(page: Any, url: str, *, timeout_ms: float = 40_000) -> None:
    """Load the studio and wait until it is connected and the learned path is drawn."""
    page.goto(url)
    page.wait_for_function(
        "() => !document.body.innerText.includes('Connecting...')", timeout=timeout_ms
    )
    page.wait_for_function(
        "() => !!window.__viserSceneTree?.getState?.()['/plan/path']", timeout=timeout_ms
    )
    close_toast(page)


def open_arm(page: Any, url: str, *, timeout_ms: float = 40_000) -> None:
    """Load the studio on an arm session and wait until the Arm mode shows the Sawyer."""
    page.goto(url)
    page.wait_for_function(
        "() => !document.body.innerText.includes('Connecting...')", timeout=timeout_ms
    )
    page.wait_for_function(
        """() => {
            const n = window.__viserSceneTree?.getState?.()['/arm'];
            return !!n && n.visibility !== false;
        }""",
        timeout=timeout_ms,
    )
    close_toast(page)


def watch_errors(page: Any) -> list[str]:
    """The page's console errors and uncaught exceptions from now on, as a list that grows
    (also kept as ``page.studio_errors``)."""
    errors: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(f"pageerror: {e}"))
    page.studio_errors = errors
    return errors


def screenshot(page: Any, path: Path) -> None:
    """A screenshot of the page as a person would see it: the software-rendering notice
    closed, no hover tooltip, no focus ring, a frame or two of SwiftShader drawn."""
    path.parent.mkdir(parents=True, exist_ok=True)
    close_toast(page, wait=False)
    page.mouse.move(5, 795)
    page.evaluate("() => document.activeElement && document.activeElement.blur()")
    page.wait_for_timeout(500)
    page.screenshot(path=str(path))


_SCREEN_POINT = """([name, x, y, z]) => {
  const node = window.__viserMutable.nodeRefFromName[name];
  node.updateMatrixWorld();
  const cam = window.__viserMutable.camera;
  cam.updateMatrixWorld();
  const mul = (M, a) => [0, 1, 2, 3].map(
    (r) => M[r] * a[0] + M[4 + r] * a[1] + M[8 + r] * a[2] + M[12 + r] * a[3]);
  const c = mul(cam.projectionMatrix.elements,
                mul(cam.matrixWorldInverse.elements, mul(node.matrixWorld.elements, [x, y, z, 1])));
  const rect = window.__viserMutable.canvas.getBoundingClientRect();
  return [rect.left + (c[0] / c[3] + 1) / 2 * rect.width,
          rect.top + (1 - c[1] / c[3]) / 2 * rect.height];
}"""


def screen_point(page: Any, name: str, xyz: tuple[float, float, float]) -> tuple[float, float]:
    """Where on the page (CSS px) the point ``xyz``, given in scene node ``name``'s frame, is
    drawn with this tab's camera (the node's world matrix, then view and projection)."""
    x, y = page.evaluate(_SCREEN_POINT, [name, *xyz])
    return float(x), float(y)


def node_pose(page: Any, name: str) -> tuple[list[float], list[float]] | None:
    """A scene node's pose (in its parent) as the page has it: (position (3,), wxyz (4,)), or
    None (``window.__viserMutable.nodePoseData``, where the client keeps the poses it got)."""
    return page.evaluate(
        """(name) => {
            const d = (window.__viserMutable?.nodePoseData || {})[name];
            return d ? [Array.from(d.position), Array.from(d.wxyz)] : null;
        }""",
        name,
    )


def close_toast(page: Any, *, wait: bool = True) -> None:
    """Close the "Software WebGL rendering detected" notice (it covers the scene).

    ``wait``: give it up to 2 s to appear (it comes once, just after the page connects).
    """
    note = page.locator(".mantine-Notification-root", has_text="Software WebGL")
    if wait:
        with contextlib.suppress(Exception):
            note.first.wait_for(timeout=2000)
    for i in range(note.count()):
        with contextlib.suppress(Exception):
            note.nth(i).locator("button").first.click(timeout=2000, force=True)


def tab(page: Any, name: str) -> None:
    click(page.get_by_role("tab", name=name))


def button(page: Any, name: str) -> Any:
    return page.get_by_role("button", name=name, exact=True)


def click(locator: Any) -> None:
    """A real mouse click on the element, without playwright's wait for a still frame.

    With software WebGL on a busy machine a frame can take a second; the "stable" check waits
    for two alike frames, which made a click take up to 20 s (measured).
    """
    locator.click(force=True)


def control(page: Any, label: str) -> Any:
    """The input element of the control labelled ``label``.

    That is the ``label[for]`` target; viser's text inputs do not carry that id, so for them
    the input in the label's row.
    """
    lab = page.locator("label").locator(f"xpath=self::*[normalize-space(.)='{label}']").first
    target = lab.get_attribute("for")
    by_id = page.locator(f'[id="{target}"]')
    if by_id.count():
        return by_id
    return lab.locator("xpath=ancestor::div[contains(@class, 'Flex-root')][1]").locator(
        "input:not([type='hidden']), textarea"
    )


def slider_thumb(page: Any, label: str) -> Any:
    return control(page, label).get_by_role("slider")


def slider_box(page: Any, label: str) -> Any:
    """The number box beside a slider."""
    root = control(page, label)
    return root.locator("xpath=ancestor::div[contains(@class, 'Flex-root')][1]").locator(
        "input:not([type='hidden'])"
    )


def slider_value(page: Any, label: str) -> float:
    return float(slider_thumb(page, label).get_attribute("aria-valuenow"))


def press(page: Any, label: str, key: str = "ArrowRight", times: int = 1) -> None:
    thumb = slider_thumb(page, label)
    thumb.focus()
    for _ in range(times):
        thumb.press(key)


def choose(page: Any, label: str, option: str, timeout: float = 30.0) -> None:
    """Pick ``option`` in the dropdown labelled ``label``; returns once the control shows it and
    the dropdown has gone.

    A forced click lands where the control is at that instant; while a panel above it folds or
    unfolds (Mantine animates the height) the control moves and the click can miss, leaving the
    dropdown shut (seen in CI: ``option "8x"`` never appeared), or land on a neighbouring
    option. So the whole pick is repeated until the control's input shows ``option``; a
    dropdown that did open but shows other options is shut with Escape first.
    """
    field = control(page, label)
    item = page.get_by_role("option", name=option, exact=True)
    deadline = time.monotonic() + timeout
    while True:
        field.scroll_into_view_if_needed(timeout=5000)
        click(field)
        with contextlib.suppress(Exception):
            item.first.wait_for(state="visible", timeout=3000)
        if item.count() and item.first.is_visible():
            click(item.first)
            # the dropdown fades out over what lies below it: a forced click there would land
            # on it
            with contextlib.suppress(Exception):
                page.get_by_role("listbox").first.wait_for(state="hidden", timeout=5000)
            with contextlib.suppress(AssertionError):
                wait_for(lambda: field.input_value() == option, timeout=2.0)
                return
        if time.monotonic() > deadline:
            raise AssertionError(
                f"{label!r} does not show {option!r} (it shows {field.input_value()!r})"
            )
        if page.get_by_role("listbox").count():  # opened, but showing other options
            page.keyboard.press("Escape")


def node_props(page: Any, name: str, prop: str) -> list[float] | None:
    """A scene node's property as a list (e.g. ``points`` of ``/plan/path``), or None."""
    return page.evaluate(
        """([name, prop]) => {
            const n = window.__viserSceneTree.getState()[name];
            if (!n) return null;
            const v = n.message.props[prop];
            return v == null ? null : Array.from(v);
        }""",
        [name, prop],
    )


def node_visible(page: Any, name: str) -> bool | None:
    return page.evaluate(
        """(name) => {
            const n = window.__viserSceneTree.getState()[name];
            return n ? n.effectiveVisibility !== false && n.visibility !== false : null;
        }""",
        name,
    )


def uplot_lengths(page: Any) -> dict[str, int]:
    """``{title: number of points}`` of every uPlot in the page."""
    return page.evaluate(
        """() => {
            const out = {};
            const ups = (window.__viserTestpoints || {}).uplots || {};
            for (const k of Object.keys(ups)) {
                const c = ups[k].chart;
                if (!c) continue;
                const title = (c.root.querySelector('.u-title') || {}).textContent || k;
                out[title] = c.data[0] ? c.data[0].length : 0;
            }
            return out;
        }"""
    )


def wait_for(fn: Any, timeout: float = 20.0, every: float = 0.05) -> Any:
    """Poll ``fn()`` until it is truthy; its value, or AssertionError after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    last = None
    while time.monotonic() < deadline:
        last = fn()
        if last:
            return last
        time.sleep(every)
    raise AssertionError(f"timed out after {timeout} s (last: {last!r})")
