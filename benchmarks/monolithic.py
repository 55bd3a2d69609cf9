#!/usr/bin/env python3
"""The closed loop of a scenario in-process, without FMI: the same core functions the FMUs call
(controller → allocator → plant, Gauss-Seidel, fixed step, the plant's published L, P, f_em, tau_em
and B_e at every step), for timing against the master.

    python benchmarks/monolithic.py maintenance [--orbits 1] [--system EmffProposed]
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from dipole_allocator.allocation import DipoleAllocator  # noqa: E402
from emff_controller.conventional import ConventionalGains, conventional_control  # noqa: E402
from emff_controller.kinematics import ControllerParams, control  # noqa: E402
from emff_controller.unloading import unloading_dipole  # noqa: E402
from emff_system.scenarios import SYSTEMS, scenarios  # noqa: E402
from fmi_adapter.blas import limit_blas_threads  # noqa: E402
from orbit_plant.dynamics import PlantInputs, propagate, published_outputs  # noqa: E402
from orbit_plant.parameters import PlantParams  # noqa: E402
from orbit_plant.environment import Orbit, magnetic_torque  # noqa: E402
from orbit_plant.formation import PAPER_INERTIA  # noqa: E402


def unpack(parameters, base, shape):
    return np.array([parameters[f"{base}[{','.join(str(i + 1) for i in idx)}]"] for idx in np.ndindex(shape)]).reshape(shape)


def run(scenario: str, system: str = "EmffProposed", orbits: float | None = None, em_model: int = 0,
        record_every: int = 10):
    """Returns (times, records dict of arrays) for the scenario; records r, sigma, h, L, |mu|."""
    limit_blas_threads()   # as the FMUs do
    case, sysdef = scenarios()[scenario], {s.name: s for s in SYSTEMS}[system]
    pp, cp = case.parameters["plant"], case.parameters["controller"]
    n, m = 5, int(pp["rw_count"])
    orbit = Orbit()
    plant = PlantParams(mass=np.full(n, 200.0), inertia=np.tile(PAPER_INERTIA, (n, 1, 1)), rw_count=m, orbit=orbit,
                        em_model=em_model, ac_frequency=pp["ac_frequency"], geomagnetic_field=pp["geomagnetic_field"])
    ctl = ControllerParams(mass=plant.mass, inertia=plant.inertia, rw_count=m, r_d=unpack(cp, "r_d", (n, 3)),
                           sigma_d=np.zeros((n, 3)), orbit=orbit)
    alloc = DipoleAllocator(n, objective=sysdef.objective)
    X = np.zeros((5, n, 3))
    X[0] = unpack(pp, "r0", (n, 3))
    if "sigma0[1,1]" in pp:
        X[2] = unpack(pp, "sigma0", (n, 3))
    h = case.step_size
    steps = int(round((orbits or case.orbits) * orbit.period / h))
    u = PlantInputs.zeros(n)
    L, P, f_em, tau_em, B_N = np.zeros(3), np.zeros(3), np.zeros((n, 3)), np.zeros((n, 3)), orbit.earth_field(0.0)
    rec = {"t": [], "r": [], "sigma": [], "h": [], "L": [], "mu": [], "status": []}
    for k in range(steps):
        t = k * h
        if sysdef.unloader:
            u.mu_dc[:] = unloading_dipole(X[4], X[2], B_N, 4, 0.02)
        if sysdef.controller == "ConventionalController":
            out = conventional_control(t, *X, tau_em, ctl, ConventionalGains())
        else:
            out = control(t, *X, ctl, tau_ext_N=magnetic_torque(u.mu_dc, B_N) if sysdef.unloader else None)
        a = alloc.solve(X[0], out.f_cmd, out.tau_cmd)
        u.mu_sin[:], u.mu_cos[:], u.hdot_cmd[:] = a.mu_sin, a.mu_cos, out.hdot_cmd
        X = propagate(t, X, u, plant, h)
        published_outputs(X, u, plant, L, P, f_em, tau_em)
        B_N = orbit.earth_field(t + h)
        if k % record_every == 0 or k == steps - 1:
            rec["t"].append(t + h)
            rec["r"].append(X[0].copy()), rec["sigma"].append(X[2].copy()), rec["h"].append(X[4].copy())
            rec["L"].append(L.copy())
            rec["mu"].append(np.sqrt(a.mu_sin ** 2 + a.mu_cos ** 2).max(axis=1))
            rec["status"].append(a.status)
    return {key: np.array(value) for key, value in rec.items()}


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("scenario", choices=sorted(scenarios()))
    parser.add_argument("--system", default="EmffProposed", choices=[s.name for s in SYSTEMS])
    parser.add_argument("--orbits", type=float, default=None)
    args = parser.parse_args()
    start = time.perf_counter()
    rec = run(args.scenario, args.system, args.orbits)
    print(f"{args.scenario} ({args.system}): {len(rec['t'])} samples, wall {time.perf_counter() - start:.1f} s, "
          f"final |L| = {np.linalg.norm(rec['L'][-1]):.4g} N.m.s")


if __name__ == "__main__":
    main()
