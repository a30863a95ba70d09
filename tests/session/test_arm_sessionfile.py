"""An arm session's file: its joint tables, learned gesture and reproduction saved and loaded
(issue 9 §5; studio/sessionfile.py's docstring)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from studio.errors import SessionFileError
from studio.pipeline.arm import ARM_RUN_SERIES, ArmPlan, joint_table_bytes
from studio.session import Session
from studio.sessionfile import SCHEMA_VERSION, session_from_bytes, session_to_bytes

from .conftest import read_zip


def _take(k: int) -> tuple[np.ndarray, np.ndarray]:
    t = np.linspace(0.0, 3.0 + 0.2 * k, 60)
    s = np.sin(np.pi * t / t[-1]) ** 2
    rest = np.array([0.0, -0.5, 0.0, 1.0, 0.0, 0.5, 0.0])
    return t, rest + s[:, None] * (0.4 + 0.02 * k) * np.array([1, -0.5, 0.3, -0.4, 0.2, 0.3, 0.1])


def _arm_session(*, pca: int | None = 2) -> Session:
    s = Session(name="arm file", kind="arm")
    for k in range(3):
        s.add_source(f"wave_{k + 1}.csv", joint_table_bytes(*_take(k)), kind="joints")
    s.update_params({"arm.pca": pca, "arm.n_components": 3, "demos.excluded": ["wave_3/0"]})
    s.learn()
    s.reproduce()
    s.add_kinesthetic(*_take(5))  # after the results: they are saved stale
    s.learn()
    return s


@pytest.fixture(scope="module")
def arm_bytes() -> bytes:
    return session_to_bytes(_arm_session())


def test_an_arm_session_round_trips_bit_for_bit(arm_bytes: bytes) -> None:
    s = session_from_bytes(arm_bytes)
    assert s.kind == "arm" and [src.kind for src in s.sources] == ["joints"] * 4
    assert s.params.arm.groups == {"wave_kin_1": "wave"}
    assert session_to_bytes(s) == arm_bytes
    assert s.learned is not None and isinstance(s.learned.plan, ArmPlan)
    assert s.learned_is_current() and not s.run_is_current()  # the run was before the kin demo
    original = _arm_session()  # made again: learning and reproducing are deterministic
    # ... but made a moment later, maybe in the next second of the clock
    original.created, original.modified = s.created, s.modified
    assert s.equals(original)
    a, b = s.learned.plan, original.learned.plan
    for k in ("t", "q", "mean", "covariance", "band", "pca_mean", "pca_components"):
        assert getattr(a, k).tobytes() == getattr(b, k).tobytes(), k
    assert (a.gesture, a.demo_ids, a.n_components) == (b.gesture, b.demo_ids, b.n_components)
    assert a.demo_ids == ("wave_1/0", "wave_2/0", "wave_kin_1/0")
    np.testing.assert_array_equal(a.rms_joint_error_rad, b.rms_joint_error_rad)
    assert s.run is not None and set(s.run.series) == set(ARM_RUN_SERIES)
    assert s.run.summary["within_limits"] is True
    members = read_zip(arm_bytes)
    assert "learned/q.npy" in members and "learned/pca_components.npy" in members
    assert "run/ee_z.npy" in members and "learned/path.npy" not in members


def test_a_session_learned_in_seven_dimensions_has_no_pca_arrays() -> None:
    s = _arm_session(pca=None)
    data = session_to_bytes(s)
    assert "learned/pca_mean.npy" not in read_zip(data)
    back = session_from_bytes(data)
    assert back.learned.plan.pca_mean is None and back.learned.plan.pca_variance_kept == 1.0
    assert back.equals(s) and back.learned_is_current()


def test_a_file_without_results_loads_as_before() -> None:
    s = Session(name="old arm", kind="arm")
    s.add_source("wave_1.csv", joint_table_bytes(*_take(0)), kind="joints")
    data = session_to_bytes(s)
    import json

    manifest = json.loads(read_zip(data)["session.json"])
    assert manifest["schema_version"] == SCHEMA_VERSION == 2 and manifest["kind"] == "arm"
    assert session_from_bytes(data).equals(s)


def _edit(
    edit_manifest: Callable[[bytes, Callable[[dict[str, Any]], None]], bytes],
    data: bytes,
    change: Callable[[dict[str, Any]], None],
) -> SessionFileError:
    with pytest.raises(SessionFileError) as info:
        session_from_bytes(edit_manifest(data, change), "arm.zip")
    return info.value


def test_a_joint_table_in_a_mobile_session_is_refused(edit_manifest, arm_bytes: bytes) -> None:  # type: ignore[no-untyped-def]
    def mobile(m: dict[str, Any]) -> None:
        del m["kind"]
        m["results"] = {"learned": None, "run": None}
        m["params"]["arm"]["groups"] = {}

    err = _edit(edit_manifest, arm_bytes, mobile)
    assert err.field == "sources[0].kind" and "arm session" in str(err)


@pytest.mark.parametrize(
    ("key", "value", "pattern"),
    [
        ("gesture", 3, "a gesture name"),
        ("rms_joint_error_rad", [0.1] * 6, "7 finite numbers"),
        ("n_components", "three", "an integer K"),
        ("pca_variance_kept", 1.5, "a fraction"),
    ],
)
def test_the_learned_report_is_checked(
    edit_manifest, arm_bytes: bytes, key, value, pattern
) -> None:  # type: ignore[no-untyped-def]
    def change(m: dict[str, Any]) -> None:
        m["results"]["learned"]["report"][key] = value

    err = _edit(edit_manifest, arm_bytes, change)
    assert err.field == f"results.learned.report.{key}" and pattern in str(err)

    def drop(m: dict[str, Any]) -> None:
        del m["results"]["learned"]["report"][key]

    assert "missing field" in str(_edit(edit_manifest, arm_bytes, drop))


def test_the_arm_arrays_are_checked(rezip, npy, edit_manifest, arm_bytes: bytes) -> None:  # type: ignore[no-untyped-def]
    bad = rezip(arm_bytes, lambda m: m.update({"learned/q.npy": npy(np.zeros((5, 7)))}))
    with pytest.raises(SessionFileError, match=r"learned/q\.npy: shape \(5, 7\)"):
        session_from_bytes(bad)
    nan = np.zeros(len(session_from_bytes(arm_bytes).run.series["t"]))
    nan[2] = np.nan
    bad = rezip(arm_bytes, lambda m: m.update({"run/q3.npy": npy(nan)}))
    with pytest.raises(SessionFileError, match=r"run/q3\.npy: non-finite"):
        session_from_bytes(bad)

    def half_pca(m: dict[str, Any]) -> None:
        del m["results"]["learned"]["arrays"]["pca_components"]

    assert _edit(edit_manifest, arm_bytes, half_pca).field == "results.learned.arrays"


def test_results_saved_before_time_warp_are_normalised_and_not_current(edit_manifest) -> None:  # type: ignore[no-untyped-def]
    """A file written before ``arm.time_warp`` existed: its results were learned on normalised
    time, so under the new default (DTW) they load stale, not current."""
    s = _arm_session()
    s.learn()
    s.reproduce()
    assert s.learned_is_current() and s.run_is_current()

    def older(m: dict[str, Any]) -> None:
        for where in (m, m["results"]["learned"], m["results"]["run"]):
            del where["params"]["arm"]["time_warp"]

    got = session_from_bytes(edit_manifest(session_to_bytes(s), older), "old.zip")
    assert got.params.arm.time_warp == "dtw"
    assert got.learned is not None and got.learned.params.arm.time_warp == "normalised"
    assert got.run is not None and got.run.params.arm.time_warp == "normalised"
    assert not got.learned_is_current() and not got.run_is_current()
