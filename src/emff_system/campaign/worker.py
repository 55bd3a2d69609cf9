"""One campaign sample, run where a Dask worker runs it: the system's FMUs loaded once per worker
thread (:func:`master_for`), reset and given the sample's parameter values, stepped, and the
sample's row of figures returned (:data:`COLUMNS`).

Nothing a sample does escapes as an exception: an FMU error or any other failure becomes a row with
status ``failed`` and the message (the next sample resets the FMUs; if that fails before the first
step, they are loaded afresh); a position error that grows more than the spec's bound above its
start stops the sample as ``diverged``. Position errors are against the positions the laws can
reach with the plant's true masses (:func:`~emff_system.campaign.spec.reachable`).
"""
from __future__ import annotations

import atexit
import math
import os
import shutil
import socket
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cosim.algorithm.master import Master
from cosim.errors import MasterError, one_line
from fmi_adapter.blas import limit_blas_threads
from modelbase.names import element_name

from .. import metrics
from ..contract import role_contracts
from ..results_folder import write_atomically
from .spec import reachable

# row figures besides the sample's identity and dispersed values (units in docs/campaigns.md)
FIGURES = ("satellite1_offset", "position_error_final", "position_error_max", "sigma_final", "sigma_max", "wheel_spread_final",
           "wheel_spread_max", "mu_peak", "max_L", "allocator_failures", "simulated_time", "wall_time", "setup_time", "step_time")
SILENT = 5   # log level above fmi2Fatal: the FMUs' messages are kept, not printed (errors go into the row)

_local = threading.local()   # this thread's loaded system: (digest, scenario, relaxed) -> Master


@dataclass(frozen=True)
class Job:
    """What every sample of a campaign shares. ``stop_time`` in s; ``step_size`` in s, or None for
    one AC period of the sample's ω_f (instantaneous model); ``targets`` r_d (n, 3) m frame I and
    ``mass`` (n,) kg the controller's;
    ``relaxed`` the shared parameters the plant may hold other values of than the controller."""

    ssp_name: str
    digest: str
    scenario: str
    stop_time: float
    step_size: float | None
    ac_frequency: float
    em_model: int
    output_interval: float
    targets: np.ndarray
    mass: np.ndarray
    rw_count: int
    relaxed: tuple[str, ...]
    converged_position: float
    converged_attitude: float
    diverged_position: float
    sample_timeout: float | None
    record: bool

    def step_for(self, values: dict[str, dict]) -> float:
        """The communication step (s) of a sample with ``values``."""
        if self.step_size is not None:
            return self.step_size
        return 2.0 * math.pi / float(values.get("plant", {}).get("ac_frequency", self.ac_frequency))


def master_for(job: Job, ssp: bytes) -> Master:
    """This thread's system for ``job`` (loaded on first use, from the SSP's bytes)."""
    limit_blas_threads()
    key = (job.digest, job.scenario, job.relaxed)
    loaded = getattr(_local, "loaded", None)
    if loaded is not None and loaded[0] == key:
        return loaded[1]
    drop_master()
    folder = Path(tempfile.gettempdir()) / f"emff_campaign_{os.getpid()}_{job.digest}"
    path = folder / job.ssp_name
    if not path.is_file():   # once per process and SSP, however often a failure makes it reload
        folder.mkdir(exist_ok=True)
        write_atomically(path, ssp)   # whole: another thread never reads a part
        atexit.register(shutil.rmtree, folder, True)
    master = Master(path, scenario=job.scenario, log_level=SILENT, unshared=job.relaxed,
                    contracts=role_contracts())
    _local.loaded = (key, master)
    return master


def drop_master() -> None:
    """Close this thread's system (after a failure: the next sample loads it afresh)."""
    loaded = getattr(_local, "loaded", None)
    _local.loaded = None
    if loaded is not None:
        try:
            loaded[1].close()
        except Exception:   # a system left broken by the failure: nothing more to free
            pass


def run_sample(ssp: bytes, job: Job, sample: int, identity: dict, values: dict[str, dict]) -> dict:
    """Run one sample; its row: ``identity`` (sample, replicate, point, seed, dispersed values), then
    :data:`FIGURES`, ``converged``, ``status``, ``error``, ``worker`` (host:pid), ``started`` (UNIX
    time, s) and, with ``job.record``, ``series`` (names and the recorded array, popped by the
    writer). A system reused from an earlier sample that fails before its first step is loaded
    afresh and the sample run again (an FMU left unusable by the last failure)."""
    began = time.perf_counter()
    row = {**identity, **dict.fromkeys(FIGURES, math.nan), "converged": False, "status": "failed", "error": "",
           "worker": f"{socket.gethostname()}:{os.getpid()}", "started": time.time()}
    try:
        masses = "mass[1]" in values.get("plant", {})
        targets = reachable(job.targets, _masses(job, values)) if masses else job.targets
        row["satellite1_offset"] = float(np.max(np.abs(targets[0] - job.targets[0])))
        for attempt in (1, 2):
            reused = getattr(_local, "loaded", None) is not None
            watch, error = _attempt(job, ssp, values, targets)
            if error is None or (watch is not None and watch.first is not None) or not reused or attempt == 2:
                break
            drop_master()
        if watch is not None and watch.first is not None:   # set-up: loading (first sample), reset, parameters
            row["setup_time"], row["step_time"] = watch.first - began, time.perf_counter() - watch.first
        reason = watch.reason if watch is not None else None
        row["status"] = ("failed" if error or (reason or "").startswith("timed out") else
                         "diverged" if reason else "ok")
        row["error"] = error or reason or ""
        recording = watch.master.recording if watch is not None and watch.first is not None else None
        if recording is not None and recording.rows:
            row.update(_figures(recording, job, targets))
            if job.record:
                row["series"] = {"names": list(recording.names), "data": recording.array()}
    except Exception as exc:   # noqa: BLE001 - whatever a sample raises is its result
        row["status"], row["error"] = "failed", f"{type(exc).__name__}: {one_line(exc)}"
    row["wall_time"] = time.perf_counter() - began
    return row


def _masses(job: Job, values: dict[str, dict]) -> np.ndarray:
    """The plant's true masses (n,) kg of a sample: its drawn ones, else the model's."""
    plant = values.get("plant", {})
    return np.array([plant.get(element_name("mass", (j + 1,)), m) for j, m in enumerate(job.mass)])


def _attempt(job: Job, ssp: bytes, values: dict[str, dict], targets: np.ndarray):
    """Run the sample once: (its :class:`_Watch` watch, None) or (the watch or None, the error)."""
    watch = None
    try:
        master = master_for(job, ssp)
        overrides = {"plant": {"em_model": job.em_model}}
        for component, parameters in values.items():
            overrides.setdefault(component, {}).update(parameters)
        watch = _Watch(master, job, targets)
        master.run(stop_time=job.stop_time, step_size=job.step_for(values), record=metrics.RECORD,
                   output_interval=job.output_interval, overrides=overrides, stop=watch)
        if watch.reason is None:
            watch.check_rows()   # the last recorded sample, after the last step (no stop() asked then)
        return watch, None
    except MasterError as exc:
        return watch, one_line(exc)
    except Exception as exc:   # noqa: BLE001
        return watch, f"{type(exc).__name__}: {one_line(exc)}"


def _figures(recording, job: Job, targets: np.ndarray) -> dict:
    """The figures of the samples recorded so far (all of them for a finished run), the position
    errors against ``targets`` (:func:`~emff_system.campaign.spec.reachable`)."""
    n = len(job.targets)
    run = metrics.from_recording(recording, n)
    figures = metrics.summary(run, targets, job.rw_count)
    figures = {name: figures[name] for name in FIGURES if name in figures}
    figures["allocator_failures"] = float(recording.column("allocator.failures")[-1])
    figures["simulated_time"] = float(run["t"][-1])
    finite = all(math.isfinite(v) for v in figures.values())
    figures["converged"] = bool(recording.complete and finite
                                and figures["position_error_final"] <= job.converged_position
                                and figures["sigma_final"] <= job.converged_attitude)
    return figures


class _Watch:
    """The master's ``stop``, asked before every step: whether the sample has run longer than the
    job's ``sample_timeout`` (wall s), and, after each new recorded sample, whether the largest
    position-error component (against ``targets``) has grown more than the job's bound above its
    value at the start, or is not finite. :attr:`reason` says which (``diverged: …`` or ``timed
    out: …``); :attr:`first` marks the end of the set-up."""

    def __init__(self, master: Master, job: Job, targets: np.ndarray):
        self.master, self.job, self.targets, self.seen, self.reason = master, job, targets.ravel(), 0, None
        self.columns = None
        self.initial = None
        self.first: float | None = None   # perf_counter() before the first step

    def __call__(self) -> str | None:
        now = time.perf_counter()
        if self.first is None:
            self.first = now
        if self.job.sample_timeout is not None and now - self.first > self.job.sample_timeout:
            self.reason = (f"timed out: {now - self.first:.0f} s of wall time (sample_timeout "
                           f"{self.job.sample_timeout:g} s) at t = {self.master.time:g} s")
            return self.reason
        return self.check_rows()

    def check_rows(self) -> str | None:
        """The divergence check of the last recorded sample, if it is new; :attr:`reason`."""
        recording = self.master.recording
        if len(recording.rows) == self.seen:
            return self.reason
        self.seen = len(recording.rows)
        if self.columns is None:
            names = recording.names
            self.columns = [names.index("plant." + element_name("r", (j + 1, k + 1))) for j in range(len(self.job.targets))
                            for k in range(3)]
        last = recording.rows[-1]
        error = float(np.max(np.abs(last[self.columns] - self.targets)))
        if self.initial is None:
            self.initial = error
        bound = self.initial + self.job.diverged_position
        if not error <= bound:
            self.reason = (f"diverged: position error {error:.3g} m at t = {last[0]:g} s, more than "
                           f"{self.job.diverged_position:g} m above its {self.initial:.3g} m at the start")
        return self.reason
