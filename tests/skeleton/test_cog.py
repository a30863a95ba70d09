"""Centre of gravity: de Leva's table, fallbacks, equivariance."""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from studio.errors import ConfigError, DataError
from studio.skeleton.cog import (
    COG_FULL,
    COG_NONE,
    COG_PARTIAL,
    COG_PELVIS,
    DE_LEVA_1996_FEMALE,
    DE_LEVA_1996_MALE,
    centre_of_gravity,
)
from studio.skeleton.model import JOINT_INDEX, N_JOINTS
from studio.skeleton.synth import body_joints


@lru_cache(maxsize=1)
def upright(height: float = 1.75) -> np.ndarray:
    """``(1, 25, 3)`` a synthetic upright person at the origin facing +x (floor frame)."""
    state = {
        "pelvis": np.zeros((1, 2)),
        "bob": np.zeros(1),
        "heading": np.zeros(1),
        "foot_l": np.array([[0.0, 0.1, 0.0]]),
        "foot_r": np.array([[0.0, -0.1, 0.0]]),
        "fh_l": np.zeros(1),
        "fh_r": np.zeros(1),
        "arm": np.zeros((1, 2)),
        "lean": np.zeros(1),
    }
    return body_joints(state, height)


def test_mass_fractions_add_up() -> None:
    assert sum(s.mass_fraction for s in DE_LEVA_1996_MALE) == pytest.approx(1.0, abs=1e-9)
    assert sum(s.mass_fraction for s in DE_LEVA_1996_FEMALE) == pytest.approx(0.9999, abs=1e-9)
    assert len(DE_LEVA_1996_MALE) == 14
    trunk = next(s for s in DE_LEVA_1996_MALE if s.name == "trunk")
    assert (trunk.mass_fraction, trunk.com_fraction) == (0.4346, 0.5138)


def test_upright_cog_is_between_the_hips_at_about_55_percent_of_stature() -> None:
    res = centre_of_gravity(upright())
    c = res.points[0]
    assert res.method[0] == COG_FULL and res.mass_fraction[0] == pytest.approx(1.0)
    assert abs(c[1]) < 1e-9  # symmetric left-right
    assert 0.52 * 1.75 < c[2] < 0.60 * 1.75  # adult CoG height is about 0.55 H
    assert abs(c[0]) < 0.05


def test_missing_joints_fall_back_sensibly() -> None:
    p = upright().copy()
    full = centre_of_gravity(p).points[0]
    hand = p.copy()
    hand[0, JOINT_INDEX["HandLeft"]] = np.nan  # falls back to the wrist
    r = centre_of_gravity(hand)
    assert r.method[0] == COG_FULL and np.linalg.norm(r.points[0] - full) < 0.005
    arm = p.copy()
    arm[0, [JOINT_INDEX["ElbowLeft"], JOINT_INDEX["WristLeft"], JOINT_INDEX["HandLeft"]]] = np.nan
    r = centre_of_gravity(arm)
    assert r.method[0] == COG_PARTIAL and np.linalg.norm(r.points[0] - full) < 0.02
    leg = p.copy()
    leg[0, [JOINT_INDEX["KneeLeft"], JOINT_INDEX["AnkleLeft"], JOINT_INDEX["FootLeft"]]] = np.nan
    r = centre_of_gravity(leg)
    assert r.method[0] == COG_PELVIS
    assert np.allclose(
        r.points[0], 0.5 * (p[0, JOINT_INDEX["HipLeft"]] + p[0, JOINT_INDEX["HipRight"]])
    )
    r = centre_of_gravity(np.full((2, N_JOINTS, 3), np.nan))
    assert (r.method == COG_NONE).all() and np.isnan(r.points).all()


@settings(max_examples=30, deadline=None)
@given(
    shift=st.tuples(*[st.floats(-5, 5)] * 3),
    angle=st.floats(-math.pi, math.pi),
    female=st.booleans(),
)
def test_cog_moves_with_the_body(
    shift: tuple[float, float, float], angle: float, female: bool
) -> None:
    c, s = math.cos(angle), math.sin(angle)
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    p = upright()
    sex = "female" if female else "male"
    moved = centre_of_gravity(p @ rot.T + shift, sex=sex).points
    assert np.allclose(moved, centre_of_gravity(p, sex=sex).points @ rot.T + shift, atol=1e-9)


def test_bad_arguments() -> None:
    with pytest.raises(DataError, match="positions must be"):
        centre_of_gravity(np.zeros((3, 24, 3)))
    with pytest.raises(ConfigError, match="sex"):
        centre_of_gravity(upright(), sex="other")  # type: ignore[arg-type]
