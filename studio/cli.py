"""The ``studio`` command line: a thin face over :mod:`studio.pipeline`.

Every sub-command parses its arguments, asks the pipeline, and prints. A :class:`StudioError`
becomes one line on stderr and exit status 2; no traceback reaches the user (an unexpected
exception is reported as an internal error, also on one line, with exit status 3).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from studio.errors import StudioError

EXIT_USER_ERROR = 2
EXIT_INTERNAL_ERROR = 3


def _json_safe(obj: Any) -> Any:
    """JSON has no NaN or infinity: write them as ``null`` so any parser reads the output."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_json_safe(v) for v in obj]
    return obj


def _print_json(obj: Any) -> None:
    print(json.dumps(_json_safe(obj), indent=2, allow_nan=False))


def _natural(text: str) -> int:
    """argparse type: an integer >= 0 (seeds, counts)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, got {value}")
    return value


def _cmd_inspect(args: argparse.Namespace) -> int:
    from studio import pipeline

    summary = pipeline.inspect_file(
        Path(args.file),
        body=args.body,
        sensor_height_m=args.sensor_height,
        tilt_deg=args.tilt,
        bvh_unit=args.bvh_unit,
    )
    if args.json:
        _print_json(summary)
    else:
        print(pipeline.format_inspect(summary))
    return 0


def _cmd_track(args: argparse.Namespace) -> int:
    from studio import pipeline

    summary = pipeline.track_file(
        Path(args.path),
        scenario=args.scenario,
        compensator=args.compensator,
        offset_start=args.offset_start,
        seed=args.seed,
    )
    for warning in pipeline.track_warnings(Path(args.path), summary):
        print(f"studio track: warning: {warning}", file=sys.stderr)
    if args.json:
        _print_json(summary)
    else:
        print(pipeline.format_track(summary))
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    from studio import pipeline

    report = pipeline.run_session(
        Path(args.session) if args.session else None,
        scenario=args.scenario,
        compensator=args.compensator,
        n_components=args.components,
        seed=args.seed,
    )
    if args.json:
        _print_json(report)
    else:
        print(pipeline.format_run(report))
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    from studio.bench import runner

    rows = runner.run(sections=args.only, quick=args.quick)
    if args.json:
        _print_json([r.as_dict() for r in rows])
    else:
        print(runner.format_table(rows))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="studio",
        description="LfD Studio: from Kinect recordings to a robot that reproduces the skill.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("inspect", help="summarise a recording: format, bodies, floor, track")
    p.add_argument("file", help="a recording (NTU .skeleton, Kinectron JSON, k4abt, BVH, native)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--body", help="the demonstrator's body id (default: largest motion)")
    p.add_argument("--sensor-height", type=float, help="sensor height in m, if the floor fit fails")
    p.add_argument("--tilt", type=float, help="sensor tilt in degrees, if the floor fit fails")
    p.add_argument(
        "--bvh-unit",
        default="auto",
        choices=("auto", "m", "cm", "mm", "inch"),
        help="length unit of a BVH file (default: guessed from the figure's height)",
    )
    p.set_defaults(func=_cmd_inspect)

    p = sub.add_parser("track", help="track a path (CSV of x,y in m) with the BIT-6NAZA MPC")
    p.add_argument("--path", required=True, help="CSV file: x,y in metres, one point per line")
    p.add_argument("--scenario", default="nominal", help="nominal | seed | field")
    p.add_argument("--compensator", default="dob", help="none | dob | rbf | gru")
    p.add_argument("--offset-start", action="store_true", help="start 10 cm / 0.1 rad off")
    p.add_argument("--seed", type=_natural, default=0, help="seed of the scenario's noise")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_track)

    p = sub.add_parser(
        "run", help="recordings -> demonstrations -> learned path -> tracked run, on a session"
    )
    p.add_argument("session", nargs="?", help="session folder (default: the embedded default)")
    p.add_argument("--scenario", default="field", help="nominal | seed | field")
    p.add_argument("--compensator", default="dob", help="none | dob | rbf | gru")
    p.add_argument("--components", type=_natural, default=6, help="GMM components of the skill")
    p.add_argument("--seed", type=_natural, default=0, help="seed of the scenario's noise")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_run)

    p = sub.add_parser("bench", help="time our code against the reference libraries")
    p.add_argument(
        "--only", action="append", help="a section (recordings, learn, control); repeatable"
    )
    p.add_argument("--quick", action="store_true", help="fewer repeats")
    p.add_argument("--json", action="store_true", help="print JSON rows")
    p.set_defaults(func=_cmd_bench)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``studio`` console script; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except StudioError as exc:
        print(f"studio {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USER_ERROR
    except BrokenPipeError:
        # The reader of our output went away (``studio inspect --json | head``): not an error of
        # ours, and nothing more can be printed. Point stdout at devnull so the interpreter's
        # final flush does not raise again.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except KeyboardInterrupt:
        print(f"studio {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # the last line of defence: never a traceback
        print(
            f"studio {args.command}: internal error: {type(exc).__name__}: {exc} "
            "(please report this with the command you ran)",
            file=sys.stderr,
        )
        return EXIT_INTERNAL_ERROR


if __name__ == "__main__":
    sys.exit(main())
