"""The token and body-budget middlewares at the ASGI level (real-server cases:
tests/integration/test_service_budget.py)."""

from __future__ import annotations

import asyncio
import json
from collections.abc import Awaitable, Callable
from typing import Any

import pytest
from starlette.types import Message

from imunoise.service.deps import BodyLimit, BodyTooLarge, RequireToken, token_matches

Send = Callable[[Message], Awaitable[None]]


def scope(method: str = "POST", path: str = "/process-noise",
          headers: list[tuple[bytes, bytes]] | None = None) -> dict[str, Any]:
    return {"type": "http", "method": method, "path": path, "headers": headers or []}


def exchange(app: Any, sc: dict[str, Any], chunks: list[bytes]) -> tuple[int, dict[bytes, bytes],
                                                                         bytes, int]:
    """Run ``app`` on ``sc`` with a streamed body; status, headers, body, chunks received."""
    pending, sent = list(chunks), []
    taken = 0

    async def receive() -> Message:
        nonlocal taken
        if not pending:
            return {"type": "http.disconnect"}
        taken += 1
        body = pending.pop(0)
        return {"type": "http.request", "body": body, "more_body": bool(pending)}

    async def send(message: Message) -> None:
        sent.append(message)

    asyncio.run(app(sc, receive, send))
    start = next(m for m in sent if m["type"] == "http.response.start")
    body = b"".join(m.get("body", b"") for m in sent if m["type"] == "http.response.body")
    return int(start["status"]), dict(start["headers"]), body, taken


async def reading_app(sc: Any, receive: Any, send: Any) -> None:
    total, more = 0, True
    while more:
        msg = await receive()
        total += len(msg.get("body", b""))
        more = msg.get("more_body", False)
    await send({"type": "http.response.start", "status": 200, "headers": []})
    await send({"type": "http.response.body", "body": str(total).encode()})


async def fastapi_like_app(sc: Any, receive: Any, send: Any) -> None:
    """Swallows a failing body read into a 400, as FastAPI does for a JSON route."""
    try:
        await reading_app(sc, receive, send)
    except Exception:
        await send({"type": "http.response.start", "status": 400, "headers": []})
        await send({"type": "http.response.body", "body": b'{"detail": "parse error"}'})


@pytest.mark.parametrize("auth", [None, b"Bearer wrong", b"Basic tok", b"Bearer",
                                  "Bearer \u00e9t\u00e9".encode("latin-1"), b"Bearer tokx"])
def test_a_write_without_the_token_is_refused_unread(auth: bytes | None) -> None:
    headers = [] if auth is None else [(b"authorization", auth)]
    status, hdrs, body, taken = exchange(RequireToken(reading_app, "tok"),
                                         scope(headers=headers), [b"x" * 1000] * 5)
    assert status == 401 and taken == 0
    assert hdrs[b"www-authenticate"] == b"Bearer"
    assert "bearer token" in json.loads(body)["detail"]


@pytest.mark.parametrize(("token", "method", "auth"), [
    ("tok", "POST", b"Bearer tok"), ("tok", "DELETE", b"bearer  tok "), ("tok", "GET", b""),
    ("tok", "OPTIONS", b""), (None, "POST", b""), ("", "PUT", b""),
])
def test_what_passes(token: str | None, method: str, auth: bytes) -> None:
    sc = scope(method, headers=[(b"Authorization", auth)] if auth else [])
    assert exchange(RequireToken(reading_app, token), sc, [b"x" * 10])[:1] == (200,)


def test_token_matches_is_the_dependency_rule() -> None:
    assert token_matches("", None) and token_matches("anything", "")
    assert token_matches("Bearer tok", "tok") and token_matches("BEARER tok", "tok")
    assert not token_matches("Bearertok", "tok") and not token_matches("Bearer tok", "to")


def test_a_swallowed_body_too_large_still_gives_413() -> None:
    status, _, body, _ = exchange(BodyLimit(fastapi_like_app, limit=1000,
                                            setting="IMUNOISE_MAX_JSON_KB"),
                                  scope(), [b"x" * 400] * 10)
    detail = json.loads(body)["detail"]
    assert status == 413 and "IMUNOISE_MAX_JSON_KB" in detail and "1000 bytes" in detail


def test_per_path_budgets() -> None:
    app = BodyLimit(reading_app, limit=1000, setting="IMUNOISE_MAX_JSON_KB",
                    per_path={"/recordings": (5000, "IMUNOISE_MAX_UPLOAD_MB")})
    assert exchange(app, scope(path="/recordings"), [b"x" * 4000])[0] == 200
    assert exchange(app, scope(path="/recordings/"), [b"x" * 4000])[0] == 200
    status, _, body, _ = exchange(app, scope(path="/process-noise"), [b"x" * 4000])
    assert status == 413 and b"IMUNOISE_MAX_JSON_KB" in body
    status, _, body, _ = exchange(app, scope(path="/recordings"), [b"x" * 6000])
    assert status == 413 and b"IMUNOISE_MAX_UPLOAD_MB" in body


def test_body_too_large_is_an_exception() -> None:
    assert issubclass(BodyTooLarge, Exception)


def test_last_resort_handler_hides_the_error(tmp_path: Any,
                                             caplog: pytest.LogCaptureFixture) -> None:
    from fastapi.testclient import TestClient

    from imunoise.service.app import create_app
    from imunoise.service.settings import Settings

    app = create_app(Settings(data_dir=tmp_path))

    @app.get("/boom")
    def boom() -> None:
        raise RuntimeError(f"{tmp_path}/secret <object at 0x7f00>")

    r = TestClient(app, raise_server_exceptions=False).get("/boom")
    assert r.status_code == 500 and r.json() == {"detail": "internal error (logged)"}
    assert str(tmp_path) not in r.text and "0x7f00" not in r.text
    assert "RuntimeError" in caplog.text  # the traceback is in the server log
