"""The browser studio's Arm mode (issue 9 §4, §7): the demonstrator beside a simulated Sawyer.

When the session shown is an arm session (``kind == "arm"``) the studio is in Arm mode: the
mobile-robot scene (Kinect, floor paths, GMM ellipses, BIT-6NAZA) and its panels are hidden;
the demonstrator's skeleton stands on the floor facing +x and the Sawyer stands on a pedestal
beside it (to the demonstrator's right, the same way round: the ``direct`` mapping's frame is
the trunk frame, x forward, z up), one mesh per link (:mod:`studio.robot.sawyer_mesh`) posed by
:meth:`~studio.robot.sawyer.SawyerModel.forward`. Scrubbing ``Frame`` poses both: the skeleton
from the cleaned recording and the Sawyer from ``hub.arm_frames`` (a frame that cannot be mapped
holds the last valid pose and says why). The ``Arm`` tab holds:

* panel ``Arm``: ``Gesture``, one checkbox per demonstration of that gesture (its id and
  ``vision`` or ``kinesthetic``), ``Mapping``, ``GMM components`` + ``Auto``, ``PCA``, the
  learning's figures, ``Reproduce`` / ``Pause`` (the learned trajectory played on the arm);
* panel ``Correction`` (the arm paper's kinesthetic teaching, simulated): the sliders ``right_j0``
  .. ``right_j6`` pose the arm, a drag handle on the flange moves it by IK (position only, warm
  started at the shown pose), ``Add keyframe`` notes the pose at the reproduction's time, ``Record
  correction`` sends the keyframes to ``hub.correct``, which adds the corrected trajectory as a
  kinesthetic demonstration;
* panel ``Stream``: ``Robot address`` (host:port), ``Rate``, ``Stream source``, ``Stream to
  robot`` / ``Stop stream`` and the datagram count from the hub's ``stream`` events;
* panel ``Arm plots``: the joint trajectories of the chosen ``Joint`` (the demonstrations faint,
  the GMR mean, its ±2σ band, the trajectory the arm plays) with uPlot, and the PCA plane (an
  image drawn with OpenCV: uPlot has no x-y plot, and plotly is not a dependency).

Threads as in :mod:`studio.ui.app`: viser callbacks only record (a parameter touched, an action
posted to the UI thread); reads (the skeleton on the stage, the IK of the handle) run on the
session's worker through ``hub.call``, the newest answer winning; hub requests that wait run on
the studio's action thread; the UI thread draws.
"""

from __future__ import annotations

import contextlib
import functools
import math
import threading
import time
import warnings
from collections.abc import Callable, Sequence
from concurrent.futures import Future
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np
import viser
import viser.uplot as up

from studio.errors import ConfigError, StudioError
from studio.robot.sawyer import FRAME_NAMES, JOINT_NAMES, SawyerModel, load_sawyer
from studio.robot.sawyer_mesh import NODE_NAMES, link_mesh
from studio.skeleton import N_JOINTS
from studio.skeleton.model import JOINT_INDEX
from studio.ui.panels import ARM_TAB
from studio.ui.playback import PlayClock
from studio.ui.scene import LAYERS

if TYPE_CHECKING:
    from studio.session import Session
    from studio.ui.app import Studio

#: The Arm mode's panels, in order.
ARM_PANELS: tuple[str, ...] = ("Arm", "Correction", "Stream", "Arm plots")
#: Mobile panels hidden in Arm mode (Session and Recording stay: Frame scrubs the arm too).
MOBILE_ONLY_PANELS: tuple[str, ...] = ("Video", "Demos", "Learning", "Tracking", "Plots")
#: Mobile scene layers hidden in Arm mode: every layer but the skeleton.
MOBILE_ONLY_LAYERS: tuple[str, ...] = tuple(x for x in LAYERS if x != "skeleton")
#: Where the Sawyer's base (right_arm_base_link) stands on the stage [m]: 1.5 m to the
#: demonstrator's right (a gesture to the right does not reach it), on a 0.9 m pedestal
#: (Sawyer's own is about that high), so that its shoulder (0.317 m above the base) is near a
#: standing person's.
SAWYER_BASE: tuple[float, float, float] = (0.0, -1.5, 0.9)
#: ``PCA`` dropdown label → ``arm.pca``.
PCA_OPTIONS: dict[str, int | None] = {"2-D (the arm paper)": 2, "7-D (no PCA)": None}
#: ``Time warp`` dropdown label → ``arm.time_warp``.
TIME_WARP_OPTIONS: dict[str, str] = {
    "DTW (aligned to the medoid take)": "dtw",
    "normalised time (start to end)": "normalised",
}
#: ``Mapping`` dropdown label → ``arm.mapping``.
MAPPING_OPTIONS: dict[str, str] = {
    "direct (joint by joint, the arm paper's)": "direct",
    "ik (hand position + elbow swivel)": "ik",
}
#: Most demonstrations a joint plot draws (uPlot's series are fixed when it is made): the
#: first :data:`VISION_SERIES` for vision demonstrations (grey), the rest kinesthetic (orange).
MAX_DEMO_SERIES = 12
VISION_SERIES = 8
#: ``Stream source`` choices.
STREAM_SOURCES: tuple[str, ...] = ("learned", "recording")
#: Width of the PCA plane image [px] (height 3/4 of it).
PCA_IMAGE_WIDTH = 400
#: Least time between two IK requests while the flange handle is dragged [s].
HANDLE_INTERVAL_S = 0.05

_VISION = "rgba(90, 90, 90, 0.45)"
_KINESTHETIC = "rgba(230, 120, 20, 0.8)"
_MEAN = "#0d47a1"
_BAND = "rgba(100, 181, 246, 0.25)"
_PLAYED = "#c62828"


@functools.lru_cache(maxsize=1)
def sawyer() -> SawyerModel:
    """The shipped Sawyer model (read once)."""
    return load_sawyer()


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())[:500] or type(exc).__name__


def _floats(v: Any, shape: tuple[int, ...] | None = None) -> np.ndarray:
    """JSON lists (None for NaN) → float64 array."""
    if v is None:
        return np.zeros((0,) if shape is None else shape)
    a = np.asarray(
        [[np.nan if x is None else x for x in row] for row in v]
        if len(v) and isinstance(v[0], (list, tuple))
        else [np.nan if x is None else x for x in v],
        dtype=np.float64,
    )
    return a


# ---------------------------------------------------------------------------- the stage


def stage_transform(positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The stage frame of a recording: rotation R (3, 3) and origin o (3,) in the sensor frame.

    The trunk frame (:func:`studio.skeleton.arm.trunk_frame`: x forward, y left, z up) averaged
    over the frames where it is defined (the mean matrix projected back onto a rotation by SVD),
    with its origin under the median SpineBase at the feet's median height. A point p (sensor
    frame) is ``Rᵀ (p − o)`` on the stage: the demonstrator stands at the origin facing +x, as
    the ``direct`` mapping's Sawyer base does.
    """
    from studio.skeleton.arm import trunk_frame

    p = np.asarray(positions, dtype=np.float64)
    R_t, _, _ = trunk_frame(p)
    ok = np.isfinite(R_t).all(axis=(1, 2))
    if not ok.any():
        raise ValueError("no frame has the trunk's joints")
    U, _, Vt = np.linalg.svd(R_t[ok].mean(axis=0))
    R = U @ Vt
    if np.linalg.det(R) < 0:
        U[:, -1] *= -1
        R = U @ Vt
    base = p[ok, JOINT_INDEX["SpineBase"]]
    o = np.nanmedian(base, axis=0)
    local = (p - o) @ R
    feet = [JOINT_INDEX[j] for j in ("FootLeft", "FootRight", "AnkleLeft", "AnkleRight")]
    with warnings.catch_warnings():  # frames with no body are all NaN
        warnings.simplefilter("ignore", RuntimeWarning)
        lowest = np.nanmin(local[:, feet, 2], axis=1)
        floor = float(np.nanmedian(lowest))
        if math.isfinite(floor):
            o = o + R[:, 2] * floor
    return R, o


@dataclass
class ArmBodyView:
    """A recording's body on the stage (the worker's read, :func:`arm_body_view`).

    ``times`` (T,) s of the cleaned skeleton's clock, ``joints`` (T, 25, 3) stage metres (NaN
    where missing), ``confidence`` (T, 25) uint8; ``error`` why there is no body (a kinesthetic
    demonstration has none).
    """

    id: str
    kind: str
    times: np.ndarray = field(default_factory=lambda: np.zeros(0))
    joints: np.ndarray = field(default_factory=lambda: np.zeros((0, N_JOINTS, 3)))
    confidence: np.ndarray = field(default_factory=lambda: np.zeros((0, N_JOINTS), np.uint8))
    error: str | None = None


def arm_body_view(session: Session, rid: str) -> ArmBodyView:
    """Recording ``rid``'s cleaned skeleton on the stage (:func:`stage_transform`)."""
    src = session.source(rid)
    view = ArmBodyView(id=src.id, kind=src.kind)
    if src.kind != "recording":
        view.error = f"{src.name} is a kinesthetic demonstration (joint angles): no body"
        return view
    try:
        skel, _ = session.pipeline.cleaned(rid)
        R, o = stage_transform(skel.positions)
    except (StudioError, ValueError) as exc:
        view.error = _one_line(exc)
        return view
    view.times = np.array(skel.times, dtype=np.float64)
    view.joints = (np.asarray(skel.positions, dtype=np.float64) - o) @ R
    view.confidence = np.array(skel.confidence, dtype=np.uint8)
    return view


@dataclass
class ArmFrames:
    """Every frame of a recording as Sawyer angles (``hub.arm_frames``), ready to draw.

    ``t`` (T,) s, ``q`` (T, 7) rad with NaN where the frame cannot be mapped, ``reason`` (T,)
    ("" valid), ``held`` (T, 7): ``q`` with each dropped frame holding the last valid pose (the
    neutral pose before the first one), which is what the simulated arm shows.
    """

    t: np.ndarray
    q: np.ndarray
    reason: list[str]
    held: np.ndarray

    @classmethod
    def from_view(cls, view: dict[str, Any]) -> ArmFrames:
        t = np.asarray(_floats(view.get("t")), dtype=np.float64).reshape(-1)
        q = np.asarray(_floats(view.get("q")), dtype=np.float64).reshape(len(t), 7)
        reason = [str(r or "") for r in (view.get("reason") or [""] * len(t))]
        return cls(t, q, reason, hold_last_valid(q))


def hold_last_valid(q: np.ndarray, neutral: Sequence[float] | None = None) -> np.ndarray:
    """``q`` (T, 7) with every row holding a NaN replaced by the last finite row before it (the
    ``neutral`` pose, default Sawyer's, before the first)."""
    out = np.array(q, dtype=np.float64, copy=True)
    last = np.asarray(sawyer().neutral if neutral is None else neutral, dtype=np.float64)
    for k in range(len(out)):
        if np.isfinite(out[k]).all():
            last = out[k]
        else:
            out[k] = last
    return out


def _solve_ik(target: np.ndarray, q0: np.ndarray) -> Any:
    """The flange at ``target`` (3,) [m, base frame] from ``q0``: IK, position only."""
    return sawyer().ik(np.asarray(target, float), np.asarray(q0, float), position_only=True)


# ---------------------------------------------------------------------------- the Sawyer scene


def _wxyz(R: np.ndarray) -> tuple[float, float, float, float]:
    w = viser.transforms.SO3.from_matrix(np.asarray(R, dtype=np.float64)).wxyz
    return tuple(float(x) for x in w)  # type: ignore[return-value]


class SawyerScene:
    """The simulated Sawyer on ``server``'s scene, under ``/arm`` (hidden until shown).

    Nodes: ``/arm/pedestal``, ``/arm/sawyer`` (the base frame, at :data:`SAWYER_BASE`),
    ``/arm/sawyer/<link>`` for ``NODE_NAMES`` (each link's mesh in its own frame, its transform
    that of :meth:`SawyerModel.forward`), ``/arm/sawyer/ee`` (the flange's drag handle),
    ``/arm/sawyer/ee_path`` (the played trajectory's flange path) and ``/arm/note``. Thread-safe
    (one lock); each method groups its changes in ``server.atomic()``.
    """

    def __init__(
        self,
        server: viser.ViserServer,
        *,
        model: SawyerModel | None = None,
        base: tuple[float, float, float] = SAWYER_BASE,
        on_drag: Callable[[np.ndarray], None] | None = None,
    ) -> None:
        self.server = server
        self.model = model or sawyer()
        self.base = base
        self.on_drag = on_drag
        self._lock = threading.RLock()
        self.q = np.asarray(self.model.neutral, dtype=np.float64)
        self._dragging = False
        self._last_drag = (-math.inf, (math.nan, math.nan, math.nan))
        sc = server.scene
        with server.atomic():
            self.root = sc.add_frame("/arm", show_axes=False, visible=False)
            sc.add_cylinder(
                "/arm/pedestal",
                radius=0.12,
                height=float(base[2]),
                color=(70, 70, 70),
                position=(float(base[0]), float(base[1]), float(base[2]) / 2),
            )
            self.frame = sc.add_frame("/arm/sawyer", show_axes=False, position=base)
            self.links: dict[str, Any] = {}
            for name in NODE_NAMES:
                self.links[name] = sc.add_mesh_trimesh(
                    f"/arm/sawyer/{name}", link_mesh(self.model, name)
                )
            T0 = self.model.base_transform
            self.links["right_arm_base_link"].position = tuple(T0[:3, 3])
            self.links["right_arm_base_link"].wxyz = _wxyz(T0[:3, :3])
            self.handle = sc.add_transform_controls(
                "/arm/sawyer/ee",
                scale=0.22,
                line_width=2.5,
                disable_rotations=True,
                depth_test=False,
            )
            self.handle.on_update(self._handle_event)
            self.path: Any = None
            self.note = sc.add_label(
                "/arm/note",
                "Sawyer (simulated)",
                position=(float(base[0]), float(base[1]), float(base[2]) + 0.75),
                anchor="bottom-center",
                font_screen_scale=0.9,
            )
        self.set_q(self.q)

    def set_visible(self, visible: bool) -> None:
        with self._lock:
            self.root.visible = bool(visible)

    def set_q(self, q: np.ndarray, *, note: str | None = None) -> None:
        """Pose the links at ``q`` (7,) [rad]; the handle follows the flange (unless dragged)."""
        q = np.asarray(q, dtype=np.float64).reshape(7)
        if not np.isfinite(q).all():
            return
        F = self.model.forward(q)
        with self._lock, self.server.atomic():
            self.q = q
            for k, name in enumerate(FRAME_NAMES):
                h = self.links[name]
                h.position = tuple(float(x) for x in F[k, :3, 3])
                h.wxyz = _wxyz(F[k, :3, :3])
            if not self._dragging:
                self.handle.position = tuple(float(x) for x in F[7, :3, 3])
            if note is not None:
                self.note.text = note

    def flange(self, q: np.ndarray | None = None) -> np.ndarray:
        """The flange's position (3,) [m] in the base frame at ``q`` (default: shown)."""
        return np.asarray(self.model.forward(self.q if q is None else q)[7, :3, 3])

    def set_path(self, points: np.ndarray | None) -> None:
        """The played trajectory's flange path (K, 3) [m, base frame]; None hides it."""
        with self._lock, self.server.atomic():
            p = None if points is None else np.asarray(points, dtype=np.float32).reshape(-1, 3)
            if p is not None:
                p = p[np.isfinite(p).all(axis=1)]
            if p is None or len(p) < 2:
                if self.path is not None:
                    self.path.visible = False
                return
            seg = np.stack([p[:-1], p[1:]], axis=1)
            if self.path is None:
                self.path = self.server.scene.add_line_segments(
                    "/arm/sawyer/ee_path",
                    points=seg,
                    colors=(198, 40, 40),
                    thickness=3.0,
                    thickness_units="screen",
                )
            else:
                self.path.points = seg
            self.path.visible = True

    def _handle_event(self, event: Any) -> None:
        """The handle was dragged (viser's thread): throttled ``on_drag(position)``."""
        phase = getattr(event, "phase", "update")
        now = time.monotonic()
        with self._lock:
            if phase == "start":
                self._dragging = True
            elif phase == "end":
                self._dragging = False
            p = tuple(float(x) for x in self.handle.position)
            last_t, last_p = self._last_drag
            if p == last_p or (phase != "end" and now - last_t < HANDLE_INTERVAL_S):
                return
            self._last_drag = (now, p)
            cb = self.on_drag
        if cb is not None and getattr(event, "client", None) is not None:
            cb(np.array(p))


# ---------------------------------------------------------------------------- plots


def joint_plot(gui: Any) -> Any:
    """The joint-trajectory uPlot: t, :data:`MAX_DEMO_SERIES` demos, played, ±2σ, GMR mean
    (drawn in that order: the mean on top)."""
    demo_series = tuple(
        up.Series(label=f"vision {i + 1}", stroke=_VISION, width=1.0) for i in range(VISION_SERIES)
    ) + tuple(
        up.Series(label=f"kinesthetic {i + 1}", stroke=_KINESTHETIC, width=1.5)
        for i in range(MAX_DEMO_SERIES - VISION_SERIES)
    )
    n = MAX_DEMO_SERIES
    return gui.add_uplot(
        data=empty_joint_data(),
        series=(
            up.Series(label="t"),
            *demo_series,
            up.Series(label="played", stroke=_PLAYED, width=1.5, dash=(6.0, 4.0)),
            up.Series(label="+2σ", stroke="rgba(100, 170, 230, 0.9)", width=1.0),
            up.Series(label="−2σ", stroke="rgba(100, 170, 230, 0.9)", width=1.0),
            up.Series(label="GMR mean", stroke=_MEAN, width=2.5),
        ),
        bands=(up.Band(series=(n + 2, n + 3), fill=_BAND),),
        title="joint trajectory",
        scales={"x": up.Scale(time=False, auto=True), "y": up.Scale(auto=True)},
        axes=(
            up.Axis(label="t (s)", stroke="#868e96", size=32),
            up.Axis(label="deg", stroke="#868e96", size=48),
        ),
        legend=up.Legend(show=False),
        aspect=1.6,
    )


def empty_joint_data() -> tuple[np.ndarray, ...]:
    """Two x values and no y (viser's uPlot must never get fewer than two x values)."""
    x = np.array([0.0, 1.0])
    return (x, *([np.array([np.nan, np.nan])] * (MAX_DEMO_SERIES + 4)))


def _has(v: Any) -> bool:
    """A list or array with something in it (arrays have no truth value)."""
    return v is not None and len(v) > 0


def _fill(cols: list[np.ndarray], fill: np.ndarray) -> list[np.ndarray]:
    """Series with no data repeat ``fill`` (drawn under the mean): with a NaN in any of its
    series this many-series uPlot's y range stays NaN (measured), so none is ever sent."""
    return [c if np.isfinite(c).all() else fill for c in cols]


def joint_plot_data(
    joint: int,
    demos: Sequence[dict[str, Any]],
    learned: dict[str, Any] | None,
    played: dict[str, Any] | None = None,
) -> tuple[np.ndarray, ...]:
    """The joint plot's data for joint ``joint`` (0..6), in degrees.

    x is the learned trajectory's time (M,) s; each demonstration (``{"t", "q"}`` of its valid
    frames) is resampled onto it by normalised time s = (t − t₀)/(t_end − t₀), the time-warping
    the learning uses; the band is mean ± ``band`` (2σ). Without a learned result x spans the
    demonstrations' mean duration. ``played``: ``{"t", "q"}`` of the reproduction. A series
    with nothing to show repeats the mean (hidden under it, :func:`_fill`). Order: x, the
    vision demos (:data:`VISION_SERIES` slots), the kinesthetic ones (``origin ==
    "kinesthetic"``, the other slots), played, +2σ, −2σ, mean.
    """
    deg = 180.0 / math.pi
    tracks: dict[bool, list[tuple[np.ndarray, np.ndarray]]] = {False: [], True: []}
    for d in demos:
        t = _floats(d.get("t")).reshape(-1)
        q = _floats(d.get("q")).reshape(len(t), -1) if len(t) else np.zeros((0, 7))
        if len(t) >= 2 and t[-1] > t[0]:
            kin = d.get("origin") == "kinesthetic"
            tracks[kin].append(((t - t[0]) / (t[-1] - t[0]), q[:, joint]))
    if learned is not None and _has(learned.get("t")):
        x = _floats(learned["t"]).reshape(-1)
        mean = _floats(learned.get("mean")).reshape(len(x), -1)[:, joint] * deg
        band = _floats(learned.get("band")).reshape(len(x), -1)[:, joint] * deg
        upper, lower = mean + band, mean - band
    elif tracks[False] or tracks[True]:
        durations = [
            float(_floats(d["t"])[-1] - _floats(d["t"])[0]) for d in demos if _has(d.get("t"))
        ]
        x = np.linspace(0.0, max(float(np.mean(durations)), 1e-3), 200)
        mean = upper = lower = np.full(len(x), np.nan)
    else:
        return empty_joint_data()
    if len(x) < 2:
        return empty_joint_data()
    s = (x - x[0]) / max(float(x[-1] - x[0]), 1e-9)
    none = np.full(len(x), np.nan)
    cols = []
    for kin, slots in ((False, VISION_SERIES), (True, MAX_DEMO_SERIES - VISION_SERIES)):
        mine = [np.interp(s, ts, qs * deg) for ts, qs in tracks[kin][:slots]]
        cols += mine + [none] * (slots - len(mine))
    if not np.isfinite(mean).all():
        mean = next((c for c in cols if np.isfinite(c).all()), np.zeros(len(x)))
    play = np.full(len(x), np.nan)
    if played is not None and _has(played.get("t")):
        pt = _floats(played["t"]).reshape(-1)
        pq = _floats(played["q"]).reshape(len(pt), -1)[:, joint] * deg
        if len(pt) >= 2:
            play = np.interp(x, pt, pq)
    out = (x, *_fill([*cols, play, upper, lower], mean), mean)
    return tuple(np.ascontiguousarray(a, dtype=np.float64) for a in out)


def pca_image(
    pca: dict[str, Any] | None,
    *,
    kept: float | None = None,
    width: int = PCA_IMAGE_WIDTH,
    origins: Sequence[str] = (),
) -> np.ndarray:
    """The PCA plane as an RGB image (h, w, 3) uint8: each demonstration's projection (grey for
    vision, orange for kinesthetic, by ``origins``) and the learned path (blue, a dot at its
    start). ``pca`` is the learned view's ``{"demos": [[[p1, p2]...]...], "path": [[p1, p2]...]}``;
    None (7-D learning) gives a note instead."""
    h = int(width * 0.75)
    img = np.full((h, width, 3), 255, np.uint8)
    font = cv2.FONT_HERSHEY_SIMPLEX

    def text(s: str, xy: tuple[int, int], scale: float = 0.45, colour=(60, 60, 60)) -> None:
        cv2.putText(img, s, xy, font, scale, colour, 1, cv2.LINE_AA)

    if not pca or not pca.get("path"):
        text("no PCA plane: learning in full 7-D (or nothing learnt yet)", (12, h // 2))
        return img
    path = _floats(pca["path"]).reshape(-1, _floats(pca["path"]).shape[-1])
    demos = [_floats(d).reshape(-1, path.shape[1]) for d in pca.get("demos") or [] if d]
    allp = np.concatenate([path[:, :2], *[d[:, :2] for d in demos]]) if demos else path[:, :2]
    allp = allp[np.isfinite(allp).all(axis=1)]
    if not len(allp):
        text("no PCA plane", (12, h // 2))
        return img
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    span = np.maximum(hi - lo, 1e-6)
    margin = 40

    def px(p: np.ndarray) -> np.ndarray:
        u = (p[:, :2] - lo) / span
        xy = np.column_stack(
            [margin + u[:, 0] * (width - 2 * margin), h - margin - u[:, 1] * (h - 2 * margin)]
        )
        return np.round(xy).astype(np.int32)

    cv2.rectangle(img, (margin, margin), (width - margin, h - margin), (210, 210, 210), 1)
    for k, d in enumerate(demos):
        d = d[np.isfinite(d).all(axis=1)]
        if len(d) >= 2:
            kin = k < len(origins) and origins[k] == "kinesthetic"
            colour = (230, 120, 20) if kin else (150, 150, 150)  # RGB: orange, grey
            cv2.polylines(img, [px(d)], False, colour, 1, cv2.LINE_AA)
    pp = px(path[np.isfinite(path).all(axis=1)])
    cv2.polylines(img, [pp], False, (13, 71, 161), 3, cv2.LINE_AA)
    if len(pp):
        cv2.circle(img, tuple(int(v) for v in pp[0]), 5, (46, 125, 50), -1, cv2.LINE_AA)
    text("PC1 (rad)", (width // 2 - 35, h - 10), 0.5)
    text("PC2", (4, margin - 8), 0.5)
    text(f"{lo[0]:.2f}", (margin - 10, h - margin + 16))
    text(f"{hi[0]:.2f}", (width - margin - 25, h - margin + 16))
    text(f"{lo[1]:.2f}", (2, h - margin))
    text(f"{hi[1]:.2f}", (2, margin + 12))
    if kept is not None:
        text(f"variance kept {100 * kept:.1f} %", (width - margin - 175, margin - 8), 0.5)
    return img


# ---------------------------------------------------------------------------- the panel


@dataclass
class ArmPanel:
    """Handles of the Arm tab's controls (built by :func:`build_arm_panel`)."""

    mode_note: Any
    folders: dict[str, Any]
    gesture: Any
    demos_folder: Any
    demos_note: Any
    mapping: Any
    n_components: Any
    auto_k: Any
    k_note: Any
    pca: Any
    time_warp: Any
    learn_status: Any
    reproduce: Any
    pause: Any
    repro_status: Any
    repro_time: Any
    joints: list[Any]
    width: Any
    add_keyframe: Any
    clear_keyframes: Any
    record: Any
    keyframes_note: Any
    address: Any
    rate: Any
    stream_source: Any
    stream: Any
    stop_stream: Any
    stream_note: Any
    joint: Any
    joint_plot: Any
    pca_plot: Any
    pca_note: Any
    demo_boxes: dict[str, Any] = field(default_factory=dict)


def demo_label(demo: dict[str, Any]) -> str:
    """A demonstration checkbox's label: its id and origin, e.g. ``right_1/0 · vision``."""
    return f"{demo['id']} · {demo.get('origin', 'vision')}"


def build_arm_panel(server: viser.ViserServer, tab: Any) -> ArmPanel:
    """The Arm tab's panels on ``server.gui`` inside ``tab`` (hidden until Arm mode)."""
    from studio.pipeline.params import describe

    gui = server.gui
    schema = describe()
    model = sawyer()
    folders: dict[str, Any] = {}

    def choice(label: str, options: dict[str, Any], name: str) -> Any:
        """A dropdown over ``options``' labels, at the first, hinted by parameter ``name``."""
        return gui.add_dropdown(
            label,
            options=tuple(options),
            initial_value=next(iter(options)),
            hint=schema[name]["description"],
        )

    with tab:
        mode_note = gui.add_markdown(
            "The Arm mode shows arm sessions (a demonstrator's right arm → a simulated Sawyer). "
            "Open one: Teach → Session → Example `arm_gestures` → Open example."
        )
        with gui.add_folder("Arm", visible=False) as f:
            folders["Arm"] = f
            gesture = gui.add_dropdown(
                "Gesture", options=("(none)",), hint=schema["arm.gesture"]["description"]
            )
            demos_folder = f
            demos_note = gui.add_markdown("")
            mapping = choice("Mapping", MAPPING_OPTIONS, "arm.mapping")
            k = schema["arm.n_components"]
            n_components = gui.add_slider(
                "GMM components",
                min=int(k["minimum"]),
                max=int(k["maximum"]),
                step=1,
                initial_value=3,
                hint=k["description"],
            )
            auto_k = gui.add_button(
                "Auto", hint="choose K among 3..5 by model selection (arm.n_components = auto)"
            )
            k_note = gui.add_markdown("")
            pca = choice("PCA", PCA_OPTIONS, "arm.pca")
            time_warp = choice("Time warp", TIME_WARP_OPTIONS, "arm.time_warp")
            learn_status = gui.add_markdown("Nothing learnt yet.")
            reproduce = gui.add_button(
                "Reproduce",
                icon=viser.Icon.PLAYER_PLAY,
                color="green",
                hint="play the learned joint trajectory on the simulated arm (within its limits)",
            )
            pause = gui.add_button("Pause", icon=viser.Icon.PLAYER_PAUSE, visible=False)
            repro_status = gui.add_markdown("No reproduction yet.")
        with gui.add_folder("Correction", visible=False) as f:
            folders["Correction"] = f
            gui.add_markdown(
                "Pause a reproduction where it should change, pose the arm (sliders, or drag "
                "the handle on its flange), `Add keyframe`; then `Record correction`: the "
                "learned trajectory bent through the keyframes becomes a kinesthetic "
                "demonstration."
            )
            repro_time = gui.add_slider(
                "Reproduction time",
                min=0.0,
                max=1.0,
                step=0.01,
                initial_value=0.0,
                hint="s along the reproduction: move it to pause there (the next keyframe's time)",
            )
            joints = [
                gui.add_slider(
                    name,
                    min=round(float(model.lower[i]), 2),
                    max=round(float(model.upper[i]), 2),
                    step=0.01,
                    initial_value=round(float(model.neutral[i]), 2),
                    hint=f"{name} (rad), limits {model.lower[i]:.2f} to {model.upper[i]:.2f}",
                )
                for i, name in enumerate(JOINT_NAMES)
            ]
            width = gui.add_slider(
                "Correction width",
                min=0.1,
                max=3.0,
                step=0.1,
                initial_value=0.8,
                hint="s: each keyframe bends the trajectory within ± this time (raised cosine)",
            )
            add_keyframe = gui.add_button("Add keyframe", icon=viser.Icon.PLUS)
            clear_keyframes = gui.add_button("Clear keyframes", color="gray")
            record = gui.add_button(
                "Record correction", icon=viser.Icon.PLAYER_RECORD, color="orange"
            )
            keyframes_note = gui.add_markdown("No keyframe.")
        with gui.add_folder("Stream", visible=False) as f:
            folders["Stream"] = f
            address = gui.add_text(
                "Robot address",
                initial_value="127.0.0.1:9000",
                hint="host:port of the robot bridge (UDP; loopback unless the server allows more)",
            )
            rate = gui.add_number("Rate", initial_value=100.0, min=1.0, max=1000.0, step=1.0)
            stream_source = gui.add_dropdown(
                "Stream source",
                options=STREAM_SOURCES,
                initial_value=STREAM_SOURCES[0],
                hint="learned: the generalised trajectory; recording: the recording shown, "
                "frame by frame",
            )
            stream = gui.add_button("Stream to robot", icon=viser.Icon.ANTENNA, color="blue")
            stop_stream = gui.add_button("Stop stream", icon=viser.Icon.PLAYER_STOP, color="red")
            stream_note = gui.add_markdown("Not streaming.")
        with gui.add_folder("Arm plots", visible=False) as f:
            folders["Arm plots"] = f
            joint = gui.add_dropdown("Joint", options=JOINT_NAMES, initial_value=JOINT_NAMES[0])
            jplot = joint_plot(gui)
            pca_plot = gui.add_image(pca_image(None), label="PCA plane", format="png")
            pca_note = gui.add_markdown("")
    return ArmPanel(
        mode_note=mode_note,
        folders=folders,
        gesture=gesture,
        demos_folder=demos_folder,
        demos_note=demos_note,
        mapping=mapping,
        n_components=n_components,
        auto_k=auto_k,
        k_note=k_note,
        pca=pca,
        time_warp=time_warp,
        learn_status=learn_status,
        reproduce=reproduce,
        pause=pause,
        repro_status=repro_status,
        repro_time=repro_time,
        joints=joints,
        width=width,
        add_keyframe=add_keyframe,
        clear_keyframes=clear_keyframes,
        record=record,
        keyframes_note=keyframes_note,
        address=address,
        rate=rate,
        stream_source=stream_source,
        stream=stream,
        stop_stream=stop_stream,
        stream_note=stream_note,
        joint=joint,
        joint_plot=jplot,
        pca_plot=pca_plot,
        pca_note=pca_note,
    )


def parse_address(text: str) -> tuple[str, int]:
    """``"host:port"`` → (host, port); ConfigError (field ``host``) when malformed."""
    s = str(text).strip()
    host, sep, port = s.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ConfigError(
            f"Robot address: expected host:port (e.g. 127.0.0.1:9000), got {s!r}", field="host"
        )
    return host.strip("[]"), int(port)


# ---------------------------------------------------------------------------- the controller


class ArmMode:
    """The Arm mode of a :class:`~studio.ui.app.Studio` (module docstring).

    The studio calls, on its UI thread: :meth:`apply_state` with every snapshot (True when the
    session is an arm session: the studio then leaves the rest to this), :meth:`on_event` with
    every hub event (True when consumed), :meth:`render` inside its ``server.atomic()`` with
    the round's dirty keys, :meth:`tick` / :meth:`ticking` for the clocks, :meth:`scrubbed`,
    :meth:`recording_chosen`, :meth:`read_recording` and :meth:`frame_camera` in place of the
    mobile ones, and :meth:`reset` when another session is shown.
    """

    def __init__(self, studio: Studio) -> None:
        self.st = studio
        server = studio.server
        tab = studio.panels.tab_handles[ARM_TAB]
        self.panel = build_arm_panel(server, tab)
        self.sawyer = SawyerScene(server, on_drag=self._dragged)
        self.active = False
        self.reset()
        self._wire()

    # -- state (UI thread) ----------------------------------------------------------------------

    def reset(self) -> None:
        """Forget what was shown (another session comes)."""
        self.demos: list[dict[str, Any]] = []
        self.excluded: list[str] = []
        self.learned: dict[str, Any] | None = None
        self.run: dict[str, Any] | None = None
        self.bodies: dict[str, ArmBodyView] = {}
        self.frames: dict[str, ArmFrames | str] = {}
        self.show = "recording"  # what the arm shows: recording | reproduction | edit
        self.repro_clock = PlayClock()
        self.repro_job: str | None = None
        self.q_edit: np.ndarray | None = None
        self.keyframes: list[tuple[float, np.ndarray]] = []
        self.stream_job: str | None = None
        self.stream_sent = 0
        self.stream_status = "Not streaming."
        self._streams_ended: set[str] = set()
        self.ik_note = ""
        self.repro_status = "No reproduction yet."
        self.learned_error: str | None = None
        self.demo_errors: list[str] = []
        self._reads: dict[str, int] = {}
        self._plot_key: Any = None

    @property
    def _dirty(self) -> set[str]:
        """What to draw next round: the studio's own set (one UI thread draws both)."""
        return self.st._dirty

    @_dirty.setter
    def _dirty(self, value: set[str]) -> None:  # ``self._dirty |= {...}`` updates in place
        if value is not self.st._dirty:
            self.st._dirty |= value

    def apply_state(self, state: dict[str, Any]) -> bool:
        """A snapshot: Arm mode on or off; True when the session is an arm session."""
        arm = state.get("kind") == "arm"
        self._set_active(arm)
        if not arm:
            return False
        self._demos_from(state.get("demos"))
        self.learned = state.get("learned")
        run = state.get("run")
        if run and run.get("t"):
            self._load_run(run, play=False)
        stream = state.get("stream")
        if stream and stream.get("status") in ("queued", "running"):
            self.stream_job = stream["id"]
            self.stream_sent = int(stream.get("step") or 0)
            self.stream_status = f"Streaming: **{self.stream_sent}** datagrams sent"
        self._dirty |= {"params", "demos", "learned", "run", "stream", "pose", "plots"}
        self.read_recording()
        self.frame_camera(clients=self.st._reframe_clients)
        self.st._reframe_clients = False
        return True

    def _set_active(self, arm: bool) -> None:
        if arm == self.active:
            return  # as built: mobile panels and scene shown, the Arm mode's hidden
        self.active = arm
        st = self.st
        with st.server.atomic():
            for name in MOBILE_ONLY_PANELS:
                st.panels.folders[name].visible = not arm
            for note in st.panels.arm_notes:
                note.visible = arm
            for f in self.panel.folders.values():
                f.visible = arm
            self.panel.mode_note.visible = not arm
            for layer in MOBILE_ONLY_LAYERS:
                st.scene.set_visible(layer, not arm)
            self.sawyer.set_visible(arm)
            if not arm:
                st.scene.set_skeleton(None, None)

    def on_event(self, ev: dict[str, Any]) -> bool:
        """A hub event in Arm mode; True when consumed (the mobile handlers must not see it)."""
        if not self.active:
            return False
        kind = ev["type"]
        st = self.st
        if kind == "params":
            st.params = ev["params"]
            st.state["params"] = ev["params"]
            self._dirty.add("params")
            if any(n.startswith(("recording.", "arm.mapping")) for n in ev.get("changed", ())):
                self.frames.clear()  # the cleaning or the mapping changed the body or angles
                self.bodies.clear()
                self.read_recording()
            return True
        if kind == "recordings":
            st.state["recordings"] = ev["recordings"]
            if ev.get("removed"):
                self.bodies.pop(ev["removed"], None)
                self.frames.pop(ev["removed"], None)
            self.read_recording()
            self._dirty.add("recording")
            return True
        if kind == "demos":
            self._demos_from(ev)
            return True
        if kind == "learned":
            self.learned = ev["learned"]
            st.learned = ev["learned"]
            st.state["learned"] = ev["learned"]
            self._dirty |= {"learned", "plots", "params"}
            return True
        if kind == "learn_failed":
            self.learned_error = ev["error"]["message"]
            self._dirty.add("learned")
            st.notify_error("Learning failed", ev["error"]["message"])
            return True
        if kind == "run":
            run = ev["run"]
            st.state["run"] = run
            if run and run.get("kind", "arm") == "arm" and run.get("t"):
                self._load_run(run, play=True)
            return True
        if kind == "stream":
            if ev.get("job") in self._streams_ended:
                return True  # a late count of a stream that has ended
            if ev.get("job") == self.stream_job or self.stream_job is None:
                self.stream_job = ev.get("job")
                self.stream_sent = int(ev.get("sent") or 0)
                self.stream_status = (
                    f"Streaming: **{self.stream_sent}** datagrams sent (seq {ev.get('seq')}, "
                    f"t = {float(ev.get('t') or 0.0):.2f} s)"
                )
                self._dirty.add("stream")
            return True
        if kind == "job":
            self._on_job(ev["job"])
            return True
        return kind == "progress"  # a mobile run's rows: none in an arm session

    def _on_job(self, job: dict[str, Any]) -> None:
        st = self.st
        status = job.get("status")
        if job.get("kind") == "stream":
            if status in ("queued", "running"):
                self.stream_job = job["id"]
                self.stream_status = f"Stream **{status}**…"
            elif job["id"] == self.stream_job or self.stream_job is None:
                result = job.get("result") or {}
                sent = result.get("sent", job.get("step", self.stream_sent))
                self.stream_sent = int(sent or 0)
                err = (job.get("error") or {}).get("message")
                self.stream_status = f"Stream **{status}**: {self.stream_sent} datagrams sent" + (
                    f" ({err})" if err and status == "failed" else ""
                )
                self.stream_job = None
                self._streams_ended.add(job["id"])
                if status == "failed":
                    st.notify_error("The stream failed", err or "")
            self._dirty.add("stream")
            return
        # a reproduction (kind "reproduce")
        st.state["job"] = job
        if status in ("queued", "running"):
            self.repro_job = job["id"]
            self.repro_status = f"Reproduction **{status}**…"
        elif status == "failed":
            msg = (job.get("error") or {}).get("message", "")
            self.repro_status = f"Reproduction failed: {msg}"
            st.notify_error("The reproduction failed", msg)
        self._dirty.add("run")

    def _demos_from(self, demos: dict[str, Any] | None) -> None:
        d = demos or {}
        self.demos = [x for x in d.get("demos") or [] if isinstance(x, dict) and "origin" in x]
        self.excluded = list(d.get("excluded") or [])
        errors = d.get("errors") or []
        self.demo_errors = errors if isinstance(errors, list) else list(errors.values())
        self._dirty |= {"demos", "plots"}

    def _load_run(self, run: dict[str, Any], *, play: bool) -> None:
        t = _floats(run.get("t")).reshape(-1)
        if len(t) < 2:
            return
        q = _floats(run.get("q")).reshape(len(t), 7)
        self.run = {"t": t, "q": q, "summary": run.get("summary") or {}, "ee": run.get("ee")}
        self.repro_clock = PlayClock()
        self.repro_clock.end = float(t[-1] - t[0])
        s = self.run["summary"]
        duration = float(s.get("duration_s", t[-1] - t[0]))
        self.repro_status = (
            f"Reproduction of **{s.get('gesture', '?')}**: {duration:.2f} s, "
            f"{s.get('samples', len(t))} samples; within limits: "
            f"{'yes' if s.get('within_limits', True) else '**no**'}; fastest joint at "
            f"{100 * float(s.get('max_velocity_fraction') or 0.0):.0f} % of its velocity limit"
        )
        if play:
            self.show = "reproduction"
            self.q_edit = None
            self.repro_clock.play()
        ee = run.get("ee")
        if ee is not None:
            self.sawyer.set_path(_floats(ee).reshape(-1, 3))
        else:
            self.sawyer.set_path(self.sawyer.model.forward(q)[:, 7, :3, 3])
        self._dirty |= {"run", "pose", "plots"}

    # -- reads on the worker (latest wins) ------------------------------------------------------

    def read_recording(self) -> None:
        """Pick the recording shown (the first source when none) and read what it needs."""
        st = self.st
        recs = st.state.get("recordings") or []
        ids = [r["id"] for r in recs]
        if st.rid not in ids:
            st.rid = ids[0] if ids else None
            st.rec_clock.pause()
            st.rec_clock.seek(0.0)
        self._dirty |= {"recording", "pose"}
        rid = st.rid
        if rid is None:
            return
        if rid not in self.bodies:
            self._read(
                f"body:{rid}",
                lambda s: arm_body_view(s, rid),
                lambda r: self._body_read(rid, r),
            )
        if rid not in self.frames:
            self._read_frames(rid)

    def _read(self, what: str, fn: Callable[[Any], Any], done: Callable[[Any], None]) -> None:
        gen = self._reads.get(what, 0) + 1
        self._reads[what] = gen
        sid = self.st.sid
        try:
            fut = self.st.hub.call(sid, fn)
        except StudioError as exc:
            self.st.notify_error("The studio could not read the session", exc)
            return
        self._when_done(fut, what, gen, sid, done)

    def _when_done(
        self, fut: Future[Any], what: str, gen: int, sid: str, done: Callable[[Any], None]
    ) -> None:
        def back(f: Future[Any]) -> None:
            def apply() -> None:
                if gen != self._reads.get(what) or sid != self.st.sid:
                    return  # a newer read of the same thing is under way, or another session
                exc = f.exception()
                done(exc if exc is not None else f.result())

            self.st.post(apply)

        fut.add_done_callback(back)

    def _read_frames(self, rid: str) -> None:
        hub = self.st.hub
        what = f"frames:{rid}"
        gen = self._reads.get(what, 0) + 1
        self._reads[what] = gen
        sid = self.st.sid
        try:
            fut = hub.arm_frames(sid, rid)
        except StudioError as exc:
            self.frames[rid] = _one_line(exc)
            self._dirty |= {"recording", "pose"}
            return

        def done(result: Any) -> None:
            if isinstance(result, BaseException):
                self.frames[rid] = _one_line(result)
            else:
                self.frames[rid] = ArmFrames.from_view(result)
            self._dirty |= {"recording", "pose"}
            self._set_clock_end()

        self._when_done(fut, what, gen, sid, done)

    def _body_read(self, rid: str, result: Any) -> None:
        if isinstance(result, BaseException):
            result = ArmBodyView(rid, "recording", error=_one_line(result))
        self.bodies[rid] = result
        self._dirty |= {"recording", "pose"}
        self._set_clock_end()

    def _timeline(self) -> np.ndarray:
        """The shown recording's frame times (the arm frames', else the body's)."""
        rid = self.st.rid or ""
        fr = self.frames.get(rid)
        if isinstance(fr, ArmFrames) and len(fr.t):
            return fr.t
        body = self.bodies.get(rid)
        return body.times if body is not None else np.zeros(0)

    def _set_clock_end(self) -> None:
        t = self._timeline()
        self.st.rec_clock.end = float(t[-1] - t[0]) if len(t) else 0.0

    # -- callbacks (viser's threads: record only) -----------------------------------------------

    def _wire(self) -> None:
        st, p = self.st, self.panel
        fb = st._from_browser

        def param(handle: Any, name: str, value: Callable[[], Any]) -> None:
            handle.on_update(fb(lambda e: st._touch(name, value, e.client)))

        param(p.gesture, "arm.gesture", lambda: str(p.gesture.value))
        param(p.mapping, "arm.mapping", lambda: MAPPING_OPTIONS.get(str(p.mapping.value), "direct"))
        param(p.n_components, "arm.n_components", lambda: int(p.n_components.value))
        param(p.pca, "arm.pca", lambda: PCA_OPTIONS.get(str(p.pca.value), 2))
        param(
            p.time_warp,
            "arm.time_warp",
            lambda: TIME_WARP_OPTIONS.get(str(p.time_warp.value), "dtw"),
        )
        p.auto_k.on_click(fb(lambda e: st._touch("arm.n_components", lambda: "auto", e.client)))
        p.reproduce.on_click(fb(lambda e: st.post(lambda: self._reproduce(e.client))))
        p.pause.on_click(fb(lambda e: st.post(self._pause)))
        p.repro_time.on_update(fb(lambda e: st.post(lambda: self._seek(e.client))))
        for s in p.joints:
            s.on_update(fb(lambda e: st.post(self._sliders_moved)))
        p.add_keyframe.on_click(fb(lambda e: st.post(lambda: self._add_keyframe(e.client))))
        p.clear_keyframes.on_click(fb(lambda e: st.post(self._clear_keyframes)))
        p.record.on_click(fb(lambda e: st.post(lambda: self._record(e.client))))
        p.stream.on_click(fb(lambda e: st._act(self._start_stream, e.client)))
        p.stop_stream.on_click(fb(lambda e: st._act(self._stop_stream, e.client)))
        p.joint.on_update(fb(lambda e: st.post(lambda: self._dirty.add("plots"))))

    def _dragged(self, position: np.ndarray) -> None:
        """The flange handle moved (viser's thread): IK on the worker, newest wins."""
        self.st.post(lambda: self._solve(position))

    def _demo_toggled(self, event: Any) -> None:
        st = self.st

        def request() -> Future[Any]:
            boxes = self.panel.demo_boxes
            mine = set(boxes)
            excluded = [d for d in self.excluded if d not in mine]
            excluded += [did for did, box in boxes.items() if not box.value]
            return st.hub.set_demos(st.sid, excluded=excluded)

        st._sender.mark("@demos.excluded", request, event.client)

    # -- operator actions (UI thread, or the action thread where named) -------------------------

    def _trajectory(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The trajectory corrected and played: the reproduction's, else the learned one."""
        if self.run is not None:
            return self.run["t"], self.run["q"]
        if self.learned and self.learned.get("t"):
            t = _floats(self.learned["t"]).reshape(-1)
            return t, _floats(self.learned["q"]).reshape(len(t), 7)
        return None

    def _repro_time(self) -> float:
        """The reproduction clock's time on the trajectory's own clock [s]."""
        traj = self._trajectory()
        t0 = float(traj[0][0]) if traj is not None else 0.0
        return t0 + self.repro_clock.position()

    def _reproduce(self, client: Any) -> None:
        clock = self.repro_clock
        paused = self.run is not None and self.show != "recording" and not clock.playing
        if paused and not clock.at_end():  # paused mid-way: go on
            self.show = "reproduction"
            self.q_edit = None
            clock.play()
            self._dirty |= {"run", "pose"}
            return
        self.st._act(lambda c: self.st.hub.track(self.st.sid), client)
        self.repro_status = "Reproduction requested…"
        self._dirty.add("run")

    def _seek(self, client: Any) -> None:
        """``Reproduction time`` moved: the reproduction paused there, shown on the arm."""
        if self.run is None:
            self.st.notify_error("No reproduction", "Reproduce first", client)
            return
        self.repro_clock.pause()
        self.repro_clock.seek(float(self.panel.repro_time.value))
        self.show = "reproduction"
        self.q_edit = None
        self._dirty |= {"run", "pose", "sliders"}

    def _pause(self) -> None:
        self.repro_clock.pause()
        self._dirty |= {"run", "pose", "sliders"}

    def _sliders_moved(self) -> None:
        self.ik_note = ""
        q = np.array([float(s.value) for s in self.panel.joints])
        self._edit(q)

    def _edit(self, q: np.ndarray) -> None:
        """The operator posed the arm: it holds that pose (the reproduction pauses)."""
        self.repro_clock.pause()
        self.show = "edit"
        self.q_edit = sawyer().clip(q)
        self._dirty |= {"pose", "run"}

    def _solve(self, position: np.ndarray) -> None:
        q0 = self.sawyer.q.copy()

        def done(result: Any) -> None:
            if isinstance(result, BaseException):
                self.st.notify_error("IK failed", result)
                return
            self.ik_note = (
                ""
                if result.converged
                else f"the handle is {100 * result.position_error_m:.1f} cm out of reach"
            )
            self._edit(np.asarray(result.q))
            self._dirty.add("sliders")

        self._read("ik", lambda s: _solve_ik(position, q0), done)

    def _add_keyframe(self, client: Any) -> None:
        traj = self._trajectory()
        if traj is None:
            self.st.notify_error("No trajectory", "learn (or Reproduce) first", client)
            return
        t = self._repro_time()
        q = self.q_edit if self.q_edit is not None else self.sawyer.q.copy()
        self.keyframes = [(tk, qk) for tk, qk in self.keyframes if abs(tk - t) > 1e-6]
        self.keyframes.append((t, np.asarray(q, dtype=np.float64)))
        self.keyframes.sort(key=lambda k: k[0])
        self._dirty.add("keyframes")

    def _clear_keyframes(self) -> None:
        self.keyframes = []
        self._dirty.add("keyframes")

    def _record(self, client: Any) -> None:
        if not self.keyframes:
            self.st.notify_error("No keyframe", "Add keyframe first", client)
            return
        keys = [(float(t), [float(x) for x in q]) for t, q in self.keyframes]
        width = float(self.panel.width.value)
        st = self.st

        def send(c: Any) -> None:
            view = st.hub.correct(st.sid, keys, width_s=width).result(timeout=120.0)
            did = (view or {}).get("id", "?")
            st.notify(
                "Kinesthetic demonstration added",
                f"{did}: the learned trajectory corrected through {len(keys)} keyframe(s)",
                c,
                color="green",
            )
            st.post(self._clear_keyframes)

        st._act(send, client)

    def _start_stream(self, client: Any) -> None:
        """(action thread) ``hub.start_stream`` with the panel's address, rate and source."""
        st, p = self.st, self.panel
        host, port = parse_address(str(p.address.value))
        source = str(p.stream_source.value)
        job = st.hub.start_stream(
            st.sid,
            host=host,
            port=port,
            rate_hz=float(p.rate.value),
            source=source,
            recording=st.rid if source == "recording" else None,
        )
        jid = job.id if hasattr(job, "id") else job["id"]

        def started() -> None:
            self.stream_job = jid
            self.stream_sent = 0
            self.stream_status = f"Streaming to {host}:{port} at {float(p.rate.value):g} Hz…"
            self._dirty.add("stream")

        st.post(started)

    def _stop_stream(self, client: Any) -> None:
        """(action thread) cancel the session's stream job."""
        jid = self.stream_job
        if jid is None:
            with contextlib.suppress(StudioError):
                job = self.st.hub.part(self.st.sid, "job")
                if job and job.get("kind") == "stream" and job["status"] in ("queued", "running"):
                    jid = job["id"]
        if jid is None:
            self.st.notify("Not streaming", "no stream is running", client)
            return
        from studio.hub import ConflictError, NotFoundError

        with contextlib.suppress(ConflictError, NotFoundError):
            self.st.hub.cancel_job(jid)

    # -- the studio's hooks (UI thread) ---------------------------------------------------------

    def scrubbed(self) -> None:
        """``Frame`` moved: the recording is shown (skeleton and the arm mimicking it)."""
        t = self._timeline()
        if not len(t):
            return
        i = min(int(self.st.panels.frame.value), len(t) - 1)
        self.st.rec_clock.seek(float(t[i] - t[0]))
        self.show = "recording"
        self.q_edit = None
        self.repro_clock.pause()
        self._dirty |= {"pose", "sliders"}

    def recording_chosen(self, rid: str) -> None:
        self.show = "recording"
        self.read_recording()

    def ticking(self) -> bool:
        return self.active and self.repro_clock.playing

    def tick(self) -> None:
        if not self.active:
            return
        if self.repro_clock.playing:
            self._dirty |= {"pose", "run"}
            if self.repro_clock.at_end():
                self.repro_clock.pause()
                self._dirty.add("sliders")
        if self.st.rec_clock.playing:
            self.show = "recording"
            self.q_edit = None

    def frame_camera(self, clients: bool | Sequence[Any] = False) -> None:
        """The stage's view: from the front-left, the demonstrator and the Sawyer in frame."""
        look = np.array([0.0, -0.95, 0.95])
        position = np.array([3.3, 0.6, 1.8])
        server = self.st.server
        with server.atomic():
            cam = server.initial_camera
            cam.position = tuple(position)
            cam.look_at = tuple(look)
            cam.up = (0.0, 0.0, 1.0)
            self.st.scene.place_grid((0.0, 0.0))
            targets = (
                list(server.get_clients().values()) if clients is True else list(clients or ())
            )
            for client in targets:
                with contextlib.suppress(Exception):
                    client.camera.position = tuple(position)
                    client.camera.look_at = tuple(look)
                    client.camera.up_direction = (0.0, 0.0, 1.0)

    # -- drawing (UI thread, inside the studio's atomic()) --------------------------------------

    def render(self, dirty: set[str]) -> None:
        """Draw what changed: the studio's dirty keys this round and the Arm mode's own."""
        d = dirty
        if "params" in d:
            self._draw_params()
        if "demos" in d or "params" in d:
            self._draw_demos()
        if d & {"recordings", "recording", "frame", "playing"}:
            self._draw_recording()
        if d & {"recording", "frame", "playing", "pose", "run"}:
            self._draw_pose(sliders="sliders" in d or not self._moving())
        elif "sliders" in d:
            self._set_sliders(self.sawyer.q)
        if d & {"learned", "params"}:
            self._draw_learned()
        if d & {"run", "pose"}:
            self._draw_run_status()
        if "keyframes" in d:
            self._draw_keyframes()
        if "stream" in d:
            self.panel.stream_note.content = self.stream_status
        if d & {"plots", "learned", "demos", "run"}:
            self._draw_plots()

    def _moving(self) -> bool:
        return self.repro_clock.playing or self.st.rec_clock.playing

    def _draw_params(self) -> None:
        p, st = self.panel, self.st
        a = (st.params or {}).get("arm") or {}
        if not a:
            return
        k = a.get("n_components")
        chosen = (self.learned or {}).get("n_components")
        if k == "auto":
            if chosen is not None:
                st._set(p.n_components, int(chosen), "arm.n_components")
            p.k_note.content = (
                f"K = {chosen if chosen is not None else '?'}, chosen automatically (model "
                "selection over the arm paper's 3..5: the K whose leave-one-take-out "
                "reconstruction error is least)"
            )
        elif k is not None:
            st._set(p.n_components, int(k), "arm.n_components")
            p.k_note.content = f"K = {k}, set by hand (Auto: by model selection)"
        pca = a.get("pca")
        label = next((lab for lab, v in PCA_OPTIONS.items() if v == pca), None)
        if label is None:
            label = f"{pca}-D"
            if label not in p.pca.options:
                p.pca.options = (*PCA_OPTIONS, label)
        st._set(p.pca, label, "arm.pca")
        warp = next((lab for lab, v in TIME_WARP_OPTIONS.items() if v == a.get("time_warp")), None)
        if warp is not None:
            st._set(p.time_warp, warp, "arm.time_warp")
        mapping = next((lab for lab, v in MAPPING_OPTIONS.items() if v == a.get("mapping")), None)
        if mapping is not None:
            st._set(p.mapping, mapping, "arm.mapping")

    def _gestures(self) -> list[str]:
        names = list((self.learned or {}).get("gestures") or [])
        for d in self.demos:
            g = d.get("gesture")
            if g and g not in names:
                names.append(g)
        return names

    def shown_gesture(self) -> str | None:
        g = ((self.st.params or {}).get("arm") or {}).get("gesture")
        names = self._gestures()
        return g if g in names else (names[0] if names else None)

    def _gesture_demos(self) -> list[dict[str, Any]]:
        g = self.shown_gesture()
        return [d for d in self.demos if d.get("gesture") == g]

    def _draw_demos(self) -> None:
        p, st = self.panel, self.st
        names = self._gestures()
        options = tuple(names) or ("(none)",)
        if tuple(p.gesture.options) != options:
            p.gesture.options = options
        g = self.shown_gesture()
        if g is not None:
            st._set(p.gesture, g, "arm.gesture")
        demos = self._gesture_demos()
        labels = {d["id"]: demo_label(d) for d in demos}
        if list(p.demo_boxes) != list(labels) or any(
            getattr(b, "label", labels.get(i)) != labels.get(i) for i, b in p.demo_boxes.items()
        ):
            for box in p.demo_boxes.values():
                box.remove()
            p.demo_boxes.clear()
            base = p.demos_note.order
            with p.demos_folder:
                for j, d in enumerate(demos):
                    box = st.server.gui.add_checkbox(
                        labels[d["id"]],
                        initial_value=bool(d.get("selected", True)),
                        hint=self._demo_hint(d),
                        order=base + (j + 1) / (len(demos) + 2),
                    )
                    box.on_update(st._from_browser(self._demo_toggled))
                    p.demo_boxes[d["id"]] = box
        for d in demos:
            box = p.demo_boxes[d["id"]]
            if not st._sender.busy("@demos.excluded") and box.value != bool(d.get("selected")):
                box.value = bool(d.get("selected"))
            box.hint = self._demo_hint(d)
        n_kin = sum(1 for d in demos if d.get("origin") == "kinesthetic")
        n_sel = sum(1 for d in demos if d.get("selected"))
        lines = [
            f"Gesture **{g or '–'}**: {len(demos)} demonstration(s) ({len(demos) - n_kin} "
            f"vision, {n_kin} kinesthetic), {n_sel} selected; {len(self.demos)} in all."
        ]
        lines += [f"**Not usable:** {e}" for e in self.demo_errors if e]
        p.demos_note.content = "\n\n".join(lines)

    @staticmethod
    def _demo_hint(d: dict[str, Any]) -> str:
        dropped = ", ".join(f"{k} {v}" for k, v in (d.get("dropped") or {}).items()) or "none"
        return (
            f"{d.get('origin', '?')} demonstration of {d.get('gesture', '?')}: "
            f"{d.get('valid', 0)} of {d.get('frames', 0)} frames valid "
            f"({100 * float(d.get('valid_fraction') or 0.0):.0f} %); dropped: {dropped}"
        )

    def _draw_recording(self) -> None:
        p, st = self.st.panels, self.st
        recs = st.state.get("recordings") or []
        options = tuple(r["id"] for r in recs) or ("(none)",)
        if tuple(p.recording.options) != options:
            p.recording.options = options
        if st.rid is not None and p.recording.value != st.rid:
            p.recording.value = st.rid
        t = self._timeline()
        n = len(t)
        if p.frame.max != max(n - 1, 1):
            p.frame.max = max(n - 1, 1)
        p.frame.disabled = n == 0
        p.play.visible = not st.rec_clock.playing
        p.pause.visible = st.rec_clock.playing
        rid = st.rid or ""
        demo = next((d for d in self.demos if d.get("recording") == rid), None)
        fr = self.frames.get(rid)
        body = self.bodies.get(rid)
        lines = []
        if demo is not None:
            lines.append(f"**{demo_label(demo)}**, gesture {demo.get('gesture')}")
            lines.append(self._demo_hint(demo))
        if isinstance(fr, str):
            lines.append(f"**No arm frames:** {fr}")
        if body is not None and body.error:
            lines.append(f"No body shown: {body.error}")
        p.cleaning.content = "\n\n".join(lines) or ("Reading the recording…" if rid else "")
        p.body.content = "The arm of the demonstrator, mapped onto the Sawyer beside it"

    def _frame_index(self) -> int:
        t = self._timeline()
        if not len(t):
            return 0
        st = self.st
        if st.rec_clock.playing:
            from studio.ui.playback import frame_at

            i = frame_at(t, st.rec_clock.position())
            st.panels.frame.value = i
            return i
        return min(int(st.panels.frame.value), len(t) - 1)

    def _draw_pose(self, *, sliders: bool) -> None:
        st = self.st
        rid = st.rid or ""
        t = self._timeline()
        i = self._frame_index()
        body = self.bodies.get(rid)
        fr = self.frames.get(rid)
        # the skeleton at the frame's time (the same cleaned clock as the arm frames)
        if body is not None and len(body.times) and len(t):
            k = int(np.clip(np.searchsorted(body.times, t[i] - 1e-9), 0, len(body.times) - 1))
            st.scene.set_skeleton(body.joints[k], body.confidence[k])
        else:
            st.scene.set_skeleton(None, None)
        note = "Sawyer (simulated)"
        q: np.ndarray | None = None
        if self.show == "edit" and self.q_edit is not None:
            q = self.q_edit
            note = "Sawyer: posed by hand (correction)"
            if self.ik_note:
                note += f"; {self.ik_note}"
        elif self.show == "reproduction" and self.run is not None:
            rt, rq = self.run["t"], self.run["q"]
            tau = float(rt[0]) + self.repro_clock.position()
            q = np.array([np.interp(tau, rt, rq[:, j]) for j in range(7)])
            state = "playing" if self.repro_clock.playing else "paused"
            note = f"Sawyer: reproduction {state} at {tau - rt[0]:.2f} s"
        elif isinstance(fr, ArmFrames) and len(fr.t):
            j = int(np.clip(np.searchsorted(fr.t, t[i] - 1e-9), 0, len(fr.t) - 1)) if len(t) else 0
            q = fr.held[j]
            why = fr.reason[j] if j < len(fr.reason) else ""
            note = f"Sawyer mimicking frame {j}" + (
                f" (dropped: {why}; last valid pose)" if why else ""
            )
        if q is not None:
            self.sawyer.set_q(q, note=note)
            if sliders:
                self._set_sliders(q)
        self._draw_time(i, t, fr)

    def _set_sliders(self, q: np.ndarray) -> None:
        for s, v in zip(self.panel.joints, q, strict=True):
            v = float(np.clip(round(float(v), 2), s.min, s.max))
            if abs(float(s.value) - v) > 1e-9:
                s.value = v

    def _draw_time(self, i: int, t: np.ndarray, fr: Any) -> None:
        p = self.st.panels
        if not len(t):
            p.time.content = "Time: –"
            return
        why = ""
        if isinstance(fr, ArmFrames) and i < len(fr.reason) and fr.reason[i]:
            why = f"; frame dropped ({fr.reason[i]})"
        p.time.content = (
            f"Time: **{t[i] - t[0]:.2f} s** of {t[-1] - t[0]:.2f} s (frame {i} of {len(t) - 1})"
            + why
        )

    def _draw_learned(self) -> None:
        p = self.panel
        L = self.learned
        err = self.learned_error
        if err is not None:
            self.learned_error = None
            p.learn_status.content = f"**Learning failed:** {err}"
            return
        if L is None:
            p.learn_status.content = "Nothing learnt yet."
            return
        rms = L.get("rms_joint_error_rad") or []
        rms_deg = ", ".join(f"{math.degrees(float(x)):.1f}" for x in rms)
        kept = L.get("pca_variance_kept")
        pca = (
            "7-D (no PCA)" if not L.get("pca") else f"PCA 2-D keeps {100 * float(kept or 0):.1f} %"
        )
        stale = " (stale: learning again…)" if L.get("stale") else ""
        warp = "DTW-aligned" if L.get("time_warp") == "dtw" else "on normalised time"
        floor = L.get("ee_spread_cm")
        spread = (
            f" (the takes' own spread about their mean: {float(floor):.1f} cm)"
            if floor is not None
            else ""
        )
        p.learn_status.content = (
            f"Learnt **{L.get('gesture', '?')}** from {len(L.get('demos') or [])} "
            f"demonstration(s): K = {L.get('n_components')}, {pca} of the variance; "
            f"{float(L.get('duration_s') or 0):.2f} s, {warp}. RMS joint error (deg) {rms_deg}; "
            f"flange path error {float(L.get('ee_error_cm') or 0):.1f} cm{spread}{stale}"
            + "".join(f"\n\n**Warning:** {w}" for w in L.get("warnings") or ())
        )

    def _draw_run_status(self) -> None:
        p = self.panel
        playing = self.repro_clock.playing
        p.reproduce.visible = not playing
        p.pause.visible = playing
        p.repro_status.content = self.repro_status
        clock = self.repro_clock
        top = max(round(float(clock.end), 2), 0.01)
        if p.repro_time.max != top:
            p.repro_time.max = top
        pos = min(round(clock.position(), 2), top)
        if abs(float(p.repro_time.value) - pos) >= 0.005:
            p.repro_time.value = pos

    def _draw_keyframes(self) -> None:
        if not self.keyframes:
            self.panel.keyframes_note.content = "No keyframe."
            return
        lines = [f"{len(self.keyframes)} keyframe(s):"]
        for t, q in self.keyframes:
            qs = ", ".join(f"{x:.2f}" for x in q)
            lines.append(f"- t = {t:.2f} s: q = [{qs}] rad")
        self.panel.keyframes_note.content = "\n".join(lines)

    def _draw_plots(self) -> None:
        p = self.panel
        joint = JOINT_NAMES.index(str(p.joint.value)) if str(p.joint.value) in JOINT_NAMES else 0
        demos = [d for d in self._gesture_demos() if d.get("selected", True)]
        played = None if self.run is None else {"t": self.run["t"], "q": self.run["q"]}
        p.joint_plot.data = joint_plot_data(joint, demos, self.learned, played)
        L = self.learned or {}
        key = (id(L), len(demos))
        if key != self._plot_key:
            self._plot_key = key
            origin = {d["id"]: d.get("origin", "vision") for d in self.demos}
            ids = (L.get("pca") or {}).get("demo_ids") or L.get("demos") or []
            p.pca_plot.image = pca_image(
                L.get("pca"),
                kept=L.get("pca_variance_kept"),
                origins=[origin.get(i, "vision") for i in ids],
            )
            p.pca_note.content = (
                "The demonstrations (grey: vision, orange: kinesthetic) and the GMR path "
                "(blue, from the green dot) in the plane of the first two principal components "
                "of the joint angles (the arm paper's 7-D → 2-D)."
                if L.get("pca")
                else "Learning in full 7-D: no PCA plane."
            )


__all__ = [
    "ARM_PANELS",
    "ARM_TAB",
    "ArmBodyView",
    "ArmFrames",
    "ArmMode",
    "ArmPanel",
    "SawyerScene",
    "arm_body_view",
    "build_arm_panel",
    "hold_last_valid",
    "joint_plot_data",
    "parse_address",
    "pca_image",
    "stage_transform",
]
