"""Service plumbing without a server: the BodyLimit middleware at the ASGI level, the token
check and the upload helpers of the recordings route (the real-server cases are in
test_service_hostile.py)."""

from __future__ import annotations

import asyncio
import json
from collections.abc import Awaitable, Callable, Coroutine
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import pytest
from fastapi import HTTPException, Request
from starlette.types import Message

from imunoise.errors import RecordingError
from imunoise.recording.options import index_or_name
from imunoise.service.deps import BodyLimit, BodyTooLarge, require_token
from imunoise.service.routes.recordings import _check_name, _loader_kwargs, _suffix, _validate


def run(coro: Coroutine[Any, Any, None]) -> None:
    asyncio.run(coro)


def http_scope(headers: list[tuple[bytes, bytes]] | None = None) -> dict[str, Any]:
    return {"type": "http", "method": "POST", "path": "/", "headers": headers or []}


def feeder(chunks: list[bytes]) -> Callable[[], Awaitable[Message]]:
    """An ASGI receive that hands out ``chunks`` as one streamed request body."""
    pending = list(chunks)

    async def receive() -> Message:
        if not pending:
            return {"type": "http.disconnect"}
        body = pending.pop(0)
        return {"type": "http.request", "body": body, "more_body": bool(pending)}

    return receive


def collector() -> tuple[list[Message], Callable[[Message], Awaitable[None]]]:
    sent: list[Message] = []

    async def send(message: Message) -> None:
        sent.append(message)

    return sent, send


async def reading_app(scope: Any, receive: Any, send: Any) -> None:
    """Reads the whole body, then answers 200 with its length."""
    total, more = 0, True
    while more:
        msg = await receive()
        total += len(msg.get("body", b""))
        more = msg.get("more_body", False)
    body = str(total).encode()
    await send({"type": "http.response.start", "status": 200, "headers": []})
    await send({"type": "http.response.body", "body": body})


def status_and_detail(sent: list[Message]) -> tuple[int, str]:
    starts = [m for m in sent if m["type"] == "http.response.start"]
    assert len(starts) == 1, sent
    body = b"".join(m.get("body", b"") for m in sent if m["type"] == "http.response.body")
    status = int(starts[0]["status"])
    return status, json.loads(body)["detail"] if status == 413 else body.decode()


def test_declared_length_over_the_limit_is_refused_unread() -> None:
    called = []

    async def app(scope: Any, receive: Any, send: Any) -> None:
        called.append(True)

    sent, send = collector()
    scope = http_scope([(b"content-length", b"2000")])
    run(BodyLimit(app, limit=1000)(scope, feeder([b"x" * 2000]), send))
    status, detail = status_and_detail(sent)
    assert status == 413 and "too large" in detail and not called
    headers = dict(sent[0]["headers"])
    assert headers[b"connection"] == b"close"


def test_streamed_body_is_cut_off_past_the_limit() -> None:
    sent, send = collector()
    chunks = [b"x" * 400] * 10  # 4000 bytes, no content-length (chunked)
    run(BodyLimit(reading_app, limit=1000)(http_scope(), feeder(chunks), send))
    status, detail = status_and_detail(sent)
    assert status == 413 and "MiB" in detail


@pytest.mark.parametrize("size", [0, 999, 1000])
def test_bodies_up_to_the_limit_pass(size: int) -> None:
    sent, send = collector()
    scope = http_scope([(b"content-length", str(size).encode())])
    run(BodyLimit(reading_app, limit=1000)(scope, feeder([b"x" * size]), send))
    assert status_and_detail(sent) == (200, str(size))


def test_a_broad_except_in_the_app_must_let_body_too_large_through() -> None:
    """What the recordings route does: catch BodyTooLarge apart from other exceptions."""

    async def app(scope: Any, receive: Any, send: Any) -> None:
        try:
            await reading_app(scope, receive, send)
        except BodyTooLarge:
            raise
        except Exception:  # pragma: no cover - would turn the 413 into something else
            await send({"type": "http.response.start", "status": 422, "headers": []})
            await send({"type": "http.response.body", "body": b"{}"})

    sent, send = collector()
    run(BodyLimit(app, limit=10)(http_scope(), feeder([b"x" * 8, b"x" * 8]), send))
    assert status_and_detail(sent)[0] == 413


def test_no_second_response_once_one_has_started() -> None:
    async def app(scope: Any, receive: Any, send: Any) -> None:
        await send({"type": "http.response.start", "status": 200, "headers": []})
        await receive()
        await receive()  # passes the limit after the response started

    sent, send = collector()
    run(BodyLimit(app, limit=10)(http_scope(), feeder([b"x" * 8, b"x" * 8]), send))
    assert [m["type"] for m in sent] == ["http.response.start"]


def test_non_http_scopes_pass_through() -> None:
    seen = []

    async def app(scope: Any, receive: Any, send: Any) -> None:
        seen.append(scope["type"])

    sent, send = collector()
    run(BodyLimit(app, limit=0)({"type": "lifespan"}, feeder([]), send))
    assert seen == ["lifespan"] and sent == []


# -- bearer token -----------------------------------------------------------------------------

def request_with(token: str | None, header: bytes | None) -> Request:
    app = SimpleNamespace(state=SimpleNamespace(settings=SimpleNamespace(api_token=token)))
    headers = [] if header is None else [(b"authorization", header)]
    return Request({"type": "http", "method": "POST", "path": "/", "headers": headers,
                    "app": app})


@pytest.mark.parametrize("header", [None, b"Bearer", b"Bearer wrong", b"Basic tok\xc3\xa9n",
                                    b"Bearer \xe9t\xe9", b"Bearer \xff\xfe", b"Bearer tok"])
def test_token_refusals_are_401(header: bytes | None) -> None:
    with pytest.raises(HTTPException) as err:
        require_token(request_with("tok\u00e9n", header))
    assert err.value.status_code == 401 and "bearer token" in err.value.detail


def test_token_accepted_even_non_ascii() -> None:
    require_token(request_with("tok\u00e9n", "Bearer tok\u00e9n".encode()))
    require_token(request_with("tok\u00e9n", b"bearer  tok\xc3\xa9n "))
    require_token(request_with(None, None))  # no token configured: open


# -- upload helpers ---------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["bench IMU", "<script>alert(1)</script>", "gyro 1/2",
                                  "X: run 3", "~x", "a..b", "..."])
def test_display_names_accepted(name: str) -> None:
    assert _check_name(name, "name", allow_slash=True) == name


@pytest.mark.parametrize("name", ["../../etc/passwd", "/etc/passwd", "..\\..\\win.ini",
                                  "C:\\x", "c:/x", "~/x", "a/./b", "..", ".", "a\x00b",
                                  "a\nb", "a\x7fb"])
def test_path_like_display_names_refused(name: str) -> None:
    with pytest.raises(HTTPException) as err:
        _check_name(name, "name", allow_slash=True)
    assert err.value.status_code == 422 and "name" in err.value.detail


@pytest.mark.parametrize("name", ["../x.csv", "dir/x.csv", "dir\\x.csv"])
def test_file_names_take_no_separator(name: str) -> None:
    with pytest.raises(HTTPException):
        _check_name(name, "file name", allow_slash=False)


def test_index_or_name() -> None:
    assert index_or_name(" 3 ") == 3
    assert index_or_name("\u00b2") == "\u00b2"  # a superscript digit is a name, not int()
    assert index_or_name("\u0663") == "\u0663"  # an Arabic-Indic digit too
    assert index_or_name("gyro_x") == "gyro_x"


def test_loader_kwargs_use_the_shared_option_parser() -> None:
    """The form fields / query parameters are read by imunoise.recording.options, like the
    CLI's loader options; its errors become a 422 naming the field."""
    kw = _loader_kwargs({"units": "gyro_x=deg/s, ax = mg,", "kinds": "t2=other",
                         "columns": "gyro_x,3", "time_column": "0", "gyro_unit": "dps",
                         "rate": "100"})
    assert kw == {"rate": 100.0, "gyro_unit": "dps", "time_column": 0,
                  "columns": ["gyro_x", 3], "units": {"gyro_x": "deg/s", "ax": "mg"},
                  "kinds": {"t2": "other"}}
    assert _loader_kwargs({"units": "", "kinds": ""}) == {"columns": None, "units": None,
                                                          "kinds": None}
    for field, value, words in [("units", "nonsense", ("units", "'nonsense'", "NAME=VALUE")),
                                ("kinds", "a=gyro,a=accel", ("kinds", "'a'", "twice")),
                                ("units", "gx=" + "u" * 5000, ("units", "too long")),
                                ("columns", "a,b\x00", ("columns", "control"))]:
        with pytest.raises(HTTPException) as err:
            _loader_kwargs({field: value})
        assert err.value.status_code == 422
        assert all(w in err.value.detail for w in words), err.value.detail
        assert len(err.value.detail) < 400  # a long field is not echoed back whole


@pytest.mark.parametrize(("filename", "ctype", "fmt", "want"), [
    ("a.csv", "application/octet-stream", None, ".csv"),
    ("A.CSV.GZ", None, None, ".csv.gz"),
    ("imu", "text/csv", None, ".csv"),  # no suffix: the content type decides
    (None, "text/tab-separated-values; charset=utf-8", None, ".tsv"),
    (None, None, None, ".csv"),
    (None, "text/csv", "npz", ".npz"),
])
def test_suffix(filename: str | None, ctype: str | None, fmt: str | None, want: str) -> None:
    assert _suffix(filename, ctype, fmt) == want


@pytest.mark.parametrize(("filename", "ctype", "fmt", "word"), [
    ("a.xlsx", None, None, ".xlsx"), ("imu", "application/octet-stream", None, "no suffix"),
    ("a.exe.gz", None, None, ".exe.gz"), (None, None, "../x", "unsupported"),
])
def test_suffix_refused(filename: str | None, ctype: str | None, fmt: str | None,
                        word: str) -> None:
    with pytest.raises(HTTPException) as err:
        _suffix(filename, ctype, fmt)
    assert err.value.status_code == 415 and word in err.value.detail


def test_unit_options_contradicting_the_header(tmp_path: Path) -> None:
    """Form fields / query parameters reach the same loader: a unit contradicting the file's
    header is refused (the route answers 422 with this message), an agreeing one is fine."""
    path = tmp_path / "upload.csv"
    path.write_text("t [s],gyro_x [rad/s],ax [g]\n" + "".join(
        f"{i / 100},{(i * 7919) % 13 * 1e-3},{1 + (i % 5) * 1e-4}\n" for i in range(40)))
    with pytest.raises(RecordingError, match=r"column 'gyro_x'.*gyro_unit='deg/s'.*'rad/s'"):
        _validate(path, _loader_kwargs({"gyro_unit": "deg/s"}), 64, 10**6)
    with pytest.raises(RecordingError, match=r"column 'ax'.*units=\{'ax': 'mg'\}.*'g'"):
        _validate(path, _loader_kwargs({"units": "ax=mg"}), 64, 10**6)
    rec = _validate(path, _loader_kwargs({"gyro_unit": "rad/s", "units": "ax=G"}), 64, 10**6)
    assert rec.units == ("rad/s", "m/s^2")
