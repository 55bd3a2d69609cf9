#!/usr/bin/env python3
"""Cost of the closed loop against the formation size n: maintenance of n satellites
(:func:`emff_system.scenarios.formation_maintenance`, averaged plant, 0.1 s steps), side by side per n:

* the compiled limit loop (:mod:`emff_system.limit_loop`), the in-process loop
  (:mod:`emff_system.reference_loop`) and the Gauss-Seidel master on an SSP of FMUs built for n,
  each over ``--seconds`` of simulated time, given as wall time per orbit (5926 s);
* where the in-process time goes: the allocator's solve, the controller, the plant's step (RK4 and
  outputs) and the rest (the loop's Python), per step;
* with ``--master-orbit N``, one whole orbit of n = N through the master.

Writes the figures to ``--json`` and plots them (``--plot``, default docs/scale.png).

    python benchmarks/scale.py [--satellites 3 5 8 10] [--seconds 200] [--master-orbit N]
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "src"), str(ROOT)]

from emff_system import limit_loop, reference_loop  # noqa: E402
from emff_system.scenarios import formation_maintenance  # noqa: E402
from emff_system.systems import SYSTEMS  # noqa: E402
from orbit_plant.environment import Orbit  # noqa: E402

PERIOD = Orbit().period
COMPONENTS = ("OrbitPlant", "EmffController", "DipoleAllocator")


def wall(work) -> float:
    start = time.perf_counter()
    work()
    return time.perf_counter() - start


def breakdown(n: int, seconds: float) -> dict[str, float]:
    """Mean µs per step of the in-process loop's parts (the loop of reference_loop.steps, timed):
    the allocator, the controller, the plant's step and outputs, and the rest between steps."""
    from emff_controller.kinematics import control
    from orbit_plant.dynamics import PlantInputs, propagate, published_outputs

    loop = reference_loop.loop_of(formation_maintenance(n), SYSTEMS["EmffProposed"])
    plant, ctl, alloc, X = loop.plant, loop.controller, loop.allocator, loop.X0
    u, h = PlantInputs.zeros(n), 0.1
    L, P, f_em, tau_em = np.zeros(3), np.zeros(3), np.zeros((n, 3)), np.zeros((n, 3))
    parts = {"allocator": 0.0, "controller": 0.0, "plant": 0.0, "rest": 0.0}
    count = int(round(seconds / h))
    t_end = time.perf_counter()
    for k in range(count):
        t0 = time.perf_counter()
        if k > 1:
            parts["rest"] += t0 - t_end   # the loop's own Python between two steps
        out = control(k * h, *X, ctl)
        t1 = time.perf_counter()
        a = alloc.solve(X[0], out.f_cmd, out.tau_cmd)
        t2 = time.perf_counter()
        u.mu_sin[:], u.mu_cos[:], u.hdot_cmd[:] = a.mu_sin, a.mu_cos, out.hdot_cmd
        X = propagate(k * h, X, u, plant, h)
        published_outputs(X, u, plant, L, P, f_em, tau_em)
        t3 = t_end = time.perf_counter()
        if k:   # the first solve is the cold start
            parts["controller"] += t1 - t0
            parts["allocator"] += t2 - t1
            parts["plant"] += t3 - t2
    return {key: 1e6 * value / (count - 2 if key == "rest" else count - 1) for key, value in parts.items()}


def master_ssp(n: int, folder: Path) -> Path:
    """The SSP of the proposed system for n satellites (component FMUs built into ``folder``)."""
    import build
    from emff_system.archives import write_ssp

    args = ["--satellites", str(n), "--dest", str(folder)] + [a for c in COMPONENTS for a in ("--only", c)]
    if build.main(args) != 0:
        raise SystemExit(f"building the FMUs for n = {n} failed")
    return write_ssp(SYSTEMS["EmffProposed"], folder, folder / "ssp", {"maintenance": formation_maintenance(n)})


def through_master(ssp: Path, seconds: float) -> float:
    """Wall time of ``seconds`` simulated through the master, loading and instantiating the FMUs
    included (after a 1 s run that loads the FMUs' compiled kernels once)."""
    from cosim.algorithm.master import Master

    def work(stop):
        with Master(ssp) as m:
            m.run(stop_time=stop, record=["plant.L"], output_interval=100.0)
    work(1.0)
    return wall(lambda: work(seconds))


def plot(results: dict, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ns = np.array(sorted(int(n) for n in results))
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.2))
    for key, label, style in (("master", "Gauss-Seidel master (FMUs)", "o-"), ("in_process", "in-process loop", "s-"),
                              ("limit", "compiled limit loop", "^-")):
        left.loglog(ns, [results[str(n)][key] for n in ns], style, label=label)
    x = np.geomspace(ns[0], ns[-1], 50)
    anchor = results[str(ns[-1])]["limit"]
    left.loglog(x, anchor * (x / ns[-1]) ** 3, "k:", label="∝ n³ (dense KKT, (6n)³)")
    left.set_xticks(ns, [str(n) for n in ns])
    left.minorticks_off()
    left.set_xlabel("satellites n")
    left.set_ylabel("wall time per orbit (s)")
    left.set_title("Cost of one orbit of maintenance (0.1 s steps)")
    left.grid(True, which="both", alpha=0.3)
    left.legend(fontsize=8)
    bottom = np.zeros(len(ns))
    for key, label, colour in (("allocator", "allocator solve", "tab:red"), ("controller", "controller", "tab:blue"),
                               ("plant", "plant step and outputs", "tab:green"),
                               ("rest", "loop between steps", "tab:gray")):
        values = np.array([results[str(n)]["parts"][key] for n in ns])
        right.bar([str(n) for n in ns], values, bottom=bottom, color=colour, label=label)
        bottom += values
    right.set_xlabel("satellites n")
    right.set_ylabel("µs per 0.1 s step (in-process)")
    right.set_title("Where the in-process step goes (its first 60 s)")
    right.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    print(f"plot: {path}")


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--satellites", type=int, nargs="+", default=[3, 5, 8, 10])
    parser.add_argument("--seconds", type=float, default=200.0, help="simulated time per run (s)")
    parser.add_argument("--master-orbit", type=int, default=None, metavar="N",
                        help="also run one whole orbit of n = N through the master")
    parser.add_argument("--json", type=Path, default=ROOT / "benchmarks" / "scale.json")
    parser.add_argument("--plot", type=Path, default=ROOT / "docs" / "scale.png")
    parser.add_argument("--replot", action="store_true", help="only plot the figures of --json again")
    args = parser.parse_args()
    if args.replot:
        plot(json.loads(args.json.read_text()), args.plot)
        return
    orbits = args.seconds / PERIOD
    results = {}
    print(f"maintenance, {args.seconds:g} s per run, 0.1 s steps; wall time per orbit ({PERIOD:.0f} s)")
    print(f"{'n':>4}{'limit s':>10}{'in-proc s':>11}{'master s':>10}{'in/limit':>10}{'master/in':>11}"
          f"{'alloc us':>10}{'ctl us':>8}{'plant us':>10}{'rest us':>9}")
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.satellites:
            case = formation_maintenance(n)
            limit_loop.run(case, orbits=20 / PERIOD)   # compiled for this n (not timed)
            limit = wall(lambda: limit_loop.run(case, orbits=orbits, record_every=1000)) / orbits
            in_process = wall(lambda: reference_loop.run(case, orbits=orbits, record_every=1000)) / orbits
            ssp = master_ssp(n, Path(tmp) / f"n{n}")
            master = through_master(ssp, args.seconds) / orbits
            parts = breakdown(n, min(args.seconds, 60.0))
            results[str(n)] = {"limit": limit, "in_process": in_process, "master": master, "parts": parts}
            print(f"{n:>4}{limit:>10.1f}{in_process:>11.1f}{master:>10.1f}{in_process / limit:>10.2f}"
                  f"{master / in_process:>11.2f}{parts['allocator']:>10.0f}{parts['controller']:>8.0f}"
                  f"{parts['plant']:>10.0f}{parts['rest']:>9.0f}", flush=True)
            if n == args.master_orbit:
                full = through_master(ssp, PERIOD)
                results[str(n)]["master_one_orbit"] = full
                print(f"     n = {n}: one whole orbit through the master {full:.0f} s", flush=True)
    args.json.write_text(json.dumps(results, indent=1))
    plot(results, args.plot)


if __name__ == "__main__":
    main()
