"""A reference the robot can hold (issue 11 §3): a curvature margin for the disturbance, the
least widening of the stretches that exceed it, and a report of where and why it departs.

The paths are human-like walks: figure-eights with lobes down to 0.7 m, loops back to the start,
hooks at both ends, and the real BVH walk of sessions/real.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from studio.control import curvature_limits, find_cusps, make_reference, track
from studio.control.scenarios import get_scenario
from studio.control.track import disturbance_design
from studio.robot import load_bit6naza

ROBOT = load_bit6naza()
REAL = Path(__file__).resolve().parents[2] / "sessions" / "real"
REAL_BVH = REAL / "pymo_AV_8Walk_Meredith_HVHA_Rep1.bvh.gz"


def figure_eight(r: float, ds: float = 0.01) -> np.ndarray:
    """Two circles of radius ``r`` through the origin: the left lobe first, then the right."""
    a = np.arange(0.0, 2 * math.pi, ds / r)
    left = np.column_stack([r * np.sin(a), r * (1 - np.cos(a))])
    right = np.column_stack([r * np.sin(a), -r * (1 - np.cos(a))])
    return np.vstack([left, right[1:], [[0.0, 0.0]]])


def loop(r: float, sense: float, ds: float = 0.01) -> np.ndarray:
    """A 1 m lead-in, then a full circle of radius ``r`` back to its start (+1 left, −1 right)."""
    lead = np.column_stack([np.arange(-1.0, 0.0, ds), np.zeros(round(1.0 / ds))])
    a = np.arange(0.0, 2 * math.pi, ds / r)
    return np.vstack([lead, np.column_stack([r * np.sin(a), sense * r * (1 - np.cos(a))])])


def hooked_line(hook_r: float = 0.05, length: float = 1.5, ds: float = 0.005) -> np.ndarray:
    """A straight with a 90° hook of radius ``hook_r`` at each end (a walker's first and last
    steps turning in place)."""
    a = np.linspace(0.0, math.pi / 2, 16)
    h = np.column_stack([hook_r * np.sin(a), hook_r * (1 - np.cos(a))])
    rot = np.array([[0.0, 1.0], [-1.0, 0.0]])  # the start hook ends heading +x
    start = (h - h[-1]) @ rot.T
    xs = np.arange(ds, length, ds)
    end = np.column_stack([length + hook_r * np.sin(a), -hook_r * (1 - np.cos(a))])[1:]
    return np.vstack([start, np.column_stack([xs, np.zeros_like(xs)]), end])


def _field_reference(path: np.ndarray, **kw: object):  # type: ignore[no-untyped-def]
    return make_reference(
        path, curvature_max=ROBOT.curvature_max, curvature_min=ROBOT.curvature_min,
        curvature_reserve=0.1, curvature_policy="smooth", turn_speed=0.51,
        **disturbance_design(get_scenario("field")), **kw,  # type: ignore[arg-type]
    )  # fmt: skip


def test_the_margin_is_the_disturbance_share_and_slowing_down_makes_it_larger() -> None:
    v = np.array([0.1, 0.3, 0.4, 0.5])
    lo, hi = curvature_limits(
        v, ROBOT.curvature_min, ROBOT.curvature_max, disturbance_rad_s=(0.0, 0.2),
        speed_gain=0.9, full_speed_mps=0.3, reserve=0.1,
    )  # fmt: skip
    # a left-turning disturbance takes d/v of the right turns, v the reference's (real) speed:
    # 0.2/0.4 = 0.5 1/m (not d/(g v): the controller already drives v, commanding v/ĝ)
    assert lo[2] == pytest.approx(ROBOT.curvature_min + 0.2 / 0.4)
    # and nothing of the left turns, where the feedback reserve (10 %) is what is kept
    assert hi == pytest.approx(np.full(4, 0.9 * ROBOT.curvature_max))
    # slower is worse (down to the fade speed), faster is better
    assert lo[0] == lo[1] > lo[2] > lo[3]
    # no disturbance: the reserve alone, both ways (as the 90 % of before)
    lo0, _ = curvature_limits(v, ROBOT.curvature_min, ROBOT.curvature_max, reserve=0.1)
    assert lo0 == pytest.approx(np.full(4, 0.9 * ROBOT.curvature_min))


def test_a_lobe_too_tight_for_the_disturbance_is_widened_and_reported() -> None:
    r = _field_reference(figure_eight(1.0))
    lo, _ = curvature_limits(
        np.full(1, 0.51), ROBOT.curvature_min, ROBOT.curvature_max, disturbance_rad_s=(0, 0.2),
        speed_gain=0.9, full_speed_mps=0.3, reserve=0.1,
    )  # fmt: skip
    # the right-hand lobe (against the disturbance) is widened to the band; the left is as given
    assert np.min(r.curvature) >= lo[0] - 0.02
    assert np.median(r.curvature[r.curvature > 0.5]) == pytest.approx(1.0, abs=0.02)
    (d,) = [d for d in r.departures if d.max_m > 0.05]
    assert d.turn == "right" and d.path_radius_m == pytest.approx(1.0, abs=0.05)
    assert d.drivable and 0.15 < d.max_m < 0.45
    assert "right on a 1.00 m radius" in d.reason and "disturbance" in d.reason
    # on that lobe the reference runs faster: the steering's authority grows with the speed
    assert np.max(r.speed) == pytest.approx(0.51)


def with_lead_out(path: np.ndarray, length: float = 1.0) -> np.ndarray:
    """``path`` then a straight along +x (a walk ends on a straight stretch, issue 11 §1)."""
    xs = np.arange(0.01, length, 0.01)
    return np.vstack([path, path[-1] + np.column_stack([xs, np.zeros_like(xs)])])


@pytest.mark.parametrize("r", [1.0, 0.7])
def test_the_widening_is_near_the_least_physics_allows(r: float) -> None:
    # A whole lobe of radius r that may turn no tighter than R: some point must move by at
    # least R − r (a curve turning 2π with |κ| ≤ 1/R is at least 2R wide every way). Before:
    # 35.3 cm and 91.3 cm (least squares moved the far side by about 2 (R − r)).
    ref = _field_reference(with_lead_out(figure_eight(r)))
    v = float(np.max(ref.speed))
    r_lim = 1 / (-ROBOT.curvature_min - 0.2 / v)  # the right turns' limit at the turn speed
    assert r_lim == pytest.approx(1.114, abs=0.005)  # was 1.17 m (the gain counted twice)
    assert all(d.drivable for d in ref.departures)
    assert r_lim - r - 0.005 < ref.departure_m < r_lim - r + 0.05
    # and the robot still starts where it is and stops at the goal
    path = with_lead_out(figure_eight(r))
    assert np.hypot(*(ref.path_xy[0] - path[0])) < 0.002
    assert np.hypot(*(ref.path_xy[-1] - path[-1])) < 0.002


def test_lobes_of_0_7_m_and_loops_are_made_drivable_or_left_alone() -> None:
    for path in (figure_eight(0.7), loop(0.8, -1.0)):
        r = _field_reference(path)
        assert all(d.drivable for d in r.departures)
        assert any(d.turn == "right" and d.max_m > 0.2 for d in r.departures)
    # a left loop of 0.8 m fits the left turns (0.71 m with the reserve): not moved
    r = _field_reference(loop(0.8, 1.0))
    assert r.departure_m < 0.005 and r.departures == ()


@pytest.mark.parametrize(
    ("name", "path"),
    [("figure-eight 1 m", figure_eight(1.0)), ("hooks at both ends", hooked_line())],
)  # fmt: skip
def test_the_robot_holds_the_reference_under_field(name: str, path: np.ndarray) -> None:
    # before: 2.3 cm and 4.2° on the figure-eight's right-hand lobe, the steering on its limit
    s = track(path, scenario="field", compensator="dob").summary()
    assert s["max_lateral_m"] < 0.01, name
    assert s["max_heading_deg"] < 1.0, name
    assert s["constraint_violations"] == 0, name
    if name == "hooks at both ends":  # hooks are smoothed away locally: a few cm
        assert s["reference_departure_m"] < 0.05
    for d in s["reference_departures"]:
        assert set(d) >= {"start_m", "end_m", "max_m", "turn", "reason", "drivable"}


def test_the_real_walk_is_held_and_its_departure_explained() -> None:
    # sessions/real's BVH walk (15 m, a figure-eight-like loop back to the start): its one
    # demonstration is the path the learned skill reproduces (issue 11 §2)
    from studio.pipeline import Pipeline

    demo = Pipeline.for_file(REAL_BVH).demonstrations().tracks[0][1]
    r = track(demo, scenario="field", compensator="dob")
    s = r.summary()
    assert s["max_lateral_m"] < 0.01 and s["max_heading_deg"] < 1.0
    # its tight right-hand lobe (about 0.7 m) cannot be held against a 0.2 rad/s disturbance:
    # the reference widens it (about 1.2 m at 0.51 m/s) and says so, where and why
    right = [d for d in s["reference_departures"] if d["turn"] == "right" and d["max_m"] > 0.05]
    assert right and right[0]["limit_radius_m"] > 1.1
    # by as little as it can: 19 cm (before: 45.7 cm, least squares and a 1.17 m limit)
    assert s["reference_departure_m"] < 0.25
    assert s["max_from_path_m"] == pytest.approx(s["reference_departure_m"], abs=0.01)


def test_without_a_disturbance_nothing_changes() -> None:
    r = make_reference(
        figure_eight(1.0), curvature_max=0.9 * ROBOT.curvature_max,
        curvature_min=0.9 * ROBOT.curvature_min, curvature_policy="smooth",
    )  # fmt: skip
    assert r.departure_m < 0.005


def test_cusps_are_found_where_a_path_reverses() -> None:
    xs = np.arange(0.0, 2.0, 0.01)
    out_and_back = np.vstack([np.column_stack([xs, 0.02 * np.sin(xs)]),
                              np.column_stack([xs[::-1], 0.02 * np.sin(xs[::-1])])])  # fmt: skip
    (c,) = find_cusps(out_and_back)
    assert c[0] == pytest.approx(2.0, abs=0.05)
    assert find_cusps(figure_eight(0.7)) == [] and find_cusps(hooked_line()) == []


def test_a_path_shorter_than_the_speed_up_ramp_is_tracked() -> None:
    """A short wiggle whose too-tight stretch asks for the speed-up (its ramp longer than the
    path): the cruise-speed window stays the path's length (was a broadcast error)."""
    from studio.pipeline import Pipeline

    xy = np.c_[np.linspace(0, 1, 20), 0.1 * np.sin(np.linspace(0, 3, 20))]
    pipe = Pipeline.for_path(xy, {"run.compensator": "none"})
    assert pipe.run_summary(pipe.run())["max_lateral_m"] < 0.05
