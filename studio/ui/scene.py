"""The studio's 3-D scene: one class that draws plain arrays into a viser server.

Frame: the scene's world frame is the floor frame of the workspace (metres, z up); every
``xy`` argument is in it. :class:`StudioScene` knows nothing of sessions, hubs or the API: the
app hands it arrays and it updates viser handles in place (no node is re-created after
``__init__`` except the first time a layer gets data, and the per-demo labels when more demos
appear than ever before). Every method takes one lock and groups its changes in
``server.atomic()``, so it can be called from any thread, and calling it again with the same
arrays sends nothing (viser drops unchanged properties).

Scene tree (each top-level frame is a layer, see :data:`LAYERS` and
:meth:`StudioScene.set_visible`)::

    /floor/grid/{cells,sections}  /floor/world             floor grid (lines) and world axes
    /floor/shadow_grid                                     the grid that receives shadows
    /sensor/kinect/{body,frustum,label}                    the Kinect and its field of view
    /skeleton/{bones,joints}                               current frame's body
    /demos/{selected,other,starts,label_<i>}               demonstrations' ground tracks
    /cog/marker                                            centre of gravity while scrubbing
    /gmm/ellipses                                          2σ ellipses of the GMM components
    /plan/{path,band,band_edges}                           learned path and its 2σ band
    /handles/{start,goal}/{marker,label}                   draggable start and goal
    /robot/base/{body,nose,<wheel>_steer/wheel}            BIT-6NAZA, steering, spinning wheels
    /reference/path                                        the run's reference (dashed)
    /trail/path                                            the robot's trail so far
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import trimesh
import viser

from studio.robot import WHEEL_NAMES, Bit6NazaParams, load_bit6naza
from studio.skeleton import BONES, N_JOINTS

#: Layers :meth:`StudioScene.set_visible` toggles (each is a top-level frame).
LAYERS: tuple[str, ...] = (
    "sensor",
    "skeleton",
    "demos",
    "cog",
    "gmm",
    "plan",
    "handles",
    "robot",
    "reference",
    "trail",
)

#: The floor grid: side [m] until the first camera frames the workspace, cell and section [m].
GRID_EXTENT_M = 12.0
GRID_CELL_M = 0.25
GRID_SECTION_M = 1.0
GRID_CELL_RGB = (228, 228, 228)
GRID_SECTION_RGB = (182, 182, 182)


def _grid_segments(extent_m: float, cell_m: float, *, sections: bool) -> np.ndarray:
    """The grid's lines as (N, 2, 3) float32 segments [m] on z = 0, centred on the origin.

    ``sections=True``: the lines on whole multiples of :data:`GRID_SECTION_M`; otherwise the
    others (every ``cell_m``), so that no line is drawn twice.
    """
    half = extent_m / 2
    ticks = np.arange(-half, half + cell_m / 2, cell_m)
    r = ticks / GRID_SECTION_M
    on_section = np.abs(r - np.round(r)) < 1e-6
    ticks = ticks[on_section] if sections else ticks[~on_section]
    n = len(ticks)
    seg = np.zeros((2 * n, 2, 3), dtype=np.float32)
    seg[:n, :, 0] = ticks[:, None]  # lines along y
    seg[:n, 0, 1], seg[:n, 1, 1] = -half, half
    seg[n:, :, 1] = ticks[:, None]  # lines along x
    seg[n:, 0, 0], seg[n:, 1, 0] = -half, half
    return seg


#: tab10, the demonstrations' palette (cycled).
PALETTE: tuple[tuple[int, int, int], ...] = (
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (127, 127, 127),
    (188, 189, 34),
    (23, 190, 207),
)

PLAN_BLUE = (13, 71, 161)
BAND_BLUE = (100, 181, 246)
BAND_EDGE = (100, 170, 230)
TRAIL_RED = (211, 47, 47)
REFERENCE_GREY = (97, 97, 97)
GMM_PURPLE = (171, 71, 188)
COG_COLOUR = (55, 55, 55)
START_GREEN = (46, 125, 50)
GOAL_COLOUR = (173, 20, 87)
TRACKED = (0, 137, 123)
INFERRED = (255, 160, 0)
SENSOR_OK = (55, 71, 79)
SENSOR_ESTIMATE = (230, 81, 0)

#: Heights of floor items above the grid [m] (apart, so they do not z-fight). The run's lines
#: sit higher: screen-space lines a few pixels wide on an oblique floor cover each other
#: unpredictably at millimetre offsets, and the trail must show on top of the plan.
Z_BAND = 0.003
Z_DEMOS = 0.004
Z_GMM = 0.005
Z_BAND_EDGE = 0.006
Z_PLAN = 0.008
Z_HANDLE = 0.01
Z_REFERENCE = 0.014
Z_TRAIL = 0.02

#: Most points the trail sends (decimated beyond).
TRAIL_MAX_POINTS = 2000
#: How far [m] a drawn floor line may stray from the data it shows: tracks, paths, band edges and
#: the trail are simplified to within it, ellipses get as few sides as keep within it. Every line
#: segment is one instance of viser's fat-line shader, and a software renderer draws instances
#: one by one (docs/ui.md, "Measured"; on the C-shape example 1203 segments became 506).
#: 2 mm is under a pixel at the first view's scale (a 0.25 m grid cell spans about 45 px there).
DRAW_TOLERANCE_M = 0.002

_IDENTITY = (1.0, 0.0, 0.0, 0.0)


# ---------------------------------------------------------------------------- pure helpers


def quat_z(angle: float) -> tuple[float, float, float, float]:
    """wxyz of a rotation by ``angle`` [rad] about z."""
    return (math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2))


def quat_y(angle: float) -> tuple[float, float, float, float]:
    """wxyz of a rotation by ``angle`` [rad] about y."""
    return (math.cos(angle / 2), 0.0, math.sin(angle / 2), 0.0)


def _finite_rows(xy: np.ndarray | None, dims: int = 2) -> np.ndarray:
    """``xy`` as float64 (n, dims) with non-finite rows dropped; (0, dims) for None."""
    if xy is None:
        return np.zeros((0, dims))
    a = np.asarray(xy, dtype=np.float64).reshape(-1, dims)
    return a[np.all(np.isfinite(a), axis=1)]


def polyline_segments(xy: np.ndarray, z: float) -> np.ndarray:
    """Line segments (n−1, 2, 3) of a polyline ``xy`` (n, 2) at height ``z``."""
    p = np.column_stack([xy, np.full(len(xy), z)]).astype(np.float32)
    return np.stack([p[:-1], p[1:]], axis=1)


def simplify_polyline(xy: np.ndarray, tol: float = DRAW_TOLERANCE_M) -> np.ndarray:
    """The vertices of ``xy`` (n, d) to keep so that the polyline through them stays within
    ``tol`` of every dropped vertex: Ramer–Douglas–Peucker (Douglas and Peucker, "Algorithms for
    the reduction of the number of points required to represent a digitized line or its
    caricature", 1973). The first and last rows are always kept.

    A span (i, j) keeps its farthest interior vertex k, ``argmax ‖x_k − proj_[x_i, x_j](x_k)‖``
    (distance to the segment, not the line, so a path that turns back on itself keeps its
    turn; the first of equals), and is split there while that distance exceeds ``tol``.
    :func:`simplify_polylines` does several at once.
    """
    return simplify_polylines([xy], tol)[0]


def simplify_polylines(
    lines: Sequence[np.ndarray], tol: float = DRAW_TOLERANCE_M
) -> list[np.ndarray]:
    """:func:`simplify_polyline` of each of ``lines`` (each (n_i, d)), computed together.

    A span's split depends on its own two ends only, so the spans are independent and every
    span of one depth is split in one vectorised round (all polylines' spans alike): as many
    rounds as the deepest split, each a few whole-array numpy operations, instead of one
    Python iteration per kept vertex (a path, its band's two edges: 8 ms → 2 ms a redraw).
    """
    out = [np.asarray(xy) for xy in lines]  # a line of one or two vertices is itself
    todo = [i for i, xy in enumerate(out) if len(xy) > 2] if tol > 0 else []
    if not todo:
        return out
    X = np.concatenate([out[i].astype(np.float64, copy=False) for i in todo])
    sizes = np.array([len(out[i]) for i in todo])
    ends = np.cumsum(sizes)
    keep = np.zeros(len(X), dtype=bool)
    keep[ends - sizes] = keep[ends - 1] = True
    lo, hi = ends - sizes, ends - 1  # the open spans: first and last vertex of each
    tol2 = tol * tol
    while len(lo):
        inner = hi - lo - 1
        lo, hi, inner = lo[inner > 0], hi[inner > 0], inner[inner > 0]
        if not len(lo):
            break
        owner = np.repeat(np.arange(len(lo)), inner)
        first = np.cumsum(inner) - inner  # each span's first row in the flat arrays
        idx = np.arange(len(owner)) - first[owner] + lo[owner] + 1
        a = X[lo]
        d = X[hi] - a
        length2 = np.einsum("ij,ij->i", d, d)
        rel = X[idx] - a[owner]
        t = np.einsum("ij,ij->i", rel, d[owner]) / np.where(length2 > 0, length2, 1.0)[owner]
        rel -= np.clip(t, 0.0, 1.0)[:, None] * d[owner]
        dist2 = np.einsum("ij,ij->i", rel, rel)
        best = np.maximum.reduceat(dist2, first)
        # the first vertex at the span's maximum (np.argmax's choice among equals)
        at_max = np.where(dist2 == best[owner], np.arange(len(owner)), len(owner))
        k = np.minimum.reduceat(at_max, first)
        split = best > tol2
        m = idx[k[split]]
        keep[m] = True
        lo, hi = np.concatenate([lo[split], m]), np.concatenate([m, hi[split]])
    kept = np.split(keep, ends[:-1])
    for i, mask in zip(todo, kept, strict=True):
        out[i] = out[i][mask]
    return out


def decimate(xy: np.ndarray, max_points: int) -> np.ndarray:
    """At most ``max_points`` rows of ``xy``: every k-th one, always keeping the last."""
    n = len(xy)
    if n <= max_points:
        return xy
    step = math.ceil((n - 1) / (max_points - 1))
    idx = np.arange(0, n, step)
    if idx[-1] != n - 1:
        idx = np.append(idx[: max_points - 1], n - 1)
    return xy[idx]


def dashed_segments(
    xy: np.ndarray, z: float, *, dash_m: float = 0.06, max_dashes: int = 1000
) -> np.ndarray:
    """A dashed polyline: segments (n, 2, 3) of length ``dash_m`` with gaps of ``dash_m``.

    The dash grows if the path would need more than ``max_dashes`` dashes.
    """
    if len(xy) < 2:
        return np.zeros((0, 2, 3), np.float32)
    d = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    total = float(d[-1])
    if total <= 0:
        return np.zeros((0, 2, 3), np.float32)
    dash = max(dash_m, total / (2 * max_dashes))
    s = np.arange(0.0, total, dash)
    s = np.append(s, total)
    q = np.column_stack([np.interp(s, d, xy[:, 0]), np.interp(s, d, xy[:, 1])])
    seg = polyline_segments(q, z)
    return seg[::2]


def ellipse_sides(radius: float, tol: float = DRAW_TOLERANCE_M) -> int:
    """Sides of a regular polygon inscribed in a circle of ``radius`` [m] whose edges stay
    within ``tol`` of it: the sagitta r(1 − cos(π/n)) ≤ tol, within 12 to 48 sides."""
    if not radius > tol:
        return 12
    n = math.pi / math.acos(max(-1.0, 1.0 - tol / radius))
    return int(min(48, max(12, math.ceil(n))))


def ellipse_points(
    mean: np.ndarray,
    cov: np.ndarray,
    *,
    n_sigma: float = 2.0,
    n: int | None = 48,
    tol: float = DRAW_TOLERANCE_M,
) -> np.ndarray:
    """(n, 2) points of the ``n_sigma`` ellipse of a 2-D Gaussian (closed: first ≠ last);
    ``n=None``: as few as keep it within ``tol`` (:func:`ellipse_sides` of its major radius)."""
    w, V = np.linalg.eigh(0.5 * (cov + cov.T))
    r = n_sigma * np.sqrt(np.maximum(w, 0.0))
    if n is None:
        n = ellipse_sides(float(r.max()), tol)
    a = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    circle = np.column_stack([np.cos(a) * r[0], np.sin(a) * r[1]])
    return mean + circle @ V.T


def ellipse_segments(
    means: np.ndarray,
    covs: np.ndarray,
    z: float,
    *,
    n_sigma: float = 2.0,
    n: int | None = None,
    tol: float = DRAW_TOLERANCE_M,
) -> np.ndarray:
    """All components' ellipses as one set of closed line segments (Σ nₖ, 2, 3).

    ``n`` sides each, or (None) as few as keep each within ``tol`` of its ellipse
    (:func:`ellipse_sides` of its major radius).
    """
    out = []
    for m, c in zip(means, covs, strict=True):
        p = ellipse_points(m, c, n_sigma=n_sigma, n=n, tol=tol)
        out.append(polyline_segments(np.vstack([p, p[:1]]), z))
    return np.concatenate(out) if out else np.zeros((0, 2, 3), np.float32)


def band_offsets(path: np.ndarray, band: np.ndarray, *, n_sigma: float = 2.0) -> np.ndarray:
    """The band's two edges, (2, M, 2): path ± n_sigma·σ_n along the path's normal.

    ``band`` is (M,) 1σ half-widths [m] or (M, 2, 2) covariances [m²] (then σ_n² = nᵀΣn with
    n the unit normal). Where the path stands still the last valid normal is carried on. On the
    inside of a bend the offset is held within 0.9 of the radius of curvature 1/|κ|: an offset
    curve p + w·n runs along (1 − wκ)·t, so past the radius it turns back and the strip folds
    over itself (a wide band on a tight turn of a long walk).
    """
    path = np.asarray(path, dtype=np.float64)
    M = len(path)
    if M > 2:
        tangent = np.gradient(path, axis=0, edge_order=2)
    else:
        tangent = np.gradient(path, axis=0) if M > 1 else np.array([[1.0, 0.0]])
    norm = np.hypot(tangent[:, 0], tangent[:, 1])
    last = np.array([1.0, 0.0])
    first_ok = np.flatnonzero(norm > 1e-9)
    if first_ok.size:
        last = tangent[first_ok[0]] / norm[first_ok[0]]
    unit = np.zeros_like(tangent)
    for m in range(M):  # M is a few hundred: a loop is clearer than a masked fill
        if norm[m] > 1e-9:
            last = tangent[m] / norm[m]
        unit[m] = last
    normal = np.column_stack([-unit[:, 1], unit[:, 0]])
    b = np.asarray(band, dtype=np.float64)
    if b.shape == (M,):
        sigma = np.abs(b)
    elif b.shape == (M, 2, 2):
        sigma = np.sqrt(np.maximum(np.einsum("mi,mij,mj->m", normal, b, normal), 0.0))
    else:
        raise ValueError(f"band must be (M,) or (M, 2, 2) with M = {M}, got {b.shape}")
    sigma = np.where(np.isfinite(sigma), sigma, 0.0)
    width = n_sigma * sigma
    left, right = width.copy(), width.copy()
    if M > 2:
        d1 = tangent
        d2 = np.gradient(d1, axis=0, edge_order=2)
        cross = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
        kappa = np.where(norm > 1e-9, cross / np.maximum(norm, 1e-9) ** 3, 0.0)
        reach = 0.9 / np.maximum(np.abs(kappa), 1e-12)
        left = np.where(kappa > 0, np.minimum(left, reach), left)  # bending left: left inside
        right = np.where(kappa < 0, np.minimum(right, reach), right)
    return np.stack([path + normal * left[:, None], path - normal * right[:, None]])


def strip_mesh(left: np.ndarray, right: np.ndarray, z: float) -> tuple[np.ndarray, np.ndarray]:
    """A triangle strip between two polylines (M, 2): vertices (2M, 3), faces (2(M−1), 3)."""
    M = len(left)
    v = np.zeros((2 * M, 3), np.float32)
    v[0::2, :2] = left
    v[1::2, :2] = right
    v[:, 2] = z
    i = np.arange(M - 1, dtype=np.uint32) * 2
    f = np.concatenate(
        [np.column_stack([i, i + 1, i + 2]), np.column_stack([i + 1, i + 3, i + 2])]
    ).astype(np.uint32)
    return v, f


def _quat_from_matrix(R: np.ndarray) -> np.ndarray:
    return viser.transforms.SO3.from_matrix(R).wxyz


# ---------------------------------------------------------------------------- robot parts


def _robot_parts(robot_dir: Path | None) -> tuple[Bit6NazaParams, trimesh.Trimesh, trimesh.Trimesh]:
    """The robot's parameters, body mesh (body frame) and one wheel mesh (steer frame).

    The body and wheel geometry come from ``bit6naza.glb`` when it has the nodes
    ``studio.robot.mesh`` writes (``body``, one per wheel); else they are built with it. A viser
    GLB node cannot move its inner nodes, so the parts are drawn as separate meshes. The wheel
    gets two light spokes across its faces so that its spin shows.
    """
    desc = (robot_dir / "bit6naza.json") if robot_dir is not None else None
    p = load_bit6naza(desc)
    glb = (robot_dir / "bit6naza.glb") if robot_dir is not None else None
    if glb is None:
        from studio.robot.bit6naza import DEFAULT_DESCRIPTION

        glb = DEFAULT_DESCRIPTION.with_suffix(".glb")
    scene: trimesh.Scene | None = None
    if glb.is_file():
        loaded = trimesh.load(glb, force="scene")
        if isinstance(loaded, trimesh.Scene) and {"body", WHEEL_NAMES[0]} <= set(loaded.geometry):
            scene = loaded
    if scene is None:
        from studio.robot.mesh import build_scene

        scene = build_scene(p)
    T_body, g_body = scene.graph["body"]
    body = scene.geometry[g_body].copy()
    body.apply_transform(T_body)
    name = WHEEL_NAMES[0]
    T_wheel, g_wheel = scene.graph[name]
    T_steer, _ = scene.graph[f"{name}_steer"]
    wheel = scene.geometry[g_wheel].copy()
    wheel.apply_transform(np.linalg.inv(T_steer) @ T_wheel)  # cylinder → axle along y
    _paint(wheel, (45, 45, 45))
    r, w = p.wheel_radius_m, p.wheel_width_m
    spokes = []
    for side in (1.0, -1.0):
        for angle in (0.0, np.pi / 2):
            spoke = trimesh.creation.box(extents=(1.7 * r, 0.004, 0.022))
            spoke.apply_transform(trimesh.transformations.rotation_matrix(angle, [0, 1, 0]))
            spoke.apply_translation((0.0, side * (w / 2 + 0.002), 0.0))
            _paint(spoke, (225, 225, 225))
            spokes.append(spoke)
    wheel = trimesh.util.concatenate([wheel, *spokes])
    return p, body, wheel


def _paint(mesh: trimesh.Trimesh, rgb: tuple[int, int, int]) -> None:
    mesh.visual = trimesh.visual.ColorVisuals(
        mesh, face_colors=np.tile([*rgb, 255], (len(mesh.faces), 1))
    )


# ---------------------------------------------------------------------------- the scene


class StudioScene:
    """The studio's 3-D scene on ``server`` (see the module docstring for the node names).

    Parameters
    ----------
    server
        The viser server (shared by every browser tab).
    robot_dir
        Folder with ``bit6naza.json`` (and ``bit6naza.glb``); the shipped ``robots/bit6naza``
        when None.
    workspace
        ((x_min, y_min), (x_max, y_max)) [m] the first camera frames (see :meth:`frame_camera`).
    handle_interval_s
        Least time between two ``on_move`` calls while a handle is dragged (see
        :meth:`set_handles`).
    """

    def __init__(
        self,
        server: viser.ViserServer,
        *,
        robot_dir: Path | None = None,
        workspace: tuple[tuple[float, float], tuple[float, float]] = ((-2.0, -2.0), (1.0, 1.0)),
        handle_interval_s: float = 0.05,
    ) -> None:
        self.server = server
        self._lock = threading.RLock()
        self._handle_interval_s = float(handle_interval_s)
        sc = server.scene
        sc.set_up_direction("+z")
        with server.atomic():
            self.layers: dict[str, viser.FrameHandle] = {
                name: sc.add_frame(f"/{name}", show_axes=False) for name in LAYERS
            }
            self._floor = sc.add_frame("/floor", show_axes=False)
            # The floor grid is drawn as plain line segments a pixel or two wide. viser's shader
            # grid runs a fragment program over the whole floor plane; in a software-rendered
            # browser that is a third of a frame (docs/ui.md, "Measured"). The shader grid is
            # kept for `Shadows`: its plane is what receives the robot's shadow.
            self.grid = sc.add_frame("/floor/grid", show_axes=False)
            self._grid_lines = {
                sections: sc.add_line_segments(
                    f"/floor/grid/{name}",
                    points=_grid_segments(GRID_EXTENT_M, GRID_CELL_M, sections=sections),
                    colors=rgb,
                    thickness=px,
                    thickness_units="screen",
                )
                for name, sections, rgb, px in (
                    ("cells", False, GRID_CELL_RGB, 1.5),
                    ("sections", True, GRID_SECTION_RGB, 2.0),
                )
            }
            self._shadow_floor = sc.add_grid(
                "/floor/shadow_grid",
                width=GRID_EXTENT_M,
                height=GRID_EXTENT_M,
                cell_size=GRID_CELL_M,
                section_size=GRID_SECTION_M,
                cell_color=GRID_CELL_RGB,
                section_color=GRID_SECTION_RGB,
                plane_color=(250, 250, 250),
                plane_opacity=0.6,
                shadow_opacity=0.1,
                visible=False,
            )
            self._grid_extent_m = GRID_EXTENT_M
            self.world = sc.add_frame("/floor/world", axes_length=0.3, axes_radius=0.008)
            # viser's key + fill directional lights and its environment map. Shadows are off
            # until the operator ticks `Shadows`: the key light's three shadow cascades more
            # than double the cost of a frame in a software-rendered browser (docs/ui.md,
            # "Measured"), and the floor-bound robot's shadow says little.
            sc.configure_default_lights(enabled=True, cast_shadow=False)
        self._sensor: dict[str, viser.SceneNodeHandle] = {}
        self._sensor_key: tuple[float, float, bool, float] | None = None
        self._bones: viser.LineSegmentsHandle | None = None
        self._joints: viser.PointCloudHandle | None = None
        self._demo_lines: dict[str, viser.LineSegmentsHandle] = {}
        self._demo_starts: viser.PointCloudHandle | None = None
        self._demo_labels: list[viser.LabelHandle] = []
        self._cog: viser.IcosphereHandle | None = None
        self._gmm: viser.LineSegmentsHandle | None = None
        self._plan: viser.LineSegmentsHandle | None = None
        self._band_edges: viser.LineSegmentsHandle | None = None
        self._band: viser.MeshHandle | None = None
        self._handles: dict[str, viser.TransformControlsHandle] = {}
        self._on_move: Callable[[str, np.ndarray], None] | None = None
        self._dragging: set[str] = set()
        self._last_move: dict[str, tuple[float, tuple[float, float]]] = {}
        self._robot: viser.FrameHandle | None = None
        self._steer_nodes: list[viser.FrameHandle] = []
        self._wheel_nodes: list[viser.GlbHandle] = []
        self._spin = np.zeros(len(WHEEL_NAMES))
        self._robot_dir = robot_dir
        self._params: Bit6NazaParams | None = None
        self._reference: viser.LineSegmentsHandle | None = None
        self._trail: viser.LineSegmentsHandle | None = None
        self.frame_camera(*workspace)
        with self._lock, server.atomic():
            # built now (hidden) so the first streamed frame of a run does not wait for it
            self._ensure_robot()

    # ------------------------------------------------------------------ camera and layers

    def frame_camera(
        self,
        lo: Sequence[float],
        hi: Sequence[float],
        *,
        clients: bool | Sequence[Any] = False,
    ) -> None:
        """Frame the rectangle ``lo``–``hi`` [m]: the first camera of new tabs.

        Looks from the −y side and above at the rectangle's centre; the grid moves under it
        (in whole metres). ``clients=True`` also moves the camera of every open tab (a session
        just opened), a sequence of clients only theirs (a tab's "Reset view"); otherwise each
        tab keeps its own.
        """
        lo_ = np.asarray(lo, dtype=np.float64)
        hi_ = np.asarray(hi, dtype=np.float64)
        centre = (lo_ + hi_) / 2
        size = float(max(np.max(hi_ - lo_), 1.0))
        # a little right of the centre: the control panel floats over the right of the page
        look = np.array([centre[0] + 0.18 * size, centre[1], 0.0])
        position = look + np.array([0.1, -0.5, 0.75]) * size
        with self._lock, self.server.atomic():
            cam = self.server.initial_camera
            cam.position = tuple(position)
            cam.look_at = tuple(look)
            cam.up = (0.0, 0.0, 1.0)
            self.place_grid(
                (round(float(centre[0])), round(float(centre[1]))), 2 * math.ceil(size) + 4.0
            )
            if clients is True:
                targets = list(self.server.get_clients().values())
            else:
                targets = list(clients or ())
            for client in targets:
                with contextlib.suppress(Exception):  # a tab that has just gone
                    client.camera.position = tuple(position)
                    client.camera.look_at = tuple(look)
                    client.camera.up_direction = (0.0, 0.0, 1.0)

    def set_visible(self, layer: str, visible: bool) -> None:
        """Show or hide a layer (one of :data:`LAYERS`; the data in it is kept)."""
        if layer not in self.layers:
            raise ValueError(f"unknown scene layer {layer!r}; layers are {list(LAYERS)}")
        with self._lock:
            self.layers[layer].visible = bool(visible)

    def place_grid(self, centre_xy: tuple[float, float], extent_m: float | None = None) -> None:
        """Centre the floor grid on ``centre_xy`` [m]; ``extent_m`` its side [m] (kept if None).

        The side is rounded up to whole sections (1 m), so the grid ends on a section line.
        """
        with self._lock, self.server.atomic():
            position = (float(centre_xy[0]), float(centre_xy[1]), 0.0)
            self.grid.position = position
            self._shadow_floor.position = position
            if extent_m is None:
                return
            extent = float(GRID_SECTION_M * math.ceil(float(extent_m) / GRID_SECTION_M))
            if extent != self._grid_extent_m:
                self._grid_extent_m = extent
                for sections, handle in self._grid_lines.items():
                    handle.points = _grid_segments(extent, GRID_CELL_M, sections=sections)
                self._shadow_floor.width = extent
                self._shadow_floor.height = extent

    def set_shadows(self, on: bool) -> None:
        """Let the default key light cast shadows (onto the floor grid) or not (the default).

        With shadows the floor is viser's shader grid, whose plane receives them; without, the
        cheaper line grid.
        """
        with self._lock, self.server.atomic():
            self.server.scene.configure_default_lights(enabled=True, cast_shadow=bool(on))
            self._shadow_floor.visible = bool(on)
            self.grid.visible = not on

    # ------------------------------------------------------------------ the Kinect

    def set_sensor(
        self,
        pose: np.ndarray | None,
        *,
        fov_deg: tuple[float, float] = (70.6, 60.0),
        ok: bool = True,
        range_m: float = 1.2,
    ) -> None:
        """The Kinect where the floor fit says it stood; None hides it.

        ``pose`` is the 4×4 sensor→scene transform (Kinect camera space: x to the sensor's left,
        y up, z out of the lens; ``Pipeline.sensor_pose`` gives it for a recording). ``fov_deg`` is
        (horizontal, vertical) [deg]; the frustum is drawn ``range_m`` deep. ``ok=False`` (the
        floor was a default estimate) draws it orange and says so on the label.
        """
        with self._lock, self.server.atomic():
            if pose is None:
                if self._sensor:
                    self._sensor["kinect"].visible = False
                return
            T = np.asarray(pose, dtype=np.float64).reshape(4, 4)
            sc = self.server.scene
            if not self._sensor:
                k = sc.add_frame("/sensor/kinect", show_axes=False)
                body = sc.add_box(
                    "/sensor/kinect/body", color=SENSOR_OK, dimensions=(0.25, 0.066, 0.066)
                )
                label = sc.add_label(
                    "/sensor/kinect/label",
                    "Kinect",
                    position=(0.0, 0.12, 0.0),
                    anchor="bottom-center",
                    font_screen_scale=0.9,
                )
                self._sensor = {"kinect": k, "body": body, "label": label}
            k = self._sensor["kinect"]
            k.wxyz = _quat_from_matrix(T[:3, :3])
            k.position = tuple(T[:3, 3])
            k.visible = True
            key = (float(fov_deg[0]), float(fov_deg[1]), bool(ok), float(range_m))
            if self._sensor_key != key:
                # fov/aspect/colour are properties too, but a frustum is cheap: draw it once
                # per distinct setting rather than track four props.
                self._sensor_key = key
                h = math.tan(math.radians(fov_deg[0]) / 2)
                v = math.tan(math.radians(fov_deg[1]) / 2)
                colour = SENSOR_OK if ok else SENSOR_ESTIMATE
                fr = self._sensor.get("frustum")
                if fr is None:
                    # viser's frustum is OpenCV (x right, y down); Kinect's is x left, y up:
                    # a half turn about z.
                    fr = sc.add_camera_frustum(
                        "/sensor/kinect/frustum",
                        fov=math.radians(fov_deg[1]),
                        aspect=h / v,
                        scale=range_m * (h * v / 3) ** (1 / 3),
                        color=colour,
                        thickness=1.5,
                        thickness_units="screen",
                        wxyz=quat_z(math.pi),
                        variant="wireframe",
                    )
                    self._sensor["frustum"] = fr
                else:
                    fr.fov = math.radians(fov_deg[1])
                    fr.aspect = h / v
                    fr.scale = range_m * (h * v / 3) ** (1 / 3)
                    fr.color = colour
                self._sensor["body"].color = colour
                self._sensor["label"].text = "Kinect" if ok else "Kinect (floor estimated)"

    # ------------------------------------------------------------------ the body

    def set_skeleton(self, joints: np.ndarray | None, confidence: np.ndarray | None) -> None:
        """The current frame's body: (25, 3) floor-frame metres and (25,) confidence 0/1/2.

        Tracked joints and bones are teal, inferred ones amber (a bone takes its weaker end),
        missing ones (confidence 0 or a non-finite position) are hidden. None hides the body.
        """
        with self._lock, self.server.atomic():
            if joints is None:
                if self._bones is not None:
                    self._bones.visible = False
                    self._joints.visible = False  # type: ignore[union-attr]
                return
            j = np.asarray(joints, dtype=np.float64).reshape(N_JOINTS, 3)
            c = (
                np.full(N_JOINTS, 2)
                if confidence is None
                else np.asarray(confidence).reshape(N_JOINTS).astype(int)
            )
            c = np.where(np.all(np.isfinite(j), axis=1), c, 0)
            shown = c > 0
            colours = np.where((c >= 2)[:, None], TRACKED, INFERRED).astype(np.uint8)
            bones = np.array(BONES)
            keep = shown[bones[:, 0]] & shown[bones[:, 1]]
            b = bones[keep]
            seg = j[b].astype(np.float32)  # (n, 2, 3)
            weak = np.minimum(c[b[:, 0]], c[b[:, 1]])
            seg_col = np.where((weak >= 2)[:, None], TRACKED, INFERRED).astype(np.uint8)
            seg_col = np.repeat(seg_col[:, None, :], 2, axis=1)
            pts = j[shown].astype(np.float32)
            sc = self.server.scene
            if self._bones is None:
                self._bones = sc.add_line_segments(
                    "/skeleton/bones",
                    points=_or_dummy(seg),
                    colors=_or_dummy_colours(seg_col, len(seg)),
                    thickness=4.0,
                    thickness_units="screen",
                )
                self._joints = sc.add_point_cloud(
                    "/skeleton/joints",
                    points=pts if len(pts) else np.zeros((1, 3), np.float32),
                    colors=colours[shown] if len(pts) else np.zeros((1, 3), np.uint8),
                    point_size=0.03,
                    point_shape="circle",
                    precision="float32",
                )
            _update_segments(self._bones, seg, seg_col)
            assert self._joints is not None
            if len(pts):
                self._joints.points = pts
                self._joints.colors = colours[shown]
            self._joints.visible = bool(len(pts))

    # ------------------------------------------------------------------ demonstrations

    def set_demos(
        self,
        tracks: Sequence[np.ndarray],
        selected: Sequence[bool],
        *,
        ids: Sequence[str] = (),
    ) -> None:
        """Each demonstration's ground track (n, 2) [m] in its own palette colour.

        Selected ones are drawn bright and thick, the others faint and thin; each start gets a
        dot and, when ``ids`` are given, a label with the id. An empty list hides them.
        """
        tracks = [_finite_rows(t) for t in tracks]
        if len(selected) != len(tracks):
            raise ValueError(f"selected has {len(selected)} entries for {len(tracks)} tracks")
        if ids and len(ids) != len(tracks):
            raise ValueError(f"ids has {len(ids)} entries for {len(tracks)} tracks")
        with self._lock, self.server.atomic():
            sc = self.server.scene
            groups: dict[str, tuple[list[np.ndarray], list[np.ndarray]]] = {
                "selected": ([], []),
                "other": ([], []),
            }
            starts, start_cols = [], []
            drawn = simplify_polylines(tracks)
            for i, (xy, sel) in enumerate(zip(tracks, selected, strict=True)):
                if len(xy) == 0:
                    continue
                base = np.array(PALETTE[i % len(PALETTE)], dtype=np.float64)
                col = base if sel else base + (255 - base) * 0.6
                if len(xy) >= 2:
                    seg = polyline_segments(drawn[i], Z_DEMOS + (0.0005 if sel else 0.0))
                    groups["selected" if sel else "other"][0].append(seg)
                    groups["selected" if sel else "other"][1].append(
                        np.broadcast_to(col.astype(np.uint8), seg.shape).copy()
                    )
                starts.append([xy[0, 0], xy[0, 1], Z_DEMOS + 0.001])
                start_cols.append(col.astype(np.uint8))
            for name, (segs, cols) in groups.items():
                seg = np.concatenate(segs) if segs else np.zeros((0, 2, 3), np.float32)
                col = np.concatenate(cols) if cols else np.zeros((0, 2, 3), np.uint8)
                self._demo_lines[name] = self._lines(
                    self._demo_lines.get(name),
                    f"/demos/{name}",
                    seg,
                    _or_dummy_colours(col, len(seg)),
                    2.5 if name == "selected" else 1.5,
                    colours=col,
                )
            st = np.array(starts, np.float32).reshape(-1, 3)
            stc = np.array(start_cols, np.uint8).reshape(-1, 3)
            if self._demo_starts is None:
                self._demo_starts = sc.add_point_cloud(
                    "/demos/starts",
                    points=st if len(st) else np.zeros((1, 3), np.float32),
                    colors=stc if len(st) else np.zeros((1, 3), np.uint8),
                    point_size=0.05,
                    point_shape="circle",
                    precision="float32",
                )
            elif len(st):
                self._demo_starts.points = st
                self._demo_starts.colors = stc
            self._demo_starts.visible = bool(len(st))
            # labels: a pool that grows to the most demos ever shown, extras hidden
            n_lab = len(ids)
            while len(self._demo_labels) < n_lab:
                i = len(self._demo_labels)
                self._demo_labels.append(
                    sc.add_label(
                        f"/demos/label_{i}",
                        "",
                        anchor="center-left",
                        font_screen_scale=0.75,
                        visible=False,
                    )
                )
            placed: list[np.ndarray] = []
            for i, lab in enumerate(self._demo_labels):
                if i < n_lab and len(tracks[i]):
                    p0 = tracks[i][0]
                    # demos that start together (the workspace puts their mean start at the
                    # origin) get their labels in a column beside the start, not on one spot
                    rank = sum(1 for q in placed if np.hypot(*(q - p0)) < 0.25)
                    placed.append(p0)
                    lab.text = str(ids[i])
                    lab.position = (float(p0[0]) + 0.1, float(p0[1]) - 0.12 * rank, 0.02)
                    lab.visible = True
                else:
                    lab.visible = False

    def set_cog(self, xy: np.ndarray | None) -> None:
        """The centre-of-gravity marker on the floor at ``xy`` (2,) [m]; None hides it."""
        with self._lock, self.server.atomic():
            p = _finite_rows(xy)
            if len(p) == 0:
                if self._cog is not None:
                    self._cog.visible = False
                return
            pos = (float(p[0, 0]), float(p[0, 1]), 0.04)
            if self._cog is None:
                self._cog = self.server.scene.add_icosphere(
                    "/cog/marker", radius=0.04, color=COG_COLOUR, subdivisions=2, position=pos
                )
            self._cog.position = pos
            self._cog.visible = True

    # ------------------------------------------------------------------ the skill

    def set_gmm(self, means: np.ndarray | None, covariances: np.ndarray | None) -> None:
        """GMM components on the floor: (K, 2) [m], (K, 2, 2) [m²] → 2σ ellipses; None hides.

        For a DMP+GMR skill (whose GMM is over phase and forcing) the floor-space Gaussians
        come from ``Pipeline.component_ellipses``.
        """
        with self._lock, self.server.atomic():
            if means is None or covariances is None or len(means) == 0:
                if self._gmm is not None:
                    self._gmm.visible = False
                return
            m = np.asarray(means, dtype=np.float64).reshape(-1, 2)
            c = np.asarray(covariances, dtype=np.float64).reshape(-1, 2, 2)
            ok = np.all(np.isfinite(m), axis=1) & np.all(np.isfinite(c), axis=(1, 2))
            seg = ellipse_segments(m[ok], c[ok], Z_GMM)
            self._gmm = self._lines(self._gmm, "/gmm/ellipses", seg, GMM_PURPLE, 1.5)

    def set_plan(self, path: np.ndarray | None, band: np.ndarray | None = None) -> None:
        """The learned path (M, 2) [m] and its 2σ band; None hides them.

        ``band``: (M,) 1σ half-widths [m] or (M, 2, 2) covariances [m²]; drawn as a light
        filled strip with its two edges. A band with no width draws nothing.
        """
        with self._lock, self.server.atomic():
            sc = self.server.scene
            if path is None:
                for h in (self._plan, self._band, self._band_edges):
                    if h is not None:
                        h.visible = False
                return
            p = np.asarray(path, dtype=np.float64).reshape(-1, 2)
            good = np.all(np.isfinite(p), axis=1)
            p = p[good]
            edges = np.zeros((0, 2, 3), np.float32)
            verts = faces = None
            lines = [p]
            if band is not None and len(p) >= 2:
                b = np.asarray(band, dtype=np.float64)[good]
                left, right = band_offsets(p, b)
                if np.max(np.hypot(*(left - right).T)) > 1e-6:
                    lines += [left, right]
                    verts, faces = strip_mesh(left, right, Z_BAND)
            drawn = simplify_polylines(lines)  # the path and the band's edges in one go
            seg = polyline_segments(drawn[0], Z_PLAN) if len(p) >= 2 else np.zeros((0, 2, 3))
            self._plan = self._lines(self._plan, "/plan/path", seg, PLAN_BLUE, 6.0)
            if len(drawn) == 3:
                edges = np.concatenate(
                    [
                        polyline_segments(drawn[1], Z_BAND_EDGE),
                        polyline_segments(drawn[2], Z_BAND_EDGE),
                    ]
                )
            self._band_edges = self._lines(
                self._band_edges, "/plan/band_edges", edges, BAND_EDGE, 1.5
            )
            if verts is not None:
                if self._band is None:
                    self._band = sc.add_mesh_simple(
                        "/plan/band",
                        vertices=verts,
                        faces=faces,
                        color=BAND_BLUE,
                        opacity=0.5,
                        side="double",
                        material="standard",
                        cast_shadow=False,
                        receive_shadow=False,
                    )
                else:
                    self._band.vertices = verts
                    self._band.faces = faces
                self._band.visible = True
            elif self._band is not None:
                self._band.visible = False

    def set_handles(
        self,
        start: np.ndarray | None,
        goal: np.ndarray | None,
        *,
        on_move: Callable[[str, np.ndarray], None] | None,
    ) -> None:
        """Draggable ``start`` and ``goal`` (2,) [m] on the floor (x/y only, no rotation).

        ``on_move(which, xy)`` (``which`` is ``"start"`` or ``"goal"``, ``xy`` (2,) [m]) is
        called from viser's callback threads while the operator drags: at most once every
        ``handle_interval_s`` (throttled) and always once on release, with the handle's
        position at the time of the call (so the last call carries where it was let go). It
        must only enqueue work. A handle being dragged is not moved by this method (the
        operator's hand wins); None hides a handle. The latest ``on_move`` replaces the one
        before.
        """
        with self._lock, self.server.atomic():
            self._on_move = on_move
            for which, xy, colour in (("start", start, START_GREEN), ("goal", goal, GOAL_COLOUR)):
                p = _finite_rows(xy)
                h = self._handles.get(which)
                if len(p) == 0:
                    if h is not None:
                        h.visible = False
                    continue
                pos = (float(p[0, 0]), float(p[0, 1]), Z_HANDLE)
                if h is None:
                    h = self._make_handle(which, pos, colour)
                elif which not in self._dragging:
                    h.position = pos
                h.visible = True

    def _make_handle(
        self, which: str, pos: tuple[float, float, float], colour: tuple[int, int, int]
    ) -> viser.TransformControlsHandle:
        sc = self.server.scene
        h = sc.add_transform_controls(
            f"/handles/{which}",
            scale=0.5,
            line_width=2.5,
            active_axes=(True, True, False),
            disable_rotations=True,
            depth_test=False,
            position=pos,
        )
        sc.add_cylinder(
            f"/handles/{which}/marker",
            radius=0.06,
            height=0.012,
            color=colour,
            position=(0.0, 0.0, 0.0),
            cast_shadow=False,
        )
        sc.add_label(
            f"/handles/{which}/label",
            which,
            position=(0.0, 0.0, 0.12),
            anchor="bottom-center",
            font_screen_scale=0.9,
        )
        self._handles[which] = h

        def moved(event: viser.TransformControlsEvent) -> None:
            self._handle_event(which, event.phase)

        h.on_update(moved)
        return h

    def _handle_event(self, which: str, phase: str) -> None:
        """Throttle drag events into ``on_move`` calls (viser's pool thread; must be quick)."""
        now = time.monotonic()
        with self._lock:
            h = self._handles[which]
            if phase == "start":
                self._dragging.add(which)
            elif phase == "end":
                self._dragging.discard(which)
            # keep the gizmo on the floor whatever the client sent
            x, y = float(h.position[0]), float(h.position[1])
            if abs(float(h.position[2]) - Z_HANDLE) > 1e-9:
                h.position = (x, y, Z_HANDLE)
            last_t, last_xy = self._last_move.get(which, (-math.inf, (math.nan, math.nan)))
            if (x, y) == last_xy:
                return
            if phase != "end" and now - last_t < self._handle_interval_s:
                return
            self._last_move[which] = (now, (x, y))
            cb = self._on_move
        if cb is not None:
            cb(which, np.array([x, y]))

    # ------------------------------------------------------------------ the robot and its run

    def _ensure_robot(self) -> None:
        if self._robot is not None:
            return
        p, body, wheel = _robot_parts(self._robot_dir)
        self._params = p
        sc = self.server.scene
        self._robot = sc.add_frame("/robot/base", show_axes=False, visible=False)
        sc.add_mesh_trimesh("/robot/base/body", body)
        # a dark wedge on the front half of the roof, so the heading reads from above
        nose = trimesh.Trimesh(
            vertices=[[0.30, 0.0, 0.0], [0.12, 0.10, 0.0], [0.12, -0.10, 0.0]],
            faces=[[0, 1, 2]],
        )
        top = float(body.bounds[1, 2]) + 0.002
        sc.add_mesh_simple(
            "/robot/base/nose",
            vertices=np.asarray(nose.vertices, np.float32) + np.float32([0.0, 0.0, top]),
            faces=np.asarray(nose.faces, np.uint32),
            color=(60, 40, 20),
            side="double",
            cast_shadow=False,
        )
        for name, (x, y) in zip(WHEEL_NAMES, p.wheel_positions(), strict=True):
            steer = sc.add_frame(
                f"/robot/base/{name}_steer",
                show_axes=False,
                position=(float(x), float(y), p.wheel_radius_m),
            )
            self._steer_nodes.append(steer)
            self._wheel_nodes.append(sc.add_mesh_trimesh(f"/robot/base/{name}_steer/wheel", wheel))

    def set_robot(
        self,
        x: float,
        y: float,
        heading: float,
        *,
        steer: float = 0.0,
        speed: float = 0.0,
        dt: float = 0.0,
    ) -> None:
        """The BIT-6NAZA at (x, y) [m], heading [rad], its wheels steered and spinning.

        ``steer`` is the inner front wheel's angle [rad] (the mobile-robot paper's δ): each wheel
        turns to its own angle about the ICR (``Bit6NazaParams.wheel_states``); ``speed`` [m/s]
        over ``dt`` [s] advances each wheel's spin by its rolling distance / radius.
        """
        with self._lock, self.server.atomic():
            self._ensure_robot()
            p = self._params
            assert p is not None and self._robot is not None
            kappa = p.curvature_from_steer(float(steer)) if math.isfinite(steer) else 0.0
            angles, _ = p.wheel_states(1.0, kappa)  # geometry only: speed-independent
            if speed and dt and math.isfinite(speed * dt):
                _, rolling = p.wheel_states(float(speed), float(speed) * kappa)
                self._spin = np.mod(self._spin + rolling * float(dt) / p.wheel_radius_m, 2 * np.pi)
            self._robot.position = (float(x), float(y), 0.0)
            self._robot.wxyz = quat_z(float(heading))
            for node, a in zip(self._steer_nodes, angles, strict=True):
                node.wxyz = quat_z(float(a))
            for node, s in zip(self._wheel_nodes, self._spin, strict=True):
                node.wxyz = quat_y(float(s))
            self._robot.visible = True

    def set_reference(self, xy: np.ndarray | None) -> None:
        """The run's reference path (M, 2) [m], dashed; None hides it."""
        with self._lock, self.server.atomic():
            p = _finite_rows(xy)
            seg = dashed_segments(p, Z_REFERENCE)
            self._reference = self._lines(
                self._reference, "/reference/path", seg, REFERENCE_GREY, 2.5, lazy=True
            )

    def set_trail(self, xy: np.ndarray | None) -> None:
        """The robot's trail so far (K, 2) [m]; decimated to ≤ 2000 points, then simplified to
        within :data:`DRAW_TOLERANCE_M`; None hides it."""
        with self._lock, self.server.atomic():
            p = simplify_polyline(decimate(_finite_rows(xy), TRAIL_MAX_POINTS))
            seg = polyline_segments(p, Z_TRAIL) if len(p) >= 2 else np.zeros((0, 2, 3))
            self._trail = self._lines(self._trail, "/trail/path", seg, TRAIL_RED, 3.5, lazy=True)

    def _lines(
        self,
        h: viser.LineSegmentsHandle | None,
        name: str,
        seg: np.ndarray,
        colour: tuple[int, int, int] | np.ndarray,
        thickness: float,
        *,
        colours: np.ndarray | None = None,
        lazy: bool = False,
    ) -> viser.LineSegmentsHandle | None:
        """The line-segments node ``name`` showing ``seg`` (n, 2, 3): ``h``, made on first use.

        ``colour`` is what the node is made with, ``colours`` per-vertex colours put with the
        points; ``lazy``: no node until there is something to draw (None is returned then).
        The caller holds the lock and ``server.atomic()``.
        """
        if h is None:
            if lazy and len(seg) == 0:
                return None
            h = self.server.scene.add_line_segments(
                name,
                points=_or_dummy(seg),
                colors=colour,
                thickness=thickness,
                thickness_units="screen",
            )
        _update_segments(h, seg, colours)
        return h

    def clear_run(self) -> None:
        """Hide the robot, its trail and the reference; the wheels' spin restarts at 0."""
        with self._lock, self.server.atomic():
            self._spin[:] = 0.0
            for h in (self._robot, self._trail, self._reference):
                if h is not None:
                    h.visible = False


# ---------------------------------------------------------------------------- handle updates


def _or_dummy(seg: np.ndarray) -> np.ndarray:
    """viser wants at least one segment at creation: a zero-length one when there is none."""
    return seg.astype(np.float32) if len(seg) else np.zeros((1, 2, 3), np.float32)


def _or_dummy_colours(col: np.ndarray, n: int) -> np.ndarray:
    return col if n else np.zeros((1, 2, 3), np.uint8)


def _update_segments(
    h: viser.LineSegmentsHandle, seg: np.ndarray, colours: np.ndarray | None
) -> None:
    """Put ``seg`` (n, 2, 3) (and per-vertex ``colours``) in ``h``; hide it when n = 0."""
    if len(seg) == 0:
        h.visible = False
        return
    # points and per-vertex colours must agree in shape: the caller's atomic() sends both
    # in one group
    h.points = seg.astype(np.float32)
    if colours is not None:
        h.colors = colours
    h.visible = True
