"""Running the API: ``serve`` (the ``studio api`` command) and :class:`ServerThread` (tests, the
bench, and the browser studio, which runs it beside its scene).

uvicorn waits for open responses before it shuts down, and an event stream never ends by
itself, so the server here ends the app's streams first (:func:`~studio.api.app.close_streams`).
"""

from __future__ import annotations

import logging
import os
import socket
import sys
import threading
from collections.abc import Sequence
from pathlib import Path
from types import FrameType
from typing import Any

import uvicorn
from fastapi import FastAPI

from studio.api.app import close_streams, create_app
from studio.api.auth import check_bind, check_token, is_loopback
from studio.errors import ConfigError
from studio.hub import DEFAULT_MAX_UPLOAD_BYTES, Hub

log = logging.getLogger("studio.api")

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8000


class _Server(uvicorn.Server):
    """uvicorn that ends the app's event streams before waiting for connections to close."""

    def __init__(self, config: uvicorn.Config, app: FastAPI) -> None:
        super().__init__(config)
        self._app = app

    async def shutdown(self, sockets: list[socket.socket] | None = None) -> None:
        close_streams(self._app)
        await super().shutdown(sockets)

    def handle_exit(self, sig: int, frame: FrameType | None) -> None:
        super().handle_exit(sig, frame)
        # uvicorn raises the signal again once it has stopped, which would kill the process
        # before the hub has saved; serve() returns instead and its caller exits.
        self._captured_signals.clear()


def bind_socket(host: str, port: int) -> socket.socket:
    """A listening socket on ``host:port`` (port 0: a free one), or a one-line ConfigError."""
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    except (OSError, UnicodeError) as exc:
        raise ConfigError(f"--host {host}: cannot resolve ({exc})", field="host") from None
    family, _, _, _, addr = infos[0]
    sock = socket.socket(family, socket.SOCK_STREAM)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        # Inherited by the accepted connections: without it a response's head and body (two
        # writes) wait out the client's delayed ACK, 40 ms a request (measured).
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        sock.bind(addr)
        sock.listen(2048)
    except OSError as exc:
        sock.close()
        raise ConfigError(
            f"cannot listen on {host}:{port} ({exc.strerror or exc})", field="port"
        ) from None
    sock.set_inheritable(True)
    return sock


def make_server(app: FastAPI, *, log_level: str = "warning", **config: Any) -> uvicorn.Server:
    """A uvicorn server for ``app`` (run it with ``.run(sockets=[bind_socket(...)])``)."""
    cfg = uvicorn.Config(
        app,
        log_level=log_level,
        access_log=False,  # the app logs one line per request itself
        lifespan="on",
        timeout_graceful_shutdown=5,
        **config,
    )
    return _Server(cfg, app)


class ServerThread:
    """A uvicorn server for ``app`` on a thread: ``with ServerThread(app) as srv: srv.url``."""

    def __init__(self, app: FastAPI, *, host: str = DEFAULT_HOST, port: int = 0) -> None:
        self.app = app
        self.host = host
        self.sock = bind_socket(host, port)
        self.port: int = self.sock.getsockname()[1]
        self.server = make_server(app)
        self.thread = threading.Thread(
            target=self.server.run, kwargs={"sockets": [self.sock]}, name="studio-api", daemon=True
        )

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}"

    def start(self, timeout: float = 10.0) -> ServerThread:
        self.thread.start()
        deadline = timeout
        step = 0.01
        while not self.server.started and self.thread.is_alive() and deadline > 0:
            threading.Event().wait(step)
            deadline -= step
        if not self.server.started:
            raise RuntimeError("the API server did not start")
        return self

    def stop(self, timeout: float = 10.0) -> None:
        self.server.should_exit = True
        self.thread.join(timeout)
        self.sock.close()

    def __enter__(self) -> ServerThread:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


def serve(
    *,
    host: str = DEFAULT_HOST,
    port: int = DEFAULT_PORT,
    store: str | os.PathLike[str] | None = None,
    token: str | None = None,
    max_upload_bytes: int = DEFAULT_MAX_UPLOAD_BYTES,
    cors_origins: Sequence[str] = (),
    log_level: str = "info",
    stream_hosts: Sequence[str] = (),
) -> None:
    """``studio api``: serve the API until Ctrl+C or SIGTERM, then save everything and return.

    ``token`` defaults to ``$STUDIO_TOKEN``. Off loopback without a token, and on a port that
    cannot be bound, this raises a one-line :class:`~studio.errors.ConfigError` before anything
    starts. Prints one line with the address, the docs address, the store and whether a token
    is needed; logs one line per request (logger ``studio.api``) to stderr. ``stream_hosts``:
    destinations besides loopback an arm session's UDP stream may go to (``--stream-to``).
    """
    token = check_token(token if token is not None else os.environ.get("STUDIO_TOKEN"))
    check_bind(host, token)
    sock = bind_socket(host, port)
    try:
        hub = Hub(
            Path(store) if store is not None else None,
            max_upload_bytes=max_upload_bytes,
            stream_hosts=stream_hosts,
        )
    except BaseException:
        sock.close()
        raise
    try:
        app = create_app(
            hub,
            token=token,
            max_upload_bytes=max_upload_bytes,
            cors_origins=cors_origins,
            loopback=is_loopback(host),
        )
        _log_to_stderr(log_level)
        shown = f"[{host}]" if ":" in host else host
        url = f"http://{shown}:{sock.getsockname()[1]}"
        print(
            f"LfD Studio API on {url} (docs {url}/docs), store {hub.store_dir}, "
            f"token {'required' if token else 'not required (loopback only)'}",
            flush=True,
        )
        make_server(app, log_level="warning").run(sockets=[sock])
    finally:
        sock.close()
        hub.close()


def _log_to_stderr(level: str) -> None:
    logger = logging.getLogger("studio")
    if not logger.handlers:
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(logging.Formatter("%(asctime)s %(name)s %(message)s"))
        logger.addHandler(handler)
    logger.setLevel(level.upper())
