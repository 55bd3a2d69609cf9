#!/usr/bin/env python3
"""Long run: maintenance through the master for many orbits (default 10), figures per orbit.

    python benchmarks/soak.py [--orbits 10] [--ssp ssp/EmffProposed.ssp] [--results results/soak]

Per orbit: worst position error, |σ|, wheel-share deviation (of max |L|), |L| at the orbit's
end (L is periodic in the maintenance case, so it returns near 0), allocation failures. Drift shows
as growth of these from orbit to orbit.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from emff_system.runs import RunOptions, run_case  # noqa: E402
from emff_system.metrics import wheel_shares  # noqa: E402
from emff_system.scenarios import scenarios  # noqa: E402
from orbit_plant.environment import Orbit  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--orbits", type=int, default=10)
    parser.add_argument("--ssp", type=Path, default=ROOT / "ssp" / "EmffProposed.ssp")
    parser.add_argument("--results", type=Path, default=ROOT / "results" / "soak")
    args = parser.parse_args()
    start = time.perf_counter()
    result = run_case(args.ssp, RunOptions(args.results, scenario="maintenance", orbits=args.orbits,
                                           output_interval=10.0, progress=False))
    wall = time.perf_counter() - start
    run, period, case = result.run, Orbit().period, scenarios()["maintenance"]
    L_norm = np.linalg.norm(run["L"], axis=1)
    deviation = np.linalg.norm(wheel_shares(run, case.rw_count), axis=2).max(axis=1) / L_norm.max()
    position = np.abs(run["r"] - case.targets).max(axis=(1, 2))
    sigma = np.abs(run["sigma"]).max(axis=(1, 2))
    print(f"{args.orbits} orbits of maintenance in {wall:.0f} s wall; allocator failures: "
          f"{result.summary['allocator_failures']}")
    print("orbit  max pos err (m)  max |sigma|  max share dev  |L| at end (N m s)  max |L|")
    for k in range(args.orbits):
        sel = (run["t"] > k * period) & (run["t"] <= (k + 1) * period + 1e-6)
        end = np.flatnonzero(sel)[-1]
        print(f"{k + 1:5d}  {position[sel].max():15.3e}  {sigma[sel].max():11.3e}  {deviation[sel].max():13.3e}  "
              f"{L_norm[end]:18.3e}  {L_norm[sel].max():7.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
