#!/usr/bin/env python3
"""Closed-loop system benchmark: one orbit of maintenance (averaged plant, 0.1 s step), side by side
in one run: the Gauss-Seidel master on the SSP, the whole-system scenario FMU through FMPy, and the
same computation in-process without FMI (emff_system.reference_loop). The three run in turn,
``--repeats`` rounds; the summary takes each one's fastest round (the least disturbed by other work
on a shared machine) and also prints every round. Then the instantaneous model through the master.

    python benchmarks/system.py [--orbits 1] [--repeats 3] [--instantaneous-orbits 1]
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from fmpy import simulate_fmu  # noqa: E402

from emff_system.master import Master  # noqa: E402
from emff_system.reference_loop import run  # noqa: E402
from orbit_plant.environment import Orbit  # noqa: E402


def timed(label, work):
    start = time.perf_counter()
    work()
    wall = time.perf_counter() - start
    print(f"  {label:<58}{wall:>8.1f} s", flush=True)
    return wall


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--orbits", type=float, default=1.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--instantaneous-orbits", type=float, default=1.0)
    args = parser.parse_args()
    stop = round(args.orbits * Orbit().period, 1)   # whole 0.1 s steps (the scenario FMU needs them)
    print(f"maintenance, {args.orbits:g} orbit ({stop:.0f} s), 0.1 s communication step, n = 5")

    def master(em_model, duration):
        with Master(ROOT / "ssp" / "EmffProposed.ssp") as m:
            m.run(stop_time=duration, record=["plant.L"], output_interval=100.0,
                  overrides={"plant": {"em_model": em_model, "ac_frequency": 16 * 3.141592653589793}})

    legs = {
        "in-process, no FMI (reference loop)":
            lambda: run("maintenance", orbits=args.orbits, record_every=1000),
        "Gauss-Seidel master on ssp/EmffProposed.ssp": lambda: master(0, stop),
        "scenario FMU fmus/Maintenance.fmu via fmpy.simulate_fmu":
            lambda: simulate_fmu(str(ROOT / "fmus" / "Maintenance.fmu"), stop_time=stop, step_size=1.0,
                                 output_interval=100.0, output=["L[3]"]),
    }
    walls = {label: [] for label in legs}
    for round_ in range(args.repeats):
        print(f"round {round_ + 1}")
        for label, work in legs.items():
            walls[label].append(timed(label, work))
    best = {label: min(values) for label, values in walls.items()}
    mono, gs, fmu = best.values()
    print("fastest of each:")
    for label, wall in best.items():
        print(f"  {label:<58}{wall:>8.1f} s")
    print(f"ratios to in-process (fastest rounds): master {gs / mono:.2f}x, scenario FMU {fmu / mono:.2f}x")
    per_round = [(g / m, f / m) for m, g, f in zip(*walls.values())]
    print("ratios per round: " + ", ".join(f"{g:.2f}x / {f:.2f}x" for g, f in per_round))
    if args.instantaneous_orbits > 0:
        short = args.instantaneous_orbits * Orbit().period
        inst = timed(f"master, instantaneous model 16pi, {args.instantaneous_orbits:g} orbit", lambda: master(1, short))
        print(f"instantaneous model, projected one orbit: {inst / args.instantaneous_orbits:.0f} s")


if __name__ == "__main__":
    main()
