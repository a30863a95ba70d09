"""Kinesthetic demonstrations as joint tables: ``t,right_j0..right_j6`` (issue 9 §4)."""

from __future__ import annotations

import numpy as np
import pytest

from studio.errors import InputFileError
from studio.pipeline.arm import (
    JOINT_TABLE_HEADER,
    check_joint_trajectory,
    joint_table_bytes,
    looks_like_joint_table,
    read_joint_table,
)
from studio.robot.sawyer import load_sawyer

HEADER = ",".join(JOINT_TABLE_HEADER)


def _table(rows: list[str], header: str = HEADER) -> bytes:
    return ("\n".join([header, *rows]) + "\n").encode()


def test_a_table_round_trips_exactly() -> None:
    rng = np.random.default_rng(0)
    model = load_sawyer()
    t = np.cumsum(rng.uniform(0.001, 0.1, 50))
    q = rng.uniform(model.lower, model.upper, (50, 7))
    q[0, 0] = -0.0
    q[1, 1] = 5e-324  # subnormal, still exact
    data = joint_table_bytes(t, q)
    assert data.startswith(HEADER.encode() + b"\n") and looks_like_joint_table(data)
    t2, q2 = read_joint_table("k.csv", data)
    assert t2.tobytes() == t.tobytes() and q2.tobytes() == q.tobytes()


def test_spaces_bom_crlf_and_blank_lines_are_read() -> None:
    rows = ["0, 0,0,0,0.5,0,0,0 ", "", "0.1,0.1,0,0,0.5,0,0,0"]
    data = b"\xef\xbb\xbf" + _table(rows, header=" t, " + HEADER[2:]).replace(b"\n", b"\r\n")
    t, q = read_joint_table("k.csv", data)
    np.testing.assert_array_equal(t, [0.0, 0.1])
    assert q.shape == (2, 7) and q[1, 0] == 0.1
    assert looks_like_joint_table(data)


@pytest.mark.parametrize(
    ("data", "line", "field", "pattern"),
    [
        (b"", None, None, "empty"),
        (b"x,y,t\n0,0,0\n1,1,1\n", 1, "t", "expected the header t,right_j0"),
        (_table(["0,0,0,0,0,0,0,0", "1,0,0,0,0,0,0,0"], header=HEADER.replace("j3", "j9")),
         1, "right_j3", "expected the header"),
        (_table(["0,0,0,0,0,0,0,0"]), 2, None, "at least 2 rows"),
        (_table(["0,0,0,0,0,0,0,0", "1,0,0,0,0,0,0"]), 3, None, "expected 8 fields, got 7"),
        (_table(["0,0,0,0,0,0,0,0", "1,0,0,abc,0,0,0,0"]), 3, "right_j2", "expected a number"),
        (_table(["0,0,0,0,0,0,0,0", "1,0,0,0,0,nan,0,0"]), 3, "right_j4", "finite"),
        (_table(["0,0,0,0,0,0,0,0", "0,0,0,0,0,0,0,0"]), 3, "t", "increase strictly"),
        (_table(["0,0,0,0,0,0,0,0", "1,0,0,0,0,0,0,0", "0.5,0,0,0,0,0,0,0"]), 4, "t", "strictly"),
        (_table(["0,0,0,0,0,0,0,0", "1,0,9,0,0,0,0,0"]), 3, "right_j1", "outside Sawyer's limits"),
        (b"\xff\xfe" + HEADER.encode(), None, None, "not UTF-8"),
    ],
)  # fmt: skip
def test_bad_tables_are_named_by_file_line_and_field(
    data: bytes, line: int | None, field: str | None, pattern: str
) -> None:
    with pytest.raises(InputFileError, match=pattern) as info:
        read_joint_table("kin.csv", data)
    err = info.value
    assert err.path == "kin.csv" and err.line == line and err.field == field
    assert "\n" not in str(err) and str(err).startswith("kin.csv") and "np." not in str(err)


def test_the_limits_are_sawyers_own() -> None:
    model = load_sawyer()
    inside = np.tile(model.upper, (2, 1))
    _, q = read_joint_table("k.csv", joint_table_bytes(np.array([0.0, 1.0]), inside))
    assert np.array_equal(q, inside)
    outside = inside.copy()
    outside[1, 6] = np.nextafter(model.upper[6], np.inf)
    with pytest.raises(InputFileError, match="right_j6"):
        read_joint_table("k.csv", joint_table_bytes(np.array([0.0, 1.0]), outside))


def test_plain_data_is_checked_as_a_table_is() -> None:
    t, q = check_joint_trajectory([0.0, 0.5, 1.0], [[0.0] * 7] * 3)
    assert t.shape == (3,) and q.shape == (3, 7)
    with pytest.raises(InputFileError, match="shapes"):
        check_joint_trajectory([0.0, 1.0], [[0.0] * 6] * 2)
    with pytest.raises(InputFileError, match="increase strictly") as info:
        check_joint_trajectory([0.0, 1.0, 1.0], [[0.0] * 7] * 3, "mine")
    assert info.value.path == "mine" and info.value.line == 4  # the header is line 1
    assert not looks_like_joint_table(b"x,y,t\n0,0,0\n")
