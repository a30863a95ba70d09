"""Serving safely: the bearer token, the loopback rule, cross-site requests, body limits and one
log line per request.

All are plain ASGI middleware (no buffering of bodies or streams):

* :class:`SameOrigin`: against cross-site requests and DNS rebinding, which a token-less server
  on loopback is open to (any web page the operator visits can send requests to 127.0.0.1).
  (a) On a connection to a loopback address, the ``Host`` header must name loopback
  (``127.0.0.1``, any ``127.x.y.z``, ``localhost``, ``[::1]``; any port), else 421
  ``misdirected_host``: a rebound name (``evil.example`` resolving to 127.0.0.1) is refused.
  (b) A request that carries an ``Origin`` header (browsers send it on cross-origin requests,
  on every POST/PUT/PATCH/DELETE and on WebSocket upgrades) is served only when that origin is
  the server's own (the same ``scheme://host:port`` as the request's ``Host``) or one of
  ``cors_origins``; else 403 ``forbidden_origin`` (a WebSocket is closed before it is
  accepted). Scripts (curl, httpx) send no ``Origin`` and are not affected.
* :class:`TokenAuth`: with a token configured, every request but ``/api/health`` needs
  ``Authorization: Bearer T`` (compared in constant time), or the ``studio_token`` cookie that
  a browser got by opening any page once with ``?token=T`` (HttpOnly, SameSite=Strict; the
  browser studio's pages and WebSocket cannot send a header). Otherwise 401 JSON; a WebSocket
  is closed with 1008 before it is accepted.
* :class:`BodyLimit`: a ``Content-Length`` over the limit is refused before anything is read,
  and the bytes of a streamed body are counted as they arrive (413 as soon as they pass it).
* :class:`RequestLog`: ``client "METHOD /path" status duration`` (never the query string,
  which may hold the token).
"""

from __future__ import annotations

import hmac
import ipaddress
import json
import logging
import re
import time
from collections.abc import Awaitable, Callable, Iterable
from http.cookies import SimpleCookie
from typing import Any
from urllib.parse import parse_qs

from starlette.exceptions import HTTPException

from studio.errors import ConfigError
from studio.hub import human_bytes

log = logging.getLogger("studio.api")

Scope = dict[str, Any]
Message = dict[str, Any]
Receive = Callable[[], Awaitable[Message]]
Send = Callable[[Message], Awaitable[None]]
ASGIApp = Callable[[Scope, Receive, Send], Awaitable[None]]

COOKIE = "studio_token"
OPEN_PATHS = frozenset({"/api/health"})
_TOKEN_RE = re.compile(r"^[\x21-\x7e]{1,512}$")
LOOPBACK_NAMES = frozenset({"localhost", "localhost.", "ip6-localhost"})


def check_token(token: str | None) -> str | None:
    """``token`` if usable (1-512 visible ASCII characters, none of ``;,"\\``), else ConfigError."""
    if token is None or token == "":
        return None
    if not isinstance(token, str) or not _TOKEN_RE.match(token) or any(c in token for c in ';,"\\'):
        raise ConfigError(
            'token: expected 1-512 visible ASCII characters without ; , " or \\', field="token"
        )
    return token


def is_loopback(host: str) -> bool:
    """Whether ``host`` names this machine only (127.0.0.0/8, ::1, localhost)."""
    h = host.strip().strip("[]").lower()
    if h in LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(h).is_loopback
    except ValueError:
        return False


#: Shortest token accepted off loopback (anyone on the network may try to guess it).
MIN_TOKEN_CHARS = 16


def check_bind(host: str, token: str | None) -> None:
    """Refuse to serve off loopback without a token, or with one shorter than
    :data:`MIN_TOKEN_CHARS` (one-line :class:`ConfigError`)."""
    if is_loopback(host):
        return
    if not token:
        raise ConfigError(
            f"refusing to serve on {host or '0.0.0.0'} without a token: anyone who can reach it "
            "could use it; give --token T (or set STUDIO_TOKEN), or bind 127.0.0.1",
            field="token",
        )
    if len(token) < MIN_TOKEN_CHARS:
        raise ConfigError(
            f"refusing to serve on {host or '0.0.0.0'} with a {len(token)}-character token: off "
            f"loopback it needs at least {MIN_TOKEN_CHARS} (e.g. python3 -c 'import secrets; "
            "print(secrets.token_urlsafe(24))')",
            field="token",
        )


def _split_host(value: str) -> tuple[str, int | None] | None:
    """``host[:port]`` (IPv6 in brackets) → (lower-case host without brackets, port or None);
    None when it is malformed."""
    v = value.strip().lower()
    if not v or any(c in v for c in "/@?# "):
        return None
    if v.startswith("["):
        end = v.find("]")
        if end < 0:
            return None
        host, rest = v[1:end], v[end + 1 :]
        if rest and not rest.startswith(":"):
            return None
        port_text = rest[1:] if rest else ""
    else:
        host, _, port_text = v.partition(":")
        if ":" in port_text:
            return None
    if not host:
        return None
    if port_text == "":
        return host, None
    if not port_text.isdigit() or not 0 < int(port_text) < 65536:
        return None
    return host, int(port_text)


def _origin_key(origin: str) -> tuple[str, str, int] | None:
    """``scheme://host[:port]`` → (scheme, host, port with the scheme's default); None if not
    an http(s) origin (``null``, ``file://``, garbage)."""
    scheme, sep, rest = origin.strip().lower().partition("://")
    if not sep or scheme not in ("http", "https") or not rest:
        return None
    hp = _split_host(rest.rstrip("/")) if rest.count("/") <= 1 else None
    if hp is None:
        return None
    host, port = hp
    return scheme, host, port if port is not None else (443 if scheme == "https" else 80)


def _json_error(
    status: int, code: str, message: str, *headers: tuple[bytes, bytes]
) -> tuple[Message, Message]:
    """The ASGI messages of an error body (``{"error": {...}}``), with extra ``headers``."""
    body = json.dumps({"error": {"code": code, "message": message, "field": None}}).encode()
    start = {
        "type": "http.response.start",
        "status": status,
        "headers": [
            (b"content-type", b"application/json"),
            (b"content-length", str(len(body)).encode()),
            *headers,
        ],
    }
    return start, {"type": "http.response.body", "body": body}


class SameOrigin:
    """The Host and Origin checks against cross-site requests (module docstring).

    ``cors_origins``: the other origins allowed (those given to CORS). ``loopback``: whether
    the server is bound to loopback (True/False), or None to judge each connection by the
    local address it arrived on (ASGI ``scope["server"]``).
    """

    def __init__(
        self, app: ASGIApp, *, cors_origins: Iterable[str] = (), loopback: bool | None = None
    ) -> None:
        self.app = app
        self.allowed = {k for k in (_origin_key(o) for o in cors_origins) if k is not None}
        self.loopback = loopback

    def _on_loopback(self, scope: Scope) -> bool:
        if self.loopback is not None:
            return self.loopback
        server = scope.get("server")
        return bool(server) and is_loopback(str(server[0]))

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        headers = {k.lower(): v for k, v in scope.get("headers", [])}
        host_header = headers.get(b"host", b"").decode("latin-1")
        host = _split_host(host_header) if host_header else None
        refusal: tuple[int, str, str] | None = None
        if host_header and self._on_loopback(scope) and (host is None or not is_loopback(host[0])):
            refusal = (
                421,
                "misdirected_host",
                f"Host {host_header[:100]!r} is not this server's: on loopback it answers "
                "127.0.0.1, localhost or [::1] only (a DNS-rebinding guard)",
            )
        origin = headers.get(b"origin")
        if refusal is None and origin is not None:
            text = origin.decode("latin-1")
            key = _origin_key(text)
            secure = scope.get("scheme") in ("https", "wss")
            own = None
            if host is not None:
                own = (
                    "https" if secure else "http",
                    host[0],
                    host[1] if host[1] is not None else (443 if secure else 80),
                )
            if key is None or (key != own and key not in self.allowed):
                refusal = (
                    403,
                    "forbidden_origin",
                    f"requests from the origin {text[:100]!r} are not allowed: only this "
                    "server's own pages and the --cors-origin origins may call it",
                )
        if refusal is None:
            await self.app(scope, receive, send)
            return
        status, code, message = refusal
        if scope["type"] == "websocket":
            await send({"type": "websocket.close", "code": 1008, "reason": code})
            return
        for m in _json_error(status, code, message):
            await send(m)


class TokenAuth:
    """Bearer-token (or cookie) check on every request but the open paths (module docstring)."""

    def __init__(self, app: ASGIApp, token: str, *, open_paths: Iterable[str] = OPEN_PATHS):
        self.app = app
        self.token = token.encode()
        self.open_paths = frozenset(open_paths)

    def _ok(self, candidate: str | None) -> bool:
        if not candidate:
            return False
        return hmac.compare_digest(candidate.encode("utf-8", "replace"), self.token)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket") or scope.get("path") in self.open_paths:
            await self.app(scope, receive, send)
            return
        headers = {k.lower(): v for k, v in scope.get("headers", [])}
        auth = headers.get(b"authorization", b"").decode("latin-1")
        scheme, _, given = auth.partition(" ")
        if scheme.lower() == "bearer" and self._ok(given.strip()):
            await self.app(scope, receive, send)
            return
        cookie = headers.get(b"cookie", b"").decode("latin-1")
        if cookie:
            try:
                jar = SimpleCookie(cookie)
            except Exception:  # a malformed Cookie header is just not a token
                jar = SimpleCookie()
            if COOKIE in jar and self._ok(jar[COOKIE].value):
                await self.app(scope, receive, send)
                return
        query = parse_qs(scope.get("query_string", b"").decode("latin-1"))
        if (
            scope["type"] == "http"
            and scope.get("method") == "GET"
            and self._ok((query.get("token") or [""])[0])
        ):
            # Opened once with ?token=T: the browser keeps it as a cookie for every later
            # request and the WebSocket (which cannot carry a header).
            value = f"{COOKIE}={self.token.decode()}; HttpOnly; SameSite=Strict; Path=/"

            async def send_with_cookie(message: Message) -> None:
                if message["type"] == "http.response.start":
                    message = {
                        **message,
                        "headers": [*message.get("headers", []), (b"set-cookie", value.encode())],
                    }
                await send(message)

            await self.app(scope, receive, send_with_cookie)
            return
        if scope["type"] == "websocket":
            await send({"type": "websocket.close", "code": 1008, "reason": "unauthorized"})
            return
        message = "this server needs 'Authorization: Bearer <token>'"
        if auth:
            message = "the bearer token is wrong"
        challenge = (b"www-authenticate", b'Bearer realm="lfd-studio"')
        for m in _json_error(401, "unauthorized", message, challenge):
            await send(m)


class _TooLarge(HTTPException):
    def __init__(self, shown: str) -> None:
        super().__init__(413, f"the request body is over the {shown} limit")


class BodyLimit:
    """Request body limits, checked before and while the body is read (module docstring).

    ``upload_limit`` applies to paths matching ``upload_paths``, ``limit`` to the others;
    ``upload_shown`` is the upload limit messages name (without the multipart framing's room).
    ``path_limits`` ``[(pattern, limit)]`` come first: a JSON body that may be larger (a
    kinesthetic demonstration's 100 000 samples).
    """

    def __init__(
        self,
        app: ASGIApp,
        *,
        limit: int,
        upload_limit: int,
        upload_paths: re.Pattern[str],
        upload_shown: int | None = None,
        path_limits: tuple[tuple[re.Pattern[str], int], ...] = (),
    ) -> None:
        self.app = app
        self.path_limits = tuple(path_limits)
        self.limit = limit
        self.upload_limit = upload_limit
        self.upload_paths = upload_paths
        self.upload_shown = upload_limit if upload_shown is None else upload_shown

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        path = scope.get("path", "")
        upload = bool(self.upload_paths.match(path))
        limit = self.upload_limit if upload else self.limit
        shown = human_bytes(self.upload_shown if upload else self.limit)
        for pattern, special in self.path_limits:
            if pattern.match(path):
                limit, shown = special, human_bytes(special)
                break
        for k, v in scope.get("headers", []):
            if k.lower() == b"content-length":
                try:
                    declared = int(v)
                except ValueError:
                    declared = -1
                if declared < 0:
                    await _send_error(send, 400, "bad_request", "invalid Content-Length header")
                    return
                if declared > limit:
                    await _send_error(send, 413, "too_large", str(_TooLarge(shown).detail))
                    return
        seen = 0

        async def counting_receive() -> Message:
            nonlocal seen
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > limit:
                    # An HTTPException passes through the framework's body parsing unchanged,
                    # so the error handlers answer 413; the rest of the body is never read.
                    raise _TooLarge(shown)
            return message

        await self.app(scope, counting_receive, send)


async def _send_error(send: Send, status: int, code: str, message: str) -> None:
    for m in _json_error(status, code, message, (b"connection", b"close")):
        await send(m)


class RequestLog:
    """One log line per request, when its response ends (streams: when they close)."""

    def __init__(self, app: ASGIApp, logger: logging.Logger = log) -> None:
        self.app = app
        self.log = logger

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        t0 = time.perf_counter()
        status = 0

        async def send_logged(message: Message) -> None:
            nonlocal status
            if message["type"] == "http.response.start":
                status = int(message["status"])
            elif message["type"] == "websocket.accept":
                status = 101
            elif message["type"] == "websocket.close" and not status:
                status = 403
            await send(message)

        try:
            await self.app(scope, receive, send_logged)
        finally:
            client = scope.get("client") or ("-", 0)
            raw = scope.get("raw_path") or scope.get("path", "").encode()
            path = raw.decode("latin-1")[:300].split("?", 1)[0]
            method = scope.get("method", "WS")
            ms = (time.perf_counter() - t0) * 1e3
            self.log.info('%s "%s %s" %s %.1fms', client[0], method, path, status or 500, ms)
