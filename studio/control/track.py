"""``track(...)``: a whole closed-loop run, and its result with the time series and metrics."""

from __future__ import annotations

import gc
import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from studio.control.compensator import Compensator, make_compensator
from studio.control.estimator import EstimatorConfig
from studio.control.metrics import lateral_to_path, overshoot, recovery_time, sign_changes, wrap
from studio.control.mpc import MPCConfig
from studio.control.plant import Plant, Scenario, get_scenario
from studio.control.reference import Reference, make_reference, resample_path
from studio.control.tracker import MPCTracker, Schedule
from studio.errors import ConfigError, ControlError
from studio.robot.bit6naza import Bit6NazaParams, load_bit6naza

#: Heading metrics skip this start-up window [s] (``max_heading_deg_all`` does not).
SETTLE_S = 2.0
DEFAULT_SCHEDULE = Schedule()
_TOL = 1e-9


@dataclass
class TrackResult:
    """A closed-loop run: time series (axis 0 is time, K samples at T) and metrics.

    Attributes
    ----------
    t
        Shape (K,) [s].
    pose
        Shape (K, 3): true x, y [m], φ [rad] at each step (before the step's command acts).
    measured
        Shape (K, 3): what the controller was given.
    ref
        Shape (K, 3): reference x, y, φ.
    ref_speed, ref_curvature
        Shape (K,).
    lateral
        Shape (K,): signed distance of the true pose to the path [m], left positive.
    heading_err
        Shape (K,): true heading minus the path's tangent at the foot point [rad].
    x_err, y_err
        Shape (K,): true position minus the time reference [m].
    v_cmd, delta_cmd
        Shape (K,): commands [m/s], [rad] (inner front wheel).
    kappa_cmd
        Shape (K,): commanded curvature [1/m].
    step_s, solve_s
        Shape (K,): controller step and solve durations [s].
    status
        Shape (K,), str: ``unconstrained`` / ``qp`` / ``fallback`` per step.
    scheduled
        Shape (K,), bool: aggressive weights in use.
    d_true, d_hat
        Shape (K,): the heading-rate disturbance the plant applied at each step's start (the
        scenario's d(t) with its low-speed fade, without the white yaw slip) and the
        compensator's estimate [rad/s].
    estimate
        Shape (K, 6): the estimator's x̂, ŷ [m], φ̂ [rad], ĝ, d̂ [rad/s], d̂' [rad/s²] after the
        step's measurement update.
    wall_s
        Wall time of the whole loop (controller + plant + logging) [s].
    scenario, compensator
        Names.
    offset_start
        Whether the run started off the path.
    limits
        The robot (for the limit checks).
    extra
        ``v0``, ``delta0`` (initial actuators), ``raw_violations`` (baselines), ``fallbacks``,
        ``setup_s`` (building the QPs and filter gains before the loop [s], not in ``wall_s``),
        ``warm_steps`` (steps the estimator ran as a time-varying filter),
        ``reference_departure_m`` (largest distance of the reference geometry from the input
        path [m]).
    from_path
        Shape (K,): distance of the true position to the *input* path (unsmoothed, as given)
        [m]; empty when unknown.
    """

    t: np.ndarray
    pose: np.ndarray
    measured: np.ndarray
    ref: np.ndarray
    ref_speed: np.ndarray
    ref_curvature: np.ndarray
    lateral: np.ndarray
    heading_err: np.ndarray
    x_err: np.ndarray
    y_err: np.ndarray
    v_cmd: np.ndarray
    delta_cmd: np.ndarray
    kappa_cmd: np.ndarray
    step_s: np.ndarray
    solve_s: np.ndarray
    status: np.ndarray
    scheduled: np.ndarray
    d_true: np.ndarray
    d_hat: np.ndarray
    estimate: np.ndarray
    wall_s: float
    scenario: str
    compensator: str
    offset_start: bool
    limits: Bit6NazaParams
    extra: dict[str, float] = field(default_factory=dict)
    from_path: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def duration_s(self) -> float:
        """Simulated time [s]."""
        return float(self.t[-1] - self.t[0] + (self.t[1] - self.t[0]))

    def violations(self) -> int:
        """Steps at which a command or an increment left its limit (should be 0)."""
        r = self.limits
        v, d = self.v_cmd, self.delta_cmd
        bad = (v < r.speed_min_mps - _TOL) | (v > r.speed_max_mps + _TOL)
        bad |= (d < r.steer_min_rad - _TOL) | (d > r.steer_max_rad + _TOL)
        v0 = np.concatenate([[self.extra.get("v0", v[0])], v[:-1]])
        d0 = np.concatenate([[self.extra.get("delta0", d[0])], d[:-1]])
        bad |= np.abs(v - v0) > r.dspeed_max_mps + _TOL
        bad |= np.abs(d - d0) > r.dsteer_max_rad + _TOL
        return int(np.count_nonzero(bad))

    def summary(self) -> dict[str, float | int | None]:
        """The headline metrics (the keys are a contract with the CLI and API).

        Lateral metrics cover the whole run and are measured against the reference geometry
        (the path smoothed to what the robot can drive); heading metrics skip the first 2 s
        (``max_heading_deg_all`` does not). ``max_from_path_m`` is the largest distance of the
        true position to the *input* path and ``reference_departure_m`` the largest distance of
        the reference geometry from it: both near 0 unless the path is tighter than the robot
        can turn. With an offset start, also ``recovery_s`` (time after which |lateral| stays
        under 1 cm; ``None`` if it never does) and ``overshoot_m``.

        Every value is JSON-safe: a finite number, or ``None`` where there is none (never inf
        or NaN).
        """
        after = self.t >= self.t[0] + SETTLE_S
        if not np.any(after):
            after = np.ones_like(self.t, dtype=bool)
        hd = np.degrees(np.abs(self.heading_err))
        steps = self.step_s * 1e6
        out: dict[str, float] = {
            "rms_lateral_m": float(np.sqrt(np.mean(self.lateral**2))),
            "max_lateral_m": float(np.max(np.abs(self.lateral))),
            "rms_heading_deg": float(np.sqrt(np.mean(hd[after] ** 2))),
            "max_heading_deg": float(np.max(hd[after])),
            "max_heading_deg_all": float(np.max(hd)),
            "step_us_median": float(np.median(steps)),
            "step_us_p99": float(np.percentile(steps, 99)),
            "solve_us_median": float(np.median(self.solve_s) * 1e6),
            "realtime_factor": float(self.duration_s / self.wall_s)
            if self.wall_s > 0
            else math.inf,
            "infeasible_steps": int(np.count_nonzero(self.status == "fallback")),
            "constraint_violations": self.violations(),
            "duration_s": self.duration_s,
            "max_from_path_m": float(np.max(self.from_path)) if self.from_path.size else None,
            "reference_departure_m": self.extra.get("reference_departure_m"),
        }
        if self.offset_start:
            out["recovery_s"] = recovery_time(self.t, self.lateral, tol=0.01)
            out["overshoot_m"] = overshoot(self.lateral)
        return {k: _json_safe(v) for k, v in out.items()}

    def diagnostics(self) -> dict[str, float]:
        """Figures beyond the summary: QP share, scheduling, chatter."""
        dd = np.diff(self.delta_cmd)
        return {
            "qp_steps": int(np.count_nonzero(self.status == "qp")),
            "aggressive_share": float(np.mean(self.scheduled)),
            "steer_rate_at_limit_share": float(
                np.mean(np.abs(dd) >= self.limits.dsteer_max_rad * 0.999)
            ),
            "lateral_sign_changes_after_2s": sign_changes(
                self.lateral[self.t >= SETTLE_S], deadband=0.001
            ),
            "rms_x_err_m": float(np.sqrt(np.mean(self.x_err**2))),
            "rms_y_err_m": float(np.sqrt(np.mean(self.y_err**2))),
        }


def _json_safe(v: float | int | None) -> float | int | None:
    """``v``, or ``None`` when it is not a finite number (inf, NaN)."""
    if v is None or isinstance(v, int):
        return v
    return float(v) if math.isfinite(v) else None


def _estimator_for(sc: Scenario) -> EstimatorConfig:
    """The filter's noise model from the sensor and slip figures (a datasheet, not cheating)."""
    noisy = sc.pos_sigma_m > 0 or sc.heading_sigma_rad > 0
    return EstimatorConfig(
        pos_sigma_m=max(sc.pos_sigma_m, 1e-4),
        heading_sigma_rad=max(sc.heading_sigma_rad, 1e-4),
        speed_slip=max(sc.speed_slip, 0.002),
        yaw_slip_rad_s=max(sc.yaw_slip_rad_s, 0.002),
        gain_walk=3e-4 if noisy else 1e-4,
        dist_jerk=0.03 if noisy else 0.02,
    )


def _mpc_for(sc: Scenario, base: MPCConfig | None) -> MPCConfig:
    """The MPC configuration: ``base``, with the scenario's actuator lag unless it sets one.

    The lag is a measured property of the actuators (a step response), so the model has it;
    a caller's ``MPCConfig(actuator_tau=...)`` (0 included) overrides it.
    """
    cfg = base or MPCConfig()
    return replace(cfg, actuator_tau=sc.actuator_tau) if cfg.actuator_tau is None else cfg


def track(
    path_xy: np.ndarray,
    *,
    scenario: str | Scenario = "nominal",
    compensator: str | Compensator = "dob",
    offset_start: bool = False,
    seed: int = 0,
    duration_s: float | None = None,
    speed: float = 0.4,
    robot: Bit6NazaParams | None = None,
    mpc_config: MPCConfig | None = None,
    estimator_config: EstimatorConfig | None = None,
    schedule: Schedule | None = DEFAULT_SCHEDULE,
    stop_at_end: bool = True,
    reference: Reference | None = None,
    compensator_options: dict[str, object] | None = None,
    controller: str = "mpc",
) -> TrackResult:
    """Track a floor path with the BIT-6NAZA MPC in a simulated scenario.

    Parameters
    ----------
    path_xy
        Shape (N, 2), floor points [m] in travel order.
    scenario
        ``"nominal"``, ``"seed"``, ``"field"`` or a :class:`Scenario`.
    compensator
        ``"none"``, ``"dob"``, ``"rbf"``, ``"gru"`` or an instance.
    offset_start
        Start 10 cm to the left of the path, heading 0.1 rad further left (away from it).
    seed
        Seed of every random stream (noise); the same seed gives the same run.
    duration_s
        Simulated time [s]; default: the reference's length (path time + 1 s).
    speed
        Cruise speed [m/s].
    robot, mpc_config, estimator_config, schedule
        Override the defaults (robot description, MPC, filter noise model, weight scheduling).
        An ``mpc_config`` without ``actuator_tau`` gets the scenario's lag.
    stop_at_end
        Decelerate to a stop at the path's end (else carry on straight).
    reference
        A ready reference (then ``path_xy``, ``speed`` and ``stop_at_end`` only give the metric
        geometry).
    compensator_options
        Keyword options for a compensator given by name.
    controller
        ``"mpc"`` (ours) or a baseline for the benchmark: ``"rebuilt_mpc"``, ``"lqr"``,
        ``"pure_pursuit"`` (these ignore the compensator and read the measured pose directly).

    Returns
    -------
    TrackResult
    """
    rb = robot or load_bit6naza()
    sc = get_scenario(scenario) if isinstance(scenario, str) else scenario
    if not (0 < speed <= rb.speed_max_mps):
        raise ConfigError(f"speed must be in (0, {rb.speed_max_mps}] m/s, got {speed}")
    T = rb.control_period_s
    if reference is None:
        reference = make_reference(
            path_xy,
            dt=T,
            speed=speed,
            duration_s=duration_s,
            stop_at_end=stop_at_end,
            # 90 % of the tightest turn each way leaves steering for the feedback; a learned
            # path tighter than that is followed as closely as the robot can (see the metrics).
            curvature_max=0.9 * rb.curvature_max,
            curvature_min=0.9 * rb.curvature_min,
            curvature_policy="smooth",
        )
    ref = reference
    K = len(ref)
    comp = (
        make_compensator(compensator, **(compensator_options or {}))
        if isinstance(compensator, str)
        else compensator
    )
    if isinstance(compensator, str) and compensator == "gru":
        from studio.control.gru import train_for

        train_for(comp, path_xy, scenario=sc, seed=seed, speed=speed, robot=rb, reference=ref)
    comp.reset()
    mcfg = _mpc_for(sc, mpc_config)
    ecfg = estimator_config or _estimator_for(sc)
    ctrl: MPCTracker
    if controller == "mpc":
        ctrl = MPCTracker(
            rb, ref, mpc_config=mcfg, estimator_config=ecfg, compensator=comp, schedule=schedule
        )
    else:
        from studio.control.baseline import BASELINES

        if controller not in BASELINES:
            raise ConfigError(
                f"unknown controller {controller!r}; choose mpc or one of {', '.join(BASELINES)}"
            )
        ctrl = BASELINES[controller](rb, ref)  # type: ignore[assignment]
    plant = Plant(rb, sc, n_steps=K, seed=seed, dt=T)
    x0, y0, p0 = float(ref.x[0]), float(ref.y[0]), float(ref.heading[0])
    if offset_start:
        x0 -= 0.10 * math.sin(p0)
        y0 += 0.10 * math.cos(p0)
        p0 += 0.10
    v_init, d_init = ctrl.initial_command()
    plant.reset((x0, y0, p0), v_init, d_init)

    # One tuple per step into a list, converted once at the end: cheaper than writing a dozen
    # numpy arrays element by element inside the loop.
    rows: list[tuple[float, ...]] = []
    append = rows.append
    codes = {"unconstrained": 0, "qp": 1, "fallback": 2}
    est = ctrl.est
    d_list: list[float] = []
    d_append = d_list.append
    t_list = ref.t.tolist()
    perf = time.perf_counter
    # A real-time loop does not let the garbage collector pause it mid-step: the loop
    # allocates no cycles, so collection waits until the run is over.
    gc_was = gc.isenabled()
    gc.disable()
    wall0 = perf()
    try:
        for k in range(K):
            st = plant.state
            z = plant.measure(k)
            t0 = perf()
            v, d = ctrl.step(k, z)
            t1 = perf()
            info = ctrl.last_info
            append(
                (
                    st[0], st[1], st[2], z[0], z[1], z[2], v, d, ctrl.k_prev, t1 - t0,
                    info.solve_s, codes[info.status], ctrl.which == "aggressive", ctrl.d_hat,
                    est.x, est.y, est.phi, est.g, est.d, est.dd,
                )
            )  # fmt: skip
            plant.step(k, t_list[k], v, d)
            d_append(plant.d_applied)
            if not math.isfinite(plant.state[0]):
                raise ControlError(f"the simulation diverged at t = {t_list[k]:.2f} s")
        wall = perf() - wall0
    finally:
        if gc_was:
            gc.enable()
    log = np.asarray(rows, dtype=float)
    pose = log[:, 0:3]
    meas = log[:, 3:6]
    v_cmd, d_cmd, k_cmd = log[:, 6], log[:, 7], log[:, 8]
    step_s, solve_s = log[:, 9], log[:, 10]
    status = np.array(["unconstrained", "qp", "fallback"])[log[:, 11].astype(int)]
    sched = log[:, 12] > 0.5
    d_hat = log[:, 13]
    est_log = log[:, 14:20]
    t_arr = ref.t

    lat, th, _ = lateral_to_path(pose[:, :2], ref.path_xy, ref.path_s, ref.s)
    # Against the path as the user gave it (the reference may be bent to the turning limits).
    in_xy, in_s = resample_path(path_xy, float(np.median(np.diff(ref.path_s))))
    from_path = np.abs(lateral_to_path(pose[:, :2], in_xy, in_s, ref.s)[0])
    departure = float(
        np.max(np.abs(lateral_to_path(ref.path_xy, in_xy, in_s, ref.path_s, window_m=0.5)[0]))
    )
    return TrackResult(
        t=t_arr.copy(),
        pose=pose,
        measured=meas,
        ref=np.column_stack([ref.x, ref.y, ref.heading]),
        ref_speed=ref.speed.copy(),
        ref_curvature=ref.curvature.copy(),
        lateral=lat,
        heading_err=np.asarray(wrap(pose[:, 2] - th)),
        x_err=pose[:, 0] - ref.x,
        y_err=pose[:, 1] - ref.y,
        v_cmd=v_cmd,
        delta_cmd=d_cmd,
        kappa_cmd=k_cmd,
        step_s=step_s,
        solve_s=solve_s,
        status=status,
        scheduled=sched,
        d_true=np.asarray(d_list, dtype=float),
        d_hat=d_hat,
        estimate=est_log,
        wall_s=wall,
        scenario=sc.name,
        compensator=comp.name if controller == "mpc" else f"{controller} (none)",
        offset_start=offset_start,
        limits=rb,
        extra={
            "v0": v_init,
            "delta0": d_init,
            "raw_violations": float(getattr(ctrl, "raw_violations", 0)),
            "fallbacks": float(getattr(getattr(ctrl, "mpc", None), "n_fallback", 0)),
            # QP builds before the loop (not in wall_s) and warm-start length of the filter
            "setup_s": float(getattr(ctrl, "setup_s", 0.0)),
            "warm_steps": float(getattr(est, "warm_steps", 0)),
            "reference_departure_m": departure,
        },
        from_path=from_path,
    )
