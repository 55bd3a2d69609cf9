#!/usr/bin/env python3
"""Closed-loop system benchmark: one orbit of maintenance (averaged plant, 0.1 s step), side by side
in one run: the Gauss-Seidel master on the SSP, the whole-system scenario FMU through FMPy, and the
same computation in-process without FMI (benchmarks/monolithic.py). Also the instantaneous model.

    python benchmarks/system.py [--orbits 1] [--instantaneous-orbits 1]
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "benchmarks"))

from fmpy import simulate_fmu  # noqa: E402

from emff_system.master import Master  # noqa: E402
from monolithic import run  # noqa: E402
from orbit_plant.environment import Orbit  # noqa: E402


def timed(label, work):
    start = time.perf_counter()
    work()
    wall = time.perf_counter() - start
    print(f"{label:<52}{wall:>10.1f} s", flush=True)
    return wall


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--orbits", type=float, default=1.0)
    parser.add_argument("--instantaneous-orbits", type=float, default=1.0)
    args = parser.parse_args()
    stop = round(args.orbits * Orbit().period, 1)   # whole 0.1 s steps (the scenario FMU needs them)
    print(f"maintenance, {args.orbits:g} orbit ({stop:.0f} s), 0.1 s communication step, n = 5")

    def master(em_model, duration):
        with Master(ROOT / "ssp" / "EmffProposed.ssp") as m:
            m.run(stop_time=duration, record=["plant.L"], output_interval=100.0,
                  overrides={"plant": {"em_model": em_model, "ac_frequency": 16 * 3.141592653589793}})

    mono = timed("in-process, no FMI (monolithic core loop)", lambda: run("maintenance", orbits=args.orbits,
                                                                           record_every=1000))
    gs = timed("Gauss-Seidel master on ssp/EmffProposed.ssp", lambda: master(0, stop))
    fmu = timed("scenario FMU fmus/Maintenance.fmu via fmpy.simulate_fmu",
                lambda: simulate_fmu(str(ROOT / "fmus" / "Maintenance.fmu"), stop_time=stop, step_size=1.0,
                                     output_interval=100.0, output=["L[3]"]))
    print(f"ratios to in-process: master {gs / mono:.2f}x, scenario FMU {fmu / mono:.2f}x")
    short = args.instantaneous_orbits * Orbit().period
    inst = timed(f"master, instantaneous model 16pi, {args.instantaneous_orbits:g} orbit", lambda: master(1, short))
    print(f"instantaneous model, projected one orbit: {inst / args.instantaneous_orbits:.0f} s")


if __name__ == "__main__":
    main()
