"""Baseline controllers for the benchmark: rebuilt MPC, LQR, pure pursuit.

They share :class:`studio.control.tracker.MPCTracker`'s step interface (``step(k, z) → (v, δ)``
and the attributes the run loop logs) and use the measured pose directly (no estimator).

- :class:`RebuiltMPC`: the straightforward condensed LTV-MPC of seed eq. 36–41 written the usual
  way: every step it linearises the world-frame error model about the reference heading
  (``A = [[1, 0, −v T sin φ_r], [0, 1, v T cos φ_r], [0, 0, 1]]``), condenses it over the
  horizon in numpy, solves the DARE for the terminal cost and sets up a new OSQP problem.
- :class:`LQRTracker`: the infinite-horizon LQR of the path-frame model, command clipped to the
  limits (its raw command is recorded, so a broken increment limit shows).
- :class:`PurePursuit`: geometric look-ahead steering (Nav2's default look-ahead is 0.6 m).
"""

from __future__ import annotations

import math
import time

import numpy as np
import osqp
import scipy.linalg as sla
import scipy.sparse as sp

from studio.control.metrics import lateral_to_path
from studio.control.mpc import SolveInfo
from studio.control.reference import Reference
from studio.robot.bit6naza import Bit6NazaParams


class _NoEstimate:
    """Stands in for the estimator in the run log."""

    def __init__(self) -> None:
        self.x = self.y = self.phi = self.d = self.dd = 0.0
        self.g = 1.0


class _Base:
    which = "gentle"
    d_hat = 0.0

    def __init__(self, robot: Bit6NazaParams, reference: Reference) -> None:
        self.robot = robot
        self.ref = reference
        self.est = _NoEstimate()
        self.v_prev = float(reference.speed[0])
        self.k_prev = float(reference.curvature[0])
        self.last_info = SolveInfo("unconstrained", 0.0)
        self.dk_max = robot.dsteer_max_rad / robot.dsteer_dcurvature_max()
        self.raw_violations = 0

    def initial_command(self) -> tuple[float, float]:
        return self.v_prev, self.robot.steer_from_curvature(self.k_prev)

    def _apply(self, v: float, kap: float) -> tuple[float, float]:
        r = self.robot
        raw_bad = (
            abs(v - self.v_prev) > r.dspeed_max_mps + 1e-9
            or abs(kap - self.k_prev) > self.dk_max + 1e-9
        )
        self.raw_violations += int(raw_bad)
        v = self.v_prev + min(max(v - self.v_prev, -r.dspeed_max_mps), r.dspeed_max_mps)
        v = min(max(v, r.speed_min_mps), r.speed_max_mps)
        kap = self.k_prev + min(max(kap - self.k_prev, -self.dk_max), self.dk_max)
        kap = min(max(kap, r.curvature_min), r.curvature_max)
        self.v_prev, self.k_prev = v, kap
        return v, r.steer_from_curvature(kap)

    def _ref(self, k: int) -> tuple[float, float, float, float, float]:
        i = min(k, len(self.ref) - 1)
        R = self.ref
        return (
            float(R.x[i]),
            float(R.y[i]),
            float(R.heading[i]),
            float(R.speed[i]),
            float(R.curvature[i]),
        )


class RebuiltMPC(_Base):
    """Condensed LTV-MPC rebuilt from scratch every step (the straightforward way).

    Parameters
    ----------
    robot, reference
        As for the MPC.
    horizon, control_horizon
        N and N_c.
    q, r
        Diagonal state weights (x, y, φ errors) and input-increment weights (v, κ).
    """

    def __init__(
        self,
        robot: Bit6NazaParams,
        reference: Reference,
        *,
        horizon: int = 25,
        control_horizon: int = 10,
        q: tuple[float, float, float] = (2e5, 2e5, 2e4),
        r: tuple[float, float] = (1e2, 1e1),
    ) -> None:
        super().__init__(robot, reference)
        self.N, self.Nc = horizon, control_horizon
        self.Q = np.diag(q)
        self.R = np.diag(r)
        self.T = robot.control_period_s

    def step(self, k: int, z: tuple[float, float, float]) -> tuple[float, float]:
        """Linearise, condense, solve the DARE, set up OSQP, solve: all inside the step."""
        t0 = time.perf_counter()
        N, Nc, T = self.N, self.Nc, self.T
        xr, yr, pr, vr, kr = self._ref(k)
        e0 = np.array([z[0] - xr, z[1] - yr, (z[2] - pr + math.pi) % (2 * math.pi) - math.pi])
        # Δu-augmented: state [e; u_prev − u_ref], input Δu
        A = np.array([[1, 0, -vr * T * math.sin(pr)], [0, 1, vr * T * math.cos(pr)], [0, 0, 1.0]])
        B = np.array([[T * math.cos(pr), 0], [T * math.sin(pr), 0], [kr * T, vr * T]])
        Aa = np.block([[A, B], [np.zeros((2, 3)), np.eye(2)]])
        Ba = np.vstack([B, np.eye(2)])
        Qa = sla.block_diag(self.Q, 1e-9 * np.eye(2))
        P = sla.solve_discrete_are(Aa, Ba, Qa, self.R)
        x0 = np.concatenate([e0, [self.v_prev - vr, self.k_prev - kr]])
        nx, nu = 5, 2
        Phi = np.zeros((N * nx, nx))
        Gam = np.zeros((N * nx, Nc * nu))
        pw = [np.eye(nx)]
        for _ in range(N):
            pw.append(Aa @ pw[-1])
        AB = [p @ Ba for p in pw]
        for i in range(N):
            Phi[i * nx : (i + 1) * nx] = pw[i + 1]
            for j in range(min(i, Nc - 1) + 1):
                # Δu_j enters at step j and stays in u_prev (Δu = 0 after N_c)
                Gam[i * nx : (i + 1) * nx, j * nu : (j + 1) * nu] = AB[i - j]
        Qb = sla.block_diag(*([Qa] * (N - 1) + [P]))
        Rb = sla.block_diag(*([self.R] * Nc))
        H = 2 * (Gam.T @ Qb @ Gam + Rb)
        f = 2 * Gam.T @ Qb @ Phi @ x0
        # box on u = u_prev + cumsum(ΔU), and on ΔU
        S = np.kron(np.tril(np.ones((Nc, Nc))), np.eye(nu))
        lo_u = np.tile([self.robot.speed_min_mps, self.robot.curvature_min], Nc)
        hi_u = np.tile([self.robot.speed_max_mps, self.robot.curvature_max], Nc)
        up = np.tile([self.v_prev, self.k_prev], Nc)
        dmax = np.tile([self.robot.dspeed_max_mps, self.dk_max], Nc)
        Acon = sp.csc_matrix(np.vstack([np.eye(Nc * nu), S]))
        lo = np.concatenate([-dmax, lo_u - up])
        hi = np.concatenate([dmax, hi_u - up])
        s = osqp.OSQP()
        s.setup(
            sp.csc_matrix(np.triu(H)), f, Acon, lo, hi, verbose=False, eps_abs=1e-5, eps_rel=1e-5
        )
        res = s.solve(raise_error=False)
        ok = res.info.status_val in (1, 2) and np.all(np.isfinite(res.x))
        du = res.x[:2] if ok else np.zeros(2)
        self.last_info = SolveInfo("qp" if ok else "fallback", time.perf_counter() - t0)
        return self._apply(self.v_prev + float(du[0]), self.k_prev + float(du[1]))


class LQRTracker(_Base):
    """LQR on the path-frame error model ``[e_s, e_y, e_ψ]`` with inputs ``[v, κ]``."""

    def __init__(
        self,
        robot: Bit6NazaParams,
        reference: Reference,
        *,
        q: tuple[float, float, float] = (2e4, 2e5, 2e4),
        r: tuple[float, float] = (1e2, 1e1),
        v0: float = 0.4,
    ) -> None:
        super().__init__(robot, reference)
        T = robot.control_period_s
        A = np.array([[1, 0, 0], [0, 1, v0 * T], [0, 0, 1.0]])
        B = np.array([[T, 0], [0, 0.5 * v0 * v0 * T * T], [0, v0 * T]])
        # Weighting the inputs themselves (not increments) is what makes LQR cheap and what
        # lets its raw command jump: the jump shows in ``raw_violations``.
        P = sla.solve_discrete_are(A, B, np.diag(q), np.diag(r) * 1e-2)
        self.K = np.linalg.solve(np.diag(r) * 1e-2 + B.T @ P @ B, B.T @ P @ A)

    def step(self, k: int, z: tuple[float, float, float]) -> tuple[float, float]:
        """u = u_ref − K e."""
        t0 = time.perf_counter()
        xr, yr, pr, vr, kr = self._ref(k)
        c, s = math.cos(pr), math.sin(pr)
        dx, dy = z[0] - xr, z[1] - yr
        e = np.array(
            [c * dx + s * dy, -s * dx + c * dy, (z[2] - pr + math.pi) % (2 * math.pi) - math.pi]
        )
        du = self.K @ e
        self.last_info = SolveInfo("unconstrained", time.perf_counter() - t0)
        return self._apply(vr - float(du[0]), kr - float(du[1]))


class PurePursuit(_Base):
    """Pure pursuit: κ = 2 sin α / L_d towards the path point ``lookahead_m`` ahead."""

    def __init__(
        self, robot: Bit6NazaParams, reference: Reference, *, lookahead_m: float = 0.3
    ) -> None:
        super().__init__(robot, reference)
        self.Ld = lookahead_m
        self._s = float(reference.s[0])  # own progress along the path (not the clock's)

    def step(self, k: int, z: tuple[float, float, float]) -> tuple[float, float]:
        """Steer towards the look-ahead point; speed from the reference."""
        t0 = time.perf_counter()
        R = self.ref
        i = min(k, len(R) - 1)
        _, _, sf = lateral_to_path(
            np.array([[z[0], z[1]]]), R.path_xy, R.path_s, np.array([self._s]), window_m=0.3
        )
        self._s = float(sf[0])
        j = int(np.searchsorted(R.path_s, sf[0] + self.Ld))
        j = min(j, R.path_xy.shape[0] - 1)
        gx, gy = R.path_xy[j]
        alpha = math.atan2(gy - z[1], gx - z[0]) - z[2]
        kap = 2.0 * math.sin(alpha) / self.Ld
        self.last_info = SolveInfo("unconstrained", time.perf_counter() - t0)
        return self._apply(float(R.speed[i]), kap)


BASELINES = {"rebuilt_mpc": RebuiltMPC, "lqr": LQRTracker, "pure_pursuit": PurePursuit}
