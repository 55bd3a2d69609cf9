#!/usr/bin/env python3
"""Closed-loop system benchmark and the performance targets, side by side in one run.

One orbit of maintenance (averaged plant, 0.1 s step, n = 5) four ways, in turn, ``--repeats``
rounds: the compiled limit loop (:mod:`emff_system.limit_loop`, the yardstick), the in-process loop
(:mod:`emff_system.reference_loop`, the same core functions without FMI), the Gauss-Seidel master on
``ssp/EmffProposed.ssp`` and the scenario FMU ``fmus/Maintenance.fmu`` through ``fmpy.simulate_fmu``.
The summary takes each one's fastest round (the least disturbed by other work on a shared machine)
and prints every round. Then the allocator's warm solves on the command stream of the first
``--allocator-orbits`` orbit (median), and the instantaneous model (ω_f = 16π) through the master.
Last, each target of the project against what this run measured.

    python benchmarks/system.py [--orbits 1] [--repeats 3] [--allocator-orbits 0.1] [--instantaneous-orbits 1]
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from fmpy import simulate_fmu  # noqa: E402

from dipole_allocator.allocation import DipoleAllocator  # noqa: E402
from emff_system import limit_loop, reference_loop  # noqa: E402
from cosim.algorithm.master import Master  # noqa: E402
from emff_system.scenarios import scenarios  # noqa: E402
from emff_system.systems import SYSTEMS  # noqa: E402
from orbit_plant.environment import Orbit  # noqa: E402

LIMIT, IN_PROCESS, MASTER, SCENARIO_FMU = ("compiled limit loop (emff_system.limit_loop)",
                                           "in-process, no FMI (emff_system.reference_loop)",
                                           "Gauss-Seidel master on ssp/EmffProposed.ssp",
                                           "scenario FMU fmus/Maintenance.fmu via fmpy.simulate_fmu")
AC_FREQUENCY = 16 * np.pi   # rad/s, of the instantaneous model's runs (one AC period 0.125 s)


def timed(label, work):
    start = time.perf_counter()
    work()
    wall = time.perf_counter() - start
    print(f"  {label:<58}{wall:>8.1f} s", flush=True)
    return wall


def master(em_model, duration, step_size=None):
    with Master(ROOT / "ssp" / "EmffProposed.ssp") as m:
        m.run(stop_time=duration, step_size=step_size, record=["plant.L"], output_interval=100.0,
              overrides={"plant": {"em_model": em_model, "ac_frequency": AC_FREQUENCY},
                         "allocator": {"ac_frequency": AC_FREQUENCY}})   # a shared parameter


def warm_solves(orbits: float) -> np.ndarray:
    """Seconds of each warm solve (all but the first, cold one) of the allocator on the command stream
    of ``orbits`` of the in-process loop, replayed."""
    stream = [(s.r.copy(), s.commands.f_cmd, s.commands.tau_cmd)
              for s in reference_loop.steps(scenarios()["maintenance"], SYSTEMS["EmffProposed"], orbits=orbits)]
    alloc, times = DipoleAllocator(5), []
    for r, f, tau in stream:
        start = time.perf_counter()
        alloc.solve(r, f, tau)
        times.append(time.perf_counter() - start)
    return np.array(times[1:])


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--orbits", type=float, default=1.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--allocator-orbits", type=float, default=0.1)
    parser.add_argument("--instantaneous-orbits", type=float, default=1.0)
    args = parser.parse_args()
    period = Orbit().period
    stop = round(args.orbits * period, 1)   # whole 0.1 s steps (the scenario FMU needs them)
    print(f"maintenance, {args.orbits:g} orbit ({stop:.0f} s), 0.1 s communication step, n = 5")
    limit_loop.run("maintenance", orbits=20 / period)   # loads (or compiles) the limit loop, not timed

    legs = {
        LIMIT: lambda: limit_loop.run("maintenance", orbits=args.orbits, record_every=1000),
        IN_PROCESS: lambda: reference_loop.run("maintenance", orbits=args.orbits, record_every=1000),
        MASTER: lambda: master(0, stop),
        SCENARIO_FMU: lambda: simulate_fmu(str(ROOT / "fmus" / "Maintenance.fmu"), stop_time=stop, step_size=1.0,
                                           output_interval=100.0, output=["L[3]"]),
    }
    walls = {label: [] for label in legs}
    for round_ in range(args.repeats):
        print(f"round {round_ + 1}")
        for label, work in legs.items():
            walls[label].append(timed(label, work))
    best = {label: min(values) for label, values in walls.items()}
    print("fastest of each:")
    for label, wall in best.items():
        print(f"  {label:<58}{wall:>8.1f} s  ({wall / args.orbits:.1f} s per orbit, {wall / best[LIMIT]:.2f}x the limit)")
    per_round = [(i / lim, m / i, f / i) for lim, i, m, f in zip(*walls.values())]
    print("ratios per round (in-process/limit, master/in-process, scenario FMU/in-process): "
          + ", ".join(f"{a:.2f} {b:.2f} {c:.2f}" for a, b, c in per_round))

    solves = warm_solves(args.allocator_orbits)
    print(f"allocator, {solves.size} warm solves ({args.allocator_orbits:g} orbit of commands): median "
          f"{1e6 * np.median(solves):.1f} us, 99th percentile {1e6 * np.percentile(solves, 99):.1f} us")
    inst = None
    if args.instantaneous_orbits > 0:
        short = round(args.instantaneous_orbits * period, 1)
        inst = timed(f"master, instantaneous model 16pi, 0.1 s steps, {args.instantaneous_orbits:g} orbit",
                     lambda: master(1, short)) / args.instantaneous_orbits
        synchronous = timed("  the same, one AC period (0.125 s) per step",
                            lambda: master(1, short, 2 * np.pi / AC_FREQUENCY)) / args.instantaneous_orbits
        print(f"instantaneous model, per orbit: {inst:.1f} s at 0.1 s steps, {synchronous:.1f} s at one AC period")

    orbit = {label: wall / args.orbits for label, wall in best.items()}
    targets = [
        ("in-process <= 1.5x the limit loop", orbit[IN_PROCESS] / orbit[LIMIT], 1.5, "x"),
        ("master <= 15 s per orbit", orbit[MASTER], 15.0, " s"),
        ("master <= 2x in-process", orbit[MASTER] / orbit[IN_PROCESS], 2.0, "x"),
        ("scenario FMU <= 10 s per orbit", orbit[SCENARIO_FMU], 10.0, " s"),
        ("allocator warm solve median <= 50 us", 1e6 * np.median(solves), 50.0, " us"),
    ]
    if inst is not None:
        targets.append(("instantaneous model (16pi, 0.1 s steps), one orbit through the master <= 30 s", inst, 30.0,
                        " s"))
    print("targets (fastest rounds):")
    for what, value, bound, unit in targets:
        print(f"  {what:<76}{value:>8.2f}{unit:<4}{'met' if value <= bound else 'MISSED'}")


if __name__ == "__main__":
    main()
