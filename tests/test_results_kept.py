"""Results are never lost (the command line in a subprocess each): a run that fails mid-way, and one
stopped by SIGINT or SIGTERM, keeps every row recorded until then in its CSV, its summary.json says
the result is incomplete and why, and the exit status says what happened (1, 130, 143, never a
negative status, i.e. a crash); the CSV grows on disk while the run goes; ``-o DIR --force`` leaves
nothing of an older result in DIR."""
from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from cosim.observer.recording import PARTIAL, Recording
from emff_system.errors import EXIT_ERROR
from emff_system.report import EXIT_OK
from emff_system.signals import EXIT_INTERRUPTED, EXIT_TERMINATED

ROOT = Path(__file__).resolve().parents[1]
# EmffUnloading's maintenance: two satellites drift together by ~1 mm in 300 s; a min_distance just
# below their initial 10.198039 m separation makes the plant fail mid-way (at t = 223.6 s)
COLLISION = ["--scenario", "maintenance", "--set", "plant.min_distance=10.1978"]
LONG = ["--stop-time", "20000", "--output-interval", "1", "--no-plot"]   # about 4 min of wall time, stopped early
# satellite 5 pushed towards satellite 1 at 0.5 m/s: no allocation fits, each step tries 100 restarts
SLOW_STEPS = ["--set", "plant.v0[5,1]=-0.1269", "--set", "plant.v0[5,2]=0.4736", "--set", "plant.v0[5,3]=-0.0981",
              "--set", "allocator.restarts=100"]


def command(*words) -> list[str]:
    return [sys.executable, "-m", "emff_system", *map(str, words)]


def environment() -> dict:
    return {**os.environ, "PYTHONPATH": str(ROOT / "src")}


def emff(*words, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(command(*words), cwd=cwd, env=environment(), capture_output=True, text=True, timeout=600)


def rows_of(csv: Path) -> np.ndarray:
    """The data rows of a result CSV, read as a user's reader would (a header line, then numbers)."""
    return np.loadtxt(csv, delimiter=",", skiprows=1, ndmin=2)


def kept(folder: Path, stem: str) -> tuple[dict, np.ndarray]:
    """The summary and the rows of an incomplete result; they agree, and nothing is left half-written."""
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["complete"] is False and summary["result"] == "incomplete" and summary["stopped"]
    assert summary["csv"] == f"{stem}.csv" and not (folder / f"{stem}.csv{PARTIAL}").exists()
    rows = rows_of(folder / f"{stem}.csv")
    assert len(rows) == summary["rows"]
    assert summary["last_time"] == (rows[-1, 0] if len(rows) else None)
    return summary, rows


def test_a_run_failing_mid_way_keeps_its_rows_and_leaves_no_older_result(ssp_dir, tmp_path):
    out, stem = tmp_path / "out", "EmffUnloading_maintenance"
    older = emff("run", ssp_dir / "EmffUnloading.ssp", "--stop-time", "10", "--quiet", "-o", out, cwd=tmp_path)
    assert older.returncode == EXIT_OK, older.stderr
    assert {p.name for p in out.iterdir()} == {f"{stem}.csv", f"{stem}.png", "summary.json"}
    failed = emff("run", ssp_dir / "EmffUnloading.ssp", *COLLISION, "--stop-time", "300", "--quiet", "-o", out,
                  "--force", cwd=tmp_path)
    assert failed.returncode == EXIT_ERROR, failed.stderr
    assert "Traceback" not in failed.stderr and "below min_distance" in failed.stderr
    assert "failed at t = 223.6 s; 23 rows (to t = 220 s) kept in out/EmffUnloading_maintenance.csv" in failed.stderr
    assert "(incomplete)" in failed.stdout
    assert {p.name for p in out.iterdir()} == {f"{stem}.csv", "summary.json"}   # the older PNG is gone
    summary, rows = kept(out, stem)
    assert "below min_distance" in summary["stopped"] and summary["stopped_at"] == pytest.approx(223.6)
    assert np.array_equal(rows[:, 0], np.arange(0.0, 221.0, 10.0))
    # the rows kept are the run's own: bitwise those of the same system run to 220 s without the failure
    whole = emff("run", ssp_dir / "EmffUnloading.ssp", "--stop-time", "220", "--no-plot", "--quiet",
                 "-o", tmp_path / "whole", cwd=tmp_path)
    assert whole.returncode == EXIT_OK, whole.stderr
    assert np.array_equal(rows_of(tmp_path / "whole" / f"{stem}.csv"), rows)


def test_an_allocator_stopping_on_failure_keeps_the_first_row(ssp_dir, tmp_path):
    results = tmp_path / "results"
    failed = emff("run", ssp_dir / "EmffProposed.ssp", "--stop-time", "20", "--set", "allocator.stop_on_failure=true",
                  "--set", "allocator.mu_max=1", "--quiet", "--results", results, cwd=tmp_path)
    assert failed.returncode == EXIT_ERROR and "Traceback" not in failed.stderr, failed.stderr
    assert "allocation failed" in failed.stderr and "1 row (to t = 0 s) kept in" in failed.stderr
    folder = (results / "latest").resolve()   # latest points to the newest run, incomplete as it is
    summary, rows = kept(folder, "EmffProposed_maintenance")
    assert len(rows) == 1 and "DipoleAllocator" in summary["stopped"]


def start(ssp: Path, folder: Path, *words) -> subprocess.Popen:
    return subprocess.Popen(command("run", ssp, *words, "-o", folder), cwd=folder.parent, env=environment(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_for_rows(partial: Path, rows: int, process: subprocess.Popen, timeout: float = 120.0) -> int:
    """Wait until ``partial`` holds at least ``rows`` whole data rows; their count."""
    end = time.monotonic() + timeout
    while time.monotonic() < end and process.poll() is None:
        if partial.exists():
            count = partial.read_bytes().count(b"\n") - 1
            if count >= rows:
                return count
        time.sleep(0.1)
    raise AssertionError(f"{partial} did not reach {rows} rows")


def finish(process: subprocess.Popen) -> tuple[int, str, str]:
    try:
        out, err = process.communicate(timeout=120)
    finally:
        if process.poll() is None:
            process.kill()
    return process.returncode, out, err


@pytest.mark.parametrize("signum, status, said", [(signal.SIGINT, EXIT_INTERRUPTED, "interrupted (SIGINT)"),
                                                  (signal.SIGTERM, EXIT_TERMINATED, "terminated (SIGTERM)")])
def test_a_signal_stops_the_run_between_steps_and_keeps_its_rows(ssp_dir, tmp_path, signum, status, said):
    folder, stem = tmp_path / "run", "EmffProposed_maintenance"
    process = start(ssp_dir / "EmffProposed.ssp", folder, *LONG)
    partial = folder / f"{stem}.csv{PARTIAL}"
    first = wait_for_rows(partial, 5, process)
    time.sleep(3.0)
    grown = partial.read_bytes()
    assert grown.endswith(b"\n") and grown.count(b"\n") - 1 > first   # the CSV grows on disk as the run goes
    process.send_signal(signum)
    code, out, err = finish(process)
    assert code == status, err
    assert "Traceback" not in err and "FATAL" not in err and "ERROR" not in err
    assert f"{said}: stopping after the current step" in err and f"{said} at t = " in err
    summary, rows = kept(folder, stem)
    assert summary["stopped"] == said and summary["rows"] >= grown.count(b"\n") - 1   # nothing written is lost
    assert rows[-1, 0] <= summary["stopped_at"] < rows[-1, 0] + 1.0
    assert np.array_equal(rows[:, 0], np.arange(len(rows)))
    assert f"{stem}.csv, summary.json (incomplete)" in out


def test_a_second_interrupt_aborts_inside_a_long_step_keeping_the_rows(ssp_dir, tmp_path):
    folder, stem = tmp_path / "run", "EmffProposed_maintenance"
    process = start(ssp_dir / "EmffProposed.ssp", folder, "--stop-time", "60", "--output-interval", "0.1",
                    "--no-plot", *SLOW_STEPS)
    wait_for_rows(folder / f"{stem}.csv{PARTIAL}", 1, process)
    process.send_signal(signal.SIGINT)
    time.sleep(0.5)
    if process.poll() is None:
        process.send_signal(signal.SIGINT)
    code, out, err = finish(process)
    assert code == EXIT_INTERRUPTED, err   # never a negative status (a crash)
    assert "Traceback" not in err and "FATAL" not in err
    summary, rows = kept(folder, stem)
    assert summary["stopped"].startswith("interrupted (SIGINT)") and len(rows) >= 1
    if "aborted inside a step" in summary["stopped"]:   # the usual case: a step takes a second or more
        assert "interrupted (SIGINT), then aborted inside a step at t = " in err


def test_paper_interrupted_keeps_the_run_under_way(ssp_dir, tmp_path):
    folder, stem = tmp_path / "paper", "EmffProposed_maintenance"
    process = subprocess.Popen(command("paper", "--scenario", "maintenance", "--orbits-scale", "0.2", "--ssp-dir",
                                       ssp_dir, "-o", folder), cwd=tmp_path, env=environment(),
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wait_for_rows(folder / f"{stem}.csv{PARTIAL}", 3, process)
    process.send_signal(signal.SIGINT)
    code, out, err = finish(process)
    assert code == EXIT_INTERRUPTED and "Traceback" not in err, err
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["complete"] is False and summary["stopped_in"] == "EmffProposed / maintenance"
    case = summary["cases"][-1]
    assert case["complete"] is False and len(rows_of(folder / case["csv"])) == case["rows"] >= 3
    assert not list(folder.glob("*.png")) and not list(folder.glob(f"*{PARTIAL}"))


class _Constant:
    """A probe of one variable, always 1.0 at t = 0 s."""
    names = ["x"]

    @staticmethod
    def clock() -> float:
        return 0.0

    def read(self) -> np.ndarray:
        return np.array([1.0])


def test_the_partial_csv_is_renamed_whenever_it_is_left(tmp_path):
    """:meth:`Recording.keep` renames ``<stem>.csv.partial`` to ``<stem>.csv`` whenever it is still
    there (here: an end cut short before its rename, as by a second signal), and is safe to call again."""
    csv = tmp_path / "run.csv"
    recording = Recording(_Constant(), csv)
    recording.sample()
    recording.complete, recording.reason = False, "interrupted (SIGINT)"   # ended, the rename not reached
    recording.close()
    assert not csv.exists() and csv.with_name(csv.name + PARTIAL).exists()
    recording.keep()
    recording.keep()
    assert csv.read_text() == '"time","x"\n0,1\n' and not csv.with_name(csv.name + PARTIAL).exists()
    done = Recording(_Constant(), tmp_path / "done.csv")
    done.close()
    done.keep()
    assert (tmp_path / "done.csv").exists()
    Recording(_Constant()).keep()   # no CSV: nothing to do


# (milliseconds between the two signals, the signal): each spacing hits another phase of the stop (the
# CSV's sync and rename, closing the FMUs, the summary, removing the extraction folder)
SECOND_SIGNALS = [(0, signal.SIGINT), (2, signal.SIGTERM), (5, signal.SIGINT), (10, signal.SIGTERM),
                  (15, signal.SIGINT), (20, signal.SIGTERM)]


def test_a_second_signal_soon_after_the_first_leaves_a_whole_result(ssp_dir, tmp_path):
    """Two signals 0-20 ms apart, whichever phase of the stop the second one hits: the exit status
    of the signal, no traceback, the rows in the CSV the message and summary.json name (no
    ``.partial`` left), summary.json whole, no extraction folder left in the temporary folder."""
    runs = []
    for spacing, signum in SECOND_SIGNALS:   # all at once: the start-up (the longest part) is shared
        folder, private = tmp_path / f"run{spacing}", tmp_path / f"tmp{spacing}"
        private.mkdir()
        env = {**environment(), "TMPDIR": str(private)}
        process = subprocess.Popen(command("run", ssp_dir / "EmffProposed.ssp", *LONG, "--quiet", "-o", folder),
                                   cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        runs.append((spacing, signum, folder, private, process))
    for spacing, signum, folder, _, process in runs:
        wait_for_rows(folder / f"EmffProposed_maintenance.csv{PARTIAL}", 3, process)
        process.send_signal(signum)
        time.sleep(spacing / 1000)
        process.send_signal(signum)
    for spacing, signum, folder, private, process in runs:
        code, out, err = finish(process)
        said = f"spacing {spacing} ms, {signum.name}: {err}"
        assert code == (EXIT_INTERRUPTED if signum == signal.SIGINT else EXIT_TERMINATED), said
        assert "Traceback" not in err and "Exception ignored" not in err, said
        named = re.findall(r"kept in (\S+\.csv);", err)
        summary = json.loads((folder / "summary.json").read_text())
        assert summary["complete"] is False and len(named) == 1, said
        assert tmp_path / named[0] == folder / summary["csv"] and (folder / summary["csv"]).is_file(), said
        assert not list(folder.glob(f"*{PARTIAL}")) and not list(folder.glob(".summary.json*")), said
        assert len(rows_of(folder / summary["csv"])) == summary["rows"], said
        assert not list(private.glob("emff_master_*")), said
