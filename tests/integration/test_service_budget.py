"""Request budgets against a real server (``imunoise serve`` in a subprocess).

The attacks of issue 12: an unauthenticated huge body (it must be refused before it is read),
an oversize JSON document, a model with hundreds of Gauss-Markov states, pathological spec
strings and hostile datasheet names. Every case must get a JSON 4xx whose ``detail`` names the
problem (never a 500, an object repr or a server path), keep the server's memory flat and leave
``/health`` answering within a second. One server (token set, default budgets) serves the
whole file.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest

from imunoise.nav.error_model import MAX_GM_TERMS_PER_AXIS
from imunoise.service.schemas import MAX_SPEC_STRING
from tests.service_helpers import Server, running_server

TOKEN = "budget-token"
AUTH = {"Authorization": f"Bearer {TOKEN}"}
MIB = 1024 * 1024


@pytest.fixture(scope="module")
def srv(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    data = tmp_path_factory.mktemp("budget") / "data"
    with running_server(data, env={"IMUNOISE_API_TOKEN": TOKEN, "IMUNOISE_WORKERS": "1",
                                   "IMUNOISE_CORS_ORIGINS": "", "IMUNOISE_MAX_JSON_KB": "",
                                   "IMUNOISE_MAX_UPLOAD_MB": ""}) as server:
        yield server


@pytest.fixture()
def c(srv: Server) -> Iterator[httpx.Client]:
    with srv.client() as client:
        yield client
    healthy(srv)


def rss(srv: Server) -> int:
    """Resident set size of the server process, bytes (``VmRSS`` in /proc)."""
    for line in Path(f"/proc/{srv.proc.pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) * 1024
    raise AssertionError("no VmRSS")  # pragma: no cover


def healthy(srv: Server) -> None:
    """``/health`` answers 200 within one second."""
    r = httpx.get(srv.url + "/health", timeout=1.0)
    assert r.status_code == 200, r.text


def refused(srv: Server, r: httpx.Response, status: int, *words: str) -> str:
    """Status, a JSON ``detail`` naming every word, and no repr or server path in the body."""
    assert r.status_code == status, (r.status_code, r.text[:2000])
    assert r.headers.get("content-type", "").startswith("application/json"), r.headers
    body = r.json()
    msg = body.get("detail")
    assert isinstance(msg, str) and msg, body
    for w in words:
        assert w.lower() in msg.lower(), (w, msg)
    for leak in ("object at 0x", "Traceback", str(srv.data_dir), "site-packages", "/work/",
                 "internal error"):
        assert leak not in r.text, (leak, r.text[:2000])
    return msg


def chunks(total: int, size: int = MIB) -> Iterator[bytes]:
    """``total`` bytes of a JSON-looking body, streamed ``size`` bytes at a time."""
    block = b" " * size
    yield b'{"spec": {"name": "'
    for _ in range(total // size):
        yield block


# -- authentication before the body ------------------------------------------------------------

@pytest.mark.parametrize("declared", [False, True], ids=["chunked", "content-length"])
def test_unauthenticated_huge_body_is_refused_unread(srv: Server, declared: bool) -> None:
    before = rss(srv)
    headers = {"content-type": "application/json"}
    if declared:
        headers["content-length"] = str(150 * MIB + 19)
    with srv.client() as client:
        r = client.post("/process-noise", content=chunks(150 * MIB), headers=headers)
    grown = rss(srv) - before
    assert r.headers.get("www-authenticate") == "Bearer"
    refused(srv, r, 401, "bearer token")
    assert grown < 32 * MIB, f"server grew by {grown / MIB:.1f} MiB"
    print(f"unauthenticated 150 MB ({'declared' if declared else 'chunked'}): 401, "
          f"RSS +{grown / MIB:.1f} MiB")
    healthy(srv)


def test_unauthenticated_upload_is_refused_unread(srv: Server) -> None:
    before = rss(srv)
    with srv.client() as client:
        r = client.post("/recordings", content=chunks(150 * MIB),
                        headers={"content-type": "text/csv"})
    grown = rss(srv) - before
    refused(srv, r, 401, "bearer token")
    assert grown < 32 * MIB, f"server grew by {grown / MIB:.1f} MiB"
    healthy(srv)


def test_the_token_still_opens_the_door(c: httpx.Client, srv: Server) -> None:
    r = c.post("/process-noise", json={"datasheet": "adis16470", "dt": 0.01}, headers=AUTH)
    assert r.status_code == 200, r.text
    refused(srv, c.post("/process-noise", json={"datasheet": "adis16470", "dt": 0.01}), 401,
            "bearer token")
    assert c.get("/datasheets").status_code == 200  # reads stay open


# -- body budget of the JSON endpoints -----------------------------------------------------------

@pytest.mark.parametrize("declared", [False, True], ids=["chunked", "content-length"])
def test_authenticated_oversize_json(srv: Server, declared: bool) -> None:
    before = rss(srv)
    headers = {"content-type": "application/json", **AUTH}
    if declared:
        headers["content-length"] = str(4 * MIB + 19)
    with srv.client() as client:
        r = client.post("/process-noise", content=chunks(4 * MIB), headers=headers)
    grown = rss(srv) - before
    refused(srv, r, 413, "too large", "1 MiB", "IMUNOISE_MAX_JSON_KB")
    assert grown < 32 * MIB, f"server grew by {grown / MIB:.1f} MiB"
    healthy(srv)


# -- model size ----------------------------------------------------------------------------------

def gm_spec(n: int) -> dict[str, Any]:
    """A spec with ``n`` Gauss-Markov terms on each sensor (all three axes alike)."""
    return {"gyro": {"arw": "0.3 deg/sqrt(h)",
                     "gauss_markov": [{"sigma": "1 deg/h", "tau_c": f"{10 + i} s"}
                                      for i in range(n)]},
            "accel": {"vrw": "0.01 m/s/sqrt(h)",
                      "gauss_markov": [{"sigma": "1 mg", "tau_c": f"{10 + i} s"}
                                       for i in range(n)]}}


def test_hundreds_of_gauss_markov_terms(c: httpx.Client, srv: Server) -> None:
    before = rss(srv)
    body = {"spec": gm_spec(400), "dt": 0.01, "layout": "ins21"}  # 2415 states once
    r = c.post("/process-noise", json=body, headers=AUTH)
    grown = rss(srv) - before
    refused(srv, r, 422, "gauss_markov", "400", f"at most {MAX_GM_TERMS_PER_AXIS}")
    assert grown < 64 * MIB, f"server grew by {grown / MIB:.1f} MiB"
    print(f"400 GM terms per sensor: 422, RSS +{grown / MIB:.1f} MiB")


def test_gauss_markov_terms_at_the_limit_pass(c: httpx.Client) -> None:
    body = {"spec": gm_spec(MAX_GM_TERMS_PER_AXIS), "dt": 0.01, "layout": "ins21"}
    r = c.post("/process-noise", json=body, headers=AUTH)
    assert r.status_code == 200, r.text
    assert len(r.json()["states"]) == 21 + 6 * (MAX_GM_TERMS_PER_AXIS - 1)


# -- strings -------------------------------------------------------------------------------------

@pytest.mark.parametrize("value", [
    "(" * 1000 + "1" + ")" * 1000 + " deg/h",
    "1 deg/" + "(" * 1000 + "h" + ")" * 1000,
    "1 " + "\u221a" * 1000 + "h",
    "\u221a" * 1000,
    "0.3 deg/" + "(" * 90 + "h" + ")" * 90,  # under the length limit: the parser refuses it
    "1 " + "\u221a" * 150 + "h",
], ids=["parens-number", "parens-unit", "sqrt-unit", "sqrt-only", "parens-90", "sqrt-150"])
def test_pathological_spec_strings(c: httpx.Client, srv: Server, value: str) -> None:
    r = c.post("/process-noise", json={"spec": {"gyro": {"arw": value}}, "dt": 0.01},
               headers=AUTH)
    refused(srv, r, 422, "arw")


@pytest.mark.parametrize(("body", "words"), [
    ({"spec": {"gyro": {"arw": "0.3 deg/sqrt(h)"}, "name": "x" * 5000}},
     ("spec.name", "5000", str(MAX_SPEC_STRING))),
    ({"spec": {"gyro": {"k" * 5000: "1"}}}, ("key", "5000")),
    ({"spec": {"gyro": {"gauss_markov": [{"sigma": "1 deg/h", "tau_c": "1" * 300}]}}},
     ("spec.gyro.gauss_markov[0].tau_c", "300")),
    ({"spec": {"a": {"b": {"c": {"d": {"e": {"f": {"g": 1}}}}}}}}, ("nested",)),
    ({"datasheet": "x" * 5000}, ("datasheet", "100")),
    ({"recording": "0" * 5000}, ("recording", "64")),
])
def test_long_string_fields(c: httpx.Client, srv: Server, body: dict[str, Any],
                            words: tuple[str, ...]) -> None:
    r = c.post("/process-noise", json={"dt": 0.01, **body}, headers=AUTH)
    refused(srv, r, 422, *words)


# -- datasheet names -----------------------------------------------------------------------------

@pytest.mark.parametrize(("name", "status"), [
    ("x" * 5000, 422), ("..%2F..%2Fetc%2Fpasswd", 404), ("%2E%2E", 404), ("a%00b", 404),
    ("%00", 404), ("\u00e9\u221a\U0001f600", 404), ("adis16470%00.toml", 404),
    ("..%5C..%5Cwindows", 404), ("%2Fetc%2Fpasswd", 404), ("con", 404),
])
def test_hostile_datasheet_names(c: httpx.Client, srv: Server, name: str, status: int) -> None:
    r = c.get(f"/datasheets/{name}")
    if r.status_code == 404 and "detail" in r.text and "datasheet" not in r.text:
        refused(srv, r, 404)  # the router's own 404 (a path the route does not match)
    else:
        refused(srv, r, status, "datasheet" if status == 404 else "name")
