"""The command line as a user runs it (a subprocess, short runs): help on every option, unknown
names listed, a new folder per run, no silent overwrite, the summary table and the exit status, a
repeated FMU warning printed once with its count, short progress lines off a terminal."""
from __future__ import annotations

import io
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from cosim.observer import progress
from emff_system import cli
from emff_system.report import EXIT_FAILED, EXIT_OK, verdict
from emff_system.scenarios import scenarios

ROOT = Path(__file__).resolve().parents[1]
FAILING_ALLOCATOR = ["--set", "allocator.mu_max=1", "--set", "allocator.restarts=0"]   # no dipole fits 1 A·m²


def emff(*words, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    return subprocess.run([sys.executable, "-m", "emff_system", *map(str, words)], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=600)


def test_every_option_of_every_command_has_help(tmp_path):
    commands = next(a for a in cli.build_parser()._actions if a.dest == "command").choices
    assert {"run", "paper", "doctor"} <= set(commands)
    missing = [f"{name} {action.option_strings or action.dest}" for name, parser in commands.items()
               for action in parser._actions if not (action.help and action.help.strip())]
    assert not missing, missing
    shown = emff("run", "--help", cwd=tmp_path)
    assert shown.returncode == 0 and "--no-plot" in shown.stdout and "exit status:" in shown.stdout
    assert re.search(r"^\s*3\s+an acceptance check failed", shown.stdout, re.M)


def test_unknown_names_list_the_valid_ones(ssp_dir, tmp_path):
    wrong = emff("run", ssp_dir / "EmffProposed.ssp", "--scenario", "maintainance", cwd=tmp_path)
    assert wrong.returncode == 2 and all(name in wrong.stderr for name in scenarios())
    missing = emff("run", tmp_path / "EmffProposd.ssp", cwd=tmp_path)
    assert missing.returncode == 2 and "no such SSP file" in missing.stderr and "Traceback" not in missing.stderr
    assert all(p.name in missing.stderr for p in (ROOT / "ssp").glob("*.ssp")) or "holds no SSP" in missing.stderr
    parameter = emff("run", ssp_dir / "EmffProposed.ssp", "--stop-time", "1", "--set", "allocator.mu_maximum=1",
                     "-o", tmp_path / "never", cwd=tmp_path)
    assert parameter.returncode == 2 and "mu_max, tolerance" in parameter.stderr
    variable = emff("run", ssp_dir / "EmffProposed.ssp", "--stop-time", "1", "--record", "controller.torque",
                    "-o", tmp_path / "never", cwd=tmp_path)
    assert variable.returncode == 2 and "tau_cmd" in variable.stderr
    assert not (tmp_path / "never").exists()   # a folder made for a run that did not start is removed
    corrupt = tmp_path / "corrupt.ssp"
    corrupt.write_bytes(b"not a zip archive")
    error = emff("run", corrupt, "--stop-time", "1", cwd=tmp_path)
    assert error.returncode == 1 and error.stderr.strip().endswith("not a readable SSP archive (File is not a zip file)")
    usage = emff("run", "--step-size", "fast", cwd=tmp_path)
    assert usage.returncode == 2 and "neither a step in s nor 'ac'" in usage.stderr


def test_each_run_writes_a_new_folder_with_a_summary(ssp_dir, tmp_path):
    results = tmp_path / "results"
    runs = [emff("run", ssp_dir / "EmffProposed.ssp", "--stop-time", "20", "--results", results, cwd=tmp_path)
            for _ in range(2)]
    assert [run.returncode for run in runs] == [EXIT_OK, EXIT_OK], runs[0].stderr
    folders = sorted(p for p in results.iterdir() if p.name != "latest")
    assert len(folders) == 2 and all(re.fullmatch(r"EmffProposed_maintenance_\d{8}-\d{6}(-\d+)?", p.name)
                                     for p in folders)
    for folder, run in zip(folders, runs):
        assert {p.name for p in folder.iterdir()} == {"EmffProposed_maintenance.csv", "EmffProposed_maintenance.png",
                                                     "summary.json"}
        assert f"wrote {folder.relative_to(tmp_path)}" in run.stdout
    assert (results / "latest").resolve() == folders[1].resolve()
    out = runs[0].stdout
    for row, unit in (("position error", "mm"), ("|sigma|", "-"), ("wheel-share deviation", "% of max |L|"),
                      ("|L|, frame I", "N m s"), ("peak dipole", "A m^2"), ("allocator failures", "steps (of 200)"),
                      ("simulated time", "s"), ("wall time", "s")):
        assert re.search(rf"^{re.escape(row)}.*\s{re.escape(unit)}", out, re.M), (row, out)
    assert "acceptance not checked: the run simulated 0.00337 of the scenario's 2 orbits" in out
    summary = json.loads((folders[0] / "summary.json").read_text())
    assert summary["allocator_failures"] == 0 and summary["result"] == "not checked"
    assert summary["units"]["position_error_max"] == "m"
    progress = [line for line in runs[0].stderr.splitlines() if line.startswith("progress")]
    assert "\r" not in runs[0].stderr and progress and "100.0 %" in progress[-1] and "elapsed" in progress[-1]
    assert max(map(len, runs[0].stderr.splitlines())) < 200


def test_failed_allocation_exits_3_and_its_warning_is_counted_not_repeated(ssp_dir, tmp_path):
    out = tmp_path / "mine"
    failed = emff("run", ssp_dir / "EmffProposed.ssp", "--stop-time", "20", "--no-plot", *FAILING_ALLOCATOR,
                  "-o", out, cwd=tmp_path)
    assert failed.returncode == EXIT_FAILED, failed.stderr
    failures = json.loads((out / "summary.json").read_text())["allocator_failures"]
    assert failures > 100 and "result: FAIL" in failed.stdout
    warnings = [line for line in failed.stderr.splitlines() if "allocation failed" in line]
    assert len(warnings) == 2, warnings
    assert re.search(rf"repeated {failures - 1} more times \(last at t = 19.9 s\)", warnings[1])
    before = (out / "summary.json").read_text()
    refused = emff("run", ssp_dir / "EmffProposed.ssp", "--stop-time", "1", "-o", out, cwd=tmp_path)
    assert refused.returncode == 2 and "already holds results" in refused.stderr and "--force" in refused.stderr
    assert (out / "summary.json").read_text() == before
    forced = emff("run", ssp_dir / "EmffProposed.ssp", "--stop-time", "1", "--quiet", "-o", out, "--force",
                  cwd=tmp_path)
    assert forced.returncode == EXIT_OK, forced.stderr
    assert json.loads((out / "summary.json").read_text())["allocator_failures"] == 0


def test_paper_checks_nothing_for_short_runs(ssp_dir, tmp_path):
    done = emff("paper", "--scenario", "reconfiguration", "--orbits-scale", "0.001", "--ssp-dir", ssp_dir,
                "--quiet", "-o", tmp_path / "paper", cwd=tmp_path)
    assert done.returncode == EXIT_OK, done.stderr
    assert re.search(r"^reconfiguration: acceptance not checked: the run simulated 0\.00\d+ of the scenario's 2 orbits$",
                     done.stdout, re.M), done.stdout
    summary = json.loads((tmp_path / "paper" / "summary.json").read_text())
    assert summary["scenarios"]["reconfiguration"]["result"] == "not checked"
    assert [case["system"] for case in summary["cases"]] == ["EmffProposed"]


def test_paper_sets_a_parameter_in_every_run_whose_system_has_the_component(ssp_dir, tmp_path):
    done = emff("paper", "--scenario", "reconfiguration", "--orbits-scale", "0.0002", "--em-model", "1",
                "--set", "allocator.ac_phase=1", "--ssp-dir", ssp_dir, "--quiet", "-o", tmp_path / "paper",
                cwd=tmp_path)
    assert done.returncode == EXIT_OK, done.stderr
    bad = emff("paper", "--scenario", "reconfiguration", "--set", "unloader.k_dc=0.1", "--ssp-dir", ssp_dir,
               "--quiet", "-o", tmp_path / "bad", cwd=tmp_path)
    assert bad.returncode == 2 and "--set: no system of these cases has the component(s) unloader" in bad.stderr
    wrong = emff("paper", "--scenario", "reconfiguration", "--orbits-scale", "0.0002", "--set", "allocator.ac_phase=7",
                 "--ssp-dir", ssp_dir, "--quiet", "-o", tmp_path / "wrong", cwd=tmp_path)
    assert wrong.returncode != EXIT_OK and "ac_phase = 7 must be 0 (as solved) or 1" in wrong.stderr


def test_a_failed_acceptance_check_of_a_full_length_run_fails():
    case = scenarios()["reconfiguration"]
    summary = {"position_error_final": 2e-3, "sigma_final": 1e-5, "wheel_spread_final": 1e-3, "allocator_failures": 0}
    full = verdict(case, {"EmffProposed": {"summary": summary}}, case.stop_time, 0.1)
    assert full.status == EXIT_FAILED and [ok for _, ok, _ in full.checks] == [False, True, True]
    assert any(line.startswith("FAIL  reconfiguration: final position error") for line in full.lines())
    short = verdict(case, {"EmffProposed": {"summary": summary}}, case.stop_time / 2, 0.1)
    assert short.status == EXIT_OK and not short.checks and "1 of the scenario's 2 orbits" in short.not_checked


@pytest.mark.parametrize("tty", [True, False])
def test_progress_shows_the_time_left_and_plain_lines_off_a_terminal(monkeypatch, tty):
    """One simulated second per wall second, 100 s: on a terminal one line redrawn in place with
    the estimate; elsewhere a line per 10 %."""
    wall = iter(range(10_000))
    monkeypatch.setattr(progress.time, "perf_counter", lambda: float(next(wall)))
    out = io.StringIO()
    bar = progress.Progress(out, tty=tty)
    bar.begin(0.0, 100.0)
    for t in range(1, 101):
        bar.update(float(t))
    bar.end(100.0)
    text = out.getvalue()
    assert " 50.0 %  t = 50.0 of 100.0 s  elapsed 0:50  ETA 0:50" in text
    if tty:
        assert text.count("\n") == 1 and text.count("\r") > 50 and "[###############               ]" in text
    else:
        lines = text.splitlines()
        assert "\r" not in text and len(lines) == 10 and lines[-1].endswith("elapsed 1:40  done")
