"""The browser studio: the panels and the 3-D scene of one session on a viser server.

:class:`Studio` builds the GUI (``studio.ui.panels``) and the scene (``studio.ui.scene``) on a
:class:`viser.ViserServer` for one :class:`~studio.hub.Hub` and one of its sessions, and keeps
them in step with the hub's events. It holds no session state of its own: every change an
operator makes is a request to the hub (the same one the REST API uses), and what the page
shows comes back from the hub's events, so a ``PATCH`` from a script moves the sliders in every
open tab and a slider moved in the page shows in ``GET /api/sessions/{id}`` at once.

Threads (viser runs callbacks concurrently and out of order, in a thread pool):

* **viser callbacks** do nothing but record what the operator touched: a parameter's name for
  the patch sender, or an action for the UI thread. They ignore updates that Python made
  (``event.client is None``): a value set from a hub event never sends a patch back.
* **the patch sender** (one thread) sends what was touched as one ``hub.patch_params`` (or
  ``hub.set_demos``), reading each control's value when it sends, so the latest value wins; one
  request in flight at a time, later touches merge into the next one. While a name is in
  flight, hub events do not move its control (no jumping back mid-drag); when it lands, the
  control is set from the hub's state.
* **the UI thread** (one) applies hub events, the results of reads on the session's worker
  (``hub.call`` with the functions of ``studio.ui.views``) and operator actions, in order, and
  draws the scene and panels each round inside one ``server.atomic()``. It also runs the
  playback clocks (recording replay, the streamed run) at 30 Hz while something plays.
* **the action thread** (one) runs session-level requests that may take a moment: uploads,
  opening an example, importing a session file, downloads.

Errors (a refused value, a bad upload, a failed learning or run) become notifications
(``client.add_notification``), to the tab that caused them or, for the session's own events, to
every tab. Nothing raised reaches viser.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import queue
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np
import viser

from studio.errors import StudioError
from studio.hub import ConflictError, Hub, NotFoundError, Subscription
from studio.ui import plots, views
from studio.ui.panels import (
    AUTO_BODY,
    Panels,
    build_panels,
    clamp,
    from_slider,
    method_value,
    placeholder_image,
    speed_factor,
    to_slider,
)
from studio.ui.playback import PlayClock, RunStream, frame_at
from studio.ui.scene import StudioScene

log = logging.getLogger("studio.ui")

#: UI ticks per second while a recording or a run plays.
TICK_HZ = 30.0
#: Seconds without a new learned result before the model-selection curves are refreshed: they
#: take the session's worker for about 0.4 s (C-shape), which must not hold up a drag.
SELECTION_DELAY_S = 3.0
#: Parameters whose change re-reads the recordings and demonstrations shown.
_DEMO_NAMESPACES = ("recording.", "floor.", "demos.")

#: control -> parameter it edits.
PARAM_CONTROLS: dict[str, str] = {
    "n_components": "skill.n_components",
    "stiffness": "skill.stiffness",
    "damping": "skill.damping",
    "phase_decay": "skill.phase_decay",
    "basis_functions": "skill.n_basis",
    "method": "skill.method",
    "scenario": "run.scenario",
    "compensator": "run.compensator",
    "speed": "plan.speed_m_s",
    "offset_start": "run.offset_start",
    "demonstrator": "recording.body",
}


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())[:500] or type(exc).__name__


def _param(params: dict[str, Any], name: str) -> Any:
    ns, _, field = name.partition(".")
    return params.get(ns, {}).get(field)


@dataclass
class Latency:
    """One operator change traced to the scene: server-side times (``time.perf_counter``)."""

    name: str
    value: Any
    t_input: float  # the viser callback ran (the browser's message arrived)
    t_scene: float  # the scene update was handed to viser (and flushed)

    @property
    def server_s(self) -> float:
        return self.t_scene - self.t_input


class _Sender:
    """The patch sender: latest value wins, one request in flight (module docstring)."""

    def __init__(self, studio: Studio) -> None:
        self.studio = studio
        self.cv = threading.Condition()
        # key -> (getter of the value (or of the request), client to tell about errors)
        self.pending: dict[str, tuple[Callable[[], Any], Any]] = {}
        self.inflight: set[str] = set()
        self.closed = False
        self.thread = threading.Thread(target=self._loop, name="studio-ui-sender", daemon=True)
        self.thread.start()

    def mark(self, key: str, getter: Callable[[], Any], client: Any = None) -> None:
        with self.cv:
            self.pending[key] = (getter, client)
            self.cv.notify()

    def busy(self, key: str) -> bool:
        with self.cv:
            return key in self.pending or key in self.inflight

    def close(self) -> None:
        with self.cv:
            self.closed = True
            self.cv.notify()

    def _loop(self) -> None:
        while True:
            with self.cv:
                while not self.pending and not self.closed:
                    self.cv.wait()
                if self.closed:
                    return
                batch, self.pending = self.pending, {}
                self.inflight = set(batch)
            try:
                self._send(batch)
            except Exception:  # never let the sender die
                log.exception("studio: sending a change failed")
            finally:
                with self.cv:
                    self.inflight = set()
                self.studio.post(lambda names=tuple(batch): self.studio._sync_controls(names))

    def _send(self, batch: dict[str, tuple[Callable[[], Any], Any]]) -> None:
        st = self.studio
        sid = st.sid
        patch: dict[str, Any] = {}
        client = None
        futures: list[tuple[Future[Any], Any]] = []
        for key, (getter, who) in batch.items():
            client = who or client
            if key.startswith("@"):  # an action: the getter makes the request
                try:
                    futures.append((getter(), who))
                except StudioError as exc:
                    st.notify_error("Not changed", exc, who)
                continue
            patch[key] = getter()
        if patch:
            try:
                current = st.hub.part(sid, "params")
                patch = {k: v for k, v in patch.items() if _param(current, k) != v}
                if patch:
                    futures.append((st.hub.patch_params(sid, patch), client))
            except StudioError as exc:
                st.notify_error("Not changed", exc, client)
        for fut, who in futures:
            try:
                fut.result(timeout=120.0)
            except StudioError as exc:
                st.notify_error("Not changed", exc, who)
            except Exception as exc:
                st.notify_error("Not changed", exc, who)


class _VideoFrames:
    """Decodes the video frame shown (one thread, latest request wins; ``hub.video_image``)."""

    #: Widest frame sent to the page, pixels.
    MAX_WIDTH = 640

    def __init__(self, studio: Studio) -> None:
        self.studio = studio
        self.cv = threading.Condition()
        self.want: tuple[str, str, float] | None = None
        self.shown: tuple[str, str, float] | None = None
        self.closed = False
        self.thread = threading.Thread(target=self._loop, name="studio-ui-video", daemon=True)
        self.thread.start()

    def request(self, sid: str, rid: str, t: float) -> None:
        with self.cv:
            if (sid, rid, t) not in (self.want, self.shown):
                self.want = (sid, rid, t)
                self.cv.notify()

    def close(self) -> None:
        with self.cv:
            self.closed = True
            self.cv.notify()

    def _loop(self) -> None:
        st = self.studio
        while True:
            with self.cv:
                while self.want is None and not self.closed:
                    self.cv.wait()
                if self.closed:
                    return
                want, self.want = self.want, None
            assert want is not None
            sid, rid, t = want
            try:
                img = st.hub.video_image(sid, rid, t, max_width=self.MAX_WIDTH)
                note = f"Colour video at {t:.2f} s"
            except StudioError as exc:
                img, note = None, f"No video frame at {t:.2f} s: {_one_line(exc)}"
            except Exception as exc:
                log.exception("studio: decoding the video failed")
                img, note = None, f"The video could not be decoded: {_one_line(exc)}"
            with self.cv:
                self.shown = want

            def show(img: Any = img, note: str = note, want: tuple[str, str, float] = want) -> None:
                st._video_shown(want, img, note)

            st.post(show)


class Studio:
    """The browser studio of one hub on one viser server (module docstring).

    Parameters
    ----------
    hub
        The hub the REST API uses too; the studio never closes it.
    session_id
        The session shown first (the Session panel can open others).
    server
        The viser server (shared by every browser tab: all tabs show the same session).
    """

    def __init__(self, hub: Hub, session_id: str, server: viser.ViserServer) -> None:
        from studio.examples import example_names

        self.hub = hub
        self.server = server
        self.sid = session_id
        hub.open(session_id)  # an unknown id fails here, before anything is built
        server.gui.configure_theme(control_width="large", show_share_button=False)
        server.gui.main_panel.dock_right()
        self.scene = StudioScene(server)
        self.panels: Panels = build_panels(server, tuple(example_names()))
        self.latencies: deque[Latency] = deque(maxlen=2000)
        self._trace: dict[str, tuple[Any, float]] = {}
        self._inbox: queue.SimpleQueue[tuple[str, Any]] = queue.SimpleQueue()
        self._closed = threading.Event()
        self._actions = ThreadPoolExecutor(max_workers=1, thread_name_prefix="studio-ui-action")
        # -- the UI thread's state (touched by it alone) -----------------------------------------
        self.state: dict[str, Any] = {}
        self.params: dict[str, Any] = {}
        self.rid: str | None = None
        self.rec_views: dict[str, views.RecordingView] = {}
        self.rec_clock = PlayClock()
        self.run_stream = RunStream()
        self.learned: dict[str, Any] | None = None
        self.demos: views.DemosView | None = None
        self.mark_start_s: dict[str, float] = {}
        self._dirty: set[str] = set()
        self._reads: dict[str, int] = {}
        self._sel_key: str | None = None
        self._sel_due: float | None = None
        self._last_plot = 0.0
        self._run_drawn = -1
        self._plots_drawn = -1
        self._stopped_jobs: set[str] = set()
        self._video = hasattr(hub, "video_image")
        self._video_frames = _VideoFrames(self)
        self._handles_moved = 0.0
        self._framed = False
        self._reframe_clients = False
        self._sensor_framed = False
        self._sub: Subscription | None = None
        self._sender = _Sender(self)
        self._wire()
        from studio.ui.arm import ArmMode

        self.arm = ArmMode(self)  # the Arm mode (arm sessions): its panels, scene and wiring
        self._subscribe(session_id)
        self._thread = threading.Thread(target=self._loop, name="studio-ui", daemon=True)
        self._thread.start()

    # -- lifetime -------------------------------------------------------------------------------

    def close(self) -> None:
        """Stop the studio's threads and its subscription (the hub and server stay)."""
        if self._closed.is_set():
            return
        self._closed.set()
        self._inbox.put(("stop", None))
        self._sender.close()
        self._video_frames.close()
        if self._sub is not None:
            self._sub.close()
        self._thread.join(timeout=5.0)
        self._actions.shutdown(wait=False, cancel_futures=True)

    def post(self, fn: Callable[[], Any]) -> None:
        """Run ``fn`` on the UI thread."""
        self._inbox.put(("call", fn))

    def _subscribe(self, sid: str) -> None:
        old = self._sub
        self.sid = sid
        sub = self.hub.subscribe(sid, maxsize=5000)
        self._sub = sub
        if old is not None:
            old.close()

        def forward() -> None:
            for event in sub:
                self._inbox.put(("hub", event))

        threading.Thread(target=forward, name=f"studio-ui-events-{sid}", daemon=True).start()

    # -- notifications --------------------------------------------------------------------------

    def notify_error(self, title: str, exc: BaseException | str, client: Any = None) -> None:
        """A red notification to ``client`` (None: every tab)."""
        body = exc if isinstance(exc, str) else _one_line(exc)
        if not isinstance(exc, (str, StudioError)):
            log.exception("studio: %s", title, exc_info=exc)
        self.notify(title, body, client, color="red")

    def notify(self, title: str, body: str, client: Any = None, *, color: str = "blue") -> None:
        targets = [client] if client is not None else list(self.server.get_clients().values())
        for c in targets:
            with contextlib.suppress(Exception):  # a tab that has just gone
                c.add_notification(title, body, color=color, auto_close_seconds=8.0)

    # -- callbacks (viser's threads: record, never compute) -------------------------------------

    def _wire(self) -> None:
        p = self.panels
        for attr, name in PARAM_CONTROLS.items():
            self._on_param(getattr(p, attr), name)
        for name, handle in p.mpc.items():
            self._on_param(handle, name)
        p.critical.on_update(self._from_browser(self._critical_changed))
        p.reset_view.on_click(self._from_browser(lambda e: self.reset_camera(e.client)))
        p.shadows.on_update(
            self._from_browser(lambda e: self.post(lambda: self.scene.set_shadows(p.shadows.value)))
        )
        p.auto_k.on_click(
            self._from_browser(
                lambda e: self._touch("skill.n_components", lambda: "auto", e.client)
            )
        )
        p.frame.on_update(self._from_browser(lambda e: self.post(self._scrubbed)))
        p.play.on_click(self._from_browser(lambda e: self.post(self._play)))
        p.pause.on_click(self._from_browser(lambda e: self.post(self._pause)))
        p.replay_speed.on_update(self._from_browser(lambda e: self.post(self._replay_speed)))
        p.recording.on_update(self._from_browser(lambda e: self.post(self._recording_chosen)))
        p.playback_speed.on_update(self._from_browser(lambda e: self.post(self._playback_speed)))
        p.paper_bounds.on_update(self._from_browser(lambda e: self.post(self._redraw_plots)))
        p.run.on_click(self._from_browser(lambda e: self._act(self._start_run, e.client)))
        p.stop.on_click(self._from_browser(lambda e: self._act(self._stop_run, e.client)))
        p.mark_start.on_click(self._from_browser(lambda e: self.post(lambda: self._mark(e, 0))))
        p.mark_end.on_click(self._from_browser(lambda e: self.post(lambda: self._mark(e, 1))))
        p.auto_segment.on_click(self._from_browser(lambda e: self.post(lambda: self._mark(e, 2))))
        p.open_example.on_click(self._from_browser(lambda e: self._act(self._open_example, e)))
        p.new_session.on_click(self._from_browser(lambda e: self._act(self._new_session, e)))
        p.save.on_click(self._from_browser(lambda e: self._act(self._save, e)))
        p.download.on_click(self._from_browser(lambda e: self._act(self._download, e)))
        p.session_name.on_update(self._from_browser(lambda e: self._act(self._rename, e)))
        for handle, fn in (
            (p.upload_recording, self._upload),
            (p.upload_session, self._import),
            (p.upload_video, self._upload_video),
        ):
            handle.on_upload(self._from_browser(lambda e, fn=fn: self._uploaded(fn, e)))

    def _from_browser(self, fn: Callable[[Any], Any]) -> Callable[[Any], None]:
        """A callback that ignores updates made from Python (no feedback) and never raises."""

        def cb(event: Any) -> None:
            if event.client is None or self._closed.is_set():
                return
            try:
                fn(event)
            except Exception as exc:
                self.notify_error("Something went wrong", exc, event.client)

        return cb

    def _on_param(self, handle: Any, name: str) -> None:
        def value() -> Any:
            v = handle.value
            if name == "skill.method":
                return method_value(v)
            if name == "recording.body":
                return None if v == AUTO_BODY else v
            if name in ("skill.n_components", "skill.n_basis"):
                return int(v)
            if name == "skill.damping" and self.panels.critical.value:
                return None
            if name in self.panels.mpc:
                spec = self.panels.specs[name]
                return int(v) if "horizon" in name else from_slider(spec, v)
            return float(v) if isinstance(v, float) else v

        handle.on_update(self._from_browser(lambda e: self._touch(name, value, e.client)))

    def _touch(self, name: str, getter: Callable[[], Any], client: Any) -> None:
        self._trace[name] = (getter(), time.perf_counter())
        self._sender.mark(name, getter, client)

    def _critical_changed(self, event: Any) -> None:
        p = self.panels
        critical = bool(p.critical.value)
        p.damping.disabled = critical
        self._touch(
            "skill.damping", lambda: None if critical else float(p.damping.value), event.client
        )

    def _handle_moved(self, name: str, xy: Any) -> None:
        """The scene's start/goal handle was dragged (viser's thread): patch plan.*_xy."""
        key = {"start": "plan.start_xy", "goal": "plan.goal_xy"}.get(str(name), str(name))
        if key not in ("plan.start_xy", "plan.goal_xy"):
            return
        point = [round(float(xy[0]), 4), round(float(xy[1]), 4)]
        self._handles_moved = time.monotonic()
        self._touch(key, lambda: point, None)

    def _uploaded(self, fn: Callable[[Any, Any], Any], event: Any) -> None:
        f = event.target.value  # taken now: a later upload replaces the handle's value
        self._act(lambda ev: fn(ev, f), event)

    def _act(self, fn: Callable[[Any], Any], event_or_client: Any) -> None:
        client = getattr(event_or_client, "client", event_or_client)

        def run() -> None:
            try:
                fn(event_or_client)
            except StudioError as exc:
                self.notify_error("Not done", exc, client)
            except Exception as exc:
                self.notify_error("Something went wrong", exc, client)

        self._actions.submit(run)

    # -- actions (the action thread) ------------------------------------------------------------

    def _start_run(self, client: Any) -> None:
        self.hub.track(self.sid)

    def _stop_run(self, client: Any) -> None:
        """Stop: the display freezes at once, and the session's queued or running job ends."""
        jobs = set()
        if self.run_stream.job is not None and not self.run_stream.finished:
            jobs.add(self.run_stream.job)
        with contextlib.suppress(StudioError):
            job = self.hub.part(self.sid, "job")
            if job and job["status"] in ("queued", "running"):
                jobs.add(job["id"])
        self.post(lambda: self._stopped(jobs))
        for jid in jobs:
            with contextlib.suppress(ConflictError, NotFoundError):
                self.hub.cancel_job(jid)

    def _open_example(self, event: Any) -> None:
        view = self.hub.create_session(example=str(self.panels.example.value))
        self.post(lambda: self._switch(view["id"]))

    def _after_deletion(self, gone: str) -> None:
        """Show the store's most recently modified other session, else a new empty one."""
        others = [s for s in self.hub.list_sessions() if s["id"] != gone]
        if others:
            sid = str(max(others, key=lambda s: (s["modified"] or "", s["id"]))["id"])
        else:
            sid = str(self.hub.create_session()["id"])
        self.post(lambda: self._switch(sid))

    def _new_session(self, event: Any) -> None:
        view = self.hub.create_session()
        self.post(lambda: self._switch(view["id"]))

    def _import(self, event: Any, f: Any) -> None:
        view = self.hub.import_session(bytes(f.content), f.name or "upload.zip")
        self.post(lambda: self._switch(view["id"]))
        self.notify("Session opened", f"{f.name}: {view['name']}", event.client, color="green")

    def _upload(self, event: Any, f: Any) -> None:
        """A recording or table uploaded in the page (``f``: viser's UploadedFile)."""
        out = self.hub.add_recording(self.sid, f.name or "upload", bytes(f.content)).result()
        rid = out["recording"]["id"]
        demos = [d for d in out["demos"]["demos"] if d["recording"] == rid]
        errors = out["demos"].get("errors")
        reason = errors.get(rid) if isinstance(errors, dict) else None
        if not demos and reason is None:
            reason = self.hub.call(self.sid, lambda s: views.demos_view(s).errors.get(rid)).result()
        if demos:
            body = f"{len(demos)} demonstration(s): " + ", ".join(d["id"] for d in demos)
            self.notify(f"Added {rid}", body, event.client, color="green")
        else:
            self.notify(
                f"Added {rid}: no demonstration",
                reason or "none found",
                event.client,
                color="yellow",
            )
        self.post(lambda: self._choose_recording(rid))

    def _upload_video(self, event: Any, f: Any) -> None:
        rid = self.rid
        if rid is None:
            raise ConflictError("no recording to add a video to: upload a recording first")
        if not self._video:
            raise ConflictError("colour video is not available in this version of the hub")
        view = self.hub.add_video(self.sid, rid, f.name or "upload", bytes(f.content)).result()
        info = view.get("video") or view
        self.notify(
            f"Video of {rid}",
            f"{f.name}: {info.get('n_frames', '?')} frames at {info.get('fps', '?')} fps",
            event.client,
            color="green",
        )

    def _save(self, event: Any) -> None:
        ok = self.hub.flush(timeout=30.0)
        where = self.hub.store_dir / f"{self.sid}.zip"
        if ok:
            self.notify("Saved", str(where), event.client, color="green")
        else:
            self.notify_error("Not saved yet", f"{where}: still writing", event.client)

    def _download(self, event: Any) -> None:
        data = self.hub.session_file(self.sid)
        name = "".join(c if c.isalnum() or c in "._-" else "_" for c in self.state.get("name", ""))
        event.client.send_file_download(f"{name.strip('._-') or 'session'}.zip", data)

    def _rename(self, event: Any) -> None:
        name = str(self.panels.session_name.value)
        if name.strip() and name.strip() != self.state.get("name"):
            self.hub.rename(self.sid, name).result()

    # -- the UI thread --------------------------------------------------------------------------

    def _loop(self) -> None:
        while not self._closed.is_set():
            timeout = 1.0 / TICK_HZ if self._ticking() else 0.25
            items: list[tuple[str, Any]] = []
            try:
                items.append(self._inbox.get(timeout=timeout))
                while True:
                    items.append(self._inbox.get_nowait())
            except queue.Empty:
                pass
            for kind, item in items:
                if kind == "stop":
                    return
                try:
                    if kind == "hub":
                        self._on_event(item)
                    elif kind == "call":
                        item()
                except Exception as exc:
                    self.notify_error("The studio could not show a change", exc)
            try:
                self._tick()
                self._render()
            except Exception as exc:
                self._dirty.clear()
                self.notify_error("The studio could not draw", exc)

    def _ticking(self) -> bool:
        return (
            self.rec_clock.playing
            or self.run_stream.animating
            or self._sel_due is not None
            or self.arm.ticking()
        )

    # -- hub events (UI thread) -----------------------------------------------------------------

    def _on_event(self, ev: dict[str, Any]) -> None:
        if ev.get("session") not in (self.sid, None):
            return  # from a session shown before
        if self.arm.on_event(ev):
            return  # an arm session's event, drawn by the Arm mode
        kind = ev["type"]
        if kind in ("snapshot", "lagged"):
            state = ev["state"] if kind == "snapshot" else self.hub.session(self.sid)
            self._apply_state(state)
        elif kind == "params":
            self.params = ev["params"]
            self.state["params"] = ev["params"]
            self._dirty.add("params")
            if any(n.startswith(_DEMO_NAMESPACES) for n in ev.get("changed", ())):
                self._read_recording()
                self._read("demos", views.demos_view)
        elif kind == "recordings":
            self.state["recordings"] = ev["recordings"]
            if ev.get("removed"):
                self.rec_views.pop(ev["removed"], None)
            self._dirty.add("recordings")
            self._read_recording()
        elif kind == "video":
            if ev.get("recording") == self.rid:
                self._video_frames.shown = None
                self._dirty |= {"recording", "frame"}
        elif kind == "demos":
            self.state["demos"] = {k: ev[k] for k in ("demos", "errors", "boundaries", "excluded")}
            self._dirty |= {"demos_panel", "frame"}
            self._read("demos", views.demos_view)
            self._read_recording()
        elif kind == "learned":
            self.learned = ev["learned"]
            self.state["learned"] = ev["learned"]
            self._dirty |= {"learned", "learn_status"}
            self._schedule_selection()
        elif kind == "learn_failed":
            self._dirty.add("learn_status")
            self.state["learn_error"] = ev["error"]
            self.notify_error("Learning failed", ev["error"]["message"])
        elif kind == "job":
            self._on_job(ev["job"])
        elif kind == "progress":
            if ev["job"] != self.run_stream.job:
                if (
                    self.run_stream.job is not None
                    or self.run_stream.finished
                    or ev["job"] in self._stopped_jobs
                ):
                    return
                self.run_stream.reset(ev["job"], speed=self._playback())
            self.run_stream.total = int(ev.get("total") or 0)
            self.run_stream.add(ev["samples"])
            self.state["progress"] = float(ev.get("progress") or 0.0)
            self._dirty |= {"run_status", "run_scene"}
        elif kind == "run":
            self.state["run"] = ev["run"]
            self._dirty.add("run_status")
        elif kind in ("saved", "save_failed"):
            self.state["saved"] = bool(ev.get("saved", False))
            self._dirty.add("session")
            if kind == "save_failed":
                self.notify_error("Saving failed", ev["error"]["message"])
        elif kind in ("renamed", "created"):
            self.state["name"] = ev["name"]
            self.state["saved"] = False
            self._dirty.add("session")
        elif kind == "deleted":
            gone = self.sid
            self.notify(
                "Session deleted",
                f"session {gone} was deleted; showing the latest other session",
                color="yellow",
            )
            self._act(lambda _: self._after_deletion(gone), None)

    def _apply_state(self, state: dict[str, Any]) -> None:
        self.state = dict(state)
        self.params = state["params"]
        self.learned = state["learned"]
        self._dirty |= {
            "session",
            "params",
            "recordings",
            "demos_panel",
            "learned",
            "learn_status",
            "run_status",
        }
        if self.arm.apply_state(state):
            return  # an arm session: the Arm mode shows it
        self._read_recording()
        self._read("demos", views.demos_view)
        if self.learned is not None:
            self._schedule_selection(now=True)
        job = state.get("job")
        if job and job["status"] in ("queued", "running"):
            self.run_stream.reset(job["id"], speed=self._playback())
        elif state.get("run"):
            self._read("run", views.run_series)

    def _on_job(self, job: dict[str, Any]) -> None:
        self.state["job"] = job
        status = job["status"]
        stream = self.run_stream
        if status in ("queued", "running"):
            if stream.job != job["id"] and job["id"] not in self._stopped_jobs:
                stream.reset(job["id"], speed=self._playback())
                self._run_drawn = self._plots_drawn = -1
                self.scene.clear_run()
                plots.clear_run_plots(self.panels.plots)
        elif job["id"] == stream.job:
            stream.end()
            self._dirty.add("run_scene")
            if status == "failed":
                self.notify_error("The run failed", (job.get("error") or {}).get("message", ""))
        self._dirty.add("run_status")

    # -- reads on the session's worker (latest wins) --------------------------------------------

    def _read(self, what: str, fn: Callable[..., Any], *args: Any) -> None:
        """Ask the worker for ``fn(session, *args)``; only the newest answer of ``what`` is used."""
        gen = self._reads.get(what, 0) + 1
        self._reads[what] = gen
        sid = self.sid
        try:
            fut = self.hub.call(sid, lambda s: fn(s, *args))
        except StudioError as exc:
            self.notify_error("The studio could not read the session", exc)
            return

        def done(f: Future[Any]) -> None:
            self.post(lambda: self._read_done(what, gen, sid, f))

        fut.add_done_callback(done)

    def _read_done(self, what: str, gen: int, sid: str, f: Future[Any]) -> None:
        if gen != self._reads.get(what) or sid != self.sid:
            return  # a newer read of the same thing is under way
        exc = f.exception()
        if exc is not None:
            if not isinstance(exc, StudioError):
                log.error("studio: reading %s failed: %s", what, exc)
            if what.startswith("recording:"):
                rid = what.split(":", 1)[1]
                self.rec_views[rid] = views.RecordingView(
                    rid, rid, "recording", error=_one_line(exc)
                )
                self._dirty.add("recording")
            return
        result = f.result()
        if what == "demos":
            self.demos = result
            self._dirty |= {"demos_scene", "demos_panel"}
        elif what == "run":
            if result is not None and self.run_stream.job is None:
                self.run_stream.load(result)
                self._run_drawn = self._plots_drawn = -1
                self._dirty.add("run_scene")
        elif what.startswith("recording:"):
            view: views.RecordingView = result
            self.rec_views[view.id] = view
            if view.id == self.rid:
                self.rec_clock.end = float(view.times[-1] - view.times[0]) if view.n_frames else 0
                self._dirty |= {"recording", "frame"}
                if not self._sensor_framed and view.sensor_pose is not None and self.demos:
                    # once more with the sensor in view (the demos came first)
                    self._sensor_framed = self._frame_camera(clients=self._reframe_clients)
                    self._reframe_clients = False
        elif what == "selection":
            self._dirty.add("selection")
            self.state["selection"] = result

    def _read_recording(self) -> None:
        if self.arm.active:
            self.arm.read_recording()
            return
        recs = self.state.get("recordings") or []
        ids = [r["id"] for r in recs]
        if self.rid not in ids:
            kinds = {r["id"]: r["kind"] for r in recs}
            self.rid = next((i for i in ids if kinds[i] == "recording"), ids[0] if ids else None)
            self._dirty |= {"recording", "frame"}
        if self.rid is not None:
            self._read(f"recording:{self.rid}", views.recording_view, self.rid)

    def _schedule_selection(self, *, now: bool = False) -> None:
        p = self.params
        skill = {k: v for k, v in p.get("skill", {}).items() if k != "n_components"}
        recs = [(r["id"], r["sha256"]) for r in self.state.get("recordings") or []]
        auto = p.get("skill", {}).get("n_components") == "auto"
        parts = [recs, p.get("recording"), p.get("floor"), p.get("demos"), skill, auto]
        key = json.dumps(parts, sort_keys=True)
        if key == self._sel_key:
            return
        self._sel_key = key
        self._sel_due = time.monotonic() + (0.0 if now else SELECTION_DELAY_S)

    # -- operator actions on the UI thread ------------------------------------------------------

    def _switch(self, sid: str) -> None:
        if sid == self.sid:
            return
        self._subscribe(sid)
        self.rec_views.clear()
        self.rid = None
        self.demos = None
        self.learned = None
        self._sel_key = None
        self._framed = False
        self._reframe_clients = True  # another session: every tab looks at it
        self._sensor_framed = False
        self.rec_clock.pause()
        self.run_stream.reset(None)
        self.scene.clear_run()
        plots.clear_run_plots(self.panels.plots)
        self.arm.reset()

    def _choose_recording(self, rid: str) -> None:
        self.rid = rid
        self.rec_clock.pause()
        self.rec_clock.seek(0.0)
        self._dirty |= {"recording", "frame"}
        if self.arm.active:
            self.arm.recording_chosen(rid)
            return
        if rid not in self.rec_views:
            self._read(f"recording:{rid}", views.recording_view, rid)

    def _recording_chosen(self) -> None:
        rid = str(self.panels.recording.value)
        if rid != self.rid and rid in {r["id"] for r in self.state.get("recordings") or []}:
            self._choose_recording(rid)

    def _scrubbed(self) -> None:
        if self.arm.active:
            self.arm.scrubbed()
            return
        view = self.rec_views.get(self.rid or "")
        if view is None or not view.n_frames:
            return
        i = int(self.panels.frame.value)
        self.rec_clock.seek(float(view.times[min(i, view.n_frames - 1)] - view.times[0]))
        self._dirty.add("frame")

    def _play(self) -> None:
        self.rec_clock.set_speed(speed_factor(str(self.panels.replay_speed.value)))
        self.rec_clock.play()
        self._dirty.add("playing")

    def _pause(self) -> None:
        self.rec_clock.pause()
        self._dirty |= {"playing", "frame"}

    def _replay_speed(self) -> None:
        self.rec_clock.set_speed(speed_factor(str(self.panels.replay_speed.value)))

    def _playback(self) -> float:
        return speed_factor(str(self.panels.playback_speed.value))

    def _redraw_plots(self) -> None:
        """The run plots again (the paper's bounds were switched)."""
        self._plots_drawn = -1
        self._last_plot = 0.0
        self._dirty.add("run_scene")

    def _playback_speed(self) -> None:
        self.run_stream.clock.set_speed(self._playback())

    def _stopped(self, jobs: set[str]) -> None:
        self._stopped_jobs |= jobs  # their late events must not bring the run back
        self.run_stream.stop()
        self._dirty |= {"run_status", "run_scene"}

    def _mark(self, event: Any, what: int) -> None:
        """Demos boundaries at the current frame: 0 start, 1 end, 2 back to automatic."""
        rid = self.rid
        view = self.rec_views.get(rid or "")
        if rid is None or view is None or not view.n_frames:
            self.notify_error("No recording", "choose a recording with frames first", event.client)
            return
        t = float(view.times[min(int(self.panels.frame.value), view.n_frames - 1)])
        bounds = {
            k: [list(s) for s in v]
            for k, v in (self.params.get("demos", {}).get("boundaries") or {}).items()
        }
        if what == 0:
            self.mark_start_s[rid] = t
            self.notify("Start marked", f"{rid} at {t:.2f} s: now Mark end", event.client)
            self._dirty.add("demos_panel")
            return
        if what == 1:
            start = self.mark_start_s.pop(rid, None)
            if start is None or t <= start:
                self.notify_error(
                    "Mark end", "mark a start before the current frame first", event.client
                )
                return
            spans = sorted([*bounds.get(rid, []), [start, t]])
            bounds[rid] = spans
        else:
            self.mark_start_s.pop(rid, None)
            if rid not in bounds:
                self.notify("Auto-segment", f"{rid} is already split automatically", event.client)
                return
            del bounds[rid]
        self._dirty.add("demos_panel")
        self._sender.mark(
            "@demos.boundaries",
            lambda: self.hub.set_demos(self.sid, boundaries=bounds),
            event.client,
        )

    def _demo_toggled(self, event: Any) -> None:
        def request() -> Future[Any]:
            boxes = self.panels.demo_boxes
            excluded = [did for did, box in boxes.items() if not box.value]
            return self.hub.set_demos(self.sid, excluded=excluded)

        self._sender.mark("@demos.excluded", request, event.client)

    def _sync_controls(self, names: tuple[str, ...]) -> None:
        """After the sender's request landed: controls from the hub's state (UI thread)."""
        with contextlib.suppress(StudioError):
            self.params = self.hub.part(self.sid, "params")
        self._dirty.add("params")
        if any(n.startswith("@demos") for n in names):
            self._dirty.add("demos_panel")

    # -- the clocks (UI thread) -----------------------------------------------------------------

    def _tick(self) -> None:
        if self.rec_clock.playing:
            self._dirty.add("frame")
            if self.rec_clock.at_end():
                self.rec_clock.pause()
                self._dirty.add("playing")
        stream = self.run_stream
        if stream.n and (stream.animating or self._plots_drawn != stream.shown()):
            self._dirty.add("run_scene")
        if self._sel_due is not None and time.monotonic() >= self._sel_due:
            self._sel_due = None
            self._read_selection()
        self.arm.tick()

    def _read_selection(self) -> None:
        gen = self._reads.get("selection", 0) + 1
        self._reads["selection"] = gen
        sid = self.sid
        try:
            fut = self.hub.model_selection(sid)
        except StudioError:
            return
        fut.add_done_callback(
            lambda f: self.post(lambda: self._read_done("selection", gen, sid, f))
        )

    # -- drawing (UI thread) --------------------------------------------------------------------

    def _render(self) -> None:
        if not self._dirty:
            return
        dirty, self._dirty = self._dirty, set()
        traced = "learned" in dirty
        if self.arm.active:
            with self.server.atomic():
                if "session" in dirty:
                    self._draw_session()
                self.arm.render(dirty)
            return
        with self.server.atomic():
            if "session" in dirty:
                self._draw_session()
            if "params" in dirty:
                self._draw_params()
            if "recordings" in dirty or "recording" in dirty:
                self._draw_recording()
            if "recording" in dirty or "frame" in dirty or "playing" in dirty:
                self._draw_frame()
            if "demos_panel" in dirty or ("frame" in dirty and self.mark_start_s):
                self._draw_demos_panel()
            if "demos_scene" in dirty:
                self._draw_demos_scene()
            if "learned" in dirty:
                self._draw_learned()
            if "learned" in dirty:
                self._draw_gmm()
            if "learn_status" in dirty or "learned" in dirty:
                self._draw_learn_status()
            if "selection" in dirty:
                self._draw_selection()
            if "run_scene" in dirty:
                self._draw_run()
            if "run_status" in dirty:
                self._draw_run_status()
        if traced:
            self.server.flush()
            self._record_latency()

    def _draw_session(self) -> None:
        p, s = self.panels, self.state
        if s.get("name") is not None and p.session_name.value != s["name"]:
            p.session_name.value = s["name"]
        saved = "saved" if s.get("saved") else "**unsaved changes**"
        p.session_status.content = f"Session `{self.sid}`: {saved}"

    def _set(self, handle: Any, value: Any, name: str | None = None) -> None:
        """Set a control from the hub's state, unless the operator's change is in flight."""
        if name is not None and self._sender.busy(name):
            return
        if handle.value != value:
            handle.value = value

    def _draw_params(self) -> None:
        p, params = self.panels, self.params
        if not params:
            return
        sk = params["skill"]
        k = sk["n_components"]
        if k == "auto":
            chosen = ((self.learned or {}).get("skill") or {}).get("n_components")
            if chosen is not None:
                self._set(p.n_components, int(chosen), "skill.n_components")
        else:
            self._set(p.n_components, int(k), "skill.n_components")
        self._set(
            p.stiffness, clamp(p.specs["skill.stiffness"], sk["stiffness"]), "skill.stiffness"
        )
        critical = sk["damping"] is None
        self._set(p.critical, critical, "skill.damping")
        p.damping.disabled = critical
        damping = 2.0 * math.sqrt(sk["stiffness"]) if critical else sk["damping"]
        self._set(p.damping, round(clamp(p.specs["skill.damping"], damping), 3), "skill.damping")
        self._set(
            p.phase_decay,
            clamp(p.specs["skill.phase_decay"], sk["phase_decay"]),
            "skill.phase_decay",
        )
        from studio.ui.panels import METHOD_LABELS

        self._set(p.method, METHOD_LABELS.get(sk["method"], sk["method"]), "skill.method")
        self._set(p.basis_functions, int(sk["n_basis"]), "skill.n_basis")
        # each method's own controls: basis functions for the classic DMP, K for the mixtures,
        # the DMP gains for both DMPs
        p.basis_functions.disabled = sk["method"] != "dmp"
        p.n_components.disabled = p.auto_k.disabled = sk["method"] == "dmp"
        for h in (p.stiffness, p.phase_decay, p.critical):
            h.disabled = sk["method"] == "gmr_time"
        p.damping.disabled = critical or sk["method"] == "gmr_time"
        run = params["run"]
        self._set(p.scenario, run["scenario"], "run.scenario")
        self._set(p.compensator, run["compensator"], "run.compensator")
        self._set(p.offset_start, bool(run["offset_start"]), "run.offset_start")
        for name, handle in p.mpc.items():
            value = _param(params, name)
            if value is not None:
                self._set(handle, to_slider(p.specs[name], value), name)
        self._set(
            p.speed, clamp(p.specs["plan.speed_m_s"], params["plan"]["speed_m_s"]), "plan.speed_m_s"
        )
        body = params["recording"]["body"]
        self._draw_demonstrator(body)
        self._draw_k_note()

    def _draw_demonstrator(self, body: str | None) -> None:
        p = self.panels
        view = self.rec_views.get(self.rid or "")
        options = [AUTO_BODY, *(view.bodies if view else ())]
        if body is not None and body not in options:
            options.append(body)
        if tuple(p.demonstrator.options) != tuple(options):
            p.demonstrator.options = tuple(options)
        self._set(p.demonstrator, AUTO_BODY if body is None else body, "recording.body")

    def _draw_k_note(self) -> None:
        k = self.params.get("skill", {}).get("n_components")
        chosen = ((self.learned or {}).get("skill") or {}).get("n_components")
        if k == "auto" and (self.learned or {}).get("provisional"):
            text = f"K = {chosen}, as chosen last; choosing automatically again…"
        elif k == "auto":
            text = f"K = {chosen if chosen is not None else '?'}, chosen automatically"
        else:
            text = f"K = {k}, set by hand (Auto: choose by held-out likelihood)"
        self.panels.k_note.content = text

    def _draw_recording(self) -> None:
        p = self.panels
        recs = self.state.get("recordings") or []
        options = tuple(r["id"] for r in recs) or ("(none)",)
        if tuple(p.recording.options) != options:
            p.recording.options = options
        if self.rid is not None and p.recording.value != self.rid:
            p.recording.value = self.rid
        view = self.rec_views.get(self.rid or "")
        if view is None:
            p.cleaning.content = "Reading the recording…" if self.rid else "No recording."
            self.scene.set_skeleton(None, None)
            return
        n = max(view.n_frames, 1)
        if p.frame.max != n - 1:
            p.frame.max = max(n - 1, 1)
        p.frame.disabled = view.n_frames == 0
        shown = "+".join(view.shown) if view.shown else "–"
        stitched = " (stitched from several ids)" if len(view.shown) > 1 else ""
        p.body.content = f"Body shown: `{shown}`{stitched}; {len(view.bodies)} body id(s) seen"
        self._draw_demonstrator(self.params.get("recording", {}).get("body"))
        if view.error:
            p.cleaning.content = f"**Not shown:** {view.error}"
        else:
            lines = [
                "**Cleaning**",
                *[f"- {c}" for c in view.cleaning],
                "",
                "**Floor**",
                *[f"- {f}" for f in view.floor],
            ]
            if view.floor_note:
                lines.append(f"- note: {view.floor_note}")
            p.cleaning.content = "\n".join(lines)
        self.scene.set_sensor(view.sensor_pose, ok=view.floor_ok)
        self._draw_video_panel(view)

    def _has_video(self, rid: str | None) -> bool:
        rec = next((r for r in self.state.get("recordings") or [] if r["id"] == rid), None)
        return bool(self._video and rec is not None and rec.get("video"))

    def _draw_video_panel(self, view: views.RecordingView) -> None:
        p = self.panels
        p.upload_video.disabled = not self._video or view.kind != "recording"
        if not self._video:
            p.video_note.content = "Colour video is not available in this version of the hub."
        elif not self._has_video(view.id):
            p.video_note.content = (
                "No colour video for this recording: upload one (.avi, .mp4, .mkv) with "
                "Upload video, or put it beside the recording with the same name."
            )
            p.video.image = placeholder_image()
            self._video_frames.shown = None

    def _video_shown(self, want: tuple[str, str, float], img: Any, note: str) -> None:
        """A decoded frame (UI thread): show it if it is still the recording shown."""
        sid, rid, _ = want
        if sid != self.sid or rid != self.rid or not self._has_video(rid):
            return
        if img is not None:
            self.panels.video.image = np.asarray(img)
        self.panels.video_note.content = note

    def _draw_frame(self) -> None:
        p = self.panels
        playing = self.rec_clock.playing
        p.play.visible = not playing
        p.pause.visible = playing
        view = self.rec_views.get(self.rid or "")
        if view is None or not view.n_frames:
            p.time.content = "Time: –"
            return
        i = frame_at(view.times, self.rec_clock.position())
        if playing:
            p.frame.value = i
        else:
            i = min(int(p.frame.value), view.n_frames - 1)
        t0 = float(view.times[0])
        t = float(view.times[i])
        demos = (self.state.get("demos") or {}).get("demos") or []
        inside = [
            d["id"] for d in demos if d["recording"] == view.id and d["start_s"] <= t <= d["end_s"]
        ]
        p.time.content = (
            f"Time: **{t - t0:.2f} s** of {view.times[-1] - t0:.2f} s "
            f"(frame {i} of {view.n_frames - 1}, clock {t:.2f} s); "
            + (f"in demonstration {', '.join(inside)}" if inside else "in no demonstration")
        )
        self.scene.set_skeleton(view.joints[i], view.confidence[i])
        cog = view.cog[i] if len(view.cog) > i else None
        self.scene.set_cog(None if cog is None or not np.isfinite(cog).all() else cog)
        if self._video:
            self._draw_video_frame(view, i)

    def _draw_video_frame(self, view: views.RecordingView, i: int) -> None:
        if self._has_video(view.id):
            self._video_frames.request(self.sid, view.id, float(view.times[i]))

    def _draw_demos_panel(self) -> None:
        p = self.panels
        demos = self.state.get("demos") or {"demos": [], "errors": {}, "boundaries": {}}
        ids = [d["id"] for d in demos["demos"]]
        if list(p.demo_boxes) != ids:
            for box in p.demo_boxes.values():
                box.remove()
            p.demo_boxes.clear()
            base = p.demos_note.order
            with p.demos_folder:
                for j, d in enumerate(demos["demos"]):
                    box = self.server.gui.add_checkbox(
                        d["id"],
                        initial_value=bool(d["selected"]),
                        hint=f"{d['start_s']:.2f}–{d['end_s']:.2f} s, {d['length_m']:.2f} m",
                        order=base + (j + 1) / (len(ids) + 2),
                    )
                    box.on_update(self._from_browser(self._demo_toggled))
                    p.demo_boxes[d["id"]] = box
        for d in demos["demos"]:
            box = p.demo_boxes[d["id"]]
            if not self._sender.busy("@demos.excluded") and box.value != bool(d["selected"]):
                box.value = bool(d["selected"])
            note = (d.get("trimmed") or {}).get("note")
            box.hint = f"{d['start_s']:.2f}–{d['end_s']:.2f} s, {d['length_m']:.2f} m" + (
                f"; {note}" if note else ""
            )
        lines = []
        n_sel = sum(1 for d in demos["demos"] if d["selected"])
        lines.append(f"{len(ids)} demonstration(s), {n_sel} selected.")
        for rid, spans in (demos.get("boundaries") or {}).items():
            text = ", ".join(f"{a:.2f}–{b:.2f} s" for a, b in spans)
            lines.append(f"`{rid}`: marked boundaries {text}")
        for rid, start in self.mark_start_s.items():
            lines.append(f"`{rid}`: start marked at {start:.2f} s")
        for rid, msg in (demos.get("errors") or {}).items():
            lines.append(f"**`{rid}`: no demonstration.** {msg}")
        p.demos_note.content = "\n\n".join(lines)

    def _draw_demos_scene(self) -> None:
        d = self.demos
        if d is None:
            return
        self.scene.set_demos(d.tracks, d.selected, ids=d.ids)
        if not self._framed:
            self._frame_camera(clients=self._reframe_clients)

    def _frame_camera(self, *, clients: bool | Sequence[Any]) -> bool:
        """Frame the demonstrations and the sensor: the first camera of new tabs (and, with
        ``clients``, of the open ones: a session just opened). False when nothing to frame."""
        if self.arm.active:
            self.arm.frame_camera(clients)
            return True
        pts = [np.asarray(t).reshape(-1, 2) for t in (self.demos.tracks if self.demos else [])]
        view = self.rec_views.get(self.rid or "")
        if view is not None and view.sensor_pose is not None:
            pts.append(view.sensor_pose[:2, 3].reshape(1, 2))
        if not pts:
            return False
        xy = np.concatenate(pts)
        xy = xy[np.isfinite(xy).all(axis=1)]
        if not len(xy):
            return False
        margin = 0.3
        self.scene.frame_camera(xy.min(axis=0) - margin, xy.max(axis=0) + margin, clients=clients)
        self._framed = True
        return True

    def reset_camera(self, client: Any = None) -> None:
        """A tab's camera (default: every open tab's) back to the first view (any thread)."""
        self.post(lambda: self._frame_camera(clients=True if client is None else [client]))

    def _draw_learned(self) -> None:
        learned = self.learned
        if learned is None:
            self.scene.set_plan(None, None)
            return
        path = np.asarray(learned["path"], dtype=np.float64)
        band = np.asarray([np.nan if b is None else b for b in learned["band_m"]], dtype=np.float64)
        self.scene.set_plan(path, band)
        plan = learned.get("plan") or {}
        start, goal = plan.get("start_xy"), plan.get("goal_xy")
        dragging = (
            time.monotonic() - self._handles_moved < 1.0
            or self._sender.busy("plan.goal_xy")
            or self._sender.busy("plan.start_xy")
        )
        if start is not None and goal is not None and not dragging:
            self.scene.set_handles(
                np.asarray(start, float), np.asarray(goal, float), on_move=self._handle_moved
            )
        self._draw_k_note()
        if (
            "skill.n_components" not in self._trace
            or self.params["skill"]["n_components"] == "auto"
        ):
            self._dirty.add("params")  # the slider shows the K chosen

    def _draw_gmm(self) -> None:
        # the components' floor Gaussians come with the learned path (the hub's learned view,
        # computed on the worker), so both are drawn in the same update
        comp = (self.learned or {}).get("components")
        if comp is None:
            self.scene.set_gmm(None, None)
            return
        means = np.asarray(comp["means"], dtype=np.float64).reshape(-1, 2)
        covs = np.asarray(comp["covariances"], dtype=np.float64).reshape(-1, 2, 2)
        self.scene.set_gmm(means, covs)

    def _draw_learn_status(self) -> None:
        learned = self.learned
        err = self.state.pop("learn_error", None)
        if err is not None:
            self.panels.learn_status.content = f"**Learning failed:** {err['message']}"
            return
        if learned is None:
            self.panels.learn_status.content = "Nothing learnt yet."
            return
        sk, plan = learned.get("skill") or {}, learned.get("plan") or {}
        stale = " (stale: learning again…)" if learned.get("stale") else ""
        if learned.get("provisional"):
            stale = " (a preview at the K chosen last: Auto is choosing K again…)"
        self.panels.learn_status.content = (
            f"Learnt from {len(sk.get('demonstrations', []))} demonstration(s): K = "
            f"{sk.get('n_components')}, Gᵖ = {sk.get('stiffness', 0):.1f}, Gᵛ = "
            f"{sk.get('damping', 0):.1f}; path {plan.get('length_m', 0):.2f} m, band (2σ, as "
            f"drawn) ≤ ±{plan.get('band_max_m', 0) * 200:.1f} cm{stale}"
        )

    def _draw_selection(self) -> None:
        sel = self.state.get("selection")
        if sel is None:
            return
        self.panels.selection_plot.data = plots.selection_data(sel)

    def _draw_run(self) -> None:
        stream = self.run_stream
        n = stream.shown()
        if n == 0 or (n == self._run_drawn and n == self._plots_drawn):
            return
        a = stream.arrays()
        i = n - 1
        if n != self._run_drawn:
            self._run_drawn = n
            dt = float(a["t"][i] - a["t"][i - 1]) if i > 0 else 0.0
            self.scene.set_robot(
                float(a["x"][i]),
                float(a["y"][i]),
                float(a["heading"][i]),
                steer=float(a["delta_cmd"][i]),
                speed=float(a["v_cmd"][i]),
                dt=dt,
            )
            self.scene.set_trail(np.c_[a["x"][:n], a["y"][:n]])
            self.scene.set_reference(np.c_[a["ref_x"][:n], a["ref_y"][:n]])
            self.panels.progress.value = 100.0 * n / max(stream.total or stream.n, 1)
        now = time.monotonic()
        # uPlot re-sends everything: at most PLOT_HZ updates a second, and the last one always
        if now - self._last_plot >= 1.0 / plots.PLOT_HZ or not stream.animating:
            self._last_plot = now
            self._plots_drawn = n
            bounds = plots.PAPER_BOUNDS.get(str(self.panels.paper_bounds.value))
            plots.set_run_plots(self.panels.plots, a, n, bounds)

    def _draw_run_status(self) -> None:
        job = self.state.get("job") or {}
        run = self.state.get("run")
        status = job.get("status")
        lines = []
        if status in ("queued", "running"):
            lines.append(
                f"Run **{status}**: step {job.get('step', 0)} of {job.get('total', 0)}"
                f" simulated; {self.run_stream.n} rows streamed"
            )
        elif status:
            err = (job.get("error") or {}).get("message")
            lines.append(f"Last run **{status}**" + (f": {err}" if err else ""))
        if run and run.get("summary"):
            s = run["summary"]

            def f(key: str, scale: float = 1.0, fmt: str = ".1f") -> str:
                v = s.get(key)
                return "–" if v is None else format(v * scale, fmt)

            lines.append(
                f"{s.get('scenario')} / {s.get('compensator')}: lateral error RMS "
                f"{f('rms_lateral_m', 100, '.2f')} cm, max {f('max_lateral_m', 100, '.2f')} cm; "
                f"heading RMS {f('rms_heading_deg')}°; step median "
                f"{f('step_us_median', 1e-3, '.2f')} ms" + (" (stale)" if run.get("stale") else "")
            )
        self.panels.run_status.content = "\n\n".join(lines) or "No run yet."
        if status == "done":
            self.panels.progress.value = 100.0

    def _record_latency(self) -> None:
        learned = self.learned
        if learned is None:
            return
        lp = learned.get("params") or {}
        now = time.perf_counter()
        for name, (value, t_in) in list(self._trace.items()):
            got = _param(lp, name)
            same = got == value
            if not same and isinstance(value, list) and isinstance(got, list):
                same = len(got) == len(value) and all(
                    abs(float(a) - float(b)) < 1e-6 for a, b in zip(got, value, strict=True)
                )
            if same:
                self.latencies.append(Latency(name, value, t_in, now))
                del self._trace[name]
