"""Shared request plumbing: state access, bearer-token check, upload size limit."""

from __future__ import annotations

import hmac
from typing import Any

from fastapi import HTTPException, Request
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from imunoise.service.settings import Settings
from imunoise.service.store import Store

__all__ = ["BodyLimit", "BodyTooLarge", "require_token", "settings_of", "store_of"]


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


def require_token(request: Request) -> None:
    """Writing endpoints need ``Authorization: Bearer TOKEN`` when a token is configured."""
    token = settings_of(request).api_token
    if not token:
        return
    header = request.headers.get("authorization", "")
    scheme, _, given = header.partition(" ")
    # compare bytes: compare_digest refuses non-ASCII str, and a header may carry any byte
    # (Starlette decodes header values as latin-1, so this gives back the bytes sent)
    sent = given.strip().encode("latin-1", "replace")
    if scheme.lower() != "bearer" or not hmac.compare_digest(sent, token.encode("utf-8")):
        raise HTTPException(status_code=401, detail="a bearer token is required: send "
                            "'Authorization: Bearer <IMUNOISE_API_TOKEN>'",
                            headers={"WWW-Authenticate": "Bearer"})


class BodyTooLarge(Exception):
    """Raised from ``receive`` once a request body passes the limit (see :class:`BodyLimit`).

    Code that reads the body and catches broad exceptions (a form parser, say) must let this
    one through, so that the middleware can answer 413.
    """


class BodyLimit:
    """ASGI middleware: 413 before a request body is read past ``limit`` bytes.

    A declared Content-Length above the limit is refused at once; otherwise the bytes are
    counted as they arrive and the request is cut off with 413 as soon as the limit is passed.
    """

    def __init__(self, app: ASGIApp, limit: int) -> None:
        self.app = app
        self.limit = limit

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        declared = dict(scope.get("headers") or []).get(b"content-length")
        if declared is not None and declared.isdigit() and int(declared) > self.limit:
            await self._refuse(send, int(declared))
            return
        seen = 0
        started = False

        async def counting_receive() -> Message:
            nonlocal seen
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > self.limit:
                    raise BodyTooLarge(f"request body larger than {self.limit} bytes")
            return message

        async def tracking_send(message: Message) -> None:
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        try:
            await self.app(scope, counting_receive, tracking_send)
        except BodyTooLarge:
            if not started:
                await self._refuse(send, seen)

    async def _refuse(self, send: Send, size: int) -> None:
        mb = self.limit / (1024 * 1024)
        body = (f'{{"detail": "request body too large: more than {mb:g} MiB '
                f'(IMUNOISE_MAX_UPLOAD_MB)"}}').encode()
        await send({"type": "http.response.start", "status": 413,
                    "headers": [(b"content-type", b"application/json"),
                                (b"content-length", str(len(body)).encode()),
                                (b"connection", b"close")]})
        await send({"type": "http.response.body", "body": body})
