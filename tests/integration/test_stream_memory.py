"""Peak memory of a streamed analysis (``load(..., stream=True)`` + ``pipeline.analyze``).

A 240 MB recording (5 million rows x 6 channels, float64 .npy) is analysed in subprocesses;
each one's peak resident memory is its own VmHWM (/proc/self/status). The bound is the design's: the
baseline of the same analysis of a tiny recording (interpreter, imports, compiled kernels),
plus one channel's phase (8 (N + 1) bytes; the noise identification reads long decimated
phases in place, :data:`imunoise.stats.noise_id._COPY_POINTS`), the Welch frame buffer
(:data:`imunoise.stats.spectrum.WELCH_BUFFER_BYTES`) and 64 MiB for chunk buffers and the
rest. The in-memory analysis of the same file must exceed that bound (it holds the samples and
every channel's phase, 96 N bytes): otherwise the test could not tell the two apart. The
streamed results equal the in-memory ones (OADEV to 1e-12). The intervals are the default
(``mode="imu"``, the spectral EDF, whose work is bounded in N: its stencils are solved at
≤ 512 samples).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from imunoise.stats.spectrum import WELCH_BUFFER_BYTES

N_ROWS = 5_000_000
RATE = 1000.0

CHILD = r"""
import json, sys, warnings
from imunoise import pipeline, recording
path, stream = sys.argv[1], sys.argv[2] == "1"
kinds = {f"c{j}": "gyro" if j < 3 else "accel" for j in range(6)}
with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    rec = recording.load(path, rate=1000.0, kinds=kinds, gyro_unit="rad/s",
                         accel_unit="m/s^2", stream=stream)
    an = pipeline.analyze(rec)
# VmHWM: the peak of this process's own address space. (ru_maxrss would not do: Linux carries
# it across execve, so a child started from a large pytest process reports the parent's size.)
hwm = next(int(line.split()[1]) for line in open("/proc/self/status")
           if line.startswith("VmHWM:"))
print(json.dumps({"oadev": an.allan["oadev"].deviation.tolist(), "n": rec.n_samples,
                  "chunked": type(rec).__name__, "hwm_kib": hwm}))
"""


def _write(path: Path, n: int) -> None:
    rng = np.random.default_rng(0)
    with open(path, "wb") as fh:
        np.lib.format.write_array_header_2_0(fh, {"descr": "<f8", "fortran_order": False,
                                                  "shape": (n, 6)})
        for a in range(0, n, 1 << 20):
            r = min(1 << 20, n - a)
            block = rng.standard_normal((r, 6)) * [1e-3] * 3 + [0, 0, 0, 0, 0, 9.8]
            block.tofile(fh)


def _run(path: Path, stream: bool) -> tuple[dict[str, object], int]:
    """(the child's JSON, its peak RSS in bytes)."""
    proc = subprocess.Popen([sys.executable, "-c", CHILD, str(path), "1" if stream else "0"],
                            stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    out = proc.stdout.read()
    _, status, usage = os.wait4(proc.pid, 0)
    assert os.waitstatus_to_exitcode(status) == 0, out
    proc.returncode = 0
    del usage  # (ru_maxrss includes the parent's size at the fork: see CHILD)
    doc = json.loads(out.strip().splitlines()[-1])
    return doc, int(doc["hwm_kib"]) * 1024


@pytest.mark.skipif(sys.platform != "linux", reason="VmHWM of /proc/self/status (Linux)")
def test_streamed_analysis_stays_within_the_design_bound(tmp_path: Path) -> None:
    tiny = tmp_path / "tiny.npy"
    _write(tiny, 20_000)
    _run(tiny, True)  # compiles the kernels into the cache when it is cold (not measured)
    _, base = _run(tiny, True)
    big = tmp_path / "big.npy"
    _write(big, N_ROWS)
    streamed, peak_stream = _run(big, True)
    in_memory, peak_memory = _run(big, False)
    bound = base + 8 * (N_ROWS + 1) + WELCH_BUFFER_BYTES + (64 << 20)
    mib = 1 << 20
    report = (f"baseline {base / mib:.0f} MiB, streamed {peak_stream / mib:.0f} MiB, in memory "
              f"{peak_memory / mib:.0f} MiB, bound {bound / mib:.0f} MiB")
    print(report)
    assert streamed["chunked"] == "ChunkedRecording" and in_memory["chunked"] == "Recording"
    assert peak_stream <= bound, report
    assert peak_memory > bound, report
    np.testing.assert_allclose(np.array(streamed["oadev"]), np.array(in_memory["oadev"]),
                               rtol=1e-12, atol=0)
