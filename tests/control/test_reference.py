"""Reference generation: arc-length resampling, limits, smoothing of a noisy path."""

from __future__ import annotations

import numpy as np
import pytest

from studio.control import c_shape_path, make_reference
from studio.errors import ControlError


def test_c_shape_reference_curvature_speed_and_timing() -> None:
    r = make_reference(c_shape_path(), speed=0.4, duration_s=20, stop_at_end=False)
    assert len(r) == 2001
    assert np.allclose(r.speed, 0.4)
    assert np.allclose(r.curvature[50:1000], 1 / 1.5, atol=1e-3)
    assert np.allclose(r.curvature[1300:], 0.0, atol=1e-3)
    step = np.hypot(np.diff(r.x), np.diff(r.y))
    assert np.allclose(step, 0.004, atol=2e-5)


def test_accel_and_lateral_accel_limits_hold() -> None:
    r = make_reference(c_shape_path(radius=1.0), speed=0.6, accel_max=0.5, lat_accel_max=0.2,
                       start_at_rest=True, stop_at_end=True)  # fmt: skip
    a = np.diff(r.speed) / r.dt
    assert np.max(np.abs(a)) <= 0.5 + 1e-3
    assert np.max(r.speed**2 * np.abs(r.curvature)) <= 0.2 + 1e-3
    assert r.speed[0] == 0.0 and r.speed[-1] == 0.0


def test_noisy_path_gives_smooth_curvature() -> None:
    rng = np.random.default_rng(0)
    s = np.linspace(0, 4, 400)
    clean = np.column_stack([s, 0.3 * np.sin(s)])
    noisy = clean + rng.normal(0, 0.003, clean.shape)
    raw = np.gradient(np.unwrap(np.arctan2(*np.gradient(noisy, axis=0)[:, ::-1].T)), s)
    r = make_reference(noisy, smooth_m=0.05, curvature_smooth_m=0.1)
    assert np.std(np.diff(r.curvature)) < 0.05 * np.std(np.diff(raw))
    assert np.max(np.abs(r.curvature)) < 0.5


def test_too_tight_a_turn_is_refused() -> None:
    with pytest.raises(ControlError, match="radius"):
        make_reference(c_shape_path(radius=0.5), curvature_max=1 / 0.8)


def test_start_hook_is_smoothed_until_the_robot_can_follow_it() -> None:
    # a learned path's start-up hook: 1 cm sideways, then a straight 2 m
    hook = np.array([[0.0, 0.0], [0.003, 0.008], [0.006, 0.01]])
    line = np.column_stack([np.linspace(0.01, 2.0, 100), np.full(100, 0.01)])
    path = np.vstack([hook, line])
    r = make_reference(path, curvature_max=1.0, curvature_policy="smooth")
    assert np.max(np.abs(r.curvature)) <= 1.0 + 1e-9


def test_heading_agrees_with_the_geometry_at_curved_ends() -> None:
    # a path that starts and ends on an arc of radius 1.1 m: the heading continued along the
    # osculating circle must be the tangent of the positions there too (it was off by 5°)
    a = np.linspace(0.0, 1.5, 400)
    arc = 1.1 * np.column_stack([np.sin(a), 1 - np.cos(a)])
    from studio.control.metrics import lateral_to_path

    r = make_reference(arc, smooth_m=0.1, curvature_smooth_m=0.1)
    _, tangent, _ = lateral_to_path(np.column_stack([r.x, r.y]), r.path_xy, r.path_s, r.s)
    assert np.max(np.abs(np.degrees(tangent - r.heading))) < 0.1
    assert abs(r.curvature[0] - 1 / 1.1) < 0.05 and abs(r.curvature[-1] - 1 / 1.1) < 0.05


def test_asymmetric_curvature_limits() -> None:
    # 1/1.3 m left is allowed with a left limit of 1.0 1/m, refused as a right turn
    left = c_shape_path(radius=1.3)
    make_reference(left, curvature_max=1.0, curvature_min=-0.5)
    with pytest.raises(ControlError, match="radius"):
        make_reference(c_shape_path(radius=1.3, direction="right"), curvature_max=1.0,
                       curvature_min=-0.5)  # fmt: skip


def _hooked_arc() -> np.ndarray:
    """A left arc of R = 1.5 m (κ 0.67) after a tight start-up hook (R 0.1 m, 25°)."""
    a = np.linspace(0.0, np.radians(25), 30)
    hook = 0.1 * np.column_stack([np.sin(a), 1 - np.cos(a)])
    h0, p0 = a[-1], hook[-1]
    b = np.linspace(0.0, 2.5 / 1.5, 800)[1:]
    c = p0 + 1.5 * np.array([-np.sin(h0), np.cos(h0)])
    arc = c + 1.5 * np.column_stack([np.sin(h0 + b), -np.cos(h0 + b)])
    return np.vstack([hook, arc])


def test_smoothing_is_local_to_the_too_tight_stretch() -> None:
    # before: the whole path was smoothed wider until the hook fitted, and the arc 1 m further
    # on shrank by σ²/2R (several mm); now only the hook's neighbourhood moves
    from studio.control.metrics import lateral_to_path
    from studio.control.reference import resample_path

    path = _hooked_arc()
    r = make_reference(path, curvature_max=1.0, curvature_policy="smooth")
    assert np.max(r.curvature) <= 1.0 + 1e-9
    raw, s = resample_path(path, 0.002)
    dep = np.abs(lateral_to_path(r.path_xy, raw, s, r.path_s, window_m=0.5)[0])
    far = r.path_s > 1.0
    assert np.max(dep[far]) < 2e-4
    assert np.max(dep) < 0.01


def test_a_slightly_too_tight_bend_moves_the_path_by_millimetres() -> None:
    # a 0.4 m stretch at κ 1.5 inside a gentle curve, against a limit of 1.4: a few mm of
    # offset fix it (smoothing the whole path wider moved it by ~2 cm)
    from studio.control.metrics import lateral_to_path
    from studio.control.reference import resample_path

    s = np.arange(0.0, 3.0, 0.002)
    kappa = 0.8 + 0.7 * np.exp(-(((s - 1.5) / 0.2) ** 4))
    heading = np.concatenate([[0.0], np.cumsum(kappa[:-1] * 0.002)])
    path = np.column_stack([np.cumsum(np.cos(heading)), np.cumsum(np.sin(heading))]) * 0.002
    r = make_reference(path, curvature_max=1.4, curvature_policy="smooth")
    assert np.max(r.curvature) <= 1.4 + 1e-9
    raw, rs = resample_path(path, 0.002)
    dep = np.abs(lateral_to_path(r.path_xy, raw, rs, r.path_s, window_m=0.5)[0])
    assert np.max(dep) < 0.005
    # the curvature command stays gentle: well inside the 0.152 1/m per 4 mm step the MPC has
    assert np.max(np.abs(np.diff(r.curvature))) < 0.05


def test_too_short_path_names_the_minimum() -> None:
    with pytest.raises(ControlError, match=r"at least 0\.004 m"):
        make_reference(np.array([[0.0, 0.0], [0.003, 0.0]]))
