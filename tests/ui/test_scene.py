"""The studio's 3-D scene: geometry helpers, in-place updates, and one real-browser look."""

from __future__ import annotations

import importlib.util
import math
import threading
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import viser

from studio.pipeline.geometry import floor_ellipses
from studio.pipeline.geometry import sensor_pose_in_workspace as sensor_pose
from studio.robot import WHEEL_NAMES, load_bit6naza
from studio.skeleton import BONES
from studio.ui import browser as ui_browser
from studio.ui.browser import CHROMIUM
from studio.ui.scene import (
    DRAW_TOLERANCE_M,
    LAYERS,
    TRAIL_MAX_POINTS,
    StudioScene,
    band_offsets,
    dashed_segments,
    decimate,
    ellipse_points,
    ellipse_segments,
    ellipse_sides,
    simplify_polyline,
    simplify_polylines,
)

ROOT = Path(__file__).resolve().parents[2]

#: Every node a fully drawn scene has (beyond the per-demo labels).
NODES = (
    "/floor/grid",
    "/floor/grid/cells",
    "/floor/grid/sections",
    "/floor/shadow_grid",
    "/floor/world",
    "/sensor/kinect",
    "/sensor/kinect/body",
    "/sensor/kinect/frustum",
    "/sensor/kinect/label",
    "/skeleton/bones",
    "/skeleton/joints",
    "/demos/selected",
    "/demos/other",
    "/demos/starts",
    "/cog/marker",
    "/gmm/ellipses",
    "/plan/path",
    "/plan/band",
    "/plan/band_edges",
    "/handles/start",
    "/handles/start/marker",
    "/handles/start/label",
    "/handles/goal",
    "/handles/goal/marker",
    "/handles/goal/label",
    "/robot/base",
    "/robot/base/body",
    *(f"/robot/base/{w}_steer/wheel" for w in WHEEL_NAMES),
    "/reference/path",
    "/trail/path",
)


# ---------------------------------------------------------------------------- data


@pytest.fixture(scope="module")
def example() -> SimpleNamespace:
    """The C-shape example, computed once: demos, skill, plan, run, floor, one body frame."""
    from studio.examples import load_example

    session = load_example("c_shape")
    pipe = session.pipeline
    demos = pipe.demonstrations()
    ws = demos.workspace
    cands = pipe.candidates()
    skill = pipe.skill()
    plan = pipe.plan()
    run = pipe.run()
    floor = pipe.floor(cands[0].source_id)
    skel, _ = pipe.cleaned(cands[0].source_id)
    tracks = [ws.apply(c.xy) for c in cands]
    ci = int(0.22 * len(tracks[1]))
    fi = int(np.argmin(np.abs(skel.times - cands[1].times[ci])))
    joints = floor.to_floor(skel.positions[fi])
    joints[:, :2] = ws.apply(joints[:, :2])
    conf = skel.confidence[fi].astype(int)
    conf[[7, 21, 22]] = 1  # show the inferred colour on the left hand
    conf[15] = 0  # and hide a missing foot
    weights = skill.gating(np.clip(plan.t / skill.duration, 0.0, 1.0))
    means, covs = floor_ellipses(plan.path, weights, plan.covariance)
    pose = sensor_pose(
        floor.rotation,
        floor.translation,
        scale=ws.scale,
        rotation_rad=ws.rotation_rad,
        offset_xy=ws.offset_xy,
    )
    return SimpleNamespace(
        cands=cands,
        tracks=tracks,
        ids=[c.id for c in cands],
        selected=[c.selected for c in cands],
        skill=skill,
        plan=plan,
        run=run,
        floor=floor,
        workspace=ws,
        sensor=pose,
        joints=joints,
        confidence=conf,
        cog=tracks[1][ci],
        weights=weights,
        means=means,
        covs=covs,
    )


@pytest.fixture
def server():
    srv = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield srv
    srv.stop()


def draw_all(scene: StudioScene, ex: SimpleNamespace, *, k: int | None = None) -> None:
    """Every layer drawn from the example, the robot at step ``k`` (default: half-way)."""
    run = ex.run
    k = len(run.t) // 2 if k is None else k
    selected = list(ex.selected)
    selected[-1] = False  # one faint demo
    scene.set_sensor(ex.sensor, ok=ex.floor.ok)
    scene.set_skeleton(ex.joints, ex.confidence)
    scene.set_demos(ex.tracks, selected, ids=ex.ids)
    scene.set_cog(ex.cog)
    scene.set_gmm(ex.means, ex.covs)
    scene.set_plan(ex.plan.path, ex.plan.covariance)
    scene.set_handles(ex.plan.start, ex.plan.goal, on_move=lambda which, xy: None)
    x, y, phi = run.pose[k]
    scene.set_robot(x, y, phi, steer=run.delta_cmd[k], speed=run.v_cmd[k], dt=0.3)
    scene.set_reference(run.ref[:, :2])
    scene.set_trail(run.pose[: k + 1, :2])


def node_names(server: viser.ViserServer) -> set[str]:
    return {n for n in server.scene._handle_from_node_name if n != "/WorldAxes"}


# ---------------------------------------------------------------------------- pure helpers


def test_floor_ellipses_weight_the_path_by_each_component() -> None:
    x = np.linspace(0.0, 2.0, 201)
    path = np.column_stack([x, np.zeros_like(x)])
    w = np.zeros((201, 3))
    w[:100, 0] = 1.0  # first half
    w[100:, 1] = 1.0  # second half
    # w[:, 2] stays 0: a component with no weight on the rollout
    means, covs = floor_ellipses(path, w, min_std_m=0.0)
    assert means.shape == (3, 2) and covs.shape == (3, 2, 2)
    np.testing.assert_allclose(means[0], [x[:100].mean(), 0.0], atol=1e-12)
    np.testing.assert_allclose(means[1], [x[100:].mean(), 0.0], atol=1e-12)
    np.testing.assert_allclose(covs[0, 0, 0], x[:100].var(), rtol=1e-9)
    assert covs[0, 1, 1] == pytest.approx(0.0, abs=1e-15)
    assert np.all(np.isfinite(means[2])) and np.all(np.isfinite(covs[2]))
    # the path's own covariance adds in (law of total covariance)
    C = np.tile(np.diag([0.0, 0.01]), (201, 1, 1))
    _, covs_c = floor_ellipses(path, w, C, min_std_m=0.0)
    assert covs_c[0, 1, 1] == pytest.approx(0.01)
    with pytest.raises(ValueError, match="phase_weights"):
        floor_ellipses(path, w[:10])


def test_floor_ellipses_of_the_real_skill_sit_on_the_plan(example: SimpleNamespace) -> None:
    K = example.skill.gmm.means.shape[0]
    assert example.weights.shape == (len(example.plan.path), K)
    assert example.means.shape == (K, 2)
    lo, hi = example.plan.path.min(0), example.plan.path.max(0)
    assert np.all(example.means >= lo - 0.3) and np.all(example.means <= hi + 0.3)
    for c in example.covs:
        assert np.all(np.linalg.eigvalsh(c) > 0)
    # taken in phase order, the components' floor means follow the path from start to goal
    nearest = [int(np.argmin(np.hypot(*(example.plan.path - m).T))) for m in example.means]
    by_phase = np.argsort(example.skill.gmm.means[:, 0])
    assert np.all(np.diff(np.array(nearest)[by_phase]) > 0), nearest


def test_band_offsets_follow_the_normal() -> None:
    x = np.linspace(0.0, 1.0, 11)
    path = np.column_stack([x, np.zeros_like(x)])
    left, right = band_offsets(path, np.full(11, 0.1))
    np.testing.assert_allclose(left[:, 1], 0.2)
    np.testing.assert_allclose(right[:, 1], -0.2)
    cov = np.tile(np.diag([1.0, 0.0025]), (11, 1, 1))  # σ_y = 0.05; the along-path σ ignored
    left, right = band_offsets(path, cov)
    np.testing.assert_allclose(left[:, 1], 0.1)
    # a path that stands still at its end keeps the last normal
    held = np.vstack([path, np.repeat(path[-1:], 5, axis=0)])
    left, _ = band_offsets(held, np.full(len(held), 0.1))
    np.testing.assert_allclose(left[-5:, 1], 0.2)
    with pytest.raises(ValueError, match="band"):
        band_offsets(path, np.zeros(3))


def test_a_wide_band_on_a_tight_bend_does_not_fold_over_itself() -> None:
    """The inside edge stays short of the centre of curvature, so it runs with the path."""
    a = np.linspace(0.0, 1.5 * np.pi, 200)
    for turn in (1.0, -1.0):  # left and right bends
        path = 0.3 * np.column_stack([np.sin(a), turn * (1.0 - np.cos(a))])
        left, right = band_offsets(path, np.full(len(a), 0.25))  # 2σ = 0.5 m > R = 0.3 m
        inner, outer = (left, right) if turn > 0 else (right, left)
        step = np.diff(path, axis=0)
        assert np.all(np.einsum("mi,mi->m", np.diff(inner, axis=0), step) > 0)
        r_inner = np.hypot(*(inner - [0.0, 0.3 * turn]).T)
        assert np.all(r_inner[5:-5] >= 0.3 * 0.1 - 1e-3)
        np.testing.assert_allclose(np.hypot(*(outer - path).T), 0.5, atol=1e-9)


def test_polyline_helpers() -> None:
    xy = np.column_stack([np.arange(10000.0), np.zeros(10000)])
    d = decimate(xy, TRAIL_MAX_POINTS)
    assert len(d) <= TRAIL_MAX_POINTS and d[0, 0] == 0 and d[-1, 0] == 9999
    assert len(decimate(xy[:5], 10)) == 5
    dashes = dashed_segments(np.array([[0.0, 0.0], [1.0, 0.0]]), 0.007, dash_m=0.1)
    assert len(dashes) == 5 and np.allclose(dashes[:, :, 2], 0.007)
    lengths = np.linalg.norm(dashes[:, 1] - dashes[:, 0], axis=1)
    np.testing.assert_allclose(lengths, 0.1, atol=1e-6)
    e = ellipse_points(np.zeros(2), np.diag([4.0, 1.0]), n_sigma=2.0)
    assert np.max(np.abs(e[:, 0])) == pytest.approx(4.0) and np.max(np.abs(e[:, 1])) == (
        pytest.approx(2.0, rel=1e-2)
    )


def _max_distance(points: np.ndarray, segments: np.ndarray) -> float:
    """Largest distance [m] from any of ``points`` (n, 2) to the nearest of ``segments``
    (m, 2, 2)."""
    a, b = segments[None, :, 0].astype(np.float64), segments[None, :, 1].astype(np.float64)
    d = b - a
    rel = points[:, None, :] - a
    t = np.clip(np.sum(rel * d, axis=2) / np.maximum(np.sum(d * d, axis=2), 1e-300), 0, 1)
    return float(np.max(np.min(np.linalg.norm(rel - t[..., None] * d, axis=2), axis=1)))


def _segments(xy: np.ndarray) -> np.ndarray:
    return np.stack([xy[:-1], xy[1:]], axis=1)


def test_simplified_lines_stay_within_the_tolerance_and_keep_their_ends() -> None:
    rng = np.random.default_rng(3)
    # a walk with a turn-back, a noisy stretch and a standing pause (repeated points)
    t = np.linspace(0, 1, 1500)
    walk = np.column_stack([np.sin(3 * t) * 2, np.cos(5 * t) - 1]) + rng.normal(0, 0.003, (1500, 2))
    walk[600:700] = walk[600]
    out_back = np.vstack([np.column_stack([t, 0 * t]), np.column_stack([t[::-1], 0 * t])])
    for xy in (walk, out_back):
        for tol in (0.0005, DRAW_TOLERANCE_M, 0.02):
            s = simplify_polyline(xy, tol)
            assert np.array_equal(s[0], xy[0]) and np.array_equal(s[-1], xy[-1])
            assert _max_distance(xy, _segments(s)) <= tol + 1e-12
    # the turn-back is kept: distance to the segment, not to the line
    s = simplify_polyline(out_back)
    assert len(s) == 3 and s[1, 0] == pytest.approx(1.0)
    assert len(simplify_polyline(np.column_stack([t, 2 * t]))) == 2  # a straight line
    smooth = np.column_stack([np.cos(t * np.pi), np.sin(t * np.pi)])  # a half circle of 1 m
    assert len(simplify_polyline(smooth)) < 40
    assert len(simplify_polyline(smooth[:2])) == 2 and len(simplify_polyline(smooth[:1])) == 1
    assert len(simplify_polyline(smooth, 0.0)) == len(smooth)  # no tolerance: all kept


def _rdp_one_span_at_a_time(xy: np.ndarray, tol: float) -> np.ndarray:
    """The textbook Ramer–Douglas–Peucker, one span at a time (the reference)."""
    keep = np.zeros(len(xy), dtype=bool)
    keep[[0, -1]] = True
    spans = [(0, len(xy) - 1)]
    while spans:
        i, j = spans.pop()
        if j <= i + 1:
            continue
        d, rel = xy[j] - xy[i], xy[i + 1 : j] - xy[i]
        if d @ d > 0:
            rel = rel - np.clip(rel @ d / (d @ d), 0, 1)[:, None] * d
        dist2 = np.einsum("ij,ij->i", rel, rel)
        k = int(np.argmax(dist2))
        if dist2[k] > tol * tol:
            keep[i + 1 + k] = True
            spans += [(i, i + 1 + k), (i + 1 + k, j)]
    return xy[keep]


def test_polylines_simplified_together_are_each_as_simplified_alone() -> None:
    rng = np.random.default_rng(11)
    lines = []
    for i in range(60):
        n = int(rng.integers(0, 400))
        d = 2 if i < 50 else 3  # one call's lines share their dimension
        xy = np.cumsum(rng.normal(0, 0.01, (n, d)), axis=0)
        if n > 10 and rng.random() < 0.3:
            xy[n // 3 : n // 2] = xy[n // 3]  # a pause: repeated points, ties in distance
        if n > 3 and rng.random() < 0.2:
            xy[-1] = xy[0]  # a closed loop: a span of zero length
        lines.append(xy)
    # two vertices equally far (1 m) from the span: the first is kept, and that decides the rest
    lines.append(np.array([[0.0, 0], [1, 1], [2, 1], [3, 0], [4, 0], [5, 0]]))
    flat, deep = lines[:50] + lines[60:], lines[50:60]
    for tol in (0.0005, DRAW_TOLERANCE_M, 0.05, 0.5):
        together = simplify_polylines(flat, tol) + simplify_polylines(deep, tol)
        assert len(together) == len(lines)
        for xy, got in zip(flat + deep, together, strict=True):
            want = _rdp_one_span_at_a_time(xy, tol) if len(xy) > 2 else xy
            np.testing.assert_array_equal(got, want)
            assert np.array_equal(simplify_polyline(xy, tol), want)


def test_ellipses_get_as_few_sides_as_keep_them_within_the_tolerance() -> None:
    for r in (0.001, 0.05, 0.3, 1.0, 5.0):
        n = ellipse_sides(r)
        assert 12 <= n <= 48
        if 12 < n < 48:
            assert r * (1 - math.cos(math.pi / n)) <= DRAW_TOLERANCE_M
            assert r * (1 - math.cos(math.pi / (n - 1))) > DRAW_TOLERANCE_M
    means = np.array([[0.0, 0.0], [1.0, 1.0]])
    covs = np.array([np.diag([0.01, 0.0025]), np.diag([0.25, 0.04])])  # 2σ radii 0.2, 1.0 m
    seg = ellipse_segments(means, covs, 0.005)
    assert len(seg) == ellipse_sides(0.2) + ellipse_sides(1.0)
    assert len(ellipse_segments(means, covs, 0.005, n=48)) == 96


def test_sensor_pose_maps_sensor_points_like_the_floor_fit(example: SimpleNamespace) -> None:
    f, ws = example.floor, example.workspace
    p = np.array([[0.3, -0.2, 2.5], [0.0, 0.0, 0.0]])
    T = example.sensor
    got = p @ T[:3, :3].T + T[:3, 3]
    want = f.to_floor(p)
    want[:, :2] = ws.apply(want[:, :2])
    np.testing.assert_allclose(got, want, atol=1e-9)
    assert T[2, 3] == pytest.approx(f.height_m)


# ---------------------------------------------------------------------------- the scene


def test_every_method_draws_and_updates_in_place(
    server: viser.ViserServer, example: SimpleNamespace
) -> None:
    scene = StudioScene(server)
    draw_all(scene, example)
    names = node_names(server)
    missing = [n for n in NODES if n not in names]
    assert not missing, missing
    assert {f"/demos/label_{i}" for i in range(5)} <= names
    handles = {n: server.scene.get_handle_by_name(n) for n in names}
    assert server.scene.get_handle_by_name("/sensor/kinect/label").text == "Kinect"
    assert server.scene.get_handle_by_name("/handles/goal/label").text == "goal"
    assert server.scene.get_handle_by_name("/demos/label_3").text == "c_shape/3"

    # a second round with other data: same nodes, same handles, new values
    run = example.run
    robot = server.scene.get_handle_by_name("/robot/base")
    pos0 = np.array(robot.position)
    draw_all(scene, example, k=len(run.t) - 1)
    scene.set_plan(example.plan.path + 0.1, example.plan.band_m)
    scene.set_skeleton(example.joints + 0.05, np.full(25, 2))
    scene.set_demos(example.tracks[:3], [True, False, True], ids=example.ids[:3])
    assert node_names(server) == names
    for n, h in handles.items():
        assert server.scene.get_handle_by_name(n) is h, n
    assert not np.allclose(robot.position, pos0)
    plan = server.scene.get_handle_by_name("/plan/path")
    np.testing.assert_allclose(plan.points[0, 0, :2], example.plan.path[0] + 0.1, atol=1e-5)
    bones = server.scene.get_handle_by_name("/skeleton/bones")
    assert bones.points.shape == (len(BONES), 2, 3)  # every joint tracked → every bone
    assert not server.scene.get_handle_by_name("/demos/label_4").visible
    trail = server.scene.get_handle_by_name("/trail/path")
    drawn = decimate(run.pose[:, :2], TRAIL_MAX_POINTS)
    assert 1 <= len(trail.points) <= len(drawn) - 1
    np.testing.assert_allclose(trail.points[0, 0, :2], drawn[0], atol=1e-5)
    np.testing.assert_allclose(trail.points[-1, 1, :2], drawn[-1], atol=1e-5)
    assert _max_distance(drawn, trail.points[:, :, :2]) <= DRAW_TOLERANCE_M + 1e-5


def test_skeleton_colours_and_hides_by_confidence(
    server: viser.ViserServer, example: SimpleNamespace
) -> None:
    scene = StudioScene(server)
    conf = np.full(25, 2)
    conf[3] = 0  # Head missing: its bone (Neck→Head) goes, the joint is not drawn
    conf[7] = 1  # HandLeft inferred
    j = example.joints.copy()
    j[19] = np.nan  # FootRight non-finite: treated as missing
    scene.set_skeleton(j, conf)
    pts = server.scene.get_handle_by_name("/skeleton/joints")
    bones = server.scene.get_handle_by_name("/skeleton/bones")
    assert len(pts.points) == 23
    n_bones = sum(1 for a, b in BONES if {a, b}.isdisjoint({3, 19}))
    assert len(bones.points) == n_bones
    assert len({tuple(c) for c in pts.colors}) == 2  # tracked and inferred
    scene.set_skeleton(None, None)
    assert not bones.visible and not pts.visible


def test_robot_wheels_steer_about_the_icr_and_spin(server: viser.ViserServer) -> None:
    p = load_bit6naza()
    scene = StudioScene(server)
    delta = math.radians(20.0)
    scene.set_robot(1.0, 2.0, 0.5, steer=delta)
    steer = [server.scene.get_handle_by_name(f"/robot/base/{w}_steer") for w in WHEEL_NAMES]
    wheel = [server.scene.get_handle_by_name(f"/robot/base/{w}_steer/wheel") for w in WHEEL_NAMES]

    def yaw(wxyz) -> float:
        w, _, _, z = wxyz
        return 2.0 * math.atan2(z, w)

    angles = [yaw(h.wxyz) for h in steer]
    assert angles[0] == pytest.approx(delta)  # inner front wheel: the command itself
    assert 0 < angles[3] < delta  # outer front turns less
    assert angles[1] == pytest.approx(0.0) and angles[4] == pytest.approx(0.0)
    assert angles[2] == pytest.approx(-delta) and angles[5] == pytest.approx(-angles[3])
    base = server.scene.get_handle_by_name("/robot/base")
    assert tuple(base.position) == pytest.approx((1.0, 2.0, 0.0))
    assert yaw(base.wxyz) == pytest.approx(0.5)
    # straight ahead at 0.18 m/s for 0.5 s: every wheel rolls 0.09 m = 1 rad at r = 0.09 m
    scene.set_robot(1.0, 2.0, 0.5, steer=0.0, speed=0.18, dt=0.5)
    for h in wheel:
        w, _, y, _ = h.wxyz
        assert 2.0 * math.atan2(y, w) == pytest.approx(0.09 / p.wheel_radius_m)
    scene.clear_run()
    assert not base.visible


def test_handles_stay_on_the_floor_and_report_throttled(server: viser.ViserServer) -> None:
    scene = StudioScene(server, handle_interval_s=10.0)
    seen: list[tuple[str, tuple[float, float]]] = []

    def on_move(which: str, xy: np.ndarray) -> None:
        seen.append((which, (float(xy[0]), float(xy[1]))))

    scene.set_handles(np.zeros(2), np.array([1.0, -1.0]), on_move=on_move)
    goal = server.scene.get_handle_by_name("/handles/goal")
    assert goal.active_axes == (True, True, False) and goal.disable_rotations
    # what viser does on a drag from the browser: the pose changes, then the callbacks run
    goal.position = (1.5, -1.0, 0.4)
    scene._handle_event("goal", "start")
    goal.position = (1.6, -1.1, 0.4)
    scene._handle_event("goal", "update")  # within the interval: dropped
    # while dragging, the server does not pull the handle back
    scene.set_handles(np.zeros(2), np.array([1.0, -1.0]), on_move=on_move)
    assert tuple(goal.position[:2]) == pytest.approx((1.6, -1.1))
    goal.position = (1.7, -1.2, 0.0)
    scene._handle_event("goal", "end")  # release: always reported
    assert seen == [("goal", (1.5, -1.0)), ("goal", (1.7, -1.2))]
    assert goal.position[2] == pytest.approx(0.01)  # back on the floor
    scene.set_handles(np.zeros(2), np.array([0.5, 0.5]), on_move=None)
    assert tuple(goal.position[:2]) == pytest.approx((0.5, 0.5))


def test_none_hides_and_layers_toggle(server: viser.ViserServer, example: SimpleNamespace) -> None:
    scene = StudioScene(server)
    draw_all(scene, example)
    scene.set_sensor(None)
    scene.set_cog(None)
    scene.set_gmm(None, None)
    scene.set_plan(None)
    scene.set_handles(None, None, on_move=None)
    scene.set_trail(None)
    scene.set_demos([], [])
    for n in ("/sensor/kinect", "/cog/marker", "/gmm/ellipses", "/plan/path", "/plan/band",
              "/handles/start", "/handles/goal", "/trail/path", "/demos/selected",
              "/demos/label_0"):  # fmt: skip
        assert not server.scene.get_handle_by_name(n).visible, n
    for layer in LAYERS:
        scene.set_visible(layer, False)
        assert not server.scene.get_handle_by_name(f"/{layer}").visible
        scene.set_visible(layer, True)
    with pytest.raises(ValueError, match="layer"):
        scene.set_visible("nope", True)


def test_the_floor_grid_is_lines_on_whole_cells_and_the_shadow_grid_only_with_shadows(
    server: viser.ViserServer,
) -> None:
    scene = StudioScene(server)
    get = server.scene.get_handle_by_name
    scene.place_grid((0.0, 0.0), 12.0)
    cells, sections = get("/floor/grid/cells").points, get("/floor/grid/sections").points
    # every line once: 12 m at 0.25 m is 49 lines a direction, 13 of them on whole metres
    assert cells.shape == (2 * 36, 2, 3) and sections.shape == (2 * 13, 2, 3)
    xs = np.concatenate([cells[:36, 0, 0], sections[:13, 0, 0]])
    np.testing.assert_allclose(np.sort(xs), np.arange(-6.0, 6.01, 0.25), atol=1e-6)
    np.testing.assert_allclose(sections[:13, 0, 0] % 1.0, 0.0, atol=1e-6)
    assert np.all(cells[:, :, 2] == 0) and np.abs(cells[:, :, :2]).max() == 6.0

    scene.frame_camera((0.3, -2.2), (2.6, 0.4))  # 2.6 m: 2·3 + 4 = 10 m, centred on (1, -1)
    assert tuple(get("/floor/grid").position) == (1.0, -1.0, 0.0)
    assert np.abs(get("/floor/grid/sections").points[:, :, :2]).max() == 5.0
    assert get("/floor/shadow_grid").width == 10.0
    scene.place_grid((0.0, 0.0), 6.5)  # rounded up to whole sections
    assert np.abs(get("/floor/grid/cells").points[:, :, :2]).max() == 3.5

    assert get("/floor/grid").visible and not get("/floor/shadow_grid").visible
    scene.set_shadows(True)
    assert not get("/floor/grid").visible and get("/floor/shadow_grid").visible
    scene.set_shadows(False)
    assert get("/floor/grid").visible and not get("/floor/shadow_grid").visible


def test_updates_from_many_threads(server: viser.ViserServer, example: SimpleNamespace) -> None:
    scene = StudioScene(server)
    run = example.run
    errors: list[BaseException] = []

    def worker(offset: int) -> None:
        try:
            for k in range(offset, len(run.t), 50):
                x, y, phi = run.pose[k]
                scene.set_robot(x, y, phi, steer=run.delta_cmd[k], speed=run.v_cmd[k], dt=0.01)
                scene.set_trail(run.pose[: k + 1, :2])
                scene.set_cog(run.pose[k, :2])
        except BaseException as exc:  # reported below
            errors.append(exc)

    threads = [threading.Thread(target=worker, args=(i,)) for i in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    assert node_names(server) >= {"/robot/base", "/trail/path", "/cog/marker"}


def test_a_long_trail_is_cheap(server: viser.ViserServer) -> None:
    scene = StudioScene(server)
    a = np.linspace(0, 20 * np.pi, 50_000)
    xy = np.column_stack([np.cos(a), np.sin(a)]) * np.linspace(0.1, 3, len(a))[:, None]
    t0 = time.perf_counter()
    for k in range(1000, len(a), 5000):
        scene.set_trail(xy[:k])
    per_call = (time.perf_counter() - t0) / 10
    trail = server.scene.get_handle_by_name("/trail/path")
    assert len(trail.points) <= TRAIL_MAX_POINTS - 1
    assert per_call < 0.05


# ---------------------------------------------------------------------------- a real browser


@pytest.mark.slow
@pytest.mark.skipif(not CHROMIUM.exists(), reason="needs Debian's Chromium at /usr/bin/chromium")
@pytest.mark.skipif(
    importlib.util.find_spec("playwright") is None, reason="needs the playwright package"
)
def test_the_scene_in_a_real_browser(server: viser.ViserServer, example: SimpleNamespace) -> None:
    """Everything drawn, rendered by headless Chromium; the screenshot goes to docs/img."""
    from playwright.sync_api import TimeoutError as PlaywrightTimeout

    scene = StudioScene(server)
    draw_all(scene, example)
    everything = np.vstack([*example.tracks, example.plan.path, example.sensor[None, :2, 3]])
    scene.frame_camera(everything.min(0), everything.max(0))
    out = ROOT / "docs" / "img" / "ui_scene.png"
    errors: list[str] = []
    with ui_browser.chromium(1280, 800) as ctx:
        page = ctx.pages[0]
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.goto(f"http://127.0.0.1:{server.get_port()}/?hideViserLogo")
        # labels are drawn on the canvas by a batched text renderer and do not all show up
        # in nodeRefFromName: their text is checked on the server side (above), their
        # look in the screenshot
        meshes = [n for n in NODES if not n.endswith("/label")]
        missing_js = "(names) => names.filter(n => !window.__viserMutable?.nodeRefFromName?.[n])"
        try:
            page.wait_for_function(
                f"(names) => ({missing_js})(names).length === 0", arg=meshes, timeout=30_000
            )
        except PlaywrightTimeout:
            pytest.fail(f"never in the page: {page.evaluate(missing_js, meshes)}")
        robot_x = page.evaluate(
            "() => window.__viserMutable.nodeRefFromName['/robot/base'].position.x"
        )
        # the software-rendering notice would cover the top left of the picture
        page.add_style_tag(content=".mantine-Notifications-root{display:none !important}")
        page.wait_for_timeout(2000)  # meshes load asynchronously; let a few frames render
        out.parent.mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(out))
    assert robot_x == pytest.approx(float(example.run.pose[len(example.run.t) // 2, 0]), abs=1e-4)
    assert not errors, errors
    import cv2

    img = cv2.imread(str(out))
    assert img is not None and img.shape[:2] == (800, 1280)
    assert img.std() > 10 and len(np.unique(img.reshape(-1, 3), axis=0)) > 500  # not blank
