"""``python -m emff_system run``: one SSP system and scenario into a new results folder; a summary
with units and the scenario's acceptance checks."""
from __future__ import annotations

import argparse
from pathlib import Path

from cosim.algorithm.master import remove_folders

from ..arguments import (EM_MODEL_HELP, OUTPUT_INTERVAL_HELP, REPLACE_HELP, ROOT, STEP_HELP, STEP_MEAN_HELP,
                         add_output_options, existing_ssp, positive, replacement, setting_argument, step_argument,
                         variable_argument)
from ..report import EXIT_STATUS, table, verdict
from ..results_folder import SUMMARY, Destination, discard, write_summary
from ..runs import RunOptions, resolve_step, run_case, scenario_of, stem_of, stopped_early
from ..scenarios import DEFAULT_SCENARIO, scenarios
from ..signals import Stop
from ..swap import replaced


def add_parser(sub, formatter) -> None:
    """The ``run`` subcommand."""
    names = list(scenarios())
    run = sub.add_parser("run", help="run one SSP system and scenario; write its results into a new folder",
                         description="Run one SSP system and scenario with the Gauss-Seidel master; print a\n"
                                     "summary with units and the scenario's acceptance checks.",
                         epilog=EXIT_STATUS, formatter_class=formatter)
    run.add_argument("ssp", type=Path, nargs="?", default=ROOT / "ssp" / "EmffProposed.ssp",
                     help="the SSP archive to run (default: ssp/EmffProposed.ssp)")
    run.add_argument("--scenario", choices=names, default=DEFAULT_SCENARIO, metavar="NAME",
                     help=f"the case to run: {', '.join(names)} (default: {DEFAULT_SCENARIO}); an SSP of a "
                          f"generated formation has maintenance and reconfiguration")
    run.add_argument("--orbits", type=positive, help="simulated length in orbits (default: the scenario's)")
    run.add_argument("--stop-time", type=positive, metavar="S", help="simulated length in s (overrides --orbits)")
    run.add_argument("--step-size", type=step_argument, metavar="S|ac", help=STEP_HELP)
    run.add_argument("--output-interval", type=positive, default=10.0, metavar="S", help=OUTPUT_INTERVAL_HELP)
    run.add_argument("--em-model", type=int, choices=(0, 1, 2), default=0, help=EM_MODEL_HELP)
    run.add_argument("--step-mean", action="store_true", help=STEP_MEAN_HELP)
    run.add_argument("--jacobi", action="store_true",
                     help="Jacobi stepping (every input from the outputs at the start of the step) instead of "
                          "Gauss-Seidel")
    run.add_argument("--set", type=setting_argument, action="append", default=[], metavar="COMPONENT.PARAMETER=VALUE",
                     help="set a parameter for this run, e.g. allocator.mu_max=1e3 (repeatable)")
    run.add_argument("--record", type=variable_argument, action="append", default=[], metavar="COMPONENT.VARIABLE",
                     help="also record this variable in the CSV, e.g. controller.tau_cmd (repeatable)")
    run.add_argument("--replace", type=replacement, action="append", default=[], metavar="COMPONENT=FMU",
                     help=REPLACE_HELP + ", for this run only (repeatable)")
    run.add_argument("--no-plot", action="store_true", help="write no PNG plot")
    add_output_options(run, "the run")
    run.set_defaults(handler=cmd_run)


def cmd_run(args: argparse.Namespace) -> int:
    with replaced(existing_ssp(args.ssp), dict(args.replace)) as ssp:
        return _run(args, ssp)


def _run(args: argparse.Namespace, ssp: Path) -> int:
    """``run`` of ``ssp`` (the one given, or a temporary copy with the ``--replace`` FMUs)."""
    case = scenario_of(ssp, args.scenario)
    step_size = resolve_step(case, args.step_size, args.em_model)
    stem = stem_of(ssp, case, args.em_model, args.jacobi, step_size, args.step_mean)
    files = [f"{stem}.csv"] + ([] if args.no_plot else [f"{stem}.png"]) + [SUMMARY]
    where = Destination.of(args)
    folder, made = where.make(stem, files)
    options = RunOptions(folder, scenario=args.scenario, orbits=args.orbits, stop_time=args.stop_time,
                         step_size=step_size, output_interval=args.output_interval, em_model=args.em_model,
                         step_mean=args.step_mean, jacobi=args.jacobi, plot=not args.no_plot,
                         progress=not args.quiet, overrides=tuple(args.set), record=tuple(args.record))
    with Stop(clean_up=remove_folders) as stop:   # kept until all is written and the folders removed
        try:
            result = run_case(ssp, options, stop)
        except BaseException:
            discard(folder, made)
            raise
        summary = result.summary
        if not result.complete:
            write_summary(folder, summary)
            where.finish(folder, [summary["csv"], SUMMARY], "incomplete")
            return stopped_early(folder, result, stop.status)
        outcome = verdict(result.case, {ssp.stem: result.as_case()}, summary["stop_time"], step_size)
        write_summary(folder, {**summary, **outcome.as_json()})
        print(f"\n{ssp.stem} / {case.name}: {case.title}")
        print(table(summary))
        print("\n".join(outcome.lines()))
        where.finish(folder, files)
        return stop.status or outcome.status
