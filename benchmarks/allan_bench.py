"""Speed and memory of the Allan engine against allantools, measured in the same run.

    python benchmarks/allan_bench.py [--samples 10000000] [--channels 6] [--skip-allantools]

Computes OADEV, MDEV, TDEV, OHDEV and TOTDEV with confidence intervals at octave taus on
``channels`` x ``samples`` of synthetic rate data (white + random-walk noise with an offset), then
the same five statistics through allantools, channel by channel, with what allantools needs for
the same output: its lag-1 ACF noise identification and Greenhall EDF + chi-square interval at
every tau. Each side runs in its own fresh process so that its peak resident memory is its own.
Prints both times, the ratio, peak memory (extra over the process before the call, and as a
multiple of the input array), and imunoise's time at 1M and 3M samples to show linear growth.
Targets (issue 2): >= 5x faster than allantools, peak extra memory <= 3x the input array.
"""

from __future__ import annotations

import argparse
import contextlib
import multiprocessing as mp
import os
import resource
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

STATS = ("oadev", "mdev", "tdev", "ohdev", "totdev")
RATE = 100.0


def make_data(n: int, k: int, seed: int = 1) -> np.ndarray:
    """(n, k) float64 rate data generated in chunks (white + random walk + offset)."""
    rng = np.random.default_rng(seed)
    out = np.empty((n, k))
    chunk = 1_000_000
    walk = np.zeros(k)
    for a in range(0, n, chunk):
        b = min(n, a + chunk)
        w = rng.normal(size=(b - a, k))
        steps = 1e-3 * rng.normal(size=(b - a, k))
        rw = walk + np.cumsum(steps, axis=0)
        walk = rw[-1]
        out[a:b] = 0.5 + w + rw
    return out


def _rss_mb() -> float:
    with open("/proc/self/status", encoding="ascii") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def _peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _run_imunoise(n: int, k: int, queue: mp.Queue) -> None:  # type: ignore[type-arg]
    from imunoise.stats import deviations as allan

    allan.deviations(np.random.default_rng(0).normal(size=(2000, 2)), RATE, STATS)  # JIT warm
    data = make_data(n, k)
    before = _rss_mb()
    t0 = time.perf_counter()
    aset = allan.deviations(data, RATE, STATS, taus="octave")
    dt = time.perf_counter() - t0
    ok = all(np.all(np.isfinite(r.ci_low)) and np.all(np.isfinite(r.ci_high)) for r in aset)
    queue.put({"seconds": dt, "peak_extra_mb": _peak_mb() - before, "peak_mb": _peak_mb(),
               "input_mb": data.nbytes / 2**20, "finite": ok,
               "n_taus": aset["oadev"].taus.size})


def _allantools_channel(y: np.ndarray, at: object) -> None:
    """What allantools needs for deviations + Greenhall intervals at octave taus."""
    from scipy import stats as _st  # noqa: F401  (allantools imports it anyway)

    n_phase = y.size + 1
    for stat in STATS:
        fn = getattr(at, stat)
        taus, devs, _, _ = fn(y, rate=RATE, data_type="freq", taus="octave")
        x = np.concatenate([[0.0], np.cumsum(y)]) / RATE
        for tau, dev in zip(taus, devs, strict=True):
            m = round(tau * RATE)
            try:
                alpha = int(at.autocorr_noise_id(x, m, data_type="phase")[0])
            except Exception:
                alpha = 0
            try:
                if stat == "totdev":
                    edf = at.edf_totdev(n_phase, m, alpha)
                else:
                    d = 3 if stat == "ohdev" else 2
                    edf = at.edf_greenhall(alpha=alpha, d=d, m=m, N=n_phase,
                                           overlapping=True, modified=stat in ("mdev", "tdev"))
                at.confidence_interval(dev, edf, ci=0.683)
            except Exception:
                pass  # allantools refuses some (alpha, m) combinations: no interval there


def _run_allantools(n: int, k: int, queue: mp.Queue) -> None:  # type: ignore[type-arg]
    import warnings

    import allantools as at

    warnings.simplefilter("ignore")
    data = make_data(n, k)
    before = _rss_mb()
    t0 = time.perf_counter()
    with open(os.devnull, "w") as quiet, contextlib.redirect_stdout(quiet):  # allantools prints
        for j in range(k):
            _allantools_channel(np.ascontiguousarray(data[:, j]), at)
    dt = time.perf_counter() - t0
    queue.put({"seconds": dt, "peak_extra_mb": _peak_mb() - before, "peak_mb": _peak_mb(),
               "input_mb": data.nbytes / 2**20})


def _in_child(target: object, n: int, k: int) -> dict:
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    p = ctx.Process(target=target, args=(n, k, q))
    p.start()
    res = q.get()
    p.join()
    q.close()
    q.join_thread()
    return res


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--samples", type=int, default=10_000_000)
    ap.add_argument("--channels", type=int, default=6)
    ap.add_argument("--skip-allantools", action="store_true")
    args = ap.parse_args()
    n, k = args.samples, args.channels
    print(f"Allan benchmark: {k} channels x {n:,} samples, stats {', '.join(STATS)}, "
          f"octave taus, 0.683 intervals")
    growth = []
    for nn in sorted({min(n, 1_000_000), min(n, 3_000_000)}):
        if nn < n:
            r = _in_child(_run_imunoise, nn, k)
            growth.append((nn, r["seconds"]))
            print(f"imunoise  {nn:>11,} samples: {r['seconds']:8.2f} s")
    ours = _in_child(_run_imunoise, n, k)
    growth.append((n, ours["seconds"]))
    print(f"imunoise  {n:>11,} samples: {ours['seconds']:8.2f} s  ({ours['n_taus']} taus, "
          f"all intervals finite: {ours['finite']})")
    print(f"  input array {ours['input_mb']:.0f} MB; peak extra memory "
          f"{ours['peak_extra_mb']:.0f} MB = {ours['peak_extra_mb'] / ours['input_mb']:.2f}x "
          f"input; peak RSS {ours['peak_mb']:.0f} MB = {ours['peak_mb'] / ours['input_mb']:.2f}x "
          f"input")
    if len(growth) > 1:
        base_n, base_t = growth[0]
        for nn, t in growth[1:]:
            print(f"  growth {base_n:,} -> {nn:,} samples (x{nn / base_n:.1f}): "
                  f"time x{t / base_t:.2f}")
    if not args.skip_allantools:
        ref = _in_child(_run_allantools, n, k)
        print(f"allantools {n:>10,} samples: {ref['seconds']:8.2f} s; peak extra memory "
              f"{ref['peak_extra_mb']:.0f} MB")
        print(f"RATIO allantools / imunoise = {ref['seconds'] / ours['seconds']:.1f}x "
              f"(target >= 5x)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
