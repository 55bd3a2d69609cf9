#!/usr/bin/env python3
"""The instantaneous EM model against the averaged one: maintenance through the master, the same
SSP, side by side in one run (default one orbit at ω_f = 16π, 0.1 s communication step).

    python benchmarks/instantaneous.py [--orbits 1] [--ac-frequency 50.27]

Prints wall time and the errors the AC modulation adds (the paper's oscillation): worst position
error, |σ|, wheel-share deviation of max |L|, and the amplitude of ω. Wall times include recording
every step (0.1 s = 0.8 AC periods at 16π, so the samples walk through the AC phase).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from cosim.algorithm.master import Master  # noqa: E402
from emff_system.metrics import SERIES, from_recording, summary  # noqa: E402
from emff_system.scenarios import scenarios  # noqa: E402
from orbit_plant.environment import Orbit  # noqa: E402


def run(em_model: int, stop: float, ac_frequency: float):
    with Master(ROOT / "ssp" / "EmffProposed.ssp", scenario="maintenance") as master:
        start = time.perf_counter()
        rec = master.run(stop_time=stop, record=list(SERIES.values()) + ["plant.omega", "allocator.failures"],
                         output_interval=0.1,
                         overrides={"plant": {"em_model": em_model, "ac_frequency": ac_frequency},
                                    "allocator": {"ac_frequency": ac_frequency}})   # a shared parameter
        wall = time.perf_counter() - start
    case = scenarios()["maintenance"]
    figures = summary(from_recording(rec), case.targets, case.rw_count)
    omega = np.array([rec.column(f"plant.omega[{j},{k}]") for j in range(1, 6) for k in range(1, 4)])
    return {"wall": wall, "position": figures["position_error_max"], "sigma": figures["sigma_max"],
            "share": figures["wheel_spread_max"], "omega": np.abs(omega).max(),
            "failures": int(rec.column("allocator.failures")[-1])}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--orbits", type=float, default=1.0)
    parser.add_argument("--ac-frequency", type=float, default=16 * np.pi, help="rad/s (default 16π)")
    args = parser.parse_args()
    stop = round(args.orbits * Orbit().period, 1)
    print(f"maintenance, {stop:.0f} s, omega_f = {args.ac_frequency:.4g} rad/s, 0.1 s step, sampled every step")
    print(f"{'model':<15}{'wall (s)':>10}{'max pos err (m)':>17}{'max |sigma|':>13}{'share dev':>11}"
          f"{'max |omega|':>13}{'failures':>10}")
    for label, em_model in (("averaged", 0), ("instantaneous", 1)):
        r = run(em_model, stop, args.ac_frequency)
        print(f"{label:<15}{r['wall']:>10.1f}{r['position']:>17.3e}{r['sigma']:>13.3e}{r['share']:>11.3e}"
              f"{r['omega']:>13.3e}{r['failures']:>10d}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
