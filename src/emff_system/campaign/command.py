"""``python -m emff_system campaign``: Monte Carlo campaigns and gain sweeps of one SSP system and
scenario on Dask (docs/campaigns.md).

Examples:
    python -m emff_system campaign --scenario reconfiguration --samples 64 --position-spread 0.01 \\
        --attitude-spread 0.01 --out results/reconfig64
    python -m emff_system campaign --spec sweep.toml --workers 2
    python -m emff_system campaign --spec sweep.toml --scheduler tcp://10.0.0.5:8786
"""
from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from cosim.algorithm.master import Master
from cosim.errors import MasterError
from modelbase.names import base_name
from orbit_plant.environment import Orbit

from ..arguments import ROOT, positive, step_argument
from ..contract import role_contracts
from ..errors import EXIT_ERROR, EXIT_USAGE, CommandError
from ..report import EXIT_OK
from ..results_folder import SUMMARY, write_atomically
from ..runs import scenario_of
from ..scenarios import DEFAULT_SCENARIO, scenarios
from ..signals import EXIT_INTERRUPTED, EXIT_TERMINATED, Terminated
from .progress import CampaignProgress
from .spec import SPREAD_UNITS, SPREADS, CampaignError, Nominal, Spec, SpecError, check_against, from_toml, make
from .worker import Job

if TYPE_CHECKING:
    from .store import Store

EXIT_STATUS_CAMPAIGN = f"""exit status:
  {EXIT_OK:>3}  every sample finished (failed and diverged samples are results: see their rows)
  {EXIT_ERROR:>3}  error: the cluster or the output folder failed (one line on stderr says what)
  {EXIT_USAGE:>3}  usage error: unknown option, parameter or scenario; a bad spec; --out holds another campaign
  {EXIT_INTERRUPTED}  interrupted (Ctrl-C): the finished samples' rows are kept; rerun the command to resume
  {EXIT_TERMINATED}  terminated (SIGTERM), the same"""


def _number_list(text: str) -> tuple[float, ...]:
    try:
        return tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a comma-separated list of numbers") from None


def _setting(kind: str):
    """``COMPONENT.PARAMETER=VALUE`` parsed by ``kind``: "set" (a number, true or false), "vary"
    (LOW:HIGH) or "grid" (V1,V2,...)."""

    def parse(text: str):
        name, sep, value = text.partition("=")
        if not sep or "." not in name:
            example = {"set": "allocator.mu_max=1e3", "vary": "controller.k1_position=100:200",
                       "grid": "controller.k1_position=100,150,200"}[kind]
            raise argparse.ArgumentTypeError(f"{text!r} is not COMPONENT.PARAMETER=VALUE (e.g. {example})")
        if kind == "set":
            if value.lower() in ("true", "false"):
                return name, value.lower() == "true"
            try:
                return name, float(value)
            except ValueError:
                raise argparse.ArgumentTypeError(f"{text!r}: the value is a number, true or false") from None
        if kind == "vary":
            low, sep, high = value.partition(":")
            if not sep:
                raise argparse.ArgumentTypeError(f"{text!r}: the range is LOW:HIGH")
            return name, _number_list(low) + _number_list(high)
        return name, _number_list(value)

    return parse


def _range(text: str) -> tuple[float, float]:
    low, sep, high = text.partition(":")
    if not sep:
        raise argparse.ArgumentTypeError(f"{text!r} is not LOW:HIGH")
    return _number_list(low)[0], _number_list(high)[0]


def add_parser(sub, formatter) -> None:
    """The ``campaign`` subcommand."""
    names = list(scenarios())
    p = sub.add_parser("campaign", help="Monte Carlo campaign or gain sweep on Dask: one Parquet row per sample, "
                                        "a summary and plots (docs/campaigns.md)",
                       description=__doc__, epilog=EXIT_STATUS_CAMPAIGN, formatter_class=formatter)
    p.add_argument("--spec", type=Path, metavar="TOML", help="the campaign as a TOML file; options given here win")
    p.add_argument("--ssp", type=Path, help="the SSP system to run (default: ssp/EmffProposed.ssp)")
    p.add_argument("--scenario", choices=names, metavar="NAME", help=f"{', '.join(names)} (default: {DEFAULT_SCENARIO})")
    p.add_argument("--samples", type=int, metavar="N", help="samples per grid point (default: 16)")
    p.add_argument("--seed", type=int, help="seed of the draws (default: 0)")
    p.add_argument("--orbits", type=positive, help="simulated length of each sample in orbits (default: the scenario's)")
    p.add_argument("--stop-time", type=positive, metavar="S", help="simulated length in s (overrides --orbits)")
    p.add_argument("--step-size", type=step_argument, metavar="S|ac",
                   help="communication step in s, or 'ac' for one AC period of each sample's omega_f (default: the "
                        "scenario's; 'ac' with --em-model 1 or 2)")
    p.add_argument("--em-model", type=int, choices=(0, 1, 2), help="0 averaged (default), 1 instantaneous, "
                   "2 near-field")
    p.add_argument("--output-interval", type=positive, metavar="S",
                   help="simulated time between the samples the figures are taken from (default: 10 s)")
    for name in SPREADS:
        what = "error" if name in ("mass", "inertia") else "spread"
        p.add_argument(f"--{name}-{what}", dest=name, type=float, metavar="X",
                       help=f"{name} {what}, half-width of a uniform draw ({SPREAD_UNITS[name]})")
    p.add_argument("--ac-frequency", type=_range, metavar="LOW:HIGH", help="omega_f drawn uniformly (rad/s)")
    p.add_argument("--vary", type=_setting("vary"), action="append", default=[], metavar="C.P=LOW:HIGH",
                   help="a parameter drawn uniformly, e.g. controller.k1_position=100:200 (repeatable)")
    p.add_argument("--grid", type=_setting("grid"), action="append", default=[], metavar="C.P=V1,V2,...",
                   help="a swept parameter: every combination of the grids (repeatable)")
    p.add_argument("--set", type=_setting("set"), action="append", default=[], metavar="C.P=VALUE",
                   help="a parameter set in every sample, e.g. allocator.mu_max=1e4 (repeatable)")
    p.add_argument("--converged-position", type=float, metavar="M",
                   help="converged: final position error at most this (default: 1e-3 m) ...")
    p.add_argument("--converged-attitude", type=float, metavar="SIGMA", help="... and final |sigma| at most this "
                                                                            "(default: 1e-4)")
    p.add_argument("--diverged-position", type=float, metavar="M",
                   help="a sample whose position error grows this far above its value at the start stops as "
                        "diverged (default: 1 m)")
    p.add_argument("--sample-timeout", type=positive, metavar="S",
                   help="a sample still stepping after S s of wall time stops there as failed (default: no limit)")
    p.add_argument("--record", action="store_true", default=None, help="also keep each sample's time series")
    p.add_argument("--workers", type=int, default=len(os.sched_getaffinity(0)), metavar="W",
                   help="LocalCluster worker processes, one thread each (default: the cores, %(default)s here)")
    p.add_argument("--scheduler", metavar="ADDRESS|FILE",
                   help="run on an existing Dask cluster: its scheduler's address or scheduler file")
    p.add_argument("--out", type=Path, metavar="DIR",
                   help="output folder; rerunning into it resumes (default: results/campaign_<scenario>_<hash of the "
                        "settings>)")
    p.add_argument("--force", action="store_true", help="replace the results of another campaign in --out")
    p.add_argument("--quiet", action="store_true", help="print no progress")
    p.set_defaults(handler=cmd_campaign)


def spec_of(args: argparse.Namespace) -> Spec:
    """The spec of the TOML file and the options (the options win)."""
    values = from_toml(args.spec) if args.spec else {}
    if args.orbits is not None or args.stop_time is not None:   # the command line's length replaces the file's
        values.pop("orbits", None)
        values.pop("stop_time", None)
    for name in ("scenario", "samples", "seed", "orbits", "stop_time", "step_size", "em_model", "output_interval",
                 *SPREADS, "ac_frequency", "converged_position", "converged_attitude", "diverged_position", "sample_timeout", "record"):
        if getattr(args, name) is not None:
            values[name] = getattr(args, name)
    for name in ("vary", "grid", "set"):
        if getattr(args, name):
            values[name] = {**values.get(name, {}), **dict(getattr(args, name))}
    ssp = args.ssp or (Path(values["ssp"]) if "ssp" in values else ROOT / "ssp" / "EmffProposed.ssp")
    if args.spec and "ssp" in values and not args.ssp and not ssp.is_absolute():
        ssp = args.spec.parent / ssp   # a path in the file is relative to the file
    values["ssp"] = str(ssp.resolve())
    if values.get("scenario", DEFAULT_SCENARIO) not in scenarios():
        raise SpecError(f"scenario {values['scenario']!r}: one of {', '.join(scenarios())}")
    return make(values)


OWN = {"em_model": "--em-model", "sigma_d": "the scenario's targets",
       "step_mean_outputs": "run"}   # parameters the campaign sets or measures against itself
FIXED = ("r_d",)   # parameters the draws are about: a spec may set them, not vary them


def _check_parameters(master: Master, spec: Spec) -> None:
    """Every parameter the spec names exists in its component and takes every value given (both
    ends of a range, every grid value); ranges only for Real parameters; not mass or inertia (the mass
    and inertia errors disperse the plant's against the model) nor what the campaign sets itself. A
    shared parameter set on one component reaches every component that declares it (the master)."""
    given = [*((n, v, "set") for n, v in spec.set.items()),
             *((n, v, "vary") for n, bounds in spec.vary.items() for v in bounds),
             *((n, v, "grid") for n, values in spec.grid.items() for v in values)]
    for name, value, kind in given:
        component, _, variable = name.partition(".")
        if component not in master.components:
            raise CampaignError(f"{name}: {master.ssp.name} has no component {component!r}; its components: "
                                f"{', '.join(master.components)}")
        base = base_name(variable)
        if base in ("mass", "inertia"):
            raise CampaignError(f"{kind} {name}: {base} is a formation parameter every component must agree on; "
                                f"the plant's mass and inertia take --mass-error and --inertia-error")
        if base in OWN:
            raise CampaignError(f"{kind} {name}: the campaign sets {base} itself ({OWN[base]})")
        if base in FIXED and kind != "set":
            raise CampaignError(f"{kind} {name}: the draws and the errors are about the targets {base}: set them, "
                                f"one value for every sample")
        inst = master.components[component]
        try:
            var = inst.parameter_variable(variable, f"{kind} {name}")
            if kind == "vary" and var.type != "Real":
                raise CampaignError(f"vary {name}: a range draws Real values, but {name} is {var.type}: use --grid")
            inst.parameter(variable, value, f"{kind} {name}")
        except MasterError as exc:
            raise CampaignError(str(exc)) from None


def prepare(spec: Spec, digest: str) -> tuple[Job, Nominal]:
    """Check the spec against the SSP's FMUs: the parameters it names exist and take its values, the
    dispersions fit the satellites; the job (``digest``: the SSP's SHA-256, as in the spec's key) and
    what the draws are about."""
    ssp = Path(spec.ssp)
    case = scenario_of(ssp, spec.scenario)
    with Master(ssp, scenario=spec.scenario, log_level=2, contracts=role_contracts()) as master:
        _check_parameters(master, spec)
        n = len(master.components["plant"].names("r0")) // 3

        def bound(component: str, base: str, shape=None):
            """The value of a parameter in every sample: the spec's ``set``, else the scenario's (its
            binding, else its start value); a shared parameter set on any component counts."""
            inst = master.components[component]
            names = inst.names(base)
            values = {**master.parameters.get(component, {}), **_set_on(spec, component, base, master)}
            found = [values.get(v, float(inst.variables[v].start or 0.0)) for v in names]
            return np.array(found).reshape(shape) if shape else found[0]

        controller = "controller" if "controller" in master.components else None
        targets = bound(controller, "r_d", (n, 3)) if controller and master.components[controller].find("r_d") \
            else case.targets
        sigma_d = (bound(controller, "sigma_d", (n, 3)) if controller and master.components[controller].find("sigma_d")
                   else np.zeros((n, 3)))
        nominal = Nominal(r_d=targets, sigma_d=sigma_d, mass=bound("plant", "mass", (n,)),
                          inertia=bound("plant", "inertia", (n, 3, 3)), r0=bound("plant", "r0", (n, 3)),
                          v0=bound("plant", "v0", (n, 3)))
        rw_count, ac_frequency = int(bound("plant", "rw_count")), float(bound("plant", "ac_frequency"))
    try:
        check_against(spec, nominal)
    except SpecError as exc:
        raise CampaignError(str(exc)) from None
    stop_time = spec.stop_time or (spec.orbits * Orbit().period if spec.orbits else case.stop_time)
    step = (None if spec.step_size == "ac" or (spec.step_size is None and spec.em_model) else
            spec.step_size if spec.step_size is not None else case.step_for(0))
    relaxed = tuple(name for name in ("mass", "inertia") if getattr(spec, name))
    job = Job(ssp_name=ssp.name, digest=digest[:16], scenario=spec.scenario, stop_time=float(stop_time),
              step_size=step, ac_frequency=ac_frequency, em_model=spec.em_model, output_interval=spec.output_interval,
              targets=targets, mass=nominal.mass, rw_count=rw_count, relaxed=relaxed,
              converged_position=spec.converged_position, converged_attitude=spec.converged_attitude,
              diverged_position=spec.diverged_position, sample_timeout=spec.sample_timeout, record=spec.record)
    return job, nominal


def _set_on(spec: Spec, component: str, base: str, master: Master) -> dict[str, float]:
    """The spec's ``set`` values of ``component``'s elements of ``base`` (of any component's for a
    shared parameter), by element name."""
    shared = base in master.shared_parameters
    out = {}
    for name, value in spec.set.items():
        where, _, variable = name.partition(".")
        if base_name(variable) == base and (where == component or shared):
            out[variable] = float(value)
    return out


def default_out(key: dict, scenario: str) -> Path:
    """``results/campaign_<scenario>_<hash of the key but the SSP's bytes>``: the same settings find
    the same folder, also after a rebuild of the SSP (which the folder's key then refuses, saying
    how to resume)."""
    settings = {k: v for k, v in key.items() if k != "ssp_sha256"}
    digest = hashlib.sha256(json.dumps(settings, sort_keys=True).encode()).hexdigest()[:8]
    return Path("results") / f"campaign_{scenario}_{digest}"


@dataclass(frozen=True)
class _Campaign:
    """A campaign checked and its output folder opened, ready to run."""

    spec: Spec
    job: Job
    nominal: Nominal
    store: Store
    ssp: bytes     # the SSP archive's bytes
    key: dict      # :meth:`Spec.key`: what decides the samples' results


def cmd_campaign(args: argparse.Namespace) -> int:
    from . import engine   # Dask, pyarrow and matplotlib: imported when a campaign runs

    campaign = _opened(args)
    spec, job, store = campaign.spec, campaign.job, campaign.store
    if spec.ac_frequency is not None and spec.em_model == 0:
        print("warning: omega_f acts in the instantaneous and near-field models only (--em-model 1, 2); the averaged "
              "model ignores it",
              file=sys.stderr)
    done = len(store.finished() & set(range(spec.total)))
    where = args.scheduler or f"a LocalCluster of {args.workers} worker process{'es' * (args.workers > 1)}"
    print(f"campaign {spec.scenario}: {spec.total} samples of {job.stop_time:g} s "
          f"({job.stop_time / Orbit().period:.3g} orbits) into {store.folder}"
          + (f", {done} done before: resuming" if done else "") + f"; on {where}", file=sys.stderr, flush=True)
    progress = None if args.quiet else CampaignProgress(resumed=done)
    try:
        outcome = engine.run(spec, job, campaign.nominal, store, campaign.ssp, args.workers, args.scheduler, progress,
                             warn=lambda text: print(text, file=sys.stderr))
    except (OSError, TimeoutError, ValueError) as exc:   # the cluster cannot be reached or started, a row not written
        raise CommandError(f"{type(exc).__name__}: {exc}") from None
    except Terminated:
        raise Terminated(f"terminated: the finished samples' rows are kept in {store.folder}; rerun the same "
                         f"command to resume") from None
    return _reported(campaign, outcome)


def _opened(args: argparse.Namespace) -> _Campaign:
    """The campaign of ``args``, checked against its SSP, and its output folder opened (resuming the
    samples already there)."""
    from .store import Store   # pyarrow: imported when a campaign runs

    try:
        spec = spec_of(args)
        if args.workers < 1:
            raise SpecError(f"--workers {args.workers}: need at least 1")
        if not Path(spec.ssp).is_file():
            raise CampaignError(f"{spec.ssp}: no such SSP file (python build.py writes ssp/)")
        _check_scheduler(args.scheduler)
        data = Path(spec.ssp).read_bytes()
        key = spec.key(data)
        job, nominal = prepare(spec, key["ssp_sha256"])
        store = Store(args.out or default_out(key, spec.scenario))
        store.open(key, args.force, data)
    except OSError as exc:
        raise CommandError(str(exc)) from None
    return _Campaign(spec, job, nominal, store, data, key)


def _reported(campaign: _Campaign, outcome) -> int:
    """The summary, table and plots of every sample finished so far; the exit status."""
    from . import report

    spec, out = campaign.spec, campaign.store.folder
    rows = campaign.store.table(below=spec.total)
    summary = report.summarise(rows, spec)
    summary.update({"settings": campaign.key, "this_run": {"ran": outcome.ran, "elapsed_s": outcome.elapsed,
                                                           "startup_s": outcome.startup, "workers": outcome.workers}})
    title = f"{Path(spec.ssp).stem} / {spec.scenario}"
    figures = []
    if rows.num_rows:
        figures.append(report.plot_cdfs(rows, spec, title, out / "campaign.png"))
        if spec.grid:
            figures.append(report.plot_sweep(summary, spec, title, out / "sweep.png"))
    try:
        write_atomically(out / SUMMARY, json.dumps(_finite({**summary, "units": report.UNITS}), indent=1) + "\n")
    except OSError as exc:
        raise CommandError(str(exc)) from None
    print(f"\n{title}: campaign of {spec.total} samples")
    print(report.table(summary))
    shown = ", ".join(p.name for p in figures if p is not None)
    print(f"wrote {out}/: rows/ (Parquet, one file per sample), {SUMMARY}" + (f", {shown}" if shown else ""))
    if outcome.stopped:
        print(f"{outcome.stopped}: {summary['finished']} of {spec.total} samples finished; rerun the same command "
              f"to resume", file=sys.stderr)
        return EXIT_INTERRUPTED if outcome.stopped == "interrupted" else EXIT_ERROR
    return EXIT_OK


def _check_scheduler(scheduler: str | None) -> None:
    """``--scheduler``: an address (``tcp://host:port``, ``host:port``) or an existing scheduler file."""
    if scheduler and "://" not in scheduler and not Path(scheduler).is_file() and (
            "/" in scheduler or scheduler.endswith(".json") or ":" not in scheduler):
        raise CampaignError(f"--scheduler {scheduler}: no such scheduler file, nor an address like tcp://host:8786 "
                            f"(start the scheduler first: dask scheduler --scheduler-file FILE)")


def _finite(value):
    """NaN as null (JSON has no NaN)."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_finite(v) for v in value]
    return value
