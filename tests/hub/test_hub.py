"""The hub: store, ids, workers (latest wins, PATCH while running), events, saving."""

from __future__ import annotations

import asyncio
import gzip
import io
import threading
import time
import zipfile
import zlib
from pathlib import Path
from typing import Any

import pytest

from studio import sessionfile
from studio.errors import ConfigError, DataError, InputFileError, RunCancelled
from studio.hub import (
    ConflictError,
    Hub,
    NotFoundError,
    Subscription,
    UnsupportedFormatError,
    UploadTooLargeError,
)
from studio.session import Session

REAL = Path(__file__).resolve().parents[2] / "sessions" / "real"

#: run summary keys that depend on wall-clock time, not on the inputs
TIMING_KEYS = {"step_us_median", "step_us_p99", "solve_us_median", "realtime_factor"}


def until(sub: Subscription, kind: str, timeout: float = 30.0, **match: Any) -> dict[str, Any]:
    """The next event of ``kind`` (whose fields equal ``match``), skipping the others."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        ev = sub.get(timeout=max(0.0, deadline - time.monotonic()))
        if ev is None:
            break
        if ev["type"] == kind and all(ev.get(k) == v for k, v in match.items()):
            return ev
    raise AssertionError(f"no {kind} event {match} within {timeout} s")


def gated(hub: Hub, sid: str) -> threading.Event:
    """Block the session's worker until the returned event is set."""
    gate, started = threading.Event(), threading.Event()

    def hold(_: object) -> None:
        started.set()
        gate.wait(30)

    hub.call(sid, hold)
    assert started.wait(10)
    return gate


# -- the store and ids ---------------------------------------------------------------------------


def test_create_list_get_delete_and_one_file_per_session(hub: Hub, store: Path) -> None:
    empty = hub.create_session(name="mine")
    ex = hub.create_session(example="c_shape")
    assert empty["name"] == "mine" and empty["recordings"] == [] and empty["learned"] is None
    assert ex["name"] == "c_shape" and len(ex["demos"]["demos"]) == 5
    assert ex["learned"] is not None and not ex["learned"]["stale"]
    ids = {s["id"] for s in hub.list_sessions()}
    assert ids == {empty["id"], ex["id"]}
    assert hub.flush(10)
    assert sorted(p.name for p in store.iterdir()) == sorted(f"{i}.zip" for i in ids)
    hub.delete_session(empty["id"])
    assert [p.name for p in store.iterdir()] == [f"{ex['id']}.zip"]
    with pytest.raises(NotFoundError):
        hub.session(empty["id"])
    with pytest.raises(ConfigError, match="example"):
        hub.create_session(example="../default/c_shape")


BAD_IDS = ["../x", "..", "%2e%2e", "/etc/passwd", "a/b", "a\\b", "a\x00b", "", ".hidden", "x" * 65]


@pytest.mark.parametrize("bad", BAD_IDS)
def test_ids_from_outside_never_reach_the_file_system(hub: Hub, store: Path, bad: str) -> None:
    sid = hub.create_session()["id"]
    assert hub.flush(10)
    before = sorted(store.parent.rglob("*"))
    for call in (
        lambda: hub.session(bad),
        lambda: hub.session_file(bad),
        lambda: hub.delete_session(bad),
        lambda: hub.patch_params(bad, {}),
        lambda: hub.subscribe(bad),
        lambda: hub.job(bad),
        lambda: hub.remove_recording(sid, bad),
    ):
        with pytest.raises(NotFoundError):
            call()
    assert hub.flush(10)
    assert sorted(store.parent.rglob("*")) == before


def test_a_stored_file_with_an_unsafe_name_is_not_a_session(hub: Hub, store: Path) -> None:
    (store / "..zip").write_bytes(b"x")
    (store / "a b.zip").write_bytes(b"x")
    assert hub.list_sessions() == []


def test_a_session_reopens_from_the_store_as_it_was(store: Path) -> None:
    with Hub(store, save_delay_s=0.0) as h1:
        sid = h1.create_session(example="c_shape")["id"]
        h1.patch_params(sid, {"skill.n_components": 3}).result(30)
        h1.learn(sid).result(30)
        h1.wait_job(h1.track(sid).id, 60)
        before = h1.session(sid)
    with Hub(store) as h2:
        listed = h2.list_sessions()
        assert [(s["id"], s["open"]) for s in listed] == [(sid, False)]
        after = h2.session(sid)
    for key in ("params", "recordings", "demos", "learned", "run", "name", "created"):
        assert after[key] == before[key], key
    assert after["learned"]["skill"]["n_components"] == 3


# -- events --------------------------------------------------------------------------------------


def test_a_subscriber_gets_the_snapshot_then_every_change_in_order(hub: Hub, c_shape: str) -> None:
    with hub.subscribe(c_shape) as sub:
        first = sub.get(5)
        assert first is not None and first["type"] == "snapshot"
        assert first["state"]["id"] == c_shape
        hub.patch_params(c_shape, {"skill.n_components": 2}).result(30)
        params = until(sub, "params")
        assert params["changed"] == ["skill.n_components"]
        assert params["params"]["skill"]["n_components"] == 2
        learned = until(sub, "learned")  # automatic learning after the change
        assert learned["learned"]["skill"]["n_components"] == 2
        assert first["seq"] < params["seq"] < learned["seq"]
        assert hub.session(c_shape)["learned"] == learned["learned"]


def test_a_slow_subscriber_loses_the_oldest_and_reads_a_lagged_marker(
    hub: Hub, c_shape: str
) -> None:
    slow = hub.subscribe(c_shape, maxsize=3)
    for k in range(1, 7):
        # The worker never waits for the subscriber that reads nothing.
        hub.patch_params(c_shape, {"run.seed": k}).result(10)
    first = slow.get(1)
    assert first is not None and first["type"] == "lagged" and first["dropped"] > 0
    rest = [slow.get_nowait() for _ in range(3)]
    assert all(e is not None for e in rest) and slow.get_nowait() is None
    slow.close()


def test_events_reach_asyncio_without_blocking_the_loop(hub: Hub, c_shape: str) -> None:
    assert hub.flush(10)
    time.sleep(0.1)  # the creation's "saved" event has gone out

    async def follow() -> list[str]:
        sub = hub.subscribe(c_shape, snapshot=False)
        threading.Timer(0.05, lambda: hub.patch_params(c_shape, {"run.seed": 3})).start()
        ticks = 0

        async def tick() -> None:
            nonlocal ticks
            while True:
                await asyncio.sleep(0.01)
                ticks += 1

        ticker = asyncio.create_task(tick())
        ev = await sub.aget(timeout=10)
        ticker.cancel()
        sub.close()
        assert ticks > 0  # the loop ran while waiting
        assert await sub.aget(timeout=0.1) is None  # closed and drained
        return [ev["type"]] if ev else []

    assert asyncio.run(follow()) == ["params"]


# -- latest wins ---------------------------------------------------------------------------------


def test_learn_requests_coalesce(hub: Hub, c_shape: str) -> None:
    sub = hub.subscribe(c_shape, snapshot=False)
    gate = gated(hub, c_shape)
    hub.patch_params(c_shape, {"skill.n_components": 3})
    futures = [hub.learn(c_shape) for _ in range(4)]
    gate.set()
    results = [f.result(30) for f in futures]
    assert all(r == results[0] for r in results) and results[0]["skill"]["n_components"] == 3
    time.sleep(0.2)
    kinds = []
    while (ev := sub.get_nowait()) is not None:
        kinds.append(ev["type"])
    assert kinds.count("learned") == 1, kinds


def test_a_new_track_request_supersedes_the_running_one(hub: Hub, c_shape: str) -> None:
    sub = hub.subscribe(c_shape, snapshot=False)
    first = hub.track(c_shape)
    until(sub, "progress", job=first.id)
    second = hub.track(c_shape)
    assert first.wait(10) and first.status == "superseded"
    assert first.superseded_by == second.id and first.error["code"] == "superseded"
    assert second.wait(60) and second.status == "done"


def test_a_queued_track_job_is_superseded_before_it_starts(hub: Hub, c_shape: str) -> None:
    gate = gated(hub, c_shape)
    a, b = hub.track(c_shape), hub.track(c_shape)
    assert a.status == "superseded" and a.started is None and a.params is None
    gate.set()
    assert b.wait(60) and b.status == "done"


def test_a_patch_while_a_job_runs_supersedes_it_and_never_mixes_parameters(
    hub: Hub, c_shape: str
) -> None:
    old = hub.session(c_shape)["params"]
    sub = hub.subscribe(c_shape, snapshot=False)
    job = hub.track(c_shape)
    until(sub, "progress", job=job.id)
    new = hub.patch_params(c_shape, {"run.scenario": "nominal"}).result(10)
    # The change applied at once; the running job stopped and kept the parameters it ran with.
    assert job.wait(10) and job.status == "superseded"
    assert job.params is not None and job.params.model_dump(mode="json") == old
    assert new["run"]["scenario"] == "nominal" and hub.session(c_shape)["params"] == new
    assert hub.session(c_shape)["run"] is None  # a stopped run leaves no result
    again = hub.track(c_shape)
    assert again.wait(60) and again.status == "done"
    assert again.params is not None and again.params.model_dump(mode="json") == new
    assert again.result is not None and again.result["scenario"] == "nominal"
    assert hub.session(c_shape)["run"]["params"] == new


def test_a_patch_that_changes_nothing_does_not_stop_the_job(hub: Hub, c_shape: str) -> None:
    sub = hub.subscribe(c_shape, snapshot=False)
    job = hub.track(c_shape)
    until(sub, "progress", job=job.id)
    hub.patch_params(c_shape, {"run.scenario": hub.session(c_shape)["params"]["run"]["scenario"]})
    assert job.wait(60) and job.status == "done"


def test_a_change_supersedes_the_learning_running_for_the_old_parameters(
    hub: Hub, c_shape: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    import studio.learn

    real = studio.learn.fit_dmp_gmr
    started, go = threading.Event(), threading.Event()
    outcomes: list[str] = []

    def held(*args: Any, **kwargs: Any) -> Any:
        if args[1] != "auto":  # the preview at the K chosen last (one quick fit) passes
            return real(*args, **kwargs)
        # The first full fit waits until the next change has been submitted, so that the
        # change certainly arrives while this learning runs.
        if not outcomes:
            started.set()
            assert go.wait(30)
        try:
            skill = real(*args, **kwargs)
        except RunCancelled:
            outcomes.append("cancelled")
            raise
        outcomes.append(f"stiffness {kwargs['stiffness']:g}")
        return skill

    monkeypatch.setattr(studio.learn, "fit_dmp_gmr", held)
    sub = hub.subscribe(c_shape, snapshot=False)
    hub.patch_params(c_shape, {"skill.stiffness": 120.0}).result(30)  # auto-learning starts
    assert started.wait(30)
    second = hub.patch_params(c_shape, {"skill.stiffness": 130.0})
    go.set()
    second.result(60)
    learned = final_learned(sub)
    assert learned["params"]["skill"]["stiffness"] == 130.0
    assert outcomes == ["cancelled", "stiffness 130"]
    assert hub.session(c_shape)["learned"]["stale"] is False


def final_learned(sub: Subscription) -> dict[str, Any]:
    """The next learned view that is not a preview (``provisional``)."""
    while (learned := until(sub, "learned")["learned"])["provisional"]:
        pass
    return learned


def test_auto_k_shows_a_preview_at_the_k_chosen_last_then_the_result(
    hub: Hub, c_shape: str
) -> None:
    sub = hub.subscribe(c_shape, snapshot=False)
    before = hub.session(c_shape)["learned"]
    k0 = before["skill"]["n_components"]
    assert before["params"]["skill"]["n_components"] == "auto" and not before["provisional"]
    hub.patch_params(c_shape, {"skill.stiffness": 150.0}).result(30)
    preview = until(sub, "learned")["learned"]
    assert preview["provisional"] and not preview["stale"]
    assert preview["params"]["skill"]["stiffness"] == 150.0
    assert preview["skill"]["n_components"] == k0
    assert preview["skill"]["n_components_requested"] == "auto"
    assert preview["components"] is not None and len(preview["components"]["means"]) == k0
    assert preview["path"] != before["path"]
    asked = hub.learn(c_shape).result(30)  # a script asking gets the result, not the preview
    assert asked["provisional"] is False and asked["params"] == preview["params"]
    final = final_learned(sub)
    assert final["path"] == asked["path"]
    assert final["params"] == preview["params"] and not final["stale"]
    if final["skill"]["n_components"] == k0:  # the rule kept K: the preview was the result
        assert final["path"] == preview["path"]
    got = hub.session(c_shape)["learned"]
    assert got["provisional"] is False and got["path"] == final["path"]

    # A new goal keeps the skill (computed already): planning is quick, no preview.
    goal = [v + 0.2 for v in final["plan"]["goal_xy"]]
    hub.patch_params(c_shape, {"plan.goal_xy": goal}).result(30)
    moved = until(sub, "learned")["learned"]
    assert moved["provisional"] is False and moved["skill"] == final["skill"]
    # K set by hand: one fit, no preview.
    hub.patch_params(c_shape, {"skill.n_components": 3}).result(30)
    assert until(sub, "learned")["learned"]["provisional"] is False
    hub.patch_params(c_shape, {"skill.stiffness": 170.0}).result(30)
    only = until(sub, "learned")["learned"]
    assert only["provisional"] is False and only["params"]["skill"]["stiffness"] == 170.0


def test_a_refused_patch_raises_at_once_and_changes_nothing(hub: Hub, c_shape: str) -> None:
    before = hub.session(c_shape)
    with pytest.raises(ConfigError) as err:
        hub.patch_params(c_shape, {"skill.n_components": 3, "skill.stiffness": -1})
    assert err.value.field == "skill.stiffness"
    after = hub.session(c_shape)
    assert after["params"] == before["params"] and after["seq"] == before["seq"]


def test_jobs_cancel_queued_and_running(hub: Hub, c_shape: str) -> None:
    sub = hub.subscribe(c_shape, snapshot=False)
    running = hub.track(c_shape)
    until(sub, "progress", job=running.id)
    assert hub.cancel_job(running.id) is running
    assert running.wait(10) and running.status == "cancelled"
    gate = gated(hub, c_shape)
    queued = hub.track(c_shape)
    hub.cancel_job(queued.id)
    assert queued.status == "cancelled"
    gate.set()
    with pytest.raises(ConflictError):
        hub.cancel_job(queued.id)


def test_a_track_request_with_nothing_to_learn_from_is_refused_at_once(hub: Hub) -> None:
    sid = hub.create_session()["id"]
    with pytest.raises(DataError, match="no demonstration selected"):
        hub.track(sid)
    assert hub.session(sid)["job"] is None  # no job was made


def test_a_job_that_cannot_run_fails_with_the_reason(
    hub: Hub, c_shape: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    def fails(self: Session, **kw: Any) -> Any:
        raise DataError("the demonstrations are too short to learn from")
        yield  # a generator, like the real one

    monkeypatch.setattr(Session, "track_steps", fails)
    job = hub.track(c_shape)
    assert job.wait(30) and job.status == "failed"
    assert job.error is not None and job.error["code"] == "unusable_data"
    assert "demonstration" in job.error["message"]


def test_set_demos_selects_and_refuses_unknown_ids(hub: Hub, c_shape: str) -> None:
    demos = hub.set_demos(c_shape, selected=["c_shape/0", "c_shape/2"]).result(30)
    assert [d["id"] for d in demos["demos"] if d["selected"]] == ["c_shape/0", "c_shape/2"]
    before = hub.session(c_shape)["params"]
    with pytest.raises(ConfigError, match="selected"):
        hub.set_demos(c_shape, selected=["c_shape/0", "c_shape/9"]).result(30)
    with pytest.raises(ConfigError, match="boundaries"):
        hub.set_demos(c_shape, boundaries={"nope": [(0.0, 1.0)]}).result(30)
    assert hub.session(c_shape)["params"] == before
    learned = hub.learn(c_shape).result(30)
    assert learned["skill"]["demonstrations"] == ["c_shape/0", "c_shape/2"]


# -- uploads -------------------------------------------------------------------------------------


def test_uploads_of_every_kind(hub: Hub) -> None:
    sid = hub.create_session()["id"]
    k4abt = (REAL / "pymocapviewer_azure_kinect_positions.csv.gz").read_bytes()
    got = hub.add_recording(sid, "../../azure.csv.gz", k4abt).result(60)
    assert got["recording"]["kind"] == "recording" and got["recording"]["id"] == "azure"
    table = b"x,y\n" + b"".join(b"%f,%f\n" % (i / 10, (i / 10) ** 2) for i in range(30))
    got = hub.add_recording(sid, "walk.csv", gzip.compress(table)).result(30)
    assert got["recording"]["kind"] == "trajectory"
    assert [d["id"] for d in got["demos"]["demos"]] == ["walk/0"]
    with pytest.raises(UnsupportedFormatError):
        hub.add_recording(sid, "x.skeleton", b"\x00\x01\x02binary")
    with pytest.raises(InputFileError, match=r"line|expected"):
        hub.add_recording(sid, "bad.csv", b"x,y\n1,2\n3,oops\n").result(30)
    assert [r["id"] for r in hub.session(sid)["recordings"]] == ["azure", "walk"]
    hub.remove_recording(sid, "walk").result(30)
    assert [r["id"] for r in hub.session(sid)["recordings"]] == ["azure"]


def test_a_gzip_bomb_is_refused_without_inflating_it(store: Path) -> None:
    with Hub(store, max_upload_bytes=1 << 20, max_decompressed_bytes=8 << 20) as h:
        sid = h.create_session()["id"]
        comp = zlib.compressobj(9, zlib.DEFLATED, 31)
        bomb = comp.compress(b"1,2\n" * (16 << 18)) + comp.flush()  # 64 MiB of text
        assert len(bomb) < 1 << 20
        with pytest.raises(UploadTooLargeError, match="decompresses"):
            h.add_recording(sid, "bomb.csv.gz", bomb)
        with pytest.raises(UploadTooLargeError):
            h.add_recording(sid, "big.csv", b"0" * ((1 << 20) + 1))


# -- saving and export ---------------------------------------------------------------------------


def test_bursts_are_saved_once_and_the_last_state_is_on_disk(
    hub: Hub, c_shape: str, store: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    assert hub.flush(10)
    saves: list[int] = []
    real = sessionfile.save_session

    def counting(s: Any, path: Any) -> Any:
        saves.append(s.params.run.seed)
        return real(s, path)

    monkeypatch.setattr(sessionfile, "save_session", counting)
    hub._saver.delay = 0.5
    for seed in range(1, 11):
        hub.patch_params(c_shape, {"run.seed": seed}).result(10)
    assert hub.flush(10)
    assert 1 <= len(saves) < 10 and saves[-1] == 10
    on_disk = sessionfile.load_session(store / f"{c_shape}.zip")
    assert on_disk.params.run.seed == 10
    assert hub.session(c_shape)["saved"] is True
    assert not [p for p in store.iterdir() if sessionfile.is_temp_name(p.name)]


def test_the_file_and_the_export_hold_the_results(hub: Hub, c_shape: str) -> None:
    hub.wait_job(hub.track(c_shape).id, 60)
    view = hub.session(c_shape)
    s = sessionfile.session_from_bytes(hub.session_file(c_shape), "x.zip")
    assert s.learned is not None and s.run is not None
    assert s.learned.plan.path.tolist() == view["learned"]["path"]
    with zipfile.ZipFile(io.BytesIO(hub.export_csv(c_shape).result(60))) as zf:
        names = set(zf.namelist())
        assert {"demonstrations.csv", "learned_path.csv", "run.csv", "metrics.csv"} <= names
        path = zf.read("learned_path.csv").decode().splitlines()
        assert path[0].startswith("t,x,y,band_major_m") and len(path) == len(s.learned.plan.t) + 1
        demos = zf.read("demonstrations.csv").decode().splitlines()
        assert {line.split(",")[0] for line in demos[1:]} == {f"c_shape/{i}" for i in range(5)}
        assert len(zf.read("run.csv").decode().splitlines()) == len(s.run.series["t"]) + 1


def test_delete_ends_subscriptions_and_cancels_jobs(hub: Hub, c_shape: str) -> None:
    sub = hub.subscribe(c_shape, snapshot=False)
    job = hub.track(c_shape)
    until(sub, "progress", job=job.id)
    hub.delete_session(c_shape)
    assert job.status == "cancelled"
    until(sub, "deleted")
    assert sub.get(1) is None and sub.closed


def test_close_cancels_running_jobs_and_saves_what_is_pending(store: Path) -> None:
    h = Hub(store, save_delay_s=30.0)  # nothing is written before close
    sid = h.create_session(example="c_shape")["id"]
    h.patch_params(sid, {"skill.seed": 9}).result(30)
    sub = h.subscribe(sid, snapshot=False)
    job = h.track(sid)
    until(sub, "progress", job=job.id)
    t0 = time.monotonic()
    h.close()
    assert time.monotonic() - t0 < 10 and job.status == "cancelled"
    assert sub.closed
    assert sessionfile.load_session(store / f"{sid}.zip").params.skill.seed == 9


def test_a_failed_save_is_reported_and_tried_again(
    hub: Hub, store: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    sid = hub.create_session(name="first")["id"]
    assert hub.flush(10)
    sub = hub.subscribe(sid, snapshot=False)
    real = sessionfile.save_session
    failures = [OSError(28, "No space left on device")]

    def flaky(s: Any, path: Any) -> Any:
        if failures:
            raise failures.pop()
        return real(s, path)

    monkeypatch.setattr(sessionfile, "save_session", flaky)
    monkeypatch.setattr(type(hub._saver), "RETRY_S", 0.2)
    hub.rename(sid, "second").result(10)
    failed = until(sub, "save_failed")
    assert "No space left" in failed["error"]["message"]
    assert sessionfile.load_session(store / f"{sid}.zip").name == "first"  # intact
    until(sub, "saved", saved=True)
    assert sessionfile.load_session(store / f"{sid}.zip").name == "second"


def test_a_failing_preview_leaves_the_learning_whole(
    hub: Hub, c_shape: str, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    def broken(self: Session) -> None:
        raise RuntimeError("a bug in the preview")

    monkeypatch.setattr(Session, "preview_learn", broken)
    sub = hub.subscribe(c_shape, snapshot=False)
    hub.patch_params(c_shape, {"skill.stiffness": 140.0}).result(30)
    learned = until(sub, "learned")["learned"]
    assert learned["provisional"] is False and learned["params"]["skill"]["stiffness"] == 140.0
    assert "the preview failed" in caplog.text


def test_a_preview_is_not_left_in_the_state_when_the_learning_then_fails(
    hub: Hub, c_shape: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    import studio.learn

    real = studio.learn.fit_dmp_gmr

    def auto_fails(*args: Any, **kwargs: Any) -> Any:
        if args[1] == "auto":
            raise DataError("no K could be chosen")
        return real(*args, **kwargs)

    monkeypatch.setattr(studio.learn, "fit_dmp_gmr", auto_fails)
    sub = hub.subscribe(c_shape, snapshot=False)
    hub.patch_params(c_shape, {"skill.stiffness": 145.0}).result(30)
    assert until(sub, "learned")["learned"]["provisional"] is True
    until(sub, "learn_failed")
    got = hub.session(c_shape)["learned"]
    assert got["provisional"] is False and got["stale"] is True
