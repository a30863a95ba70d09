"""The controller the plant sees: estimator → compensator → scheduled MPC → limited command."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from studio.control.compensators import Compensator, CompObs
from studio.control.estimator import EstimatorConfig, PoseEstimator
from studio.control.mpc import NU, NX, LagMPC, MPCConfig
from studio.control.reference import Reference
from studio.robot.contract import MobileRobot


@dataclass(frozen=True)
class Schedule:
    """Weight scheduling: switch to the aggressive weights when far off, back when close.

    Attributes
    ----------
    on_lateral_m, on_heading_rad
        Go aggressive when |e_y| or |e_ψ| exceeds either.
    off_lateral_m, off_heading_rad
        Go back to gentle when both are below these for ``hold_s``.
    hold_s
        Dwell time before going back [s] (hysteresis in time too, so noise cannot toggle it).
    boost_mps
        Extra path speed asked for while recovering [m/s] (0: none). Steering authority
        against a heading-rate disturbance is ``v κ_max − d``, and the lateral error closes at
        ``v sin e_ψ``: both grow with speed, and the error model (linearised at the reference
        speed) cannot see that, so the schedule asks for it. The reference is *re-timed*
        (the robot is allowed to get ahead of the clock along the same path) instead of being
        pulled back afterwards; the extra speed fades in and out at ``boost_accel`` and only
        applies in full at reference speeds of 0.3 m/s and more, fading to none at 0.2 m/s
        (never while starting or stopping).
    boost_accel
        Rate at which the extra speed is added and removed [m/s²].
    """

    on_lateral_m: float = 0.015
    on_heading_rad: float = math.radians(3.0)
    off_lateral_m: float = 0.004
    off_heading_rad: float = math.radians(1.0)
    hold_s: float = 0.5
    boost_mps: float = 0.15
    boost_accel: float = 1.0


class MPCTracker:
    """Closed-loop controller: one :meth:`step` per control period.

    Parameters
    ----------
    robot
        The robot (:class:`~studio.robot.contract.MobileRobot`): limits and turning model.
    reference
        The reference to follow.
    mpc_config
        MPC options.
    estimator_config
        The filter's noise model.
    compensator
        The disturbance compensator.
    schedule
        Weight scheduling thresholds (None: always the gentle weights).
    """

    def __init__(
        self,
        robot: MobileRobot,
        reference: Reference,
        *,
        mpc_config: MPCConfig,
        estimator_config: EstimatorConfig,
        compensator: Compensator,
        schedule: Schedule | None = None,
    ) -> None:
        self.robot = robot
        self.ref = reference
        self.cfg = mpc_config
        self.mpc = LagMPC(robot, mpc_config)
        self.est = PoseEstimator(estimator_config, mpc_config.dt)
        self.comp = compensator
        self.schedule = schedule
        N = mpc_config.horizon
        self.N = N
        T = mpc_config.dt
        pad = N + 1
        self._nvr = -np.concatenate([reference.speed, np.full(pad, reference.speed[-1])])
        self._nwr = -np.concatenate([reference.yaw_rate, np.full(pad, reference.yaw_rate[-1])])
        self._nk = -np.concatenate([reference.curvature, np.full(pad, reference.curvature[-1])])
        self._K = len(reference)
        # Re-timing: the reference sample in use is k + lead (lead ≥ 0 grows while the
        # recovery boost runs); vb is the extra path speed now [m/s].
        self._lead = 0.0
        self._vb = 0.0
        self._xr = reference.x.tolist()
        self._yr = reference.y.tolist()
        self._hr = reference.heading.tolist()
        self._vr_list = reference.speed.tolist()
        tau = mpc_config.tau
        self._a = math.exp(-T / tau) if tau > 0 else 0.0
        self.dk_max = self.mpc.dk_max
        self.k_min, self.k_max = self.mpc.k_min, self.mpc.k_max
        self.theta = np.zeros(self.mpc.n_theta)
        self.which = "gentle"
        self._calm_since = 0.0
        # Command and actuator-model states (speed in command units).
        self.v_prev = float(reference.speed[0])
        self.k_prev = float(reference.curvature[0])
        self.va = self.v_prev
        self.ka = self.k_prev
        self._va_mid = self.va
        self._ka_mid = self.ka
        self._phi_prev = 0.0
        self.last_info = None
        self.last_errors = (0.0, 0.0, 0.0)
        self.d_hat = 0.0
        # Build the QPs and filter gains of every speed bin the run can visit now, not inside
        # the (timed) loop: the reference's speeds, plus the recovery boost above them.
        t0 = time.perf_counter()
        mpc = self.mpc
        keys = {mpc.speed_key(v) for v in np.unique(np.round(reference.speed, 3))}
        which: tuple[str, ...] = ("gentle",)
        if schedule is not None:
            which = ("gentle", "aggressive")
            vmax = 0.9 * robot.speed_max_mps * 1.5  # the gain estimate is clamped to ≤ 1.5
            keys |= {
                mpc.speed_key(min(v + schedule.boost_mps, vmax))
                for v in np.unique(np.round(reference.speed, 3))
                if v >= 0.2
            }
        mpc.prebuild(keys, which)
        for key in keys:
            self.est.gain(key, key * mpc_config.speed_bin)
        key0 = mpc.speed_key(float(reference.speed[0]))
        self.est.gain(key0, key0 * mpc_config.speed_bin)  # the first step's bin is current
        self.setup_s = time.perf_counter() - t0

    def initial_command(self) -> tuple[float, float]:
        """(v, δ) the actuators are assumed to hold at the start: the reference's."""
        return self.v_prev, self.robot.steer_from_curvature(self.k_prev)

    def step(self, k: int, z: tuple[float, float, float]) -> tuple[float, float]:
        """One control step.

        Parameters
        ----------
        k
            Step index (the reference sample).
        z
            Measured pose (x [m], y [m], φ [rad]).

        Returns
        -------
        v_cmd, delta_cmd
            Speed [m/s] and inner-front-wheel steering [rad], within the box and increment
            limits whatever happened inside.
        """
        est = self.est
        T = self.cfg.dt
        # the reference sample in use (re-timed by the recovery boost, see Schedule)
        kr = min(k + int(self._lead + 0.5), self._K - 1)
        vr = self._vr_list[kr]
        vb = self._boost(vr) if self.schedule is not None else 0.0
        key = self.mpc.speed_key(vr + vb)
        v0 = key * self.cfg.speed_bin
        if not est.started:
            est.reset(z)
            self._phi_prev = est.phi
        else:
            est.predict(self._va_mid, self._ka_mid)
        est.update(z, est.gain(key, v0))
        g = est.g
        residual = (est.phi - self._phi_prev) / T - g * self._va_mid * self._ka_mid
        self._phi_prev = est.phi
        hr = self._hr[kr]
        c, s = math.cos(hr), math.sin(hr)
        dx, dy = est.x - self._xr[kr], est.y - self._yr[kr]
        e_s = c * dx + s * dy
        e_y = -s * dx + c * dy
        e_p = (est.phi - hr + math.pi) % (2 * math.pi) - math.pi
        self.last_errors = (e_s, e_y, e_p)
        d_hat, dd_hat = self.comp.update(
            CompObs(k, k * T, T, residual, est.d, est.dd, e_s, e_y, e_p, vr)
        )
        self.d_hat = d_hat
        if self.schedule is not None:
            self._update_schedule(k * T, e_y, e_p)
        th = self.theta
        th[0] = e_s
        th[1] = e_y
        th[2] = e_p
        th[3] = g * self.va
        th[4] = self.ka
        th[NX] = g * self.v_prev
        th[NX + 1] = self.k_prev
        N = self.N
        o = NX + NU
        if vb > 0.0 and vr > 0.05:
            # the path driven faster: w1 = −(v_r + v_b), w2 = −(v_r + v_b) κ_r
            th[o : o + N] = self._nvr[kr : kr + N] - vb
            th[o + N : o + 2 * N] = self._nk[kr : kr + N] * (vr + vb)
            self._lead += vb / vr
        else:
            th[o : o + N] = self._nvr[kr : kr + N]
            th[o + N : o + 2 * N] = self._nwr[kr : kr + N]
        th[o + 2 * N] = d_hat
        th[o + 2 * N + 1] = dd_hat
        du, info = self.mpc.solve(th, g, key, self.which)
        self.last_info = info
        # Project onto the limits (a no-op for a solved QP; it is what makes a fallback safe).
        r = self.robot
        dv_max = r.dspeed_max_mps
        v = self.v_prev + min(max(du[0] / g, -dv_max), dv_max)
        v = min(max(v, r.speed_min_mps), r.speed_max_mps)
        kap = self.k_prev + min(max(du[1], -self.dk_max), self.dk_max)
        kap = min(max(kap, self.k_min), self.k_max)
        self.v_prev, self.k_prev = v, kap
        a = self._a
        va_new = a * self.va + (1 - a) * v
        ka_new = a * self.ka + (1 - a) * kap
        self._va_mid = 0.5 * (self.va + va_new) if a > 0 else v
        self._ka_mid = 0.5 * (self.ka + ka_new) if a > 0 else kap
        self.va, self.ka = va_new, ka_new
        delta = r.steer_from_curvature(kap)
        return v, min(max(delta, r.steer_min_rad), r.steer_max_rad)

    def _boost(self, vr: float) -> float:
        """The recovery boost [m/s] for this step, rate-limited towards its target."""
        sc = self.schedule
        assert sc is not None
        # full above 0.3 m/s, none below 0.2 m/s, linear between (no jump while decelerating)
        fade = min(max((vr - 0.2) / 0.1, 0.0), 1.0)
        target = sc.boost_mps * fade if self.which == "aggressive" else 0.0
        # never ask for more than 90 % of the top speed (effective units)
        target = min(target, max(0.9 * self.est.g * self.robot.speed_max_mps - vr, 0.0))
        step = sc.boost_accel * self.cfg.dt
        self._vb = min(max(target, self._vb - step), self._vb + step)
        return self._vb

    def _update_schedule(self, t: float, e_y: float, e_p: float) -> None:
        sc = self.schedule
        assert sc is not None
        if self.which == "gentle":
            if abs(e_y) > sc.on_lateral_m or abs(e_p) > sc.on_heading_rad:
                self.which = "aggressive"
                self._calm_since = math.inf
        else:
            calm = abs(e_y) < sc.off_lateral_m and abs(e_p) < sc.off_heading_rad
            if not calm:
                self._calm_since = math.inf
            elif self._calm_since == math.inf:
                self._calm_since = t
            elif t - self._calm_since >= sc.hold_s:
                self.which = "gentle"

    def timed_step(self, k: int, z: tuple[float, float, float]) -> tuple[float, float, float]:
        """:meth:`step` plus its duration [s] as a third value."""
        t0 = time.perf_counter()
        v, d = self.step(k, z)
        return v, d, time.perf_counter() - t0
