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
