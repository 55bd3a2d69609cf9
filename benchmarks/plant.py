#!/usr/bin/env python3
"""OrbitPlant benchmark: wall time of 1000 s simulated and momentum conservation, per EM model.

Runs side by side in one process: the FMU through FMPy and the core loop without FMI, with the
same random constant dipoles (no disturbances, so L and P must be conserved).

    python benchmarks/plant.py [--fmu fmus/OrbitPlant.fmu] [--duration 1000]
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "tests"))

from fmu_driver import Driver  # noqa: E402
from orbit_plant.dynamics import PlantInputs, angular_momentum, linear_momentum, propagate  # noqa: E402
from orbit_plant.parameters import PlantParams  # noqa: E402
from orbit_plant.formation import PAPER_INERTIA, default_positions  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--fmu", type=Path, default=ROOT / "fmus" / "OrbitPlant.fmu")
    parser.add_argument("--duration", type=float, default=1000.0)
    parser.add_argument("--step", type=float, default=0.1, help="communication step (s)")
    args = parser.parse_args()
    rng = np.random.default_rng(7)
    mu = rng.normal(scale=2e3, size=(3, 5, 3))
    omega0, h0 = rng.normal(scale=0.01, size=(5, 3)), rng.normal(scale=0.1, size=(5, 3))
    steps = int(round(args.duration / args.step))
    print(f"{args.duration:g} s simulated, communication step {args.step:g} s, n = 5, random constant dipoles")
    print(f"{'model':<28}{'wall s':>9}{'|dL|/|L|':>12}{'|dP| kg m/s':>13}")
    for em_model, label, wf in ((0, "averaged", 8 * np.pi), (1, "instantaneous 16pi", 16 * np.pi)):
        d = Driver(args.fmu)
        d.slave.setupExperiment(startTime=0.0)
        d.slave.enterInitializationMode()
        d.set({"em_model": em_model, "ac_frequency": wf, "gravity_gradient": False})
        d.set_array("omega0", omega0)
        d.set_array("h0", h0)
        d.slave.exitInitializationMode()
        for name, value in zip(("mu_sin", "mu_cos", "mu_dc"), mu):
            d.set_array(name, value)
        L0, P0 = d.get_array("L", (3,)), d.get_array("P", (3,))
        start = time.perf_counter()
        for k in range(steps):
            d.slave.doStep(k * args.step, args.step)
        wall = time.perf_counter() - start
        L, P = d.get_array("L", (3,)), d.get_array("P", (3,))
        print(f"{'FMU ' + label:<28}{wall:>9.2f}{np.linalg.norm(L - L0) / np.linalg.norm(L0):>12.2e}"
              f"{np.linalg.norm(P - P0):>13.2e}")
        d.free()
        p = PlantParams(mass=np.full(5, 200.0), inertia=np.tile(PAPER_INERTIA, (5, 1, 1)), rw_count=5,
                        em_model=em_model, ac_frequency=wf, gravity_gradient=False)
        X = np.zeros((5, 5, 3))
        X[0], X[3], X[4] = default_positions(5), omega0, h0
        u = PlantInputs(*mu, np.zeros((5, 3)))
        L0 = angular_momentum(X, p)
        start = time.perf_counter()
        for k in range(steps):
            X = propagate(k * args.step, X, u, p, args.step)
        wall_core = time.perf_counter() - start
        print(f"{'core ' + label:<28}{wall_core:>9.2f}"
              f"{np.linalg.norm(angular_momentum(X, p) - L0) / np.linalg.norm(L0):>12.2e}"
              f"{np.linalg.norm(linear_momentum(X, p)):>13.2e}   FMU/core = {wall / wall_core:.2f}")


if __name__ == "__main__":
    main()
