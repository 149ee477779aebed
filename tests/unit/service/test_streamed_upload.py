"""An upload larger than the service's streaming threshold (``IMUNOISE_STREAM_ABOVE_MB``) is
validated, stored and analysed chunk by chunk: the functions the upload route and the job run
(``routes.recordings._validate``, ``worker.save_validated`` / ``load_validated`` /
``analyze_files``), checked against the same upload kept in memory."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from imunoise import recording
from imunoise.errors import ImunoiseError
from imunoise.service import worker
from imunoise.service.routes.recordings import _validate
from imunoise.service.settings import Settings
from imunoise.service.store import Store


def _upload(tmp_path: Path) -> Path:
    rng = np.random.default_rng(11)
    n = 30_000
    data = np.column_stack([1e-3 * rng.normal(size=n) + 1e-6 * np.cumsum(rng.normal(size=n)),
                            9.81 + 1e-2 * rng.normal(size=n)])
    path = tmp_path / "big.npy"
    np.save(path, data)
    return path


def _numbers(doc: dict) -> dict[str, np.ndarray]:
    out = {}
    for name, ch in doc["channels"].items():
        for stat, block in ch["stats"].items():
            out[f"{name}.{stat}"] = np.asarray(block["deviation"], dtype=float)
            out[f"{name}.{stat}.edf"] = np.asarray(block["edf"], dtype=float)
        out[f"{name}.N"] = np.asarray([ch["noise"]["N"]], dtype=float)
    return out


def test_a_streamed_upload_is_stored_and_analysed_like_one_in_memory(tmp_path: Path) -> None:
    path = _upload(tmp_path)
    kw = {"rate": 100.0, "kinds": {"c0": "gyro", "c1": "accel"}, "gyro_unit": "rad/s",
          "accel_unit": "m/s^2"}
    limits = Settings().read_limits
    streamed = _validate(path, kw, 64, 10**8, limits, stream_above=64 << 10)  # 64 KiB
    in_memory = _validate(path, kw, 64, 10**8, limits)
    assert isinstance(streamed, recording.ChunkedRecording)
    assert isinstance(in_memory, recording.Recording)
    assert streamed.to_dict() == in_memory.to_dict()

    store = Store(tmp_path / "data")
    s_path, m_path = store.data_path("s1"), store.data_path("m1")
    s_path.parent.mkdir(parents=True, exist_ok=True)
    worker.save_validated(streamed, s_path)
    streamed.close()
    worker.save_validated(in_memory, m_path)
    npy = worker.streamed_samples_path(s_path)
    assert npy.exists() and not worker.streamed_samples_path(m_path).exists()
    np.testing.assert_array_equal(np.load(npy), in_memory.data)  # the samples, bit for bit
    with np.load(s_path) as z:
        assert z["data"].shape == (0, 2) and bool(z["streamed"])  # the .npz: metadata only

    back = worker.load_validated(s_path)
    assert isinstance(back, recording.ChunkedRecording)
    try:
        files_s = worker.analyze_files(back)
    finally:
        back.close()
    files_m = worker.analyze_files(worker.load_validated(m_path))
    assert set(files_s) == set(files_m)
    doc_s = json.loads(files_s["analysis.json"])
    doc_m = json.loads(files_m["analysis.json"])
    assert doc_s["n_samples"] == doc_m["n_samples"] == 30_000
    a, b = _numbers(doc_s), _numbers(doc_m)
    assert a.keys() == b.keys() and len(a) >= 6  # oadev, its EDF and N per channel
    for key in a:  # the streamed Allan engine equals the in-memory one to round-off
        np.testing.assert_allclose(a[key], b[key], rtol=1e-9, err_msg=key)

    # the dask path ships bytes: a recording stored streamed is refused there, by name
    with pytest.raises(ImunoiseError, match="larger than memory"):
        worker.load_validated(s_path.read_bytes())
    # deleting the recording removes the samples file too
    store.remove_files("s1")
    assert not npy.exists() and not s_path.exists()
    store.close()
