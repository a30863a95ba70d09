"""``studio.report`` on an arm session: the CSV export, its zip, the HTML page (issue 9)."""

from __future__ import annotations

import csv
import io
import json
import re
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest

from studio import cli, report
from studio.pipeline.arm import ARM_RUN_SERIES, arm_demos_view, arm_report
from studio.session import Session
from studio.sessionfile import load_session

EXAMPLE = Path(__file__).resolve().parents[1] / "sessions" / "arm_gestures.zip"
Q = [f"q{i}" for i in range(7)]


@pytest.fixture(scope="module")
def arm() -> Session:
    """The arm example, learned (as shipped) and reproduced (by the first export)."""
    return load_session(EXAMPLE)


@pytest.fixture(scope="module")
def files(arm: Session) -> dict[str, bytes]:
    return report.export_csv(arm)


@pytest.fixture(scope="module")
def page(arm: Session, files: dict[str, bytes]) -> str:
    return report.html_report(arm)


def _rows(data: bytes) -> list[dict[str, str]]:
    return list(csv.DictReader(io.StringIO(data.decode())))


def _col(rows: list[dict[str, str]], key: str) -> np.ndarray:
    return np.array([float(r[key]) for r in rows])


def test_arm_export_files_headers_and_exact_values(arm: Session, files: dict[str, bytes]) -> None:
    assert list(files) == list(report.ARM_CSV_FILES)
    assert arm.learned_is_current() and arm.run_is_current()  # reproduced for the export
    view = arm_demos_view(arm.pipeline)

    demos = _rows(files["demonstrations.csv"])
    assert list(demos[0]) == ["demo_id", "origin", "gesture", "t", *Q]
    assert len(demos) == sum(d["valid"] for d in view if d["selected"])  # valid frames only
    assert [d["id"] for d in view] == list(dict.fromkeys(r["demo_id"] for r in demos))
    for d in (view[0], view[-1]):
        mine = [r for r in demos if r["demo_id"] == d["id"]]
        assert {(r["origin"], r["gesture"]) for r in mine} == {(d["origin"], d["gesture"])}
        assert np.array_equal(_col(mine, "t"), d["t"])  # bit for bit
        assert np.array_equal(np.column_stack([_col(mine, q) for q in Q]), d["q"])
    assert {r["gesture"] for r in demos} == {"right", "forward", "up"}

    plan = arm.learned.plan  # type: ignore[union-attr]
    path = _rows(files["learned_trajectory.csv"])
    bands = [f"band{i}" for i in range(7)]
    assert list(path[0]) == ["t", *Q, *(f"mean{i}" for i in range(7)), *bands]
    assert len(path) == len(plan.t) == 200
    assert np.array_equal(_col(path, "t"), plan.t)
    assert np.array_equal(np.column_stack([_col(path, q) for q in Q]), plan.q)
    assert np.array_equal(np.column_stack([_col(path, f"mean{i}") for i in range(7)]), plan.mean)
    band = np.column_stack([_col(path, b) for b in bands])
    assert np.array_equal(band, plan.band)
    sigma = np.sqrt(np.diagonal(plan.covariance, axis1=1, axis2=2))
    assert np.allclose(band, 2.0 * sigma, rtol=1e-12, atol=0.0)  # the ±2σ half-width, rad

    rep = _rows(files["reproduction.csv"])
    assert tuple(rep[0]) == ARM_RUN_SERIES
    series = arm.run.series  # type: ignore[union-attr]
    assert len(rep) == len(series["t"]) == len(plan.t)
    for key in ("t", "q3", "ee_x", "ee_z"):
        assert np.array_equal(_col(rep, key), series[key]), key


def test_arm_metrics_read_back_as_the_learning_report_and_the_run(
    arm: Session, files: dict[str, bytes]
) -> None:
    metrics = {r["key"]: json.loads(r["value"]) for r in _rows(files["metrics.csv"])}
    learned, run = arm.learned, arm.run
    assert learned is not None and run is not None
    for k, v in learned.report.items():
        assert metrics[f"learning.{k}"] == v, k
    for k, v in run.summary.items():
        assert metrics[f"reproduction.{k}"] == v, k
    assert metrics["learning.rms_joint_error_rad"] == list(learned.plan.rms_joint_error_rad)
    # the validity figures are those `studio run` prints for the session
    ref = arm_report(arm.pipeline)
    assert metrics["demos.frames"] == ref["frames"] == 2543
    assert metrics["demos.valid_fraction"] == pytest.approx(ref["valid_fraction"], abs=1e-15)
    assert metrics["demos.dropped"] == ref["dropped"]
    assert sum(ref["dropped"].values()) == ref["frames"] - metrics["demos.valid"]


def test_arm_zip_is_deterministic_with_a_readme(arm: Session, files: dict[str, bytes]) -> None:
    a, b = report.export_zip(arm), report.export_zip(arm)
    assert a == b
    with zipfile.ZipFile(io.BytesIO(a)) as zf:
        assert zf.namelist() == list(report.ARM_ZIP_FILES)
        assert zf.read("learned_trajectory.csv") == files["learned_trajectory.csv"]
        readme = zf.read("README.txt").decode()
    for name in report.ARM_CSV_FILES:
        assert f"\n{name}: " in readme, name
    for text in ("q0..q6 (right_j0..right_j6, rad)", "band0..band6 (rad", "2 sigma", "ee_x"):
        assert text in readme, text


def test_arm_export_recomputes_stale_results_and_names_kinesthetic_demos(arm: Session) -> None:
    s = load_session(EXAMPLE)
    s.update_params({"arm.n_components": 4})  # the shipped result is now stale
    assert list(report.export_csv(s, compute=False)) == ["demonstrations.csv"]
    t = np.linspace(0.0, 2.0, 40)
    q = arm.learned.plan.q[::5] * 0.9  # type: ignore[union-attr]
    src = s.add_kinesthetic(t, q, gesture="right")
    files = report.export_csv(s)
    assert list(files) == list(report.ARM_CSV_FILES)
    assert s.learned is not None and s.learned.plan.n_components == 4
    assert f"{src.id}/0" in s.learned.plan.demo_ids  # pooled with the vision takes
    mine = [r for r in _rows(files["demonstrations.csv"]) if r["demo_id"] == f"{src.id}/0"]
    assert len(mine) == 40 and {r["origin"] for r in mine} == {"kinesthetic"}
    assert np.array_equal(np.column_stack([_col(mine, k) for k in Q]), q)
    page = report.html_report(s, compute=False)
    assert "joint table (kinesthetic)" in page
    joint0 = re.findall(r"<svg\b.*?</svg>", page, flags=re.S)[0]
    assert joint0.count('stroke-dasharray="4 2"') == 1  # the kinesthetic one dashed


def test_arm_html_has_the_sections_and_one_plot_per_joint(arm: Session, page: str) -> None:
    assert not re.search(r"<(script|link|img|iframe|object|embed)\b", page)
    assert "http://" not in page and "https://" not in page and "@import" not in page
    heads = re.findall(r"<h2>(.*?)</h2>", page)
    for head in (
        "Sources",
        "Demonstrations",
        "Learned joint trajectories: gesture right",
        "Reproduction on the simulated Sawyer: gesture right",
        "Metrics",
        "Notes",
        "Parameters",
    ):
        assert head in heads, heads
    assert re.findall(r"<h3>(.*?)</h3>", page) == [
        "Gesture right (learned and shown)",
        "Gesture forward",
        "Gesture up",
    ]
    svgs = re.findall(r"<svg\b.*?</svg>", page, flags=re.S)
    assert len(svgs) == 7 + 2  # one per joint, the flange's top and side views
    for svg in svgs:
        ET.fromstring(svg)
    for j, svg in enumerate(svgs[:7]):
        assert f"right_j{j} [deg]" in svg and 'id="clip-joint' + str(j) + '"' in svg
        assert svg.count("<polygon") == 1  # the band
        assert svg.count('stroke-opacity="0.55"') == 3  # the three takes of "right", faint
    assert "flange path, top view" in svgs[7] and "flange path, side view" in svgs[8]
    assert "y [m]" in svgs[7] and "z [m]" in svgs[8]


def test_arm_html_metrics_in_degrees_and_cm(arm: Session, page: str) -> None:
    plan = arm.learned.plan  # type: ignore[union-attr]
    for j, rms in enumerate(np.degrees(plan.rms_joint_error_rad)):
        assert re.search(rf"<td>right_j{j}</td><td>[^<]*</td><td class=num>{rms:.4g}</td>", page)
    for text in (
        f"<td class=num>{plan.ee_error_cm:.4g}</td><td>cm</td>",
        f"<td class=num>{100 * plan.pca_variance_kept:.4g}</td><td>%</td>",
        f"<td>GMM components K</td><td class=num>{plan.n_components}</td>",
        "<td>dropped: velocity</td><td class=num>194</td>",
        "<td>dropped: untracked</td><td class=num>42</td>",
        f"<td>valid (every source)</td><td class=num>{100 * 2307 / 2543:.4g}</td>",
        "<td>untracked 2, velocity 17</td>",  # right_1's drops
    ):
        assert text in page, text
    assert "arm.pca" in page and "skill.n_components" not in page  # the arm's parameters only


def test_arm_html_without_results_says_so() -> None:
    s = load_session(EXAMPLE)
    s.update_params({"arm.pca": None})  # stale
    page = report.html_report(s, compute=False)
    assert "<svg" not in page and "No learned gesture in this session yet." in page
    assert "Gesture right" in page  # the demonstrations are listed all the same
    empty = Session(name="none", kind="arm")
    page = report.html_report(empty)
    assert "No results:" in page and "no recordings" in page
    with pytest.raises(Exception, match="no recordings"):
        report.export_csv(empty)


def test_cli_export_and_report_on_the_arm_example(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert cli.main(["export", str(EXAMPLE), "--zip", str(tmp_path / "arm.zip")]) == 0
    with zipfile.ZipFile(tmp_path / "arm.zip") as zf:
        assert zf.namelist() == list(report.ARM_ZIP_FILES)
    assert cli.main(["export", str(EXAMPLE), "--csv", str(tmp_path / "csv")]) == 0
    assert sorted(p.name for p in (tmp_path / "csv").iterdir()) == sorted(report.ARM_CSV_FILES)
    assert cli.main(["report", str(EXAMPLE), "-o", str(tmp_path / "arm.html")]) == 0
    text = (tmp_path / "arm.html").read_text()
    assert text.count("<svg") == 9 and "Learned joint trajectories" in text
    out = capsys.readouterr().out
    assert "wrote" in out and "arm.html" in out


def test_tick_labels_of_a_two_and_a_half_step_keep_their_half() -> None:
    # the arm's small degree plots meet 2.5° steps; "-7.5" once read "-8"
    assert report._tick_label(-7.5, [-10.0, -7.5, -5.0]) == "-7.5"
    assert report._tick_label(-10.0, [-10.0, -7.5, -5.0]) == "-10.0"
    assert report._tick_label(25.0, [0.0, 25.0, 50.0]) == "25"
    assert report._tick_label(0.25, [0.0, 0.25, 0.5]) == "0.25"
