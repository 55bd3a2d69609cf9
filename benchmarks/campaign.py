#!/usr/bin/env python3
"""Campaign throughput and per-sample overhead on Dask (docs/performance.md), side by side in one run:
the same campaign (maintenance, ±1 mm starts, ``--orbits`` per sample) on a LocalCluster of 1
worker process and of 2, each into a fresh folder.

* throughput: samples per second of wall time from the first submission to the last row written
  (the workers' first FMU load, once per worker, included), and the ratio 2 workers : 1;
* per-sample overhead: wall time per sample and worker, W·elapsed/N, minus the mean stepping time
  of a sample (everything that is not the master's steps: scheduling, sending the row, writing
  its Parquet file, reset and parameters, the first load), as a fraction of the stepping time;
  and its parts measured in the worker (set-up: reset, parameters, initialisation);
* the cluster's start (not per sample), for the record.

Writes ``--json`` (default benchmarks/campaign.json).

    python benchmarks/campaign.py [--samples 24] [--orbits 0.1] [--workers 1 2]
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

from emff_system.campaign import engine  # noqa: E402
from emff_system.campaign.command import prepare  # noqa: E402
from emff_system.campaign.spec import Spec  # noqa: E402
from emff_system.campaign.store import Store  # noqa: E402

TARGET_RATIO = 1.8      # 2 workers' throughput at least this times one's
TARGET_OVERHEAD = 0.02  # per-sample overhead at most this fraction of a 0.1-orbit sample


def measure(spec: Spec, workers: int) -> dict:
    data = Path(spec.ssp).read_bytes()
    key = spec.key(data)
    job, nominal = prepare(spec, key["ssp_sha256"])
    with tempfile.TemporaryDirectory(prefix="emff_bench_campaign_") as folder:
        store = Store(Path(folder))
        store.open(key)
        began = time.perf_counter()
        outcome = engine.run(spec, job, nominal, store, data, workers)
        total = time.perf_counter() - began
        rows = store.table().to_pylist()
    step = np.array([r["step_time"] for r in rows])
    setup = np.array([r["setup_time"] for r in rows])
    per_sample = workers * outcome.elapsed / len(rows)
    steady = []   # each worker's samples after its first: the gap since its last sample ended + all but the steps
    for worker in {r["worker"] for r in rows}:
        mine = sorted((r for r in rows if r["worker"] == worker), key=lambda r: r["started"])
        for last, r in zip(mine, mine[1:]):
            steady.append(r["started"] - (last["started"] + last["wall_time"]) + r["wall_time"] - r["step_time"])
    return {"workers": workers, "samples": len(rows), "elapsed_s": outcome.elapsed, "startup_s": outcome.startup,
            "total_s": total, "throughput_per_s": len(rows) / outcome.elapsed,
            "step_time_mean_s": float(step.mean()), "per_sample_s": per_sample,
            "overhead_s": per_sample - float(step.mean()), "overhead_fraction": (per_sample - step.mean()) / step.mean(),
            "steady_overhead_s": float(np.mean(steady)), "steady_overhead_fraction": float(np.mean(steady) / step.mean()),
            "setup_median_s": float(np.median(setup)), "setup_first_max_s": float(setup.max()),
            "failed": sum(r["status"] != "ok" for r in rows)}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--samples", type=int, default=24)
    parser.add_argument("--orbits", type=float, default=0.1)
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--ssp", type=Path, default=ROOT / "ssp" / "EmffProposed.ssp")
    parser.add_argument("--json", type=Path, default=ROOT / "benchmarks" / "campaign.json")
    args = parser.parse_args(argv)
    spec = Spec(ssp=str(args.ssp.resolve()), scenario="maintenance", samples=args.samples, orbits=args.orbits,
                position=1e-3, seed=1)
    results = [measure(spec, w) for w in args.workers]
    print(f"{'workers':>7} {'samples/s':>10} {'elapsed s':>10} {'step s':>8} {'per sample s':>13} "
          f"{'overhead':>9} {'steady':>8} {'set-up':>8} {'first':>7} {'start s':>8}")
    for r in results:
        print(f"{r['workers']:>7} {r['throughput_per_s']:>10.4f} {r['elapsed_s']:>10.2f} {r['step_time_mean_s']:>8.3f} "
              f"{r['per_sample_s']:>13.3f} {100 * r['overhead_fraction']:>8.2f}% "
              f"{100 * r['steady_overhead_fraction']:>7.2f}% {1e3 * r['setup_median_s']:>6.1f}ms "
              f"{r['setup_first_max_s']:>6.2f}s {r['startup_s']:>8.2f}")
    out = {"spec": spec.key(Path(spec.ssp).read_bytes()), "samples": args.samples, "runs": results}
    by = {r["workers"]: r for r in results}
    if 1 in by and 2 in by:
        ratio = by[2]["throughput_per_s"] / by[1]["throughput_per_s"]
        out["ratio_2_to_1"] = ratio
        print(f"\n2 workers : 1 = {ratio:.3f} (target >= {TARGET_RATIO}): {'met' if ratio >= TARGET_RATIO else 'MISSED'}")
    worst = max(r["steady_overhead_fraction"] for r in results)
    amortised = max(r["overhead_fraction"] for r in results)
    print(f"per-sample overhead (scheduling, row, writing, reset and parameters) at most {100 * worst:.2f} % of a "
          f"sample's stepping (target <= {100 * TARGET_OVERHEAD:g} % of a 0.1-orbit sample): "
          f"{'met' if worst <= TARGET_OVERHEAD else 'MISSED'}; with each worker's first FMU load spread over its "
          f"samples {100 * amortised:.2f} %")
    args.json.write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
