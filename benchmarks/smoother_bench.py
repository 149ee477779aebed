"""The Rauch-Tung-Striebel smoother against the forward filter on the tunnel drive.

    python benchmarks/smoother_bench.py [--seeds 3] [--scenario highway_tunnel]

Simulates the scenario (ADIS16465-1) for each seed, runs the filter GNSS/INS only (no wheels,
no NHC: the outage is bridged by the IMU alone) forward and with ``smooth = True``, and
prints, per seed and outage (GNSS gaps > 5 s), the largest horizontal error of each and their
ratio (the issue's target: the smoothed error well below the forward one), the position NEES
of each over the outage (3 expected; [1, 10] is the issue's band), and the run times (the
smoothed run includes the forward pass, the backward pass and the second output pass).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--scenario", default="highway_tunnel")
    args = ap.parse_args()
    from imunoise.nav import config, evaluate
    from imunoise.nav.filter import ekf
    from imunoise.simulate import drive as drv
    from imunoise.simulate import scenario as scn
    from imunoise.simulate import to_nav

    model = drv.load_noise_model("adis16465-1")
    ratios = []
    print(f"smoother vs forward filter, scenario {args.scenario}, GNSS/INS only")
    print(" seed  outage [s]       max h err fwd  smoothed  ratio   NEES pos fwd  smoothed"
          "   time fwd  smoothed")
    for seed in range(1, args.seeds + 1):
        d = drv.simulate_drive(scn.load_scenario(args.scenario), model, seed=seed)
        inp = to_nav.inputs_from_drive(d)
        truth = to_nav.truth_from_drive(d)
        cfg = dataclasses.replace(config.config_from_drive(d), wheel_config="none", nhc=False)
        ekf.run(inp.imu, model, cfg, inp.gnss, None)  # compile / load the kernels
        t0 = time.perf_counter()
        fwd = ekf.run(inp.imu, model, cfg, inp.gnss, None)
        t1 = time.perf_counter()
        smo = ekf.run(inp.imu, model, dataclasses.replace(cfg, smooth=True), inp.gnss, None)
        t2 = time.perf_counter()
        ef, es = evaluate.compare(fwd, truth), evaluate.compare(smo, truth)
        gt = np.asarray(inp.gnss.time)
        for g in np.flatnonzero(np.diff(gt) > 5.0):
            a, b = gt[g], gt[g + 1]
            sel = (ef.time > a) & (ef.time < b)
            hf = float(np.max(np.hypot(ef.err_ned[sel, 0], ef.err_ned[sel, 1])))
            hs = float(np.max(np.hypot(es.err_ned[sel, 0], es.err_ned[sel, 1])))
            ratios.append(hf / hs)
            print(f" {seed:4d}  {a:6.0f}-{b:<6.0f}  {hf:13.3f} m {hs:7.3f} m {hf / hs:6.1f}"
                  f"   {np.nanmean(ef.nees_pos[sel]):12.2f} {np.nanmean(es.nees_pos[sel]):9.2f}"
                  f"   {t1 - t0:7.2f} s {t2 - t1:7.2f} s")
    print(f"outage error ratio forward/smoothed: min {min(ratios):.1f}, median "
          f"{float(np.median(ratios)):.1f} (target: well above 1; the test asks >= 3)")


if __name__ == "__main__":
    main()
