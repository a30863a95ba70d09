"""The command line's contract: one-line errors, exit codes, no tracebacks."""

from __future__ import annotations

import subprocess
import sys

from studio.cli import build_parser, main


def test_parser_knows_every_command() -> None:
    parser = build_parser()
    for cmd in ("inspect", "track", "run", "bench"):
        args = parser.parse_args([cmd, "x"] if cmd == "inspect" else [cmd])
        assert args.command == cmd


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
