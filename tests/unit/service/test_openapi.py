"""The OpenAPI document says what the service does: bodies, media types, error answers.

The documented error statuses of each operation are checked against real answers of the app
(each error provoked for real), and each answer against the documented ``Error`` schema.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from imunoise.service.app import create_app
from imunoise.service.routes import recordings
from imunoise.service.settings import Settings
from imunoise.service.store import new_id

TOKEN = "s3cret"


@pytest.fixture()
def client(tmp_path: Path) -> Any:
    app = create_app(Settings(data_dir=tmp_path, api_token=TOKEN, max_upload_mb=0.01,
                              workers=1))
    with TestClient(app) as c:
        yield c


def _documented(schema: dict[str, Any], method: str, path: str) -> dict[str, Any]:
    responses: dict[str, Any] = schema["paths"][path][method]["responses"]
    return responses


def _is_error(doc: Any) -> bool:
    return isinstance(doc, dict) and isinstance(doc.get("detail"), str) and doc["detail"] != ""


def test_upload_body_and_media_types_are_documented(client: Any) -> None:
    schema = client.get("/openapi.json").json()
    body = schema["paths"]["/recordings"]["post"]["requestBody"]
    form = body["content"]["multipart/form-data"]["schema"]
    assert form["required"] == ["file"] and form["properties"]["file"]["format"] == "binary"
    assert set(recordings.OPTIONS) <= set(form["properties"])
    assert {"text/csv", "application/octet-stream"} <= set(body["content"])
    query = {p["name"] for p in schema["paths"]["/recordings"]["post"]["parameters"]}
    assert set(recordings.OPTIONS) | {"format"} <= query
    report = _documented(schema, "get", "/recordings/{rec_id}/report")["200"]["content"]
    assert list(report) == ["text/html"]
    kal = _documented(schema, "get", "/recordings/{rec_id}/kalibr.yaml")["200"]["content"]
    assert list(kal) == ["application/yaml"]
    q = _documented(schema, "post", "/process-noise")["200"]["content"]
    assert {"application/json", "application/yaml", "text/csv", "text/plain",
            "application/octet-stream"} == set(q)
    assert "HTTPValidationError" not in schema["components"]["schemas"]


def test_every_error_answer_is_documented_for_its_operation(client: Any) -> None:
    schema = client.get("/openapi.json").json()
    auth = {"Authorization": f"Bearer {TOKEN}"}
    store = client.app.state.store
    rec, job = new_id(), new_id()
    store.add_recording(rec, "r", str(store.upload_path(rec, ".csv")), {}, {}, job)
    cases = [
        ("get", "/recordings/{rec_id}", client.get(f"/recordings/{new_id()}")),
        ("get", "/recordings/{rec_id}/analysis", client.get(f"/recordings/{new_id()}/analysis")),
        ("get", "/recordings/{rec_id}/analysis", client.get(f"/recordings/{rec}/analysis")),
        ("get", "/recordings/{rec_id}/report", client.get(f"/recordings/{rec}/report")),
        ("get", "/recordings/{rec_id}/kalibr.yaml", client.get("/recordings/x/kalibr.yaml")),
        ("get", "/jobs/{job_id}", client.get(f"/jobs/{new_id()}")),
        ("get", "/datasheets/{name}", client.get("/datasheets/no-such-imu")),
        ("post", "/recordings", client.post("/recordings", content=b"t,gx\n")),
        ("post", "/recordings", client.post("/recordings", headers=auth,
                                            files={"file": ("a.exe", b"MZ", "x/y")})),
        ("post", "/recordings", client.post("/recordings", headers=auth,
                                            files={"file": ("a.csv", b"t,x\n1,2\n", "text/csv")},
                                            data={"rate": "fast"})),
        ("post", "/recordings", client.post("/recordings",  # over max_upload_mb = 0.01
                                            headers={**auth, "content-type": "text/csv"},
                                            content=b"1,2\n" * 10_000)),
        ("post", "/process-noise", client.post("/process-noise", json={"dt": 0.01})),
        ("post", "/process-noise", client.post("/process-noise", headers=auth,
                                               json={"dt": -1, "datasheet": "adis16470"})),
        ("post", "/process-noise", client.post("/process-noise", headers=auth,
                                               json={"dt": 0.01, "datasheet": "nope"})),
        ("delete", "/recordings/{rec_id}", client.delete(f"/recordings/{new_id()}",
                                                         headers=auth)),
    ]
    seen = set()
    for method, path, r in cases:
        documented = _documented(schema, method, path)
        assert 400 <= r.status_code < 600, (method, path, r.status_code, r.text)
        assert str(r.status_code) in documented, (method, path, r.status_code, list(documented))
        assert _is_error(r.json()), (method, path, r.text)
        ref = documented[str(r.status_code)]["content"]["application/json"]["schema"]
        assert ref == {"$ref": "#/components/schemas/Error"}
        seen.add(r.status_code)
    assert seen >= {401, 404, 409, 413, 415, 422}, seen  # (the cases above do provoke them)
