"""One run of an SSP system and scenario with the master, as the ``run`` and ``paper`` commands
make it (and tests and benchmarks): :func:`run_case` streams ``<stem>.csv`` into a folder, plots
``<stem>.png`` when the run is complete, and returns its summary and arrays (:class:`RunResult`).
A run stopped by a signal (:class:`~emff_system.signals.Stop`) or ended by an FMU's failure keeps
its rows; its summary says why and when it stopped."""
from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cosim.algorithm.master import Master, remove_folders
from cosim.errors import MasterError
from cosim.observer.progress import Progress
from cosim.observer.recording import Recording
from orbit_plant.environment import Orbit

from . import metrics, plots
from .contract import role_contracts
from .errors import EXIT_ERROR, UsageError
from .archives import formation_of, scenarios_for
from .results_folder import kept, shown, write_summary
from .scenarios import DEFAULT_SCENARIO, Scenario, ac_phase_drift
from .signals import Stop

EM_MODEL_NAMES = ("", "_instantaneous", "_nearfield")        # in the result's name, by em_model
EM_MODEL_TITLES = ("", " — instantaneous EM model", " — near-field coils")   # in the plot's title


@dataclass(frozen=True)
class RunOptions:
    """What :func:`run_case` runs and where it writes; the defaults are the command line's."""

    folder: Path                               # the results folder: <stem>.csv, and <stem>.png when complete
    scenario: str = DEFAULT_SCENARIO           # a name of :func:`~emff_system.scenarios.scenarios`
    orbits: float | None = None                # simulated length in orbits (None: the scenario's)
    stop_time: float | None = None             # simulated length in s (overrides ``orbits``)
    step_size: float | str | None = None       # communication step in s, "ac" for one AC period, None: the
                                               # scenario's for the EM model (:meth:`Scenario.step_for`)
    output_interval: float = 10.0              # simulated time between recorded samples, s
    em_model: int = 0                          # 0 averaged, 1 instantaneous, 2 near-field (the plant's)
    step_mean: bool = False                    # feed the controller the plant's state averaged over each step
    jacobi: bool = False                       # Jacobi stepping instead of Gauss-Seidel
    plot: bool = True                          # write <stem>.png when the run is complete
    progress: bool = True                      # print what it does and the progress on stderr
    overrides: tuple[tuple[str, str, str], ...] = ()   # (component, parameter, value text) set for this run
    record: tuple[str, ...] = ()               # more "component.variable" names for the CSV


@dataclass(frozen=True)
class RunResult:
    """What a run gave: its summary (the content of summary.json without the acceptance verdict),
    its result name, and its arrays or, when it stopped early, the error that ended it."""

    summary: dict                              # the run's facts and figures, or why and when it stopped
    stem: str                                  # the result files' name: <stem>.csv, <stem>.png
    run: dict[str, np.ndarray] | None          # :func:`emff_system.metrics.from_recording`; None if incomplete
    error: str | None                          # the failure that ended the run early, None if a signal or none
    case: Scenario                             # the scenario with the targets and wheel count in effect
                                               # (:func:`in_effect`; as planned if incomplete)

    @property
    def complete(self) -> bool:
        return bool(self.summary["complete"])

    def as_case(self) -> dict:
        """``{"run", "summary"}``: a run as the scenarios' acceptance checks take it."""
        return {"run": self.run, "summary": self.summary}


class RunFailed(Exception):
    """A run ended early by a failure, its rows kept: the failure, then where the rows are."""

    exit_status = EXIT_ERROR

    def __init__(self, error: str, folder: Path, summary: dict):
        super().__init__(f"{error}\n{kept(folder, summary, 'failed')}")


def stopped_early(folder: Path, result: RunResult, status: int) -> int:
    """After the summary of an incomplete ``result`` is in ``folder``: raise :class:`RunFailed`
    for a failure, else say why it stopped and where its rows are; ``status`` (the signal's)."""
    if result.error:
        raise RunFailed(result.error, folder, result.summary)
    print(kept(folder, result.summary, result.summary["stopped"]), file=sys.stderr)
    return status


@dataclass(frozen=True)
class _Plan:
    """A run's resolved length, step, name and facts (the summary's first entries)."""

    case: Scenario
    stop_time: float    # s
    step_size: float    # s
    stem: str
    facts: dict


def run_case(ssp: Path, options: RunOptions, stop: Stop | None = None) -> RunResult:
    """Run ``ssp`` as ``options`` say, streaming ``<stem>.csv`` into ``options.folder`` (+ ``.png``
    when complete). ``stop`` (:class:`~emff_system.signals.Stop`), when given, stops the run between
    steps, and an FMU's failure ends the run with its rows kept and the error in the result; without
    it, the failure raises (the rows so far kept in the CSV all the same)."""
    plan = _plan(ssp, options)
    options.folder.mkdir(parents=True, exist_ok=True)
    with Master(ssp, scenario=options.scenario, jacobi=options.jacobi, contracts=role_contracts()) as master:
        values = {"plant": {"em_model": options.em_model, "step_mean_outputs": options.step_mean}}
        for component, parameters in _overrides(master, options.overrides).items():
            values.setdefault(component, {}).update(parameters)
        for spec in options.record:
            _check_variable(master, spec)
        if options.progress:
            print(f"{ssp.stem} / {options.scenario}: {plan.stop_time:g} s simulated "
                  f"({plan.stop_time / Orbit().period:.3g} orbits) in steps of {plan.step_size:g} s",
                  file=sys.stderr, flush=True)
        start = time.perf_counter()
        recording, error = _simulate(master, plan, options, values, stop)
        stopped_at = master.time
        wall = time.perf_counter() - start
        if not recording.complete:
            summary = {**plan.facts, **_incomplete(recording, stopped_at), "wall_time": wall}
            return RunResult(summary=summary, stem=plan.stem, run=None, error=error, case=plan.case)
        case = in_effect(master, plan.case)
    return _complete(ssp, plan, options, recording, wall, case)


def scenario_of(ssp: Path, name: str) -> Scenario:
    """The scenario ``name`` of the SSP: of its generated formation
    (:func:`~emff_system.archives.formation_of`) or the paper's; a :class:`UsageError` naming
    those it has otherwise."""
    formation = formation_of(ssp)
    cases = scenarios_for(formation)
    if name not in cases:
        what = "the paper's formation" if formation is None else formation.label
        raise UsageError(f"{shown(ssp)} ({what}) has no scenario {name!r}; its scenarios: {', '.join(cases)}")
    return cases[name]


def in_effect(master: Master, case: Scenario) -> Scenario:
    """``case`` with the targets and wheel count the run's FMUs held (SSP and ``--set`` values):
    the controller's r_d (the scenario's targets for a controller without one) and the plant's rw_count."""
    controller = master.components.get("controller")
    has_targets = controller is not None and bool(controller.find("r_d"))
    values = master.probe(["plant.rw_count"] + (["controller.r_d"] if has_targets else [])).arrays()
    targets = values[1].reshape(-1, 3) if has_targets else case.targets
    return case.in_effect(targets, int(values[0][0]))


def _plan(ssp: Path, options: RunOptions) -> _Plan:
    """The run's length, step and name; warns of an AC phase drift, says what it loads."""
    case = scenario_of(ssp, options.scenario)
    step_size = resolve_step(case, options.step_size, options.em_model)
    stop_time = options.stop_time
    if stop_time is None:
        stop_time = (case.orbits if options.orbits is None else options.orbits) * Orbit().period
    drift = ac_phase_drift(step_size, case.formation["ac_frequency"]) if options.em_model else None
    if drift:
        print(f"warning: step {step_size:g} s {drift}", file=sys.stderr)
    if options.progress:
        print(f"{ssp.stem} / {options.scenario}: loading {shown(ssp)}", file=sys.stderr, flush=True)
    stem = stem_of(ssp, case, options.em_model, options.jacobi, step_size, options.step_mean)
    facts = {"system": ssp.stem, "scenario": options.scenario, "em_model": options.em_model, "jacobi": options.jacobi,
             "step_size": step_size, "step_mean": options.step_mean, "csv": f"{stem}.csv"}
    return _Plan(case, stop_time, step_size, stem, facts)


def _simulate(master: Master, plan: _Plan, options: RunOptions, values: dict,
              stop: Stop | None) -> tuple[Recording, str | None]:
    """Run the master; its recording and, with ``stop``, the error that ended it early."""
    if stop is not None:
        stop.abort = lambda reason: _abandon(master, options.folder, plan.facts, reason)
    try:
        recording = master.run(stop_time=plan.stop_time, step_size=plan.step_size,
                               record=metrics.RECORD + list(options.record), output_interval=options.output_interval,
                               progress=Progress() if options.progress else None, overrides=values,
                               csv=options.folder / f"{plan.stem}.csv", stop=stop.reason if stop is not None else None)
    except MasterError as exc:
        if stop is None or master.recording is None:   # a caller of its own: the error as it came
            raise
        return master.recording, str(exc)
    finally:
        if stop is not None:
            stop.abort = None
    return recording, None


def _complete(ssp: Path, plan: _Plan, options: RunOptions, recording: Recording, wall: float,
              case: Scenario) -> RunResult:
    """The result of a run that reached its stop time: its figures against the targets in effect
    (``case``), and its plot."""
    run = metrics.from_recording(recording, len(case.targets))
    simulated = float(run["t"][-1])
    summary = {**plan.facts, "complete": True, "stop_time": simulated, "orbits": simulated / Orbit().period,
               "steps": int(round(simulated / plan.step_size)), "wall_time": wall,
               **metrics.summary(run, case.targets, case.rw_count),
               "allocator_failures": int(recording.column("allocator.failures")[-1])}   # every step, not samples
    if options.plot:
        plots.plot_run(run, case.targets, case.rw_count, f"{ssp.stem}: {case.title}{EM_MODEL_TITLES[options.em_model]}",
                       options.folder / f"{plan.stem}.png")
    return RunResult(summary=summary, stem=plan.stem, run=run, error=None, case=case)


def _incomplete(recording: Recording, stopped_at: float, reason: str | None = None) -> dict:
    """The summary entries of a run that stopped early: why (``reason`` if the recording does not
    say), when, and the rows kept."""
    return {"complete": False, "result": "incomplete", "stopped": recording.reason or reason,
            "stopped_at": stopped_at, "last_time": recording.last_time, "rows": len(recording.rows)}


def _abandon(master: Master, folder: Path, facts: dict, reason: str) -> str:
    """The process ends now, inside a step: keep the rows written so far, say so in the summary and
    remove the FMUs' extraction folders (no exit handler runs); what to print."""
    remove_folders()   # every master's folder: no exit handler runs after os._exit
    recording = master.recording
    if recording is None:
        return reason
    recording.abandon(reason)
    recording.keep()   # the CSV under its own name, whatever the recording was doing when the signal came
    summary = {**facts, **_incomplete(recording, master.time, reason)}
    write_summary(folder, summary)
    return kept(folder, summary, reason)


def resolve_step(case: Scenario, step_size: float | str | None, em_model: int) -> float:
    """The communication step (s): ``step_size``, one AC period for "ac", or the scenario's default."""
    if step_size is None or step_size == "ac":
        return case.ac_period if step_size == "ac" else case.step_for(em_model)
    return float(step_size)


def stem_of(ssp: Path, case: Scenario, em_model: int, jacobi: bool, step_size: float, step_mean: bool) -> str:
    """Result file name: ``<system>_<scenario>`` plus what differs from the defaults of the EM model."""
    step = ("" if step_size == case.step_for(em_model) else "_ac" if step_size == case.ac_period
            else f"_h{step_size:g}")
    mean = "_mean" if step_mean else ""
    return f"{ssp.stem}_{case.name}" + EM_MODEL_NAMES[em_model] + ("_jacobi" if jacobi else "") + step + mean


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
