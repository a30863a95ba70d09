"""The app factory: the FastAPI app over a hub, with errors, auth, limits, CORS and logging.

``create_app`` does not own the hub: whoever made it closes it (``serve`` does; the browser
studio shares one hub between this app and its scene). More routes can be added to the app it
returns (the browser studio serves its page and WebSocket through it), and they are behind the
same token check.
"""

from __future__ import annotations

import re
from collections.abc import AsyncIterator, Sequence
from contextlib import asynccontextmanager
from pathlib import Path

from fastapi import FastAPI
from starlette.middleware.cors import CORSMiddleware

from studio import __version__
from studio.api.auth import BodyLimit, RequestLog, SameOrigin, TokenAuth, check_token
from studio.api.errors import install_error_handlers
from studio.api.routes import make_router
from studio.api.sse import Streams
from studio.errors import ConfigError
from studio.hub import DEFAULT_MAX_UPLOAD_BYTES, Hub

#: Paths whose bodies are uploads (the upload limit applies; other bodies get JSON_LIMIT).
UPLOAD_PATHS = re.compile(r"^/api/sessions/(import|[^/]+/recordings(/[^/]+/video)?)$")
#: Limit of every other request body (JSON).
JSON_LIMIT = 4 * 2**20
#: JSON bodies that may be larger: a kinesthetic demonstration of up to 100 000 samples of
#: 8 numbers (about 200 bytes each as JSON at full precision).
LARGE_JSON_PATHS: tuple[tuple[re.Pattern[str], int], ...] = (
    (re.compile(r"^/api/sessions/[^/]+/arm/kinesthetic$"), 32 * 2**20),
)
#: Room for the multipart framing around an upload of the configured size.
MULTIPART_SLACK = 64 * 2**10

DESCRIPTION = """\
LfD Studio's headless API: sessions (recordings, demonstrations, parameters, results), learning
and tracking, over the same hub as the browser studio. Errors are
`{"error": {"code", "message", "field"}}`. See docs/api.md for the whole flow.
"""


def create_app(
    hub: Hub,
    *,
    token: str | None = None,
    max_upload_bytes: int = DEFAULT_MAX_UPLOAD_BYTES,
    cors_origins: Sequence[str] = (),
    keepalive_s: float = 15.0,
    loopback: bool | None = None,
) -> FastAPI:
    """The API app over ``hub``.

    Parameters
    ----------
    token
        When given, every request but ``/api/health`` needs ``Authorization: Bearer TOKEN``.
    max_upload_bytes
        The largest upload (recording or session file); the hub's own limit is set to it too.
    cors_origins
        Origins allowed to call from a browser page (none by default: CORS closed).
    keepalive_s
        Seconds between keep-alive comments on event streams.
    loopback
        Whether the server is bound to loopback (then the ``Host`` header must name loopback:
        :class:`~studio.api.auth.SameOrigin`); None (the default): judged per connection from
        the local address it arrived on.
    """
    token = check_token(token)
    if (
        isinstance(max_upload_bytes, bool)
        or not isinstance(max_upload_bytes, int)
        or (max_upload_bytes < 1)
    ):
        raise ConfigError("max_upload_bytes: expected a positive integer", field="max_upload_bytes")
    hub.max_upload_bytes = max_upload_bytes
    streams = Streams()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        yield
        streams.close()

    app = FastAPI(
        title="LfD Studio API",
        version=__version__,
        description=DESCRIPTION,
        lifespan=lifespan,
        separate_input_output_schemas=False,
        docs_url=None,  # served below from the installed swagger-ui assets (no CDN)
    )
    app.state.hub = hub
    app.state.token = token
    app.state.streams = streams
    install_error_handlers(app)
    install_docs(app)
    app.include_router(make_router(hub, streams, keepalive_s=keepalive_s))
    # Added innermost first: the request log wraps everything, CORS answers preflights before
    # the token check (a browser sends none on them), the body limit is closest to the routes.
    app.add_middleware(
        BodyLimit,
        limit=JSON_LIMIT,
        upload_limit=max_upload_bytes + MULTIPART_SLACK,
        upload_paths=UPLOAD_PATHS,
        upload_shown=max_upload_bytes,
        path_limits=LARGE_JSON_PATHS,
    )
    if token is not None:
        app.add_middleware(TokenAuth, token=token)
    if cors_origins:
        app.add_middleware(
            CORSMiddleware,
            allow_origins=list(cors_origins),
            allow_methods=["GET", "POST", "PUT", "PATCH", "DELETE"],
            allow_headers=["Authorization", "Content-Type"],
        )
    # Outside CORS: a request from an origin that is not allowed never reaches a route.
    app.add_middleware(SameOrigin, cors_origins=tuple(cors_origins), loopback=loopback)
    app.add_middleware(RequestLog)
    return app


def install_docs(app: FastAPI) -> None:
    """``/docs``: Swagger UI from the ``swagger-ui-bundle`` package's files, so the page works
    offline (FastAPI's default loads it from a CDN); FastAPI's CDN page if it is missing."""
    from fastapi.openapi.docs import get_swagger_ui_html
    from fastapi.responses import FileResponse, HTMLResponse

    try:
        from swagger_ui_bundle import swagger_ui_path
    except ImportError:  # pragma: no cover - a dependency; the CDN page beats none
        swagger_ui_path = None
    folder = Path(swagger_ui_path) if swagger_ui_path else None
    local = folder is not None and all((folder / n).is_file() for n in DOCS_ASSETS)

    @app.get("/docs", include_in_schema=False)
    async def docs() -> HTMLResponse:
        if not local:
            return get_swagger_ui_html(openapi_url="/openapi.json", title=f"{app.title} docs")
        return get_swagger_ui_html(
            openapi_url="/openapi.json",
            title=f"{app.title} docs",
            swagger_js_url="/docs/assets/swagger-ui-bundle.js",
            swagger_css_url="/docs/assets/swagger-ui.css",
            swagger_favicon_url="/docs/assets/favicon-32x32.png",
        )

    @app.get("/docs/assets/{name}", include_in_schema=False)
    async def docs_asset(name: str) -> FileResponse:
        if not local or name not in DOCS_ASSETS:
            from starlette.exceptions import HTTPException

            raise HTTPException(404, f"no such file: /docs/assets/{name[:80]}")
        assert folder is not None
        return FileResponse(folder / name, media_type=DOCS_ASSETS[name])


#: The Swagger UI files ``/docs`` serves (name → media type).
DOCS_ASSETS: dict[str, str] = {
    "swagger-ui-bundle.js": "text/javascript",
    "swagger-ui.css": "text/css",
    "favicon-32x32.png": "image/png",
}


def close_streams(app: FastAPI) -> None:
    """End the app's open event streams (a server shutting down)."""
    streams = getattr(app.state, "streams", None)
    if streams is not None:
        streams.close()
