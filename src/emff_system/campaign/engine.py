"""Running a campaign's samples on Dask distributed: a LocalCluster of W single-threaded worker
processes, or the workers of an existing scheduler; every sample one independent task whose row
the client writes as it arrives (:mod:`emff_system.campaign.store`).

The SSP goes to every worker once (``scatter``, broadcast): the workers need the project
installed, not the client's files. A worker that dies mid-sample (killed, out of memory, a crashed
FMU) loses that sample only: the scheduler gives it to another worker, and once it has been running
on more than ``distributed.scheduler.allowed-failures`` (default 3) workers that died, it is
recorded as failed.
"""
from __future__ import annotations

import logging
import os
import time
from dataclasses import dataclass
from pathlib import Path

from distributed import Client, LocalCluster, as_completed
from distributed.client import FutureCancelledError
from distributed.scheduler import KilledWorker

from cosim.errors import one_line
from .progress import CampaignProgress
from .spec import Nominal, Spec, draw, seed_of
from .store import Store
from .worker import FIGURES, Job, run_sample


@dataclass
class Outcome:
    """What a call of :func:`run` did: samples run now and before, and how it ended."""

    total: int
    resumed: int                 # finished before this call
    ran: int = 0                 # finished in this call
    elapsed: float = 0.0         # s from the first submission to the last row (or the stop)
    startup: float = 0.0         # s to start or reach the cluster and send the SSP
    workers: int = 0
    stopped: str | None = None   # why it ended before every sample finished


def connect(scheduler: str | None, workers: int) -> tuple[Client, LocalCluster | None]:
    """A client of the scheduler at ``scheduler`` (an address, or a scheduler file of ``dask
    scheduler --scheduler-file``), else of a new LocalCluster of ``workers`` processes with one
    thread each."""
    if scheduler:
        if Path(scheduler).is_file():
            return Client(scheduler_file=scheduler, timeout="30s"), None
        return Client(scheduler, timeout="30s"), None
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0",
                           silence_logs=logging.ERROR)
    return Client(cluster), cluster


def run(spec: Spec, job: Job, nominal: Nominal, store: Store, ssp: bytes, workers: int,
        scheduler: str | None = None, progress: CampaignProgress | None = None, warn=print) -> Outcome:
    """Run the samples of ``spec`` that ``store`` has no row of, writing each row as it comes."""
    done = store.finished()
    todo = [i for i in range(spec.total) if i not in done]
    outcome = Outcome(total=spec.total, resumed=spec.total - len(todo))
    if not todo:
        return outcome
    began, start = time.perf_counter(), None
    client, cluster = connect(scheduler, workers)
    try:
        if scheduler:
            client.wait_for_workers(1, timeout=60)
        threads = {info["nthreads"] for info in client.scheduler_info()["workers"].values()}
        outcome.workers = len(client.scheduler_info()["workers"])
        if max(threads, default=1) > 1:
            warn(f"warning: workers with {max(threads)} threads run that many samples in one process, taking turns "
                 f"at its GIL (every FMU call holds it): start them with --nthreads 1 and more processes")
        data = client.scatter(ssp, broadcast=True, hash=False)
        outcome.startup = time.perf_counter() - began
        points = len(spec.points)
        futures = {}
        for i in todo:
            replicate, point = divmod(i, points)
            identity = {"sample": i, "replicate": replicate, "point": point, "seed": seed_of(spec.seed, replicate)}
            values = draw(spec, nominal, i)
            dispersed = {f"{c}.{v}": float(x) for c, vs in values.items() for v, x in vs.items()
                         if f"{c}.{v}" not in spec.set}
            future = client.submit(run_sample, data, job, i, {**identity, **dispersed}, values, pure=False,
                                   key=f"emff-sample-{job.digest}-{i}-{os.getpid()}")
            futures[future] = (identity, dispersed)
            if start is None:
                start = time.perf_counter()
                if progress is not None:
                    progress.begin(0, len(todo))
        for future in as_completed(futures):
            identity, dispersed = futures.pop(future)
            try:
                row = future.result()
            except KilledWorker as exc:
                row = _lost(identity, dispersed, f"every worker that ran it died ({one_line(exc)}): killed, out "
                                                 f"of memory or a crashed FMU")
            except FutureCancelledError:
                outcome.stopped = "cancelled by the cluster"
                continue
            except Exception as exc:   # noqa: BLE001 - e.g. a worker without the project: the sample's result
                row = _lost(identity, dispersed, f"{type(exc).__name__}: {one_line(exc)}")
            store.write(row)
            outcome.ran += 1
            if progress is not None:
                progress.count(row["status"])
                progress.update(outcome.ran)
    except KeyboardInterrupt:
        outcome.stopped = "interrupted"
    finally:
        outcome.elapsed = time.perf_counter() - start if start is not None else 0.0
        if progress is not None and start is not None:
            progress.end(outcome.ran)
        client.close()
        if cluster is not None:
            cluster.close()
    return outcome


def _lost(identity: dict, dispersed: dict, error: str) -> dict:
    """The row of a sample no worker could finish."""
    return {**identity, **dispersed, **dict.fromkeys(FIGURES, float("nan")), "converged": False,
            "status": "failed", "error": error, "worker": "", "started": float("nan")}
