"""Command line: run an SSP scenario with the Gauss-Seidel master, reproduce the paper's results, or
check whether an FMU can run on this machine (docs/command-line.md).

Every run writes a new folder, results/<system>_<scenario>[_variant]_<YYYYmmdd-HHMMSS>/, with the
recording (CSV), its plot (PNG) and summary.json, and results/latest points to it. The CSV is written
as the run goes; a run that fails, or that Ctrl-C or SIGTERM stops (between two steps), keeps its rows
and its summary.json says the result is incomplete.

Examples:
    python -m emff_system run ssp/EmffProposed.ssp --scenario maintenance --orbits 2
    python -m emff_system run ssp/EmffConventional.ssp --stop-time 600 --em-model 1
    python -m emff_system run --stop-time 20 --set allocator.mu_max=1e3 -o try1
    python -m emff_system paper --orbits-scale 1.0
    python -m emff_system campaign --scenario reconfiguration --samples 64 --position-spread 0.01
    python -m emff_system doctor fmus/OrbitPlant.fmu
    python -m emff_system complete MyController.fmu
    python -m emff_system swap ssp/EmffProposed.ssp controller=MyController.fmu -o Mine.ssp
"""
from __future__ import annotations

import argparse
import json
import os
import re
import signal
import sys
import time
from pathlib import Path

from cosim.algorithm.master import Master, remove_folders
from cosim.errors import MasterError
from cosim.observer.progress import Progress, echo
from cosim.observer.recording import PARTIAL
from orbit_plant.environment import Orbit

from . import metrics, plots
from .arguments import positive, step_argument
from .campaign.command import EXIT_STATUS_CAMPAIGN, add_parser as add_campaign_parser
from .complete import complete_fmu
from .contract import role_contracts
from .report import (EXIT_ERROR, EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK, EXIT_STATUS, EXIT_TERMINATED, EXIT_USAGE,
                     UNITS, table, verdict)
from .scenarios import DEFAULT_SCENARIO, ac_phase_drift, scenarios
from .swap import replaced, swap_ssp
from .systems import SYSTEMS, systems_running

ROOT = Path(__file__).resolve().parents[2]
SUMMARY = "summary.json"
LATEST = "latest"


class UsageError(Exception):
    """The command line asks for something that does not exist or is not allowed (exit status 2)."""


class Terminated(Exception):
    """SIGTERM outside a run (exit status 143)."""


def _terminate(signum, frame):
    raise Terminated()


class Stop:
    """SIGINT and SIGTERM while a command runs FMUs: the first asks the master to stop between two
    steps (:meth:`reason` is the master's ``stop``), never inside an FMU call; a second one ends the
    process at once, inside the step under way, after ``abort(reason)`` (set by :func:`run_case`:
    it keeps the rows written so far and returns what to print)."""

    SIGNALS = {signal.SIGINT: ("interrupted (SIGINT)", "Ctrl-C", EXIT_INTERRUPTED),
               signal.SIGTERM: ("terminated (SIGTERM)", "SIGTERM", EXIT_TERMINATED)}

    def __init__(self):
        self.signum = None
        self.abort = None
        self._saved = {}

    def __enter__(self):
        self._saved = {signum: signal.signal(signum, self._handle) for signum in self.SIGNALS}
        return self

    def __exit__(self, *exc):
        for signum, handler in self._saved.items():
            signal.signal(signum, handler)

    def _handle(self, signum, frame):
        if self.signum is None:
            self.signum = signum
            echo(f"{self.SIGNALS[signum][0]}: stopping after the current step ({self.SIGNALS[signum][1]} again "
                 f"to abort at once)")
            return
        said = f"{self.reason()}, then aborted inside a step"
        try:
            if self.abort is not None:
                said = self.abort(said)
        finally:
            print(f"\n{said}", file=sys.stderr, flush=True)
            os._exit(self.status)

    def reason(self) -> str | None:
        """Why the run must stop (a signal came), or None."""
        return None if self.signum is None else self.SIGNALS[self.signum][0]

    @property
    def status(self) -> int:
        return self.SIGNALS[self.signum][2] if self.signum is not None else EXIT_OK


def run_case(ssp: Path, scenario: str | None, results: Path, orbits=None, stop_time=None, step_size=None,
             output_interval=10.0, em_model=0, step_mean=False, jacobi=False, plot=True, progress=True,
             overrides=(), record=(), stop: Stop | None = None) -> dict:
    """Run one system and scenario, streaming ``<stem>.csv`` into the folder ``results`` (+ ``.png``
    when complete); return the summary, the stem, the run arrays (None when incomplete) and the error
    that ended the run early, if any. ``stop`` (:class:`Stop`), when given, stops the run between
    steps; without it, an error raises (the rows so far kept in the CSV all the same).

    ``step_size`` in s, or "ac" for one AC period (default :meth:`Scenario.step_for`); ``step_mean``
    feeds the controller the plant's state averaged over each step instead of its end value; ``progress``
    prints what it is doing and the progress on stderr;
    ``overrides`` (component, parameter, value text) set parameters for this run; ``record`` more
    ``component.variable`` names for the CSV."""
    scenario = scenario or DEFAULT_SCENARIO
    case = scenarios()[scenario]
    step_size = resolve_step(case, step_size, em_model)
    if stop_time is None:
        stop_time = (case.orbits if orbits is None else orbits) * Orbit().period
    drift = ac_phase_drift(step_size, case.formation["ac_frequency"]) if em_model else None
    if drift:
        print(f"warning: step {step_size:g} s {drift}", file=sys.stderr)
    if progress:
        print(f"{ssp.stem} / {scenario}: loading {_shown(ssp)}", file=sys.stderr, flush=True)
    stem = stem_of(ssp, case, em_model, jacobi, step_size, step_mean)
    facts = {"system": ssp.stem, "scenario": scenario, "em_model": em_model, "jacobi": jacobi,
             "step_size": step_size, "step_mean": step_mean, "csv": f"{stem}.csv"}
    results.mkdir(parents=True, exist_ok=True)
    error = None
    with Master(ssp, scenario=scenario, jacobi=jacobi, contracts=role_contracts()) as master:
        values = {"plant": {"em_model": em_model, "step_mean_outputs": step_mean}}
        for component, parameters in _overrides(master, overrides).items():
            values.setdefault(component, {}).update(parameters)
        for spec in record:
            _check_variable(master, spec)
        if progress:
            print(f"{ssp.stem} / {scenario}: {stop_time:g} s simulated ({stop_time / Orbit().period:.3g} orbits) "
                  f"in steps of {step_size:g} s", file=sys.stderr, flush=True)
        start = time.perf_counter()
        if stop is not None:
            stop.abort = lambda reason: _abandon(master, results, facts, reason)
        try:
            recording = master.run(stop_time=stop_time, step_size=step_size, record=metrics.RECORD + list(record),
                                   output_interval=output_interval, progress=Progress() if progress else None,
                                   overrides=values, csv=results / f"{stem}.csv",
                                   stop=stop.reason if stop is not None else None)
        except MasterError as exc:
            if stop is None or master.recording is None:   # a caller of its own: the error as it came
                raise
            recording, error = master.recording, str(exc)
        finally:
            if stop is not None:
                stop.abort = None
        stopped_at = master.time
        wall = time.perf_counter() - start
    if not recording.complete:
        summary = {**facts, **_incomplete(recording, stopped_at), "wall_time": wall}
        return {"run": None, "summary": summary, "stem": stem, "error": error}
    run = metrics.from_recording(recording)
    simulated = float(run["t"][-1])
    summary = {**facts, "complete": True, "stop_time": simulated, "orbits": simulated / Orbit().period,
               "steps": int(round(simulated / step_size)), "wall_time": wall,
               **metrics.summary(run, case.targets, case.rw_count),
               "allocator_failures": int(recording.column("allocator.failures")[-1])}   # every step, not samples
    if plot:
        model = ("", " — instantaneous EM model", " — near-field coils")[em_model]
        plots.plot_run(run, case.targets, case.rw_count, f"{ssp.stem}: {case.title}{model}", results / f"{stem}.png")
    return {"run": run, "summary": summary, "stem": stem, "error": None}


def _incomplete(recording, stopped_at: float) -> dict:
    """The summary entries of a run that stopped early: why, when, and the rows kept."""
    return {"complete": False, "result": "incomplete", "stopped": recording.reason, "stopped_at": stopped_at,
            "last_time": recording.last_time, "rows": len(recording.rows)}


def _abandon(master: Master, folder: Path, facts: dict, reason: str) -> str:
    """The process ends now, inside a step: keep the rows written so far, say so in the summary and
    remove the FMUs' extraction folder (no exit handler runs); what to print."""
    remove_folders()   # every master's folder: no exit handler runs after os._exit
    if master.recording is None:
        return reason
    master.recording.abandon(reason)
    summary = {**facts, **_incomplete(master.recording, master.time)}
    _write_summary(folder, summary)
    return _kept(folder, summary, reason)


def _kept(folder: Path, summary: dict, what: str) -> str:
    """``what`` happened at the time the run stopped; the rows kept, where."""
    rows, last = summary["rows"], summary["last_time"]
    kept = f"{rows} row{'s' * (rows != 1)}" + (f" (to t = {last:g} s)" if last is not None else "")
    return (f"{what} at t = {summary['stopped_at']:g} s; {kept} kept in {_shown(folder / summary['csv'])}; "
            f"{_shown(folder / SUMMARY)} marks the result incomplete")


def _say_incomplete(folder: Path, summary: dict, error: str | None) -> None:
    """Why the run stopped and where its rows are (stderr)."""
    if error:
        print(f"error: {error}", file=sys.stderr)
    print(_kept(folder, summary, "failed" if error else summary["stopped"]), file=sys.stderr)


def resolve_step(case, step_size, em_model: int) -> float:
    """The communication step (s): ``step_size``, one AC period for "ac", or the scenario's default."""
    if step_size is None or step_size == "ac":
        return case.ac_period if step_size == "ac" else case.step_for(em_model)
    return float(step_size)


def stem_of(ssp: Path, case, em_model: int, jacobi: bool, step_size: float, step_mean: bool) -> str:
    """Result file name: ``<system>_<scenario>`` plus what differs from the defaults of the EM model."""
    step = ("" if step_size == case.step_for(em_model) else "_ac" if step_size == case.ac_period
            else f"_h{step_size:g}")
    mean = "_mean" if step_mean else ""
    return (f"{ssp.stem}_{case.name}" + ("", "_instantaneous", "_nearfield")[em_model] + ("_jacobi" if jacobi else "")
            + step + mean)


def _component(master: Master, name: str):
    if name not in master.components:
        raise UsageError(f"{master.ssp.name} has no component {name!r}; its components: {', '.join(master.components)}")
    return master.components[name]


def _check_variable(master: Master, spec: str) -> None:
    """``--record component.variable`` names a variable (its elements, for an array)."""
    component, _, base = spec.partition(".")
    try:
        _component(master, component).names(base)
    except (UsageError, MasterError) as exc:
        raise UsageError(f"--record {spec}: {exc}") from None


def _overrides(master: Master, settings) -> dict[str, dict]:
    """``--set`` values by component, converted to the parameters' types."""
    convert = {"Real": float, "Integer": int, "Boolean": _boolean}
    values: dict[str, dict] = {}
    for component, name, text in settings:
        try:
            var = _component(master, component).parameter_variable(name, f"--set {component}.{name}")
        except MasterError as exc:
            raise UsageError(str(exc)) from None
        try:
            values.setdefault(component, {})[name] = convert[var.type](text)
        except (KeyError, ValueError):
            raise UsageError(f"--set {component}.{name}={text}: not a {var.type} value") from None
    return values


def _boolean(text: str) -> bool:
    if text.lower() not in ("true", "false", "1", "0"):
        raise ValueError(text)
    return text.lower() in ("true", "1")


# -- output folders ----------------------------------------------------------------------------

def _shown(path: Path) -> str:
    """``path`` relative to the working folder when inside it."""
    try:
        return str(Path(os.path.abspath(path)).relative_to(Path.cwd()))
    except ValueError:
        return str(path)


def _output_folder(args, name: str, files: list[str]) -> tuple[Path, bool]:
    """The folder a command writes ``files`` into, and whether it made it: ``--output`` (refused if it
    holds any of them, unless ``--force``: then they are removed before the run, so that none of an
    older result is left looking like this run's), else a new ``<results>/<name>_<YYYYmmdd-HHMMSS>``
    (with ``-2``, ``-3``, … when that exists)."""
    if args.output is not None:
        held = [f for f in files if (args.output / f).exists()]
        if held and not args.force:
            raise UsageError(f"{_shown(args.output)} already holds results ({', '.join(held)}): choose another "
                             f"folder, leave out --output for a new one, or pass --force to overwrite them")
        for name in files + [f + PARTIAL for f in files if f.endswith(".csv")]:
            (args.output / name).unlink(missing_ok=True)
        made = not args.output.exists()
        args.output.mkdir(parents=True, exist_ok=True)
        return args.output, made
    base = args.results / f"{name}_{time.strftime('%Y%m%d-%H%M%S')}"
    args.results.mkdir(parents=True, exist_ok=True)
    for k in range(1, 1000):
        folder = base if k == 1 else base.with_name(f"{base.name}-{k}")
        try:
            folder.mkdir()
            return folder, True
        except FileExistsError:
            continue
    raise MasterError(f"{_shown(args.results)}: cannot make a new folder {base.name}")


def _point_latest(results: Path, folder: Path) -> bool:
    """Make ``results/latest`` a symbolic link to ``folder`` (replaced atomically); False where the
    file system or the user's rights allow no link (then there is no pointer)."""
    link, staged = results / LATEST, results / f".{LATEST}-{os.getpid()}"
    try:
        staged.unlink(missing_ok=True)
        staged.symlink_to(folder.name, target_is_directory=True)
        os.replace(staged, link)
        return True
    except OSError:
        staged.unlink(missing_ok=True)
        return False


def _finish(args, folder: Path, written: list[str], note: str = "") -> None:
    """Say where the results are (``note``: e.g. "incomplete"); point results/latest at a new folder
    under --results (also for an incomplete result: the newest run, whatever its state)."""
    print(f"wrote {_shown(folder)}{os.sep}: {', '.join(written)}" + (f" ({note})" if note else ""))
    if args.output is None and _point_latest(args.results, folder):
        print(f"      {_shown(args.results / LATEST)} points to it")


def _discard(folder: Path, made: bool) -> None:
    """Remove a folder this command made if the command wrote nothing into it."""
    if made:
        try:
            folder.rmdir()
        except OSError:
            pass


def _existing_ssp(path: Path) -> Path:
    if path.is_file():
        return path
    folder = ROOT / "ssp"
    found = sorted(p.name for p in folder.glob("*.ssp"))
    listing = (f"the SSPs in {_shown(folder)}{os.sep}: {', '.join(found)}" if found else
               f"{_shown(folder)}{os.sep} holds no SSP yet: run `python build.py`")
    raise UsageError(f"{_shown(path)}: no such SSP file; {listing}")


def _write_summary(folder: Path, content: dict) -> None:
    (folder / SUMMARY).write_text(json.dumps({**content, "units": UNITS}, indent=2) + "\n")


# -- commands ----------------------------------------------------------------------------------

def cmd_run(args) -> int:
    with replaced(_existing_ssp(args.ssp), dict(args.replace)) as ssp:
        return _run(args, ssp)


def _run(args, ssp: Path) -> int:
    """``run`` of ``ssp`` (the one given, or a temporary copy with the ``--replace`` FMUs)."""
    case = scenarios()[args.scenario]
    step_size = resolve_step(case, args.step_size, args.em_model)
    stem = stem_of(ssp, case, args.em_model, args.jacobi, step_size, args.step_mean)
    files = [f"{stem}.csv"] + ([] if args.no_plot else [f"{stem}.png"]) + [SUMMARY]
    folder, made = _output_folder(args, stem, files)
    try:
        with Stop() as stop:
            result = run_case(ssp, args.scenario, folder, orbits=args.orbits, stop_time=args.stop_time,
                              step_size=step_size, output_interval=args.output_interval, em_model=args.em_model,
                              step_mean=args.step_mean, jacobi=args.jacobi, plot=not args.no_plot,
                              progress=not args.quiet, overrides=args.set, record=args.record, stop=stop)
    except BaseException:
        _discard(folder, made)
        raise
    summary = result["summary"]
    if not summary["complete"]:
        _write_summary(folder, summary)
        _say_incomplete(folder, summary, result["error"])
        _finish(args, folder, [summary["csv"], SUMMARY], "incomplete")
        return EXIT_ERROR if result["error"] else stop.status
    outcome = verdict(case, {ssp.stem: result}, summary["stop_time"], step_size)
    _write_summary(folder, {**summary, **outcome.as_json()})
    print(f"\n{ssp.stem} / {case.name}: {case.title}")
    print(table(summary))
    print("\n".join(outcome.lines()))
    _finish(args, folder, files)
    return stop.status or outcome.status


def cmd_paper(args) -> int:
    cases = [scenarios()[name] for name in (args.scenario or scenarios())]
    plan = [(case, system, _existing_ssp(args.ssp_dir / f"{system}.ssp"))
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
    folder, made = _output_folder(args, f"paper{tag}", files)
    results, outcomes = {}, []
    try:
        with Stop() as stop:
            for case, system, ssp in plan:
                result = run_case(ssp, case.name, folder, orbits=case.orbits * args.orbits_scale,
                                  em_model=args.em_model, step_size=args.step_size, step_mean=args.step_mean,
                                  output_interval=args.output_interval, progress=not args.quiet, stop=stop,
                                  overrides=[s for s in args.set if s[0] in components[system]])
                summary = result["summary"]
                if not summary["complete"]:
                    _write_summary(folder, {**_incomplete_paper(summary), "cases": [r["summary"] for r in
                                                                                   results.values()] + [summary]})
                    _say_incomplete(folder, summary, result["error"])
                    _finish(args, folder, [r["stem"] + ".csv" for r in results.values()] + [summary["csv"], SUMMARY],
                            "incomplete")
                    return EXIT_ERROR if result["error"] else stop.status
                results[(system, case.name)] = result
                print(f"\n{system} / {case.name}: {case.title}")
                print(table(summary), flush=True)
                if stop.reason():   # between two runs
                    break
    except BaseException:
        if not results:
            _discard(folder, made)
        raise
    if stop.reason() and len(results) < len(plan):
        summary = {"complete": False, "result": "incomplete", "stopped": stop.reason()}
        _write_summary(folder, {**summary, "cases": [r["summary"] for r in results.values()]})
        print(f"{stop.reason()} after {len(results)} of {len(plan)} runs", file=sys.stderr)
        _finish(args, folder, [r["stem"] + ".csv" for r in results.values()] + [SUMMARY], "incomplete")
        return stop.status
    figures = plots.paper_figures({key: result["run"] for key, result in results.items()}, folder, tag)
    print()
    for case in cases:
        runs = {system: results[(system, name)] for system, name in results if name == case.name}
        first = next(iter(runs.values()))["summary"]
        outcomes.append(verdict(case, runs, first["stop_time"], first["step_size"]))
        print("\n".join(f"{case.name}: {line}" for line in outcomes[-1].lines()))
    _write_summary(folder, {"complete": True, "cases": [r["summary"] for r in results.values()],
                            "scenarios": {case.name: outcome.as_json() for case, outcome in zip(cases, outcomes)}})
    _finish(args, folder, files + [figure.name for figure in figures])
    return stop.status or (EXIT_FAILED if any(outcome.failed for outcome in outcomes) else EXIT_OK)


def _incomplete_paper(summary: dict) -> dict:
    """The top of the summary of a ``paper`` whose run of ``summary`` stopped early."""
    return {"complete": False, "result": "incomplete", "stopped": summary["stopped"],
            "stopped_in": f"{summary['system']} / {summary['scenario']}"}


def cmd_doctor(args) -> int:
    from fmi_adapter.runtime import doctor

    return doctor(str(args.fmu))


def cmd_complete(args) -> int:
    complete_fmu(args.fmu, args.output)
    return 0


def cmd_swap(args) -> int:
    swap_ssp(args.ssp, dict(args.replacements), args.output)
    print(f"wrote {args.output}")
    return 0


# -- arguments ---------------------------------------------------------------------------------

STEP_MEAN_HELP = ("feed the controller the plant's state averaged over each step instead of its end value "
                  "(the plant's step_mean_outputs)")
STEP_HELP = ("communication step in s, or 'ac' for one AC period 2*pi/omega_f (default: 0.1 s in the averaged "
             "model, one AC period in the instantaneous model)")
EM_MODEL_HELP = ("electromagnetic model of the plant: 0 averaged over the AC cycle (default), 1 instantaneous, "
                 "2 instantaneous near-field (finite coils of radius plant.coil_radius, set with --set)")
OUTPUT_INTERVAL_HELP = "simulated time between recorded samples in the CSV, in s (default: %(default)g)"


def setting_argument(text: str) -> tuple[str, str, str]:
    """``COMPONENT.PARAMETER=VALUE``."""
    match = re.fullmatch(r"(\w+)\.([\w\[\],]+)=(.+)", text)
    if not match:
        raise argparse.ArgumentTypeError(f"{text!r} is not COMPONENT.PARAMETER=VALUE (e.g. allocator.mu_max=1e3)")
    return match[1], match[2], match[3]


def variable_argument(text: str) -> str:
    """``COMPONENT.VARIABLE``."""
    if not re.fullmatch(r"\w+\.[\w\[\],]+", text):
        raise argparse.ArgumentTypeError(f"{text!r} is not COMPONENT.VARIABLE (e.g. controller.tau_cmd)")
    return text


def replacement(text: str) -> tuple[str, Path]:
    """``COMPONENT=FMU`` → (component, FMU path)."""
    component, sep, fmu = text.partition("=")
    if not (sep and component and fmu):
        raise argparse.ArgumentTypeError(f"{text!r} is not COMPONENT=FMU (e.g. controller=MyController.fmu)")
    return component, Path(fmu)


REPLACE_HELP = ("COMPONENT=FMU: the SSP's component (controller, plant, allocator, unloader) runs FMU instead, "
                "checked against its contract (docs/ControllerContract.md)")


def _add_output_options(parser, what: str) -> None:
    parser.add_argument("--results", type=Path, default=Path("results"), metavar="DIR",
                        help=f"folder in which {what} makes a new folder named after it and the time it started; "
                             f"DIR/latest points to the newest (default: results/ in the working folder)")
    parser.add_argument("-o", "--output", type=Path, metavar="DIR",
                        help="write into DIR itself instead; refused if DIR already holds files this would write, "
                             "unless --force")
    parser.add_argument("--force", action="store_true",
                        help="with --output: remove the files an older result left there before the run")
    parser.add_argument("--quiet", action="store_true", help="print no progress on stderr (FMU warnings and errors still)")


def build_parser() -> argparse.ArgumentParser:
    formatter = argparse.RawDescriptionHelpFormatter
    parser = argparse.ArgumentParser(prog="python -m emff_system", description=__doc__, epilog=EXIT_STATUS,
                                     formatter_class=formatter)
    sub = parser.add_subparsers(dest="command", required=True, metavar="{run,paper,campaign,doctor,complete,swap}")
    names = list(scenarios())

    run = sub.add_parser("run", help="run one SSP system and scenario; write its results into a new folder",
                         description="Run one SSP system and scenario with the Gauss-Seidel master; print a\n"
                                     "summary with units and the scenario's acceptance checks.",
                         epilog=EXIT_STATUS, formatter_class=formatter)
    run.add_argument("ssp", type=Path, nargs="?", default=ROOT / "ssp" / "EmffProposed.ssp",
                     help="the SSP archive to run (default: ssp/EmffProposed.ssp)")
    run.add_argument("--scenario", choices=names, default=DEFAULT_SCENARIO, metavar="NAME",
                     help=f"the paper's case to run: {', '.join(names)} (default: {DEFAULT_SCENARIO})")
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
    _add_output_options(run, "the run")
    run.set_defaults(handler=cmd_run)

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
    _add_output_options(paper, "the command")
    paper.set_defaults(handler=cmd_paper)

    add_campaign_parser(sub, ROOT, EXIT_STATUS_CAMPAIGN, formatter)

    doctor = sub.add_parser("doctor", help="say whether an FMU can run on this machine: each Python it would "
                                           "try, in order, and what to install if none fits (docs/runtime.md)",
                            description="Say whether an FMU can run on this machine.")
    doctor.add_argument("fmu", type=Path, help="an FMU built by build.py")
    doctor.set_defaults(handler=cmd_doctor)

    complete = sub.add_parser("complete", help="add units, explicit variabilities and the ModelStructure to an "
                                               "FMU (e.g. made with pythonfmu) so that it passes fmpy validate",
                              description="Complete a user's FMU's model description so that it passes fmpy validate.")
    complete.add_argument("fmu", type=Path, help="the FMU to complete (rewritten in place without -o)")
    complete.add_argument("-o", "--output", type=Path, metavar="FMU", help="write the completed FMU here instead")
    complete.set_defaults(handler=cmd_complete)
    swap = sub.add_parser("swap", help="write an SSP with other FMUs in some components, checked against "
                                       "the controller contract (docs/ControllerContract.md)",
                          description="Write a copy of an SSP with other FMUs in some of its components.")
    swap.add_argument("ssp", type=Path, help="the SSP to start from, e.g. ssp/EmffProposed.ssp")
    swap.add_argument("replacements", type=replacement, nargs="+", metavar="COMPONENT=FMU", help=REPLACE_HELP)
    swap.add_argument("-o", "--output", type=Path, required=True, metavar="SSP", help="the SSP to write")
    swap.set_defaults(handler=cmd_swap)
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    signal.signal(signal.SIGTERM, _terminate)   # outside a run (Stop): unwind, so that clean-up runs
    signal.signal(signal.SIGINT, signal.default_int_handler)   # Ctrl-C interrupts even a background job's
    try:
        return args.handler(args)
    except UsageError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except MasterError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_ERROR
    except KeyboardInterrupt:
        print("\ninterrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Terminated:
        print("\nterminated", file=sys.stderr)
        return EXIT_TERMINATED


if __name__ == "__main__":
    sys.exit(main())
