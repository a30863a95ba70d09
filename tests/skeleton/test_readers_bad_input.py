"""Bad input (issue 2, section 8): one-line RecordingFormatError naming file, line/field, reason.

The table tests pin the messages of typical faults; the hypothesis tests throw mangled bytes
(truncations, byte flips, token replacements) at every reader and accept only a Recording or a
RecordingFormatError.
"""

from __future__ import annotations

import gzip
import json
import os
import re
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from studio.errors import RecordingFormatError, RecordingTooLargeError
from studio.skeleton.model import N_JOINTS, Recording
from studio.skeleton.readers import FORMATS, INTERNAL_ERROR_MARK, dumps_native, parse_recording
from studio.skeleton.readers.k4abt import AZURE_JOINTS

NAME = "take.rec"


def _samples(synth: SimpleNamespace) -> dict[str, bytes]:
    """A small valid file of every format."""
    rng = np.random.default_rng(7)
    xyz = rng.uniform(-1, 3, size=(3, N_JOINTS, 3))
    state = rng.integers(0, 3, size=(3, N_JOINTS))
    ntu = synth.ntu_text([[("72057594037944738", xyz[0], state[0])], [],
                          [("1", xyz[1], state[1]), ("2", xyz[2], state[2])]])  # fmt: skip
    kinectron = json.dumps(
        [
            {"bodyIndex": 0, "tracked": True, "trackingId": tid, "record_timestamp": ts,
             "record_startime": 5, "joints": [
                 {"cameraX": p[0], "cameraY": p[1], "cameraZ": p[2], "depthX": 0.5}
                 for p in xyz[k].round(4).tolist()]}
            for k, (tid, ts) in enumerate([("9", 11), ("9", 45), ("8", 45)])
        ]
    )  # fmt: skip
    pts = rng.uniform(-900, 2500, size=(3, len(AZURE_JOINTS), 3)).round(2)
    conf = rng.integers(0, 4, size=(3, len(AZURE_JOINTS)))
    csv = synth.k4abt_csv_text(
        [(100, 1, pts[0], conf[0]), (100, 2, pts[1], conf[1]), (33433, 1, pts[2], conf[2])]
    )
    k4json = synth.k4abt_json_text(
        [(0, [(1, pts[0].tolist())]), (33333, []), (66666, [(1, pts[1].tolist())])]
    )
    bvh = "\n".join(
        [
            "HIERARCHY", "ROOT Hips", "{", "\tOFFSET 0 90 0",
            "\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation",
            "\tJOINT LeftUpLeg", "\t{", "\t\tOFFSET 9 -5 0",
            "\t\tCHANNELS 3 Xrotation Yrotation Zrotation",
            "\t\tJOINT LeftLeg", "\t\t{", "\t\t\tOFFSET 0 -42 0",
            "\t\t\tCHANNELS 3 Yrotation Xrotation Zrotation",
            "\t\t\tEnd Site", "\t\t\t{", "\t\t\t\tOFFSET 0 -43 0", "\t\t\t}", "\t\t}", "\t}",
            "\tJOINT Spine", "\t{", "\t\tOFFSET 0 10 0",
            "\t\tCHANNELS 3 Zrotation Xrotation Yrotation",
            "\t\tJOINT Head", "\t\t{", "\t\t\tOFFSET 0 60 0",
            "\t\t\tCHANNELS 3 Zrotation Xrotation Yrotation",
            "\t\t\tEnd Site", "\t\t\t{", "\t\t\t\tOFFSET 0 15 0", "\t\t\t}", "\t\t}", "\t}", "}",
            "MOTION", "Frames: 3", "Frame Time: 0.033333",
            "1.0 90.0 2.0 5.0 -3.0 10.0 20.0 0.0 1.0 -40.0 2.0 0.0 1.0 2.0 3.0 4.0 5.0 6.0",
            "1.5 90.5 2.5 6.0 -2.0 11.0 21.0 0.5 1.5 -41.0 2.5 0.5 1.5 2.5 3.5 4.5 5.5 6.5",
            "2.0 91.0 3.0 7.0 -1.0 12.0 22.0 1.0 2.0 -42.0 3.0 1.0 2.0 3.0 4.0 5.0 6.0 7.0",
            "",
        ]
    )  # fmt: skip
    native = dumps_native(synth.make_recording(n_frames=6))
    out = {
        "ntu": ntu.encode(),
        "kinectron": kinectron.encode(),
        "k4abt_csv": csv.encode(),
        "k4abt_json": k4json.encode(),
        "bvh": bvh.encode(),
        "native": native,
    }
    assert set(out) == set(FORMATS)
    return out


@pytest.fixture(scope="module")
def samples(synth: SimpleNamespace) -> dict[str, bytes]:
    return _samples(synth)


def test_samples_are_valid(samples: dict[str, bytes]) -> None:
    for fmt, data in samples.items():
        rec = parse_recording(data, name=NAME)
        assert rec.n_frames >= 2 and rec.source.format in (fmt, "synthetic"), fmt
        if fmt != "native":  # Windows line ends read the same
            crlf = parse_recording(data.replace(b"\r\n", b"\n").replace(b"\n", b"\r\n"))
            np.testing.assert_array_equal(crlf.times, rec.times)
            np.testing.assert_array_equal(crlf.bodies[0].positions, rec.bodies[0].positions)


def _fails(data: bytes | str, **kw: object) -> RecordingFormatError:
    raw = data.encode() if isinstance(data, str) else data
    with pytest.raises(RecordingFormatError) as info:
        parse_recording(raw, name=NAME, **kw)  # type: ignore[arg-type]
    err = info.value
    text = str(err)
    assert "\n" not in text and text.startswith(NAME), text
    return err


def _replace_line(text: str, lineno: int, new: str) -> str:
    lines = text.split("\n")
    lines[lineno - 1] = new
    return "\n".join(lines)


# ------------------------------------------------------------------------ table: every format
def test_empty_binary_and_gzip_faults() -> None:
    assert "empty" in str(_fails(b""))
    assert "white space" in str(_fails(b" \n\t\n"))
    assert "binary" in str(_fails(b"\x00\x01\x02\x03"))
    assert "unknown recording format" in str(_fails(b"hello world\n"))
    gz = gzip.compress(b"1\n0\n" * 100)
    assert "truncated" in str(_fails(gz[: len(gz) // 2]))
    corrupt = bytearray(gz)
    corrupt[15] ^= 0xFF
    assert "gzip" in str(_fails(bytes(corrupt)))
    assert "UTF-8" in str(_fails(b"1\n0\n\xff\xfe\n", format="ntu"))


def test_too_large_is_a_format_error(samples: dict[str, bytes]) -> None:
    err = _fails(samples["ntu"], max_bytes=100)
    assert isinstance(err, RecordingTooLargeError)


def test_ntu_faults(samples: dict[str, bytes]) -> None:
    text = samples["ntu"].decode()
    lines = text.split("\n")
    # Line 1 frame count, 2 body count, 3 body fields, 4 joint count, 5.. joints.
    err = _fails("\n".join(lines[:20]))
    assert "truncated" in err.reason
    err = _fails(_replace_line(text, 4, "24"))
    assert err.line == 4 and "expected 25 joints" in err.reason
    joint = lines[4].split()
    for token, fragment in (("abc", "expected a number, got 'abc'"), ("nan", "finite")):
        bad = _replace_line(text, 5, " ".join([token, *joint[1:]]))
        err = _fails(bad)
        assert err.line == 5 and err.field == "x" and fragment in err.reason
    err = _fails(_replace_line(text, 6, " ".join([joint[0], "1e5", *joint[2:]])))
    assert err.line == 6 and err.field == "y" and "100 m" in err.reason
    err = _fails(_replace_line(text, 7, " ".join([*joint[:11], "3"])))
    assert err.line == 7 and err.field == "trackingState"
    err = _fails(_replace_line(text, 8, " ".join(joint[:11])))
    assert err.line == 8 and "expected 12 values" in err.reason
    err = _fails(text + "junk\n")
    assert "after the last" in err.reason
    err = _fails(_replace_line(text, 2, "4"))
    assert err.line == 2 and "truncated" in err.reason
    err = _fails(_replace_line(text, 1, "0"))
    assert err.line == 1 and "at least 1" in err.reason
    err = _fails(_replace_line(text, 3, "72057594037944738 0 1"))
    assert err.line == 3 and "10 body fields" in err.reason


def test_kinectron_faults(samples: dict[str, bytes]) -> None:
    records = json.loads(samples["kinectron"])

    def mutate(change: object) -> RecordingFormatError:
        recs = json.loads(json.dumps(records))
        change(recs)  # type: ignore[operator]
        return _fails(json.dumps(recs), format="kinectron")

    err = _fails(samples["kinectron"][:-40], format="kinectron")
    assert "invalid JSON" in err.reason and err.line == 1
    assert mutate(lambda r: r.clear()).field == "$"
    err = mutate(lambda r: r[1]["joints"].pop())
    assert err.field == "[1].joints" and "expected 25 joints" in err.reason
    err = mutate(lambda r: r[2]["joints"][3].update(cameraX="abc"))
    assert err.field == "[2].joints[3].cameraX" and "'abc'" in err.reason
    err = mutate(lambda r: r[2]["joints"][4].update(cameraY=1e5))
    assert err.field == "[2].joints[4].cameraY" and "100 m" in err.reason
    err = mutate(lambda r: r[0]["joints"][4].update(cameraZ=True))
    assert err.field == "[0].joints[4].cameraZ"
    err = mutate(lambda r: r[0]["joints"][4].pop("cameraZ"))
    assert err.field == "[0].joints[4].cameraZ"
    err = mutate(lambda r: r[2].update(record_timestamp=1))
    assert err.field == "[2].record_timestamp" and "backwards" in err.reason
    err = mutate(lambda r: r[2].update(trackingId="9"))
    assert err.field == "[2].trackingId" and "twice" in err.reason
    err = mutate(lambda r: r[1].update(record_timestamp="45"))
    assert err.field == "[1].record_timestamp"
    nan = samples["kinectron"].decode().replace('"cameraX": ', '"cameraX": NaN, "x": ', 1)
    err = _fails(nan)
    assert err.field == "[0].joints[0].cameraX" and "NaN" in err.reason
    assert _fails(b'{"a": 1}', format="kinectron").field == "$"


def test_k4abt_csv_faults(samples: dict[str, bytes]) -> None:
    text = samples["k4abt_csv"].decode()
    lines = text.split("\r\n")
    header = lines[0].split(";")
    err = _fails(text.replace(";EAR_RIGHT (z)", ";EAR_RIGHT (w)", 1))
    assert err.line == 1 and err.field == "EAR_RIGHT (z)" and "32" in err.reason
    row = lines[1].split(";")
    err = _fails(_replace_line(text.replace("\r\n", "\n"), 2, ";".join(row[:-1])))
    assert err.line == 2 and f"expected {len(header)}" in err.reason
    for k, token, fragment in ((5, "abc", "'abc'"), (4, "nan", "finite"), (3, "2e6", "100 m")):
        bad = _replace_line(
            text.replace("\r\n", "\n"), 3, ";".join([*row[:k], token, *row[k + 1 :]])
        )
        err = _fails(bad)
        assert err.line == 3 and err.field == header[k] and fragment in err.reason, err
    err = _fails(_replace_line(text.replace("\r\n", "\n"), 2, ";".join([*row[:2], "5", *row[3:]])))
    assert err.field == "PELVIS (c)" and "0, 1, 2 or 3" in err.reason
    err = _fails(_replace_line(text.replace("\r\n", "\n"), 4, ";".join(["99", *row[1:]])))
    assert err.line == 4 and "backwards" in err.reason
    err = _fails(_replace_line(text.replace("\r\n", "\n"), 3, ";".join(["100", "1", *row[2:]])))
    assert err.line == 3 and "twice" in err.reason
    assert "no rows" in _fails(lines[0] + "\n").reason


def test_k4abt_json_faults(samples: dict[str, bytes]) -> None:
    doc = json.loads(samples["k4abt_json"])

    def mutate(change: object) -> RecordingFormatError:
        d = json.loads(json.dumps(doc))
        change(d)  # type: ignore[operator]
        return _fails(json.dumps(d))

    assert mutate(lambda d: d.pop("frames")).field == "frames"
    assert "no frames" in mutate(lambda d: d["frames"].clear()).reason
    err = mutate(lambda d: d["frames"][2]["bodies"][0]["joint_positions"].pop())
    assert err.field == "frames[2].bodies[0].joint_positions" and "32" in err.reason
    err = mutate(lambda d: d["frames"][0]["bodies"][0]["joint_positions"][3].__setitem__(1, "x"))
    assert err.field == "frames[0].bodies[0].joint_positions[3]" and "NECK y" in err.reason
    err = mutate(lambda d: d["frames"][0]["bodies"][0]["joint_positions"][3].__setitem__(2, 2e8))
    assert "100 m" in err.reason
    err = mutate(lambda d: d["frames"][0]["bodies"][0]["joint_positions"][3].pop())
    assert err.field == "frames[0].bodies[0].joint_positions[3]"
    err = mutate(lambda d: d["frames"][2].update(timestamp_usec=33333))
    assert err.field == "frames[2].timestamp_usec" and "repeats" in err.reason
    err = mutate(lambda d: d["frames"][0]["bodies"].append(d["frames"][0]["bodies"][0]))
    assert "twice" in err.reason


def test_bvh_faults(samples: dict[str, bytes]) -> None:
    text = samples["bvh"].decode()
    lines = text.split("\n")
    motion = lines.index("MOTION") + 1  # 1-based line of MOTION
    first = motion + 3
    err = _fails("\n".join(lines[: first + 1]))
    assert "truncated" in err.reason
    err = _fails("\n".join(lines[: motion - 1]))
    assert "no MOTION" in err.reason
    row = lines[first - 1].split()
    err = _fails(_replace_line(text, first, " ".join(row[:-1])))
    assert err.line == first and "expected 18 channel values" in err.reason
    err = _fails(_replace_line(text, first + 1, " ".join(["abc", *row[1:]])))
    assert err.line == first + 1 and err.field == "Hips Xposition"
    err = _fails(_replace_line(text, first + 1, " ".join([*row[:4], "nan", *row[5:]])))
    assert err.field == "Hips Xrotation" and "finite" in err.reason
    err = _fails(_replace_line(text, first, " ".join(["1e6", *row[1:]])))
    assert "100 m" in err.reason and err.line == first
    err = _fails(text.replace("Zrotation Xrotation Yrotation", "Zrotation Xrotation Wrotation", 1))
    assert "unknown channel 'Wrotation'" in err.reason and err.line == 5
    err = _fails(text.replace("\tJOINT Spine\n\t{", "\tJOINT Spine\n", 1))
    assert "expected '{'" in err.reason
    err = _fails(text.replace("Frame Time: 0.033333", "Frame Time: 0"))
    assert err.line == motion + 2 and "Frame Time" in err.reason
    err = _fails(text.replace("Frames: 3", "Frames: 2"))
    assert "Frames says 2" in err.reason
    err = _fails(text.replace("JOINT Head", "JOINT LeftLeg"))
    assert "used twice" in err.reason
    err = _fails(
        text.replace("OFFSET 0 90 0", "OFFSET 0 0.09 0", 1)
        .replace("OFFSET 0 -42 0", "OFFSET 0 -0.042 0")
        .replace("OFFSET 0 60 0", "OFFSET 0 0.06 0")
        .replace("OFFSET 0 -43 0", "OFFSET 0 -0.043 0")
        .replace("OFFSET 0 15 0", "OFFSET 0 0.015 0")
        .replace("OFFSET 9 -5 0", "OFFSET 0.009 -0.005 0")
        .replace("OFFSET 0 10 0", "OFFSET 0 0.01 0")
    )
    assert "cannot guess the length unit" in err.reason


def test_messages_name_file_and_place(samples: dict[str, bytes]) -> None:
    err = _fails(_replace_line(samples["ntu"].decode(), 4, "7"))
    assert re.match(rf"{re.escape(NAME)}:4: expected 25 joints", str(err))
    err = _fails(samples["kinectron"].replace(b'"trackingId": "8"', b'"trackingId": null'))
    assert str(err).startswith(f"{NAME} [[2].trackingId]: expected a tracking id")


# ----------------------------------------------------------------------- hypothesis: fuzzing
_TOKENS = [
    "NaN", "nan", "-inf", "abc", "1e308", "-1e400", "", "99999999999999999999999999", "-0",
    "0x10", "null", '"x"', "[", "}", "true", "{}", "1e5", "-1", "25", "0", ";", "\n",
]  # fmt: skip
_SETTINGS = settings(
    # READERS_FUZZ_EXAMPLES=5000 for a deeper run; 100 keeps the suite fast.
    max_examples=int(os.environ.get("READERS_FUZZ_EXAMPLES", "100")),
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)


def _check(data: bytes) -> None:
    """Every refusal is a deliberate one: one line, and never the catch-all wrapper."""
    for blob in (data, gzip.compress(data, mtime=0)):
        try:
            rec = parse_recording(blob, name=NAME, max_bytes=2**20)
        except RecordingFormatError as exc:
            assert "\n" not in str(exc)
            assert INTERNAL_ERROR_MARK not in str(exc), str(exc)
            assert exc.__cause__ is None, repr(exc.__cause__)
        else:
            assert isinstance(rec, Recording)


@pytest.mark.parametrize("fmt", FORMATS)
@_SETTINGS
@given(data=st.data())
def test_fuzz_truncations(samples: dict[str, bytes], fmt: str, data: st.DataObject) -> None:
    base = samples[fmt]
    cut = data.draw(st.integers(0, len(base)))
    _check(base[:cut])


@pytest.mark.parametrize("fmt", FORMATS)
@_SETTINGS
@given(data=st.data())
def test_fuzz_byte_flips(samples: dict[str, bytes], fmt: str, data: st.DataObject) -> None:
    buf = bytearray(samples[fmt])
    flips = data.draw(
        st.lists(
            st.tuples(st.integers(0, len(buf) - 1), st.integers(0, 255)), min_size=1, max_size=4
        )
    )
    for pos, value in flips:
        buf[pos] = value
    _check(bytes(buf))


@pytest.mark.parametrize("fmt", FORMATS)
@_SETTINGS
@given(data=st.data())
def test_fuzz_token_replacements(samples: dict[str, bytes], fmt: str, data: st.DataObject) -> None:
    base = samples[fmt]
    spans = [m.span() for m in re.finditer(rb"[^\s;,:\[\]{}]+", base)]
    edits = data.draw(
        st.lists(
            st.tuples(st.integers(0, len(spans) - 1), st.sampled_from(_TOKENS)),
            min_size=1,
            max_size=3,
            unique_by=lambda e: e[0],
        )
    )
    out = bytearray(base)
    for k, token in sorted(edits, key=lambda e: -spans[e[0]][0]):
        a, b = spans[k]
        out[a:b] = token.encode()
    _check(bytes(out))


# --------------------------------------------------- review fixes: time stamps, numbers, messages
def _kinectron_with(samples: dict[str, bytes], **stamps: float) -> bytes:
    """The Kinectron sample (stamps 11, 45, 45 ms) with ``r<k>=stamp`` replacing record k's."""
    records = json.loads(samples["kinectron"])
    for key, value in stamps.items():
        records[int(key[1:])]["record_timestamp"] = value
    return json.dumps(records).encode()


@pytest.mark.parametrize(
    ("stamps", "fragment"),
    [
        ({"r1": 1e300, "r2": 1e300}, "time stamp is 1e+300 ms, beyond 1e+10 s"),
        ({"r1": 3.6e9, "r2": 3.6e9}, "spans 1000 h"),
        ({"r1": 11.000001, "r2": 11.000001}, "time stamps too close (11 ms then 11.000001 ms"),
    ],
)
def test_kinectron_absurd_time_stamps_are_refused(
    samples: dict[str, bytes], stamps: dict[str, float], fragment: str
) -> None:
    err = _fails(_kinectron_with(samples, **stamps))
    assert err.field == "[1].record_timestamp" and fragment in err.reason, err


def test_k4abt_absurd_time_stamps_are_refused(samples: dict[str, bytes]) -> None:
    doc = json.loads(samples["k4abt_json"])  # stamps 0, 33333, 66666 µs
    doc["frames"][2]["timestamp_usec"] = 10**12
    err = _fails(json.dumps(doc))
    assert err.field == "frames[2].timestamp_usec" and "spans 277.8 h" in err.reason
    assert "33333 µs then 1e+12 µs" in err.reason  # µs as in the file, not seconds
    doc["frames"][2]["timestamp_usec"] = 33333.5
    err = _fails(json.dumps(doc))
    assert "too close" in err.reason and "33333 µs then 33333.5 µs" in err.reason
    text = samples["k4abt_csv"].decode().replace("\r\n", "\n")  # stamps 100, 100, 33433 µs
    lines = text.split("\n")
    err = _fails(_replace_line(text, 4, lines[3].replace("33433;", "100.5;", 1)))
    assert err.line == 4 and err.field == "timestamp" and "too close" in err.reason
    err = _fails(_replace_line(text, 4, lines[3].replace("33433;", "1e12;", 1)))
    assert err.line == 4 and "spans" in err.reason


def test_bvh_and_ntu_time_limits(samples: dict[str, bytes]) -> None:
    text = samples["bvh"].decode()
    err = _fails(text.replace("Frame Time: 0.033333", "Frame Time: 1e-9"))
    assert "Frame Time" in err.reason and "0.001" in err.reason
    err = _fails(text.replace("Frames: 3", "Frames: 9000000").replace("0.033333", "0.1"))
    assert "Frames: 9000000" in err.reason and "24 h" in err.reason
    err = _fails(_replace_line(samples["ntu"].decode(), 1, "3000000"))
    assert err.line == 1 and "at most 24 h" in err.reason


def test_body_frames_are_bounded(samples: dict[str, bytes], monkeypatch) -> None:
    import studio.skeleton.readers._common as common

    monkeypatch.setattr(common, "MAX_BODY_FRAMES", 3)
    err = _fails(samples["kinectron"])  # 2 bodies x 2 frames
    assert isinstance(err, RecordingTooLargeError) and "2 bodies × 2 frames" in err.reason


def test_counts_and_numbers_are_plain_ascii(samples: dict[str, bytes]) -> None:
    ntu = samples["ntu"].decode()
    for token in ("１", "1_0", "+1", "٣"):
        err = _fails(_replace_line(ntu, 2, token))
        assert err.line == 2 and "a whole number" in err.reason, token
    joint = ntu.split("\n")[4].split()
    err = _fails(_replace_line(ntu, 5, " ".join(["1_0", *joint[1:]])))
    assert err.line == 5 and err.field == "x" and "'1_0'" in err.reason
    err = _fails(_replace_line(ntu, 5, " ".join(["０.1", *joint[1:]])))
    assert err.line == 5 and err.field == "x"
    err = _fails(_replace_line(ntu, 3, "7 0 1 1 1 1 0 -0.1_5 0.1 2"))
    assert err.line == 3 and err.field == "leanX"
    csv = samples["k4abt_csv"].decode().replace("\r\n", "\n")
    row = csv.split("\n")[1].split(";")
    err = _fails(_replace_line(csv, 2, ";".join([*row[:3], "1_000", *row[4:]])))
    assert err.line == 2 and err.field == "PELVIS (x)" and "'1_000'" in err.reason
    bvh = samples["bvh"].decode()
    err = _fails(bvh.replace("1.0 90.0 2.0", "1.0 9_0.0 2.0", 1))
    assert err.field == "Hips Yposition" and "'9_0.0'" in err.reason
    err = _fails(bvh.replace("OFFSET 0 90 0", "OFFSET 0 9_0 0", 1))
    assert "OFFSET value" in err.reason


def test_k4abt_num_bodies_must_match(samples: dict[str, bytes]) -> None:
    doc = json.loads(samples["k4abt_json"])
    doc["frames"][1]["num_bodies"] = 3
    err = _fails(json.dumps(doc))
    assert err.field == "frames[1].num_bodies" and "3 but the frame lists 0" in err.reason
    doc["frames"][1]["num_bodies"] = "0"
    assert _fails(json.dumps(doc)).field == "frames[1].num_bodies"
    del doc["frames"][1]["num_bodies"]  # absent is fine
    assert parse_recording(json.dumps(doc).encode()).n_frames == 3


def test_messages_show_plain_numbers(samples: dict[str, bytes]) -> None:
    ntu = samples["ntu"].decode()
    joint = ntu.split("\n")[4].split()
    csv = samples["k4abt_csv"].decode().replace("\r\n", "\n")
    row = csv.split("\n")[1].split(";")
    doc = json.loads(samples["k4abt_json"])
    doc["frames"][2]["timestamp_usec"] = 33333
    bvh = samples["bvh"].decode()
    cases = {
        "(45 ms then 1 ms)": _kinectron_with(samples, r1=45, r2=1),
        "x = 1e+300 m": _replace_line(ntu, 5, " ".join(["1e300", *joint[1:]])),
        "trackingState is 2.5": _replace_line(ntu, 5, " ".join([*joint[:11], "2.5"])),
        "confidence 5;": _replace_line(csv, 2, ";".join([*row[:2], "5", *row[3:]])),
        "body index, got 1.5": _replace_line(csv, 2, ";".join([row[0], "1.5", *row[2:]])),
        "x = nan mm": _replace_line(csv, 2, ";".join([*row[:3], "nan", *row[4:]])),
        "(100 µs then 99 µs)": _replace_line(csv, 4, ";".join(["99", *row[1:]])),
        "(33333 µs then 33333 µs)": json.dumps(doc),
        "value 100000000 is not finite": bvh.replace("5.0 -3.0 10.0", "1e8 -3.0 10.0", 1),
    }
    for fragment, data in cases.items():
        text = str(_fails(data))
        assert "np." not in text and fragment in text, (fragment, text)
