"""CSV path loader: good files, and one clear line per bad file."""

from __future__ import annotations

import numpy as np
import pytest

from studio.control import load_path_csv
from studio.errors import PathFileError


def test_reads_header_comments_and_separators(tmp_path) -> None:
    f = tmp_path / "p.csv"
    want = [[0, 0], [1.5, 0.25], [2, 1]]
    for text in (
        "x,y\n# comment\n0,0\n\n1.5,0.25\n2, 1\n",
        "x;y\n0;0\n1.5;0.25\n2;1\n",
        "x\ty\n0\t0\n1.5\t0.25\n2\t1\n",
        "# no header\n0 0\n1.5  0.25\n2\t1\n",
    ):
        f.write_text(text)
        assert np.array_equal(load_path_csv(f), want), text


def test_whitespace_file_first_line_is_data_not_header(tmp_path) -> None:
    # before: "0 0" was taken as a header, and the error then pointed at line 2 quoting '1 0'
    f = tmp_path / "p.txt"
    f.write_text("0 0\n1 0\n")
    assert np.array_equal(load_path_csv(f), [[0, 0], [1, 0]])


@pytest.mark.parametrize(
    ("text", "line", "words"),
    [
        ("x,y\n0,0\n1,abc\n", 3, "two numbers"),
        ("0,0\n1,2,3\n", 2, "2 columns"),
        ("0,0\nnan,1\n", 2, "non-finite"),
        ("x,y\n0,0\n", None, "at least 2"),
        ("1,1\n1,1\n", None, "no length"),
        ("x y\n0 0\n1,0\n", 3, "separated by whitespace"),
        ("0,0\n1e7,0\n", 2, "outside ±1000 m"),
        ("0,0\n1e308,0\n", 2, "outside ±1000 m"),
        ("0,0\n0.003,0\n", None, r"too short \(0.003 m\); at least 0.05 m"),
        ("x,y\n0,0\n900,0\n0,0\n900,0\n", 5, "2700 m long, more than the 2000 m"),
    ],
)
def test_bad_files_raise_with_line(tmp_path, text: str, line: int | None, words: str) -> None:
    f = tmp_path / "p.csv"
    f.write_text(text)
    with pytest.raises(PathFileError, match=words) as ei:
        load_path_csv(f)
    assert ei.value.line == line
    assert "\n" not in str(ei.value)


def test_missing_and_binary(tmp_path) -> None:
    with pytest.raises(PathFileError, match="cannot read"):
        load_path_csv(tmp_path / "nope.csv")
    b = tmp_path / "b.csv"
    b.write_bytes(b"\xff\xfe\x00\x81")
    with pytest.raises(PathFileError):
        load_path_csv(b)


def test_limits_are_documented_constants() -> None:
    from studio.control import pathio

    assert (pathio.MAX_COORD_M, pathio.MAX_LENGTH_M, pathio.MIN_LENGTH_M) == (1000.0, 2000.0, 0.05)


def test_long_path_is_refused_before_any_resampling(tmp_path) -> None:
    # a 1e7 m path used to reach resample_path (a 37 GiB array); now one line, no allocation
    f = tmp_path / "long.csv"
    f.write_text("0,0\n1000,0\n-1000,0\n1000,0\n")
    with pytest.raises(PathFileError, match="more than the 2000 m allowed") as ei:
        load_path_csv(f)
    assert ei.value.line == 3 and str(f) in str(ei.value)
