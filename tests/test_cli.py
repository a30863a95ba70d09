"""The command line's contract: one-line errors, exit codes, no tracebacks."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from studio.cli import build_parser, main


def test_parser_knows_every_command() -> None:
    parser = build_parser()
    argv = {"inspect": ["x.json"], "track": ["--path", "p.csv"], "run": [], "bench": []}
    for cmd, rest in argv.items():
        assert parser.parse_args([cmd, *rest]).command == cmd


def test_missing_file_is_one_line_error(tmp_path, capsys) -> None:
    missing = tmp_path / "nope.json"
    assert main(["inspect", str(missing)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert str(missing) in err[0]


def test_console_script_runs_as_module() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "studio", "--help"], capture_output=True, text=True, check=True
    )
    assert "inspect" in out.stdout and "track" in out.stdout


def _studio(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "studio", *args], capture_output=True, text=True, timeout=300
    )


BAD_FILES = {
    "empty.json": b"",
    "binary.skeleton": bytes(range(256)) * 4,
    "truncated.skeleton": b"3\n1\n72057594037944738 0 1 1 1 1 0 0.1 0.2 2\n25\n0.1 0.2",
    "nan.skeleton": b"1\n1\n7 0 1 1 1 1 0 0 0 2\n25\n" + b"nan 0 3 0 0 0 0 0 0 0 0 2\n" * 25,
    "words.json": b'[{"bodyIndex": 0, "joints": "abc"}]',
    "wrong_joints.skeleton": b"1\n1\n7 0 1 1 1 1 0 0 0 2\n24\n" + b"0 0 3 0 0 0 0 0 0 0 0 2\n" * 24,
    "huge.skeleton": b"1\n1\n7 0 1 1 1 1 0 0 0 2\n25\n" + b"1e30 0 3 0 0 0 0 0 0 0 0 2\n" * 25,
}


def test_bad_recordings_get_one_line_naming_the_file(tmp_path) -> None:
    for name, data in BAD_FILES.items():
        f = tmp_path / name
        f.write_bytes(data)
        out = _studio("inspect", str(f))
        assert out.returncode == 2, (name, out.stderr)
        lines = out.stderr.strip().splitlines()
        assert len(lines) == 1, (name, out.stderr)
        assert str(f) in lines[0], (name, lines[0])
        assert "Traceback" not in out.stderr and out.stdout == ""


def test_bad_path_csv_is_one_line(tmp_path) -> None:
    f = tmp_path / "path.csv"
    f.write_text("x,y\n0,0\n1,abc\n")
    out = _studio("track", "--path", str(f))
    assert out.returncode == 2
    assert len(out.stderr.strip().splitlines()) == 1 and str(f) in out.stderr


def test_studio_run_on_the_default_session(tmp_path) -> None:
    """The README's first command: the whole chain on the embedded default session."""
    out = _studio("run", "--json")
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    takes = {Path(t["file"]).name.split(".")[0]: t for t in report["takes"]}
    assert set(takes) == {"straight_line", "c_shape"}
    for name, take in takes.items():
        assert "error" not in take, (name, take.get("error"))
        assert len(take["demonstrations"]) == 5, name
        assert take["floor"]["method"] == "fit" and take["floor"]["ok"], name
        assert take["run"]["max_lateral_m"] < 0.01, name
        assert take["run"]["max_heading_deg"] < 1.0, name
        # the reference is smoothed to the robot's turning limits, but stays near the learned path
        assert take["run"]["max_from_path_m"] < 0.015, name
        assert take["run"]["constraint_violations"] == 0, name


TRACK_KEYS = {
    "rms_lateral_m", "max_lateral_m", "rms_heading_deg", "max_heading_deg",
    "max_heading_deg_all", "step_us_median", "step_us_p99", "solve_us_median",
    "realtime_factor", "infeasible_steps", "constraint_violations", "duration_s",
    "max_from_path_m", "reference_departure_m",
}  # fmt: skip


def test_track_a_csv_path_prints_the_documented_keys(tmp_path) -> None:
    f = tmp_path / "line.csv"
    xs = np.linspace(0.0, 3.0, 61)
    f.write_text("x,y\n" + "".join(f"{x:.3f},{0.2 * x:.3f}\n" for x in xs))
    out = _studio("track", "--path", str(f), "--scenario", "seed", "--offset-start", "--json")
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout)
    assert set(summary) == TRACK_KEYS | {"recovery_s", "overshoot_m"}
    assert summary["constraint_violations"] == 0
    assert summary["recovery_s"] < 2.5
    assert summary["overshoot_m"] < 0.005
    assert "warning" not in out.stderr  # a straight line is drivable as given


def test_track_warns_when_the_path_is_tighter_than_the_robot_can_turn(tmp_path) -> None:
    f = tmp_path / "corner.csv"
    f.write_text("0,0\n1,0\n1,1\n")
    out = _studio("track", "--path", str(f), "--json")
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout)
    assert summary["reference_departure_m"] > 0.01
    warning = out.stderr.strip().splitlines()
    assert len(warning) == 1 and "warning" in warning[0] and "corner.csv" in warning[0]


def test_bvh_unit_option_scales_the_walk() -> None:
    bvh = (
        Path(__file__).resolve().parents[1]
        / "sessions/real/pymo_AV_8Walk_Meredith_HVHA_Rep1.bvh.gz"
    )
    lengths = {}
    for unit in ("auto", "inch", "cm"):
        out = _studio("inspect", str(bvh), "--bvh-unit", unit, "--json")
        assert out.returncode == 0, out.stderr
        lengths[unit] = json.loads(out.stdout)["ground_track"]["length_m"]
    assert lengths["auto"] == pytest.approx(lengths["inch"])  # the sample is in inches
    # (cleaning thresholds are in metres, so the scaling is not exact to the last digit)
    assert lengths["cm"] == pytest.approx(lengths["inch"] / 2.54, rel=1e-3)
    assert 14.0 < lengths["inch"] < 16.0  # PyMO's walk: about 590 inches of root path
