#!/usr/bin/env python3
"""Dipole-allocator benchmark on the command stream of the maintenance scenario.

1. Records the controller's commands along the closed loop controller → allocator → averaged plant
   (paper Sec. V-A, gravity gradient, 0.1 s steps) for ``--orbits`` orbits.
2. Replays the stream through the allocator (objective 0, warm-started) and times every solve.
3. Times scipy SLSQP with finite-difference Jacobians (same scaling, warm-started from its own previous
   solution) on the first ``--baseline`` commands of the same stream, side by side in this run.
4. Repeats 1–2 for n = 3, 5 and 10 satellites over ``--scaling-time`` seconds.
5. Failing steps: the same streams of n = 5, 10, 20 with ``mu_max`` half the peak dipole they need,
   so that every step fails: the first failed step (every start) and the following ones (a retry
   from one point each), against the target of at most FAILING_TARGET per failing step.

    python benchmarks/allocator.py [--orbits 1] [--baseline 600] [--scaling-time 60] [--failing-only]
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from dipole_allocator.allocation import REALISED, SOLVED, DipoleAllocator  # noqa: E402
from dipole_allocator.derivatives import set_force_torque  # noqa: E402
from dipole_allocator.settings import AllocatorSettings  # noqa: E402
from emff_system.reference_loop import steps  # noqa: E402
from emff_system.scenarios import formation_maintenance  # noqa: E402
from emff_system.systems import SYSTEMS  # noqa: E402
from orbit_plant.electromagnetics import PairGeometry  # noqa: E402
from orbit_plant.environment import Orbit  # noqa: E402
from orbit_plant.electromagnetics import MU0_OVER_4PI  # noqa: E402


def record(n: int, duration: float):
    """(r, f_cmd, tau_cmd) of every step of the closed maintenance loop (reference loop) for n
    satellites in :func:`~orbit_plant.formation.default_positions`, wheels on all."""
    case = formation_maintenance(n)
    return [(step.r.copy(), step.commands.f_cmd, step.commands.tau_cmd)
            for step in steps(case, SYSTEMS["EmffProposed"], orbits=duration / Orbit().period)]


FAILING_TARGET = 0.050   # s per failing step after the first


def replay(n, stream, settings=AllocatorSettings()):
    """Solve times (s), the count of solved steps and the largest peak dipole allocated (A·m²)."""
    alloc = DipoleAllocator(n, settings)
    times, ok, peak = [], 0, 0.0
    for r, f, tau in stream:
        start = time.perf_counter()
        a = alloc.solve(r, f, tau)
        times.append(time.perf_counter() - start)
        ok += a.status == SOLVED and a.residual <= settings.tolerance
        peak = max(peak, np.sqrt(a.mu_sin ** 2 + a.mu_cos ** 2).max()) if a.status in REALISED else peak
    return np.array(times), ok, peak


def slsqp_finite_difference(n, stream):
    """Baseline: SLSQP, finite-difference Jacobians, the same scaled variables, warm starts."""
    times, ok, x = [], 0, None
    reference = DipoleAllocator(n)
    for r, f_cmd, tau_cmd in stream:
        g = PairGeometry(r)
        d = g.mean_separation
        F = max(np.abs(f_cmd).max(), np.abs(tau_cmd).max() / d)
        mu_s = np.sqrt(F * d ** 4 / (3.0 * MU0_OVER_4PI))

        def constraints(xh):
            sets = (xh * mu_s).reshape(2, n, 3)
            force, torque = set_force_torque(g, sets)
            return np.concatenate(((0.5 * (force[0] + force[1]) - f_cmd)[1:].ravel() / F,
                                   (0.5 * (torque[0] + torque[1]) - tau_cmd)[1:].ravel() / (F * d)))

        if x is None:
            x = reference.solve(r, f_cmd, tau_cmd)  # the same starting solution for both
            x = np.concatenate((x.mu_sin.ravel(), x.mu_cos.ravel()))
        start = time.perf_counter()
        result = minimize(lambda xh: xh @ xh, x / mu_s, method="SLSQP",
                          constraints=[{"type": "eq", "fun": constraints}], options={"maxiter": 200, "ftol": 1e-12})
        times.append(time.perf_counter() - start)
        x = result.x * mu_s
        ok += reference.residual(g, x[:3 * n].reshape(n, 3), x[3 * n:].reshape(n, 3), f_cmd, tau_cmd) <= 1e-9
    return np.array(times), ok


def summary(label, times, ok):
    ms = times * 1e3
    return (f"{label:<34}{len(ms):>7}{np.median(ms):>10.3f}{np.percentile(ms, 99):>10.3f}{ms.max():>10.2f}"
            f"{100.0 * ok / len(ms):>10.2f}")


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--orbits", type=float, default=1.0)
    parser.add_argument("--baseline", type=int, default=600, help="commands given to the SLSQP baseline")
    parser.add_argument("--scaling-time", type=float, default=60.0)
    parser.add_argument("--failing-only", action="store_true", help="only part 5, the failing steps")
    args = parser.parse_args()
    if args.failing_only:
        failing(args.scaling_time)
        return
    period = Orbit().period
    header = f"{'':<34}{'solves':>7}{'median ms':>10}{'p99 ms':>10}{'max ms':>10}{'ok %':>10}"
    start = time.perf_counter()
    stream = record(5, args.orbits * period)
    print(f"n = 5: recorded {len(stream)} commands ({args.orbits:g} orbit, 0.1 s) in {time.perf_counter() - start:.0f} s")
    print(header)
    ours, ok, _ = replay(5, stream)
    print(summary("allocator (Newton-KKT, warm)", ours, ok))
    head = stream[:args.baseline]
    ours_head, ok_head, _ = replay(5, head)
    base, ok_base = slsqp_finite_difference(5, head)
    print(summary(f"allocator, first {len(head)}", ours_head, ok_head))
    print(summary(f"SLSQP finite differences, first {len(head)}", base, ok_base))
    print(f"speed-up on the same commands: median {np.median(base) / np.median(ours_head):.1f}x, "
          f"mean {base.mean() / ours_head.mean():.1f}x")
    print(f"\ncost against n ({args.scaling_time:g} s of maintenance each):")
    print(header)
    for n in (3, 5, 10):
        t, ok, _ = replay(n, record(n, args.scaling_time))
        print(summary(f"n = {n}", t, ok))
    failing(args.scaling_time)


def failing(seconds: float) -> None:
    """Part 5 of the module docstring."""
    print(f"\nfailing steps ({seconds:g} s of maintenance, mu_max half the peak needed):")
    print(f"{'':<34}{'first s':>9}{'then median ms':>16}{'then max ms':>13}")
    for n in (5, 10, 20):
        stream = record(n, seconds)
        _, _, peak = replay(n, stream[:1])
        t, ok, _ = replay(n, stream, AllocatorSettings(mu_max=0.5 * peak))
        verdict = "PASS" if t[1:].max() <= FAILING_TARGET else "FAIL"
        print(f"{f'n = {n}':<34}{t[0]:>9.2f}{1e3 * np.median(t[1:]):>16.2f}{1e3 * t[1:].max():>13.2f}  "
              f"{verdict} (target <= {1e3 * FAILING_TARGET:g} ms; {ok} solved)")


if __name__ == "__main__":
    main()
