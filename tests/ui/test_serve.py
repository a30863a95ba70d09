"""``studio serve``: one process, one hub, the API and the studio's page and WebSocket behind
one token check; the command line's line and a clean stop."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import httpx
import pytest
import viser
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from studio.errors import ConfigError, InputFileError
from studio.hub import Hub
from studio.serve import (
    CLIENT_HTML,
    PAGE_SCRIPT,
    SCENE_KEY_HEADER,
    StudioService,
    open_session,
    studio_html,
)

ROOT = Path(__file__).resolve().parents[2]
TOKEN = "s3cret-token"
PROTOCOL = f"viser-v{viser.__version__}"


@pytest.fixture(scope="module")
def hub(tmp_path_factory: pytest.TempPathFactory) -> Any:
    h = Hub(tmp_path_factory.mktemp("serve-store"), save_delay_s=0.05)
    yield h
    h.close()


@pytest.fixture(scope="module")
def guarded(hub: Hub) -> Any:
    """The service with a token (on loopback, so the test can reach it)."""
    sid = open_session(hub, "c_shape")
    with StudioService(hub, sid, port=0, api_port=0, token=TOKEN) as svc:
        yield svc


def test_open_session_takes_an_example_a_file_or_a_stored_id(tmp_path: Path) -> None:
    hub = Hub(tmp_path / "store", save_delay_s=0.05)
    try:
        sid = open_session(hub, None)
        assert hub.session(sid)["name"] == "c_shape"
        # A plain `studio serve` reopens the example's session, and adds no copy each time.
        assert open_session(hub, None) == open_session(hub, "c_shape") == sid
        assert len(hub.list_sessions()) == 1
        again = open_session(hub, "c_shape", fresh=True)
        assert again != sid and len(hub.list_sessions()) == 2
        path = tmp_path / "walk.zip"
        path.write_bytes(hub.session_file(sid))
        copy = open_session(hub, str(path))
        assert copy not in (sid, again)
        assert hub.session(copy)["learned"]["path"] == hub.session(sid)["learned"]["path"]
        assert open_session(hub, sid) == sid
        with pytest.raises(InputFileError, match="no such session file, example"):
            open_session(hub, "nope")
    finally:
        hub.close()


def test_off_loopback_needs_a_token(hub: Hub) -> None:
    with pytest.raises(ConfigError, match=r"refusing to serve on 0\.0\.0\.0 without a token"):
        StudioService(hub, open_session(hub, None), host="0.0.0.0", port=0, api_port=0)


def test_the_page_is_visers_client_with_the_studio_script_at_the_end_of_its_body() -> None:
    page, client, script = studio_html(), CLIENT_HTML.read_bytes(), PAGE_SCRIPT.read_bytes()
    at = page.find(script)
    assert at > 0 and page.count(b"</body>") == client.count(b"</body>") == 1
    assert page.index(b"</body>") > at > page.index(b'<div id="root">')
    assert page.replace(b"<script>\n" + script + b"</script>\n", b"") == client


def test_one_token_check_covers_page_api_and_websocket(guarded: Any) -> None:
    for base in (guarded.url.rstrip("/"), guarded.api_url):
        assert httpx.get(f"{base}/").status_code == 401
        assert httpx.get(f"{base}/api/sessions").status_code == 401
        assert httpx.get(f"{base}/api/health").status_code == 200
    ws_url = guarded.url.replace("http://", "ws://")
    with pytest.raises(InvalidStatus):  # closed (1008) before it is accepted
        connect(ws_url, subprotocols=[PROTOCOL], open_timeout=10).close()
    # Opened once with ?token=T: the page, and a cookie for everything after it.
    with httpx.Client(base_url=guarded.url.rstrip("/")) as c:
        r = c.get("/", params={"token": TOKEN})
        assert r.status_code == 200 and b"<html" in r.content[:2000].lower()
        assert PAGE_SCRIPT.read_bytes() in r.content  # the page served is studio_html()
        cookie = r.headers["set-cookie"]
        assert "studio_token=" in cookie and "HttpOnly" in cookie and "SameSite=Strict" in cookie
        assert c.get("/api/sessions").status_code == 200  # the cookie, no header
        bearer = {"Authorization": f"Bearer {TOKEN}"}
        assert httpx.get(f"{guarded.api_url}/api/sessions", headers=bearer).status_code == 200
        jar = f"studio_token={c.cookies['studio_token']}"
    # The scene's WebSocket with the cookie reaches viser (through the proxy) and gets state.
    with connect(
        ws_url, subprotocols=[PROTOCOL], additional_headers={"Cookie": jar}, open_timeout=10
    ) as ws:
        assert ws.subprotocol == PROTOCOL
        assert isinstance(ws.recv(timeout=10), bytes)


def test_the_inner_scene_server_answers_only_the_proxy(guarded: Any) -> None:
    """viser listens on loopback for the proxy; another local process, token or not, gets 403
    for its page and its WebSocket (studio.serve.keyed_viser_server)."""
    import websockets.asyncio.server as ws_server

    inner = f"127.0.0.1:{guarded.viser.get_port()}"
    assert httpx.get(f"http://{inner}/").status_code == 403
    bearer = {"Authorization": f"Bearer {TOKEN}", "Cookie": f"studio_token={TOKEN}"}
    twice = [(SCENE_KEY_HEADER, guarded._scene_key)] * 2
    for headers in (None, bearer, {SCENE_KEY_HEADER: "a-guess"}, twice):
        with pytest.raises(InvalidStatus, match="403"):
            connect(f"ws://{inner}/", subprotocols=[PROTOCOL], additional_headers=headers).close()
    # The proxy's own connection carries the key (the cookie test above goes through it).
    key = {SCENE_KEY_HEADER: guarded._scene_key}
    with connect(f"ws://{inner}/", subprotocols=[PROTOCOL], additional_headers=key) as ws:
        assert isinstance(ws.recv(timeout=10), bytes)
    # The key check was added to viser's listener alone: websockets' serve is itself again.
    assert ws_server.serve.__module__ == "websockets.asyncio.server"


def test_a_viser_that_listens_some_other_way_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    """Fail closed: if viser's listener did not pass through the keyed ``serve``, no unguarded
    scene server is left running."""
    import contextlib

    import studio.serve as serve_module
    from studio.errors import StudioError

    @contextlib.contextmanager
    def unkeyed(key: str) -> Any:
        yield []  # as if viser had started its listener by some other call

    monkeypatch.setattr(serve_module, "_keyed_websocket_serve", unkeyed)
    with pytest.raises(StudioError, match="cannot be keyed"):
        serve_module.keyed_viser_server("k")


def test_the_command_prints_both_addresses_and_stops_on_ctrl_c(tmp_path: Path) -> None:
    store = tmp_path / "store"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    env.pop("STUDIO_TOKEN", None)
    argv = ["serve", "--port", "0", "--api-port", "0", "--store", str(store)]
    code = f"import sys; from studio.cli import main; sys.exit(main({argv!r}))"
    proc = subprocess.Popen(
        [sys.executable, "-c", code],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        cwd=ROOT,
    )
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline().strip()
        m = re.match(
            r"LfD Studio on (http://127\.0\.0\.1:\d+)/ \(session 'c_shape', id (\w+)\); "
            r"API on (http://127\.0\.0\.1:\d+)/api \(docs \3/docs\); store (.+); "
            r"token not required \(loopback only\)$",
            line,
        )
        assert m, line
        page, sid, api = m.group(1), m.group(2), m.group(3)
        assert httpx.get(f"{page}/", timeout=10).status_code == 200
        assert httpx.get(f"{api}/api/sessions/{sid}", timeout=10).json()["name"] == "c_shape"
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert (store / f"{sid}.zip").is_file()
    assert "viser" not in out  # the inner viser address is never advertised
