"""The characterization pipeline: Recording → Allan family → noise terms, and its JSON schema.

One schema, written once: the ``imunoise allan --json`` and ``imunoise analyze --json``
documents (and later the HTTP service's responses) are built here.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from imunoise import __version__
from imunoise.errors import InputError
from imunoise.noise import fit
from imunoise.stats import deviations as allan
from imunoise.stats import spectrum as spec

__all__ = ["DENSITY_CONVENTION", "Analysis", "ChannelNoise", "allan_document", "analyze",
           "kalibr_yaml", "spectrum_block"]

#: The convention note written beside every spectral noise density of the analysis JSON.
DENSITY_CONVENTION = ("N: two-sided density (sigma^2_Allan(tau) = N^2/tau); "
                      "one-sided ASD = sqrt(2) N")
#: Bands per decade of the log-binned spectrum in the analysis JSON.
SPECTRUM_PER_DECADE = 20


def stat_unit(stat: str, unit: str) -> str:
    """Unit of a statistic of a channel in ``unit`` (TDEV is in the integrated unit)."""
    if stat != "tdev":
        return unit
    return {"rad/s": "rad", "m/s^2": "m/s"}.get(unit, f"({unit})*s")


def allan_document(rec: Any, aset: allan.AllanSet) -> dict[str, Any]:
    """The ``imunoise allan --json`` document of a recording and its statistics."""
    channels: dict[str, Any] = {}
    for j, name in enumerate(rec.names):
        stats = {}
        for res in aset:
            block: dict[str, Any] = res.channel(j)
            block["unit"] = stat_unit(res.stat, rec.units[j])
            if res.noise_id:  # how α was identified at each τ: acf, b1, b1+rn or carried
                block["noise_id"] = [str(row[j]) for row in res.noise_id]
            stats[res.stat] = block
        channels[name] = {"kind": rec.kinds[j], "unit": rec.units[j], "stats": stats}
    first = next(iter(aset))
    return {
        "imunoise_version": __version__,
        "source": rec.source,
        "rate_hz": rec.rate_hz,
        "n_samples": rec.n_samples,
        "confidence": first.confidence,
        "edf_model": first.edf_model,
        "mode": first.mode,
        "warnings": list(rec.warnings),
        "channels": channels,
    }


@dataclass(frozen=True)
class ChannelNoise:
    """Noise terms of one channel: five-term fit, slope read-out and filter model.

    Units (channel unit U): N U/√Hz, B U, K U/√s, Q U·s, R U/s; GM σ U, τ_c s.
    """

    name: str
    kind: str
    unit: str
    five_term: fit.FiveTermFit
    readout: fit.Readout
    model: fit.FilterModelFit
    warnings: tuple[str, ...]

    def to_dict(self) -> dict[str, Any]:
        """The ``"noise"`` block of the analyze JSON."""
        ft = self.five_term
        return {
            "N": ft.N, "B": ft.B, "K": ft.K, "Q": ft.Q, "R": ft.R,
            "N_std": ft.N_std, "B_std": ft.B_std, "K_std": ft.K_std, "Q_std": ft.Q_std,
            "R_std": ft.R_std,
            "five_term_quality": ft.quality.to_dict(),
            "readout": self.readout.to_dict(),
            "model": self.model.to_dict(),
            "fit_quality": self.model.quality.to_dict(),
            "warnings": list(self.warnings),
        }


@dataclass(frozen=True)
class Analysis:
    """A characterized recording: its metadata, statistics and per-channel noise terms."""

    recording: Any
    allan: allan.AllanSet
    fit_stat: str
    channels: tuple[ChannelNoise, ...]
    #: One-sided Welch PSD of every channel (:func:`imunoise.stats.spectrum.welch`), or None.
    spectrum: spec.Spectrum | None = None
    #: The white density of each channel from the flat part of its ASD (None: not resolved).
    densities: tuple[spec.DensityEstimate | None, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """The ``imunoise analyze --json`` document (the allan document plus ``noise`` and
        ``spectrum``)."""
        doc = allan_document(self.recording, self.allan)
        doc["fit_stat"] = self.fit_stat
        for ch in self.channels:
            doc["channels"][ch.name]["noise"] = ch.to_dict()
        if self.spectrum is not None:
            binned = spec.log_bins(self.spectrum, SPECTRUM_PER_DECADE)
            for j, name in enumerate(self.recording.names):
                dens = self.densities[j] if j < len(self.densities) else None
                doc["channels"][name]["spectrum"] = spectrum_block(
                    binned, j, self.recording.units[j], dens)
        return doc


def spectrum_block(binned: spec.Spectrum, j: int, unit: str,
                   density: spec.DensityEstimate | None) -> dict[str, Any]:
    """The ``channels.<name>.spectrum`` block of the analyze JSON: channel ``j`` of a
    log-binned one-sided spectrum (unit of the channel ``unit``) and its white density."""
    psd = binned.psd[:, j]
    block: dict[str, Any] = {
        "sidedness": binned.sidedness,
        "units": {"f_hz": "Hz", "psd": f"({unit})^2/Hz", "asd": f"{unit}/sqrt(Hz)",
                  "N": f"{unit}/sqrt(Hz)"},
        "window": binned.window,
        "overlap": binned.overlap,
        "enbw_hz": binned.enbw,
        "segment": binned.segment,
        "n_averaged": binned.n_averaged,
        "f_hz": [float(v) for v in binned.frequencies],
        "psd": [float(v) for v in psd],
        "asd": [float(v) for v in np.sqrt(psd)],
        "dof": [float(v) for v in binned.dof],
        "noise_density": None,
    }
    if density is not None:
        block["noise_density"] = {
            "N": density.N, "asd_one_sided": density.asd_one_sided,
            "interval": list(density.interval), "confidence": density.confidence,
            "band_hz": list(density.band), "dof": density.dof, "slope": density.slope,
            "method": density.method, "convention": DENSITY_CONVENTION,
        }
    return block


def _fit_warnings(res: allan.AllanResult, j: int, ft: fit.FiveTermFit) -> list[str]:
    out = []
    if res.taus.size < 6:
        out.append(f"only {res.taus.size} averaging times: the fit is poorly constrained")
    if ft.quality.fraction_inside_ci < 0.8:
        out.append(f"the five-term model lies inside the measured intervals at only "
                   f"{100 * ft.quality.fraction_inside_ci:.0f} % of the taus")
    duration = res.taus[-1] * 2.0
    if ft.weighting != "gls":
        out.append(f"the five-term fit of {res.stat.upper()} treats the averaging times as "
                   f"independent (the AVAR covariance needs one gap-free OADEV): its standard "
                   f"errors are too small, by ~1.4x for K")
    if ft.K > 0 and ft.K_std > ft.K:
        out.append("rate/acceleration random walk K is not resolved (std > value): record "
                   f"longer than {duration:.0f} s")
    return out


def analyze(rec: Any, stats: Iterable[str] = ("oadev",), taus: str | int | Sequence[float] |
            np.ndarray = "octave", confidence: float = 0.683, fit_stat: str = "oadev",
            max_gm: int = 3,
            progress: Callable[[float], None] | None = None,
            edf: str | None = None, spectrum: bool = True, mode: str | None = None,
            tmp_dir: str | None = None) -> Analysis:
    """Characterize every channel of a recording.

    Parameters
    ----------
    rec : Recording or ChunkedRecording
        A loaded recording (:func:`imunoise.recording.load` / ``from_array``), SI units; a
        :class:`~imunoise.recording.chunked.ChunkedRecording` (``load(..., stream=True)``) is
        analysed in passes over its chunks with bounded memory
        (:func:`imunoise.stats.streaming.deviations_chunked`,
        :func:`imunoise.stats.spectrum.welch_chunks`): the same results to round-off.
    stats : iterable of str
        Statistics to compute (``fit_stat`` is always added).
    taus, confidence
        As for :func:`imunoise.stats.deviations.deviations`.
    fit_stat : {"oadev", "adev", "totdev"}
        The statistic the noise terms are fitted to.
    max_gm : int
        Most Gauss-Markov terms of the filter model.
    progress : callable, optional
        Completed fraction 0..1 (the Allan part is 0..0.8, the fits 0.8..1).
    edf : {"greenhall", "sampled", "spectral"}, optional
        EDF model of the intervals (see :func:`imunoise.stats.deviations.deviations`);
        None: the default of :func:`~imunoise.stats.deviations.deviations`.
    mode : str, optional
        Passed to :func:`~imunoise.stats.deviations.deviations` as ``mode=`` when given.
    tmp_dir : str, optional
        ChunkedRecording only: directory of the temporary phase files (8 bytes per sample and
        channel; default the system temporary directory).
    spectrum : bool
        Also compute the one-sided Welch PSD of every channel (default segment, Hann, 50 %
        overlap, over the gap-free segments) and the white density of its flat part
        (:func:`imunoise.stats.spectrum.white_density`, at ``confidence``); skipped (None) when
        the recording is shorter than one 256-sample segment.
    """
    names = [s.strip().lower() for s in stats]
    fs = fit_stat.strip().lower()
    if fs not in ("oadev", "adev", "totdev"):
        raise InputError(f"fit_stat: expected oadev, adev or totdev, got {fit_stat!r}")
    if fs not in names:
        names.append(fs)
    segments = rec.segments if len(rec.segments) > 1 else None

    def allan_progress(f: float) -> None:
        if progress is not None:
            progress(0.8 * f)

    extra: dict[str, Any] = {}
    if edf is not None:
        extra["edf"] = edf
    if mode is not None:
        extra["mode"] = mode
    if _is_chunked(rec):
        from imunoise.stats.streaming import deviations_chunked

        aset = deviations_chunked(rec.chunks, rec.n_samples, rec.n_channels, rec.rate_hz,
                                  names, taus=taus, confidence=confidence,
                                  progress=allan_progress, segments=segments, tmp_dir=tmp_dir,
                                  **extra)
    else:
        aset = allan.deviations(rec.data, rec.rate_hz, names, taus=taus,
                                confidence=confidence, progress=allan_progress,
                                segments=segments, **extra)
    res = aset[fs]
    chans = []
    for j, name in enumerate(rec.names):
        ft = fit.fit_five_term(res, j)
        ro = fit.readout(res, j)
        fm = fit.fit_filter_model(res, j, max_gm=max_gm)
        chans.append(ChannelNoise(name, rec.kinds[j], rec.units[j], ft, ro, fm,
                                  tuple(_fit_warnings(res, j, ft))))
        if progress is not None:
            progress(0.8 + 0.2 * (j + 1) / len(rec.names))
    sp, dens = _spectrum(rec, confidence) if spectrum else (None, ())
    return Analysis(rec, aset, fs, tuple(chans), sp, dens)


def _is_chunked(rec: Any) -> bool:
    """Whether ``rec`` is a ChunkedRecording (samples by chunks, no ``data`` array)."""
    from imunoise.recording.chunked import ChunkedRecording

    return isinstance(rec, ChunkedRecording)


def _spectrum(rec: Any, confidence: float) -> tuple[spec.Spectrum | None,
                                                     tuple[spec.DensityEstimate | None, ...]]:
    longest = max(b - a for a, b in rec.segments)
    if longest < spec.MIN_SEGMENT:
        return None, ()
    if _is_chunked(rec):
        sp = spec.welch_chunks(rec.chunks, rec.n_samples, rec.n_channels, rec.rate_hz,
                               segments=rec.segments)
    else:
        sp = spec.welch(rec.data, rec.rate_hz, segments=rec.segments)
    dens: list[spec.DensityEstimate | None] = []
    for j in range(rec.n_channels):
        try:
            dens.append(spec.white_density(sp, j, confidence=confidence))
        except InputError:
            dens.append(None)
    return sp, tuple(dens)


def kalibr_yaml(an: Analysis, *, rostopic: str = "/imu0", rate_hz: float | None = None) -> str:
    """Kalibr ``imu.yaml`` of an analysis: :func:`imunoise.exports.kalibr_from_analysis` of its
    JSON document, so every route gives the same file for a recording.

    N and K come from the five-term fit; where the data do not resolve K (K = 0) its upper
    bound (:data:`~imunoise.exports.KALIBR_K_BOUND_SIGMAS` · K_std) is written, with a note,
    so that Kalibr (which refuses 0) and a filter never get a zero bias random walk.

    Raises
    ------
    imunoise.exports.ExportError
        No gyro or no accel channel, or a figure nothing bounds.
    """
    import json

    from imunoise.exports import kalibr_from_analysis

    # through JSON, exactly as the stored analysis.json is read back by the other routes
    doc = json.loads(json.dumps(an.to_dict(), allow_nan=False))
    return kalibr_from_analysis(doc, rate_hz=rate_hz, rostopic=rostopic,
                                label=an.recording.source).text
