"""The ``studio`` command line: a thin face over :mod:`studio.pipeline` and the session.

Every sub-command parses its arguments, asks the pipeline (or a :class:`~studio.session.Session`)
and prints; all terminal formatting lives here, none in the core. Parameters are given as
``--set NAMESPACE.FIELD=VALUE`` (the names of :mod:`studio.pipeline.params`, validated there).

A :class:`StudioError` (and a refused command line) becomes one line on stderr and exit status
2; no traceback reaches the user (an unexpected exception is reported as an internal error, also
on one line, with exit status 3).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn

from studio import __version__
from studio.errors import ConfigError, InputFileError, StudioError

if TYPE_CHECKING:
    from studio.session import Session

EXIT_USER_ERROR = 2
EXIT_INTERNAL_ERROR = 3
#: ``studio track``: the run missed its reference by more than the thresholds (FAILED line).
EXIT_RUN_FAILED = 4

#: Above this departure of the reference from a given path, ``studio track`` warns (m).
DEPARTURE_WARNING_M = 0.01


# ---------------------------------------------------------------------------------------------
# Output helpers
# ---------------------------------------------------------------------------------------------


def _print_json(obj: Any) -> None:
    from studio.pipeline.core import jsonable

    # JSON has no NaN or infinity: they are written as null, so any parser reads the output
    print(json.dumps(jsonable(obj), indent=2, allow_nan=False))


def _num(v: object, fmt: str) -> str:
    return "-" if v is None else format(v, fmt)


def _cm(v: object, fmt: str = ".2f") -> str:
    return "-" if v is None else format(float(v) * 100.0, fmt)  # type: ignore[arg-type]


# ---------------------------------------------------------------------------------------------
# Terminal formatting (the core returns dictionaries; this turns them into lines)
# ---------------------------------------------------------------------------------------------


def format_inspect(summary: dict[str, Any]) -> str:
    """A human-readable report of a ``studio inspect`` summary (``skeleton.INSPECT_KEYS``)."""
    from studio.skeleton.inspect import format_inspect as _format

    return _format(summary)


def track_warnings(path: Path, summary: dict[str, Any]) -> list[str]:
    """One-line warnings about a tracked path: its scale, and a reference that leaves it."""
    out = []
    scale = summary.get("path", {}).get("scale_warning")
    if scale:
        out.append(f"{path}: {scale}")
    departure = summary["reference_departure_m"]
    if departure > DEPARTURE_WARNING_M:
        robot = summary.get("robot")
        radii = (
            f" (its tightest turns: {robot['min_radius_left_m']:.2f} m left, "
            f"{robot['min_radius_right_m']:.2f} m right)"
            if robot
            else ""
        )
        out.append(
            f"{path}: the path turns tighter than the robot can hold{radii}; its reference "
            f"departs from it by up to {departure * 100:.1f} cm, and the robot stayed within "
            f"{summary['max_from_path_m'] * 100:.1f} cm of it"
        )
    return out


def track_failed_line(path: Path, summary: dict[str, Any]) -> str | None:
    """The ``FAILED`` line of a run that missed its reference (``verdict``), or None.

    It names where (time, position, arc length) and by how much; where a turn of the path is
    tighter than the robot can take, the robot's tightest radii and the option to widen.
    """
    verdict = summary.get("verdict") or {}
    if not verdict.get("failed"):
        return None
    parts = []
    for m in verdict["misses"]:
        if m["what"] == "lateral":
            size = f"{m['value'] * 100:.1f} cm (limit {m['limit'] * 100:g} cm)"
        else:
            size = f"{m['value']:.1f}° of heading (limit {m['limit']:g}°)"
        where = f"t = {m['t_s']:.2f} s, x {m['xy'][0]:.2f}, y {m['xy'][1]:.2f} m"
        parts.append(f"by {size} at {where}")
    line = f"{path}: FAILED: the robot missed its reference " + " and ".join(parts)
    tight = [d for d in summary.get("reference_departures", []) if not d["drivable"]]
    robot = summary.get("robot") or {}
    if tight:
        d = tight[0]
        line += (
            f"; the {d['turn']} turn at s = {d['start_m']:.2f}...{d['end_m']:.2f} m "
            f"(radius {d['path_radius_m']:.2f} m) is tighter than the robot can take"
        )
        if robot:
            line += (
                f": its tightest turns are {robot['min_radius_left_m']:.2f} m left and "
                f"{robot['min_radius_right_m']:.2f} m right"
            )
        line += (
            f", {d['limit_radius_m']:.2f} m {d['turn']} here with a margin for the "
            "disturbance; widen it in the path, or let the reference widen it: --widen"
        )
    return line


def format_track(summary: dict[str, Any]) -> str:
    """The metrics of a tracked run (the keys of ``studio track --json``), one topic a line."""
    s = summary
    lines = []
    if "path" in s:
        pa = s["path"]
        lines.append(
            f"path            {pa['points']} points, {pa['length_m']:.2f} m long, extent "
            f"{pa['extent_m'][0]:.2f} x {pa['extent_m'][1]:.2f} m; {s['duration_s']:.1f} s "
            f"at {pa['speed_m_s']:.2f} m/s"
        )
    if "scenario" in s:
        lines.append(f"run             scenario {s['scenario']}, compensator {s['compensator']}")
    lines += [
        f"lateral error   RMS {s['rms_lateral_m'] * 100:.3f} cm, "
        f"max {s['max_lateral_m'] * 100:.3f} cm",
        f"heading error   RMS {s['rms_heading_deg']:.3f} deg, "
        f"max {s['max_heading_deg']:.3f} deg after 2 s, "
        f"{s['max_heading_deg_all']:.3f} deg over the run",
        f"control step    median {s['step_us_median']:.1f} us, "
        f"p99 {s['step_us_p99']:.1f} us (solver {s['solve_us_median']:.1f} us); "
        f"{s['realtime_factor']:.0f}x real time",
        f"limits          {s['infeasible_steps']} infeasible steps, "
        f"{s['constraint_violations']} constraint violations, "
        f"{s['duration_s']:.2f} s simulated",
        f"reference       the robot stayed within {s['max_from_path_m'] * 100:.2f} cm of "
        f"the path given; its reference departs from it by up to "
        f"{s['reference_departure_m'] * 100:.2f} cm (turning limits)",
    ]
    for d in s.get("reference_departures", []):
        lines.append(f"                {d['reason']}")
    verdict = s.get("verdict")
    if verdict is not None:
        lim = verdict["limits"]
        lines.append(
            "verdict         "
            + ("FAILED" if verdict["failed"] else "met")
            + f" (within {lim['lateral_m'] * 100:g} cm and {lim['heading_deg']:g}° of the "
            "reference)"
        )
    if "recovery_s" in s:
        recovery = s["recovery_s"]
        lines.append(
            "offset start    "
            + (
                f"recovered under 1 cm in {recovery:.2f} s"
                if recovery is not None
                else "never stayed under 1 cm"
            )
            + f", overshoot {s['overshoot_m'] * 100:.3f} cm"
        )
    return "\n".join(lines)


#: How ``studio run`` names each ``skill.method``.
_METHODS = {"dmp_gmr": "DMP+GMR", "dmp": "classic DMP", "gmr_time": "GMM/GMR over time"}


def _skill_line(sk: dict[str, Any]) -> str:
    requested = sk.get("n_components_requested")
    how = " (auto)" if requested == "auto" else ""
    method = sk.get("method", "dmp_gmr")
    k = "basis functions" if method == "dmp" else "K"
    line = f"{_METHODS.get(method, method)}, {k} = {sk['n_components']}{how}"
    if "stiffness" in sk:
        line += f", stiffness {sk['stiffness']:g}, {sk['scaling']} forcing term"
        if sk.get("gate"):
            line += f", {sk['gate']} gate"
    return line


def _plan_line(plan: dict[str, Any]) -> str:
    line = (
        f"{plan['length_m']:.2f} m from ({plan['start_xy'][0]:.2f}, {plan['start_xy'][1]:.2f}) "
        f"to ({plan['goal_xy'][0]:.2f}, {plan['goal_xy'][1]:.2f}), band (2σ, as the plots draw "
        f"it) up to ±{plan['band_max_m'] * 200:.1f} cm"
    )
    if plan.get("max_from_mean_demo_m") is not None:
        line += f"; at most {plan['max_from_mean_demo_m'] * 100:.1f} cm from the demonstrations"
    return line


def _run_lines(run: dict[str, Any], indent: str) -> list[str]:
    return [
        f"{run['scenario']} scenario, {run['compensator']} compensator: "
        f"lateral RMS {run['rms_lateral_m'] * 100:.2f} cm, max "
        f"{run['max_lateral_m'] * 100:.2f} cm; heading max {run['max_heading_deg']:.2f} deg; "
        f"step {run['step_us_median']:.0f} us, {run['realtime_factor']:.0f}x real time",
        f"{indent}robot at most {run['max_from_path_m'] * 100:.2f} cm from "
        "the learned path (the reference is smoothed to the robot's turning limits)",
    ]


def format_run(report: dict[str, Any]) -> str:
    """``studio run FOLDER``: one block per take (``{"session", "takes": [...]}``)."""
    out = [f"session {report['session']}"]
    for take in report["takes"]:
        out.append("")
        out.append(f"== {Path(take['file']).name}")
        if "error" in take:
            out.append(f"   error: {take['error']}")
            continue
        fl, run, plan, sk = take["floor"], take["run"], take["plan"], take["skill"]
        demos = take["demonstrations"]
        height = f"{fl['height_m']:.3f} m" if fl["height_m"] is not None else "?"
        tilt = f"{fl['tilt_deg']:.1f} deg" if fl["tilt_deg"] is not None else "?"
        run_first, run_second = _run_lines(run, "                  ")
        out += [
            f"   recording      {take['format']}, {take['frames']} frames, "
            f"{take['duration_s']:.1f} s, {take['bodies']} bodies",
            f"   cleaning       {take['cleaning']['spikes_removed']} spikes removed, "
            f"{take['cleaning']['samples_interpolated']} joint samples interpolated",
            f"   floor          {fl['method']}: sensor {height} high, tilted {tilt}"
            f"{'' if fl['ok'] else ' (NOT trustworthy)'}",
            f"   ground track   {take['ground_track']['length_m']:.2f} m walked",
            f"   demonstrations {len(demos)}: lengths "
            + ", ".join(f"{d['length_m']:.2f}" for d in demos)
            + " m",
            f"   skill          {_skill_line(sk)}",
            f"   learned path   {_plan_line(plan)}",
            f"   tracked run    {run_first}",
            run_second,
            "   stage seconds  "
            + ", ".join(f"{k} {v * 1e3:.0f} ms" for k, v in take["seconds"].items()),
        ]
    return "\n".join(out)


def format_demos(report: dict[str, Any], sources: Sequence[Any]) -> str:
    """What was found in each source: ``demos_report()`` beside the session's sources."""
    by_source: dict[str, list[dict[str, Any]]] = {}
    for d in report["demos"]:
        by_source.setdefault(d["recording"], []).append(d)
    width = max((len(s.name) for s in sources), default=0)
    lines = []
    for src in sources:
        kind = "table" if src.kind == "trajectory" else "recording"
        head = f"{src.name:<{width}}  {kind:<9}  id {src.id}: "
        found = by_source.get(src.id, [])
        if src.id in report["errors"]:
            lines.append(head + f"no demonstration: {report['errors'][src.id]}")
        elif not found:
            lines.append(
                head + "no demonstration found (give its spans with "
                f"--set 'demos.boundaries={{\"{src.id}\": [[START_S, END_S], ...]}}')"
            )
        else:
            n = len(found)
            lengths = ", ".join(
                f"{d['length_m']:.2f}" + ("" if d["selected"] else " (excluded)") for d in found
            )
            lines.append(head + f"{n} demonstration{'s' if n != 1 else ''}, {lengths} m")
            lines += [_trim_line(d) for d in found if _trimmed(d)]
    return "\n".join(lines)


def _trimmed(d: dict[str, Any]) -> bool:
    t = d.get("trimmed") or {}
    return bool(t.get("start_s") or t.get("end_s"))


def _trim_line(d: dict[str, Any]) -> str:
    """``  c_shape/0: trimmed 0.8 s before the walk (0.09 m)`` (the segmenter's note)."""
    t = d["trimmed"]
    return f"  {d['id']}: " + (
        t.get("note") or f"trimmed {t['start_s']:.1f} s before the walk, {t['end_s']:.1f} s after"
    )


def format_session_run(report: dict[str, Any]) -> str:
    """``studio run SESSION.zip``: demonstrations, the one skill, the tracked run."""
    demos = report["demos"]["demos"]
    chosen = [d for d in demos if d["selected"]]
    lrn, tr = report["learning"], report["tracking"]
    lines = [
        f"session         {report['session']['name']} ({report['session']['file']})",
        f"demonstrations  {len(chosen)} of {len(demos)} selected: "
        + ", ".join(f"{d['id']} {d['length_m']:.2f} m" for d in chosen),
    ]
    for rid, msg in report["demos"]["errors"].items():
        lines.append(f"                {rid}: {msg}")
    lines += [
        f"skill           {_skill_line(lrn['skill'])}",
        f"learned path    {_plan_line(lrn['plan'])}",
    ]
    first, second = _run_lines(tr, "                ")
    lines += [f"tracked run     {first}", second]
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------
# Arguments shared by the commands
# ---------------------------------------------------------------------------------------------


def _natural(text: str) -> int:
    """argparse type: an integer >= 0 (seeds, counts)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, got {value}")
    return value


def _bvh_unit(text: str) -> str | float:
    """argparse type of ``--bvh-unit``: a unit's name, or metres per file unit."""
    from studio.errors import ConfigError
    from studio.skeleton.readers.bvh import check_unit

    try:
        return check_unit(text)
    except ConfigError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _positive(text: str) -> float:
    """argparse type: a finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text}")
    return value


def _components(text: str) -> int | str:
    """argparse type of ``--components``: a whole number or ``auto``."""
    return "auto" if text == "auto" else _natural(text)


def _patch(assignments: Sequence[str] | None, base: dict[str, Any] | None = None) -> dict[str, Any]:
    """``--set`` assignments as a dotted patch, over ``base`` (the shorthand options).

    Validated here as a whole so that a bad value fails before anything is read, with a
    :class:`ConfigError` naming the parameter.
    """
    from studio.pipeline import Params, apply_patch, parse_assignment

    patch = dict(base or {})
    for text in assignments or ():
        name, value = parse_assignment(text)
        patch[name] = value
    apply_patch(Params(), patch)
    return patch


def _run_default(name: str) -> Any:
    """A parameter's default (``studio.pipeline.describe``), for an option that sets it."""
    from studio.pipeline import describe

    return describe()[name]["default"]


def _run_choices(name: str) -> list[str]:
    from studio.pipeline import describe

    return [str(c) for c in describe()[name]["choices"] or ()]


def _add_set(p: argparse.ArgumentParser, what: str, example: str) -> None:
    p.add_argument(
        "--set",
        action="append",
        metavar="NAME=VALUE",
        default=[],
        help=f"set a parameter ({what}), e.g. {example}; VALUE is JSON where it parses as JSON, "
        "else text; repeatable; `studio run --help` lists every parameter (default: none)",
    )


def _open_session(spec: str) -> tuple[Session, str]:
    """A session from a session file, or from a shipped example's name; ``(session, label)``."""
    from studio import sessionfile

    path = Path(spec)
    if path.is_dir():
        raise ConfigError(
            f"{path}: a folder, expected a session file (.zip); make one with "
            f"`studio import {path}/* -o SESSION.zip`"
        )
    if path.exists():
        return sessionfile.load_session(path), str(path)
    from studio import examples

    names = list(examples.example_names())
    if spec in names:
        return examples.load_example(spec), f"example {spec}"
    raise InputFileError(
        path,
        "no such session file"
        + (f" (nor an example: {', '.join(names)})" if names else "")
        + "; make one with `studio import RECORDING... -o SESSION.zip`",
    )


def _save(session: Session, out: str) -> Path:
    from studio import sessionfile

    path = Path(out)
    if path.is_dir():
        raise InputFileError(path, "a folder; expected the name of a session file to write")
    try:
        return sessionfile.save_session(session, path)
    except OSError as exc:  # a missing folder, no permission, a full disc
        raise InputFileError(path, f"cannot write the session ({exc.strerror or exc})") from None


# ---------------------------------------------------------------------------------------------
# The commands
# ---------------------------------------------------------------------------------------------


def _cmd_inspect(args: argparse.Namespace) -> int:
    from studio import pipeline

    base: dict[str, Any] = {"recording.bvh_unit": args.bvh_unit}
    if args.body is not None:
        base["recording.body"] = args.body
    if args.sensor_height is not None:
        base["floor.sensor_height_m"] = args.sensor_height
    if args.tilt is not None:
        base["floor.tilt_deg"] = args.tilt
    summary = pipeline.inspect_file(Path(args.file), _patch(args.set, base))
    if args.json:
        _print_json(summary)
    else:
        print(format_inspect(summary))
    return 0


def _cmd_track(args: argparse.Namespace) -> int:
    from studio import control
    from studio.pipeline import Pipeline

    base: dict[str, Any] = {
        "run.scenario": args.scenario,
        "run.compensator": args.compensator,
        "run.offset_start": args.offset_start,
        "run.seed": args.seed,
    }
    if args.widen:
        base["run.widen"] = True
    path = Path(args.path)
    xy = control.load_path_csv(path, unit=args.unit)
    scale = control.pathio.scale_warning(xy)
    if scale:  # before a run that may take half an hour
        print(f"studio track: warning: {path}: {scale}", file=sys.stderr)
    try:
        pipe = Pipeline.for_path(xy, _patch(args.set, base))
    except ConfigError as exc:
        if exc.field is not None:
            raise
        raise ConfigError(f"{path}: {exc}") from None
    summary = pipe.run_summary()
    summary["path"] = control.pathio.path_facts(xy, pipe.params.plan.speed_m_s)
    summary["robot"] = control.pathio.robot_radii()
    for warning in track_warnings(path, {**summary, "path": {}}):
        print(f"studio track: warning: {warning}", file=sys.stderr)
    if args.json:
        _print_json(summary)
    else:
        print(format_track(summary))
    failed = track_failed_line(path, summary)
    if failed:
        print(f"studio track: {failed}", file=sys.stderr)
        return EXIT_RUN_FAILED
    return 0


def _attach_videos(session: Any) -> dict[str, str]:
    """Embed the colour video lying beside each recording (same stem, or NTU's ``_rgb``).

    A video that does not open is left out with a warning: the recording is what was asked
    for. Returns recording id -> video name.
    """
    from studio.errors import StudioError, VideoError
    from studio.sessionfile import MAX_MANIFEST_BYTES, MAX_SESSION_BYTES
    from studio.video import MAX_VIDEO_BYTES, find_video_beside

    out: dict[str, str] = {}
    room = MAX_SESSION_BYTES - MAX_MANIFEST_BYTES - sum(s.size for s in session.sources)
    for src in list(session.sources):
        if src.kind != "recording" or not src.path:
            continue
        found = find_video_beside(src.path)
        if found is None:
            continue
        try:
            size = found.stat().st_size
            limit = min(MAX_VIDEO_BYTES, room)
            if size > limit:
                raise VideoError(found, f"{size} bytes; room is left for {max(limit, 0)} bytes")
            session.set_video(src.id, found.name, found.read_bytes())
        except (StudioError, OSError) as exc:
            print(f"studio import: warning: {exc}; not embedded", file=sys.stderr)
            continue
        room -= size
        out[src.id] = found.name
    return out


def _cmd_import(args: argparse.Namespace) -> int:
    from studio.pipeline import Source, parse_trajectory
    from studio.session import Session

    out = Path(args.output)
    session = Session(name=args.name or out.name.removesuffix(".zip") or "untitled")
    for given in args.recordings:
        path = Path(given)
        if path.is_dir():
            raise InputFileError(path, "a folder; give the recording files (FOLDER/*)")
        # Its kind (recording or x,y[,t] table) comes from its name and content.
        session.sources.append(Source.from_path(path, taken={s.id for s in session.sources}))
    videos = _attach_videos(session)
    session.update_params(_patch(args.set))
    if args.kind == "arm":
        return _import_arm(session, out, videos, args.json)
    pipe = session.pipeline
    # A file that does not read is refused (named, one line); one that reads but holds no
    # demonstration is kept: its spans can be given later with demos.boundaries.
    for src in session.sources:
        if src.kind == "trajectory":
            parse_trajectory(src.data, str(src.path or src.name))
        else:
            pipe.recording(src.id)
    report = pipe.demos_report()
    written = _save(session, str(out))
    if args.json:
        _print_json(
            {
                "session": str(written),
                "name": session.name,
                "sources": [
                    {"id": s.id, "name": s.name, "kind": s.kind, "size": s.size}
                    for s in session.sources
                ],
                "videos": videos,
                **report,
            }
        )
        return 0
    print(format_demos(report, session.sources))
    for rid, name in videos.items():
        print(f"{rid}: colour video {name} embedded")
    n = len(report["demos"])
    selected = sum(d["selected"] for d in report["demos"])
    print(
        f"wrote {written}: {len(session.sources)} source{'s' if len(session.sources) != 1 else ''}"
        f", {n} demonstration{'s' if n != 1 else ''} ({selected} selected)"
    )
    if not n:
        print(
            "studio import: warning: no demonstration found; give spans with "
            "`studio run SESSION --set demos.boundaries=...`",
            file=sys.stderr,
        )
    return 0


def _run_shorthands(args: argparse.Namespace) -> dict[str, Any]:
    base: dict[str, Any] = {}
    if args.scenario is not None:
        base["run.scenario"] = args.scenario
    if args.compensator is not None:
        base["run.compensator"] = args.compensator
    if args.components is not None:
        base["skill.n_components"] = args.components
    return base


def _import_arm(session: Session, out: Path, videos: dict[str, str], as_json: bool) -> int:
    """``studio import --kind arm``: an arm session; each recording one demonstration (a joint
    table ``t,right_j0..right_j6`` a kinesthetic one), grouped into gestures by id."""
    import dataclasses

    from studio.pipeline.arm import (
        ORIGINS,
        arm_demonstrations,
        check_gesture,
        check_learnable_length,
        demo_id,
        gesture_of,
        read_joint_table,
    )

    session.kind = "arm"
    session.sources = [
        dataclasses.replace(s, kind="joints") if _is_joint_table(s) else s for s in session.sources
    ]
    for s in session.sources:  # a table too short to learn from is refused, as the API does
        if s.kind == "joints":
            check_learnable_length(s.name, read_joint_table(s.name, s.data)[0])
    check_gesture(session.params, [s.id for s in session.sources])
    demos = arm_demonstrations(session.pipeline)  # a file that does not read is refused here
    written = _save(session, str(out))
    kinds = {s.id: s.kind for s in session.sources}
    rows = [
        {
            "id": rid,
            "demo": demo_id(rid),
            "origin": ORIGINS.get(kinds[rid], kinds[rid]),
            "gesture": gesture_of(session.params, rid),
            "frames": d.frames,
            "valid_fraction": d.valid_fraction,
            "dropped": d.dropped,
        }
        for rid, d in demos
    ]
    if as_json:
        out_json = {"session": str(written), "name": session.name, "kind": "arm"}
        _print_json({**out_json, "videos": videos, "recordings": rows})
        return 0
    for r in rows:
        print(f"{r['id']}: {r['origin']}, gesture {r['gesture']}, {_arm_frames(r)}")
    gestures = list(dict.fromkeys(r["gesture"] for r in rows))
    print(
        f"wrote {written}: an arm session of {len(rows)} demonstration(s), "
        f"{len(gestures)} gesture(s) ({', '.join(gestures)})"
    )
    return 0


def _is_joint_table(src: Any) -> bool:
    """Whether an arm session's file is a joint table (a kinesthetic demonstration): its header
    says so, or it is a table no recording reader knows (then the joint table's reader says what
    is wrong with it, as the API does)."""
    from studio.errors import RecordingFormatError
    from studio.pipeline.arm import looks_like_joint_table
    from studio.pipeline.core import TRAJECTORY_SUFFIXES
    from studio.skeleton.readers import detect_format

    if looks_like_joint_table(src.data) or src.kind == "trajectory":
        return True
    if not src.name.lower().removesuffix(".gz").endswith(TRAJECTORY_SUFFIXES):
        return False
    try:
        detect_format(src.data, src.name)
    except RecordingFormatError:
        return True
    return False


def _arm_frames(r: dict[str, Any]) -> str:
    """``220 frames, 95.0 % valid (dropped: untracked 5, velocity 6)``."""
    drops = ", ".join(f"{k} {v}" for k, v in r["dropped"].items())
    return f"{r['frames']} frames, {100 * r['valid_fraction']:.1f} % valid" + (
        f" (dropped: {drops})" if drops else ""
    )


def format_arm_run(result: dict[str, Any]) -> str:
    """The text of ``studio run`` on an arm session."""
    a = result["arm"]
    pairs = zip(a["joints"], a["rms_joint_error_rad"], strict=True)
    rms = ", ".join(f"{n.removeprefix('right_')} {math.degrees(v):.1f}" for n, v in pairs)

    def recording(r: dict[str, Any]) -> str:
        off = "" if r.get("selected", True) else ", deselected"
        return f"  {r['id']}: {r.get('origin', 'vision')}, {r.get('gesture', '?')}{off}, " + (
            _arm_frames(r)
        )

    def gesture(g: dict[str, Any]) -> str:
        if "error" in g:
            return f"  {g['gesture']}: not learned: {g['error']}"
        worst = max(g["rms_joint_error_rad"])
        return (
            f"  {g['gesture']}: {len(g['demos'])} demonstration(s), K = {g['n_components']}, "
            f"PCA {100 * g['pca_variance_kept']:.1f} %, {g['duration_s']:.2f} s, worst joint "
            f"RMS {math.degrees(worst):.1f}°, flange {g['ee_error_cm']:.1f} cm"
        )

    lines = [
        f"session   {result['session']['name']} ({result['session']['file']}): arm, "
        f"{len(a['recordings'])} recording(s), mapping {a['mapping']}",
        *(recording(r) for r in a["recordings"]),
        f"frames    {_arm_frames(a)}",
        f"gestures  {len(a.get('gestures', []))}; shown: {a.get('gesture', '?')}",
        *(gesture(g) for g in a.get("gestures", [])),
        f"learned   {a.get('gesture', '?')}: GMM/GMR over time "
        f"({'DTW-aligned' if a.get('time_warp') == 'dtw' else 'normalised time'}), "
        f"K = {a['n_components']} "
        f"(asked {a['n_components_requested']}), PCA keeps "
        f"{100 * a['pca_variance_kept']:.1f} % of the variance, "
        f"{a['duration_s']:.2f} s",
        f"errors    against the demonstrations: RMS per joint (°) {rms}; flange "
        f"{a['ee_error_cm']:.1f} cm"
        + (
            f" (the takes' own spread: {a['ee_spread_cm']:.1f} cm)"
            if a.get("ee_spread_cm") is not None
            else ""
        ),
    ]
    lines += [f"warning   {w}" for w in a.get("warnings") or ()]
    rep = result.get("reproduction")
    if rep:
        lines.append(
            f"reproduced {rep['samples']} samples in {rep['duration_s']:.2f} s, "
            f"{'within' if rep['within_limits'] else 'OUTSIDE'} Sawyer's limits (fastest joint at "
            f"{100 * rep['max_velocity_fraction']:.0f} % of its velocity limit)"
        )
    return "\n".join(lines)


def _cmd_stream(args: argparse.Namespace) -> int:
    """``studio stream``: an arm session's joint trajectory over UDP to a robot bridge."""
    from studio.pipeline.arm import arm_trajectory
    from studio.robot.sawyer import load_sawyer
    from studio.robot.udp import parse_address, stream

    address = parse_address(args.udp)
    session, label = _open_session(args.session)
    if session.kind != "arm":
        raise ConfigError(
            f"{label}: a {session.kind} session; studio stream sends an arm session's joint "
            "angles (make one with `studio import --kind arm RECORDING... -o SESSION.zip`)"
        )
    session.update_params(_patch(args.set))
    t, q = arm_trajectory(session.pipeline, source=args.source, recording=args.recording)
    model = load_sawyer()
    duration = args.duration if args.duration is not None else float(t[-1] - t[0])
    print(
        f"streaming {args.source} trajectory of {label} ({t[-1] - t[0]:.2f} s) to "
        f"{address[0]}:{address[1]} at {args.rate:g} Hz for {duration:.2f} s",
        file=sys.stderr if args.json else sys.stdout,  # --json: stdout holds one object
        flush=True,
    )
    report = stream(
        t,
        q,
        address=address,
        names=model.joint_names,
        lower=model.lower,
        upper=model.upper,
        velocity=model.velocity_limits,
        rate_hz=args.rate,
        duration_s=duration,
    )
    out = {k: v for k, v in report.as_dict().items() if k != "stopped"}
    if args.json:
        _print_json(out)
    else:
        print(
            f"sent {out['sent']} datagrams in {out['duration_s']:.2f} s ({out['achieved_hz']:.1f} "
            f"Hz); {out['clipped']} samples clipped to the joint limits, {out['rate_limited']} "
            f"slowed to the velocity limits; latest send {out['max_late_ms']:.1f} ms after due"
        )
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    from studio import pipeline

    patch = _patch(args.set, _run_shorthands(args))
    target = Path(args.session) if args.session else None
    if target is None or target.is_dir():
        if args.output:
            raise ConfigError(
                "-o/--output needs a session file: a folder runs each recording on its own; "
                "make one session of them with `studio import FOLDER/* -o SESSION.zip`"
            )
        _check_folder_refs(target, patch)
        report = pipeline.run_folder(target, patch)
        if args.json:
            _print_json(report)
        else:
            print(format_run(report))
        return 0

    session, label = _open_session(args.session)
    session.update_params(patch)
    head = {"session": {"name": session.name, "file": label}}
    if session.kind == "arm":
        from studio.pipeline.arm import arm_report

        # the session's own results when current; learned for the shown gesture, reproduced
        if not session.learned_is_current():
            session.learn()
        run = session.run if session.run_is_current() else session.reproduce()
        result = {
            **head,
            "kind": "arm",
            "params": session.params.model_dump(mode="json"),
            "arm": arm_report(session.pipeline),
            "reproduction": run.summary,
        }
        text = format_arm_run
    else:
        # The session's own results when they are current (same sources and parameters).
        learned = session.learned if session.learned_is_current() else session.learn()
        assert learned is not None
        run = session.run if session.run_is_current() else session.track()
        assert run is not None
        result = {
            **head,
            "params": session.params.model_dump(mode="json"),
            "demos": session.pipeline.demos_report(),
            "learning": learned.report,
            "tracking": run.summary,
        }
        text = format_session_run
    written = _save(session, args.output) if args.output else None
    if args.json:
        _print_json({**result, "output": str(written) if written else None})
    else:
        print(text(result))
        if written:
            print(f"wrote {written}")
    return 0


def _check_folder_refs(folder: Path | None, patch: dict[str, Any]) -> None:
    """``demos.*`` of ``studio run FOLDER`` may name the folder's recordings only (their ids,
    as each one-recording session gives them): the rule of :func:`studio.session.check_demo_refs`.
    """
    demos = {k: v for k, v in patch.items() if k.split(".", 1)[0] == "demos"}
    if not demos:
        return
    from studio.pipeline import (
        DEFAULT_SESSION,
        Params,
        apply_patch,
        id_from_name,
        session_recordings,
    )
    from studio.session import check_demo_refs

    ids = [id_from_name(p.name) for p in session_recordings(folder or DEFAULT_SESSION)]
    check_demo_refs(apply_patch(Params(), patch), ids)


def _cmd_export(args: argparse.Namespace) -> int:
    from studio import report

    session, _ = _open_session(args.session)
    if args.zip:
        data = report.export_zip(session)
        out = Path(args.zip)
        _write_bytes(out, data)
        print(f"wrote {out} ({len(data)} bytes)")
        return 0
    folder = Path(args.csv)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputFileError(folder, f"cannot make the folder ({exc.strerror or exc})") from None
    for name, data in report.export_csv(session).items():
        _write_bytes(folder / name, data)
        print(f"wrote {folder / name}")
    return 0


def _write_bytes(path: Path, data: bytes) -> None:
    try:
        path.write_bytes(data)
    except OSError as exc:
        raise InputFileError(path, f"cannot write the file ({exc.strerror or exc})") from None


def _cmd_report(args: argparse.Namespace) -> int:
    from studio import report

    session, _ = _open_session(args.session)
    text = report.html_report(session)
    out = Path(args.output)
    _write_bytes(out, text.encode("utf-8"))
    print(f"wrote {out} ({len(text.encode('utf-8')) // 1024} KiB)")
    return 0


def _cmd_api(args: argparse.Namespace) -> int:
    try:
        from studio import api
    except ImportError as exc:
        raise ConfigError(f"the REST API is not available in this installation ({exc})") from None
    token = args.token or os.environ.get("STUDIO_TOKEN") or None
    kwargs: dict[str, Any] = {
        "host": args.host,
        "port": args.port,
        "token": token,
        "max_upload_bytes": int(args.max_upload_mb * 2**20),
        "cors_origins": tuple(args.cors_origin),
        "stream_hosts": tuple(args.stream_to),
    }
    if args.store is not None:
        kwargs["store"] = Path(args.store)
    api.serve(**kwargs)
    return 0


def _add_stream_to(p: argparse.ArgumentParser) -> None:
    """``--stream-to HOST[:PORT]`` of ``studio api`` and ``studio serve`` (docs/api.md)."""
    p.add_argument(
        "--stream-to",
        action="append",
        default=[],
        metavar="HOST[:PORT]",
        help="a destination besides loopback an arm session's UDP stream may go to (without "
        "a port: any port of it); repeatable (default: loopback only)",
    )


def _cmd_serve(args: argparse.Namespace) -> int:
    try:
        from studio import serve
    except ImportError as exc:
        raise ConfigError(
            f"the browser studio is not available in this installation ({exc})"
        ) from None
    token = args.token or os.environ.get("STUDIO_TOKEN") or None
    serve.serve(
        args.session,
        host=args.host,
        port=args.port,
        api_port=args.api_port,
        store=Path(args.store) if args.store is not None else None,
        token=token,
        max_upload_bytes=int(args.max_upload_mb * 2**20),
        fresh=args.fresh,
        stream_hosts=tuple(args.stream_to),
    )
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    from studio.bench import runner

    rows = runner.run(sections=args.only, quick=args.quick)
    if args.json:
        _print_json([r.as_dict() for r in rows])
    else:
        print(runner.format_table(rows))
    return 0


def _cmd_sweep(args: argparse.Namespace) -> int:
    from studio import sweep

    spec = sweep.load_spec(args.spec)
    out = Path(args.out) if args.out else sweep.default_out(args.spec)
    report = sweep.run_sweep(spec, out, ray=args.ray, workers=args.workers)
    plot = sweep.plot_summary(report, args.plot) if args.plot else None
    failed: dict[str, list[dict[str, Any]]] = {}
    for row in report.errors:  # one line per distinct error, with one of its cells
        failed.setdefault(row["error"], []).append({k: row[k] for k in spec.grid})
    for message, cells in failed.items():
        print(
            f"studio sweep: warning: {len(cells)} of {len(spec.cells)} cells not run (e.g. "
            f"{json.dumps(cells[0])}): {message}",
            file=sys.stderr,
        )
    if args.json:
        _print_json({**report.as_dict(), "plot": str(plot) if plot else None})
    else:
        print(sweep.format_summary(report))
        if plot:
            print(f"wrote {plot}")
    return 0


# ---------------------------------------------------------------------------------------------
# The parser
# ---------------------------------------------------------------------------------------------


class _Formatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Shows every option's default, unless its help already says it; keeps epilogs as typed."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        if "default" in text or action.default is argparse.SUPPRESS or action.required:
            return text
        if action.option_strings or action.nargs in (argparse.OPTIONAL, argparse.ZERO_OR_MORE):
            return text + " (default: %(default)s)"
        return text


class _Parser(argparse.ArgumentParser):
    """Command-line mistakes are one line too (with where to look), exit status 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USER_ERROR, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    from studio.pipeline import help_text

    parser = _Parser(
        prog="studio",
        description="LfD Studio: from Kinect recordings to a robot that reproduces the skill.",
        formatter_class=_Formatter,
    )
    parser.add_argument("--version", action="version", version=f"studio {__version__}")
    sub = parser.add_subparsers(
        dest="command", required=True, metavar="COMMAND", parser_class=_Parser
    )

    def command(name: str, summary: str, **kw: Any) -> argparse.ArgumentParser:
        return sub.add_parser(
            name, help=summary, description=summary, formatter_class=_Formatter, **kw
        )

    scenarios, compensators = _run_choices("run.scenario"), _run_choices("run.compensator")

    p = command("inspect", "summarise a recording: format, bodies, floor, track, segments")
    p.add_argument("file", help="a recording (NTU .skeleton, Kinectron JSON, k4abt, BVH, native)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument(
        "--body", metavar="ID", help="the demonstrator's body id (default: the one moving most)"
    )
    p.add_argument(
        "--sensor-height",
        type=float,
        metavar="M",
        help="sensor height above the floor in m, used if the floor fit fails (default: guessed)",
    )
    p.add_argument(
        "--tilt",
        type=float,
        metavar="DEG",
        help="sensor tilt in degrees (+ down), used if the floor fit fails (default: guessed)",
    )
    p.add_argument(
        "--bvh-unit",
        default="auto",
        type=_bvh_unit,
        metavar="UNIT",
        help="length unit of a BVH file: auto (default: the unit giving the figure a human "
        "stature), m, cm, mm, inch, cmu (1/0.45 inch) or metres per file unit (0.05644)",
    )
    _add_set(p, "recording.*, floor.*, demos.boundaries", "floor.mode=given")
    p.set_defaults(func=_cmd_inspect)

    p = command(
        "track",
        "track a path (CSV of x,y in m) with the BIT-6NAZA MPC in simulation; exit status "
        f"{EXIT_RUN_FAILED} when the robot misses its reference (run.miss_lateral_m, "
        "run.miss_heading_deg)",
    )
    p.add_argument(
        "--path", required=True,
        help="CSV file: x,y one point per line; a header naming x and y picks those columns",
    )  # fmt: skip
    p.add_argument(
        "--unit", default="m", choices=("m", "cm", "mm"), help="unit of the file's numbers"
    )
    # the defaults are run.scenario's and run.compensator's, as for `studio run` (it ran
    # `nominal` before, unsaid, where `run` ran `field`)
    p.add_argument(
        "--scenario", default=_run_default("run.scenario"), choices=scenarios,
        help="the disturbances",
    )  # fmt: skip
    p.add_argument(
        "--compensator", default=_run_default("run.compensator"), choices=compensators,
        help="the compensator",
    )  # fmt: skip
    p.add_argument(
        "--widen", action="store_true",
        help="bend corners and U-turns tighter than the robot into turns it can take, however "
        "far from the path (run.widen)",
    )  # fmt: skip
    p.add_argument("--offset-start", action="store_true", help="start 10 cm / 0.1 rad off")
    p.add_argument("--seed", type=_natural, default=0, help="seed of the scenario's noise")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    _add_set(p, "run.*, plan.speed_m_s", "plan.speed_m_s=0.3")
    p.set_defaults(func=_cmd_track)

    p = command(
        "import",
        "make a session file of recordings and demonstration tables (CSV x,y[,t])",
    )
    p.add_argument(
        "recordings",
        nargs="+",
        metavar="RECORDING",
        help="recordings in any supported format (.gz too), or CSV tables x,y[,t] in m and s, "
        "one demonstration per file; a colour video beside a recording (its name with .avi, "
        ".mp4 or .mkv, or NTU's NAME_rgb.avi) is embedded with it",
    )
    p.add_argument(
        "-o", "--output", required=True, metavar="SESSION.zip", help="the session file to write"
    )
    p.add_argument("--name", help="the session's name (default: the output file's name)")
    p.add_argument(
        "--kind",
        choices=("mobile", "arm"),
        default="mobile",
        help="what the session teaches: mobile (walks -> BIT-6NAZA, the default) or arm "
        "(right-arm gestures -> Sawyer; each recording one demonstration)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    _add_set(
        p,
        "any; kept in the session",
        "demos.boundaries='{\"walks\": [[1.5, 6], [9, 14]]}' (recording id -> spans in s)",
    )
    p.set_defaults(func=_cmd_import)

    p = command(
        "run",
        "recordings -> demonstrations -> learned path -> tracked run",
        epilog="SESSION is a session file (.zip: one skill from all its selected\n"
        "demonstrations), the name of a shipped example, or a folder of recordings (each\n"
        "its own one-recording session, as sessions/default).\n\n"
        "Parameters for --set (NAME=DEFAULT [range] {choices}  meaning):\n" + help_text(),
    )
    p.add_argument(
        "session",
        nargs="?",
        metavar="SESSION",
        help="session file, example name or folder (default: the embedded default folder, "
        "sessions/default)",
    )
    _add_set(
        p,
        "any, listed below",
        "skill.n_components=4, skill.seed=7, run.scenario=drift, demos.excluded='[\"walks/2\"]'",
    )
    p.add_argument(
        "-o",
        "--output",
        metavar="OUT.zip",
        help="write the session with its new parameters and results (default: nothing written)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument(
        "--scenario",
        choices=scenarios,
        help="shorthand for --set run.scenario=... (default: the session's; field)",
    )
    p.add_argument(
        "--compensator",
        choices=compensators,
        help="shorthand for --set run.compensator=... (default: the session's; dob)",
    )
    p.add_argument(
        "--components",
        type=_components,
        metavar="K|auto",
        help="shorthand for --set skill.n_components=... (default: the session's; auto)",
    )
    p.set_defaults(func=_cmd_run)

    p = command(
        "export",
        "write a session's demonstrations, learned path (an arm session: joint trajectory) with "
        "band, and run as CSV files",
        epilog="Results missing from the session (or made with other parameters) are computed "
        "first; the session file is not changed.",
    )
    p.add_argument("session", metavar="SESSION", help="session file or example name")
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument(
        "--csv",
        metavar="DIR",
        help="folder for demonstrations.csv, learned_path.csv, run.csv, metrics.csv (an arm "
        "session: demonstrations.csv, learned_trajectory.csv, reproduction.csv, metrics.csv)",
    )
    where.add_argument(
        "--zip",
        metavar="FILE",
        help="the same CSV files and a README.txt in one zip (what GET .../export answers)",
    )
    p.set_defaults(func=_cmd_export)

    p = command(
        "report",
        "one self-contained HTML page of a session: demonstrations, learned path (an arm session: "
        "joint trajectories with their 2σ band, the flange path), run, tables",
        epilog="Results missing from the session (or made with other parameters) are computed "
        "first; the session file is not changed.",
    )
    p.add_argument("session", metavar="SESSION", help="session file or example name")
    p.add_argument(
        "-o", "--output", required=True, metavar="report.html", help="the HTML file to write"
    )
    p.set_defaults(func=_cmd_report)

    p = command("api", "serve the REST API (OpenAPI at /openapi.json, docs at /docs)")
    p.add_argument("--host", default="127.0.0.1", help="address to bind")
    p.add_argument("--port", type=_natural, default=8000, help="port to listen on")
    p.add_argument(
        "--store",
        metavar="DIR",
        help="folder of the session store (default: ~/.local/share/lfd-studio)",
    )
    p.add_argument(
        "--token",
        help="bearer token every request but /api/health must carry; needed off loopback "
        "(default: $STUDIO_TOKEN, else none)",
    )
    p.add_argument(
        "--max-upload-mb",
        type=_positive,
        default=200.0,
        metavar="MB",
        help="largest upload accepted, MiB (a larger one gets 413)",
    )
    p.add_argument(
        "--cors-origin",
        action="append",
        default=[],
        metavar="ORIGIN",
        help="an origin allowed cross-origin requests, e.g. http://localhost:5173; repeatable "
        "(default: none, CORS closed)",
    )
    _add_stream_to(p)
    p.set_defaults(func=_cmd_api)

    p = command(
        "serve",
        "the browser studio (3-D scene and panels) and the REST API, on one hub",
        epilog="Open the first address in a browser (with ?token=T once when a token is set);\n"
        "scripts use the second (docs/api.md). See docs/ui.md.",
    )
    p.add_argument(
        "session",
        nargs="?",
        metavar="SESSION",
        help="a session file (.zip), an example's name (c_shape, straight_line, real_walk, "
        "arm_gestures) or a session id in the store (default: c_shape; an example reopens the "
        "store's latest session of its name, else a new copy of it)",
    )
    p.add_argument(
        "--fresh",
        action="store_true",
        help="open a new copy of the example even when the store holds one",
    )
    p.add_argument("--host", default="127.0.0.1", help="address to bind")
    p.add_argument("--port", type=_natural, default=8080, help="port of the studio's page")
    p.add_argument("--api-port", type=_natural, default=8000, help="port of the REST API")
    p.add_argument(
        "--store",
        metavar="DIR",
        help="folder of the session store (default: ~/.local/share/lfd-studio)",
    )
    p.add_argument(
        "--token",
        help="token every request (page, API, the scene's WebSocket) must carry; needed off "
        "loopback (default: $STUDIO_TOKEN, else none)",
    )
    p.add_argument(
        "--max-upload-mb",
        type=_positive,
        default=200.0,
        metavar="MB",
        help="largest upload accepted, MiB",
    )
    _add_stream_to(p)
    p.set_defaults(func=_cmd_serve)

    p = command(
        "stream",
        "send an arm session's joint angles over UDP to a robot bridge (docs/arm.md)",
        epilog="One JSON datagram per sample: {seq, t, names (right_j0..right_j6), q (rad), "
        "valid}.\nThe trajectory plays once, resampled to the rate, then its last sample is "
        "held.",
    )
    p.add_argument("session", metavar="SESSION", help="an arm session file (.zip)")
    p.add_argument(
        "--udp",
        default="127.0.0.1:9000",
        metavar="HOST:PORT",
        help="where the bridge listens (default: 127.0.0.1:9000, loopback)",
    )
    p.add_argument("--rate", type=_positive, default=100.0, metavar="HZ", help="samples per s")
    p.add_argument(
        "--duration",
        type=float,
        default=None,
        metavar="S",
        help="how long to send (default: the trajectory's length); after its end the last "
        "sample is held",
    )
    p.add_argument(
        "--source",
        choices=("learned", "recording"),
        default="learned",
        help="the generalised trajectory (default), or a recording's valid arm frames as shown",
    )
    p.add_argument("--recording", metavar="ID", help="with --source recording: which one")
    p.add_argument("--json", action="store_true", help="print the report as one JSON object")
    _add_set(p, "the arm group's", "arm.mapping=ik")
    p.set_defaults(func=_cmd_stream)

    p = command("bench", "time our code against the reference libraries")
    p.add_argument(
        "--only",
        action="append",
        metavar="SECTION",
        help="a section (recordings, learn, control, api); repeatable (default: all)",
    )
    p.add_argument("--quick", action="store_true", help="fewer repeats")
    p.add_argument("--json", action="store_true", help="print JSON rows")
    p.set_defaults(func=_cmd_bench)

    p = command(
        "sweep",
        "run a grid of tracked runs (paths or sessions x scenarios x compensators x seeds x "
        "parameters) and rank the compensators by their errors",
        epilog="SPEC.toml has one table, [grid], of lists (see docs/control.md, Sweeps):\n"
        '  path = ["s_curve.csv"]   # CSV x,y paths or session files, relative to the spec\n'
        '  scenario = ["field"]\n  compensator = ["none", "dob"]\n  seed = [0, 1]\n'
        '  "plan.speed_m_s" = [0.3, 0.4]   # any --set parameter by its full name\n'
        "Each finished cell is appended to the results at once; a rerun skips those there.",
    )
    p.add_argument("spec", metavar="SPEC.toml", help="the sweep's spec")
    p.add_argument(
        "--out",
        metavar="FILE",
        help="results table, .csv or .parquet (pyarrow), one row per cell (default: the "
        "spec's name with .csv, beside it)",
    )
    p.add_argument(
        "--ray",
        metavar="auto|ADDRESS",
        help="run the cells on Ray (pip install 'lfd-studio[cluster]'): auto joins this "
        "machine's cluster, local starts one here, or HOST:6379 / ray://HOST:10001 "
        "(default: a local process pool)",
    )
    p.add_argument(
        "--workers",
        type=_natural,
        metavar="N",
        help="processes of the local pool, or CPUs of --ray local (default: the core count)",
    )
    p.add_argument("--plot", metavar="FILE.png", help="draw the ranking to a PNG")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_sweep)
    return parser


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``studio`` console script; returns the exit status."""
    command = "studio"
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        command = f"studio {args.command}"
        return int(args.func(args))
    except SystemExit as exc:  # argparse: --help, --version, or a refused command line
        return exc.code if isinstance(exc.code, int) else EXIT_USER_ERROR
    except StudioError as exc:
        print(f"{command}: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_USER_ERROR
    except BrokenPipeError:
        # The reader of our output went away (``studio inspect --json | head``): not an error of
        # ours, and nothing more can be printed. Point stdout at devnull so the interpreter's
        # final flush does not raise again.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except KeyboardInterrupt:
        print(f"{command}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # the last line of defence: never a traceback
        print(
            f"{command}: internal error: {type(exc).__name__}: {_one_line(exc)} "
            "(please report this with the command you ran)",
            file=sys.stderr,
        )
        return EXIT_INTERNAL_ERROR


if __name__ == "__main__":
    sys.exit(main())
