"""The annotation page's HTTP side: a small Starlette app over :class:`AnnotationStore`.

Routes (the JSON API is what the page uses and what the tests drive):

* ``GET /``: the page; ``GET /static/…``: its script and style.
* ``GET /api/dataset``: schema, version, coverage, every episode's task, state, values and suggestion.
* ``GET /api/episodes/{n}``: one episode, with a video segment (url, start, end) per camera.
* ``PUT /api/episodes/{n}`` ``{"values": {class: value | null}, "version": v}`` (``v``: the episode's version
  as last read or returned): 200 with its new version and every episode's state, 400 for a value the schema
  rejects, 409 when that episode (or the schema) changed on disk since ``v``; other episodes may have.
* ``GET /videos/{id}``: a dataset mp4, with HTTP range requests so the browser seeks inside the file
  that many episodes share.

Errors are JSON ``{"error": message}`` naming the episode, class or value. A server listening beyond
localhost requires a token on every request (:class:`TokenGate`).
"""

from __future__ import annotations

import hmac
import secrets
import socket
from pathlib import Path

from starlette.applications import Starlette
from starlette.concurrency import run_in_threadpool
from starlette.datastructures import MutableHeaders
from starlette.middleware import Middleware
from starlette.middleware.trustedhost import TrustedHostMiddleware
from starlette.requests import Request
from starlette.responses import FileResponse, JSONResponse, Response
from starlette.routing import Mount, Route
from starlette.staticfiles import StaticFiles

from conceptact.annotator.store import AnnotationStore, ConflictError

STATIC_DIR = Path(__file__).with_name("static")


def _error(status: int, message: str, **extra) -> JSONResponse:
    return JSONResponse({"error": message, **extra}, status_code=status)


def _episode_number(request: Request) -> int | JSONResponse:
    text = request.path_params["episode"]
    if not (text.isascii() and text.isdigit()):
        return _error(404, f"episode {text!r} is not an episode index")
    return int(text)


LOCAL_HOSTS = ("127.0.0.1", "localhost")  # Starlette's host check cuts "[::1]:port" at the first colon
TOKEN_COOKIE = "conceptact_token"


class TokenGate:
    """Every request must carry the server's token: in the URL (``?token=``, first visit: it is then set as a
    cookie, as Jupyter does) or in that cookie. Anything else gets 403, the page, API and videos alike.
    """

    def __init__(self, app, token: str):
        self.app, self.token = app, token

    def _valid(self, given: str | None) -> bool:
        return given is not None and hmac.compare_digest(given.encode(), self.token.encode())

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        request = Request(scope)
        if self._valid(request.query_params.get("token")):

            async def send_with_cookie(message):
                if message["type"] == "http.response.start":
                    cookie = f"{TOKEN_COOKIE}={self.token}; Path=/; HttpOnly; SameSite=Strict"
                    MutableHeaders(scope=message).append("set-cookie", cookie)
                await send(message)

            return await self.app(scope, receive, send_with_cookie)
        if self._valid(request.cookies.get(TOKEN_COOKIE)):
            return await self.app(scope, receive, send)
        message = "this annotator needs its token: open the URL it printed (…/?token=…)"
        await JSONResponse({"error": message}, status_code=403)(scope, receive, send)


def create_app(
    store: AnnotationStore, allowed_hosts: tuple[str, ...] | list[str] = LOCAL_HOSTS, token: str | None = None
) -> Starlette:
    """The app serving ``store``'s dataset (one dataset per server).

    ``allowed_hosts``: the ``Host`` headers answered (others get 400), so a web page elsewhere cannot reach
    the annotator through DNS rebinding; ``["*"]`` when the user chose to listen beyond localhost.
    ``token``: required of every request (:class:`TokenGate`); None: none (localhost, or ``--no-token``).
    """

    def page(request: Request) -> Response:
        return FileResponse(STATIC_DIR / "index.html", headers={"Cache-Control": "no-store"})

    def dataset(request: Request) -> Response:
        try:
            return JSONResponse(store.overview())
        except (ConflictError, ValueError) as err:
            return _error(409, str(err), conflict=True)

    def get_episode(request: Request) -> Response:
        ep = _episode_number(request)
        if isinstance(ep, Response):
            return ep
        try:
            return JSONResponse(store.episode(ep))
        except IndexError as err:
            return _error(404, str(err))
        except (ConflictError, ValueError) as err:
            return _error(409, str(err), conflict=True)

    async def put_episode(request: Request) -> Response:
        ep = _episode_number(request)
        if isinstance(ep, Response):
            return ep
        try:
            body = await request.json()
        except ValueError:
            return _error(400, "request body must be JSON {'values': {...}, 'version': ...}")
        if not isinstance(body, dict) or not isinstance(body.get("version"), str):
            return _error(400, "request body must be an object with 'values' and 'version' (a string)")
        try:  # file I/O under the store's lock: off the event loop, which keeps streaming video
            result = await run_in_threadpool(store.set_values, ep, body.get("values"), body["version"])
        except IndexError as err:
            return _error(404, str(err))
        except ConflictError as err:
            return _error(409, str(err), conflict=True)
        except ValueError as err:
            return _error(400, f"episode {ep}: {err}")
        return JSONResponse(result)

    def video(request: Request) -> Response:
        try:
            path = store.video_file(int(request.path_params["file_id"]))
        except IndexError as err:
            return _error(404, str(err))
        if not path.is_file():
            return _error(404, f"{path}: video file not found")
        return FileResponse(path, media_type="video/mp4")

    middleware = [Middleware(TrustedHostMiddleware, allowed_hosts=list(allowed_hosts))]
    if token is not None:
        middleware.append(Middleware(TokenGate, token=token))
    return Starlette(
        middleware=middleware,
        routes=[
            Route("/", page),
            Route("/api/dataset", dataset),
            Route("/api/episodes/{episode}", get_episode, methods=["GET"]),
            Route("/api/episodes/{episode}", put_episode, methods=["PUT"]),
            Route("/videos/{file_id:int}", video),
            Mount("/static", StaticFiles(directory=STATIC_DIR), name="static"),
        ],
    )


def bind(host: str, port: int) -> socket.socket:
    """A listening socket, or an ``OSError`` naming the address (port 0: any free port)."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((host, port))
    except OSError as err:
        sock.close()
        raise OSError(f"cannot listen on {host}:{port} ({err.strerror}); pass another --port") from None
    sock.listen(128)
    return sock


def url_of(sock: socket.socket, token: str | None = None) -> str:
    host, port = sock.getsockname()[:2]
    host = f"[{host}]" if ":" in host else host
    return f"http://{host}:{port}/" + (f"?token={token}" if token else "")


def new_token() -> str:
    return secrets.token_urlsafe(24)


def make_server(store: AnnotationStore, host: str = "127.0.0.1", log_level: str = "warning", token: str | None = None):
    """A uvicorn server for the app; run it with ``server.run(sockets=[bind(host, port)])``."""
    import uvicorn

    hosts = LOCAL_HOSTS if host in LOCAL_HOSTS else ["*"]
    app = create_app(store, hosts, token=token)
    return uvicorn.Server(uvicorn.Config(app, log_level=log_level, access_log=False))


__all__ = ["create_app", "bind", "url_of", "make_server"]
