"""``python -m emff_system paper``: every system of each of the paper's cases into one new folder,
the paper-style figures, and the acceptance checks."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from cosim.algorithm.master import remove_folders

from .. import plots
from ..arguments import (EM_MODEL_HELP, OUTPUT_INTERVAL_HELP, ROOT, STEP_HELP, STEP_MEAN_HELP, add_output_options,
                         existing_ssp, positive, setting_argument, step_argument)
from ..errors import UsageError
from ..report import EXIT_FAILED, EXIT_OK, EXIT_STATUS, table, verdict
from ..results_folder import SUMMARY, Destination, discard, write_summary
from ..runs import RunOptions, RunResult, resolve_step, run_case, stem_of, stopped_early
from ..scenarios import Scenario, scenarios
from ..signals import Stop
from ..systems import SYSTEMS, systems_running


def add_parser(sub, formatter) -> None:
    """The ``paper`` subcommand."""
    names = list(scenarios())
    paper = sub.add_parser("paper", help="run the paper's cases, plot them and check the acceptance numbers",
                           description="Run every system of each of the paper's cases, write the runs and the\n"
                                       "paper-style figures into one new folder and check the acceptance numbers\n"
                                       "(checked only for runs of the scenarios' full length).",
                           epilog=EXIT_STATUS, formatter_class=formatter)
    paper.add_argument("--scenario", choices=names, action="append", metavar="NAME",
                       help=f"run only this case: {', '.join(names)} (repeatable; default: all)")
    paper.add_argument("--ssp-dir", type=Path, default=ROOT / "ssp", metavar="DIR",
                       help="folder holding EmffProposed.ssp, EmffConventional.ssp and EmffUnloading.ssp "
                            "(default: ssp/ of the project)")
    paper.add_argument("--orbits-scale", type=positive, default=1.0, metavar="F",
                       help="simulate this fraction of each scenario's orbits (default: 1; below 1 the acceptance "
                            "is not checked)")
    paper.add_argument("--em-model", type=int, choices=(0, 1, 2), default=0, help=EM_MODEL_HELP)
    paper.add_argument("--step-size", type=step_argument, metavar="S|ac", help=STEP_HELP)
    paper.add_argument("--step-mean", action="store_true", help=STEP_MEAN_HELP)
    paper.add_argument("--output-interval", type=positive, default=10.0, metavar="S", help=OUTPUT_INTERVAL_HELP)
    paper.add_argument("--set", type=setting_argument, action="append", default=[], metavar="COMPONENT.PARAMETER=VALUE",
                       help="set a parameter in every run whose system has the component, e.g. "
                            "allocator.ac_phase=1 (repeatable)")
    add_output_options(paper, "the command")
    paper.set_defaults(handler=cmd_paper)


def cmd_paper(args: argparse.Namespace) -> int:
    cases = [scenarios()[name] for name in (args.scenario or scenarios())]
    plan = [(case, system, existing_ssp(args.ssp_dir / f"{system}.ssp"))
            for case in cases for system in systems_running(case.name)]
    components = {system: SYSTEMS[system].instances for _, system, _ in plan}
    missing = sorted({c for c, _, _ in args.set} - {c for instances in components.values() for c in instances})
    if missing:
        raise UsageError(f"--set: no system of these cases has the component(s) {', '.join(missing)}")
    stems = {}
    for case, system, ssp in plan:
        step = resolve_step(case, args.step_size, args.em_model)
        stems[(system, case.name)] = stem_of(ssp, case, args.em_model, False, step, args.step_mean)
    tag = next(iter(stems.values())).removeprefix(f"{plan[0][1]}_{plan[0][0].name}")
    files = [f"{stem}{ext}" for stem in stems.values() for ext in (".csv", ".png")] + [SUMMARY]
    where = Destination.of(args)
    folder, made = where.make(f"paper{tag}", files)
    with Stop(clean_up=remove_folders) as stop:   # kept until all is written and the folders removed
        results: dict[tuple[str, str], RunResult] = {}
        try:
            for case, system, ssp in plan:
                options = RunOptions(folder, scenario=case.name, orbits=case.orbits * args.orbits_scale,
                                     em_model=args.em_model, step_size=args.step_size, step_mean=args.step_mean,
                                     output_interval=args.output_interval, progress=not args.quiet,
                                     overrides=tuple(s for s in args.set if s[0] in components[system]))
                result = run_case(ssp, options, stop)
                if not result.complete:
                    return _stopped_in_a_run(where, folder, list(results.values()), result, stop)
                results[(system, case.name)] = result
                print(f"\n{system} / {case.name}: {case.title}")
                print(table(result.summary), flush=True)
                if stop.reason():   # between two runs
                    break
        except BaseException:
            if not results:
                discard(folder, made)
            raise
        if stop.reason() and len(results) < len(plan):
            return _stopped_between_runs(where, folder, list(results.values()), len(plan), stop)
        status = _checked(where, folder, files, tag, cases, results)
        return stop.status or status


def _stopped_in_a_run(where: Destination, folder: Path, done: list[RunResult], result: RunResult, stop: Stop) -> int:
    """The summary, and what to say, when the run of ``result`` stopped early (after those ``done``)."""
    summary = result.summary
    write_summary(folder, {"complete": False, "result": "incomplete", "stopped": summary["stopped"],
                           "stopped_in": f"{summary['system']} / {summary['scenario']}",
                           "cases": [r.summary for r in done] + [summary]})
    where.finish(folder, [r.stem + ".csv" for r in done] + [summary["csv"], SUMMARY], "incomplete")
    return stopped_early(folder, result, stop.status)


def _stopped_between_runs(where: Destination, folder: Path, done: list[RunResult], planned: int, stop: Stop) -> int:
    """The summary, and what to say, when a signal came between two runs."""
    write_summary(folder, {"complete": False, "result": "incomplete", "stopped": stop.reason(),
                           "cases": [r.summary for r in done]})
    print(f"{stop.reason()} after {len(done)} of {planned} runs", file=sys.stderr)
    where.finish(folder, [r.stem + ".csv" for r in done] + [SUMMARY], "incomplete")
    return stop.status


def _checked(where: Destination, folder: Path, files: list[str], tag: str, cases: list[Scenario],
             results: dict[tuple[str, str], RunResult]) -> int:
    """The figures and the acceptance checks of every case: the status of the checks."""
    figures = plots.paper_figures({key: result.run for key, result in results.items()}, folder, tag)
    print()
    outcomes = []
    for case in cases:
        runs = {system: results[(system, name)].as_case() for system, name in results if name == case.name}
        first = next(iter(runs.values()))["summary"]
        outcomes.append(verdict(case, runs, first["stop_time"], first["step_size"]))
        print("\n".join(f"{case.name}: {line}" for line in outcomes[-1].lines()))
    write_summary(folder, {"complete": True, "cases": [r.summary for r in results.values()],
                           "scenarios": {case.name: outcome.as_json() for case, outcome in zip(cases, outcomes)}})
    where.finish(folder, files + [figure.name for figure in figures])
    return EXIT_FAILED if any(outcome.failed for outcome in outcomes) else EXIT_OK
