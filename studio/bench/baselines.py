"""Baseline controllers for the benchmark: rebuilt MPC, LQR, pure pursuit.

They belong to the benchmark, not to the product: ``studio.control`` holds the product's
controller, and a baseline enters a run as ``track(..., controller=RebuiltMPC)`` (any callable
``(robot, reference) -> controller``). They share the step interface of
:class:`studio.control.tracker.MPCTracker` (``step(k, z) → (v, δ)`` and the attributes the run
loop logs) and use the measured pose directly (no estimator).

- :class:`RebuiltMPC`: the straightforward condensed LTV-MPC of Li et al. 2021 (eq. 36–41)
  written the usual way: every step it linearises the world-frame error model about the
  reference heading (``A = [[1, 0, −v T sin φ_r], [0, 1, v T cos φ_r], [0, 0, 1]]``), condenses
  it over the horizon in numpy and updates the Hessian, linear term and bounds of an OSQP
  problem set up once; the DARE terminal cost is solved once per linearisation point and rotated.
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
from studio.robot.contract import MobileRobot


class _NoEstimate:
    """Stands in for the estimator in the run log."""

    def __init__(self) -> None:
        self.x = self.y = self.phi = self.d = self.dd = 0.0
        self.g = 1.0


class _Base:
    which = "gentle"
    d_hat = 0.0

    def __init__(self, robot: MobileRobot, reference: Reference) -> None:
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


def _rot_aug(phi: float) -> np.ndarray:
    """T(φ) = blockdiag(Rot(φ), 1, I₂), shape (5, 5): world ← body map of the augmented state."""
    c, s = math.cos(phi), math.sin(phi)
    Tm = np.eye(5)
    Tm[0, 0], Tm[0, 1], Tm[1, 0], Tm[1, 1] = c, -s, s, c
    return Tm


class RebuiltMPC(_Base):
    """Condensed LTV-MPC whose QP is rebuilt every step (the straightforward way).

    Every step it linearises the world-frame error model about the reference point
    (``A = [[1, 0, −v T sin φ_r], [0, 1, v T cos φ_r], [0, 0, 1]]``, ``B`` likewise), condenses
    it over the horizon in numpy (the Δu-augmented state ``[e; u_prev − u_ref]``, N matrix
    powers, the Γ blocks, H and f) and hands the new Hessian and linear term to an OSQP
    problem that was set up once (fixed dense upper-triangular pattern, ``update(Px, q, l, u)``
    then a warm-started solve at eps 1e-5, as ours). The terminal cost is the DARE solution,
    solved once per linearisation point (reference speed and curvature, rounded) in the body
    frame and rotated to the reference heading: with ``q_x = q_y`` the model is exactly
    ``A(φ) = T A_b Tᵀ``, ``B(φ) = T B_b``, so ``P(φ) = T P_b Tᵀ``. That is the "straightforward
    per-step-rebuilt condensed MPC in numpy + OSQP" of the notes (their 262 µs anchor), not a
    strawman that re-solves the DARE and re-runs the OSQP setup every step.

    Parameters
    ----------
    robot, reference
        As for the MPC.
    horizon, control_horizon
        N and N_c.
    q, r
        Diagonal state weights (x, y, φ errors; ``q_x = q_y`` for the rotation argument) and
        input-increment weights (v, κ).
    """

    name = "rebuilt_mpc"

    def __init__(
        self,
        robot: MobileRobot,
        reference: Reference,
        *,
        horizon: int = 25,
        control_horizon: int = 10,
        q: tuple[float, float, float] = (2e5, 2e5, 2e4),
        r: tuple[float, float] = (1e2, 1e1),
    ) -> None:
        super().__init__(robot, reference)
        if q[0] != q[1]:
            raise ValueError("RebuiltMPC needs q_x == q_y (the terminal cost is rotated)")
        self.N, self.Nc = horizon, control_horizon
        self.Q = np.diag(q)
        self.R = np.diag(r)
        self.T = robot.control_period_s
        self.Qa = sla.block_diag(self.Q, 1e-9 * np.eye(2))
        self._P_body: dict[tuple[float, float], np.ndarray] = {}
        # The stage weights are constant: build Q̄ (terminal block rewritten each step) and R̄
        # once. scipy's block_diag of 25 blocks costs 0.2 ms, a quarter of a naive step.
        self._Qb = sla.block_diag(*([self.Qa] * horizon))
        self._Rb = sla.block_diag(*([self.R] * control_horizon))
        nu = 2
        nv = control_horizon * nu
        # constraints: ΔU box and u = u_prev + S ΔU box; A never changes
        S = np.kron(np.tril(np.ones((control_horizon, control_horizon))), np.eye(nu))
        self._Acon = sp.csc_matrix(np.vstack([np.eye(nv), S]))
        self._lo_u = np.tile([robot.speed_min_mps, robot.curvature_min], control_horizon)
        self._hi_u = np.tile([robot.speed_max_mps, robot.curvature_max], control_horizon)
        self._dmax = np.tile([robot.dspeed_max_mps, self.dk_max], control_horizon)
        # explicit dense upper-triangular pattern in CSC (column-major) order, so that
        # update(Px=...) always matches (scipy would drop exact zeros of a rebuilt H)
        cols = np.concatenate([np.full(j + 1, j) for j in range(nv)])
        rows = np.concatenate([np.arange(j + 1) for j in range(nv)])
        self._iu = (rows, cols)
        indptr = np.concatenate([[0], np.cumsum(np.arange(1, nv + 1))])
        P0 = sp.csc_matrix((np.eye(nv)[rows, cols], rows, indptr), shape=(nv, nv))
        self._osqp = osqp.OSQP()
        self._osqp.setup(
            P0,
            np.zeros(nv),
            self._Acon,
            np.concatenate([-self._dmax, self._lo_u]),
            np.concatenate([self._dmax, self._hi_u]),
            verbose=False,
            eps_abs=1e-5,
            eps_rel=1e-5,
            warm_starting=True,
            polishing=False,
        )

    def _model(self, vr: float, kr: float, pr: float) -> tuple[np.ndarray, np.ndarray]:
        """World-frame Δu-augmented (A, B) at the reference point, shapes (5, 5), (5, 2)."""
        T = self.T
        c, s = math.cos(pr), math.sin(pr)
        A = np.array([[1, 0, -vr * T * s], [0, 1, vr * T * c], [0, 0, 1.0]])
        B = np.array([[T * c, 0], [T * s, 0], [kr * T, vr * T]])
        Aa = np.block([[A, B], [np.zeros((2, 3)), np.eye(2)]])
        Ba = np.vstack([B, np.eye(2)])
        return Aa, Ba

    def _terminal(self, vr: float, kr: float, pr: float) -> np.ndarray:
        """DARE solution at the reference point: body frame once per (v, κ), then rotated."""
        key = (round(vr, 3), round(kr, 3))
        Pb = self._P_body.get(key)
        if Pb is None:
            Aa, Ba = self._model(key[0], key[1], 0.0)
            Pb = sla.solve_discrete_are(Aa, Ba, self.Qa, self.R)
            self._P_body[key] = Pb
        Tm = _rot_aug(pr)
        return Tm @ Pb @ Tm.T

    def step(self, k: int, z: tuple[float, float, float]) -> tuple[float, float]:
        """Linearise, condense, update OSQP's P, q, l, u, solve: all inside the step."""
        t0 = time.perf_counter()
        N, Nc = self.N, self.Nc
        xr, yr, pr, vr, kr = self._ref(k)
        e0 = np.array([z[0] - xr, z[1] - yr, (z[2] - pr + math.pi) % (2 * math.pi) - math.pi])
        Aa, Ba = self._model(vr, kr, pr)
        P = self._terminal(vr, kr, pr)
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
        Qb = self._Qb
        Qb[-nx:, -nx:] = P
        GQ = Gam.T @ Qb
        H = 2 * (GQ @ Gam + self._Rb)
        f = 2 * GQ @ (Phi @ x0)
        up = np.tile([self.v_prev, self.k_prev], Nc)
        lo = np.concatenate([-self._dmax, self._lo_u - up])
        hi = np.concatenate([self._dmax, self._hi_u - up])
        s = self._osqp
        s.update(Px=H[self._iu], q=f, l=lo, u=hi)
        res = s.solve(raise_error=False)
        ok = res.info.status_val in (1, 2) and np.all(np.isfinite(res.x))
        if not ok:
            s.warm_start(x=np.zeros(Nc * nu), y=np.zeros(self._Acon.shape[0]))
        du = res.x[:2] if ok else np.zeros(2)
        self.last_info = SolveInfo("qp" if ok else "fallback", time.perf_counter() - t0)
        return self._apply(self.v_prev + float(du[0]), self.k_prev + float(du[1]))


class LQRTracker(_Base):
    """LQR on the path-frame error model ``[e_s, e_y, e_ψ]`` with inputs ``[v, κ]``."""

    name = "lqr"

    def __init__(
        self,
        robot: MobileRobot,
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

    name = "pure_pursuit"

    def __init__(
        self, robot: MobileRobot, reference: Reference, *, lookahead_m: float = 0.3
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


#: The baselines by the names the benchmark's rows use.
BASELINES = {"rebuilt_mpc": RebuiltMPC, "lqr": LQRTracker, "pure_pursuit": PurePursuit}
