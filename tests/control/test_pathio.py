"""CSV path loader: good files, and one clear line per bad file."""

from __future__ import annotations

import numpy as np
import pytest

from studio.control import load_path_csv
from studio.errors import PathFileError


def test_reads_header_comments_and_separators(tmp_path) -> None:
    f = tmp_path / "p.csv"
    f.write_text("x,y\n# comment\n0,0\n\n1.5;0.25\n2\t1\n")
    assert np.array_equal(load_path_csv(f), [[0, 0], [1.5, 0.25], [2, 1]])


@pytest.mark.parametrize(
    ("text", "line", "words"),
    [
        ("x,y\n0,0\n1,abc\n", 3, "two numbers"),
        ("0,0\n1,2,3\n", 2, "2 columns"),
        ("0,0\nnan,1\n", 2, "non-finite"),
        ("x,y\n0,0\n", None, "at least 2"),
        ("1,1\n1,1\n", None, "no length"),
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
