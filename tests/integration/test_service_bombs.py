"""Hostile uploads against a real server: decompression bombs, lying array headers, parser traps.

Issue 12's upload attacks through ``POST /recordings`` (the readers' own budgets are tested in
``tests/unit/recording/test_limits.py``; this file checks that the service passes its budgets
to them, :attr:`imunoise.service.settings.Settings.read_limits`): each must answer a JSON 4xx
naming the problem within a few seconds, with ``/health`` answering within 1 s right after
and the server's resident memory grown by less than 64 MiB (the bound the README states).
One server, ``IMUNOISE_MAX_UPLOAD_MB=8``: a bomb may not decompress past 8 MiB.
"""

from __future__ import annotations

import gzip
import io
import struct
import time
import zipfile
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from tests.service_helpers import Server, running_server

MIB = 1024 * 1024
#: RSS growth allowed per hostile request beyond the upload buffers, bytes (README).
RSS_BOUND = 64 * MIB
HEADER = b"t [s],gyro_x [deg/s],gyro_y [deg/s],gyro_z [deg/s]\n"


@pytest.fixture(scope="module")
def srv(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    data = tmp_path_factory.mktemp("bombs") / "data"
    with running_server(data, env={"IMUNOISE_MAX_UPLOAD_MB": "8", "IMUNOISE_WORKERS": "1",
                                   "IMUNOISE_API_TOKEN": "", "IMUNOISE_CORS_ORIGINS": ""}
                        ) as server:
        yield server


def _rss(srv: Server) -> int:
    for line in Path(f"/proc/{srv.proc.pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) * 1024
    raise AssertionError("no VmRSS")  # pragma: no cover


def _rows(n: int) -> bytes:
    return b"".join(b"%.2f,0.1,0.2,0.3\n" % (i * 0.01) for i in range(n))


def _gzip_stream(parts: Iterator[bytes]) -> bytes:
    buf = io.BytesIO()
    with gzip.GzipFile(fileobj=buf, mode="wb", compresslevel=6) as gz:
        for p in parts:
            gz.write(p)
    return buf.getvalue()


def _npy_header(descr: str, shape: str) -> bytes:
    d = f"{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape}, }}".encode()
    pad = 64 - (10 + len(d) + 1) % 64
    d = d + b" " * pad + b"\n"
    return b"\x93NUMPY\x01\x00" + struct.pack("<H", len(d)) + d


def _post(srv: Server, name: str, body: bytes) -> tuple[httpx.Response, float, int]:
    before = _rss(srv)
    t0 = time.perf_counter()
    with srv.client() as c:
        r = c.post("/recordings", files={"file": (name, body)})
    took = time.perf_counter() - t0
    h = httpx.get(srv.url + "/health", timeout=1.0)
    assert h.status_code == 200, h.text
    return r, took, _rss(srv) - before


def _check(srv: Server, r: httpx.Response, took: float, grew: int, *words: str) -> None:
    assert 400 <= r.status_code < 500, (r.status_code, r.text[:1000])
    assert r.headers["content-type"].startswith("application/json"), r.headers
    msg = r.json()["detail"]
    for w in words:
        assert w.lower() in msg.lower(), (w, msg)
    for leak in ("object at 0x", "Traceback", str(srv.data_dir), "/tmp/", "site-packages"):
        assert leak not in r.text, (leak, r.text)
    assert took < 10.0, f"took {took:.2f} s"
    assert grew < RSS_BOUND, f"server RSS grew {grew / MIB:.1f} MiB"


#: What a bomb expands to: 32x the server's 8 MiB budget (1 GiB in the issue; the budget
#: trips at 8 MiB either way, and the test stays fast).
BOMB = 256 * MIB


def _bomb_of(block: bytes) -> Iterator[bytes]:
    for _ in range(BOMB // len(block)):
        yield block


def test_csv_gz_bomb(srv: Server) -> None:
    # 256 MiB of data rows in < 1 MB of gzip: refused at 8 MiB of decompressed text
    body = _gzip_stream(iter([HEADER, *_bomb_of(_rows(1000) * 64)]))
    assert len(body) < 8 * MIB
    r, took, grew = _post(srv, "bomb.csv.gz", body)
    _check(srv, r, took, grew, "decompressed", "max_bytes")


def test_blank_lines_after_twenty_rows(srv: Server) -> None:
    body = HEADER + _rows(20) + b"\n" * (24 * 10**6)
    r, took, grew = _post(srv, "blank.csv", body[: 8 * MIB - 1024])  # under the upload limit
    _check(srv, r, took, grew, "max_blank_bytes")


def test_npy_gz_bomb(srv: Server) -> None:
    head = _npy_header("<f8", f"({BOMB // 32}, 4)")
    body = _gzip_stream(iter([head, *_bomb_of(bytes(1 << 20))]))
    r, took, grew = _post(srv, "bomb.npy.gz", body)
    _check(srv, r, took, grew, "max_bytes")


def test_npz_bomb_with_a_lying_directory(srv: Server) -> None:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z, \
            z.open("data.npy", "w", force_zip64=True) as m:
        m.write(_npy_header("<f8", f"({BOMB // 32}, 4)"))
        for block in _bomb_of(bytes(1 << 20)):
            m.write(block)
    r, took, grew = _post(srv, "bomb.npz", buf.getvalue())
    _check(srv, r, took, grew, "max_bytes")


@pytest.mark.parametrize("shape, words", [("(100000000000, 3)", ("max_bytes",)),
                                          ("(1+1, 3)", ("shape",)),
                                          ("(3, 3)", ("truncated",))])
def test_lying_npy_headers(srv: Server, shape: str, words: tuple[str, ...]) -> None:
    body = _npy_header("<f8", shape) + bytes(64)
    r, took, grew = _post(srv, "lie.npy", body)
    _check(srv, r, took, grew)
    msg = r.json()["detail"].lower()
    assert any(w in msg for w in words) or "size" in msg, msg
    assert "ast." not in msg and "binop" not in msg, msg


@pytest.mark.parametrize("header", [b"gx [deg/s" + b"(" * 60_000 + b",gy,gz,t\n",
                                    b"gx" + b" (" * 20_000 + b",gy,gz,t\n"])
def test_pathological_header_does_not_block(srv: Server, header: bytes) -> None:
    r, took, grew = _post(srv, "trap.csv", header + _rows(50))
    _check(srv, r, took, grew)
    assert took < 2.0, f"took {took:.2f} s"


def test_thirty_thousand_digit_token(srv: Server) -> None:
    body = HEADER + _rows(20) + b"0." + b"1" * 30_000 + b",0.1,0.2,0.3\n" + _rows(20)
    r, took, grew = _post(srv, "digits.csv", body)
    _check(srv, r, took, grew)
    assert took < 2.0, f"took {took:.2f} s"
