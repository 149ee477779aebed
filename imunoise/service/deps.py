"""Shared request plumbing: state access, bearer-token check, request-body budgets.

Two ASGI middlewares run before any route reads a byte of the body:

* :class:`RequireToken` answers 401 to every writing request (POST, PUT, PATCH, DELETE)
  without the configured bearer token, so an unauthenticated client cannot make the server
  read (or buffer) its body;
* :class:`BodyLimit` answers 413 once a body passes the budget of its endpoint (the upload
  limit for ``POST /recordings``, the small JSON limit everywhere else), while streaming.

:func:`require_token` stays as the per-route dependency (defence in depth, and the OpenAPI
security note); both use :func:`token_matches`.
"""

from __future__ import annotations

import hmac
import json
from collections.abc import Mapping
from typing import Any

from fastapi import HTTPException, Request
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from imunoise.service.settings import Settings
from imunoise.service.store import Store

__all__ = ["WRITE_METHODS", "BodyLimit", "BodyTooLarge", "RequireToken", "require_token",
           "settings_of", "store_of", "token_matches"]

#: HTTP methods that change state: they need the token when one is configured.
WRITE_METHODS: frozenset[str] = frozenset({"POST", "PUT", "PATCH", "DELETE"})

_UNAUTHORIZED = ("a bearer token is required: send "
                 "'Authorization: Bearer <IMUNOISE_API_TOKEN>'")


def store_of(request: Request) -> Store:
    """The app's store."""
    store: Store = request.app.state.store
    return store


def settings_of(request: Request) -> Settings:
    """The app's settings."""
    settings: Settings = request.app.state.settings
    return settings


def executor_of(request: Request) -> Any:
    """The app's job executor."""
    return request.app.state.executor


def token_matches(header: str, token: str | None) -> bool:
    """Whether an ``Authorization`` header value carries ``token`` (always, if none is set).

    Parameters
    ----------
    header : str
        The header value as Starlette gives it (bytes decoded as latin-1); "" when absent.
    token : str or None
        The configured token; None or "" leaves the service open.

    Returns
    -------
    bool
        True when no token is configured or the header is ``Bearer <token>`` (scheme case
        insensitive), compared in constant time.
    """
    if not token:
        return True
    scheme, _, given = header.partition(" ")
    # compare bytes: compare_digest refuses non-ASCII str, and a header may carry any byte
    # (Starlette decodes header values as latin-1, so this gives back the bytes sent)
    sent = given.strip().encode("latin-1", "replace")
    ok = hmac.compare_digest(sent, token.encode("utf-8"))
    return scheme.lower() == "bearer" and ok


def require_token(request: Request) -> None:
    """Writing endpoints need ``Authorization: Bearer TOKEN`` when a token is configured.

    Raises
    ------
    HTTPException
        401 with ``WWW-Authenticate: Bearer`` when the token is missing or wrong.
    """
    if not token_matches(request.headers.get("authorization", ""),
                         settings_of(request).api_token):
        raise HTTPException(status_code=401, detail=_UNAUTHORIZED,
                            headers={"WWW-Authenticate": "Bearer"})


async def _send_json(send: Send, status: int, detail: str,
                     extra: tuple[tuple[bytes, bytes], ...] = ()) -> None:
    """Send a complete ``{"detail": ...}`` response that closes the connection."""
    body = json.dumps({"detail": detail}).encode()
    await send({"type": "http.response.start", "status": status,
                "headers": [(b"content-type", b"application/json"),
                            (b"content-length", str(len(body)).encode()),
                            (b"connection", b"close"), *extra]})
    await send({"type": "http.response.body", "body": body})


class RequireToken:
    """ASGI middleware: 401 for a writing request without the token, before its body is read.

    Parameters
    ----------
    app : ASGIApp
        The wrapped application.
    token : str or None
        The configured token; None or "" lets every request through (an open service).
    methods : frozenset of str
        The methods that need the token (default :data:`WRITE_METHODS`), on every path.
    """

    def __init__(self, app: ASGIApp, token: str | None,
                 methods: frozenset[str] = WRITE_METHODS) -> None:
        self.app = app
        self.token = token
        self.methods = methods

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if (scope["type"] != "http" or not self.token
                or str(scope.get("method", "")).upper() not in self.methods):
            await self.app(scope, receive, send)
            return
        raw = next((v for k, v in scope.get("headers") or [] if k.lower() == b"authorization"),
                   b"")
        if token_matches(raw.decode("latin-1"), self.token):
            await self.app(scope, receive, send)
            return
        # the body is never received: uvicorn stops reading the socket once its small buffer
        # is full, and closes the connection after this response
        await _send_json(send, 401, _UNAUTHORIZED, ((b"www-authenticate", b"Bearer"),))


class BodyTooLarge(Exception):
    """Raised from ``receive`` once a request body passes the limit (see :class:`BodyLimit`).

    Code that reads the body and catches broad exceptions (a form parser, say) must let this
    one through, so that the middleware can answer 413.
    """


class BodyLimit:
    """ASGI middleware: 413 before a request body is read past its endpoint's budget.

    A declared Content-Length above the limit is refused at once; otherwise the bytes are
    counted as they arrive and the request is cut off with 413 as soon as the limit is passed.

    Parameters
    ----------
    app : ASGIApp
        The wrapped application.
    limit : int
        Budget of every path not in ``per_path``, bytes.
    setting : str
        The setting that sets ``limit``, named in the 413 message.
    per_path : mapping of str to (int, str), optional
        Exact paths with their own budget and setting name (the upload endpoint).
    """

    def __init__(self, app: ASGIApp, limit: int, setting: str = "IMUNOISE_MAX_UPLOAD_MB",
                 per_path: Mapping[str, tuple[int, str]] | None = None) -> None:
        self.app = app
        self.limit = limit
        self.setting = setting
        self.per_path = dict(per_path or {})

    def budget(self, path: str) -> tuple[int, str]:
        """The budget (bytes) and setting name of ``path``."""
        return self.per_path.get(path.rstrip("/") or "/", (self.limit, self.setting))

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        limit, setting = self.budget(str(scope.get("path", "")))
        declared = dict(scope.get("headers") or []).get(b"content-length")
        if declared is not None and declared.isdigit() and int(declared) > limit:
            await self._refuse(send, limit, setting)
            return
        seen = 0
        started = over = forwarded = False  # response begun; limit passed; app's own start

        async def counting_receive() -> Message:
            nonlocal seen, over
            if over:
                raise BodyTooLarge(f"request body larger than {limit} bytes")
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > limit:
                    over = True
                    raise BodyTooLarge(f"request body larger than {limit} bytes")
            return message

        async def tracking_send(message: Message) -> None:
            nonlocal started, forwarded
            if over and not started:
                # the app caught BodyTooLarge and answers something else (FastAPI turns any
                # failing body read of a JSON route into a 400): the answer is 413
                if message["type"] == "http.response.start":
                    started = True
                    await self._refuse(send, limit, setting)
                return
            if over and message["type"] == "http.response.body" and not forwarded:
                return  # the rest of the app's replaced answer
            if message["type"] == "http.response.start":
                started = forwarded = True
            await send(message)

        try:
            await self.app(scope, counting_receive, tracking_send)
        except BodyTooLarge:
            if not started:
                await self._refuse(send, limit, setting)

    @staticmethod
    async def _refuse(send: Send, limit: int, setting: str) -> None:
        mb = limit / (1024 * 1024)
        await _send_json(send, 413, f"request body too large: more than {mb:g} MiB "
                                    f"({limit} bytes, {setting})")
