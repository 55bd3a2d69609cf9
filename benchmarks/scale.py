#!/usr/bin/env python3
"""Cost of the closed loop against the formation size n: maintenance of n satellites on a generated
formation (default a random cloud with 6 m nearest spacing, seed 1; averaged plant, 0.1 s steps),
side by side per n:

* the compiled limit loop (:mod:`emff_system.limit_loop`), the in-process loop
  (:mod:`emff_system.reference_loop`) and the Gauss-Seidel master on an SSP of FMUs built for n,
  each given as wall time per orbit (5926 s): a run of ``SHORT`` s (the cold start and set-up) plus
  the steady rate of a run of ``--seconds`` s extrapolated to the rest of the orbit;
* the allocations: the share of steps whose dipoles realise the command (SOLVED or FEASIBLE), the
  peak dipole, and where the in-process time goes (the allocator's solve, the controller, the
  plant's step and outputs, the loop's Python) per step, with the allocator's growth exponent
  (least squares of log time on log n, n ≥ 10);
* the targets: n = 20 one orbit ≤ 2 min in the limit loop and ≤ 5 min through the
  master, n = 50 ≤ 30 min in the limit loop, the allocator's cost growing no faster than n³;
* with ``--master-orbit N``, one whole orbit of n = N through the master.

Writes the figures to ``--json`` and plots them (``--plot``, default docs/scale.png).

    python benchmarks/scale.py [--satellites 3 5 8 10 15 20 30 50] [--seconds 200] [--master-orbit N]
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
from dipole_allocator.allocation import REALISED  # noqa: E402
from emff_system.scenarios import FormationSpec, formation_scenarios  # noqa: E402
from emff_system.systems import SYSTEMS  # noqa: E402
from orbit_plant.environment import Orbit  # noqa: E402

PERIOD = Orbit().period
COMPONENTS = ("OrbitPlant", "EmffController", "DipoleAllocator")
SHORT = 0.1    # s simulated (one step): the cold start and set-up, timed on their own
TARGETS = ((20, "limit", 120.0), (20, "master", 300.0), (50, "limit", 1800.0))   # (n, path, s per orbit)
GROWTH_LIMIT = 3.0   # the allocator's per-step cost grows no faster than n^3


def wall(work) -> float:
    start = time.perf_counter()
    work()
    return time.perf_counter() - start


def per_orbit(run, seconds: float) -> tuple[float, float]:
    """``(short, orbit)``: the wall time of ``run(SHORT)`` and of one orbit, that plus the steady rate
    of ``run(seconds)`` over the rest of the orbit (s), after an untimed ``run(SHORT)`` (first calls)."""
    run(SHORT)
    short = wall(lambda: run(SHORT))
    return short, short + (wall(lambda: run(seconds)) - short) / (seconds - SHORT) * (PERIOD - SHORT)


def breakdown(case, seconds: float) -> dict[str, float]:
    """Mean µs per step of the in-process loop's parts (the loop of reference_loop.steps, timed):
    the allocator, the controller, the plant's step and outputs, and the rest between steps."""
    from emff_controller.kinematics import control
    from orbit_plant.dynamics import PlantInputs, propagate, published_outputs

    loop = reference_loop.loop_of(case, SYSTEMS["EmffProposed"])
    plant, ctl, alloc, X = loop.plant, loop.controller, loop.allocator, loop.X0
    n = loop.plant.n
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


def master_ssp(spec: FormationSpec, folder: Path) -> Path:
    """The SSP of the proposed system on the formation ``spec`` (component FMUs built into ``folder``)."""
    import build
    from emff_system.archives import write_ssp

    args = ["--satellites", str(spec.satellites), "--dest", str(folder)] + [a for c in COMPONENTS for a in ("--only", c)]
    if build.main(args) != 0:
        raise SystemExit(f"building the FMUs for n = {spec.satellites} failed")
    return write_ssp(SYSTEMS["EmffProposed"], folder, folder / "ssp", formation_scenarios(spec), spec)


def master_run(ssp: Path):
    """``run(seconds)`` through the master, loading and instantiating the FMUs included (after a 1 s
    run that loads the FMUs' compiled kernels once)."""
    from cosim.algorithm.master import Master

    def run(stop):
        with Master(ssp) as m:
            m.run(stop_time=stop, record=["plant.L"], output_interval=100.0)
    run(1.0)
    return run


def growth(results: dict) -> float | None:
    """Exponent of the allocator's mean per-step time against n (least squares on logs, n ≥ 10)."""
    ns = [int(n) for n in results if int(n) >= 10]
    if len(ns) < 2:
        return None
    return float(np.polyfit(np.log(ns), np.log([results[str(n)]["parts"]["allocator"] for n in ns]), 1)[0])


def verdicts(results: dict) -> list[str]:
    """PASS/FAIL lines of the targets measured in ``results``."""
    lines = []
    for n, path, limit in TARGETS:
        if str(n) in results:
            value = results[str(n)][path]
            lines.append(f"{'PASS' if value <= limit else 'FAIL'}  n = {n}, one orbit, {path}: {value:.0f} s "
                         f"(target <= {limit:.0f} s)")
    exponent = growth(results)
    if exponent is not None:
        lines.append(f"{'PASS' if exponent <= GROWTH_LIMIT else 'FAIL'}  allocator per step ~ n^{exponent:.2f} "
                     f"(n >= 10; target <= n^{GROWTH_LIMIT:g})")
    return lines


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
    left.loglog(x, anchor * (x / ns[-1]) ** 3, "k:", label="∝ n³")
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
    right.set_yscale("log")
    right.set_title("Where the in-process step goes (its first 60 s)")
    right.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    print(f"plot: {path}")


def measure(spec: FormationSpec, seconds: float, folder: Path, master_orbit: bool) -> dict:
    """The figures of one n (module docstring)."""
    case = formation_scenarios(spec)["maintenance"]
    short, limit = per_orbit(lambda s: limit_loop.run(case, orbits=s / PERIOD, record_every=1000), seconds)
    record = limit_loop.run(case, orbits=seconds / PERIOD, record_every=1)
    in_process = per_orbit(lambda s: reference_loop.run(case, orbits=s / PERIOD, record_every=1000), seconds)[1]
    run = master_run(master_ssp(spec, folder))
    master = per_orbit(run, seconds)[1]
    out = {"limit": limit, "in_process": in_process, "master": master, "cold_limit": short,
           "realised": float(np.isin(record["status"], REALISED).mean()), "mu_peak": float(record["mu"].max()),
           "parts": breakdown(case, min(seconds, 60.0))}
    if master_orbit:
        out["master_one_orbit"] = wall(lambda: run(PERIOD))
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--satellites", type=int, nargs="+", default=[3, 5, 8, 10, 15, 20, 30, 50])
    parser.add_argument("--seconds", type=float, default=200.0, help="simulated time of the long runs (s)")
    parser.add_argument("--formation", default="cloud", help="generator (default cloud)")
    parser.add_argument("--spacing", type=float, default=6.0, help="nearest spacing, m (default 6)")
    parser.add_argument("--seed", type=int, default=1, help="the cloud's seed (default 1)")
    parser.add_argument("--master-orbit", type=int, default=None, metavar="N",
                        help="also run one whole orbit of n = N through the master")
    parser.add_argument("--json", type=Path, default=ROOT / "benchmarks" / "scale.json")
    parser.add_argument("--plot", type=Path, default=ROOT / "docs" / "scale.png")
    parser.add_argument("--replot", action="store_true", help="only plot the figures of --json again")
    args = parser.parse_args()
    if args.replot:
        plot(json.loads(args.json.read_text()), args.plot)
        return
    results = {}
    print(f"maintenance on a {args.formation} ({args.spacing:g} m), {args.seconds:g} s per long run, 0.1 s steps; "
          f"wall time per orbit ({PERIOD:.0f} s)")
    print(f"{'n':>4}{'limit s':>10}{'in-proc s':>11}{'master s':>10}{'cold s':>8}{'realised':>10}{'peak A m2':>11}"
          f"{'alloc us':>10}{'ctl us':>8}{'plant us':>10}{'rest us':>9}")
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.satellites:
            spec = FormationSpec(args.formation, n, args.spacing, args.seed if args.formation == "cloud" else None)
            out = results[str(n)] = measure(spec, args.seconds, Path(tmp) / f"n{n}", n == args.master_orbit)
            parts = out["parts"]
            print(f"{n:>4}{out['limit']:>10.1f}{out['in_process']:>11.1f}{out['master']:>10.1f}{out['cold_limit']:>8.2f}"
                  f"{out['realised']:>10.4f}{out['mu_peak']:>11.4g}{parts['allocator']:>10.0f}{parts['controller']:>8.0f}"
                  f"{parts['plant']:>10.0f}{parts['rest']:>9.0f}", flush=True)
            if "master_one_orbit" in out:
                print(f"     n = {n}: one whole orbit through the master {out['master_one_orbit']:.0f} s", flush=True)
    print("\n".join(verdicts(results)))
    args.json.write_text(json.dumps(results, indent=1))
    plot(results, args.plot)


if __name__ == "__main__":
    main()
