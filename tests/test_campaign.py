"""Campaigns as a user runs them (system tier): a LocalCluster of two workers, a failing sample
recorded while the others go on, resume after an interruption, results equal to an uninterrupted
campaign's, and a scheduler and two workers started as separate processes, one of them killed
mid-sample."""
from __future__ import annotations

import json
import os
import signal
from signal import SIGKILL
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.dataset as ds
import pytest

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
SHORT = ["--stop-time", "30", "--position-spread", "0.005", "--attitude-spread", "0.005", "--quiet"]
RESULTS = ("position_error_final", "position_error_max", "sigma_final", "sigma_max", "wheel_spread_max",
           "mu_peak", "allocator_failures", "simulated_time", "status", "error", "converged")


def campaign(*words, cwd: Path, wait=True):
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    command = [sys.executable, "-m", "emff_system", "campaign", *map(str, words)]
    if not wait:
        return subprocess.Popen(command, cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return subprocess.run(command, cwd=cwd, env=env, capture_output=True, text=True, timeout=900)


def rows(out: Path) -> list[dict]:
    return sorted(ds.dataset(out / "rows").to_table().to_pylist(), key=lambda r: r["sample"])


def results(out: Path) -> list[dict]:
    """The rows without the run's circumstances (wall times, worker)."""
    return [{k: v for k, v in r.items() if k not in ("wall_time", "setup_time", "step_time", "worker", "started")}
            for r in rows(out)]


def wait_for_rows(out: Path, count: int, process=None, timeout=300) -> None:
    end = time.time() + timeout
    while time.time() < end:
        if (out / "rows").is_dir() and len(list((out / "rows").glob("sample-*.parquet"))) >= count:
            return
        if process is not None and process.poll() is not None:
            raise AssertionError(f"the campaign ended early: {process.communicate()}")
        time.sleep(0.2)
    raise AssertionError(f"fewer than {count} rows after {timeout} s")


def test_a_failing_sample_is_recorded_and_the_others_go_on(ssp_dir, tmp_path):
    out = tmp_path / "grid"
    done = campaign("--ssp", ssp_dir / "EmffProposed.ssp", "--samples", "2", *SHORT, "--workers", "2",
                    "--grid", "allocator.mu_max=1,1e6", "--set", "allocator.stop_on_failure=true", "--record", "--out", out, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    table = rows(out)
    assert [r["sample"] for r in table] == [0, 1, 2, 3]
    assert [r["status"] for r in table] == ["failed", "ok", "failed", "ok"]   # mu_max = 1 A·m² at points 0
    failed = table[0]
    assert "component allocator (DipoleAllocator) failed in doStep" in failed["error"] and failed["allocator.mu_max"] == 1
    assert all(r["simulated_time"] == pytest.approx(30.0) and r["error"] == "" for r in table[1::2])
    assert table[1]["plant.r0[1,1]"] == table[0]["plant.r0[1,1]"]   # both points see replicate 0's start
    assert table[1]["plant.r0[1,1]"] != table[3]["plant.r0[1,1]"]
    assert 0 < table[1]["position_error_max"] <= 0.01 and table[1]["mu_peak"] > 0
    assert len({r["worker"] for r in table}) == 2    # both workers took samples
    summary = json.loads((out / "summary.json").read_text())
    assert (summary["finished"], summary["ok"], summary["failed"]) == (4, 2, 2)
    assert [p["convergence_rate"] for p in summary["grid"]] == [0.0, summary["grid"][1]["convergence_rate"]]
    assert (out / "campaign.png").stat().st_size > 10_000 and (out / "sweep.png").stat().st_size > 10_000
    series = ds.dataset(out / "series" / "sample-000001.parquet").to_table()
    assert series.num_rows == 4 and "plant.r[1,1]" in series.column_names     # t = 0, 10, 20, 30 s
    assert "2 of 4 finished" not in done.stdout and "4 of 4 finished: 2 ok, 0 diverged, 2 failed" in done.stdout


def test_an_interrupted_campaign_resumes_without_recomputing(ssp_dir, tmp_path):
    base = ["--ssp", ssp_dir / "EmffProposed.ssp", "--samples", "10", *SHORT, "--workers", "1"]
    out = tmp_path / "resumed"
    process = campaign(*base, "--out", out, cwd=tmp_path, wait=False)
    wait_for_rows(out, 1, process)   # then interrupt: (9 samples, ~1 s each, are left to run)
    process.send_signal(signal.SIGINT)
    stdout, stderr = process.communicate(timeout=120)
    assert process.returncode == 130, stderr
    assert "rerun the same command to resume" in stderr
    kept = {p.name: p.stat().st_mtime_ns for p in (out / "rows").glob("sample-*.parquet")}
    assert 1 <= len(kept) < 10
    again = campaign(*base, "--out", out, "--workers", "2", cwd=tmp_path)   # the workers do not change results
    assert again.returncode == 0, again.stderr
    assert f"{len(kept)} done before: resuming" in again.stderr
    assert {p.name: p.stat().st_mtime_ns for p in (out / "rows").glob("sample-*.parquet") if p.name in kept} == kept
    fresh = campaign(*base, "--out", tmp_path / "fresh", cwd=tmp_path)
    assert fresh.returncode == 0, fresh.stderr
    assert results(out) == results(tmp_path / "fresh")
    other = campaign(*base[:-2], "--seed", "5", "--out", out, cwd=tmp_path)
    assert other.returncode == 2 and "other settings (seed)" in other.stderr


def test_bad_input_is_a_usage_error_naming_it(ssp_dir, tmp_path):
    ssp = ssp_dir / "EmffProposed.ssp"
    unknown = campaign("--ssp", ssp, "--vary", "controller.k1_positon=1:2", "--out", tmp_path / "x", cwd=tmp_path)
    assert unknown.returncode == 2 and "k1_positon" in unknown.stderr and "k1_position" in unknown.stderr
    assert "Traceback" not in unknown.stderr and not (tmp_path / "x").exists()
    bad = campaign("--ssp", ssp, "--mass-error", "0.7", cwd=tmp_path)
    assert bad.returncode == 2 and "mass = 0.7" in bad.stderr
    spec = tmp_path / "c.toml"
    spec.write_text("[dispersion]\npositon = 0.01\n")
    typo = campaign("--spec", spec, "--ssp", ssp, cwd=tmp_path)
    assert typo.returncode == 2 and "has no key 'positon'" in typo.stderr


def test_a_scheduler_and_workers_as_processes_and_a_worker_killed_mid_sample(ssp_dir, tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    scheduler_file = tmp_path / "scheduler.json"
    processes = [subprocess.Popen([BIN / "dask", "scheduler", "--scheduler-file", scheduler_file, "--port", "0",
                                   "--no-dashboard"], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        for _ in range(200):
            if scheduler_file.exists():
                break
            time.sleep(0.1)
        workers = [subprocess.Popen([BIN / "dask", "worker", "--scheduler-file", scheduler_file, "--nthreads", "1",
                                     "--no-nanny", "--no-dashboard"], env=env, stdout=subprocess.DEVNULL,
                                    stderr=subprocess.DEVNULL) for _ in range(2)]
        processes += workers
        out = tmp_path / "cluster"
        run = campaign("--ssp", ssp_dir / "EmffProposed.ssp", "--samples", "8", "--stop-time", "400",
                       "--position-spread", "0.005", "--scheduler", scheduler_file, "--out", out, cwd=tmp_path,
                       wait=False)
        pids = {w.pid for w in workers}
        end = time.time() + 300
        while time.time() < end:   # until both workers have finished a sample: each is running its next one
            done = {int(r["worker"].rpartition(":")[2]) for r in rows(out)} if (out / "rows").is_dir() else set()
            if done >= pids or run.poll() is not None:
                break
            time.sleep(0.1)
        assert done >= pids, (done, pids, run.poll())
        killed, survivor = workers[0].pid, workers[1].pid
        before = {r["sample"] for r in rows(out)}
        assert len(before) < 8
        os.kill(killed, SIGKILL)   # mid-sample: each worker starts its next sample as soon as one ends
        stdout, stderr = run.communicate(timeout=600)
        assert run.returncode == 0, stderr
        table = rows(out)
        assert [r["sample"] for r in table] == list(range(8)) and {r["status"] for r in table} == {"ok"}
        by = {r["sample"]: int(r["worker"].rpartition(":")[2]) for r in table}
        assert set(by.values()) <= {killed, survivor} and killed in by.values()   # it worked before it died
        after = [sample for sample, pid in by.items() if sample not in before and pid == killed]
        assert len(after) <= 1   # at most a row it had sent as it was killed; the sample it ran was retried
        assert sum(pid == survivor for sample, pid in by.items() if sample not in before) >= 8 - len(before) - 1
    finally:
        for p in processes:
            p.kill()
            p.wait()
