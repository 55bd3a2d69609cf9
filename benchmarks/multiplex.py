#!/usr/bin/env python3
"""What frequency multiplexing buys the allocator: the closed maintenance loop with each AC frequency
assignment (:mod:`orbit_plant.multiplexing`), side by side.

For each n and assignment: the in-process reference loop (controller → allocator → averaged plant,
0.1 s steps, :func:`emff_system.scenarios.formation_maintenance`) for ``--seconds``, plant and
allocator on the same assignment. Per run: the share of steps whose dipoles realise the command
(status 0 or 3), the allocator's iterations (median, largest, first step), its time per step
(median, mean, first step), the largest peak dipole of a coil axis (summed over the frequencies)
and the largest position error at the end.

    python benchmarks/multiplex.py [--satellites 10] [--seconds 30] [--assignments one groups:2 pairs]
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from dipole_allocator.allocation import REALISED, DipoleAllocator  # noqa: E402
from dipole_allocator.unknowns import Unknowns  # noqa: E402
from emff_system.reference_loop import steps  # noqa: E402
from emff_system.scenarios import formation_maintenance  # noqa: E402
from emff_system.systems import SYSTEMS  # noqa: E402
from orbit_plant.environment import Orbit  # noqa: E402
from orbit_plant.multiplexing import Multiplexing  # noqa: E402


def timed_solves(times: list):
    """DipoleAllocator.solve timed into ``times`` (s per call); returns the original to restore."""
    original = DipoleAllocator.solve

    def solve(self, *args):
        start = time.perf_counter()
        result = original(self, *args)
        times.append(time.perf_counter() - start)
        return result
    DipoleAllocator.solve = solve
    return original


def run(n: int, spec: str, seconds: float) -> dict:
    plan = Multiplexing.parse(spec, n)
    case = formation_maintenance(n)
    unknowns = Unknowns.of(n, plan)
    times, statuses, iterations, peaks = [], [], [], []
    original = timed_solves(times)
    try:
        for step in steps(case, SYSTEMS["EmffProposed"], orbits=seconds / Orbit().period, multiplexing=plan):
            a = step.allocation
            statuses.append(a.status)
            iterations.append(a.iterations)
            peaks.append(unknowns.peak(a.mu_sin, a.mu_cos))
            error = np.abs(step.X[0] - case.targets).max()
    finally:
        DipoleAllocator.solve = original
    t, it = np.array(times), np.array(iterations)
    return {"n": n, "assignment": spec, "K": plan.frequencies, "unknowns": 6 * int(plan.members.sum()),
            "steps": len(statuses), "solved": float(np.isin(statuses, REALISED).mean()),
            "it_median": float(np.median(it[1:])), "it_max": int(it[1:].max()), "it_first": int(it[0]),
            "ms_median": 1e3 * float(np.median(t[1:])), "ms_mean": 1e3 * float(t[1:].mean()),
            "s_first": float(t[0]), "peak": max(peaks), "error_mm": 1e3 * float(error)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--satellites", type=int, nargs="+", default=[10])
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--assignments", nargs="+", default=["one", "groups:2", "groups:3", "pairs"])
    args = parser.parse_args()
    print("n  assignment  K  unknowns  steps  solved  iterations med/max/first  ms/step med/mean  first s  "
          "peak A.m2  error mm", flush=True)
    for n in args.satellites:
        for spec in args.assignments:
            r = run(n, spec, args.seconds)
            print(f"{r['n']:<2} {r['assignment']:<10} {r['K']:>4} {r['unknowns']:>8} {r['steps']:>6} "
                  f"{100 * r['solved']:6.1f}%  {r['it_median']:5.0f} {r['it_max']:5d} {r['it_first']:6d}  "
                  f"{r['ms_median']:8.2f} {r['ms_mean']:8.2f} {r['s_first']:8.2f}  {r['peak']:10.4g} "
                  f"{r['error_mm']:8.4f}", flush=True)


if __name__ == "__main__":
    main()
