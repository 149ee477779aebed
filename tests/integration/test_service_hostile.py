"""Hostile input against a real server (``imunoise serve`` in a subprocess).

Every bad request must get a 4xx whose message names the problem (the line, column, field or
limit), never a 5xx or a traceback in the server log, and the server must stay healthy. One
server per group of cases (module-scoped fixtures) keeps the file fast:

* ``small`` — ``IMUNOISE_MAX_UPLOAD_MB=1``, no token, no CORS: upload validation, size limit,
  ids, /process-noise, HTML escaping, CORS off;
* ``guarded`` — ``IMUNOISE_API_TOKEN`` and ``IMUNOISE_CORS_ORIGINS`` set: authentication, CORS
  on, results of an unfinished analysis.
"""

from __future__ import annotations

import io
import re
import socket
from collections.abc import Iterator
from typing import Any

import httpx
import numpy as np
import pytest

from imunoise import recording
from tests.service_helpers import Server, running_server, wait_job

TOKEN = "s3cret-token"
ORIGIN = "http://example.org"
HEADER = "t [s],gyro_x [deg/s],gyro_y [deg/s],gyro_z [deg/s]\n"


def rows(n: int, start: int = 0) -> str:
    """``n`` data lines of the 4-column HEADER at 100 Hz, the first at sample ``start``."""
    return "".join(f"{(start + i) * 0.01:.2f},0.1,{0.2 + 1e-3 * (i % 7):.4f},0.3\n"
                   for i in range(n))


#: A valid recording; bad files below differ from it on line 52 (header = line 1).
GOOD = HEADER + rows(101)


def with_line_52(line: str) -> str:
    """GOOD with data line 52 (sample 50) replaced by ``line``."""
    return HEADER + rows(50) + line + rows(50, 51)


def pickled_npy() -> bytes:
    buf = io.BytesIO()
    np.save(buf, np.array([{"a": 1}, None], dtype=object), allow_pickle=True)
    return buf.getvalue()


def pickled_npz() -> bytes:
    buf = io.BytesIO()
    np.savez(buf, data=np.array([{"a": 1}, None], dtype=object))
    return buf.getvalue()


PNG = b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR" + bytes(200)


def log_size(srv: Server) -> int:
    return srv.log.stat().st_size if srv.log.exists() else 0


def check_clean(srv: Server, since: int = 0) -> None:
    """The server is alive and has logged no traceback or server error after offset ``since``."""
    with srv.client() as c:
        assert c.get("/health").status_code == 200
    with srv.log.open("rb") as fh:
        fh.seek(since)
        log = fh.read().decode(errors="replace")
    for bad in ("Traceback", "Exception in ASGI", "Internal Server Error"):
        assert bad not in log, log[-4000:]


@pytest.fixture(scope="module")
def small(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    data = tmp_path_factory.mktemp("hostile-small") / "data"
    with running_server(data, env={"IMUNOISE_MAX_UPLOAD_MB": "1", "IMUNOISE_WORKERS": "1",
                                   "IMUNOISE_API_TOKEN": "", "IMUNOISE_CORS_ORIGINS": ""}) as srv:
        yield srv


@pytest.fixture(scope="module")
def guarded(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    data = tmp_path_factory.mktemp("hostile-guarded") / "data"
    with running_server(data, env={"IMUNOISE_API_TOKEN": TOKEN, "IMUNOISE_CORS_ORIGINS": ORIGIN,
                                   "IMUNOISE_WORKERS": "1"}) as srv:
        yield srv


@pytest.fixture()
def c(small: Server) -> Iterator[httpx.Client]:
    start = log_size(small)
    with small.client() as client:
        yield client
    check_clean(small, start)


@pytest.fixture()
def g(guarded: Server) -> Iterator[httpx.Client]:
    start = log_size(guarded)
    with guarded.client() as client:
        yield client
    check_clean(guarded, start)


def detail(r: httpx.Response) -> str:
    body = r.json()
    assert isinstance(body.get("detail"), str), body
    return str(body["detail"])


def refused(r: httpx.Response, status: int, *words: str) -> str:
    """Assert the status and that the JSON message contains every word (case-insensitive)."""
    assert r.status_code == status, (r.status_code, r.text)
    msg = detail(r)
    for w in words:
        assert w.lower() in msg.lower(), (w, msg)
    return msg


def upload(c: httpx.Client, content: str | bytes, filename: str = "imu.csv",
           ctype: str = "text/csv", **data: str) -> httpx.Response:
    return c.post("/recordings", files={"file": (filename, content, ctype)}, data=data)


def raw_get(srv: Server, path: str) -> int:
    """Status of ``GET path`` sent verbatim (no client-side normalisation of '..')."""
    host, port = srv.url.removeprefix("http://").split(":")
    with socket.create_connection((host, int(port)), timeout=10) as s:
        s.sendall(f"GET {path} HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n".encode())
        data = b""
        while chunk := s.recv(65536):
            data += chunk
    return int(data.split(b" ", 2)[1])


# -- upload content ---------------------------------------------------------------------------

def test_empty_multipart_file(c: httpx.Client) -> None:
    refused(upload(c, b""), 422, "empty")


def test_empty_raw_body(c: httpx.Client) -> None:
    refused(c.post("/recordings", content=b"", headers={"content-type": "text/csv"}), 422,
            "empty")
    refused(c.post("/recordings", content=b""), 422, "empty")


def test_multipart_without_file_part(c: httpx.Client) -> None:
    refused(c.post("/recordings", data={"file": "not a file"},
                   files={"other": ("a.csv", GOOD, "text/csv")}), 422, "'file'")
    empty_form = b"--bnd--\r\n"
    refused(c.post("/recordings", content=empty_form,
                   headers={"content-type": "multipart/form-data; boundary=bnd"}), 422, "'file'")


def test_malformed_multipart(c: httpx.Client) -> None:
    refused(c.post("/recordings", content=b"garbage",
                   headers={"content-type": "multipart/form-data"}), 422, "multipart",
            "boundary")


def test_garbage_bytes(c: httpx.Client) -> None:
    junk = bytes(range(256)) * 16
    refused(upload(c, junk), 415, "not a text file")
    refused(c.post("/recordings", content=junk,
                   headers={"content-type": "application/octet-stream"}), 415, "not a text")


def test_png_renamed_csv(c: httpx.Client) -> None:
    refused(upload(c, PNG, "photo.csv"), 415, "PNG")
    refused(c.post("/recordings", content=PNG, headers={"content-type": "text/csv"}), 415, "PNG")


def test_unsupported_suffix(c: httpx.Client) -> None:
    refused(upload(c, b"PK\x03\x04" + bytes(100), "imu.xlsx", "application/octet-stream"),
            415, ".xlsx")
    refused(c.post("/recordings", content=GOOD, params={"format": "xlsx"}), 415, ".xlsx")
    refused(upload(c, GOOD, "imu", "application/octet-stream"), 415, "no suffix")


def test_wrong_column_count(c: httpx.Client) -> None:
    refused(upload(c, with_line_52("0.50,0.1,0.2\n")), 422, "line 52", "column")


def test_text_in_numeric_column(c: httpx.Client) -> None:
    refused(upload(c, with_line_52("0.50,0.1,abc,0.3\n")), 422, "line 52", "gyro_y", "'abc'")


def test_non_utf8_bytes_in_a_number(c: httpx.Client) -> None:
    bad = (HEADER + rows(50)).encode() + b"0.50,\xff\xfe,0.2,0.3\n" + rows(50, 51).encode()
    refused(upload(c, bad), 422, "line 52", "gyro_x")


def test_nan_and_inf_rows(c: httpx.Client) -> None:
    refused(upload(c, with_line_52("0.50,nan,nan,nan\n")), 422, "line 52", "non-finite")
    refused(upload(c, with_line_52("0.50,0.1,inf,0.3\n")), 422, "line 52", "non-finite")


def test_non_monotonic_timestamps(c: httpx.Client) -> None:
    refused(upload(c, with_line_52("0.10,0.1,0.2,0.3\n")), 422, "line 52", "not after")


def test_one_row_and_header_only(c: httpx.Client) -> None:
    refused(upload(c, HEADER + rows(1)), 422, "1 sample")
    refused(upload(c, HEADER), 422, "no data rows")


def test_too_many_columns(c: httpx.Client) -> None:
    wide = ",".join(f"c{i}" for i in range(100)) + "\n" + ("1," * 99 + "1\n") * 40
    # refused while parsing (the service's read budget), before any array is built
    refused(upload(c, wide, rate="100"), 422, "100 columns", "line 1", "max_columns=64")


def test_pickle_bearing_npy_and_npz(c: httpx.Client) -> None:
    refused(upload(c, pickled_npy(), "imu.npy", "application/octet-stream"), 422, "pickle")
    refused(upload(c, pickled_npz(), "imu.npz", "application/octet-stream"), 422, "pickle")


def test_corrupt_binary_containers(c: httpx.Client) -> None:
    refused(upload(c, b"\x93NUMPYgarbage", "imu.npy"), 422, ".npy")
    refused(upload(c, b"PK\x03\x04garbage", "imu.npz"), 422, ".npz")
    refused(upload(c, b"\x1f\x8bgarbage", "imu.csv.gz"), 422, "gzip")


# -- loader options ---------------------------------------------------------------------------

@pytest.mark.parametrize(("field", "value", "words"), [
    ("rate", "abc", ("rate", "'abc'")),
    ("rate", "-5", ("rate",)),
    ("rate", "nan", ("rate",)),
    ("gyro_unit", "furlong", ("gyro_unit", "furlong")),
    ("columns", "99", ("column", "99")),
    ("time_column", "999", ("time column", "999")),
    ("time_column", "\u00b2", ("time",)),  # a unicode digit: str.isdigit() but not int()
    ("columns", "1,\u00b2", ("column",)),
    ("gaps", "sometimes", ("gaps", "sometimes")),
    ("kinds", "gyro_x=laser", ("kinds", "laser")),
    ("units", "nonsense", ("units", "nonsense")),
])
def test_bad_loader_option(c: httpx.Client, field: str, value: str,
                           words: tuple[str, ...]) -> None:
    refused(upload(c, GOOD, **{field: value}), 422, *words)


# -- names and form fields --------------------------------------------------------------------

def test_path_like_name(c: httpx.Client) -> None:
    refused(upload(c, GOOD, name="../../etc/passwd"), 422, "name", "path")
    refused(upload(c, GOOD, name="/etc/passwd"), 422, "name", "path")
    refused(upload(c, GOOD, name="..\\..\\win.ini"), 422, "name", "path")
    refused(c.post("/recordings", content=GOOD, params={"name": "../../etc/passwd"}), 422,
            "name", "path")


def test_path_like_file_name(c: httpx.Client) -> None:
    refused(upload(c, GOOD, "../../x.csv"), 422, "file name", "path")
    refused(upload(c, GOOD, "..\\x.csv"), 422, "file name", "path")


def test_control_characters_in_name(c: httpx.Client) -> None:
    refused(upload(c, GOOD, name="a\x00b"), 422, "name")
    refused(upload(c, GOOD, name="a\nb"), 422, "name", "control")


def test_unknown_form_field_and_query_parameter(c: httpx.Client) -> None:
    refused(upload(c, GOOD, evil="1"), 422, "unknown form field", "'evil'")
    refused(c.post("/recordings", content=GOOD, params={"evil": "1"}), 422,
            "unknown query parameter", "'evil'")


def test_too_many_form_fields(c: httpx.Client) -> None:
    body = b"".join(b'--bnd\r\nContent-Disposition: form-data; name="name"\r\n\r\nx\r\n'
                    for _ in range(50)) + b"--bnd--\r\n"
    refused(c.post("/recordings", content=body,
                   headers={"content-type": "multipart/form-data; boundary=bnd"}), 422,
            "fields")


def test_too_long_form_fields(c: httpx.Client) -> None:
    refused(upload(c, GOOD, name="x" * 10_000), 422, "'name'", "too long", "4096")
    refused(upload(c, GOOD, rate="1" * 5000), 422, "'rate'", "too long")
    refused(upload(c, GOOD, units="x" * 200_000), 422, "form field", "too long")
    refused(c.post("/recordings", content=GOOD, params={"name": "x" * 10_000}), 422,
            "'name'", "too long")


def test_two_files(c: httpx.Client) -> None:
    r = c.post("/recordings", files=[("file", ("a.csv", GOOD, "text/csv")),
                                     ("file", ("b.csv", GOOD, "text/csv"))])
    refused(r, 422, "file")


# -- size limit -------------------------------------------------------------------------------

BIG = (HEADER + rows(25_000)).encode() * 4  # ~2 MB, over the 1 MiB limit


def test_oversize_with_content_length(c: httpx.Client) -> None:
    assert 1.8e6 < len(BIG) < 2.5e6
    refused(upload(c, BIG), 413, "too large", "1 MiB")
    refused(c.post("/recordings", content=BIG, headers={"content-type": "text/csv"}), 413,
            "too large")


def _chunks(data: bytes, size: int = 64 * 1024) -> Iterator[bytes]:
    for i in range(0, len(data), size):
        yield data[i:i + size]


def test_oversize_chunked_raw(c: httpx.Client) -> None:
    r = c.post("/recordings", content=_chunks(BIG), headers={"content-type": "text/csv"})
    assert r.request.headers.get("transfer-encoding") == "chunked"
    assert "content-length" not in r.request.headers
    refused(r, 413, "too large")


def test_oversize_chunked_multipart(c: httpx.Client) -> None:
    def parts() -> Iterator[bytes]:
        yield (b'--bnd\r\nContent-Disposition: form-data; name="file"; filename="a.csv"\r\n'
               b"Content-Type: text/csv\r\n\r\n")
        yield from _chunks(BIG)
        yield b"\r\n--bnd--\r\n"

    r = c.post("/recordings", content=parts(),
               headers={"content-type": "multipart/form-data; boundary=bnd"})
    assert r.request.headers.get("transfer-encoding") == "chunked"
    refused(r, 413, "too large")


def test_oversize_on_other_endpoints(c: httpx.Client) -> None:
    refused(c.post("/process-noise", content=BIG, headers={"content-type": "application/json"}),
            413, "too large")


# -- ids --------------------------------------------------------------------------------------

def test_bad_ids(c: httpx.Client, small: Server) -> None:
    for path in ("/recordings/../../etc/passwd", "/recordings/..%2F..%2Fetc%2Fpasswd",
                 "/jobs/../../etc/passwd"):
        assert raw_get(small, path) == 404, path
    refused(c.get("/recordings/nothex"), 404, "'nothex'")
    refused(c.get("/recordings/" + "a" * 32), 404, "no recording")
    refused(c.get("/recordings/nothex/analysis"), 404, "'nothex'")
    refused(c.get("/recordings/nothex/report"), 404, "'nothex'")
    refused(c.get("/recordings/nothex/kalibr.yaml"), 404, "'nothex'")
    refused(c.delete("/recordings/nothex"), 404, "'nothex'")
    refused(c.get("/jobs/xyz"), 404, "'xyz'")
    refused(c.get("/jobs/" + "0" * 32), 404, "no job")
    refused(c.get("/datasheets/nope"), 404, "'nope'")
    assert c.get("/datasheets/..%2F..%2Fetc%2Fpasswd").status_code == 404


# -- /process-noise ---------------------------------------------------------------------------

SPEC = {"gyro": {"arw": "0.3 deg/sqrt(h)"}}


def test_process_noise_needs_exactly_one_source(c: httpx.Client) -> None:
    refused(c.post("/process-noise", json={"dt": 0.01}), 422, "exactly one")
    refused(c.post("/process-noise", json={"datasheet": "adis16470", "spec": SPEC, "dt": 0.01}),
            422, "exactly one")


def test_process_noise_unknown_datasheet_and_recording(c: httpx.Client) -> None:
    refused(c.post("/process-noise", json={"datasheet": "nope9000", "dt": 0.01}), 404,
            "'nope9000'")
    refused(c.post("/process-noise", json={"recording": "nothex", "dt": 0.01}), 404,
            "'nothex'")


@pytest.mark.parametrize(("spec", "words"), [
    ({"gyro": {"arw": "abc"}}, ("arw", "abc")),
    ({"gyro": {"arw": "-1 deg/sqrt(h)"}}, ("arw", "negative")),
    ({"gyro": {"arw": "0.3 furlong"}}, ("arw", "furlong")),
    ({"gyro": {"arw": 0.3}}, ("arw", "unit")),
    ({"gyro": {"N": "0.3 deg/sqrt(h)"}}, ("[gyro].N", "unknown key")),
    ({"bogus": 1}, ("bogus",)),
    ({}, ("gyro",)),
    # figures the library accepts but whose squares overflow a double / give NaN in Qd
    ({"gyro": {"arw": "1e308 deg/sqrt(h)"}}, ("floating-point range",)),
    ({"gyro": {"turn_on_bias": "1e308 deg/h"}}, ("floating-point range",)),
    ({"gyro": {"quantization": "1e308 rad"}}, ("floating-point range",)),
    ({"gyro": {"bias_instability": "1 deg/h", "bias_instability_tau": "1e-300 s"}},
     ("floating-point range",)),
    ({"gyro": {"gauss_markov": [{"sigma": "1 deg/h", "tau_c": "1e-300 s"}]}},
     ("floating-point range",)),
])
def test_process_noise_bad_spec(c: httpx.Client, spec: dict[str, Any],
                                words: tuple[str, ...]) -> None:
    refused(c.post("/process-noise", json={"spec": spec, "dt": 0.01}), 422, "spec", *words)


@pytest.mark.parametrize("dt", [0, -1, -1e-9, "nan", "inf", 1e6, "abc", None])
def test_process_noise_bad_dt(c: httpx.Client, dt: Any) -> None:
    refused(c.post("/process-noise", json={"datasheet": "adis16470", "dt": dt}), 422, "dt")


@pytest.mark.parametrize(("extra", "field"), [
    ({"layout": "ins99"}, "layout"), ({"format": "exe"}, "format"),
    ({"latitude": 90}, "latitude"), ({"latitude": "nan"}, "latitude"),
    ({"evil": 1}, "evil"), ({"datasheet": "x" * 1000}, "datasheet"),
])
def test_process_noise_bad_field(c: httpx.Client, extra: dict[str, Any], field: str) -> None:
    body = {"datasheet": "adis16470", "dt": 0.01, **extra}
    refused(c.post("/process-noise", json=body), 422, field)


def test_process_noise_not_json(c: httpx.Client) -> None:
    for body in (b"not json", b"[1, 2]", b'{"dt": 0.01', b"{\"spec\": " + b"[" * 5000):
        r = c.post("/process-noise", content=body, headers={"content-type": "application/json"})
        assert 400 <= r.status_code < 500, (r.status_code, r.text)
        assert detail(r)


# -- HTML escaping and CORS -------------------------------------------------------------------

EVIL_NAME = "<script>alert(1)</script>"
EVIL_CHANNELS = ("<script>alert(3)</script>", "<!--<script>gx")


def noisy_csv(n: int, header: str) -> str:
    """``n`` rows of white noise at 100 Hz under ``header`` (t + 2 gyro columns)."""
    rng = np.random.default_rng(7)
    d = rng.normal(0.0, 0.1, (n, 2))
    return header + "".join(f"{i * 0.01:.2f},{a:.6f},{b:.6f}\n" for i, (a, b) in enumerate(d))


@pytest.fixture(scope="module")
def evil_recording(small: Server) -> dict[str, Any]:
    """A recording with a script-tag display name and channel names, analysed."""
    header = f"t [s],{EVIL_CHANNELS[0]} [deg/s],{EVIL_CHANNELS[1]} [deg/s]\n"
    with small.client() as client:
        r = upload(client, noisy_csv(2000, header), name=EVIL_NAME)
        assert r.status_code == 201, r.text
        ids = r.json()
        r2 = upload(client, GOOD, '<img src=x onerror="alert(2)">.csv')
        assert r2.status_code == 201, r2.text
        job = wait_job(client, ids["job_id"])
        assert job["status"] == "succeeded", job
        wait_job(client, r2.json()["job_id"])
        report = client.get(f"/recordings/{ids['id']}/report")
        assert report.status_code == 200
    return {**ids, "report": report.text}


def test_names_are_escaped_on_the_home_page(c: httpx.Client,
                                            evil_recording: dict[str, Any]) -> None:
    meta = c.get(f"/recordings/{evil_recording['id']}").json()
    assert meta["name"] == EVIL_NAME  # JSON keeps it verbatim
    assert tuple(meta["names"]) == EVIL_CHANNELS
    page = c.get("/").text
    assert EVIL_NAME not in page and "&lt;script&gt;alert(1)&lt;/script&gt;" in page
    assert "<img src=x" not in page and "&lt;img src=x onerror=" in page


def test_names_are_escaped_in_the_report(evil_recording: dict[str, Any]) -> None:
    report = evil_recording["report"]
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in report
    for evil in (EVIL_NAME, *EVIL_CHANNELS[:1]):
        assert evil not in report  # in the figure JSON every '<' is written '\u003c'


def test_no_markup_in_the_report_figure_json(evil_recording: dict[str, Any]) -> None:
    blocks = re.findall(r'<script type="application/json"[^>]*>(.*?)</script>',
                        evil_recording["report"], flags=re.S)
    assert blocks
    for block in blocks:
        assert "<!--" not in block and "<script" not in block.lower()


def test_no_cors_by_default(c: httpx.Client) -> None:
    r = c.get("/health", headers={"Origin": ORIGIN})
    assert "access-control-allow-origin" not in r.headers
    r = c.options("/recordings", headers={"Origin": ORIGIN,
                                          "Access-Control-Request-Method": "POST"})
    assert "access-control-allow-origin" not in r.headers
    assert r.status_code < 500


def test_no_files_left_behind(c: httpx.Client, small: Server) -> None:
    """Refused uploads leave nothing in tmp/ and uploads/ (only accepted recordings stay)."""
    assert list((small.data_dir / "tmp").iterdir()) == []
    ids = {x["id"] for x in c.get("/recordings").json()}
    stored = {p.name.split(".")[0] for p in (small.data_dir / "uploads").iterdir()}
    assert stored == ids


# -- token, CORS on, unfinished analysis (guarded server) -------------------------------------

AUTH = {"Authorization": f"Bearer {TOKEN}"}


@pytest.fixture(scope="module")
def slow_recording(guarded: Server) -> dict[str, str]:
    """A recording whose analysis takes seconds (the 40 000-sample example), just uploaded."""
    with guarded.client() as client, recording.example_path().open("rb") as fh:
        r = client.post("/recordings", files={"file": ("static.csv", fh, "text/csv")},
                        headers=AUTH)
    assert r.status_code == 201, r.text
    ids: dict[str, str] = r.json()
    return ids


def test_results_before_the_analysis_finished(g: httpx.Client,
                                              slow_recording: dict[str, str]) -> None:
    rid = slow_recording["id"]
    for what in ("analysis", "report", "kalibr.yaml"):
        refused(g.get(f"/recordings/{rid}/{what}"), 409, "the analysis is")
    refused(g.post("/process-noise", json={"recording": rid, "dt": 0.01}, headers=AUTH), 409,
            "analysis")
    refused(g.delete(f"/recordings/{rid}", headers=AUTH), 409, "still")


@pytest.mark.parametrize("auth", [None, "Bearer wrong", f"Basic {TOKEN}", f"bearer{TOKEN}",
                                  "Bearer", "Bearer \u00e9t\u00e9", f"Bearer {TOKEN}x"])
def test_writes_need_the_token(g: httpx.Client, slow_recording: dict[str, str],
                               auth: str | None) -> None:
    headers: dict[bytes, bytes] = {} if auth is None else {
        b"Authorization": auth.encode("latin-1")}
    r = g.post("/recordings", files={"file": ("a.csv", GOOD, "text/csv")}, headers=headers)
    assert r.headers.get("www-authenticate") == "Bearer"
    refused(r, 401, "bearer token")
    refused(g.post("/recordings", content=GOOD, headers=headers), 401, "bearer token")
    refused(g.delete(f"/recordings/{slow_recording['id']}", headers=headers), 401,
            "bearer token")
    refused(g.post("/process-noise", json={"datasheet": "adis16470", "dt": 0.01},
                   headers=headers), 401, "bearer token")
    assert g.get(f"/recordings/{slow_recording['id']}").status_code == 200  # not deleted


def test_reads_stay_open(g: httpx.Client, slow_recording: dict[str, str]) -> None:
    rid = slow_recording["id"]
    for path in ("/health", "/", "/recordings", f"/recordings/{rid}", "/datasheets",
                 "/datasheets/adis16470", f"/jobs/{slow_recording['job_id']}"):
        assert g.get(path).status_code == 200, path
    assert 'name="token"' in g.get("/").text


def test_right_token_works(g: httpx.Client) -> None:
    r = g.post("/process-noise", json={"datasheet": "adis16470", "dt": 0.01}, headers=AUTH)
    assert r.status_code == 200, r.text


def test_cors_when_configured(g: httpx.Client) -> None:
    r = g.get("/health", headers={"Origin": ORIGIN})
    assert r.headers.get("access-control-allow-origin") == ORIGIN
    r = g.get("/health", headers={"Origin": "http://evil.example"})
    assert "access-control-allow-origin" not in r.headers
    pre = g.options("/recordings", headers={"Origin": ORIGIN,
                                            "Access-Control-Request-Method": "POST",
                                            "Access-Control-Request-Headers": "authorization"})
    assert pre.status_code == 200
    assert pre.headers.get("access-control-allow-origin") == ORIGIN
    assert "authorization" in pre.headers.get("access-control-allow-headers", "").lower()


def test_guarded_analysis_still_finishes(g: httpx.Client,
                                         slow_recording: dict[str, str]) -> None:
    """After all that the slow analysis completes and can then be deleted (with the token)."""
    job = wait_job(g, slow_recording["job_id"])
    assert job["status"] == "succeeded", job
    assert g.get(f"/recordings/{slow_recording['id']}/analysis").status_code == 200
    assert g.delete(f"/recordings/{slow_recording['id']}", headers=AUTH).status_code == 204
