"""Mangled recordings through the whole chain: read → clean → floor → ground track → segment.

Whatever the time stamps and coordinates, the only exceptions are :class:`StudioError` s (a
deliberate, one-line refusal), never a numpy error, a MemoryError or a crash, and nothing takes
long: absurd time stamps are refused before any array is sized by them.
"""

from __future__ import annotations

import json
import os
import resource
import time
from functools import cache

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from studio.errors import StudioError
from studio.skeleton.inspect import summarise
from studio.skeleton.readers import INTERNAL_ERROR_MARK, dumps_kinectron, dumps_ntu, parse_recording
from studio.skeleton.segment import analyse_recording
from studio.skeleton.synth import straight_line_path, synthesize

_SETTINGS = settings(
    max_examples=int(os.environ.get("ANALYSIS_FUZZ_EXAMPLES", "30")),
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)
#: Time stamps a corrupt file might hold (ms for Kinectron): absurd, huge, epoch, tiny steps.
_STAMPS = st.sampled_from(
    [1e300, 3.6e9, 1e7, 8.64e7, 1.7e12, -1e7, 0.0, 1e-6, 12.5, 33.3334, 2**53, 1e15, -0.0]
)
_COORDS = st.sampled_from([None, 0.0, 99.9, -99.9, 1e-300, 50.0, 2.0])


@cache
def _walk_bytes() -> dict[str, bytes]:
    rec, _ = synthesize(straight_line_path(), n_walks=1, seed=3)
    return {"kinectron": dumps_kinectron(rec), "ntu": dumps_ntu(rec)}


def _analyse(raw: bytes) -> None:
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    # 4 GiB of address space: an allocation sized by a corrupt time stamp fails here instead of
    # swapping the machine (the old code asked for 17 to 60 GiB).
    limit = 4 * 2**30 if hard == resource.RLIM_INFINITY else min(hard, 4 * 2**30)
    resource.setrlimit(resource.RLIMIT_AS, (limit, hard))
    t0 = time.perf_counter()
    try:
        rec = parse_recording(raw, name="take.json")
        summary = summarise(rec, analyse_recording(rec))
        json.dumps(summary, allow_nan=False)
    except StudioError as exc:
        text = str(exc)
        assert "\n" not in text and INTERNAL_ERROR_MARK not in text, text
    finally:
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))
    assert time.perf_counter() - t0 < 5.0


@_SETTINGS
@given(data=st.data())
def test_kinectron_with_mangled_stamps_and_coordinates(data: st.DataObject) -> None:
    records = json.loads(_walk_bytes()["kinectron"])
    n = len(records)
    for _ in range(data.draw(st.integers(1, 3))):
        k = data.draw(st.integers(0, n - 1))
        what = data.draw(st.sampled_from(["stamp", "last", "shift", "coord", "drop", "untrack"]))
        if what == "stamp":
            records[k]["record_timestamp"] = data.draw(_STAMPS)
        elif what == "last":
            records[-1]["record_timestamp"] = data.draw(_STAMPS)
        elif what == "shift":  # every stamp offset or scaled, as a wrong unit would
            scale = data.draw(st.sampled_from([1e-6, 1e-3, 1.0, 1e3, 1e6]))
            offset = data.draw(st.sampled_from([0.0, 1.7e12, 1e5]))
            for r in records:
                r["record_timestamp"] = r["record_timestamp"] * scale + offset
        elif what == "coord":
            j = data.draw(st.integers(0, 24))
            records[k]["joints"][j]["cameraX"] = data.draw(_COORDS)
        elif what == "drop":
            del records[k : k + data.draw(st.integers(1, n))]
            if not records:
                records = [{"record_timestamp": 0, "tracked": False}]
            n = len(records)
        else:
            records[k]["tracked"] = False
    _analyse(json.dumps(records).encode())


@_SETTINGS
@given(data=st.data())
def test_ntu_with_mangled_values(data: st.DataObject) -> None:
    lines = _walk_bytes()["ntu"].decode().split("\n")
    for _ in range(data.draw(st.integers(1, 4))):
        i = data.draw(st.integers(0, len(lines) - 1))
        tokens = lines[i].split()
        if not tokens:
            continue
        t = data.draw(st.integers(0, len(tokens) - 1))
        tokens[t] = data.draw(st.sampled_from(["0", "1e300", "99.99", "-99.99", "1", "2", "nan"]))
        lines[i] = " ".join(tokens)
    _analyse("\n".join(lines).encode())


@pytest.mark.parametrize("last_ms", [1e300, 3.6e9, 1e7])
def test_absurd_last_stamp_is_a_studio_error(last_ms: float) -> None:
    records = json.loads(_walk_bytes()["kinectron"])
    records[-1]["record_timestamp"] = last_ms
    with pytest.raises(StudioError):
        analyse_recording(parse_recording(json.dumps(records).encode(), name="take.json"))
