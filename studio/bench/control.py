"""Control benchmark: our MPC against a rebuilt-every-step MPC, LQR and pure pursuit.

All on the benchmark C-shape (semicircle R = 1.5 m then a straight, 0.4 m/s, 20 s, T = 0.01 s),
scenario ``seed`` unless a row says otherwise, in one run on one machine. ``ours_s`` and
``peer_s`` are median seconds per control step, except the closed-loop rows (seconds of wall time
per simulated second). Speed is measured here, never asserted in tests.
"""

from __future__ import annotations

import numpy as np

from studio.bench.table import BenchRow, format_table
from studio.control.mpc import MPCConfig
from studio.control.reference import c_shape_path
from studio.control.track import TrackResult, track


def _run(controller: str = "mpc", *, duration: float, **kw: object) -> TrackResult:
    return track(
        c_shape_path(),
        duration_s=duration,
        stop_at_end=False,
        controller=controller,
        **kw,  # type: ignore[arg-type]
    )


def _acc(r: TrackResult) -> str:
    s = r.summary()
    return f"max lat {s['max_lateral_m'] * 100:.3f} cm, rms {s['rms_lateral_m'] * 100:.3f} cm"


def _best_of(n: int, fn):  # type: ignore[no-untyped-def]
    """The run with the smallest wall time of ``n`` (the machine is shared: the quietest)."""
    runs = [fn() for _ in range(n)]
    return min(runs, key=lambda r: r.wall_s)


def run(*, quick: bool = False) -> list[BenchRow]:
    """Measure and return the table rows (see the module docstring)."""
    dur = 20.0
    reps = 1 if quick else 3
    rows: list[BenchRow] = []
    ours = _best_of(reps, lambda: _run(duration=dur, scenario="seed", compensator="dob"))
    ours_d = _best_of(
        reps,
        lambda: _run(
            duration=dur, scenario="seed", compensator="dob", mpc_config=MPCConfig(solver="daqp")
        ),
    )
    reb = _run("rebuilt_mpc", duration=2.0 if quick else 5.0, scenario="seed")
    lqr = _best_of(reps, lambda: _run("lqr", duration=dur, scenario="seed"))
    pp = _best_of(reps, lambda: _run("pure_pursuit", duration=dur, scenario="seed"))
    ours_none = _run(duration=dur, scenario="seed", compensator="none")
    med = lambda r: float(np.median(r.step_s))  # noqa: E731
    rows.append(
        BenchRow(
            "control",
            "MPC step (estimator+dob+MPC), OSQP fallback",
            med(ours),
            "rebuilt condensed MPC (OSQP setup + DARE per step)",
            med(reb),
            "<= 40 µs",
            f"ours {_acc(ours)}; rebuilt {_acc(reb)} over {reb.duration_s:.0f} s, no compensator",
        )
    )
    rows.append(
        BenchRow(
            "control",
            "MPC step, DAQP fallback",
            med(ours_d),
            "same, OSQP fallback",
            med(ours),
            "<= 40 µs",
            _acc(ours_d),
        )
    )
    for name, r in (("LQR (clipped)", lqr), ("pure pursuit 0.3 m", pp)):
        rows.append(
            BenchRow(
                "control",
                f"MPC step vs {name}",
                med(ours),
                name,
                med(r),
                "",
                f"{name}: {_acc(r)}, raw increment breaks "
                f"{r.extra.get('raw_violations', 0):.0f}; ours none: {_acc(ours_none)}",
            )
        )
    qp = ours.status == "qp"
    qp_d = ours_d.status == "qp"
    if np.any(qp) and np.any(qp_d):
        rows.append(
            BenchRow(
                "control",
                "QP solve when constrained: DAQP",
                float(np.median(ours_d.solve_s[qp_d])),
                "OSQP (warm, fixed pattern, eps 1e-5)",
                float(np.median(ours.solve_s[qp])),
                "",
                f"{int(qp.sum())} of {qp.shape[0]} steps needed a QP; the rest took the "
                f"unconstrained optimum in {np.median(ours.solve_s[~qp]) * 1e6:.1f} µs",
            )
        )
    rows.append(
        BenchRow(
            "control",
            "closed loop, wall s per simulated s",
            ours.wall_s / ours.duration_s,
            "rebuilt MPC",
            reb.wall_s / reb.duration_s,
            ">= 200x real time",
            f"ours {ours.duration_s / ours.wall_s:.0f}x real time (quietest of {reps}), "
            f"daqp {ours_d.duration_s / ours_d.wall_s:.0f}x",
        )
    )
    field = _best_of(reps, lambda: _run(duration=dur, scenario="field", compensator="dob"))
    fs = field.summary()
    rows.append(
        BenchRow(
            "control",
            "closed loop, field scenario",
            field.wall_s / field.duration_s,
            "",
            None,
            ">= 200x real time",
            f"{field.duration_s / field.wall_s:.0f}x; max lat {fs['max_lateral_m'] * 100:.3f} cm, "
            f"max heading {fs['max_heading_deg']:.2f}° (all {fs['max_heading_deg_all']:.2f}°)",
        )
    )
    return rows


if __name__ == "__main__":
    print(format_table(run()))
