"""``studio serve``: the browser studio and the REST API in one process, on one hub.

Composition (``docs/ui.md``)::

    browser ──http://HOST:PORT/──────────┐                ┌─ GET /        viser's client page
    script ───http://HOST:API_PORT/api──┤  uvicorn: one  ├─ WS  /        proxied to viser ──┐
                                         └─ FastAPI app ──┴─ /api/...     the REST API       │
                                              (token check on all of it)                     │
    viser server on 127.0.0.1:<ephemeral> ◄──────────────────────────────────────────────────┘
         └─ Studio (studio.ui.app) ── hub.subscribe / hub.patch_params ─► Hub ◄─ the API routes

One FastAPI app (``studio.api.create_app`` over the hub) serves both listening sockets: the
studio's address (``--port``, 8080) and the API's (``--api-port``, 8000) are the same app, so
the page, the API and the scene's WebSocket all pass the same token check
(:class:`studio.api.auth.TokenAuth`). The page is viser's own client (the installed package's
``client/build/index.html``, so client and server versions match); its WebSocket, which the
client opens on the address it was loaded from, is proxied to the viser server, which listens
on loopback only and is never the public entry. Nor is it a back door for the machine's other
processes: it answers only requests that carry this service's key
(:data:`SCENE_KEY_HEADER`, a random value made for each service, which only the proxy sends;
:func:`keyed_viser_server`).

Off loopback a token is required (as for ``studio api``); a browser opens
``http://HOST:PORT/?token=T`` once and gets it back as an HttpOnly, SameSite=Strict cookie that
the page's later requests and its WebSocket carry.
"""

from __future__ import annotations

import asyncio
import contextlib
import hmac
import io
import logging
import os
import secrets
import socket
import threading
from collections.abc import Iterator, Sequence
from http import HTTPStatus
from pathlib import Path
from typing import Any

import viser
from fastapi import FastAPI, WebSocket
from fastapi.responses import HTMLResponse
from starlette.websockets import WebSocketDisconnect

from studio.api.app import create_app
from studio.api.auth import check_bind, check_token
from studio.api.server import bind_socket, make_server
from studio.errors import ConfigError, InputFileError, StudioError
from studio.hub import Hub

log = logging.getLogger("studio.serve")

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8080
DEFAULT_API_PORT = 8000
DEFAULT_SESSION = "c_shape"
#: viser's prebuilt client (same version as the server: the client refuses a mismatch).
CLIENT_HTML = Path(viser.__file__).parent / "client" / "build" / "index.html"
#: The studio's one addition to that page (what it does: its header, and docs/ui.md).
PAGE_SCRIPT = Path(__file__).resolve().parents[1] / "web_assets" / "studio_page.js"


def studio_html() -> bytes:
    """viser's client page with :data:`PAGE_SCRIPT` inserted at the end of its body."""
    html = CLIENT_HTML.read_bytes()
    script = b"<script>\n" + PAGE_SCRIPT.read_bytes() + b"</script>\n"
    at = html.rfind(b"</body>")
    if at < 0:  # a client page of another layout: the script goes last
        return html + script
    return html[:at] + script + html[at:]


#: The header that carries a service's key to its inner viser server (:func:`keyed_viser_server`).
SCENE_KEY_HEADER = "X-Studio-Scene-Key"


_KEYED_SERVE_LOCK = threading.Lock()  # one patched window at a time (the patch is global)


@contextlib.contextmanager
def _keyed_websocket_serve(key: str) -> Iterator[list[bool]]:
    """While it lasts, ``websockets.asyncio.server.serve`` (what viser's server listens with)
    refuses, with 403, every request (page or WebSocket) without ``key`` in
    :data:`SCENE_KEY_HEADER`; it yields a list that holds ``True`` once that ``serve`` was called.

    viser 1.1 has no hook for its handshake; the refusal is added to the ``process_request``
    it passes (which serves its client's files), at the one call that starts its listener.
    """
    import websockets.asyncio.server as ws_server

    called: list[bool] = []
    with _KEYED_SERVE_LOCK:
        original = ws_server.serve

        def serve(handler: Any, *args: Any, process_request: Any = None, **kwargs: Any) -> Any:
            def check(connection: Any, request: Any) -> Any:
                given = request.headers.get_all(SCENE_KEY_HEADER)
                if len(given) != 1 or not hmac.compare_digest(given[0].encode(), key.encode()):
                    return connection.respond(HTTPStatus.FORBIDDEN, "the studio's scene server\n")
                return None if process_request is None else process_request(connection, request)

            called.append(True)
            return original(handler, *args, process_request=check, **kwargs)

        ws_server.serve = serve  # type: ignore[assignment,misc]
        try:
            yield called
        finally:
            ws_server.serve = original  # type: ignore[misc]


def keyed_viser_server(key: str) -> viser.ViserServer:
    """A viser server on 127.0.0.1 (a port the OS picks) that answers only requests carrying
    ``key`` in :data:`SCENE_KEY_HEADER`: the studio's proxy (:func:`mount_studio`) sends it,
    other local processes do not have it.

    ``ViserServer`` binds its listener before it returns (its thread signals once bound), so
    the patched ``serve`` of :func:`_keyed_websocket_serve` is in place exactly for that call.
    """
    # Its banner (printed even with verbose=False) would advertise that inner address.
    with _keyed_websocket_serve(key) as called, contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    if not called:  # a viser that listens some other way: never serve it unguarded
        server.stop()
        raise StudioError(
            f"viser {viser.__version__} did not start its listener through "
            "websockets.asyncio.server.serve, so its scene server cannot be keyed; "
            "install the viser version of constraints.txt"
        )
    return server


def mount_studio(
    app: FastAPI, viser_port: int, *, viser_host: str = "127.0.0.1", viser_key: str | None = None
) -> None:
    """Serve viser's client at ``/`` and proxy the WebSocket at ``/`` to the viser server.

    Both routes are behind the app's middleware (the token check of ``create_app``).
    ``viser_key``: the inner server's key (:func:`keyed_viser_server`), sent with each
    upstream connection.
    """
    html = studio_html()
    upstream_url = f"ws://{viser_host}:{viser_port}"
    upstream_headers = {SCENE_KEY_HEADER: viser_key} if viser_key else None

    @app.get("/", include_in_schema=False)
    async def studio_page() -> HTMLResponse:
        return HTMLResponse(html, headers={"Cache-Control": "no-store"})

    @app.websocket("/")
    async def studio_socket(ws: WebSocket) -> None:
        import websockets

        protocols = list(ws.scope.get("subprotocols") or [])
        try:
            upstream = await websockets.connect(
                upstream_url,
                subprotocols=protocols or None,  # type: ignore[arg-type]
                max_size=None,
                compression=None,
                open_timeout=10,
                additional_headers=upstream_headers,
            )
        except (OSError, websockets.exceptions.WebSocketException) as exc:
            log.error("studio: the scene server did not answer: %s", exc)
            await ws.close(code=1011, reason="the scene server is not running")
            return
        try:
            await ws.accept(subprotocol=upstream.subprotocol)

            async def down() -> None:
                async for msg in upstream:
                    if isinstance(msg, bytes):
                        await ws.send_bytes(msg)
                    else:
                        await ws.send_text(msg)

            async def up() -> None:
                while True:
                    m = await ws.receive()
                    if m["type"] == "websocket.disconnect":
                        return
                    if m.get("bytes") is not None:
                        await upstream.send(m["bytes"])
                    elif m.get("text") is not None:
                        await upstream.send(m["text"])

            tasks = [asyncio.create_task(down()), asyncio.create_task(up())]
            _, pending = await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
            for t in pending:
                t.cancel()
            for t in tasks:
                with contextlib.suppress(asyncio.CancelledError, Exception):
                    await t
        except (WebSocketDisconnect, websockets.exceptions.ConnectionClosed):
            pass
        finally:
            await upstream.close()
            with contextlib.suppress(Exception):
                await ws.close()


def open_session(hub: Hub, spec: str | None, *, fresh: bool = False) -> str:
    """The id of the session ``spec`` names: a session file (imported into the store), an
    example's name, or a session id already in the store.

    An example reopens the store's latest session of that name (the operator's work on it goes
    on, and every plain ``studio serve`` does not add one more copy); ``fresh``, or a store
    without one, makes a new copy of the example."""
    from studio.examples import example_names

    spec = spec or DEFAULT_SESSION
    path = Path(spec)
    if path.is_file():
        try:
            data = path.read_bytes()
        except OSError as exc:
            raise InputFileError(path, f"cannot read ({exc.strerror or exc})") from None
        return str(hub.import_session(data, path.name)["id"])
    if spec in example_names():
        copies = [s for s in hub.list_sessions() if s["name"] == spec]
        if copies and not fresh:
            latest = max(copies, key=lambda s: (s["modified"] or "", s["id"]))
            hub.open(latest["id"])
            return str(latest["id"])
        return str(hub.create_session(example=spec)["id"])
    if spec in {s["id"] for s in hub.list_sessions()}:
        hub.open(spec)
        return spec
    raise InputFileError(
        path,
        f"no such session file, example ({', '.join(example_names())}) or session id in the "
        f"store {hub.store_dir}",
    )


def bind_sockets(host: str, port: int, api_port: int | None) -> list[socket.socket]:
    """The listening sockets of the studio's address and the API's (one if the same)."""
    socks = [bind_socket(host, port)]
    try:
        if api_port is not None and api_port != socks[0].getsockname()[1]:
            socks.append(bind_socket(host, api_port))
    except BaseException:
        socks[0].close()
        raise
    return socks


def _url(host: str, port: int) -> str:
    shown = f"[{host}]" if ":" in host else host
    if shown in ("0.0.0.0", "[::]"):
        shown = socket.gethostname()
    return f"http://{shown}:{port}"


class StudioService:
    """The studio and the API over one hub, on two listening sockets (module docstring).

    ``start()`` returns at once with both addresses set (``url``, ``api_url``); ``run()``
    serves in the calling thread until stopped (Ctrl+C, SIGTERM); ``stop()`` ends it. The hub is
    the caller's (closed by :func:`serve`, not here).
    """

    def __init__(
        self,
        hub: Hub,
        session_id: str,
        *,
        host: str = DEFAULT_HOST,
        port: int = DEFAULT_PORT,
        api_port: int | None = DEFAULT_API_PORT,
        token: str | None = None,
        max_upload_bytes: int = 200 * 2**20,
        sockets: list[socket.socket] | None = None,
    ) -> None:
        token = check_token(token)
        check_bind(host, token)
        self.hub = hub
        self.host = host
        self.token = token
        self.socks = list(sockets) if sockets else bind_sockets(host, port, api_port)
        try:
            # Loopback only, and keyed: the public entry is the app's proxy, behind the token
            # check, and the proxy alone has the key.
            self._scene_key = secrets.token_urlsafe(32)
            self.viser = keyed_viser_server(self._scene_key)
        except BaseException:
            for s in self.socks:
                s.close()
            raise
        from studio.ui.app import Studio

        try:
            self.studio = Studio(hub, session_id, self.viser)
        except BaseException:
            self.viser.stop()
            for s in self.socks:
                s.close()
            raise
        self.app = create_app(hub, token=token, max_upload_bytes=max_upload_bytes)
        mount_studio(self.app, self.viser.get_port(), viser_key=self._scene_key)
        self.server = make_server(self.app)
        self._thread: threading.Thread | None = None

    @property
    def port(self) -> int:
        return int(self.socks[0].getsockname()[1])

    @property
    def api_port(self) -> int:
        return int(self.socks[-1].getsockname()[1])

    @property
    def url(self) -> str:
        """The studio's address (add ``/?token=T`` once when a token is set)."""
        return _url(self.host, self.port) + "/"

    @property
    def api_url(self) -> str:
        return _url(self.host, self.api_port)

    def run(self) -> None:
        try:
            self.server.run(sockets=self.socks)
        finally:
            self.close()

    def start(self, timeout: float = 10.0) -> StudioService:
        """Serve on a thread (tests, the bench)."""
        self._thread = threading.Thread(
            target=self.server.run,
            kwargs={"sockets": self.socks},
            name="studio-serve",
            daemon=True,
        )
        self._thread.start()
        waited = 0.0
        while not self.server.started and self._thread.is_alive() and waited < timeout:
            threading.Event().wait(0.01)
            waited += 0.01
        if not self.server.started:
            self.close()
            raise RuntimeError("the studio's server did not start")
        return self

    def stop(self, timeout: float = 10.0) -> None:
        self.server.should_exit = True
        if self._thread is not None:
            self._thread.join(timeout)
        self.close()

    def close(self) -> None:
        self.studio.close()
        with contextlib.suppress(Exception), contextlib.redirect_stdout(io.StringIO()):
            self.viser.stop()
        for s in self.socks:
            s.close()

    def __enter__(self) -> StudioService:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


def serve(
    session: str | None = None,
    *,
    host: str = DEFAULT_HOST,
    port: int = DEFAULT_PORT,
    api_port: int = DEFAULT_API_PORT,
    store: str | os.PathLike[str] | None = None,
    token: str | None = None,
    max_upload_bytes: int = 200 * 2**20,
    log_level: str = "info",
    fresh: bool = False,
    stream_hosts: Sequence[str] = (),
) -> None:
    """``studio serve``: the studio and the API until Ctrl+C or SIGTERM, then save and return.

    ``token`` defaults to ``$STUDIO_TOKEN``. Off loopback without a token, or on a port that
    cannot be bound, this raises a one-line :class:`~studio.errors.ConfigError` before anything
    starts. Prints the studio's address (with ``?token=`` when a token is set) and the API's.
    ``fresh``: a new copy of an example session even when the store holds one.
    ``stream_hosts``: destinations besides loopback an arm session's UDP stream may go to
    (``--stream-to HOST[:PORT]``).
    """
    token = check_token(token if token is not None else os.environ.get("STUDIO_TOKEN"))
    check_bind(host, token)
    if port == api_port and port != 0:
        raise ConfigError(f"--port and --api-port are both {port}: give two ports", field="port")
    socks = bind_sockets(host, port, api_port)  # a busy port fails before anything is made
    try:
        hub = Hub(
            Path(store) if store is not None else None,
            max_upload_bytes=max_upload_bytes,
            stream_hosts=stream_hosts,
        )
    except BaseException:
        for sk in socks:
            sk.close()
        raise
    try:
        sid = open_session(hub, session, fresh=fresh)
        service = StudioService(
            hub,
            sid,
            host=host,
            token=token,
            max_upload_bytes=max_upload_bytes,
            sockets=socks,
        )
        _log_to_stderr(log_level)
        name = hub.session(sid)["name"]
        page = service.url + (f"?token={token}" if token else "")
        print(
            f"LfD Studio on {page} (session {name!r}, id {sid}); API on {service.api_url}/api "
            f"(docs {service.api_url}/docs); store {hub.store_dir}; token "
            f"{'required' if token else 'not required (loopback only)'}",
            flush=True,
        )
        service.run()
    finally:
        for sk in socks:  # closed already unless something failed before run()
            sk.close()
        hub.close()


def _log_to_stderr(level: str) -> None:
    logger = logging.getLogger("studio")
    if not logger.handlers:
        handler = logging.StreamHandler()
        handler.setFormatter(logging.Formatter("%(asctime)s %(name)s %(message)s"))
        logger.addHandler(handler)
    logger.setLevel(level.upper())
