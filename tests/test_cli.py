"""The command line's contract: commands and options, one-line errors, exit codes, no tracebacks.

Most tests call :func:`studio.cli.main` in-process (fast); a few run ``python -m studio`` as a
user would.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import pytest

from studio import cli
from studio.cli import build_parser, main
from studio.pipeline import describe
from studio.sessionfile import load_session

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = ROOT / "sessions" / "default"
REAL = ROOT / "sessions" / "real"
C_SHAPE = DEFAULT / "c_shape.json.gz"
LINE = DEFAULT / "straight_line.skeleton"
BVH = REAL / "pymo_AV_8Walk_Meredith_HVHA_Rep1.bvh.gz"
AZURE_CSV = REAL / "pymocapviewer_azure_kinect_positions.csv.gz"
KINECTRON_REAL = REAL / "kinectron_kinect_v2_recorded_skeleton.json.gz"

TRACK_KEYS = {
    "rms_lateral_m", "max_lateral_m", "rms_heading_deg", "max_heading_deg",
    "max_heading_deg_all", "step_us_median", "step_us_p99", "solve_us_median",
    "realtime_factor", "infeasible_steps", "constraint_violations", "duration_s",
    "max_from_path_m", "reference_departure_m", "reference_departures",
}  # fmt: skip
#: ``studio track --json`` adds the run's settings, verdict, the path's facts and the robot's radii.
TRACK_JSON_KEYS = TRACK_KEYS | {"scenario", "compensator", "verdict", "path", "robot"}


def _studio(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "studio", *args], capture_output=True, text=True, timeout=300
    )


def _run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    """``main(argv)`` in-process: ``(exit status, stdout, stderr)``."""
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def _one_line_error(err: str, *needles: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]


def _c_walks(tmp: Path, n: int = 4) -> list[Path]:
    """Demonstration tables of a C-shape, alternately with and without a time column."""
    files = []
    for i in range(n):
        rng = np.random.default_rng(i)
        s = np.linspace(0.0, np.pi, 50)
        xy = np.stack([1.5 * np.sin(s), 1.0 - np.cos(s)], axis=1)
        xy += rng.normal(0.0, 0.01, xy.shape) * np.sin(s)[:, None]
        f = tmp / f"walk{i}.csv"
        if i % 2:
            f.write_text("".join(f"{a:.5f},{b:.5f}\n" for a, b in xy))
        else:
            t = np.arange(len(xy)) * 0.1
            f.write_text(
                "t,x,y\n"
                + "".join(f"{c:.2f},{a:.5f},{b:.5f}\n" for (a, b), c in zip(xy, t, strict=True))
            )
        files.append(f)
    return files


@pytest.fixture(scope="module")
def c_session(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A session file of the default C-shape recording (five demonstrations)."""
    out = tmp_path_factory.mktemp("session") / "c.zip"
    assert main(["import", str(C_SHAPE), "-o", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def table_session(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A small session of four CSV demonstrations, learnt and tracked (``run -o``)."""
    tmp = tmp_path_factory.mktemp("tables")
    made, done = tmp / "walks.zip", tmp / "done.zip"
    files = [str(f) for f in _c_walks(tmp)]
    assert main(["import", *files, "-o", str(made), "--set", "skill.n_components=3"]) == 0
    assert main(["run", str(made), "-o", str(done)]) == 0
    return done


# -- the parser ---------------------------------------------------------------------------------


def test_parser_knows_every_command() -> None:
    parser = build_parser()
    argv = {
        "inspect": ["x.json"],
        "track": ["--path", "p.csv"],
        "import": ["a.json", "-o", "s.zip"],
        "run": [],
        "export": ["s.zip", "--csv", "out"],
        "report": ["s.zip", "-o", "r.html"],
        "api": [],
        "bench": [],
    }
    for cmd, rest in argv.items():
        assert parser.parse_args([cmd, *rest]).command == cmd


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    (action,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(action.choices)


def test_every_option_shows_its_default_in_help(capsys) -> None:
    for name, sub in _subparsers(build_parser()).items():
        fmt = sub.formatter_class(prog=sub.prog)
        for action in sub._actions:
            if not action.option_strings or action.dest == "help" or action.required:
                continue
            text = fmt._get_help_string(action) or ""
            assert "default" in text, (name, action.option_strings, text)
    code, out, _ = _run(capsys, "track", "--help")
    assert code == 0 and "(default: field)" in out and "(default: dob)" in out
    code, out, _ = _run(capsys, "api", "--help")
    assert "(default: 127.0.0.1)" in out and "(default: 8000)" in out and "STUDIO_TOKEN" in out


def test_run_help_lists_every_parameter_with_default_and_range(capsys) -> None:
    code, out, _ = _run(capsys, "run", "--help")
    assert code == 0
    for name, info in describe().items():
        assert f"  {name}={json.dumps(info['default'])}" in out, name
    assert 'skill.n_components="auto" [1..15]' in out
    assert 'run.scenario="field" {nominal, drift, field}' in out


def test_version(capsys) -> None:
    from studio import __version__

    code, out, _ = _run(capsys, "--version")
    assert code == 0 and out.strip() == f"studio {__version__}"


def test_console_script_runs_as_module() -> None:
    out = _studio("--help")
    assert out.returncode == 0, out.stderr
    for cmd in ("inspect", "track", "import", "run", "export", "report", "api", "bench"):
        assert cmd in out.stdout
    out = _studio("--version")
    assert out.returncode == 0 and out.stdout.startswith("studio ")


def test_command_line_mistakes_are_one_line(capsys) -> None:
    code, _, err = _run(capsys, "track", "--path", "p.csv", "--scenario", "seed")
    assert code == 2
    _one_line_error(err, "--scenario", "drift")  # the old name is refused, the new one offered
    code, _, err = _run(capsys, "frobnicate")
    assert code == 2
    _one_line_error(err, "frobnicate")


# -- inspect and track --------------------------------------------------------------------------


def test_missing_file_is_one_line_error(tmp_path, capsys) -> None:
    missing = tmp_path / "nope.json"
    code, _, err = _run(capsys, "inspect", str(missing))
    assert code == 2
    _one_line_error(err, str(missing))


BAD_FILES = {
    "empty.json": b"",
    "binary.skeleton": bytes(range(256)) * 4,
    "truncated.skeleton": b"3\n1\n72057594037944738 0 1 1 1 1 0 0.1 0.2 2\n25\n0.1 0.2",
    "nan.skeleton": b"1\n1\n7 0 1 1 1 1 0 0 0 2\n25\n" + b"nan 0 3 0 0 0 0 0 0 0 0 2\n" * 25,
    "words.json": b'[{"bodyIndex": 0, "joints": "abc"}]',
    "wrong_joints.skeleton": b"1\n1\n7 0 1 1 1 1 0 0 0 2\n24\n" + b"0 0 3 0 0 0 0 0 0 0 0 2\n" * 24,
    "huge.skeleton": b"1\n1\n7 0 1 1 1 1 0 0 0 2\n25\n" + b"1e30 0 3 0 0 0 0 0 0 0 0 2\n" * 25,
}


def test_bad_recordings_get_one_line_naming_the_file(tmp_path, capsys) -> None:
    for name, data in BAD_FILES.items():
        f = tmp_path / name
        f.write_bytes(data)
        code, out, err = _run(capsys, "inspect", str(f))
        assert code == 2, (name, err)
        _one_line_error(err, str(f))
        assert out == "", name


def test_a_bad_recording_from_the_console_script_is_one_line(tmp_path) -> None:
    f = tmp_path / "truncated.skeleton"
    f.write_bytes(BAD_FILES["truncated.skeleton"])
    out = _studio("inspect", str(f))
    assert out.returncode == 2 and out.stdout == ""
    _one_line_error(out.stderr, str(f))


def test_inspect_text_and_json(capsys) -> None:
    code, out, _ = _run(capsys, "inspect", str(C_SHAPE), "--json")
    assert code == 0
    s = json.loads(out)
    from studio.skeleton import INSPECT_KEYS

    assert tuple(s) == INSPECT_KEYS
    assert {"id", "frames"} == set(s["bodies"][0])
    assert set(s["confidence"]) == {"tracked", "inferred", "missing"}
    assert all(set(g) == {"start_s", "end_s", "activity"} for g in s["segments"])
    code, text, _ = _run(capsys, "inspect", str(C_SHAPE))
    assert code == 0 and text.strip() == cli.format_inspect(s)
    assert len(text.strip().splitlines()) == 7 + len(s["segments"])
    assert "floor       fit" in text and "walking" in text


def test_inspect_sensor_pose_options_give_the_floor(capsys) -> None:
    code, out, _ = _run(capsys, "inspect", str(KINECTRON_REAL), "--json")
    assert code == 0
    s = json.loads(out)
    assert s["floor"]["method"] == "default" and s["floor"]["ok"] is False
    assert "not trustworthy" in cli.format_inspect(s)
    code, out, _ = _run(
        capsys, "inspect", str(KINECTRON_REAL), "--sensor-height", "1.2", "--tilt", "5", "--json"
    )
    assert code == 0
    g = json.loads(out)["floor"]
    assert g["method"] == "given" and g["height_m"] == 1.2 and g["tilt_deg"] == pytest.approx(5.0)


def test_bvh_unit_option_scales_the_walk(capsys) -> None:
    lengths = {}
    for unit in ("auto", "inch", "cm"):
        code, out, err = _run(capsys, "inspect", str(BVH), "--bvh-unit", unit, "--json")
        assert code == 0, err
        lengths[unit] = json.loads(out)["ground_track"]["length_m"]
    assert lengths["auto"] == pytest.approx(lengths["inch"])  # the sample is in inches
    # (cleaning thresholds are in metres, so the scaling is not exact to the last digit)
    assert lengths["cm"] == pytest.approx(lengths["inch"] / 2.54, rel=1e-3)
    assert 14.0 < lengths["inch"] < 16.0  # PyMO's walk: about 590 inches of root path


def test_bad_path_csv_is_one_line(tmp_path, capsys) -> None:
    f = tmp_path / "path.csv"
    f.write_text("x,y\n0,0\n1,abc\n")
    code, _, err = _run(capsys, "track", "--path", str(f))
    assert code == 2
    _one_line_error(err, str(f))


def test_track_a_csv_path_prints_the_documented_keys(tmp_path, capsys) -> None:
    f = tmp_path / "line.csv"
    xs = np.linspace(0.0, 3.0, 61)
    f.write_text("x,y\n" + "".join(f"{x:.3f},{0.2 * x:.3f}\n" for x in xs))
    code, out, err = _run(
        capsys, "track", "--path", str(f), "--scenario", "drift", "--offset-start", "--json"
    )
    assert code == 0, err
    summary = json.loads(out)
    assert set(summary) == TRACK_JSON_KEYS | {"recovery_s", "overshoot_m"}
    assert summary["constraint_violations"] == 0
    assert summary["recovery_s"] < 2.5
    assert summary["overshoot_m"] < 0.005
    assert "warning" not in err  # a straight line is drivable as given
    code, text, _ = _run(capsys, "track", "--path", str(f), "--set", "plan.speed_m_s=0.3")
    assert code == 0 and text.startswith("path            61 points") and "offset start" not in text
    assert "scenario field, compensator dob" in text and "lateral error   RMS" in text


def test_track_warns_when_the_path_is_tighter_than_the_robot_can_turn(tmp_path, capsys) -> None:
    f = tmp_path / "corner.csv"
    f.write_text("0,0\n1,0\n1,1\n")
    code, out, err = _run(capsys, "track", "--path", str(f), "--json")
    # the robot cannot take a 90° corner: it cuts it, misses its reference and says so (issue 11)
    assert code == cli.EXIT_RUN_FAILED, err
    summary = json.loads(out)
    assert summary["reference_departure_m"] > cli.DEPARTURE_WARNING_M
    warning, failed = err.strip().splitlines()
    assert warning.startswith("studio track: warning:") and "corner.csv" in warning
    assert failed.startswith("studio track: ") and "FAILED" in failed and "--widen" in failed


# -- run on a folder (today's form) -------------------------------------------------------------


def test_studio_run_on_the_default_session() -> None:
    """The README's first command: the whole chain on the embedded default session."""
    out = _studio("run", "--json")
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    assert set(report) == {"session", "takes"}
    takes = {Path(t["file"]).name.split(".")[0]: t for t in report["takes"]}
    assert set(takes) == {"straight_line", "c_shape"}
    for name, take in takes.items():
        assert "error" not in take, (name, take.get("error"))
        assert len(take["demonstrations"]) == 5, name
        assert take["floor"]["method"] == "fit" and take["floor"]["ok"], name
        assert set(take["run"]) >= TRACK_KEYS, name
        assert take["run"]["max_lateral_m"] < 0.01, name
        assert take["run"]["max_heading_deg"] < 1.5, name
        # the reference is smoothed to the robot's turning limits, but stays near the learned path
        assert take["run"]["max_from_path_m"] < 0.015, name
        assert take["run"]["constraint_violations"] == 0, name


def test_run_folder_text_and_refusals(tmp_path, capsys) -> None:
    folder = tmp_path / "one"
    folder.mkdir()
    (folder / "straight_line.skeleton").write_bytes(LINE.read_bytes())
    code, out, err = _run(capsys, "run", str(folder), "--set", "skill.n_components=3")
    assert code == 0, err
    assert "== straight_line.skeleton" in out and "K = 3," in out and "tracked run" in out
    code, _, err = _run(capsys, "run", str(folder), "-o", str(tmp_path / "x.zip"))
    assert code == 2
    _one_line_error(err, "-o", "studio import")


# -- import -------------------------------------------------------------------------------------


def test_import_recordings_of_every_kind_and_tables(tmp_path, capsys) -> None:
    tables = _c_walks(tmp_path, 2)  # walk0.csv has a t column, walk1.csv has none
    out = tmp_path / "mixed.zip"
    code, text, err = _run(
        capsys, "import", str(LINE), str(C_SHAPE), str(AZURE_CSV), str(KINECTRON_REAL),
        *map(str, tables), "-o", str(out), "--name", "mixed",
    )  # fmt: skip
    assert code == 0, err
    lines = text.strip().splitlines()
    assert len(lines) == 6 + 1
    found = {ln.split()[0]: ln for ln in lines[:-1]}
    assert "5 demonstrations" in found["straight_line.skeleton"]  # NTU
    assert "5 demonstrations" in found["c_shape.json.gz"]  # Kinectron
    assert "recording" in found[AZURE_CSV.name]  # k4abt's CSV export is no demonstration table
    assert "no demonstration found" in found[KINECTRON_REAL.name]  # the subject stands
    assert "demos.boundaries" in found[KINECTRON_REAL.name]
    assert "table" in found["walk0.csv"] and "1 demonstration," in found["walk0.csv"]
    assert "1 demonstration," in found["walk1.csv"]
    assert lines[-1].startswith(f"wrote {out}: 6 sources")
    s = load_session(out)
    assert s.name == "mixed"
    kinds = {src.name: src.kind for src in s.sources}
    assert kinds == {
        "straight_line.skeleton": "recording", "c_shape.json.gz": "recording",
        AZURE_CSV.name: "recording", KINECTRON_REAL.name: "recording",
        "walk0.csv": "trajectory", "walk1.csv": "trajectory",
    }  # fmt: skip
    assert {src.id for src in s.sources} >= {"straight_line", "c_shape", "walk0", "walk1"}
    assert s.sources[1].data == C_SHAPE.read_bytes()  # embedded as it was
    assert s.learned is None and s.run is None


def test_import_a_real_walk_as_json(tmp_path, capsys) -> None:
    out = tmp_path / "real.zip"
    code, text, err = _run(
        capsys, "import", str(BVH), "-o", str(out), "--json", "--set", "skill.n_components=8"
    )
    assert code == 0, err
    report = json.loads(text)
    assert report["session"] == str(out) and report["errors"] == {}
    assert [d["id"] for d in report["demos"]] == ["pymo_AV_8Walk_Meredith_HVHA_Rep1/0"]
    assert 14.0 < report["demos"][0]["length_m"] < 16.0
    assert load_session(out).params.skill.n_components == 8  # --set is kept in the session


def test_import_refuses_an_unreadable_file_naming_it(tmp_path, capsys) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text("x,y\n0,0\n1,nope\n2,2\n")
    out = tmp_path / "s.zip"
    code, _, err = _run(capsys, "import", str(C_SHAPE), str(bad), "-o", str(out))
    assert code == 2
    _one_line_error(err, str(bad))
    assert not out.exists()
    code, _, err = _run(capsys, "import", str(tmp_path / "missing.json"), "-o", str(out))
    assert code == 2
    _one_line_error(err, "missing.json")
    nowhere = tmp_path / "no" / "such" / "folder.zip"
    code, _, err = _run(capsys, "import", str(C_SHAPE), "-o", str(nowhere))
    assert code == 2
    _one_line_error(err, str(nowhere), "cannot write")


# -- run on a session file ----------------------------------------------------------------------


def test_run_session_with_set_pins_k_and_seeds_are_separate(c_session, tmp_path, capsys) -> None:
    """``--set skill.seed=7`` sets the skill's seed only: the run's stays 0 (the issue's bug)."""
    out = tmp_path / "out.zip"
    code, text, err = _run(
        capsys, "run", str(c_session), "--set", "skill.n_components=4", "--set", "skill.seed=7",
        "-o", str(out), "--json",
    )  # fmt: skip
    assert code == 0, err
    r = json.loads(text)
    assert {"demos", "learning", "tracking"} <= set(r)
    assert r["learning"]["skill"]["n_components"] == 4
    assert r["learning"]["skill"]["n_components_requested"] == 4
    assert r["params"]["skill"]["seed"] == 7 and r["params"]["run"]["seed"] == 0
    assert set(r["tracking"]) >= TRACK_KEYS
    assert r["tracking"]["constraint_violations"] == 0
    assert len([d for d in r["demos"]["demos"] if d["selected"]]) == 5
    assert set(r["learning"]["plan"]) >= {"start_xy", "goal_xy", "length_m", "band_max_m"}
    # -o round-trips: the parameters and results as printed
    s = load_session(out)
    assert s.params.skill.n_components == 4 and s.params.skill.seed == 7 and s.params.run.seed == 0
    assert s.learned is not None and s.run is not None
    assert s.learned.report["skill"]["n_components"] == 4
    assert s.run.summary == r["tracking"]
    assert s.learned.plan.length_m == pytest.approx(r["learning"]["plan"]["length_m"], abs=0)
    assert load_session(c_session).params.skill.n_components == "auto"  # input untouched


def test_run_session_text_and_shorthands(table_session, capsys) -> None:
    code, out, err = _run(
        capsys, "run", str(table_session), "--scenario", "nominal", "--components", "2"
    )
    assert code == 0, err
    assert "K = 2," in out and "nominal scenario" in out
    assert "4 of 4 selected" in out
    code, out, err = _run(
        capsys, "run", str(table_session), "--set", 'demos.excluded=["walk0/0"]', "--json"
    )
    assert code == 0, err
    r = json.loads(out)
    assert r["learning"]["skill"]["demonstrations"] == ["walk1/0", "walk2/0", "walk3/0"]


@pytest.mark.parametrize(
    ("assignment", "named"),
    [
        ("skill.n_components=99", "skill.n_components"),
        ("skill.n_components=many", "skill.n_components"),
        ("skill.nope=1", "skill.nope"),
        ("run.scenario=seed", "run.scenario"),
        ("run.seed=-1", "run.seed"),
        ("demos.boundaries=[1, 2]", "demos.boundaries"),
        ('demos.boundaries={"walk0": [[5, 1]]}', "demos.boundaries"),
        ("bogus.x=1", "bogus"),
        ("no_equals_sign", "NAME=VALUE"),
    ],
)
def test_bad_set_values_are_one_line_naming_the_parameter(
    table_session, assignment, named, capsys
) -> None:
    code, out, err = _run(capsys, "run", str(table_session), "--set", assignment)
    assert code == 2 and out == ""
    line = _one_line_error(err, named)
    assert line.startswith("studio run: error: ")


def test_bad_set_from_the_console_script_is_one_line(c_session) -> None:
    out = _studio("run", str(c_session), "--set", "skill.n_components=0")
    assert out.returncode == 2 and out.stdout == ""
    _one_line_error(out.stderr, "skill.n_components")


def test_boundaries_from_the_command_line_find_demonstrations(tmp_path, capsys) -> None:
    """What a refusal asks for (the spans of a recording's walks) can be given with --set."""
    out = tmp_path / "spans.zip"
    spans = '{"c_shape": [[1.9, 5.8], [12.2, 16.8]]}'
    code, text, err = _run(
        capsys, "import", str(C_SHAPE), "-o", str(out), "--set", f"demos.boundaries={spans}"
    )
    assert code == 0, err
    assert "2 demonstrations" in text
    assert load_session(out).params.demos.boundaries == {"c_shape": ((1.9, 5.8), (12.2, 16.8))}


def test_unknown_session_is_one_line(tmp_path, capsys) -> None:
    code, _, err = _run(capsys, "run", str(tmp_path / "nope.zip"))
    assert code == 2
    _one_line_error(err, "nope.zip", "studio import")
    not_zip = tmp_path / "x.zip"
    not_zip.write_text("hello")
    code, _, err = _run(capsys, "report", str(not_zip), "-o", str(tmp_path / "r.html"))
    assert code == 2
    _one_line_error(err, "x.zip")


# -- export and report --------------------------------------------------------------------------


def test_export_csv_files_and_columns(table_session, tmp_path, capsys) -> None:
    folder = tmp_path / "csv"
    code, out, err = _run(capsys, "export", str(table_session), "--csv", str(folder))
    assert code == 0, err
    assert sorted(p.name for p in folder.iterdir()) == [
        "demonstrations.csv", "learned_path.csv", "metrics.csv", "run.csv",
    ]  # fmt: skip
    assert out.count("wrote ") == 4

    def header(name: str) -> list[str]:
        return next(csv.reader(io.StringIO((folder / name).read_text())))

    assert header("demonstrations.csv") == ["demo_id", "t", "x", "y"]
    assert header("learned_path.csv") == [
        "t", "x", "y", "band_major_m", "cov_xx", "cov_xy", "cov_yy",
    ]  # fmt: skip
    from studio.session import RUN_SERIES

    assert tuple(header("run.csv")) == RUN_SERIES
    s = load_session(table_session)
    rows = list(csv.DictReader(io.StringIO((folder / "learned_path.csv").read_text())))
    assert np.array_equal([float(r["x"]) for r in rows], s.learned.plan.path[:, 0])  # type: ignore[union-attr]
    zipped = tmp_path / "e.zip"
    code, _, _ = _run(capsys, "export", str(table_session), "--zip", str(zipped))
    assert code == 0 and zipped.read_bytes()[:2] == b"PK"


def test_export_computes_what_the_session_lacks(c_session, tmp_path, capsys) -> None:
    assert load_session(c_session).run is None
    folder = tmp_path / "csv"
    code, _, err = _run(capsys, "export", str(c_session), "--csv", str(folder))
    assert code == 0, err
    assert (folder / "run.csv").stat().st_size > 1000
    assert load_session(c_session).run is None  # the session file is not changed


def test_report_is_one_self_contained_page(table_session, tmp_path) -> None:
    page = tmp_path / "report.html"
    out = _studio("report", str(table_session), "-o", str(page))
    assert out.returncode == 0, out.stderr
    text = page.read_text(encoding="utf-8")
    assert text.startswith("<!DOCTYPE html>") and text.count("<svg") == 4
    import re

    assert not re.search(r"""(src|href)\s*=\s*["']?\s*(https?:)?//""", text)
    assert "<script" not in text and "<link" not in text
    for needle in ("lateral error", "heading error", "rms_lateral_m", "skill.n_components"):
        assert needle in text


# -- api ----------------------------------------------------------------------------------------


def test_api_command_calls_serve_with_its_options(monkeypatch, tmp_path, capsys) -> None:
    calls: list[dict[str, object]] = []
    fake = types.ModuleType("studio.api")
    fake.serve = lambda **kw: calls.append(kw)  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "studio.api", fake)
    import studio

    monkeypatch.setattr(studio, "api", fake, raising=False)
    monkeypatch.setenv("STUDIO_TOKEN", "from-env")
    code, _, err = _run(
        capsys, "api", "--host", "0.0.0.0", "--port", "8123", "--store", str(tmp_path)
    )
    assert code == 0, err
    assert calls == [
        {
            "host": "0.0.0.0", "port": 8123, "token": "from-env", "store": tmp_path,
            "max_upload_bytes": 200 * 2**20, "cors_origins": (), "stream_hosts": (),
        }
    ]  # fmt: skip
    monkeypatch.delenv("STUDIO_TOKEN")
    argv = ["--token", "t", "--max-upload-mb", "1", "--cors-origin", "http://localhost:5173"]
    assert _run(capsys, "api", *argv)[0] == 0
    assert calls[-1] == {
        "host": "127.0.0.1", "port": 8000, "token": "t", "max_upload_bytes": 2**20,
        "cors_origins": ("http://localhost:5173",), "stream_hosts": (),
    }  # fmt: skip
    code, _, err = _run(capsys, "api", "--max-upload-mb", "0")
    assert code == 2
    _one_line_error(err, "--max-upload-mb")


def test_the_real_api_takes_the_options_the_command_passes() -> None:
    api = pytest.importorskip("studio.api", reason="studio.api is not written yet")
    import inspect

    params = inspect.signature(api.serve).parameters
    assert {"host", "port", "store", "token", "max_upload_bytes", "cors_origins"} <= set(params)


def test_a_shipped_example_by_name_with_its_credit(tmp_path, capsys) -> None:
    page = tmp_path / "real.html"
    code, _, err = _run(capsys, "report", "real_walk", "-o", str(page))
    assert code == 0, err
    text = page.read_text(encoding="utf-8")
    assert "PyMO" in text and "<details><summary>licence</summary>" in text  # credit and licence
    assert text.count("<svg") == 4


# -- the review's findings ---------------------------------------------------------------------


def test_the_readme_lists_every_command_with_every_option() -> None:
    import re

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    rows = {m.group(1): m.group(0) for m in re.finditer(r"^\| `studio (\w+)[^\n]*", readme, re.M)}
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    for name, parser in sub.choices.items():
        assert name in rows, f"README: no row for `studio {name}`"
        for action in parser._actions:
            opts = [o for o in action.option_strings if o not in ("-h", "--help")]
            if opts:
                assert any(o in rows[name] for o in opts), f"README, studio {name}: {opts[-1]}"


def test_report_on_a_session_without_demonstrations_gives_the_reason(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from studio.session import Session
    from studio.sessionfile import save_session

    empty = save_session(Session(name="nothing yet"), tmp_path / "empty.zip")
    out = tmp_path / "r.html"
    code, _, err = _run(capsys, "report", str(empty), "-o", str(out))
    assert code == 0, err
    page = out.read_text(encoding="utf-8")
    assert "nothing yet" in page and "No results" in page and "demonstration" in page
    assert "No tracked run in this session yet." in page


def test_run_uses_the_session_results_only_when_they_are_current(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from studio.session import Session

    done = tmp_path / "done.zip"
    assert _run(capsys, "run", "c_shape", "-o", str(done), "--json")[0] == 0
    calls: list[str] = []
    learn, track = Session.learn, Session.track
    monkeypatch.setattr(Session, "learn", lambda s: calls.append("learn") or learn(s))
    monkeypatch.setattr(Session, "track", lambda s, **k: calls.append("track") or track(s, **k))
    assert _run(capsys, "run", str(done), "--json")[0] == 0
    assert calls == []  # current: nothing to compute
    s = load_session(done)
    s.add_source("extra.csv", b"x,y,t\n0,0,0\n0.5,0.1,1\n1,0.3,2\n1.5,0.6,3\n")
    from studio.sessionfile import save_session

    save_session(s, done)
    assert _run(capsys, "run", str(done), "--json")[0] == 0
    assert calls == ["learn", "track"]  # a new recording: both stale
