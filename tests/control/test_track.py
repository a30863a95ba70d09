"""Closed-loop tracking in quick form: targets, limits, offsets, reproducibility, fallbacks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from studio.control import MPCConfig, c_shape_path, make_compensator, track
from studio.control.gru import GRUCompensator, gru_step_numpy
from studio.control.mpc import LagMPC
from studio.robot import load_bit6naza

C = c_shape_path()
SUMMARY_KEYS = {
    "rms_lateral_m", "max_lateral_m", "rms_heading_deg", "max_heading_deg",
    "max_heading_deg_all", "step_us_median", "step_us_p99", "solve_us_median",
    "realtime_factor", "infeasible_steps", "constraint_violations", "duration_s",
}  # fmt: skip


def _run(**kw):  # type: ignore[no-untyped-def]
    kw.setdefault("duration_s", 14.0)  # covers the arc and the arc→straight junction
    return track(C, stop_at_end=False, **kw)


def test_summary_keys_exact() -> None:
    r = _run(duration_s=3.0)
    assert set(r.summary()) == SUMMARY_KEYS
    r = _run(duration_s=3.0, offset_start=True)
    assert set(r.summary()) == SUMMARY_KEYS | {"recovery_s", "overshoot_m"}


def test_straight_line_nominal() -> None:
    line = np.column_stack([np.linspace(0, 3, 31), np.zeros(31)])
    s = track(line, scenario="nominal", compensator="none").summary()
    assert s["max_lateral_m"] < 1e-4
    assert s["constraint_violations"] == 0


def test_seed_targets_on_c_shape() -> None:
    none = _run(scenario="seed", compensator="none").summary()
    dob = _run(scenario="seed", compensator="dob").summary()
    assert none["max_lateral_m"] <= 0.005
    assert dob["max_lateral_m"] <= 0.0005
    assert none["constraint_violations"] == dob["constraint_violations"] == 0


def test_field_targets_on_c_shape() -> None:
    s = _run(scenario="field", compensator="dob").summary()
    assert s["max_lateral_m"] <= 0.01
    assert s["max_heading_deg"] <= 1.0
    assert s["max_heading_deg_all"] <= 1.5
    assert s["constraint_violations"] == 0


@pytest.mark.parametrize("scenario", ["seed", "field"])
def test_offset_start_recovers(scenario: str) -> None:
    s = _run(scenario=scenario, compensator="dob", offset_start=True, duration_s=5.0).summary()
    assert s["recovery_s"] <= 2.5
    assert s["overshoot_m"] <= 0.005
    assert s["constraint_violations"] == 0


def test_limits_never_exceeded_even_when_saturating() -> None:
    r = _run(scenario="field", compensator="dob", offset_start=True, duration_s=4.0)
    rb = r.limits
    assert r.violations() == 0
    assert np.all(r.v_cmd <= rb.speed_max_mps) and np.all(r.v_cmd >= rb.speed_min_mps)
    assert np.all(r.delta_cmd <= rb.steer_max_rad + 1e-12)
    assert np.all(r.delta_cmd >= rb.steer_min_rad - 1e-12)
    assert np.max(np.abs(np.diff(r.delta_cmd))) <= rb.dsteer_max_rad + 1e-12


def test_reproducible_by_seed() -> None:
    a = _run(scenario="field", duration_s=2.0, seed=3)
    b = _run(scenario="field", duration_s=2.0, seed=3)
    c = _run(scenario="field", duration_s=2.0, seed=4)
    assert np.array_equal(a.pose, b.pose) and np.array_equal(a.v_cmd, b.v_cmd)
    assert not np.array_equal(a.pose, c.pose)


@pytest.mark.parametrize("solver", ["osqp", "daqp"])
def test_nan_and_infeasible_solves_fall_back_without_poisoning(solver: str) -> None:
    rb = load_bit6naza()
    mpc = LagMPC(rb, MPCConfig(solver=solver, try_unconstrained=False))
    key = mpc.speed_key(0.4)
    th = np.zeros(mpc.n_theta)
    th[7 : 7 + 25] = -0.4  # w1 = −v_r
    th[5] = 0.4  # u_prev at the reference speed
    good, info = mpc.solve(th, 1.0, key, "gentle")
    assert info.status == "qp"
    bad = th.copy()
    bad[1] = math.nan
    du, info = mpc.solve(bad, 1.0, key, "gentle")
    assert info.status == "fallback" and np.all(np.isfinite(du))
    # u_prev far outside the box with the increment limit: the hard rows cannot be met
    inf = th.copy()
    inf[5] = 5.0
    du, info = mpc.solve(inf, 1.0, key, "gentle")
    assert info.status == "fallback" and np.all(np.isfinite(du))
    again, info = mpc.solve(th, 1.0, key, "gentle")
    assert info.status == "qp"
    assert np.allclose(again, good, atol=1e-5)


def test_unconstrained_shortcut_equals_the_qp() -> None:
    rb = load_bit6naza()
    fast = LagMPC(rb, MPCConfig(solver="daqp"))
    slow = LagMPC(rb, MPCConfig(solver="daqp", try_unconstrained=False))
    key = fast.speed_key(0.4)
    th = np.zeros(fast.n_theta)
    th[7 : 7 + 25] = -0.4
    th[3] = th[5] = 0.4
    th[1] = 0.0002
    a, ia = fast.solve(th, 1.0, key, "gentle")
    b, ib = slow.solve(th, 1.0, key, "gentle")
    assert ia.status == "unconstrained" and ib.status == "qp"
    assert np.allclose(a, b, atol=1e-8)


def test_compensators_ranked_on_seed_scenario() -> None:
    out = {
        c: _run(scenario="seed", compensator=c, duration_s=6.0).summary()["rms_lateral_m"]
        for c in ("none", "dob", "rbf")
    }
    assert out["dob"] < out["none"]
    assert out["rbf"] <= out["none"] * 1.01  # the seed's learning rates barely move it


def test_gru_numpy_cell_matches_torch() -> None:
    torch = pytest.importorskip("torch")
    torch.manual_seed(0)
    g = torch.nn.GRU(2, 4, batch_first=True)
    x = torch.randn(1, 5, 2)
    with torch.no_grad():
        ref, _ = g(x)
    h = np.zeros(4)
    w = [
        p.detach().double().numpy()
        for p in (g.weight_ih_l0, g.weight_hh_l0, g.bias_ih_l0, g.bias_hh_l0)
    ]
    for t in range(5):
        h = gru_step_numpy(x[0, t].double().numpy(), h, *w)
    assert np.allclose(h, ref[0, -1].double().numpy(), atol=1e-6)


def test_untrained_gru_is_the_observer() -> None:
    comp = make_compensator("gru")
    assert isinstance(comp, GRUCompensator) and not comp.trained
    a = _run(scenario="seed", compensator=comp, duration_s=2.0).pose
    b = _run(scenario="seed", compensator="dob", duration_s=2.0).pose
    assert np.array_equal(a, b)


@pytest.mark.parametrize("controller", ["lqr", "pure_pursuit"])
def test_baselines_run(controller: str) -> None:
    s = _run(scenario="seed", controller=controller, duration_s=2.0).summary()
    assert s["max_lateral_m"] < 0.05
