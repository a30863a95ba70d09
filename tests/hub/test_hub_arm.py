"""The hub on arm sessions (issue 9 §6, §7): learning, the learned and demos views, frames for
scrubbing, reproduction as a job, kinesthetic demonstrations and corrections, the UDP stream."""

from __future__ import annotations

import json
import socket
import struct
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from studio.errors import ConfigError
from studio.examples import example_path
from studio.hub import ConflictError, Hub, parse_stream_hosts
from studio.session import Session
from studio.sessionfile import session_to_bytes
from studio.skeleton.synth_arm import write_gestures


@pytest.fixture(scope="module")
def arm_file(tmp_path_factory: pytest.TempPathFactory) -> bytes:
    """An arm session of two synthetic takes of "right" and one of "up" (not learned)."""
    folder = tmp_path_factory.mktemp("gestures")
    paths = write_gestures(folder, takes=2, gestures=("right",))
    paths += write_gestures(folder / "up", takes=1, gestures=("up",))
    s = Session(name="arm", kind="arm")
    for p in paths:
        s.add_source(p.name, p.read_bytes())
    return bytes(session_to_bytes(s))


@pytest.fixture
def arm(hub: Hub, arm_file: bytes) -> str:
    return str(hub.import_session(arm_file, "arm.zip")["id"])


def _events(sub, kind: str, timeout: float = 60.0, **match):  # type: ignore[no-untyped-def]
    """The first event of ``kind`` (whose keys equal ``match``) on ``sub``."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        ev = sub.get(timeout=deadline - time.monotonic())
        if ev is not None and ev["type"] == kind and all(ev.get(k) == v for k, v in match.items()):
            return ev
    raise AssertionError(f"no {kind} event in {timeout} s")


def test_the_arm_example_opens_learned_and_reproduces(hub: Hub) -> None:
    # shipped with the repository: a missing file is a failure, not a skip
    assert example_path("arm_gestures").is_file(), "python -m studio.examples --out sessions"
    view = hub.create_session(example="arm_gestures")
    sid = view["id"]
    assert view["kind"] == "arm"
    assert view["learned"]["kind"] == "arm" and view["learned"]["stale"] is False
    assert view["learned"]["gestures"] == ["right", "forward", "up"]
    assert len(view["demos"]["demos"]) == 9 and view["demos"]["errors"] == {}
    assert hub.learn(sid).result(timeout=60) == hub.part(sid, "learned")  # nothing to learn
    job = hub.track(sid)
    assert hub.wait_job(job.id, timeout=60).status == "done", job.error
    assert hub.session(sid)["run"]["summary"]["within_limits"] is True


def test_arm_session_learns_and_shows_joint_trajectory_band_and_pca(hub: Hub, arm: str) -> None:
    view = hub.learn(arm).result(timeout=120)
    assert view["kind"] == "arm" and view["stale"] is False
    assert view["gesture"] == "right" and view["gestures"] == ["right", "up"]
    m = len(view["t"])
    assert m > 10
    for key in ("q", "mean", "band"):
        assert np.asarray(view[key]).shape == (m, 7), key
    assert np.all(np.asarray(view["band"]) >= 0)
    assert view["demos"] == ["right_1/0", "right_2/0"]
    assert view["n_components"] in (3, 4, 5) and len(view["rms_joint_error_rad"]) == 7
    pca = view["pca"]
    assert np.asarray(pca["components"]).shape == (2, 7) and len(pca["mean"]) == 7
    assert np.asarray(pca["path"]).shape == (m, 2)
    assert [np.asarray(d).shape[1] for d in pca["demos"]] == [2, 2]
    demos = hub.part(arm, "demos")
    assert [d["id"] for d in demos["demos"]] == ["right_1/0", "right_2/0", "up_1/0"]
    assert {d["origin"] for d in demos["demos"]} == {"vision"}
    # each demo's PCA points are its valid frames projected
    assert len(pca["demos"][0]) == demos["demos"][0]["valid"]
    assert hub.session(arm)["learned"]["kind"] == "arm"


def test_a_change_relearns_on_its_own_and_7d_has_no_pca(hub: Hub, arm: str) -> None:
    hub.learn(arm).result(timeout=120)
    with hub.subscribe(arm) as sub:
        hub.patch_params(arm, {"arm.pca": None, "arm.n_components": 3}).result(timeout=30)
        ev = _events(sub, "learned")
    learned = ev["learned"]
    assert learned["pca"] is None and learned["n_components"] == 3
    assert learned["pca_variance_kept"] == pytest.approx(1.0)
    hub.patch_params(arm, {"arm.gesture": "up"}).result(timeout=30)
    view = hub.learn(arm).result(timeout=120)
    assert view["gesture"] == "up" and view["demos"] == ["up_1/0"]


def test_selection_and_gestures_publish_the_demos(hub: Hub, arm: str) -> None:
    with hub.subscribe(arm) as sub:
        demos = hub.set_demos(arm, excluded=["right_2/0"]).result(timeout=30)
        assert [d["selected"] for d in demos["demos"]] == [True, False, True]
        assert _events(sub, "demos")["excluded"] == ["right_2/0"]
        hub.patch_params(arm, {"arm.groups": {"up_1": "right"}}).result(timeout=30)
        ev = _events(sub, "demos")
    assert [d["gesture"] for d in ev["demos"]] == ["right", "right", "right"]
    assert hub.learn(arm).result(timeout=120)["demos"] == ["right_1/0", "up_1/0"]
    with pytest.raises(ConfigError) as e:
        hub.set_demos(arm, boundaries={"right_1": [(0.0, 1.0)]}).result(timeout=30)
    assert e.value.field == "boundaries"


def test_arm_frames_give_every_frame_with_its_reason(hub: Hub, arm: str) -> None:
    frames = hub.arm_frames(arm, "right_1").result(timeout=60)
    n = frames["frames"]
    assert len(frames["t"]) == len(frames["reason"]) == len(frames["q"]) == n
    assert all(len(row) == 7 for row in frames["q"])
    demo = next(d for d in hub.part(arm, "demos")["demos"] if d["recording"] == "right_1")
    assert frames["valid"] == demo["valid"] == sum(1 for r in frames["reason"] if r == "")
    assert frames["valid"] < n  # the synthetic takes have artefacts
    json.dumps(frames, allow_nan=False)  # NaN went out as null


def test_reproduce_is_a_job_that_publishes_the_run(hub: Hub, arm: str) -> None:
    with hub.subscribe(arm) as sub:
        job = hub.track(arm)
        assert job.kind == "reproduce"
        hub.wait_job(job.id, timeout=120)
        assert job.status == "done", job.error
        run = _events(sub, "run")["run"]
    assert run["kind"] == "arm" and run["summary"]["within_limits"] is True
    k = run["samples"]
    assert k > 10 and len(run["t"]) == k
    assert np.asarray(run["q"]).shape == (k, 7) and np.asarray(run["ee"]).shape == (k, 3)
    assert job.result is not None and job.result["gesture"] == "right"
    assert hub.session(arm)["job"]["kind"] == "reproduce"


def test_add_kinesthetic_shows_in_demos_and_bad_shapes_are_refused(hub: Hub, arm: str) -> None:
    learned = hub.learn(arm).result(timeout=120)
    t, q = learned["t"], learned["q"]
    with pytest.raises(ConfigError) as e:
        hub.add_kinesthetic(arm, t, [row[:6] for row in q])
    assert e.value.field == "q"
    with pytest.raises(ConfigError) as e:
        hub.add_kinesthetic(arm, [0.0], [q[0]])
    assert e.value.field == "t"
    demo = hub.add_kinesthetic(arm, t, q).result(timeout=60)
    assert demo["origin"] == "kinesthetic" and demo["gesture"] == "right"
    assert demo["valid"] == len(t) and demo["id"] == f"{demo['recording']}/0"
    demos = hub.part(arm, "demos")["demos"]
    assert demos[-1]["id"] == demo["id"]
    # pooled for learning: the next learning uses it
    assert demo["id"] in hub.learn(arm).result(timeout=120)["demos"]


def test_correct_adds_a_kinesthetic_demo_through_the_keyframe(hub: Hub, arm: str) -> None:
    learned = hub.learn(arm).result(timeout=120)
    t = np.asarray(learned["t"])
    q = np.asarray(learned["q"])
    k = len(t) // 2
    pose = q[k].copy()
    pose[0] += 0.1
    with pytest.raises(ConfigError) as e:
        hub.correct(arm, [(t[k], pose[:6])])
    assert e.value.field == "keyframes[0].q"
    with pytest.raises(ConfigError) as e:
        hub.correct(arm, [(t[-1] + 5.0, pose)]).result(timeout=60)
    assert e.value.field == "keyframes[0].t"
    demo = hub.correct(arm, [(float(t[k]), pose.tolist())], width_s=0.5).result(timeout=60)
    assert demo["origin"] == "kinesthetic" and demo["gesture"] == "right"
    got = np.asarray(demo["q"])
    assert got.shape == q.shape
    assert got[k, 0] == pytest.approx(pose[0], abs=0.02)  # moved to the pose there
    far = np.abs(np.asarray(demo["t"]) - t[k]) > 0.6
    np.testing.assert_allclose(got[far], q[far], atol=1e-9)  # untouched outside the window


def test_arm_operations_refuse_a_mobile_session(hub: Hub) -> None:
    sid = hub.create_session()["id"]  # a mobile session with a floor-path table
    rid = hub.add_recording(sid, "path.csv", b"x,y\n0,0\n1,0\n2,0.5\n").result(timeout=60)
    rid = rid["recording"]["id"]
    job = hub.track(sid)
    assert job.kind == "track"  # the mobile run is unchanged
    hub.cancel_job(job.id)
    with pytest.raises(ConflictError):
        hub.start_stream(sid)
    with pytest.raises(ConflictError):
        hub.add_kinesthetic(sid, [0.0, 1.0], [[0.0] * 7] * 2).result(timeout=60)
    with pytest.raises(ConflictError):
        hub.correct(sid, [(0.0, [0.0] * 7)]).result(timeout=60)
    with pytest.raises(ConflictError):
        hub.arm_frames(sid, rid).result(timeout=60)


# -- the UDP stream ------------------------------------------------------------------------------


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
    """A UDP socket on 127.0.0.1 that keeps (arrival time, datagram) on a thread."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        # The kernel's arrival time of each datagram: what the receiving thread's own clock
        # would add (its turn at the interpreter, in a process that also serves) is left out.
        if sys.platform == "linux":
            self.sock.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.2)
        self.port = self.sock.getsockname()[1]
        self.got: list[tuple[float, dict]] = []  # type: ignore[type-arg]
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
        time.sleep(0.2)  # what is in flight
        self.done.set()
        self.thread.join()
        self.sock.close()


@pytest.fixture
def receiver():  # type: ignore[no-untyped-def]
    r = Receiver()
    yield r
    if not r.done.is_set():
        r.close()


def test_stream_is_received_in_order_at_its_rate(hub: Hub, arm: str, receiver: Receiver) -> None:
    hub.learn(arm).result(timeout=120)
    with hub.subscribe(arm) as sub:
        job = hub.start_stream(arm, port=receiver.port, rate_hz=200, duration_s=0.3)
        assert job.kind == "stream"
        hub.wait_job(job.id, timeout=30)
        events = []
        while (ev := sub.get(timeout=0.5)) is not None:
            events.append(ev)
    receiver.close()
    assert job.status == "done", job.error
    n = round(0.3 * 200) + 1
    got = [m for _, m in receiver.got]
    assert [m["seq"] for m in got] == list(range(n))
    assert job.result is not None and job.result["sent"] == n and job.step == n
    assert got[0]["names"] == [f"right_j{i}" for i in range(7)] and got[0]["valid"] is True
    assert all(len(m["q"]) == 7 for m in got)
    assert [m["t"] for m in got] == pytest.approx([k / 200 for k in range(n)])
    assert stream_rate([a for a, _ in receiver.got]) == pytest.approx(200, rel=0.02)
    assert job.result["achieved_hz"] == pytest.approx(200, rel=0.02)
    progress = [e for e in events if e["type"] == "stream"]
    assert 1 <= len(progress) <= 0.3 * 10 + 2  # at most ~10 a second
    assert progress[-1]["sent"] == n and progress[-1]["job"] == job.id
    final = [e for e in events if e["type"] == "job" and e["job"]["id"] == job.id][-1]
    assert final["job"]["status"] == "done" and final["job"]["result"]["sent"] == n
    assert hub.session(arm)["stream"]["status"] == "done"


def test_stream_stops_on_cancel_and_one_runs_at_a_time(
    hub: Hub, arm: str, receiver: Receiver
) -> None:
    job = hub.start_stream(arm, port=receiver.port, rate_hz=200, duration_s=60)
    deadline = time.monotonic() + 60
    while len(receiver.got) < 5 and time.monotonic() < deadline:
        time.sleep(0.02)
    with pytest.raises(ConflictError) as e:
        hub.start_stream(arm, port=receiver.port)
    assert e.value.field == "stream"
    stopped = hub.stop_stream(arm)
    assert stopped is job and job.status == "cancelled"
    assert job.result is not None and job.result["stopped"] is True
    receiver.close()
    assert 5 <= len(receiver.got) == job.result["sent"] < job.total
    with pytest.raises(ConflictError):
        hub.stop_stream(arm)  # none runs now
    # another may start now
    again = hub.start_stream(arm, port=receiver.port, rate_hz=200, duration_s=0.05)
    hub.wait_job(again.id, timeout=30)
    assert again.status == "done"


def test_stream_goes_to_loopback_only_unless_allowed(
    hub: Hub, arm: str, store: Path, tmp_path: Path
) -> None:
    for host in ("192.0.2.7", "example.com", "0.0.0.0"):
        with pytest.raises(ConfigError) as e:
            hub.start_stream(arm, host=host, port=9000)
        assert e.value.field == "host"
    for bad in ({"port": 0}, {"rate_hz": 0.5}, {"rate_hz": 2000}, {"duration_s": 3601}):
        with pytest.raises(ConfigError) as e:
            hub.start_stream(arm, **bad)  # type: ignore[arg-type]
        assert e.value.field == next(iter(bad))
    assert hub._check_stream_host("localhost", 9) == "localhost"
    assert hub._check_stream_host("[::1]", 9) == "::1"
    assert parse_stream_hosts(["192.0.2.7:9000", "robot.local", "[fe80::1]:7"]) == (
        ("192.0.2.7", 9000), ("robot.local", None), ("fe80::1", 7),
    )  # fmt: skip
    with pytest.raises(ConfigError):
        parse_stream_hosts(["host:99999"])
    other = Hub(tmp_path / "other", stream_hosts=["192.0.2.7:9000"])
    try:
        assert other._check_stream_host("192.0.2.7", 9000) == "192.0.2.7"
        with pytest.raises(ConfigError):
            other._check_stream_host("192.0.2.7", 9001)  # that host's other ports: no
    finally:
        other.close()
