#!/usr/bin/env python3
"""Memory over many fmi2Instantiate/fmi2FreeInstance cycles of one FMU (default 10 000), in a C
host (tests/c_host/fmi_script.c, its own process) and in FMPy (this process, which also unloads
and reloads the FMU's library every cycle, as FMPy does).

    python benchmarks/instantiate_cycles.py [--fmu fmus/OrbitPlant.fmu] [--cycles 10000]
                                            [--warm-up 200] [--host c|fmpy|both]

Prints the resident set size (RSS) after the warm-up and after the cycles, the growth per cycle,
and for FMPy also the Python heap's growth (tracemalloc). docs/runtime.md, "Memory", has the
measurements: pythonfmu alone keeps about 30 kB per cycle; the shim reuses its inner instances.
"""
from __future__ import annotations

import argparse
import gc
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from c_host.script_host import Fmu, compile_script_host, run  # noqa: E402


def rss_kb() -> int:
    with open("/proc/self/statm") as statm:
        return int(statm.read().split()[1]) * 4


def c_host(fmu: Fmu, folder: Path, warm_up: int, cycles: int) -> tuple[int, int]:
    host = compile_script_host(folder)
    result = run(host, fmu, ["rss", f"cycles {warm_up}", "rss", f"cycles {cycles}", "rss"], timeout=24 * 3600)
    if not result.clean:
        raise SystemExit(f"the C host failed: {result.stderr[-2000:]}")
    rss = [int(line.split()[1]) for line in result.output if line.startswith("rss")]
    return rss[1], rss[2]


def fmpy_host(fmu_path: Path, folder: Path, warm_up: int, cycles: int) -> tuple[int, int, float]:
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(fmu_path))
    unzipped = extract(str(fmu_path), str(folder / "fmpy"))

    def cycle():
        slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                          instanceName="cycle")
        slave.instantiate()
        slave.freeInstance()

    for _ in range(warm_up):
        cycle()
    gc.collect()   # the slaves are reference cycles (getter closures), collected in batches
    before = rss_kb()
    for _ in range(cycles):
        cycle()
    gc.collect()
    after = rss_kb()
    tracemalloc.start()   # a shorter second pass: tracing costs memory of its own
    for _ in range(20):   # so that what lives across cycles was allocated while tracing
        cycle()
    gc.collect()
    heap = tracemalloc.get_traced_memory()[0]
    for _ in range(min(cycles, 500)):
        cycle()
    gc.collect()
    heap = (tracemalloc.get_traced_memory()[0] - heap) / min(cycles, 500)
    tracemalloc.stop()
    return before, after, heap


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--fmu", type=Path, default=ROOT / "fmus" / "OrbitPlant.fmu")
    parser.add_argument("--cycles", type=int, default=10_000)
    parser.add_argument("--warm-up", type=int, default=200)
    parser.add_argument("--host", choices=("c", "fmpy", "both"), default="both")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="emff_cycles_") as tmp:
        folder = Path(tmp)
        if args.host in ("c", "both"):
            began = time.perf_counter()
            before, after = c_host(Fmu(args.fmu, folder / "c"), folder, args.warm_up, args.cycles)
            print(f"C host, {args.fmu.name}: RSS {before} kB after {args.warm_up} warm-up cycles, {after} kB after "
                  f"{args.cycles} more: {(after - before) / args.cycles:.3f} kB/cycle "
                  f"({time.perf_counter() - began:.0f} s)", flush=True)
        if args.host in ("fmpy", "both"):
            began = time.perf_counter()
            before, after, heap = fmpy_host(args.fmu, folder, args.warm_up, args.cycles)
            print(f"FMPy, {args.fmu.name}: RSS {before} kB after {args.warm_up} warm-up cycles, {after} kB after "
                  f"{args.cycles} more: {(after - before) / args.cycles:.3f} kB/cycle; Python heap "
                  f"{heap / 1024:+.3f} kB/cycle (tracemalloc) ({time.perf_counter() - began:.0f} s)", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
