"""The robot contract: both shipped models satisfy it, member by member; control/ needs no more.

A fake car with other dimensions, another steering law and another control period runs through
``control.track`` while every attribute the run reads is logged: the log must stay inside the
:class:`MobileRobot` protocol.
"""

from __future__ import annotations

import json
import math
import shutil

import numpy as np
import pytest

from studio.control import MPCConfig, c_shape_path, default_robot, track
from studio.control.mpc import LagMPC
from studio.control.pathio import robot_radii
from studio.errors import ConfigError
from studio.robot import (
    WHEEL_NAMES,
    ArmRobot,
    Bit6NazaParams,
    IKSolution,
    MobileRobot,
    RobotModel,
    SawyerModel,
    load_bit6naza,
    load_robot,
    load_sawyer,
    missing_members,
    protocol_members,
    robots,
)
from studio.robot import bit6naza as bit6naza_module
from studio.robot import sawyer as sawyer_module
from studio.robot.sawyer_mesh import NODE_NAMES as SAWYER_NODES

BIT = load_bit6naza()
SAW = load_sawyer()


def _own(protocol: type) -> set[str]:
    """The public members ``protocol`` itself declares (not its bases')."""
    return {n for n in vars(protocol) if not n.startswith("_")}


MOBILE_MEMBERS = set(protocol_members(MobileRobot))


class FakeCar:
    """A single-track (bicycle) car: κ = tan δ / L, L = 0.6 m, symmetric ±30° steering, T = 0.02 s.

    Not derived from anything of ours; ``seen`` logs every public attribute read, so a test can
    tell which members ``control/`` uses.
    """

    name = "fake_car"
    kind = "mobile"
    motion = "floor_path"
    description = None
    speed_min_mps = -0.3
    speed_max_mps = 0.8
    steer_min_rad = -math.radians(30.0)
    steer_max_rad = math.radians(30.0)
    dspeed_max_mps = 0.05
    dsteer_max_rad = 0.06
    control_period_s = 0.02

    def __init__(self, wheelbase_m: float = 0.6) -> None:
        self.seen: set[str] = set()
        self._L = wheelbase_m

    def __getattribute__(self, name: str):  # type: ignore[no-untyped-def]
        if not name.startswith("_") and name != "seen":
            object.__getattribute__(self, "seen").add(name)
        return object.__getattribute__(self, name)

    @property
    def curvature_min(self) -> float:
        return self.curvature_from_steer(self.steer_min_rad)

    @property
    def curvature_max(self) -> float:
        return self.curvature_from_steer(self.steer_max_rad)

    def curvature_from_steer(self, delta: float) -> float:
        return math.tan(delta) / self._L

    def steer_from_curvature(self, kappa: float) -> float:
        return math.atan(kappa * self._L)

    def dsteer_dcurvature_max(self) -> float:
        # dδ/dκ = L / (1 + (κL)²): largest at κ = 0
        return self._L

    def min_turn_radius(self) -> tuple[float, float]:
        return 1.0 / self.curvature_max, -1.0 / self.curvature_min

    def wheel_positions(self) -> np.ndarray:
        return np.array([[self._L, 0.0], [0.0, 0.0]])  # front, rear (on the centre line)

    def wheel_states(self, v: float, omega: float) -> tuple[np.ndarray, np.ndarray]:
        p = self.wheel_positions()
        vx, vy = v - omega * p[:, 1], omega * p[:, 0]
        return np.arctan2(vy, vx), np.hypot(vx, vy)

    def limits(self) -> dict[str, float]:
        return {"speed_max_mps": self.speed_max_mps}

    def glb(self) -> bytes:
        return b"glTF"


# ---------------------------------------------------------------------------- the protocols
def test_models_satisfy_their_protocols_and_no_other() -> None:
    assert isinstance(BIT, RobotModel) and isinstance(BIT, MobileRobot)
    assert not isinstance(BIT, ArmRobot)
    assert isinstance(SAW, RobotModel) and isinstance(SAW, ArmRobot)
    assert not isinstance(SAW, MobileRobot)
    assert isinstance(FakeCar(), MobileRobot)
    assert not isinstance(object(), RobotModel)
    # the protocols hold what the brief names
    assert {"name", "kind", "motion", "description", "limits", "glb"} == _own(RobotModel)
    assert set(protocol_members(MobileRobot)) == _own(MobileRobot) | _own(RobotModel)
    assert set(protocol_members(ArmRobot)) == _own(ArmRobot) | _own(RobotModel)
    assert missing_members(BIT, MobileRobot) == () and missing_members(SAW, ArmRobot) == ()
    assert "curvature_from_steer" in missing_members(SAW, MobileRobot)
    assert {
        "speed_min_mps", "speed_max_mps", "steer_min_rad", "steer_max_rad", "dspeed_max_mps",
        "dsteer_max_rad", "control_period_s", "curvature_min", "curvature_max",
        "curvature_from_steer", "steer_from_curvature", "dsteer_dcurvature_max",
        "min_turn_radius", "wheel_positions", "wheel_states",
    } == _own(MobileRobot)  # fmt: skip
    assert {
        "joint_names", "lower", "upper", "velocity_limits", "neutral", "forward", "ik",
        "limit_trajectory",
    } == _own(ArmRobot)  # fmt: skip


def test_common_members_of_both_models() -> None:
    for model, name, kind, motion, module, nodes in (
        (BIT, "bit6naza", "mobile", "floor_path", bit6naza_module, {"body", *WHEEL_NAMES}),
        (SAW, "sawyer", "arm", "joint_trajectory", sawyer_module, set(SAWYER_NODES)),
    ):
        assert (model.name, model.kind, model.motion) == (name, kind, motion)
        assert model.description == module.DEFAULT_DESCRIPTION and model.description.is_file()
        lim = model.limits()
        assert json.loads(json.dumps(lim)) == lim  # JSON-ready
        glb = model.glb()
        assert glb[:4] == b"glTF" and int.from_bytes(glb[8:12], "little") == len(glb)
        # the first chunk is the glTF JSON: the mesh's nodes are the model's parts
        n = int.from_bytes(glb[12:16], "little")
        assert glb[16:20] == b"JSON"
        assert nodes <= {nd.get("name") for nd in json.loads(glb[20 : 20 + n])["nodes"]}
    # built in code: no description file, and the field takes no part in equality
    assert Bit6NazaParams().description is None
    assert Bit6NazaParams() == BIT  # the shipped figures are the defaults
    assert hash(Bit6NazaParams()) == hash(BIT)
    # the GLB is the model's own mesh: other figures, another mesh
    assert Bit6NazaParams(track_m=0.6).glb() != BIT.glb()


def test_limits_dicts_carry_the_models_figures() -> None:
    lim = BIT.limits()
    assert lim == {k: getattr(BIT, k) for k in lim}
    assert set(lim) == {
        "speed_min_mps", "speed_max_mps", "steer_min_rad", "steer_max_rad", "dspeed_max_mps",
        "dsteer_max_rad", "control_period_s",
    }  # fmt: skip
    lim = SAW.limits()
    assert lim["joint_names"] == list(SAW.joint_names)
    assert np.array_equal(lim["lower_rad"], SAW.lower)
    assert np.array_equal(lim["upper_rad"], SAW.upper)
    assert np.array_equal(lim["velocity_rad_s"], SAW.velocity_limits)


def _check_mobile(r: MobileRobot) -> None:
    """Each member of :class:`MobileRobot` against what the protocol says of it."""
    assert r.speed_min_mps < 0 < r.speed_max_mps
    assert r.steer_min_rad < 0 < r.steer_max_rad
    assert r.dspeed_max_mps > 0 and r.dsteer_max_rad > 0 and r.control_period_s > 0
    # κ(δ): odd, increasing, κ(0) = 0; steer_from_curvature its inverse on the box
    d = np.linspace(r.steer_min_rad, r.steer_max_rad, 201)
    k = np.array([r.curvature_from_steer(float(x)) for x in d])
    assert r.curvature_from_steer(0.0) == 0.0
    assert np.all(np.diff(k) > 0)
    small = min(-r.steer_min_rad, r.steer_max_rad)
    for x in (0.1 * small, 0.5 * small, small):
        assert math.isclose(r.curvature_from_steer(-x), -r.curvature_from_steer(x))
    back = np.array([r.steer_from_curvature(float(x)) for x in k])
    assert np.allclose(back, d, atol=1e-12)
    assert r.curvature_min == r.curvature_from_steer(r.steer_min_rad) < 0
    assert r.curvature_max == r.curvature_from_steer(r.steer_max_rad) > 0
    # the largest dδ/dκ on the box, numerically, is bounded by the stated one
    slope = np.max(np.diff(d) / np.diff(k))
    assert slope <= r.dsteer_dcurvature_max() * (1 + 1e-6)
    assert slope >= 0.99 * r.dsteer_dcurvature_max()
    left, right = r.min_turn_radius()
    assert math.isclose(left, 1 / r.curvature_max) and math.isclose(right, -1 / r.curvature_min)
    # wheels: each rolls along its velocity about the ICR (v − ω y, ω x), no side slip
    p = r.wheel_positions()
    assert p.ndim == 2 and p.shape[1] == 2
    v, omega = 0.4, 0.4 * r.curvature_from_steer(0.2)
    ang, spd = r.wheel_states(v, omega)
    assert ang.shape == spd.shape == (p.shape[0],)
    vel = np.column_stack([v - omega * p[:, 1], omega * p[:, 0]])
    assert np.allclose(np.column_stack([np.cos(ang), np.sin(ang)]) * spd[:, None], vel)


def test_mobile_members_behave_on_both_mobile_robots() -> None:
    _check_mobile(BIT)
    _check_mobile(FakeCar())


def test_arm_members_behave() -> None:
    m: ArmRobot = SAW
    n = len(m.joint_names)
    assert n == 7 and len(set(m.joint_names)) == n
    assert m.lower.shape == m.upper.shape == m.velocity_limits.shape == (n,)
    assert np.all(m.lower < m.upper) and np.all(m.velocity_limits > 0)
    q0 = np.asarray(m.neutral)
    assert q0.shape == (n,) and np.all((q0 >= m.lower) & (q0 <= m.upper))
    # forward: batched, homogeneous frames, the end effector last
    rng = np.random.default_rng(0)
    qs = rng.uniform(0.8 * m.lower, 0.8 * m.upper, size=(5, n))
    F = m.forward(qs)
    assert F.shape[:1] == (5,) and F.shape[-2:] == (4, 4)
    assert np.allclose(F[..., 3, :], [0, 0, 0, 1])
    assert np.allclose(F[2], m.forward(qs[2]))
    # ik: a reachable flange pose found within the limits
    target = m.forward(qs[0])[-1]
    sol = m.ik(target, q0)
    assert isinstance(sol, IKSolution)
    assert sol.converged and sol.position_error_m < 1e-3
    assert np.all((sol.q >= m.lower - 1e-9) & (sol.q <= m.upper + 1e-9))
    assert np.allclose(m.forward(sol.q)[-1][:3, 3], target[:3, 3], atol=1e-3)
    # limit_trajectory: a too-fast trajectory beyond the limits comes back feasible
    t = np.linspace(0.0, 1.0, 51)
    wild = q0 + np.outer(np.sin(2 * np.pi * 3 * t), 4.0 * np.ones(n))
    out = m.limit_trajectory(wild, t)
    assert out.shape == wild.shape
    assert np.all((out >= m.lower - 1e-9) & (out <= m.upper + 1e-9))
    assert np.all(np.abs(np.diff(out, axis=0)) <= m.velocity_limits * np.diff(t)[:, None] + 1e-9)


# ---------------------------------------------------------------------------- the registry
def test_registry_lists_and_loads_both_robots(tmp_path) -> None:  # type: ignore[no-untyped-def]
    assert robots() == ("bit6naza", "sawyer")
    b, s = load_robot("bit6naza"), load_robot("sawyer")
    assert isinstance(b, Bit6NazaParams) and b == BIT and b.name == "bit6naza"
    assert isinstance(s, SawyerModel) and s == SAW and s.name == "sawyer"
    assert [load_robot(n).name for n in robots()] == list(robots())
    # another description file is read and remembered
    copy = tmp_path / "mine.json"
    shutil.copy(BIT.description, copy)
    assert load_robot("bit6naza", copy).description == copy
    with pytest.raises(ConfigError, match=r"unknown robot 'r2d2'.*bit6naza, sawyer") as err:
        load_robot("r2d2")
    assert err.value.field == "robot"


def test_control_defaults_to_the_bit6naza() -> None:
    assert default_robot() == BIT and default_robot().name == "bit6naza"
    assert robot_radii() == robot_radii(BIT)
    assert robot_radii(FakeCar())["min_radius_left_m"] == pytest.approx(0.6 / math.tan(math.pi / 6))


# ---------------------------------------------------------------------- control/ on the contract
def test_a_fake_mobile_robot_runs_through_control_track() -> None:
    car = FakeCar()
    path = c_shape_path(radius=1.5, duration_s=9.0)
    r = track(path, robot=car, scenario="nominal", compensator="dob", duration_s=9.0)
    assert r.limits is car
    # the run is the car's: its period, its boxes, its steering law
    assert np.allclose(np.diff(r.t), 0.02)
    assert r.violations() == 0
    assert np.all(np.abs(r.delta_cmd) <= math.radians(30.0) + 1e-9)
    turning = r.ref_curvature > 0.5 / 1.5
    assert turning.sum() > 50
    # on the arc δ follows the bicycle's atan(κ L), not the six-wheeler's law
    arc = np.median(r.delta_cmd[turning])
    assert arc == pytest.approx(math.atan(0.6 / 1.5), abs=0.02)
    assert abs(arc - BIT.steer_from_curvature(1 / 1.5)) > 0.05
    s = r.summary()
    assert s["max_lateral_m"] < 0.03 and s["constraint_violations"] == 0
    # everything control/ read of the robot is a member of the protocol
    assert car.seen <= MOBILE_MEMBERS, car.seen - MOBILE_MEMBERS
    assert {"curvature_from_steer", "steer_from_curvature", "control_period_s"} <= car.seen


def test_a_baseline_controller_takes_the_contract_too() -> None:
    from studio.bench.baselines import LQRTracker

    car = FakeCar()
    r = track(
        c_shape_path(duration_s=6.0), robot=car, controller=LQRTracker, duration_s=6.0,
        stop_at_end=False, compensator="none",
    )  # fmt: skip
    assert r.violations() == 0 and r.summary()["max_lateral_m"] < 0.05
    assert car.seen <= MOBILE_MEMBERS, car.seen - MOBILE_MEMBERS


def test_an_mpc_at_another_period_than_the_robot_is_refused() -> None:
    with pytest.raises(ConfigError, match="control period"):
        LagMPC(FakeCar(), MPCConfig(dt=0.01))


def test_an_arm_is_refused_by_track_with_what_it_lacks() -> None:
    with pytest.raises(ConfigError, match=r"SawyerModel lacks .*curvature_from_steer") as err:
        track(c_shape_path(duration_s=2.0), robot=SAW)  # type: ignore[arg-type]
    assert err.value.field == "robot"
