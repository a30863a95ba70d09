"""Worst case over noise seeds in the ``field`` scenario (dob), against issue 4's targets.

Run from the repository root::

    python docs/scripts/sweep_field_seeds.py                 # benchmark C, both ways, seeds 0-9
    python docs/scripts/sweep_field_seeds.py --learned       # + the default session's takes
    python docs/scripts/sweep_field_seeds.py --seeds 20 --learned-seeds 10

For each path it runs every seed twice (on the path, and with the 10 cm / 0.1 rad offset start;
the learned takes only on the path, as ``studio run`` does) and prints one markdown row of the
worst figures and whether each meets its target: max lateral ≤ 1 cm, max heading ≤ 1° after 2 s
and ≤ 1.5° over the whole run, recovery ≤ 2.5 s, overshoot ≤ 0.5 cm, no limit violations. The
real-time factor is the median over the on-path runs (noisy on a shared machine).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable

import numpy as np

from studio.control import TrackResult, c_shape_path, track

TARGETS = {"lat": 1.0, "head": 1.0, "head_all": 1.5, "rec": 2.5, "over": 0.5}


def _worst(
    name: str, run: Callable[[int, bool], TrackResult], seeds: range, offset: bool
) -> dict[str, float | str]:
    """Worst figures of ``run(seed, offset_start)`` over ``seeds``."""
    on = [run(s, False).summary() for s in seeds]
    off = [run(s, True).summary() for s in seeds] if offset else []
    row: dict[str, float | str] = {
        "path": name,
        "lat": max(m["max_lateral_m"] for m in on) * 100,
        "head": max(m["max_heading_deg"] for m in on),
        "head_all": max(m["max_heading_deg_all"] for m in on),
        # None: never stayed under 1 cm (counts as the worst case)
        "rec": max(
            (float("inf") if m["recovery_s"] is None else m["recovery_s"] for m in off),
            default=float("nan"),
        ),
        "over": max((m["overshoot_m"] for m in off), default=float("nan")) * 100,
        "viol": sum(m["constraint_violations"] for m in on + off),
        "rt": float(np.median([m["realtime_factor"] for m in on])),
    }
    return row


def _fmt(row: dict[str, float | str], n: int) -> str:
    def cell(key: str, fmt: str) -> str:
        v = float(row[key])
        if np.isnan(v):
            return "-"
        ok = v <= TARGETS[key] + 1e-12
        return f"{v:{fmt}}" + ("" if ok else " ✗")

    return (
        f"| {row['path']} | {n} | {cell('lat', '.3f')} | {cell('head', '.2f')} | "
        f"{cell('head_all', '.2f')} | {cell('rec', '.2f')} | {cell('over', '.2f')} | "
        f"{int(row['viol'])} | {float(row['rt']):.0f}× |"
    )


def main(argv: list[str] | None = None) -> None:
    """Parse the options, run the sweep, print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10, help="benchmark C: seeds 0..N-1")
    ap.add_argument("--learned", action="store_true", help="also the default session's takes")
    ap.add_argument("--learned-seeds", type=int, default=5, help="learned takes: seeds 0..N-1")
    a = ap.parse_args(argv)
    print(
        "| path | seeds | max lat [cm] (≤ 1) | max head >2 s [°] (≤ 1) | max head all [°] "
        "(≤ 1.5) | recovery [s] (≤ 2.5) | overshoot [cm] (≤ 0.5) | limit violations | "
        "real time (median) |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for direction in ("left", "right"):
        path = c_shape_path(direction=direction)

        def run_c(seed: int, off: bool, p: np.ndarray = path) -> TrackResult:
            return track(
                p, scenario="field", compensator="dob", seed=seed, offset_start=off,
                duration_s=20.0, stop_at_end=False,
            )  # fmt: skip

        row = _worst(f"benchmark C, {direction}", run_c, range(a.seeds), offset=True)
        print(_fmt(row, a.seeds), flush=True)
    if a.learned:
        from studio.pipeline import Pipeline

        for take in ("straight_line.skeleton", "c_shape.json.gz"):
            pipe = Pipeline.for_file(f"sessions/default/{take}")
            plan = pipe.plan()
            speed = pipe.plan_params.speed_m_s

            def run_l(seed: int, off: bool, p: np.ndarray = plan.path, v: float = speed):
                return track(p, scenario="field", compensator="dob", seed=seed, speed=v)

            row = _worst(f"learned {take} ({plan.length_m:.2f} m)", run_l,
                         range(a.learned_seeds), offset=False)  # fmt: skip
            print(_fmt(row, a.learned_seeds), flush=True)


if __name__ == "__main__":
    main()
