"""The simulated mobile robot, driven by a :class:`~studio.control.scenarios.Scenario`.

The plant is the kinematic model of a :class:`~studio.robot.contract.MobileRobot` (ẋ = v cos φ,
ẏ = v sin φ, φ̇ = ω, Li et al. 2021 eq. 35; ω = v κ(δ), eq. 28, κ the robot's
``curvature_from_steer``) with first-order actuators, integrated with RK4 at the control period
T. All randomness is drawn up front from ``numpy.random.default_rng(seed)``, so a scenario and
a seed fix the run bit for bit.

:func:`default_robot` is the one place in ``control/`` that names a robot: the BIT-6NAZA of the
mobile-robot paper, driven when a caller gives none.
"""

from __future__ import annotations

import math

import numpy as np

from studio.control.scenarios import Scenario, get_scenario
from studio.errors import ConfigError
from studio.robot.contract import MobileRobot, load_robot

__all__ = ["DEFAULT_ROBOT", "Plant", "Scenario", "default_robot", "get_scenario"]

#: The robot ``control/`` drives when a caller gives none (a name of ``studio.robot.robots()``).
DEFAULT_ROBOT = "bit6naza"


def default_robot() -> MobileRobot:
    """The :data:`DEFAULT_ROBOT`'s shipped description (read on every call, as before).

    Raises
    ------
    ConfigError
        The registered robot of that name is not a mobile robot.
    """
    robot = load_robot(DEFAULT_ROBOT)
    if not isinstance(robot, MobileRobot):
        raise ConfigError(f"the default robot {DEFAULT_ROBOT!r} is not a mobile robot")
    return robot


class Plant:
    """State ``[x, y, φ, v_act, δ_act]`` driven by commands ``(v_c, δ_c)``.

    Parameters
    ----------
    robot
        Turning model: its ``curvature_from_steer`` κ(δ).
    scenario
        Lag, gain, slip, disturbance, sensor noise.
    n_steps
        Number of steps the noise is drawn for.
    seed
        Seed of the noise.
    dt
        Period T [s].
    """

    def __init__(
        self,
        robot: MobileRobot,
        scenario: Scenario,
        *,
        n_steps: int,
        seed: int,
        dt: float,
    ) -> None:
        self.robot = robot
        self.sc = scenario
        self.dt = dt
        rng = np.random.default_rng(seed)
        # Drawn in a fixed order so that each stream is the same whatever the others do.
        self.n_yaw = rng.standard_normal(n_steps) * scenario.yaw_slip_rad_s
        self.n_speed = rng.standard_normal(n_steps) * scenario.speed_slip
        self.n_pos = rng.standard_normal((n_steps, 2)) * scenario.pos_sigma_m
        self.n_head = rng.standard_normal(n_steps) * scenario.heading_sigma_rad
        self.state = [0.0, 0.0, 0.0, 0.0, 0.0]
        #: The heading-rate disturbance the last :meth:`step` applied at its start [rad/s]:
        #: d(t) times the low-speed fade at the actual speed (the white yaw slip excluded).
        self.d_applied = 0.0
        self._kappa = robot.curvature_from_steer

    def reset(self, pose: tuple[float, float, float], v: float, delta: float) -> None:
        """Place the robot at ``pose`` with actuators at (v, δ)."""
        self.state = [float(pose[0]), float(pose[1]), float(pose[2]), float(v), float(delta)]

    def measure(self, k: int) -> tuple[float, float, float]:
        """Localisation at step k: the true pose plus the scenario's noise."""
        x, y, p = self.state[0], self.state[1], self.state[2]
        return (
            x + float(self.n_pos[k, 0]),
            y + float(self.n_pos[k, 1]),
            p + float(self.n_head[k]),
        )

    def step(self, k: int, t: float, v_cmd: float, delta_cmd: float) -> None:
        """Integrate one period [t, t + T] with RK4 under the commands (held).

        The state derivative is written out inline (no per-stage function calls or tuples but
        the robot's κ(δ)): this loop runs 2,000 times per simulated 20 s and is a third of the
        simulation's cost.
        """
        T = self.dt
        sc = self.sc
        x, y, p, va, da = self.state
        tau = sc.actuator_tau
        if tau <= 0:
            va, da = v_cmd, delta_cmd
        gain = sc.speed_gain * (1.0 + float(self.n_speed[k]))
        wn = float(self.n_yaw[k]) + sc.dist_bias
        amp, fr = sc.dist_amp, sc.dist_freq_rad_s
        kappa_of = self._kappa
        sin, cos = math.sin, math.cos
        inv_tau = 1.0 / tau if tau > 0 else 0.0
        inv_vf = 1.0 / sc.dist_full_speed_mps if sc.dist_full_speed_mps > 0 else 0.0
        d_mid = amp * sin(fr * (t + 0.5 * T))
        dists = (amp * sin(fr * t), d_mid, d_mid, amp * sin(fr * (t + T)))
        cs = (0.0, 0.5 * T, 0.5 * T, T)
        acc = [0.0, 0.0, 0.0, 0.0, 0.0]
        wts = (1.0, 2.0, 2.0, 1.0)
        kx = ky = kp = kv = kd = 0.0
        for i in range(4):
            c = cs[i]
            pi_ = p + c * kp
            vi = va + c * kv
            di = da + c * kd
            v = gain * vi
            kap = kappa_of(di)
            kx = v * cos(pi_)
            ky = v * sin(pi_)
            fade = min(abs(v) * inv_vf, 1.0) if inv_vf else 1.0
            kp = v * kap + (wn + dists[i]) * fade
            if i == 0:
                self.d_applied = (sc.dist_bias + dists[0]) * fade
            kv = (v_cmd - vi) * inv_tau
            kd = (delta_cmd - di) * inv_tau
            w = wts[i]
            acc[0] += w * kx
            acc[1] += w * ky
            acc[2] += w * kp
            acc[3] += w * kv
            acc[4] += w * kd
        h = T / 6.0
        self.state = [
            x + h * acc[0],
            y + h * acc[1],
            p + h * acc[2],
            va + h * acc[3],
            da + h * acc[4],
        ]
