"""`studio import --kind arm` and `studio run` on an arm session, in process (issue 9 §7)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from studio.cli import main
from studio.pipeline.arm import joint_table_bytes
from studio.sessionfile import load_session


def _take(k: int) -> tuple[np.ndarray, np.ndarray]:
    t = np.linspace(0.0, 3.0 + 0.2 * k, 60)
    s = np.sin(np.pi * t / t[-1]) ** 2
    rest = np.array([0.0, -0.5, 0.0, 1.0, 0.0, 0.5, 0.0])
    return t, rest + s[:, None] * (0.4 + 0.05 * k) * np.array([1, -0.5, 0.3, -0.4, 0.2, 0.3, 0.1])


def test_run_on_the_arm_example_prints_every_gesture(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    out = tmp_path / "arm.zip"
    args = ["run", "arm_gestures", "--set", "arm.gesture=up", "--set", "arm.n_components=3"]
    assert main([*args, "--json", "-o", str(out)]) == 0
    result = json.loads(capsys.readouterr().out)
    arm = result["arm"]
    assert arm["gesture"] == "up" and arm["n_components"] == 3
    assert [g["gesture"] for g in arm["gestures"]] == ["right", "forward", "up"]
    up = arm["gestures"][2]
    assert up["rms_joint_error_rad"] == arm["rms_joint_error_rad"]  # top level: the shown one
    assert up["demos"] == ["up_1/0", "up_2/0", "up_3/0"] and len(arm["recordings"]) == 9
    assert sum(arm["dropped"].values()) == round(arm["frames"] * (1 - arm["valid_fraction"]))
    assert result["reproduction"]["within_limits"] and result["reproduction"]["gesture"] == "up"
    saved = load_session(out)  # -o keeps the learned gesture and its reproduction
    assert saved.learned_is_current() and saved.run_is_current()
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "gestures  3; shown: up" in text and "  forward: 3 demonstration(s)" in text
    assert "within Sawyer's limits" in text


def test_import_takes_joint_tables_as_kinesthetic_demonstrations(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    files = []
    for k in range(2):
        f = tmp_path / f"wave_kin_{k + 1}.csv"
        f.write_bytes(joint_table_bytes(*_take(k)))
        files.append(str(f))
    out = tmp_path / "wave.zip"
    assert main(["import", "--kind", "arm", *files, "-o", str(out), "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["recordings"]
    assert [(r["id"], r["origin"], r["gesture"]) for r in rows] == [
        ("wave_kin_1", "kinesthetic", "wave"),
        ("wave_kin_2", "kinesthetic", "wave"),
    ]
    s = load_session(out)
    assert s.kind == "arm" and {src.kind for src in s.sources} == {"joints"}
    bad = tmp_path / "bad_1.csv"
    bad.write_bytes(joint_table_bytes(*_take(0)).replace(b"\n0.0,", b"\nzero,", 1))
    assert main(["import", "--kind", "arm", str(bad), "-o", str(tmp_path / "b.zip")]) == 2
    err = capsys.readouterr().err
    assert "bad_1.csv:2 [t]: expected a number" in err and "Traceback" not in err
