"""Arm sessions from the command line: `studio import --kind arm`, `studio run` (issue 9 §7)."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from studio.hub import ConflictError, Hub
from studio.sessionfile import load_session
from studio.skeleton.synth_arm import write_gestures


def studio(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "studio", *args], capture_output=True, text=True, timeout=300
    )


@pytest.fixture(scope="module")
def takes(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    return write_gestures(tmp_path_factory.mktemp("gestures"), takes=3, gestures=("right",))


def test_import_and_run_an_arm_session(takes: list[Path], tmp_path: Path) -> None:
    out = tmp_path / "right.zip"
    r = studio("import", "--kind", "arm", *map(str, takes), "-o", str(out))
    assert r.returncode == 0, r.stderr
    assert "right_1:" in r.stdout and "% valid" in r.stdout
    assert load_session(out).kind == "arm"
    r = studio("run", str(out), "--json")
    assert r.returncode == 0, r.stderr
    arm = json.loads(r.stdout)["arm"]
    for key in ("frames", "valid_fraction", "dropped", "rms_joint_error_rad", "ee_error_cm",
                "pca_variance_kept", "n_components"):  # fmt: skip
        assert key in arm, key
    assert sum(arm["dropped"].values()) == round(arm["frames"] * (1 - arm["valid_fraction"]))
    assert arm["valid_fraction"] > 0.6 and arm["n_components"] in (3, 4, 5)
    assert len(arm["rms_joint_error_rad"]) == 7 and 0 < arm["ee_error_cm"] < 50
    text = studio("run", str(out), "--set", "arm.pca=null", "--set", "arm.n_components=4")
    assert text.returncode == 0, text.stderr
    assert "K = 4" in text.stdout and "PCA keeps 100.0 %" in text.stdout


def test_an_arm_session_refuses_a_demonstration_table(tmp_path: Path) -> None:
    table = tmp_path / "path.csv"
    table.write_text("x,y\n0,0\n1,0\n2,0.5\n")
    r = studio("import", "--kind", "arm", str(table), "-o", str(tmp_path / "a.zip"))
    assert r.returncode == 2
    # as the API answers: the joint table's reader names the header it expected
    assert "path.csv:1 [t]: expected the header t,right_j0" in r.stderr
    assert "Traceback" not in r.stderr


def test_the_hub_learns_an_arm_session_the_cli_made(takes: list[Path], tmp_path: Path) -> None:
    out = tmp_path / "right.zip"
    assert studio("import", "--kind", "arm", *map(str, takes), "-o", str(out)).returncode == 0
    hub = Hub(tmp_path / "store", save_delay_s=0.05)
    try:
        sid = hub.import_session(out.read_bytes(), "right.zip")["id"]
        view = hub.session(sid)
        assert view["kind"] == "arm" and view["learned"] is None  # imported, not learned
        learned = hub.learn(sid).result(timeout=60)
        assert learned["kind"] == "arm" and learned["gesture"] == "right"
        assert learned["demos"] == ["right_1/0", "right_2/0", "right_3/0"]
        with pytest.raises(ConflictError, match="arm session"):
            hub.model_selection(sid).result(timeout=30)
    finally:
        hub.close()


def _receive(sock: socket.socket, out: list[dict]) -> None:  # type: ignore[type-arg]
    while True:
        try:
            out.append(json.loads(sock.recv(65536)))
        except (TimeoutError, OSError):
            return


@pytest.mark.parametrize("source", ["learned", "recording"])
def test_stream_sends_the_arm_sessions_joint_angles(
    takes: list[Path], tmp_path: Path, source: str
) -> None:
    out = tmp_path / "right.zip"
    assert studio("import", "--kind", "arm", *map(str, takes), "-o", str(out)).returncode == 0
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(20.0)  # the CLI learns first
    port = sock.getsockname()[1]
    got: list[dict] = []  # type: ignore[type-arg]
    rx = threading.Thread(target=_receive, args=(sock, got))
    rx.start()
    r = studio(
        "stream", str(out), "--udp", f"127.0.0.1:{port}", "--rate", "50", "--duration", "1.0",
        "--source", source, "--json",
    )  # fmt: skip
    sock.settimeout(0.5)
    rx.join()
    sock.close()
    assert r.returncode == 0, r.stderr
    report = json.loads(r.stdout)  # one object; the "streaming ..." line went to stderr
    assert "streaming" in r.stderr
    assert report["sent"] == len(got) == 51
    assert [m["seq"] for m in got] == list(range(51))
    assert got[0]["names"] == [f"right_j{i}" for i in range(7)] and len(got[0]["q"]) == 7
    assert report["achieved_hz"] == pytest.approx(50.0, rel=0.05)


def test_stream_refuses_a_mobile_session(tmp_path: Path) -> None:
    r = studio("stream", "c_shape", "--udp", "127.0.0.1:9")
    assert r.returncode == 2 and "a mobile session" in r.stderr and "Traceback" not in r.stderr
