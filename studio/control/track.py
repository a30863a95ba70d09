"""A closed-loop run of a mobile robot, whole (:func:`track`) or stepped (:func:`track_steps`).

The robot is any :class:`~studio.robot.contract.MobileRobot` (``robot=``); the BIT-6NAZA of the
mobile-robot paper when none is given (:func:`~studio.control.plant.default_robot`).

:func:`track_steps` sets the run up (reference, compensator and, for one that learns from a
previous run, that run; the controller and the plant) when it is called, then yields a
:class:`TrackProgress` after every ``chunk_steps`` control steps; the last one carries the
:class:`TrackResult`. :func:`track` is that generator consumed to the end: there is one loop.
A run stops early when the consumer stops iterating (``close()``) or when ``cancel`` turns
true (checked before every step: :class:`~studio.errors.RunCancelled`).

The loop leaves the garbage collector alone: it allocates no reference cycles, and switching the
collector off would be process-wide (other threads of a server would lose it too).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace
from typing import Any, Protocol

import numpy as np

from studio.control.compensators import (
    Compensator,
    CompObs,
    TrainingRun,
    make_compensator,
    needs_training,
)
from studio.control.estimator import EstimatorConfig
from studio.control.metrics import (
    PathSegments,
    distance_to_polyline,
    lateral_to_path,
    lateral_to_segments,
    overshoot,
    recovery_time,
    sign_changes,
    wrap,
)
from studio.control.mpc import MPCConfig
from studio.control.plant import Plant, default_robot
from studio.control.reference import Departure, Reference, make_reference, resample_path
from studio.control.scenarios import Scenario, get_scenario
from studio.control.tracker import MPCTracker, Schedule
from studio.errors import ConfigError, ControlError, RunCancelled
from studio.robot.contract import MobileRobot, missing_members

#: A controller other than ours (the benchmark's baselines): ``(robot, reference) -> tracker``.
ControllerFactory = Callable[[MobileRobot, Reference], object]

#: What ``cancel`` may be: an event (set = stop) or a function (returns True = stop).
Cancel = threading.Event | Callable[[], bool]

#: Heading metrics skip this start-up window [s] (``max_heading_deg_all`` does not).
SETTLE_S = 2.0
#: Share of the steering's tightest turn the reference leaves for the feedback (each way).
CURVATURE_RESERVE = 0.1
#: Cruise speed [m/s] on the stretches too tight for the disturbance at the cruise speed (the
#: steering's authority against a heading-rate disturbance grows with the speed).
TURN_SPEED = 0.55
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
        The robot (:class:`~studio.robot.contract.MobileRobot`, for the limit checks).
    extra
        ``v0``, ``delta0`` (initial actuators), ``raw_violations`` (baselines), ``fallbacks``,
        ``setup_s`` (building the QPs and filter gains before the loop [s], not in ``wall_s``),
        ``warm_steps`` (steps the estimator ran as a time-varying filter),
        ``reference_departure_m`` (largest distance of the reference geometry from the input
        path [m]).
    from_path
        Shape (K,): distance of the true position to the *input* path (unsmoothed, as given)
        [m]; empty when unknown.
    departures
        Where the reference leaves the input path, by how much and why
        (:class:`~studio.control.reference.Departure`).
    ref_s
        Shape (K,): the reference's arc length at each step [m].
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
    limits: MobileRobot
    extra: dict[str, float] = field(default_factory=dict)
    from_path: np.ndarray = field(default_factory=lambda: np.zeros(0))
    departures: tuple[Departure, ...] = ()
    ref_s: np.ndarray = field(default_factory=lambda: np.zeros(0))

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

        ``reference_departures`` lists where the reference leaves the input path, by how much
        and why (:meth:`~studio.control.reference.Departure.as_dict`; empty when it does not).

        Every value is JSON-safe: a finite number, or ``None`` where there is none (never inf
        or NaN), and that one list.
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
        out["reference_departures"] = [d.as_dict() for d in self.departures]  # type: ignore[assignment]
        if self.offset_start:
            out["recovery_s"] = recovery_time(self.t, self.lateral, tol=0.01)
            out["overshoot_m"] = overshoot(self.lateral)
        return {k: v if isinstance(v, list) else _json_safe(v) for k, v in out.items()}

    def misses(self, lateral_m: float = 0.05, heading_deg: float = 5.0) -> list[dict[str, object]]:
        """Where the run missed its reference by more than ``lateral_m`` or ``heading_deg``.

        Lateral over the whole run (from the recovery on after an offset start), heading after
        the first 2 s (as in :meth:`summary`). Each
        miss: ``what`` (``"lateral"`` or ``"heading"``), ``value`` and ``limit`` (m or deg),
        ``t_s`` (the worst moment), ``xy`` (the robot there [m]) and ``s_m`` (the reference's
        arc length there [m]). Empty: the run met both.
        """
        out: list[dict[str, object]] = []
        after = self.t >= self.t[0] + SETTLE_S
        hd = np.degrees(np.abs(self.heading_err)) * after
        lat = np.abs(self.lateral)
        if self.offset_start:  # a start 10 cm off is asked for: count from the recovery on
            rec = recovery_time(self.t, self.lateral, tol=0.01)
            lat = lat * (self.t >= self.t[0] + (rec if math.isfinite(rec) else SETTLE_S))
        for what, series, limit in (
            ("lateral", lat, lateral_m),
            ("heading", hd, heading_deg),
        ):
            i = int(np.argmax(series))
            if float(series[i]) > limit:
                out.append({
                    "what": what, "value": float(series[i]), "limit": float(limit),
                    "t_s": float(self.t[i]),
                    "xy": [float(self.pose[i, 0]), float(self.pose[i, 1])],
                    "s_m": float(self.ref_s[i]) if self.ref_s.size else None,
                })  # fmt: skip
        return out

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


def _controller_name(controller: object) -> str:
    """A baseline's name: its ``name``, else its class or function name."""
    return str(getattr(controller, "name", None) or getattr(controller, "__name__", controller))


def _json_safe(v: float | int | None) -> float | int | None:
    """``v``, or ``None`` when it is not a finite number (inf, NaN)."""
    if v is None or isinstance(v, int):
        return v
    return float(v) if math.isfinite(v) else None


def disturbance_design(sc: Scenario, disturbance_rad_s: float | None = None) -> dict[str, Any]:
    """What the reference must leave steering for (``make_reference``'s keywords).

    By default the scenario's declared heading-rate disturbance, ``bias ± amp`` (for ``field``
    0 … 0.2 rad/s, always turning left), its speed gain and fade speed: a design figure, as a
    real robot's would come from a test drive; the controller still estimates d and g on line.
    A number D instead designs for ±D either way (the sense unknown).
    """
    if disturbance_rad_s is None:
        rng = (sc.dist_bias - abs(sc.dist_amp), sc.dist_bias + abs(sc.dist_amp))
    else:
        if not (math.isfinite(disturbance_rad_s) and disturbance_rad_s >= 0):
            raise ConfigError(f"disturbance_rad_s must be >= 0, got {disturbance_rad_s}")
        rng = (-float(disturbance_rad_s), float(disturbance_rad_s))
    return {
        "disturbance_rad_s": rng,
        "speed_gain": min(sc.speed_gain, 1.0),
        "disturbance_full_speed_mps": sc.dist_full_speed_mps,
    }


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


def _mpc_for(sc: Scenario, base: MPCConfig | None, dt: float | None = None) -> MPCConfig:
    """The MPC configuration: ``base``, with the scenario's actuator lag unless it sets one.

    The lag is a measured property of the actuators (a step response), so the model has it;
    a caller's ``MPCConfig(actuator_tau=...)`` (0 included) overrides it. Without ``base`` the
    MPC runs at the robot's control period ``dt`` [s] when given (a ``base`` with another
    period is refused by :class:`~studio.control.mpc.LagMPC`).
    """
    cfg = base or (MPCConfig() if dt is None else MPCConfig(dt=dt))
    return replace(cfg, actuator_tau=sc.actuator_tau) if cfg.actuator_tau is None else cfg


# Columns of a loop row (``_NCOL`` floats per step in one flat list; see :func:`_steps`).
_NCOL = 20
_X, _Y, _PHI = 0, 1, 2
_V, _DELTA, _KAPPA, _STEP_S, _SOLVE_S, _STATUS, _SCHED, _DHAT = 6, 7, 8, 9, 10, 11, 12, 13
_STATUSES = ("unconstrained", "qp", "fallback")

#: The columns of :attr:`TrackProgress.new` and :attr:`TrackProgress.samples`, each (n,).
PROGRESS_KEYS = (
    "t", "x", "y", "heading", "ref_x", "ref_y", "ref_heading", "x_err", "y_err", "lateral",
    "heading_err", "v_cmd", "delta_cmd", "kappa_cmd", "step_s", "d_true", "d_hat",
)  # fmt: skip

#: A chunk longer than any run: one yield at the end.
_ONE_CHUNK = 1 << 62


class _Columns(Protocol):
    def view(self, a: int, b: int) -> dict[str, np.ndarray]: ...


def _read_only(cols: dict[str, np.ndarray], a: int, b: int) -> dict[str, np.ndarray]:
    out = {}
    for k, v in cols.items():
        w = v[a:b]
        w.flags.writeable = False  # a view of shared storage: the consumer must not write it
        out[k] = w
    return out


class _LiveColumns:
    """The progress columns of a running loop, converted from its row log when first asked for.

    One (K,) array per key, filled up to the furthest row anyone asked for, so each row is
    converted once however often :attr:`TrackProgress.samples` is read, and a consumer that
    never reads pays nothing. Rows below the loop's step never change, so views stay valid.
    """

    def __init__(self, rows: list[float], d_true: list[float], ref: Reference) -> None:
        self._rows = rows
        self._d_true = d_true
        self._ref = ref
        self._buf = {k: np.empty(len(ref)) for k in PROGRESS_KEYS}
        self._filled = 0
        self._segs = PathSegments(ref.path_xy, ref.path_s, 1.5)  # lateral_to_path's default window
        # A progress item may be read in another thread than the loop's (a UI pushing it).
        self._lock = threading.Lock()

    def view(self, a: int, b: int) -> dict[str, np.ndarray]:
        with self._lock:
            if b > self._filled:
                self._fill(self._filled, b)
                self._filled = b
        return _read_only(self._buf, a, b)

    def _fill(self, a: int, b: int) -> None:
        blk = np.asarray(self._rows[a * _NCOL : b * _NCOL], dtype=float).reshape(b - a, _NCOL)
        ref, buf = self._ref, self._buf
        lat, th, _ = lateral_to_segments(blk[:, _X : _Y + 1], self._segs, ref.s[a:b])
        cols = {
            "t": ref.t[a:b],
            "x": blk[:, _X],
            "y": blk[:, _Y],
            "heading": blk[:, _PHI],
            "ref_x": ref.x[a:b],
            "ref_y": ref.y[a:b],
            "ref_heading": ref.heading[a:b],
            "x_err": blk[:, _X] - ref.x[a:b],
            "y_err": blk[:, _Y] - ref.y[a:b],
            "lateral": lat,
            "heading_err": np.asarray(wrap(blk[:, _PHI] - th)),
            "v_cmd": blk[:, _V],
            "delta_cmd": blk[:, _DELTA],
            "kappa_cmd": blk[:, _KAPPA],
            "step_s": blk[:, _STEP_S],
            "d_true": np.asarray(self._d_true[a:b], dtype=float),
            "d_hat": blk[:, _DHAT],
        }
        for k, v in cols.items():
            buf[k][a:b] = v


class _ResultColumns:
    """The progress columns of a finished run, straight from its :class:`TrackResult`."""

    def __init__(self, r: TrackResult) -> None:
        self._cols = {
            "t": r.t, "x": r.pose[:, 0], "y": r.pose[:, 1], "heading": r.pose[:, 2],
            "ref_x": r.ref[:, 0], "ref_y": r.ref[:, 1], "ref_heading": r.ref[:, 2],
            "x_err": r.x_err, "y_err": r.y_err, "lateral": r.lateral,
            "heading_err": r.heading_err, "v_cmd": r.v_cmd, "delta_cmd": r.delta_cmd,
            "kappa_cmd": r.kappa_cmd, "step_s": r.step_s, "d_true": r.d_true, "d_hat": r.d_hat,
        }  # fmt: skip

    def view(self, a: int, b: int) -> dict[str, np.ndarray]:
        return _read_only(self._cols, a, b)


@dataclass(frozen=True, eq=False)  # items are compared by identity (they hold arrays)
class TrackProgress:
    """Where a stepped run is, after a chunk of control steps.

    Attributes
    ----------
    step
        Control steps done (1 … ``total``); the rows logged so far.
    total
        Steps in the whole run, K.
    t
        Simulated time of the newest row [s] (``samples["t"][-1]``).
    start
        First row of this chunk: :attr:`new` holds rows ``start … step − 1``.
    result
        The run's :class:`TrackResult` on the last item (``step == total``), else ``None``.

    :attr:`new` (this chunk's rows) and :attr:`samples` (every row so far) are dicts of
    read-only float64 arrays, keys :data:`PROGRESS_KEYS`: ``t`` [s]; true pose ``x``, ``y``
    [m], ``heading`` [rad]; time reference ``ref_x``, ``ref_y``, ``ref_heading``; ``x_err``,
    ``y_err`` (true minus reference [m]); ``lateral`` [m] and ``heading_err`` [rad] against
    the path, as in :class:`TrackResult`; commands ``v_cmd`` [m/s], ``delta_cmd`` [rad],
    ``kappa_cmd`` [1/m]; ``step_s`` (controller step [s]); ``d_true``, ``d_hat`` [rad/s].
    They are computed on first access (views of one buffer per run: reading both costs about
    the chunk's rows, not the whole run) and equal the result's arrays (the metrics are
    computed row by row).
    """

    step: int
    total: int
    t: float
    start: int
    result: TrackResult | None
    _columns: _Columns = field(repr=False, compare=False)

    @property
    def done(self) -> bool:
        """Whether this is the last item (it carries the result)."""
        return self.result is not None

    @property
    def fraction(self) -> float:
        """``step / total``, in (0, 1]."""
        return self.step / self.total if self.total else 1.0

    @property
    def new(self) -> dict[str, np.ndarray]:
        """This chunk's rows, each (step − start,)."""
        return self._columns.view(self.start, self.step)

    @property
    def samples(self) -> dict[str, np.ndarray]:
        """Every row so far, each (step,)."""
        return self._columns.view(0, self.step)

    @classmethod
    def finished(cls, result: TrackResult) -> TrackProgress:
        """A single last item for a run already done (e.g. from a cache): every row is new."""
        n = int(result.t.shape[0])
        return cls(n, n, float(result.t[-1]), 0, result, _ResultColumns(result))


class _Recorder:
    """Drives a run with ``inner`` and records what a learner needs: the previous run's log."""

    def __init__(self, inner: Compensator) -> None:
        self.inner = inner
        self.name = inner.name
        self.residual: list[float] = []
        self.d_hat: list[float] = []

    def reset(self) -> None:
        self.inner.reset()
        self.residual.clear()
        self.d_hat.clear()

    def update(self, obs: CompObs) -> tuple[float, float]:
        d, dd = self.inner.update(obs)
        self.residual.append(obs.residual)
        self.d_hat.append(d)
        return d, dd


def train_compensator(
    comp: Compensator,
    path_xy: np.ndarray,
    *,
    scenario: str | Scenario = "nominal",
    seed: int = 0,
    speed: float = 0.4,
    robot: MobileRobot | None = None,
    reference: Reference | None = None,
    cancel: Cancel | None = None,
) -> float | None:
    """Give a compensator that learns from a previous run (``needs_training``) that run.

    The previous run is the same path, scenario and reference with the compensator's
    ``training_compensator`` (``dob`` for the GRU), default MPC, filter and schedule, no offset
    start and noise seed ``seed + 1000`` (never the evaluated run's noise); its log goes to
    ``comp.fit_run``. :func:`track_steps` calls this for a compensator it builds by name.

    Returns
    -------
    float or None
        The final training loss; ``None`` when ``comp`` needs no training.
    """
    if not needs_training(comp):
        return None
    rec = _Recorder(make_compensator(getattr(comp, "training_compensator", "dob")))
    for _ in track_steps(
        path_xy,
        scenario=scenario,
        compensator=rec,
        seed=seed + 1000,
        speed=speed,
        robot=robot,
        reference=reference,
        chunk_steps=_ONE_CHUNK,
        cancel=cancel,
    ):
        pass
    dt = reference.dt if reference is not None else (robot or default_robot()).control_period_s
    run = TrainingRun(np.asarray(rec.residual), np.asarray(rec.d_hat), dt, seed)
    return float(comp.fit_run(run))  # type: ignore[attr-defined]


def _cancel_test(cancel: Cancel | None) -> Callable[[], bool] | None:
    if cancel is None:
        return None
    is_set = getattr(cancel, "is_set", None)
    if callable(is_set):
        return is_set  # type: ignore[no-any-return]
    if callable(cancel):
        return cancel
    raise ConfigError(
        f"cancel must be a threading.Event or a callable, got {type(cancel).__name__}"
    )


def track_steps(
    path_xy: np.ndarray,
    *,
    scenario: str | Scenario = "nominal",
    compensator: str | Compensator = "dob",
    offset_start: bool = False,
    seed: int = 0,
    duration_s: float | None = None,
    speed: float = 0.4,
    robot: MobileRobot | None = None,
    mpc_config: MPCConfig | None = None,
    estimator_config: EstimatorConfig | None = None,
    schedule: Schedule | None = DEFAULT_SCHEDULE,
    stop_at_end: bool = True,
    reference: Reference | None = None,
    compensator_options: dict[str, object] | None = None,
    controller: str | ControllerFactory = "mpc",
    chunk_steps: int = 50,
    cancel: Cancel | None = None,
    curvature_reserve: float = CURVATURE_RESERVE,
    disturbance_rad_s: float | None = None,
    widen: bool = False,
) -> Iterator[TrackProgress]:
    """Track a floor path with a mobile robot's MPC in a simulated scenario, chunk by chunk.

    Everything before the loop happens in this call (so a bad argument raises here, not at the
    first ``next``): the reference, the compensator, its previous run if it learns from one,
    the controller's QPs and the plant's noise. The loop then runs when iterated.

    Parameters
    ----------
    path_xy
        Shape (N, 2), floor points [m] in travel order.
    scenario
        A name of :func:`~studio.control.scenarios.scenario_names` (``"nominal"``,
        ``"drift"``, ``"field"``) or a :class:`Scenario`.
    compensator
        A name of :func:`~studio.control.compensators.compensator_names` (``"none"``,
        ``"dob"``, ``"rbf"``, ``"gru"``) or an instance. One built by name that learns from a
        previous run (``gru``) is given that run first (:func:`train_compensator`); an
        instance is used as it is.
    offset_start
        Start 10 cm to the left of the path, heading 0.1 rad further left (away from it).
    seed
        Seed of every random stream (noise); the same seed gives the same run.
    duration_s
        Simulated time [s]; default: the reference's length (path time + 1 s).
    speed
        Cruise speed [m/s].
    robot, mpc_config, estimator_config, schedule
        Override the defaults (the robot: any :class:`~studio.robot.contract.MobileRobot`,
        the BIT-6NAZA when None; MPC, filter noise model, weight scheduling). An
        ``mpc_config`` without ``actuator_tau`` gets the scenario's lag; without one, the MPC
        runs at the robot's control period.
    stop_at_end
        Decelerate to a stop at the path's end (else carry on straight).
    reference
        A ready reference (then ``path_xy``, ``speed`` and ``stop_at_end`` only give the metric
        geometry).
    compensator_options
        Keyword options for a compensator given by name.
    controller
        ``"mpc"`` (ours), or a callable ``(robot, reference) -> controller`` with
        :class:`~studio.control.tracker.MPCTracker`'s step interface: the benchmark's
        baselines (``studio.bench.baselines``: rebuilt MPC, LQR, pure pursuit), which ignore
        the compensator and read the measured pose directly.
    chunk_steps
        Control steps between two items (50 = 0.5 s simulated at T = 0.01 s); ≥ 1.
    cancel
        A :class:`threading.Event` or a callable, tested before every step (and in the
        previous run of a learning compensator); once true the run raises
        :class:`~studio.errors.RunCancelled`. Closing the generator also stops it.
    curvature_reserve
        Share of the steering's tightest turn (each way) the reference leaves to the feedback.
    disturbance_rad_s
        The heading-rate disturbance the reference leaves steering for, either way [rad/s];
        ``None``: the scenario's own range (:func:`disturbance_design`).
    widen
        Bend even corners and U-turns far tighter than the robot into drivable turns, however
        far from the path (``make_reference(widen=True)``); else they are smoothed and cut.

    Yields
    ------
    TrackProgress
        After every chunk; ``step`` grows by ``chunk_steps`` (the last chunk may be shorter)
        and the last item (``step == total``) carries the :class:`TrackResult`.

    Raises
    ------
    ConfigError
        A bad robot (not a ``MobileRobot``), speed, scenario, compensator, option, controller
        or ``chunk_steps``.
    ControlError
        The simulation diverged.
    RunCancelled
        ``cancel`` turned true.
    """
    if isinstance(chunk_steps, bool) or not isinstance(chunk_steps, int) or chunk_steps < 1:
        raise ConfigError(f"chunk_steps must be an integer >= 1, got {chunk_steps!r}")
    if not 0.0 <= curvature_reserve < 1.0:
        raise ConfigError(f"curvature_reserve must be in [0, 1), got {curvature_reserve}")
    cancelled = _cancel_test(cancel)
    rb = robot or default_robot()
    if not isinstance(rb, MobileRobot):
        raise ConfigError(
            f"robot must be a mobile robot (studio.robot.contract.MobileRobot); "
            f"{type(rb).__name__} lacks {', '.join(missing_members(rb, MobileRobot))}",
            field="robot",
        )
    sc = get_scenario(scenario) if isinstance(scenario, str) else scenario
    if not (0 < speed <= rb.speed_max_mps):
        raise ConfigError(f"speed must be in (0, {rb.speed_max_mps}] m/s, got {speed}")
    if controller != "mpc" and not callable(controller):
        raise ConfigError(
            f"controller must be 'mpc' or a callable (robot, reference) -> controller (the "
            f"benchmark's baselines, studio.bench.baselines), got {controller!r}"
        )
    T = rb.control_period_s
    if reference is None:
        reference = make_reference(
            path_xy,
            dt=T,
            speed=speed,
            duration_s=duration_s,
            stop_at_end=stop_at_end,
            # A reserve of the tightest turn each way leaves steering for the feedback, or the
            # disturbance's share where that is more (reference.curvature_limits); a path
            # tighter than that is widened as little as possible (reported in the departures).
            curvature_max=rb.curvature_max,
            curvature_min=rb.curvature_min,
            curvature_reserve=curvature_reserve,
            curvature_policy="smooth",
            # the command must stay inside the speed box with the speed gain made up for
            turn_speed=min(TURN_SPEED, 0.95 * rb.speed_max_mps * min(sc.speed_gain, 1.0)),
            widen=widen,
            **disturbance_design(sc, disturbance_rad_s),
        )
    ref = reference
    comp = (
        make_compensator(compensator, **(compensator_options or {}))
        if isinstance(compensator, str)
        else compensator
    )
    # The baselines ignore the compensator: no previous run for them.
    if isinstance(compensator, str) and controller == "mpc" and needs_training(comp):
        train_compensator(
            comp, path_xy, scenario=sc, seed=seed, speed=speed, robot=rb, reference=ref,
            cancel=cancel,
        )  # fmt: skip
    comp.reset()
    mcfg = _mpc_for(sc, mpc_config, T)
    ecfg = estimator_config or _estimator_for(sc)
    ctrl: MPCTracker
    if controller == "mpc":
        ctrl = MPCTracker(
            rb, ref, mpc_config=mcfg, estimator_config=ecfg, compensator=comp, schedule=schedule
        )
    else:
        ctrl = controller(rb, ref)  # type: ignore[operator]
    plant = Plant(rb, sc, n_steps=len(ref), seed=seed, dt=T)
    x0, y0, p0 = float(ref.x[0]), float(ref.y[0]), float(ref.heading[0])
    if offset_start:
        x0 -= 0.10 * math.sin(p0)
        y0 += 0.10 * math.cos(p0)
        p0 += 0.10
    v_init, d_init = ctrl.initial_command()
    plant.reset((x0, y0, p0), v_init, d_init)
    return _steps(
        path_xy, ref, ctrl, plant, sc, comp, rb, offset_start, controller, v_init, d_init,
        chunk_steps, cancelled,
    )  # fmt: skip


def _steps(
    path_xy: np.ndarray,
    ref: Reference,
    ctrl: MPCTracker,
    plant: Plant,
    sc: Scenario,
    comp: Compensator,
    rb: MobileRobot,
    offset_start: bool,
    controller: str | ControllerFactory,
    v_init: float,
    d_init: float,
    chunk: int,
    cancelled: Callable[[], bool] | None,
) -> Iterator[TrackProgress]:
    """The loop of :func:`track_steps`, one chunk per item."""
    K = len(ref)
    # The step's figures go into one flat list of floats, converted once at the end: cheaper
    # than writing a dozen numpy arrays element by element. Flat, not a tuple per step, so that
    # the log holds no container objects: a kept tuple per step would make the garbage
    # collector run every ~700 steps, inside a step, for 0.1–0.5 ms.
    rows: list[float] = []
    extend = rows.extend
    codes = {s: i for i, s in enumerate(_STATUSES)}
    est = ctrl.est
    d_list: list[float] = []
    d_append = d_list.append
    t_list = ref.t.tolist()
    live = _LiveColumns(rows, d_list, ref)
    perf = time.perf_counter
    wall = 0.0  # the loop's own time: not the consumer's between two items
    for c0 in range(0, K, chunk):
        c1 = min(c0 + chunk, K)
        w0 = perf()
        for k in range(c0, c1):
            if cancelled is not None and cancelled():
                raise RunCancelled(
                    f"run cancelled after {k} of {K} control steps (t = {t_list[k]:.2f} s)"
                )
            st = plant.state
            z = plant.measure(k)
            t0 = perf()
            v, d = ctrl.step(k, z)
            t1 = perf()
            info = ctrl.last_info
            extend(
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
        wall += perf() - w0
        result = None
        if c1 == K:
            result = _result(path_xy, ref, rows, d_list, wall, ctrl, sc, comp, rb, offset_start,
                             controller, v_init, d_init)  # fmt: skip
        yield TrackProgress(c1, K, t_list[c1 - 1], c0, result, live)


def _result(
    path_xy: np.ndarray,
    ref: Reference,
    rows: list[float],
    d_list: list[float],
    wall: float,
    ctrl: MPCTracker,
    sc: Scenario,
    comp: Compensator,
    rb: MobileRobot,
    offset_start: bool,
    controller: str | ControllerFactory,
    v_init: float,
    d_init: float,
) -> TrackResult:
    """The :class:`TrackResult` of a finished loop: arrays from the row log, metrics over all."""
    est = ctrl.est
    log = np.asarray(rows, dtype=float).reshape(-1, _NCOL)
    pose = log[:, 0:3]
    meas = log[:, 3:6]
    v_cmd, d_cmd, k_cmd = log[:, _V], log[:, _DELTA], log[:, _KAPPA]
    step_s, solve_s = log[:, _STEP_S], log[:, _SOLVE_S]
    status = np.array(_STATUSES)[log[:, _STATUS].astype(int)]
    sched = log[:, _SCHED] > 0.5
    d_hat = log[:, _DHAT]
    est_log = log[:, 14:20]
    t_arr = ref.t

    lat, th, _ = lateral_to_path(pose[:, :2], ref.path_xy, ref.path_s, ref.s)
    # Against the path as the user gave it (the reference may be widened to the turning
    # limits, by up to tens of cm on a lobe, so the nearest point, not a window along the arc).
    in_xy, _ = resample_path(path_xy, float(np.median(np.diff(ref.path_s))))
    from_path = distance_to_polyline(pose[:, :2], in_xy)[0]
    departure = float(np.max(distance_to_polyline(ref.path_xy, in_xy)[0]))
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
        compensator=comp.name if controller == "mpc" else f"{_controller_name(controller)} (none)",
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
        departures=ref.departures,
        ref_s=ref.s.copy(),
    )


def track(
    path_xy: np.ndarray,
    *,
    scenario: str | Scenario = "nominal",
    compensator: str | Compensator = "dob",
    offset_start: bool = False,
    seed: int = 0,
    duration_s: float | None = None,
    speed: float = 0.4,
    robot: MobileRobot | None = None,
    mpc_config: MPCConfig | None = None,
    estimator_config: EstimatorConfig | None = None,
    schedule: Schedule | None = DEFAULT_SCHEDULE,
    stop_at_end: bool = True,
    reference: Reference | None = None,
    compensator_options: dict[str, object] | None = None,
    controller: str | ControllerFactory = "mpc",
    chunk_steps: int = 50,
    cancel: Cancel | None = None,
    on_progress: Callable[[TrackProgress], None] | None = None,
    curvature_reserve: float = CURVATURE_RESERVE,
    disturbance_rad_s: float | None = None,
    widen: bool = False,
) -> TrackResult:
    """Track a floor path with a mobile robot's MPC in a simulated scenario, to the end.

    :func:`track_steps` consumed to its last item; the parameters are its own, plus
    ``on_progress``, called with every item (every ``chunk_steps`` steps, the last one carrying
    the result). Without ``on_progress`` the loop runs as one chunk.

    Returns
    -------
    TrackResult
    """
    steps = track_steps(
        path_xy,
        scenario=scenario,
        compensator=compensator,
        offset_start=offset_start,
        seed=seed,
        duration_s=duration_s,
        speed=speed,
        robot=robot,
        mpc_config=mpc_config,
        estimator_config=estimator_config,
        schedule=schedule,
        stop_at_end=stop_at_end,
        reference=reference,
        compensator_options=compensator_options,
        controller=controller,
        chunk_steps=chunk_steps if on_progress is not None else _ONE_CHUNK,
        cancel=cancel,
        curvature_reserve=curvature_reserve,
        disturbance_rad_s=disturbance_rad_s,
        widen=widen,
    )
    result: TrackResult | None = None
    for item in steps:
        if on_progress is not None:
            on_progress(item)
        result = item.result
    if result is None:  # cannot happen: the last item carries it
        raise ControlError("the run ended without a result")
    return result
