"""KF-GINS (i2Nav-WHU/KF-GINS, the EKF GNSS/INS of Wuhan University) files and build, for
``benchmarks/nav_bench.py --mode end-to-end``.

Every format rule below is taken from KF-GINS's own source (GitHub ``i2Nav-WHU/KF-GINS``); the
file that states it is named next to the code. Summary:

IMU file (``src/fileio/imufileloader.h``, ``src/fileio/fileloader.cc``)
    Text, one epoch a line, fields split on any of ``", \\t"``; the first ``imudatalen`` (7)
    columns are ``time [s], dtheta_x, dtheta_y, dtheta_z [rad], dvel_x, dvel_y, dvel_z [m/s]``:
    INCREMENTS over (t_{k-1}, t_k] in the IMU frame, forward-right-down (FRD; the comment of
    ``initgyrbias`` in ``dataset/kf-gins.yaml``: "three axes of the imu (forward, right and
    down)"). ``dt`` is the stamp difference (``1/imudatarate`` when it is >= 0.1 s). No header
    or comment lines: every line is parsed with ``strtod``.
GNSS file (``src/fileio/gnssfileloader.h``)
    7 columns ``time [s], lat [deg], lon [deg], h [m], std_n, std_e, std_d [m]`` (13 with
    velocity, which KF-GINS does not use). Position of the antenna; ``gi_engine.cpp``
    ``gnssUpdate`` forms the innovation in NED (``Earth::DR``, ``dz = Dr (antenna_pos - blh)``)
    and uses ``R = diag(std^2)``, so the std are N, E, D. Position only (no velocity update).
Configuration (``src/kf_gins.cpp`` ``main`` / ``loadConfig``, ``dataset/kf-gins.yaml``)
    ``imupath, gnsspath, outputpath`` (a directory: ``KF_GINS_Navresult.nav``,
    ``KF_GINS_IMU_ERR.txt``, ``KF_GINS_STD.txt`` are written into it, one line per IMU epoch),
    ``imudatalen`` (int), ``imudatarate`` (int, Hz), ``starttime`` (>= the first IMU stamp),
    ``endtime`` (-1: to the end of the file; must be <= 604800), ``initpos [deg, deg, m]``,
    ``initvel`` (NED, m/s), ``initatt`` (roll, pitch, yaw, deg, ZYX Euler angles of the FRD
    body w.r.t. NED: ``Rotation::euler2matrix``), ``initgyrbias [deg/h]``, ``initaccbias
    [mGal]``, ``initgyrscale``/``initaccscale [ppm]``, ``initposstd [m]`` (N, E, D),
    ``initvelstd [m/s]``, ``initattstd [deg]``, optional ``initbgstd [deg/h]``, ``initbastd
    [mGal]``, ``initsgstd``/``initsastd [ppm]`` (default: the ``imunoise`` std), and
    ``imunoise: {arw [deg/sqrt(h)], vrw [m/s/sqrt(h)], gbstd [deg/h], abstd [mGal], gsstd
    [ppm], asstd [ppm], corrtime [h]}``: EVERY vector key is read ``as<std::vector<double>>``
    and indexed [0..2] (3 elements required; ``gsstd``/``asstd`` are required too),
    ``corrtime`` is one scalar for all bias and scale-factor states; ``antlever`` (antenna
    from the IMU, FRD, m).
Noise model (``src/kf-gins/gi_engine.cpp`` constructor, ``insPropagation``)
    ``Qc = diag(arw², vrw², 2/T·gbstd², 2/T·abstd², 2/T·gsstd², 2/T·asstd²)`` with
    ``T = corrtime``; bias and scale factors are first-order Gauss-Markov with ``F = -1/T``;
    ``P0`` of the biases is ``initbgstd²`` / ``initbastd²``.
Output (``src/kf_gins.cpp`` ``writeNavResult``)
    ``KF_GINS_Navresult.nav``: ``week(0) time lat[deg] lon[deg] h[m] vn ve vd roll pitch
    yaw[deg]`` of the IMU point, ``"%-15.9lf "`` per value.
Build (``CMakeLists.txt``)
    ``EXECUTABLE_OUTPUT_PATH ${PROJECT_SOURCE_DIR}/bin`` → ``<checkout>/bin/KF-GINS``;
    ThirdParty/ eigen-3.3.9, yaml-cpp-0.7.0, abseil-cpp-20220623.1 through add_subdirectory;
    no optimisation flag of its own (``CMAKE_CXX_FLAGS = -Wno-unused-result``): the Release
    build type supplies ``-O3 -DNDEBUG``.
"""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import time
from pathlib import Path
from typing import Any

import numpy as np

#: KF-GINS's single correlation time of every bias / scale-factor state, h (see
#: :func:`noise_params`).
CORR_TIME_H = 1.0
#: Scale-factor std given to KF-GINS when the noise model has none, ppm (``gsstd``/``asstd``
#: are required keys; the simulated IMU has no scale-factor error).
DEFAULT_SCALE_PPM = 10.0
#: Names of KF-GINS's output files (``src/kf_gins.cpp``).
NAV_FILE = "KF_GINS_Navresult.nav"
_RAD2DEG = 180.0 / math.pi
_MGAL = 1e-5          # m/s² per mGal
#: FRD = diag(1, -1, -1) · FLU (the simulator's body frame is FLU).
FLU_TO_FRD = np.array([1.0, -1.0, -1.0])


def _fmt(data: np.ndarray, digits: int | list[int]) -> bytes:
    from imunoise.recording.writer import format_block
    return format_block(data, digits)


def write_imu(path: Path, time_s: np.ndarray, gyro_flu: np.ndarray, accel_flu: np.ndarray,
              rate_hz: float, mode: str = "wb") -> None:
    """KF-GINS IMU text file: time, dtheta (rad), dvel (m/s), FRD (imufileloader.h).

    The simulator's rates are means over (t_{k-1}, t_k], so the increments are rate · dt
    exactly (dt = 1/rate_hz, the sample interval of imu.csv).
    """
    dt = 1.0 / rate_hz
    with open(path, mode) as fh:
        for i in range(0, time_s.size, 65536):
            sl = slice(i, i + 65536)
            blk = np.column_stack([time_s[sl], gyro_flu[sl] * FLU_TO_FRD * dt,
                                   accel_flu[sl] * FLU_TO_FRD * dt])
            fh.write(_fmt(blk, 12))


def write_gnss(path: Path, time_s: np.ndarray, lat_deg: np.ndarray, lon_deg: np.ndarray,
               h: np.ndarray, sigma_enu: np.ndarray, mode: str = "wb") -> None:
    """KF-GINS GNSS text file: time, lat, lon (deg), h (m), std N, E, D (gnssfileloader.h)."""
    blk = np.column_stack([time_s, lat_deg, lon_deg, h, sigma_enu[:, 1], sigma_enu[:, 0],
                           sigma_enu[:, 2]])
    with open(path, mode) as fh:
        fh.write(_fmt(blk, [12, 14, 14, 12, 12, 12, 12]))


def _gm_std(ft: Any, corr_time_s: float) -> float:
    """Std of KF-GINS's GM bias with correlation time T whose driving PSD 2σ²/T equals the
    model's bias-drift PSD (random walk K² + Σ 2σ_i²/τ_i of its GM terms)."""
    q = ft.random_walk ** 2 + sum(2.0 * g.sigma ** 2 / g.tau_c for g in ft.gauss_markov)
    return math.sqrt(q * corr_time_s / 2.0)


def noise_params(model: Any, rate_hz: float,
                 corr_time_h: float = CORR_TIME_H) -> tuple[dict[str, list[float]], str]:
    """KF-GINS ``imunoise`` block and initial bias / scale std (its units) of a NoiseModel.

    The mapping (per axis, from :meth:`AxisNoise.filter_terms`, the terms imunoise's own filter
    uses):

    * ``arw``/``vrw`` = the white noise N (rad/√s → deg/√h: · 180/π · 60; m/s/√s → m/s/√h:
      · 60): KF-GINS divides by 60 (kf_gins.cpp ``loadConfig``).
    * KF-GINS has one GM bias state per axis, one correlation time T for all. imunoise's
      model is a turn-on bias (random constant, P0 = turn_on²) plus GM term(s) σ_i, τ_i (the
      bias-instability floor, τ ≈ 53 s). A GM with T = τ would pull the 0.4 °/s turn-on bias
      covariance down to σ within a minute (before the heading bias is observable), so:
      T = ``corr_time_h`` (long), ``gbstd``/``abstd`` such that the driving PSD 2·std²/T
      equals the model's (K² + Σ 2σ_i²/τ_i: the same short-term drift), and
      ``initbgstd``/``initbastd`` = the turn-on bias (std of the constant to estimate).
    * scale factors: the model's (ppm), or :data:`DEFAULT_SCALE_PPM` when it has none.
    """
    t_s = corr_time_h * 3600.0
    out: dict[str, list[float]] = {k: [] for k in (
        "arw", "vrw", "gbstd", "abstd", "gsstd", "asstd", "initbgstd", "initbastd")}
    for ax in model.gyro:
        ft = ax.filter_terms(sample_rate=rate_hz)
        out["arw"].append(ft.white * _RAD2DEG * 60.0)
        out["gbstd"].append(_gm_std(ft, t_s) * _RAD2DEG * 3600.0)
        out["initbgstd"].append((ft.turn_on_bias or 0.0) * _RAD2DEG * 3600.0)
        out["gsstd"].append(ft.scale_factor * 1e6 if ft.scale_factor else DEFAULT_SCALE_PPM)
    for ax in model.accel:
        ft = ax.filter_terms(sample_rate=rate_hz)
        out["vrw"].append(ft.white * 60.0)
        out["abstd"].append(_gm_std(ft, t_s) / _MGAL)
        out["initbastd"].append((ft.turn_on_bias or 0.0) / _MGAL)
        out["asstd"].append(ft.scale_factor * 1e6 if ft.scale_factor else DEFAULT_SCALE_PPM)
    note = (f"KF-GINS noise: arw {out['arw'][0]:.3g} deg/sqrt(h), vrw {out['vrw'][0]:.3g} "
            f"m/s/sqrt(h), gbstd {out['gbstd'][0]:.3g} deg/h, abstd {out['abstd'][0]:.3g} mGal, "
            f"corrtime {corr_time_h:g} h, initbgstd {out['initbgstd'][0]:.4g} deg/h, "
            f"initbastd {out['initbastd'][0]:.4g} mGal, gsstd/asstd {out['gsstd'][0]:g}/"
            f"{out['asstd'][0]:g} ppm")
    return out, note


def _vec(v: Any) -> str:
    return "[" + ", ".join(f"{float(x):.12g}" for x in v) + "]"


def write_config(path: Path, *, imu: Path, gnss: Path, out_dir: Path, rate_hz: float,
                 start_s: float, lla_deg: Any, v_ned: Any, rpy_ned_deg: Any,
                 sigma_pos: Any, sigma_vel: Any, sigma_att_deg: Any,
                 noise: dict[str, list[float]], lever_frd: Any,
                 corr_time_h: float = CORR_TIME_H) -> None:
    """KF-GINS YAML configuration (keys of kf_gins.cpp ``main``/``loadConfig``)."""
    if abs(rate_hz - round(rate_hz)) > 1e-9:
        raise ValueError(f"KF-GINS reads imudatarate as an int, got {rate_hz!r} Hz")
    n = noise
    lines = [
        "# written by imunoise benchmarks/nav_bench.py (keys: KF-GINS src/kf_gins.cpp)",
        f'imupath: "{imu}"', f'gnsspath: "{gnss}"', f'outputpath: "{out_dir}"',
        "imudatalen: 7", f"imudatarate: {round(rate_hz)}",
        f"starttime: {start_s:.12g}", "endtime: -1",
        f"initpos: {_vec(lla_deg)}", f"initvel: {_vec(v_ned)}", f"initatt: {_vec(rpy_ned_deg)}",
        "initgyrbias: [0, 0, 0]", "initaccbias: [0, 0, 0]", "initgyrscale: [0, 0, 0]",
        "initaccscale: [0, 0, 0]",
        f"initposstd: {_vec(sigma_pos)}", f"initvelstd: {_vec(sigma_vel)}",
        f"initattstd: {_vec(sigma_att_deg)}",
        f"initbgstd: {_vec(n['initbgstd'])}", f"initbastd: {_vec(n['initbastd'])}",
        f"initsgstd: {_vec(n['gsstd'])}", f"initsastd: {_vec(n['asstd'])}",
        "imunoise:",
        f"  arw: {_vec(n['arw'])}", f"  vrw: {_vec(n['vrw'])}", f"  gbstd: {_vec(n['gbstd'])}",
        f"  abstd: {_vec(n['abstd'])}", f"  gsstd: {_vec(n['gsstd'])}",
        f"  asstd: {_vec(n['asstd'])}", f"  corrtime: {corr_time_h:.12g}",
        f"antlever: {_vec(lever_frd)}", ""]
    path.write_text("\n".join(lines), encoding="utf-8")


def _cache_flags(build: Path) -> str:
    cache = build / "CMakeCache.txt"
    if not cache.is_file():
        return "no CMakeCache.txt next to it: build type unknown"
    vals: dict[str, str] = {}
    for line in cache.read_text(encoding="utf-8", errors="replace").splitlines():
        for key in ("CMAKE_BUILD_TYPE", "CMAKE_CXX_FLAGS_RELEASE", "CMAKE_CXX_COMPILER"):
            if line.startswith(key + ":"):
                vals[key] = line.split("=", 1)[1]
    bt = vals.get("CMAKE_BUILD_TYPE", "")
    flags = vals.get("CMAKE_CXX_FLAGS_RELEASE", "") if bt == "Release" else ""
    return (f"CMAKE_BUILD_TYPE={bt or '(empty: no optimisation!)'} {flags}".strip()
            + f", compiler {vals.get('CMAKE_CXX_COMPILER', '?')}")


def find_or_build(path: str | os.PathLike[str], jobs: int = 2) -> tuple[Path, str]:
    """The KF-GINS binary of ``path`` (a binary, or a source checkout built on demand).

    A checkout (``CMakeLists.txt`` + ``src/``) is built with ``cmake -S PATH -B PATH/build
    -DCMAKE_BUILD_TYPE=Release && cmake --build PATH/build -j<jobs>`` unless
    ``PATH/bin/KF-GINS`` (its ``EXECUTABLE_OUTPUT_PATH``) already exists. Returns the binary
    and a note on how it was obtained (build type and flags from the CMake cache).
    """
    p = Path(path).expanduser().resolve()
    if p.is_file():
        if not os.access(p, os.X_OK):
            raise RuntimeError(f"--kfgins {p}: not an executable")
        return p, f"given binary {p} ({_cache_flags(p.parent.parent / 'build')})"
    if not (p / "CMakeLists.txt").is_file():
        raise RuntimeError(f"--kfgins {p}: neither a binary nor a KF-GINS checkout "
                           "(no CMakeLists.txt)")
    binary = p / "bin" / "KF-GINS"
    build = p / "build"
    if binary.is_file() and os.access(binary, os.X_OK):
        return binary, f"existing {binary} ({_cache_flags(build)})"
    if shutil.which("cmake") is None:
        raise RuntimeError("cmake not found: cannot build KF-GINS")
    cmds = [["cmake", "-S", str(p), "-B", str(build), "-DCMAKE_BUILD_TYPE=Release"],
            ["cmake", "--build", str(build), f"-j{jobs}"]]
    t0 = time.perf_counter()
    for cmd in cmds:
        print("  building KF-GINS: " + " ".join(cmd), flush=True)
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed ({r.returncode}):\n"
                               f"{r.stdout[-3000:]}\n{r.stderr[-3000:]}")
    if not binary.is_file():
        raise RuntimeError(f"KF-GINS built, but {binary} is missing")
    return binary, (f"built from source in {time.perf_counter() - t0:.0f} s "
                    f"({_cache_flags(build)})")


def last_line(path: Path) -> str:
    """The last non-empty line of a text file (read from its end)."""
    with open(path, "rb") as fh:
        fh.seek(0, os.SEEK_END)
        size = fh.tell()
        chunk = min(size, 65536)
        fh.seek(size - chunk)
        lines = [ln for ln in fh.read(chunk).decode("utf-8", "replace").splitlines()
                 if ln.strip()]
    if not lines:
        raise RuntimeError(f"{path}: empty")
    return lines[-1]


def final_nav(out_dir: Path) -> tuple[float, float, float, float]:
    """time, lat (deg), lon (deg), h of the last epoch of ``KF_GINS_Navresult.nav``."""
    v = [float(x) for x in last_line(out_dir / NAV_FILE).split()]
    return v[1], v[2], v[3], v[4]
