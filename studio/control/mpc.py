"""Lag-augmented LTV-MPC on the path-frame error model, with a fixed QP.

The controller of the mobile-robot paper (J. Li, J. Wang, S. Wang and C. Yang, "Human–robot
skill transmission for mobile robot via learning by demonstration", Neural Computing and
Applications, 2021, doi:10.1007/s00521-021-06449-x; eq. 36–41), extended with the actuator lag
and a compensated disturbance.

Model
-----
State ``x = [e_s, e_y, e_ψ, v_a, κ_a]``: along-track, cross-track and heading error in the frame
of the reference point, and the (lagged) actuator states, speed ``v_a`` [m/s, effective, i.e.
already multiplied by the estimated speed gain] and curvature ``κ_a`` [1/m]. Inputs
``u = [v_c, κ_c]`` are the commands, and ``w = [−v_r, −ω_r + d̂]`` the reference and the
compensated disturbance. Linearised about the reference with the ω_r coupling terms dropped
(the paper's eq. 36–39 written in the path frame):

    ė_s = v_a − v_r
    ė_y = v₀ e_ψ
    ė_ψ = v₀ κ_a − ω_r + d
    v̇_a = (v_c − v_a)/τ,   κ̇_a = (κ_c − κ_a)/τ

The dropped terms are the frame's rotation, +ω_r e_y in ė_s and −ω_r e_s in ė_y: they are
first order in the error (not second order), and dropped because they are small: |ω_r| =
v_r |κ_r| is about 0.56 rad/s on the tightest left turn at 0.4 m/s, times errors of
centimetres, and every step starts again from the measured errors.

The model is discretised exactly (zero-order hold, matrix exponential) with period T. Because
the rotation by the reference heading is gone, ``A``, ``B`` depend only on v₀ (a speed bin)
and τ, so the condensed QP's Hessian and constraint matrix are *constant*: each step only
changes the linear term ``q`` and the bounds ``l, u``, all three linear in one parameter vector

    θ = [x₀ (5), u_{−1} (2), w₁ over the horizon (N), w₂ over the horizon (N)].

Cost (the paper's eq. 40), decision variables the increments ΔU over the control horizon N_c
plus one slack ψ ≥ 0:

    J = Σ_{k=1}^{N−1} x_kᵀ Q x_k + (z_N − z_eq)ᵀ P (z_N − z_eq) + Σ_{j<N_c} Δu_jᵀ R Δu_j + ρ ψ²

with ``z = [x; u_prev]`` and ``P`` the DARE solution of the Δu-augmented system (the
infinite-horizon cost-to-go: with a 0.25 s horizon this terminal cost matters, see
``docs/control.md``), ``z_eq`` the equilibrium of the terminal reference.

Constraints (the paper's eq. 41): hard boxes on Δu and u (the increments and the inputs of the
control horizon), soft bounds ``|e_y| ≤ ē_y + ψ`` and ``|e_ψ| ≤ ē_ψ + ψ`` over the prediction
horizon.

Solving: the unconstrained optimum ``ΔU* = K θ`` is computed first, with the constrained
quantities ``C θ`` in the same matrix-vector product; if it satisfies every constraint it *is* the
QP's solution (most steps). Otherwise OSQP (warm-started, fixed sparsity pattern) or DAQP solves
the QP; a failed or non-finite solve falls back to the shifted previous plan and resets the warm
start.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np
import osqp
import scipy.linalg as sla
import scipy.sparse as sp

from studio.errors import ConfigError
from studio.robot.contract import MobileRobot

try:  # DAQP is optional: OSQP is the fallback solver
    import daqp as _daqp

    HAVE_DAQP = True
except ImportError:  # pragma: no cover - depends on the environment
    _daqp = None
    HAVE_DAQP = False

_INF = 1e30


@dataclass(frozen=True)
class Weights:
    """MPC weights (per step of the horizon).

    Attributes
    ----------
    q_s, q_y, q_psi
        Weights on the along-track [1/m²], cross-track [1/m²] and heading [1/rad²] errors.
    r_dv, r_dk
        Weights on the speed increment [s²/m²] and curvature increment [m²].
    """

    q_s: float = 2.0e4
    q_y: float = 2.0e5
    q_psi: float = 2.0e4
    r_dv: float = 1.0e2
    r_dk: float = 1.0e1


@dataclass(frozen=True)
class MPCConfig:
    """Horizons, weights and solver options.

    Attributes
    ----------
    horizon, control_horizon
        N (prediction) and N_c (control) in steps; the paper's 25 and 10.
    dt
        T [s].
    actuator_tau
        Time constant of the first-order actuator lag the model assumes [s] (0: none).
        ``None`` (the default): not set; :func:`~studio.control.track.track` then takes the
        scenario's (a measured step response), and a bare :class:`LagMPC` assumes none.
    gentle, aggressive
        Weights on the path and during recovery; the controller switches with hysteresis
        (see :class:`MPCTracker`). Set both the same to disable scheduling.
    slack_weight
        ρ on ψ² (soft constraints).
    soft_lateral_m, soft_heading_rad
        Soft bounds ē_y [m], ē_ψ [rad].
    solver
        ``"auto"`` (DAQP when the ``daqp`` package is importable, else OSQP), ``"osqp"`` or
        ``"daqp"``: the solver for the steps whose unconstrained optimum is infeasible. DAQP
        (a dense dual active-set solver) is exact and, on these 21-variable QPs, about 7×
        faster than OSQP at eps 1e-5 (see ``docs/control.md``).
    try_unconstrained
        Try ``ΔU* = Kθ`` first (exact when no constraint is active).
    eps
        OSQP's absolute and relative tolerance (1e-3, its default, is off by 3 % of the rate
        limit in the first input; 1e-5 by 0.1 %).
    speed_bin
        Width of the speed bins [m/s] for which the constant matrices are built.
    low_speed_v
        Below this reference speed [m/s] the heading weight grows as ``(low_speed_v / v₀)²``
        (0: never). Stopping or starting on a curve, the lateral error is barely steerable
        (``ė_y = v e_ψ``) while the heading still is (``ė_ψ = v κ − ω_r + d``), and the
        disturbance estimate lags the speed change: weighting the heading more there keeps it
        from swinging (learned straight line: 0.93° → 0.77° after 2 s). Bins at or above it
        (the benchmark's 0.4 m/s) are unchanged.
    """

    horizon: int = 25
    control_horizon: int = 10
    dt: float = 0.01
    actuator_tau: float | None = None
    gentle: Weights = field(default_factory=Weights)
    aggressive: Weights = field(
        default_factory=lambda: Weights(q_s=2e4, q_y=1e6, q_psi=1e4, r_dv=1e2, r_dk=3.0)
    )
    slack_weight: float = 1.0e7
    soft_lateral_m: float = 0.05
    soft_heading_rad: float = math.radians(10.0)
    solver: str = "auto"
    try_unconstrained: bool = True
    eps: float = 1e-5
    speed_bin: float = 0.05
    low_speed_v: float = 0.4

    def __post_init__(self) -> None:
        if not (1 <= self.control_horizon <= self.horizon):
            raise ConfigError("need 1 <= control_horizon <= horizon")
        if self.dt <= 0 or (self.actuator_tau is not None and self.actuator_tau < 0):
            raise ConfigError("dt must be > 0 and actuator_tau >= 0")
        if self.solver not in ("auto", "osqp", "daqp"):
            raise ConfigError(f"solver must be 'auto', 'osqp' or 'daqp', got {self.solver!r}")
        if self.solver == "daqp" and not HAVE_DAQP:
            raise ConfigError("solver 'daqp' needs the daqp package (pip install daqp)")

    @property
    def tau(self) -> float:
        """The lag the model uses [s]: ``actuator_tau``, 0 when not set."""
        return 0.0 if self.actuator_tau is None else float(self.actuator_tau)

    @property
    def resolved_solver(self) -> str:
        """The solver actually used: ``"auto"`` resolved to ``"daqp"`` or ``"osqp"``."""
        if self.solver == "auto":
            return "daqp" if HAVE_DAQP else "osqp"
        return self.solver


NX, NU = 5, 2


def discretise(v0: float, tau: float, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Zero-order-hold discretisation of the error model.

    Returns
    -------
    Ad, Bd, Ed
        Shapes (5, 5), (5, 2), (5, 2): ``x⁺ = Ad x + Bd u + Ed w``.
    """
    tau = max(tau, 1e-4)  # τ → 0 is the direct-input limit; 1e-4 s is that, numerically
    Ac = np.zeros((NX, NX))
    Ac[0, 3] = 1.0
    Ac[1, 2] = v0
    Ac[2, 4] = v0
    Ac[3, 3] = Ac[4, 4] = -1.0 / tau
    Bc = np.zeros((NX, NU))
    Bc[3, 0] = Bc[4, 1] = 1.0 / tau
    Ec = np.zeros((NX, 2))
    Ec[0, 0] = Ec[2, 1] = 1.0
    M = np.zeros((NX + 4, NX + 4))
    M[:NX, :NX] = Ac
    M[:NX, NX : NX + 2] = Bc
    M[:NX, NX + 2 :] = Ec
    Md = sla.expm(M * dt)
    return Md[:NX, :NX], Md[:NX, NX : NX + 2], Md[:NX, NX + 2 :]


@dataclass
class _QP:
    """The constant data of one (speed bin, weight set) QP and its solver workspaces."""

    H: np.ndarray  # (nv, nv), with the slack
    F: np.ndarray  # (nU, nθ): q = F θ
    A: np.ndarray  # (nc, nv)
    Lth: np.ndarray  # (nc, nθ): bounds shift
    l_fix: np.ndarray
    l_g: np.ndarray
    u_fix: np.ndarray
    u_g: np.ndarray
    M: np.ndarray  # (nU + 2 nk, nθ): [K; −C; C]
    chk_fix: np.ndarray  # (2 nk,): [−lo; hi] at ĝ = 0
    chk_g: np.ndarray  # (2 nk,): their ĝ-proportional part
    n_du: int
    osqp: osqp.OSQP | None = None
    daqp: object | None = None
    last_x: np.ndarray | None = None


@dataclass
class SolveInfo:
    """What one MPC solve did.

    Attributes
    ----------
    status
        ``"unconstrained"``, ``"qp"``, ``"fallback"``.
    solve_s
        Seconds spent in the solve (unconstrained product or QP).
    slack
        ψ at the optimum [m or rad].
    reason
        Why a fallback was taken (solver status), else "".
    """

    status: str
    solve_s: float
    slack: float = 0.0
    reason: str = ""


class LagMPC:
    """The MPC for one robot: builds and caches the constant QPs, solves one step.

    Parameters
    ----------
    robot
        The robot (:class:`~studio.robot.contract.MobileRobot`): limits and turning model.
    config
        Horizons, weights, solver.
    """

    def __init__(self, robot: MobileRobot, config: MPCConfig) -> None:
        self.robot = robot
        self.cfg = config
        if abs(config.dt - robot.control_period_s) > 1e-12:
            # The increment limits are per control step: they only mean what they say at T.
            raise ConfigError(
                f"MPC dt {config.dt} differs from the robot's control period "
                f"{robot.control_period_s}"
            )
        self.N = config.horizon
        self.Nc = config.control_horizon
        self.solver = config.resolved_solver
        # θ = [x0, u_prev, w1 (N), w2 (N), d̂, d̂']: the last two are folded into w2 by the
        # matrix E below (w2_k ← w2_k + d̂ + d̂' t_k), so the caller copies two slices and two
        # scalars per step instead of building d̂ + d̂' t − ω_r.
        self.n_theta_raw = NX + NU + 2 * self.N
        self.n_theta = self.n_theta_raw + 2
        E = np.zeros((self.n_theta_raw, self.n_theta))
        E[:, : self.n_theta_raw] = np.eye(self.n_theta_raw)
        w2 = NX + NU + self.N + np.arange(self.N)
        E[w2, -2] = 1.0
        E[w2, -1] = (np.arange(self.N) + 0.5) * config.dt
        self._E = E
        self.dk_max = robot.dsteer_max_rad / robot.dsteer_dcurvature_max()
        self.k_min = robot.curvature_min
        self.k_max = robot.curvature_max
        self._cache: dict[tuple[int, str], _QP] = {}
        self.theta = np.zeros(self.n_theta)
        self._plan: np.ndarray | None = None  # last ΔU, for the fallback
        self.n_qp = 0
        self.n_fallback = 0

    # ------------------------------------------------------------------ building
    def prebuild(self, keys: set[int] | list[int], which: tuple[str, ...]) -> None:
        """Build the QPs of these speed bins and weight sets now (before the timed loop).

        Each build (condensing, DARE, solver setup) takes about 3.5 ms: 20 of them inside the
        loop of a 10 s learned path were half its wall time.
        """
        for key in sorted(keys):
            for w in which:
                self.qp(key, w)

    def speed_key(self, v_ref: float) -> int:
        """Speed bin index of reference speed ``v_ref`` (v₀ never below one bin)."""
        return max(1, round(abs(v_ref) / self.cfg.speed_bin))

    def qp(self, key: int, which: str) -> _QP:
        """The cached QP for speed bin ``key`` and weight set ``which``."""
        q = self._cache.get((key, which))
        if q is None:
            w = self.cfg.gentle if which == "gentle" else self.cfg.aggressive
            v0 = key * self.cfg.speed_bin
            if v0 < self.cfg.low_speed_v:
                w = replace(w, q_psi=w.q_psi * (self.cfg.low_speed_v / v0) ** 2)
            q = self._build(v0, w)
            self._cache[(key, which)] = q
        return q

    def _build(self, v0: float, w: Weights) -> _QP:
        N, Nc = self.N, self.Nc
        nU = NU * Nc
        Ad, Bd, Ed = discretise(v0, self.cfg.tau, self.cfg.dt)
        # x_k = Φ_k x0 + Σ_j A^{k-1-j}(B u_j + E w_j); θ-columns: x0, u_prev, w1[0:N], w2[0:N]
        nth = self.n_theta_raw
        Gx = np.zeros((N * NX, nU))
        Hx = np.zeros((N * NX, nth))
        # U = Eu u_prev + Tdu ΔU
        Tdu = np.zeros((N * NU, nU))
        for k in range(N):
            for j in range(min(k, Nc - 1) + 1):
                Tdu[k * NU : (k + 1) * NU, j * NU : (j + 1) * NU] = np.eye(NU)
        xg = np.zeros((NX, nU))
        xh = np.zeros((NX, nth))
        xh[:, :NX] = np.eye(NX)
        for k in range(N):
            uk_g = Tdu[k * NU : (k + 1) * NU]
            uk_h = np.zeros((NU, nth))
            uk_h[:, NX : NX + NU] = np.eye(NU)
            wk_h = np.zeros((2, nth))
            wk_h[0, NX + NU + k] = 1.0
            wk_h[1, NX + NU + N + k] = 1.0
            xg = Ad @ xg + Bd @ uk_g
            xh = Ad @ xh + Bd @ uk_h + Ed @ wk_h
            Gx[k * NX : (k + 1) * NX] = xg
            Hx[k * NX : (k + 1) * NX] = xh
        Q = np.diag([w.q_s, w.q_y, w.q_psi, 0.0, 0.0])
        R = np.diag([w.r_dv, w.r_dk])
        # Terminal cost: DARE of z = [x; u_prev], input Δu.
        Az = np.block([[Ad, Bd], [np.zeros((NU, NX)), np.eye(NU)]])
        Bz = np.vstack([Bd, np.eye(NU)])
        Qz = sla.block_diag(Q, 1e-9 * np.eye(NU))
        P = sla.solve_discrete_are(Az, Bz, Qz, R)
        Gz = np.vstack([Gx[-NX:], Tdu[-NU:]])
        uN_h = np.zeros((NU, nth))
        uN_h[:, NX : NX + NU] = np.eye(NU)
        Hz = np.vstack([Hx[-NX:], uN_h])
        # z_eq = [0, 0, 0, −w1_end, −w2_end/v0, −w1_end, −w2_end/v0]
        Zeq = np.zeros((NX + NU, nth))
        for r in (3, 5):
            Zeq[r, NX + NU + N - 1] = -1.0
        for r in (4, 6):
            Zeq[r, NX + NU + 2 * N - 1] = -1.0 / v0
        Hz = Hz - Zeq
        Qbar = sla.block_diag(*([Q] * (N - 1) + [np.zeros((NX, NX))]))
        Rbar = sla.block_diag(*([R] * Nc))
        H = 2.0 * (Gx.T @ Qbar @ Gx + Gz.T @ P @ Gz + Rbar)
        H = 0.5 * (H + H.T)
        F = 2.0 * (Gx.T @ Qbar @ Hx + Gz.T @ P @ Hz)
        K = -np.linalg.solve(H, F)
        # Constraints on y = [ΔU; ψ].
        iy = np.arange(N) * NX + 1
        ip = np.arange(N) * NX + 2
        Gy, Hy = Gx[iy], Hx[iy]
        Gp, Hp = Gx[ip], Hx[ip]
        rows_A: list[np.ndarray] = []
        rows_L: list[np.ndarray] = []
        l_fix: list[np.ndarray] = []
        l_g: list[np.ndarray] = []
        u_fix: list[np.ndarray] = []
        u_g: list[np.ndarray] = []
        zc = np.zeros((nU, 1))
        # (1) increments: |Δv| ≤ ĝ Δv̄ (effective units), |Δκ| ≤ Δκ̄
        rows_A.append(np.hstack([np.eye(nU), zc]))
        rows_L.append(np.zeros((nU, nth)))
        dv = np.tile([1.0, 0.0], Nc) * self.robot.dspeed_max_mps
        dk = np.tile([0.0, 1.0], Nc) * self.dk_max
        l_fix.append(-dk)
        u_fix.append(dk)
        l_g.append(-dv)
        u_g.append(dv)
        # (2) inputs over the control horizon: u_prev + Tdu ΔU within the box
        rows_A.append(np.hstack([Tdu[:nU], zc]))
        Lu = np.zeros((nU, nth))
        for j in range(Nc):
            Lu[j * NU : (j + 1) * NU, NX : NX + NU] = -np.eye(NU)
        rows_L.append(Lu)
        l_fix.append(np.tile([0.0, self.k_min], Nc))
        u_fix.append(np.tile([0.0, self.k_max], Nc))
        l_g.append(np.tile([self.robot.speed_min_mps, 0.0], Nc))
        u_g.append(np.tile([self.robot.speed_max_mps, 0.0], Nc))
        # (3)-(6) soft bounds on e_y and e_ψ over the horizon
        one = np.ones((N, 1))
        for G, Hs, bound in (
            (Gy, Hy, self.cfg.soft_lateral_m),
            (Gp, Hp, self.cfg.soft_heading_rad),
        ):
            rows_A.append(np.hstack([G, -one]))
            rows_L.append(-Hs)
            l_fix.append(np.full(N, -_INF))
            u_fix.append(np.full(N, bound))
            rows_A.append(np.hstack([G, one]))
            rows_L.append(-Hs)
            l_fix.append(np.full(N, -bound))
            u_fix.append(np.full(N, _INF))
            for _ in range(2):
                l_g.append(np.zeros(N))
                u_g.append(np.zeros(N))
        # (7) ψ ≥ 0
        rows_A.append(np.hstack([np.zeros((1, nU)), np.ones((1, 1))]))
        rows_L.append(np.zeros((1, nth)))
        l_fix.append(np.zeros(1))
        u_fix.append(np.full(1, _INF))
        l_g.append(np.zeros(1))
        u_g.append(np.zeros(1))
        A = np.vstack(rows_A)
        E = self._E
        F = F @ E
        K = K @ E
        Lth = np.vstack(rows_L) @ E
        Hq = sla.block_diag(H, 2.0 * self.cfg.slack_weight)
        l_all = np.concatenate(l_fix)
        lg_all = np.concatenate(l_g)
        u_all = np.concatenate(u_fix)
        ug_all = np.concatenate(u_g)
        # The unconstrained check: the constrained quantities at ψ = 0 are A[:, :nU] ΔU* − Lθ θ,
        # bounded by l, u. Keep each quantity once (the soft rows come in pairs, one side
        # infinite), both sides as "≤": one matrix-vector product and one comparison a step.
        C = A[:, :nU] @ K - Lth
        n_box = 2 * nU
        keep = np.concatenate(
            [np.arange(n_box), n_box + np.arange(N), n_box + 2 * N + np.arange(N)]
        )
        Ck = C[keep]
        lo_f = l_all[keep].copy()
        hi_f = u_all[keep].copy()
        # rows of the e_y / e_ψ "upper" copies carry −inf lower bounds: take the pair's other side
        lo_f[n_box:] = np.concatenate(
            [np.full(N, -self.cfg.soft_lateral_m), np.full(N, -self.cfg.soft_heading_rad)]
        )
        q = _QP(
            H=Hq,
            F=F,
            A=A,
            Lth=Lth,
            l_fix=l_all,
            l_g=lg_all,
            u_fix=u_all,
            u_g=ug_all,
            M=np.ascontiguousarray(np.vstack([K, -Ck, Ck])),
            chk_fix=np.concatenate([-lo_f, hi_f]),
            chk_g=np.concatenate([-lg_all[keep], ug_all[keep]]),
            n_du=nU,
        )
        self._setup_solver(q)
        return q

    def _setup_solver(self, q: _QP) -> None:
        nv = q.n_du + 1
        if self.solver == "osqp":
            # Explicit dense upper-triangular pattern: scipy drops exact zeros, and the pattern
            # must never change (we never update P or A, but a rebuilt pattern would differ).
            iu = np.triu_indices(nv)
            P = sp.csc_matrix((q.H[iu], iu), shape=(nv, nv))
            P.sort_indices()
            s = osqp.OSQP()
            s.setup(
                P,
                np.zeros(nv),
                sp.csc_matrix(q.A),
                np.maximum(q.l_fix + q.l_g, -_INF),
                np.minimum(q.u_fix + q.u_g, _INF),
                verbose=False,
                eps_abs=self.cfg.eps,
                eps_rel=self.cfg.eps,
                warm_starting=True,
                polishing=False,
                max_iter=4000,
            )
            q.osqp = s
        else:
            m = _daqp.Model()  # type: ignore[union-attr]
            m.setup(
                q.H,
                np.zeros(nv),
                q.A,
                q.u_fix + q.u_g,
                q.l_fix + q.l_g,
                np.zeros(q.A.shape[0], dtype=np.int32),
            )
            q.daqp = m

    # ------------------------------------------------------------------ solving
    def solve(
        self, theta: np.ndarray, gain: float, key: int, which: str
    ) -> tuple[np.ndarray, SolveInfo]:
        """First input increment of the MPC for parameters θ.

        Parameters
        ----------
        theta
            Shape (5 + 2 + 2N,): ``[x₀, u_{−1}, w₁, w₂]`` (see the module docstring).
        gain
            Estimated speed gain ĝ (scales the speed bounds into effective units).
        key, which
            Speed bin and weight set.

        Returns
        -------
        du
            Shape (2,), [Δv_eff, Δκ] to apply now (finite and within the limits).
        info
            Status and solve time.
        """
        q = self.qp(key, which)
        t0 = time.perf_counter()
        if not np.all(np.isfinite(theta)):
            return self._fallback(q, t0, "non-finite parameters")
        v = q.M @ theta
        nU = q.n_du
        if self.cfg.try_unconstrained and bool(
            (v[nU:] <= q.chk_fix + gain * q.chk_g + 1e-12).all()
        ):
            du = v[:nU]
            self._plan = du
            return du[:NU].copy(), SolveInfo("unconstrained", time.perf_counter() - t0)
        lo = q.l_fix + gain * q.l_g
        hi = q.u_fix + gain * q.u_g
        shift = q.Lth @ theta
        lq = lo + shift
        uq = hi + shift
        # Bounds can cross only through a state outside the box (u_prev outside after a gain
        # change): l > u would make OSQP print an error and return stale data, so guard it.
        if np.any(lq > uq + 1e-9):
            return self._fallback(q, t0, "crossed bounds")
        fq = np.zeros(nU + 1)
        fq[:nU] = q.F @ theta
        self.n_qp += 1
        if q.osqp is not None:
            q.osqp.update(q=fq, l=lq, u=uq)
            res = q.osqp.solve(raise_error=False)
            st = res.info.status_val
            x = res.x
            ok = st in (1, 2) and x is not None and bool(np.all(np.isfinite(x)))
            if not ok:
                q.osqp.warm_start(x=np.zeros(nU + 1), y=np.zeros(q.A.shape[0]))
                return self._fallback(q, t0, f"osqp status {res.info.status}")
        else:
            q.daqp.update(f=fq, bupper=uq, blower=lq)  # type: ignore[union-attr]
            x, _, flag, _ = q.daqp.solve()  # type: ignore[union-attr]
            x = np.asarray(x)
            ok = flag == 1 and bool(np.all(np.isfinite(x)))
            if not ok:
                return self._fallback(q, t0, f"daqp exitflag {flag}")
        du = x[:nU]
        self._plan = du.copy()
        return du[:NU].copy(), SolveInfo("qp", time.perf_counter() - t0, slack=float(x[nU]))

    def _fallback(self, q: _QP, t0: float, reason: str) -> tuple[np.ndarray, SolveInfo]:
        """The shifted previous plan's next increment, or zero; the caller clips to limits."""
        self.n_fallback += 1
        du = np.zeros(NU)
        if self._plan is not None and self._plan.shape[0] >= 2 * NU:
            nxt = self._plan[NU : 2 * NU]
            if np.all(np.isfinite(nxt)):
                du = nxt.copy()
            self._plan = np.concatenate([self._plan[NU:], np.zeros(NU)])
        return du, SolveInfo("fallback", time.perf_counter() - t0, reason=reason)
