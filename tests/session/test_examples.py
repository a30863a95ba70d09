"""The shipped example sessions load, and are exactly what ``build_examples`` makes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from studio.errors import ConfigError
from studio.examples import (
    EXAMPLE_TIME,
    EXAMPLES,
    build_examples,
    example_names,
    example_path,
    load_example,
)
from studio.pipeline import DEFAULT_SESSION, SESSIONS_DIR, session_recordings
from studio.sessionfile import load_session, session_arrays, session_manifest

REBUILD = "rebuild them with: python -m studio.examples --out sessions"


def test_names_and_paths() -> None:
    assert example_names() == ("c_shape", "straight_line", "real_walk", "arm_gestures")
    assert set(EXAMPLES) == set(example_names())
    for name in example_names():
        p = example_path(name)
        assert p == SESSIONS_DIR / f"{name}.zip"
        assert p.is_file(), f"{p} missing: {REBUILD}"
        assert p.stat().st_size < 1 << 20


@pytest.mark.parametrize("name", ["nope", "../default/c_shape", "", "C_SHAPE"])
def test_unknown_example(name: str) -> None:
    with pytest.raises(ConfigError, match="unknown example") as info:
        load_example(name)
    assert info.value.field == "example"
    with pytest.raises(ConfigError):
        example_path(name)


@pytest.mark.parametrize("name", ["c_shape", "straight_line", "real_walk"])
def test_examples_load(name: str) -> None:
    s = load_example(name)
    assert s.name == name
    assert s.created == s.modified == EXAMPLE_TIME
    assert len(s.sources) == 1 and s.sources[0].kind == "recording"
    assert s.learned is not None and s.run is None
    assert s.learned.params == s.params
    assert s.notes["description"] == EXAMPLES[name]
    report = s.learned.report
    assert len(report["skill"]["demonstrations"]) == (1 if name == "real_walk" else 5)
    assert s.learned.plan.path.shape == (report["plan"]["samples"], 2)


def test_the_arm_example_is_three_gestures_learned_for_the_first() -> None:
    s = load_example("arm_gestures")
    assert s.kind == "arm" and s.created == s.modified == EXAMPLE_TIME
    assert [src.id for src in s.sources] == [
        f"{g}_{k}" for g in ("right", "forward", "up") for k in (1, 2, 3)
    ]
    assert {src.kind for src in s.sources} == {"recording"}
    assert "Synthetic" in s.notes["source"] and s.notes["description"] == EXAMPLES["arm_gestures"]
    assert s.run is None and s.learned is not None and s.learned_is_current()
    report = s.learned.report
    assert report["gesture"] == "right" and report["gestures"] == ["right", "forward", "up"]
    assert report["demos"] == ["right_1/0", "right_2/0", "right_3/0"]
    # its results are what the code learns today
    shipped = s.learned.plan
    again = s.learn().plan
    for k in ("t", "q", "mean", "band", "pca_components"):
        np.testing.assert_allclose(
            getattr(again, k), getattr(shipped, k), atol=1e-9, err_msg=REBUILD
        )
    assert again.n_components == shipped.n_components


def test_real_example_carries_its_credit_and_licence() -> None:
    s = load_example("real_walk")
    src = s.sources[0]
    real = SESSIONS_DIR / "real" / src.name
    assert src.data == real.read_bytes()  # byte for byte, as shipped in sessions/real
    assert "omimo/PyMO" in s.notes["credit"] and "ba24f5f" in s.notes["credit"]
    licence = (SESSIONS_DIR / "real" / "licenses" / "LICENSE.PyMO.txt").read_text()
    assert s.notes["licence"] == licence and "MIT License" in licence
    assert (
        s.params.skill.n_components == "auto"
    )  # one demonstration: the smallest K that reproduces it
    assert s.learned.report["plan"]["max_from_mean_demo_m"] < 0.03


def test_examples_are_what_build_examples_makes(tmp_path: Path) -> None:
    built = build_examples(tmp_path)
    assert [p.name for p in built] == [f"{n}.zip" for n in example_names()]
    for name, path in zip(example_names(), built, strict=True):
        shipped = example_path(name)
        if path.read_bytes() == shipped.read_bytes():
            continue
        # Not byte-identical: the inputs must still be, and the learned arrays equal to
        # rounding (another machine's BLAS may differ in the last bits); else rebuild.
        a, b = load_example(name), load_session(path)
        ma, mb = session_manifest(a), session_manifest(b)
        for m in (ma, mb):
            m["results"]["learned"].pop("report")
        assert ma == mb, f"{name}: the shipped file is out of date: {REBUILD}"
        xa, xb = session_arrays(a), session_arrays(b)
        for k in xa:
            np.testing.assert_allclose(xa[k], xb[k], rtol=1e-9, atol=1e-12, err_msg=REBUILD)


def test_build_is_deterministic(tmp_path: Path) -> None:
    (one,) = build_examples(tmp_path / "one", ["real_walk"])
    (two,) = build_examples(tmp_path / "two", ["real_walk"])
    assert one.read_bytes() == two.read_bytes()


def test_folder_form_untouched() -> None:
    # ``studio run sessions/default`` reads the recordings of the folder; the examples live
    # beside it, not in it.
    assert [p.name for p in session_recordings(DEFAULT_SESSION)] == [
        "c_shape.json.gz",
        "straight_line.skeleton",
    ]
