"""Command line: run an SSP scenario with the Gauss-Seidel master, reproduce the paper's results, or
check whether an FMU can run on this machine.

Examples:
    python -m emff_system run ssp/EmffProposed.ssp --scenario maintenance --orbits 2
    python -m emff_system run ssp/EmffConventional.ssp --stop-time 600 --em-model 1
    python -m emff_system paper --orbits-scale 1.0 --results results/
    python -m emff_system doctor fmus/OrbitPlant.fmu
    python -m emff_system complete MyController.fmu
    python -m emff_system swap ssp/EmffProposed.ssp controller=MyController.fmu -o Mine.ssp
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from orbit_plant.environment import Orbit

from . import metrics, plots
from .errors import MasterError
from .complete import complete_fmu
from .master import Master
from .scenarios import ac_phase_drift, scenarios
from .swap import replaced, swap_ssp
from .systems import systems_running

ROOT = Path(__file__).resolve().parents[2]
RECORD = list(metrics.SERIES.values()) + ["allocator.residual", "allocator.status", "allocator.failures"]


def run_case(ssp: Path, scenario: str | None, results: Path, orbits=None, stop_time=None, step_size=None,
             output_interval=10.0, em_model=0, step_mean=False, jacobi=False, plot=True, progress=True) -> dict:
    """Run one system and scenario; write CSV (+ PNG); return the run arrays and summary.

    ``step_size`` in s, or "ac" for one AC period (default :meth:`Scenario.step_for`); ``step_mean``
    feeds the controller the plant's state averaged over each step instead of its end value."""
    with Master(ssp, scenario=scenario, jacobi=jacobi) as master:
        scenario = master.scenario
        case = scenarios()[scenario]
        if stop_time is None:
            stop_time = (case.orbits if orbits is None else orbits) * Orbit().period
        if step_size is None or step_size == "ac":
            step_size = case.ac_period if step_size == "ac" else case.step_for(em_model)
        drift = ac_phase_drift(step_size, case.parameters["plant"]["ac_frequency"]) if em_model else None
        if drift:
            print(f"warning: step {step_size:g} s {drift}", file=sys.stderr)
        start = time.perf_counter()
        recording = master.run(stop_time=stop_time, step_size=step_size, record=RECORD,
                               output_interval=output_interval, progress=progress,
                               overrides={"plant": {"em_model": em_model, "step_mean_outputs": step_mean}})
        wall = time.perf_counter() - start
    stem = _stem(f"{ssp.stem}_{scenario}", case, em_model, jacobi, step_size, step_mean)
    results.mkdir(parents=True, exist_ok=True)
    recording.write_csv(results / f"{stem}.csv")
    run = metrics.from_recording(recording)
    summary = {"system": ssp.stem, "scenario": scenario, "em_model": em_model, "jacobi": jacobi,
               "step_size": step_size, "step_mean": step_mean, "stop_time": stop_time, "wall_time": wall,
               **metrics.summary(run, case.targets, case.rw_count),
               "allocator_failures": int(recording.column("allocator.failures")[-1])}   # every step, not samples
    if plot:
        plots.plot_run(run, case.targets, f"{ssp.stem}: {case.title}", results / f"{stem}.png")
    return {"run": run, "summary": summary, "stem": stem}


def _stem(base: str, case, em_model: int, jacobi: bool, step_size: float, step_mean: bool) -> str:
    """Result file name: ``base`` plus what differs from the defaults of the EM model."""
    step = ("" if step_size == case.step_for(em_model) else "_ac" if step_size == case.ac_period
            else f"_h{step_size:g}")
    mean = "_mean" if step_mean else ""
    return base + ("_instantaneous" if em_model else "") + ("_jacobi" if jacobi else "") + step + mean


def _print_summary(summary: dict) -> None:
    print(json.dumps({k: (round(v, 6) if isinstance(v, float) and abs(v) > 1e-3 else v)
                      for k, v in summary.items()}, indent=None))


def cmd_run(args) -> int:
    with replaced(args.ssp, dict(args.replace or [])) as ssp:
        result = run_case(ssp, args.scenario, args.results, orbits=args.orbits, stop_time=args.stop_time,
                          step_size=args.step_size, output_interval=args.output_interval, em_model=args.em_model,
                          step_mean=args.step_mean,
                          jacobi=args.jacobi, plot=not args.no_plot, progress=not args.quiet)
    _print_summary(result["summary"])
    print(f"wrote {args.results / (result['stem'] + '.csv')}" + ("" if args.no_plot else " and .png"))
    return 0


def cmd_paper(args) -> int:
    results, checks = {}, []
    for case in scenarios().values():
        runs = {}
        for system in systems_running(case.name):
            orbits = case.orbits * args.orbits_scale
            print(f"{system} / {case.name}: {orbits:g} orbit(s)", file=sys.stderr)
            runs[system] = run_case(args.ssp_dir / f"{system}.ssp", case.name, args.results, orbits=orbits,
                                    em_model=args.em_model, step_size=args.step_size, step_mean=args.step_mean,
                                    output_interval=args.output_interval, progress=not args.quiet)
            _print_summary(runs[system]["summary"])
            results[(system, case.name)] = runs[system]
        checks += case.acceptance(runs)
    tag = results[("EmffProposed", "maintenance")]["stem"].removeprefix("EmffProposed_maintenance")
    plots.plot_momentum_comparison(results[("EmffProposed", "maintenance")]["run"],
                                   results[("EmffConventional", "maintenance")]["run"],
                                   args.results / f"maintenance_momentum_comparison{tag}.png")
    plots.plot_unloading(results[("EmffUnloading", "unloading")]["run"],
                         results[("EmffProposed", "unloading")]["run"], args.results / f"unloading_comparison{tag}.png")
    for name, ok, measured in checks:
        print(f"{'PASS' if ok else 'FAIL'}  {name}: {measured}")
    (args.results / f"summary{tag}.json").write_text(json.dumps(
        {"cases": [r["summary"] for r in results.values()],
         "acceptance": [{"check": n, "passed": ok, "measured": m} for n, ok, m in checks]}, indent=2))
    return 0 if all(ok for _, ok, _ in checks) else 1


STEP_MEAN_HELP = ("feed the controller the plant's state averaged over each step instead of its end value "
                  "(the plant's step_mean_outputs)")
STEP_HELP = ("communication step in s, or 'ac' for one AC period 2*pi/omega_f (default: 0.1 s in the averaged "
             "model, one AC period in the instantaneous model)")


def step_argument(text: str):
    """A step in s, or "ac"."""
    if text == "ac":
        return text
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is neither a step in s nor 'ac'") from None
    if not (np.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f"step {text} s must be finite and positive")
    return value


def cmd_doctor(args) -> int:
    from fmi_adapter.runtime import doctor

    return doctor(str(args.fmu))


def replacement(text: str) -> tuple[str, Path]:
    """``COMPONENT=FMU`` → (component, FMU path)."""
    component, sep, fmu = text.partition("=")
    if not (sep and component and fmu):
        raise argparse.ArgumentTypeError(f"{text!r} is not COMPONENT=FMU (e.g. controller=MyController.fmu)")
    return component, Path(fmu)


REPLACE_HELP = ("COMPONENT=FMU: the SSP's component (controller, plant, allocator, unloader) runs FMU instead, "
                "checked against its contract (docs/ControllerContract.md)")


def cmd_complete(args) -> int:
    complete_fmu(args.fmu, args.output)
    return 0


def cmd_swap(args) -> int:
    swap_ssp(args.ssp, dict(args.replacements), args.output)
    print(f"wrote {args.output}")
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m emff_system", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run one SSP system and scenario")
    run.add_argument("ssp", type=Path, nargs="?", default=ROOT / "ssp" / "EmffProposed.ssp")
    run.add_argument("--scenario", help=f"{', '.join(scenarios())} (default: the SSP's)")
    run.add_argument("--orbits", type=float, help="simulated orbits (default: the scenario's)")
    run.add_argument("--stop-time", type=float, help="simulated time in s (overrides --orbits)")
    run.add_argument("--step-size", type=step_argument, help=STEP_HELP)
    run.add_argument("--output-interval", type=float, default=10.0, help="recording interval in s (default 10)")
    run.add_argument("--em-model", type=int, choices=(0, 1), default=0, help="0 averaged, 1 instantaneous")
    run.add_argument("--step-mean", action="store_true", help=STEP_MEAN_HELP)
    run.add_argument("--jacobi", action="store_true", help="Jacobi instead of Gauss-Seidel stepping")
    run.add_argument("--results", type=Path, default=ROOT / "results")
    run.add_argument("--no-plot", action="store_true")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    run.add_argument("--replace", type=replacement, action="append", metavar="COMPONENT=FMU",
                     help=REPLACE_HELP + ", for this run only (repeatable)")
    run.set_defaults(handler=cmd_run)
    paper = sub.add_parser("paper", help="run the paper's cases, plot them and check the acceptance numbers")
    paper.add_argument("--ssp-dir", type=Path, default=ROOT / "ssp")
    paper.add_argument("--orbits-scale", type=float, default=1.0, help="fraction of each scenario's orbits")
    paper.add_argument("--em-model", type=int, choices=(0, 1), default=0)
    paper.add_argument("--step-size", type=step_argument, help=STEP_HELP)
    paper.add_argument("--step-mean", action="store_true", help=STEP_MEAN_HELP)
    paper.add_argument("--output-interval", type=float, default=10.0)
    paper.add_argument("--results", type=Path, default=ROOT / "results")
    paper.add_argument("--quiet", action="store_true")
    paper.set_defaults(handler=cmd_paper)
    doctor = sub.add_parser("doctor", help="say whether an FMU can run on this machine: each Python it would "
                                           "try, in order, and what to install if none fits (docs/runtime.md)")
    doctor.add_argument("fmu", type=Path, help="an FMU built by build.py")
    doctor.set_defaults(handler=cmd_doctor)
    complete = sub.add_parser("complete", help="add units, explicit variabilities and the ModelStructure to an "
                                               "FMU (e.g. made with pythonfmu) so that it passes fmpy validate")
    complete.add_argument("fmu", type=Path, help="the FMU to complete (rewritten in place without -o)")
    complete.add_argument("-o", "--output", type=Path, help="write the completed FMU here instead")
    complete.set_defaults(handler=cmd_complete)
    swap = sub.add_parser("swap", help="write an SSP with other FMUs in some components, checked against "
                                       "the controller contract (docs/ControllerContract.md)")
    swap.add_argument("ssp", type=Path, help="the SSP to start from, e.g. ssp/EmffProposed.ssp")
    swap.add_argument("replacements", type=replacement, nargs="+", metavar="COMPONENT=FMU", help=REPLACE_HELP)
    swap.add_argument("-o", "--output", type=Path, required=True, help="the SSP to write")
    swap.set_defaults(handler=cmd_swap)
    args = parser.parse_args(argv)
    try:
        return args.handler(args)
    except MasterError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
