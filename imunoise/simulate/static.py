"""Static six-axis IMU recordings with known noise terms.

:func:`simulate_static` returns a :class:`~imunoise.recording.Recording`; :class:`StaticStream`
yields the same samples chunk by chunk in bounded memory, and :func:`write_static` streams them
to a CSV (optionally gzip) or ``.npy`` file that ``imunoise analyze FILE`` reads with no options
(time column, kinds and units in the header).

The sensor sits still at a given latitude and height with a given attitude. Its true output is

* accelerometers: the specific force of a body at rest, ``f_b = C_bn · [0, 0, g]`` (ENU; the
  specific force points up: f = a − g with a = 0, Groves 2013 §2.4.7), g = normal gravity
  (Somigliana, :func:`imunoise.geo.earth.normal_gravity`);
* gyros: the Earth rate ``ω_ib_b = C_bn · ω_ie_n`` (optional), ω_ie_n = [0, Ω cos L, Ω sin L].

``C_nb = Rz(yaw) Ry(pitch) Rx(roll)`` (notes eqs. 2-4) maps the body frame (x forward, y left,
z up) to the local ENU frame; with the default zero attitude, body x points East and z up, so
the z accelerometer reads +g.

The output of each axis is (IEEE Std 952-1997 Annex C terms; rate data, NIST SP1065 §1)::

    y_k = Quantizer[(1 + s)·x_k + b_0 + ν_k]

with s the scale-factor error drawn once (1σ = ``AxisNoise.scale_factor``), b_0 the turn-on
bias drawn once (1σ = ``AxisNoise.turn_on_bias``), ν the additive noise of
:class:`~imunoise.simulate.noise.NoiseGenerator` (white, true flicker, Gauss-Markov, random
walk, ramp) and a real integrating quantizer when the model has a quantization term. With
``average = m`` the sensor runs internally at m times the output rate (noise and quantizer
there) and outputs the mean of m internal samples (eqs. 75-77).
"""

from __future__ import annotations

import gzip
import io
import math
import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any, Literal

import numpy as np

from imunoise.constants import DEG
from imunoise.errors import InputError
from imunoise.geo import earth
from imunoise.noise import models
from imunoise.recording import Recording
from imunoise.recording import writer as _csv
from imunoise.simulate.noise import NoiseGenerator, Quantizer, round_to_lsb

__all__ = [
    "CHANNELS",
    "DEFAULT_LATITUDE",
    "StaticFile",
    "StaticSetup",
    "StaticStream",
    "simulate_static",
    "write_static",
]

#: Channel names and SI units of a simulated static recording, in column order.
CHANNELS: tuple[tuple[str, str], ...] = (
    ("gyro_x", "rad/s"), ("gyro_y", "rad/s"), ("gyro_z", "rad/s"),
    ("accel_x", "m/s^2"), ("accel_y", "m/s^2"), ("accel_z", "m/s^2"),
)

#: Default latitude of the simulated sensor, rad (45°, as ``imunoise q``'s nominal state).
DEFAULT_LATITUDE: float = 45.0 * DEG

#: Largest recording accepted, samples (2³¹: ~124 days at 200 Hz).
_MAX_SAMPLES = 2**31


def _finite(name: str, value: Any, *, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise InputError(f"{name}: expected a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v) or (positive and v <= 0.0):
        raise InputError(f"{name}: must be a finite number{' > 0' if positive else ''}, got {v!r}")
    return v


@dataclass(frozen=True)
class StaticSetup:
    """Where and how the simulated sensor sits.

    Parameters
    ----------
    latitude : float
        Geodetic latitude, rad, in [−π/2, π/2].
    height : float
        Ellipsoidal height, m.
    rpy : tuple of 3 float
        Roll, pitch, yaw of the body (x forward, y left, z up) w.r.t. the local ENU frame, rad;
        ``C_nb = Rz(yaw) Ry(pitch) Rx(roll)`` (notes eqs. 2-4). Yaw is counted counter-clockwise
        from East.
    earth_rate : bool
        Put the Earth rate on the gyros.
    gravity : bool
        Put the specific force of gravity on the accelerometers (False: zero true signal).
    """

    latitude: float = DEFAULT_LATITUDE
    height: float = 0.0
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    earth_rate: bool = True
    gravity: bool = True

    def __post_init__(self) -> None:
        lat = _finite("latitude", self.latitude)
        if abs(lat) > math.pi / 2.0:
            raise InputError(f"latitude: must be within ±90° (±π/2 rad), got {lat!r} rad")
        object.__setattr__(self, "latitude", lat)
        object.__setattr__(self, "height", _finite("height", self.height))
        try:
            rpy = tuple(self.rpy)
        except TypeError:
            raise InputError(f"rpy: expected 3 angles in rad, got {self.rpy!r}") from None
        if len(rpy) != 3:
            raise InputError(f"rpy: expected 3 angles in rad, got {self.rpy!r}")
        object.__setattr__(self, "rpy", tuple(_finite(f"rpy[{i}]", a) for i, a in enumerate(rpy)))
        for name in ("earth_rate", "gravity"):
            if not isinstance(getattr(self, name), bool):
                raise InputError(f"{name}: expected True or False, got {getattr(self, name)!r}")

    @property
    def C_nb(self) -> np.ndarray:
        """Body → local ENU rotation ``Rz(yaw) Ry(pitch) Rx(roll)``, shape (3, 3)."""
        r, p, y = self.rpy
        cr, sr, cp, sp, cy, sy = (math.cos(r), math.sin(r), math.cos(p), math.sin(p),
                                  math.cos(y), math.sin(y))
        rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
        ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
        rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
        out: np.ndarray = rz @ ry @ rx
        return out

    def true_output(self) -> np.ndarray:
        """True gyro (rad/s) and accelerometer (m/s²) output in body axes, shape (6,)."""
        c_bn = self.C_nb.T
        omega = (c_bn @ np.asarray(earth.earth_rate_enu(self.latitude), dtype=float)
                 if self.earth_rate else np.zeros(3))
        g = float(earth.normal_gravity(self.latitude, self.height))
        f = c_bn @ np.array([0.0, 0.0, g]) if self.gravity else np.zeros(3)
        return np.concatenate([omega, f])

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (angles in rad)."""
        return {"latitude": self.latitude, "height": self.height, "rpy": list(self.rpy),
                "earth_rate": self.earth_rate, "gravity": self.gravity}


def _rng(seed: int | np.random.Generator) -> np.random.Generator:
    if isinstance(seed, np.random.Generator):
        return seed
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or int(seed) < 0:
        raise InputError(f"seed: expected an integer >= 0 or a numpy Generator, got {seed!r}")
    return np.random.default_rng(int(seed))


class StaticStream:
    """The samples of a simulated static recording, generated chunk by chunk.

    Iterating yields ``(time, data)`` pairs: ``time`` shape (n,) s from 0, ``data`` shape
    (n, 6) in SI (columns :data:`CHANNELS`). Memory is bounded by the chunk size (plus the
    noise generator's small O(N/block) flicker summary), whatever the duration; a stream can
    be iterated once.

    Parameters
    ----------
    model : NoiseModel
        Error model of the six axes.
    duration_s : float
        Length of the recording, s (> 0).
    rate_hz : float
        Output sample rate, Hz (> 0).
    seed : int or numpy.random.Generator
        Seed of everything random (turn-on biases, scale factors, noise).
    setup : StaticSetup
        Latitude, height, attitude, Earth rate and gravity switches.
    average : int
        Internal samples averaged per output sample (≥ 1).
    quantize : bool
        Apply the model's quantization term as a real quantizer (else it is left out).
    scale_factor : bool
        Draw and apply the scale-factor errors of the model.
    bias_instability : {"auto", "flicker", "model"}
        How B is realised (see :class:`~imunoise.simulate.noise.NoiseGenerator`).
    output_lsb : tuple of 2 float, optional
        Output resolution of the gyro (rad/s) and accelerometer (m/s²) registers; samples are
        rounded to it. None: no rounding.
    chunk : int
        Output samples per chunk.
    """

    def __init__(self, model: models.NoiseModel, duration_s: float, rate_hz: float,
                 seed: int | np.random.Generator, *, setup: StaticSetup | None = None,
                 average: int = 1, quantize: bool = True, scale_factor: bool = True,
                 bias_instability: Literal["auto", "flicker", "model"] = "auto",
                 output_lsb: tuple[float, float] | None = None, chunk: int = 65536) -> None:
        if not isinstance(model, models.NoiseModel):
            raise InputError(f"model: expected a NoiseModel, got {type(model).__name__}")
        self.model = model
        self.rate_hz = _finite("rate_hz", rate_hz, positive=True)
        duration = _finite("duration_s", duration_s, positive=True)
        n = round(duration * self.rate_hz)
        if n < 2:
            raise InputError(f"duration_s: {duration:g} s at {self.rate_hz:g} Hz gives {n} "
                             f"sample(s); need at least 2")
        if n > _MAX_SAMPLES:
            raise InputError(f"duration_s: {n} samples exceed the limit of {_MAX_SAMPLES}")
        self.n_samples = int(n)
        self.setup = setup if setup is not None else StaticSetup()
        if not isinstance(self.setup, StaticSetup):
            raise InputError(f"setup: expected a StaticSetup, got {type(self.setup).__name__}")
        if isinstance(average, bool) or not isinstance(average, int | np.integer) or average < 1:
            raise InputError(f"average: expected an integer >= 1, got {average!r}")
        self.average = int(average)
        if isinstance(chunk, bool) or not isinstance(chunk, int | np.integer) or chunk < 1:
            raise InputError(f"chunk: expected an integer >= 1, got {chunk!r}")
        self.chunk = int(chunk)
        if bias_instability not in ("auto", "flicker", "model"):
            raise InputError(f"bias_instability: expected 'auto', 'flicker' or 'model', got "
                             f"{bias_instability!r}")
        self.lsb: np.ndarray | None = None
        if output_lsb is not None:
            try:
                g_lsb, a_lsb = output_lsb
            except (TypeError, ValueError):
                raise InputError(f"output_lsb: expected (gyro rad/s, accel m/s²), got "
                                 f"{output_lsb!r}") from None
            lsb = [_finite("output_lsb[0]", g_lsb), _finite("output_lsb[1]", a_lsb)]
            if min(lsb) < 0.0:
                raise InputError(f"output_lsb: must be >= 0, got {output_lsb!r}")
            self.lsb = np.repeat(np.array(lsb), 3)
        axes = (*model.gyro, *model.accel)
        self.names = tuple(name for name, _ in CHANNELS)
        self.units = tuple(unit for _, unit in CHANNELS)
        rng = _rng(seed)
        r_bias, r_scale, r_noise = rng.spawn(3)
        turn_on = np.array([a.turn_on_bias or 0.0 for a in axes])
        self.turn_on_bias = turn_on * r_bias.standard_normal(6)
        sf = np.array([a.scale_factor or 0.0 for a in axes]) if scale_factor else np.zeros(6)
        self.scale_factor = sf * r_scale.standard_normal(6)
        self.true_output = self.setup.true_output()
        inner = self.rate_hz * self.average
        self._noise = NoiseGenerator(axes, inner, r_noise,
                                            bias_instability=bias_instability, turn_on=False)
        q = np.array([a.quantization for a in axes]) if quantize else np.zeros(6)
        self._quantizer = Quantizer(q * math.sqrt(12.0), inner) if np.any(q > 0) else None
        self._signal = (1.0 + self.scale_factor) * self.true_output + self.turn_on_bias
        self._used = False
        for t in (self.turn_on_bias, self.scale_factor, self.true_output):
            t.flags.writeable = False

    @property
    def duration_s(self) -> float:
        """Length of the recording, s (n_samples / rate_hz)."""
        return self.n_samples / self.rate_hz

    def constants(self) -> dict[str, Any]:
        """The drawn constants and the true signal per channel (JSON-ready, SI)."""
        return {"true_output": dict(zip(self.names, self.true_output.tolist(), strict=True)),
                "turn_on_bias": dict(zip(self.names, self.turn_on_bias.tolist(), strict=True)),
                "scale_factor": dict(zip(self.names, self.scale_factor.tolist(), strict=True))}

    def __iter__(self) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        if self._used:
            raise InputError("StaticStream: a stream can be iterated only once; build a new one")
        self._used = True
        m = self.average
        done = 0
        while done < self.n_samples:
            n = min(self.chunk, self.n_samples - done)
            x = self._noise.take(n * m) + self._signal
            if self._quantizer is not None:
                x = self._quantizer.apply(x)
            if m > 1:
                x = x.reshape(n, m, 6).mean(axis=1)
            if self.lsb is not None:
                x = round_to_lsb(x, self.lsb)
            t = np.arange(done, done + n, dtype=np.float64) / self.rate_hz
            done += n
            yield t, x


def simulate_static(model: models.NoiseModel | str, duration_s: float, rate_hz: float,
                    seed: int | np.random.Generator = 0, *, setup: StaticSetup | None = None,
                    **options: Any) -> Recording:
    """A simulated static recording of a six-axis IMU, in memory.

    Parameters
    ----------
    model : NoiseModel or str
        The error model, or a datasheet name / TOML path (read by
        :func:`imunoise.specs.sources.from_datasheet`).
    duration_s : float
        Length, s.
    rate_hz : float
        Sample rate, Hz.
    seed : int or numpy.random.Generator
        Seed of everything random.
    setup : StaticSetup, optional
        Latitude, height, attitude, Earth rate and gravity (default: 45° N, level, x East).
    **options
        ``average``, ``quantize``, ``scale_factor``, ``bias_instability``, ``output_lsb``,
        ``chunk`` of :class:`StaticStream`.

    Returns
    -------
    Recording
        Channels :data:`CHANNELS` (SI), ``time`` from 0, ``source`` naming the model.
    """
    stream = StaticStream(_model(model), duration_s, rate_hz, seed, setup=setup, **options)
    data = np.empty((stream.n_samples, 6))
    for t, x in stream:
        k = round(float(t[0]) * stream.rate_hz)
        data[k:k + len(t)] = x
    rec = Recording(rate_hz=stream.rate_hz, names=stream.names,
                    kinds=("gyro",) * 3 + ("accel",) * 3, units=stream.units, data=data,
                    time=np.arange(stream.n_samples) / stream.rate_hz,
                    source=f"simulated static ({stream.model.source or 'model'})")
    return rec


def _model(model: models.NoiseModel | str) -> models.NoiseModel:
    if isinstance(model, str):
        from imunoise.specs import sources

        return sources.from_datasheet(model)
    if not isinstance(model, models.NoiseModel):
        raise InputError(f"model: expected a NoiseModel or a datasheet name, got "
                         f"{type(model).__name__}")
    return model


@dataclass(frozen=True)
class StaticFile:
    """What :func:`write_static` wrote.

    Attributes
    ----------
    path : str
        The file.
    format : str
        ``"csv"``, ``"csv.gz"`` or ``"npy"``.
    n_samples : int
        Rows written.
    rate_hz : float
        Sample rate, Hz.
    bytes : int
        File size, bytes.
    constants : dict
        Drawn turn-on biases and scale factors and the true output per channel (SI).
    """

    path: str
    format: str
    n_samples: int
    rate_hz: float
    bytes: int
    constants: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary."""
        return {"path": self.path, "format": self.format, "n_samples": self.n_samples,
                "rate_hz": self.rate_hz, "bytes": self.bytes, "constants": self.constants}


def _file_format(path: Path) -> str:
    name = path.name.lower()
    if name.endswith((".csv.gz", ".txt.gz")):
        return "csv.gz"
    if name.endswith((".csv", ".txt")):
        return "csv"
    if name.endswith(".npy"):
        return "npy"
    raise InputError(f"out: {path.name}: unsupported extension; use .csv, .csv.gz, .txt or .npy")


#: Significant digits written to CSV: 1e-12 relative is far below any sensor noise (it is
#: ~1e-11 m/s² on a 9.8 m/s² reading, six orders below a navigation-grade accelerometer's µg).
_CSV_DIGITS = 12


def _csv_header(stream: StaticStream, note: Sequence[str]) -> str:
    lines = [f"# {s}" for s in note]
    lines.append(",".join(["time [s]", *(f"{n} [{u}]" for n, u in CHANNELS)]))
    return "\n".join(lines) + "\n"


def _write_csv(fh: IO[bytes] | gzip.GzipFile, stream: StaticStream, note: Sequence[str]) -> None:
    fh.write(_csv_header(stream, note).encode("utf-8"))
    digits = [_csv.MAX_DIGITS] + [_CSV_DIGITS] * 6  # the time column exact to 1e-15
    for t, x in stream:
        fh.write(_csv.format_block(np.column_stack([t, x]), digits))


def _write_npy(fh: IO[bytes], stream: StaticStream) -> None:
    dtype = np.dtype([("time [s]", "<f8"), *((f"{n} [{u}]", "<f8") for n, u in CHANNELS)])
    header = {"descr": np.lib.format.dtype_to_descr(dtype), "fortran_order": False,
              "shape": (stream.n_samples,)}
    np.lib.format.write_array_header_2_0(fh, header)
    for t, x in stream:
        rec = np.empty(len(t), dtype=dtype)
        rec["time [s]"] = t
        for j, (n, u) in enumerate(CHANNELS):
            rec[f"{n} [{u}]"] = x[:, j]
        fh.write(rec.tobytes())


def write_static(out: str | os.PathLike[str], stream: StaticStream,
                 note: Sequence[str] = ()) -> StaticFile:
    """Stream a simulated static recording to a file, in bounded memory.

    Parameters
    ----------
    out : path
        ``.csv`` / ``.txt`` (comma separated, ``#`` comment lines with ``note``, a header
        ``time [s],gyro_x [rad/s],...,accel_z [m/s^2]``, 12 significant digits, see
        :mod:`imunoise.recording.writer`), the same
        gzip-compressed (``.csv.gz``), or ``.npy`` (a structured array whose field names carry
        the units, float64, lossless).
    stream : StaticStream
        The samples (consumed).
    note : sequence of str
        Comment lines for the CSV header (provenance: model, seed, setup).

    Returns
    -------
    StaticFile
        What was written. A partial file is removed when writing fails.
    """
    path = Path(out)
    fmt = _file_format(path)
    tmp = path.with_name(path.name + ".part")
    try:
        if fmt == "npy":
            with open(tmp, "wb") as fb:
                _write_npy(fb, stream)
        elif fmt == "csv.gz":
            with gzip.open(tmp, "wb", compresslevel=6) as fz:
                _write_csv(fz, stream, note)
        else:
            with open(tmp, "wb", buffering=io.DEFAULT_BUFFER_SIZE * 64) as ft:
                _write_csv(ft, stream, note)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return StaticFile(str(path), fmt, stream.n_samples, stream.rate_hz, path.stat().st_size,
                      stream.constants())
