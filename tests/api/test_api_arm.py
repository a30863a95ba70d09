"""The REST API on arm sessions (issue 9 §7): learn, frames, reproduce, kinesthetic
demonstrations and corrections, the UDP stream with its bounds, and the refusals."""

from __future__ import annotations

import json
import socket
import struct
import sys
import threading
import time
from collections.abc import Iterator
from typing import Any

import httpx
import numpy as np
import pytest
from fastapi.testclient import TestClient

from studio.examples import example_names, example_path
from studio.pipeline.arm import joint_table_bytes
from studio.session import Session
from studio.sessionfile import session_from_bytes, session_to_bytes
from studio.skeleton.synth_arm import write_gestures


@pytest.fixture(scope="module")
def arm_file(tmp_path_factory: pytest.TempPathFactory) -> bytes:
    """Two synthetic takes of the "right" gesture as an arm session file (not learned)."""
    paths = write_gestures(tmp_path_factory.mktemp("gestures"), takes=2, gestures=("right",))
    s = Session(name="arm", kind="arm")
    for p in paths:
        s.add_source(p.name, p.read_bytes())
    return bytes(session_to_bytes(s))


def new_arm(api: httpx.Client | TestClient, arm_file: bytes) -> str:
    """An arm session: the shipped example when it is there, else the synthetic file."""
    if "arm_gestures" in example_names() and example_path("arm_gestures").is_file():
        r = api.post("/api/sessions", json={"example": "arm_gestures"})
    else:
        r = api.post("/api/sessions/import", files={"file": ("arm.zip", arm_file)})
    assert r.status_code == 201, r.text
    assert r.json()["kind"] == "arm"
    return str(r.json()["id"])


def follow(api: httpx.Client | TestClient, job_id: str, timeout: float = 60.0) -> dict[str, Any]:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        job = api.get(f"/api/jobs/{job_id}").json()
        if job["status"] not in ("queued", "running"):
            return job  # type: ignore[no-any-return]
        time.sleep(0.05)
    raise AssertionError(f"job {job_id} did not end")


#: Linux's SO_TIMESTAMPNS (Python 3.11 does not name it): the kernel's receive time.
SO_TIMESTAMPNS = getattr(socket, "SO_TIMESTAMPNS", 35)


def _kernel_time(ancillary: list[tuple[int, int, bytes]]) -> float:
    """SO_TIMESTAMPNS's struct timespec (s, ns) of a datagram in seconds (wall clock), or
    this thread's clock where the kernel gave none."""
    for level, kind, data in ancillary:
        if level == socket.SOL_SOCKET and kind == SO_TIMESTAMPNS:
            sec, nsec = struct.unpack("qq", data[:16])
            return sec + 1e-9 * nsec
    return time.time()


def stream_rate(arrivals: list[float]) -> float:
    """Datagrams per second: the inverse slope of the least-squares line of arrival time over
    the sample's number (every datagram counts, so one late datagram barely moves it)."""
    slope = np.polyfit(np.arange(len(arrivals)), np.asarray(arrivals) - arrivals[0], 1)[0]
    return float(1.0 / slope)


class Receiver:
    """Datagrams arriving on a UDP socket of 127.0.0.1, with their arrival times."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        # The kernel's arrival time of each datagram: what the receiving thread's own clock
        # would add (its turn at the interpreter, in a process that also serves) is left out.
        if sys.platform == "linux":
            self.sock.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.2)
        self.port = self.sock.getsockname()[1]
        self.got: list[tuple[float, dict[str, Any]]] = []
        self.done = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        while not self.done.is_set():
            try:
                data, anc, _, _ = self.sock.recvmsg(65536, 256)
            except TimeoutError:
                continue
            self.got.append((_kernel_time(anc), json.loads(data)))

    def close(self) -> None:
        if not self.done.is_set():
            time.sleep(0.2)
            self.done.set()
            self.thread.join()
            self.sock.close()


@pytest.fixture
def receiver() -> Iterator[Receiver]:
    r = Receiver()
    yield r
    r.close()


def test_arm_session_through_the_api(client: TestClient, arm_file: bytes, error_of: Any) -> None:
    sid = new_arm(client, arm_file)
    base = f"/api/sessions/{sid}"
    learned = client.post(f"{base}/learn")
    assert learned.status_code == 200, learned.text
    lv = learned.json()
    m = len(lv["t"])
    assert lv["kind"] == "arm" and np.asarray(lv["band"]).shape == (m, 7)
    assert np.asarray(lv["pca"]["components"]).shape == (2, 7)
    snap = client.get(base).json()
    assert snap["learned"]["kind"] == "arm" and snap["stream"] is None
    rid = snap["recordings"][0]["id"]
    assert all(d["origin"] == "vision" for d in snap["demos"]["demos"])

    frames = client.get(f"{base}/recordings/{rid}/arm")
    assert frames.status_code == 200, frames.text
    fv = frames.json()
    assert len(fv["q"]) == len(fv["t"]) == len(fv["reason"]) == fv["frames"]
    error_of(client.get(f"{base}/recordings/nope/arm"), 404, "not_found")

    # a kinesthetic demonstration: bounds and shapes, then one that is added
    t, q = lv["t"], lv["q"]
    err = error_of(client.post(f"{base}/arm/kinesthetic", json={"t": t, "q": q[:-1]}), 422)
    assert err["field"] == "q"
    err = error_of(
        client.post(f"{base}/arm/kinesthetic", json={"t": t, "q": [r[:6] for r in q]}), 422
    )
    assert err["field"].startswith("q")
    nan = b'{"t": [0.0, NaN], "q": [[0,0,0,0,0,0,0],[0,0,0,0,0,0,0]]}'
    err = error_of(
        client.post(
            f"{base}/arm/kinesthetic", content=nan, headers={"content-type": "application/json"}
        ),
        422,
    )
    assert err["field"].startswith("t")
    outside = [[9.0, *r[1:]] for r in q]  # right_j0 past its limit
    err = error_of(client.post(f"{base}/arm/kinesthetic", json={"t": t, "q": outside}), 422)
    added = client.post(f"{base}/arm/kinesthetic", json={"t": t, "q": q, "gesture": None})
    assert added.status_code == 201, added.text
    kin = added.json()
    assert kin["origin"] == "kinesthetic" and kin["valid"] == len(t)

    # a correction through one keyframe
    k = m // 2
    pose = [q[k][0] + 0.1, *q[k][1:]]
    body = {"keyframes": [{"t": t[k], "q": pose}], "width_s": 0.5}
    corrected = client.post(f"{base}/arm/correct", json=body)
    assert corrected.status_code == 201, corrected.text
    assert corrected.json()["origin"] == "kinesthetic"
    error_of(client.post(f"{base}/arm/correct", json={"keyframes": []}), 422)
    err = error_of(
        client.post(f"{base}/arm/correct", json={"keyframes": [{"t": t[k], "q": pose}],
                                                 "width_s": 0}), 422)  # fmt: skip
    assert err["field"] == "width_s"
    # a joints table uploaded as a file is a kinesthetic demonstration too; a floor path is not
    table = joint_table_bytes(np.asarray(t), np.asarray(q))
    up = client.post(f"{base}/recordings", files={"file": ("right_k9.csv", table)})
    assert up.status_code == 201, up.text
    assert up.json()["recording"]["kind"] == "joints"
    floor = ("path.csv", b"x,y\n0,0\n1,0\n2,0.5\n")
    error_of(client.post(f"{base}/recordings", files={"file": floor}), 422, "unreadable_file")
    demos = client.get(f"{base}/demos").json()["demos"]
    assert [d["origin"] for d in demos][-3:] == ["kinesthetic"] * 3
    assert demos[-1]["gesture"] == "right"

    # reproduce: a job
    job = client.post(f"{base}/run")
    assert job.status_code == 202 and job.json()["kind"] == "reproduce"
    done = follow(client, job.json()["id"])
    assert done["status"] == "done", done
    assert done["result"]["within_limits"] is True
    run = client.get(base).json()["run"]
    assert run["kind"] == "arm" and np.asarray(run["q"]).shape == (run["samples"], 7)

    # the download keeps the kinesthetic demonstrations
    f = client.get(f"{base}/file")
    assert f.status_code == 200
    back = session_from_bytes(f.content, "arm.zip")
    assert back.kind == "arm" and [s.kind for s in back.sources].count("joints") == 3


def test_stream_bounds_and_refusals(client: TestClient, arm_file: bytes, error_of: Any) -> None:
    sid = new_arm(client, arm_file)
    url = f"/api/sessions/{sid}/stream"
    for body, field in (
        ({"host": "192.0.2.7"}, "host"),
        ({"port": 0}, "port"),
        ({"port": 65536}, "port"),
        ({"rate_hz": 0.5}, "rate_hz"),
        ({"rate_hz": 1001}, "rate_hz"),
        ({"duration_s": 3601}, "duration_s"),
        ({"source": "camera"}, "source"),
        ({"extra": 1}, "extra"),
    ):
        assert error_of(client.post(url, json=body), 422)["field"] == field, body
    error_of(client.delete(url), 409, "conflict")  # nothing streams
    # a mobile session (an empty one, with a floor-path table) has none of it
    mobile = client.post("/api/sessions", json={}).json()["id"]
    table = ("path.csv", b"x,y\n0,0\n1,0\n2,0.5\n")
    rid = client.post(f"/api/sessions/{mobile}/recordings", files={"file": table}).json()
    rid = rid["recording"]["id"]
    error_of(client.post(f"/api/sessions/{mobile}/stream", json={}), 409, "conflict")
    kin = {"t": [0.0, 1.0], "q": [[0.0] * 7] * 2}
    error_of(client.post(f"/api/sessions/{mobile}/arm/kinesthetic", json=kin), 409, "conflict")
    corr = {"keyframes": [{"t": 0.0, "q": [0.0] * 7}]}
    error_of(client.post(f"/api/sessions/{mobile}/arm/correct", json=corr), 409, "conflict")
    error_of(client.get(f"/api/sessions/{mobile}/recordings/{rid}/arm"), 409, "conflict")
    job = client.post(f"/api/sessions/{mobile}/run")  # a mobile session's run: a track job
    assert job.status_code == 202 and job.json()["kind"] == "track"
    client.delete(f"/api/jobs/{job.json()['id']}")
    error_of(client.post("/api/sessions/nope/stream", json={}), 404, "not_found")


def test_openapi_documents_the_arm_routes_and_bounds(client: TestClient) -> None:
    spec = client.get("/openapi.json").json()
    paths = spec["paths"]
    for path, method in (
        ("/api/sessions/{session_id}/run", "post"),
        ("/api/sessions/{session_id}/recordings/{recording_id}/arm", "get"),
        ("/api/sessions/{session_id}/arm/kinesthetic", "post"),
        ("/api/sessions/{session_id}/arm/correct", "post"),
        ("/api/sessions/{session_id}/stream", "post"),
        ("/api/sessions/{session_id}/stream", "delete"),
    ):
        op = paths[path][method]
        assert op.get("description") and {"404", "409", "422"} <= set(op["responses"]), path
    schemas = spec["components"]["schemas"]
    stream = schemas["StreamRequest"]["properties"]
    assert (stream["rate_hz"]["minimum"], stream["rate_hz"]["maximum"]) == (1.0, 1000.0)
    assert (stream["port"]["minimum"], stream["port"]["maximum"]) == (1, 65535)
    duration = next(x for x in stream["duration_s"]["anyOf"] if x.get("type") == "number")
    assert duration["maximum"] == 3600.0
    kin = schemas["KinestheticRequest"]["properties"]
    assert kin["t"]["maxItems"] == kin["q"]["maxItems"] == 100_000
    assert kin["q"]["items"]["minItems"] == kin["q"]["items"]["maxItems"] == 7


def test_stream_over_a_real_server(
    http: httpx.Client, arm_file: bytes, receiver: Receiver, error_of: Any
) -> None:
    sid = new_arm(http, arm_file)
    url = f"/api/sessions/{sid}/stream"
    assert http.post(f"/api/sessions/{sid}/learn").status_code == 200
    r = http.post(url, json={"port": receiver.port, "rate_hz": 200, "duration_s": 0.3})
    assert r.status_code == 202, r.text
    assert r.headers["location"] == f"/api/jobs/{r.json()['id']}"
    job = follow(http, r.json()["id"])
    receiver.close()
    assert job["status"] == "done" and job["kind"] == "stream", job
    seqs = [m["seq"] for _, m in receiver.got]
    assert seqs == list(range(61)) and job["result"]["sent"] == 61
    assert stream_rate([a for a, _ in receiver.got]) == pytest.approx(200, rel=0.02)
    # a long one: a second is refused, DELETE stops it
    long = http.post(url, json={"port": receiver.port, "rate_hz": 100, "duration_s": 60})
    assert long.status_code == 202
    error_of(http.post(url, json={"port": receiver.port}), 409, "conflict")
    stopped = http.delete(url)
    assert stopped.status_code == 200 and stopped.json()["status"] == "cancelled"
    assert stopped.json()["result"]["stopped"] is True
    assert http.get(f"/api/sessions/{sid}").json()["stream"]["status"] == "cancelled"
