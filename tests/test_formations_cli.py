"""Formations of any size as a user builds and runs them (system tier, short runs): build.py
--satellites 3 writes the SSPs and scenario FMUs of a generated formation, `run` and `campaign` fly
them, and the summary measures against the targets in effect (``--set controller.r_d``)."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.dataset as ds
import pytest
from fmpy import read_model_description

import build
from emff_system.archives import formation_of
from emff_system.scenarios import FormationSpec
from orbit_plant.formation_generators import formation_positions

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent


def emff(*words, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    return subprocess.run([sys.executable, "-m", "emff_system", *map(str, words)], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def three(tmp_path_factory) -> Path:
    """FMUs, SSPs (``ssp/``) and scenario FMUs for 3 satellites on the default formation (a ring)."""
    dest = tmp_path_factory.mktemp("three")
    assert build.main(["--satellites", "3", "--dest", str(dest), "--ssp-dest", str(dest / "ssp")]) == 0
    return dest


@pytest.mark.parametrize("words, message", [
    (["--satellites", "6", "--formation", "paper"], "the paper's formation has 5 satellites, not 6"),
    (["--spacing", "8"], "--spacing and --seed need --formation ring"),
    (["--satellites", "4", "--formation", "lattice", "--seed", "2"], "--seed is the cloud's"),
    (["--satellites", "4", "--formation", "cloud", "--spacing", "0"], "spacing = 0.0 m must be finite and positive"),
])
def test_build_refuses_what_no_generator_can_make_before_it_starts(words, message, capsys, tmp_path):
    with pytest.raises(SystemExit) as stopped:
        build.main(words + ["--dest", str(tmp_path / "never"), "--ssp-dest", str(tmp_path / "never")])
    assert stopped.value.code == 2 and message in capsys.readouterr().err
    assert not (tmp_path / "never").exists()


def test_build_writes_the_ssps_and_scenario_fmus_of_a_generated_formation(three):
    assert sorted(p.name for p in (three / "ssp").glob("*.ssp")) == ["EmffConventional.ssp", "EmffProposed.ssp"]
    scenario_fmus = {"Maintenance", "Reconfiguration", "MaintenanceConventional"}
    assert scenario_fmus <= {p.stem for p in three.glob("*.fmu")}
    assert not (three / "Unloading.fmu").exists() and not (three / "UnloadingOff.fmu").exists()
    assert formation_of(three / "ssp" / "EmffProposed.ssp") == FormationSpec("ring", 3, rw_count=3)
    names = {v.name for v in read_model_description(str(three / "Maintenance.fmu")).modelVariables}
    assert "r[3,3]" in names and "r[4,1]" not in names


def test_run_flies_both_scenarios_and_refuses_the_papers_alone(three, tmp_path):
    ssp = three / "ssp" / "EmffProposed.ssp"
    for scenario in ("maintenance", "reconfiguration"):
        done = emff("run", ssp, "--scenario", scenario, "--stop-time", "3", "--output-interval", "1", "--no-plot",
                    "-o", tmp_path / scenario, cwd=tmp_path)
        assert done.returncode == 0, done.stderr
        assert "3 satellites, ring, 10 m spacing" in done.stdout
        summary = json.loads((tmp_path / scenario / "summary.json").read_text())
        assert summary["allocator_failures"] == 0 and summary["stop_time"] == pytest.approx(3.0)
        assert summary["position_error_max"] < (1e-6 if scenario == "maintenance" else 6e-3)
    unloading = emff("run", ssp, "--scenario", "unloading", "--stop-time", "1", cwd=tmp_path)
    assert unloading.returncode == 2 and "has no scenario 'unloading'; its scenarios: maintenance, reconfiguration" \
        in unloading.stderr


def test_the_summary_measures_against_the_targets_and_start_set(three, tmp_path):
    """At t = 0 the satellites sit at the scenario's targets but r_d[2,1] and r_d[3,1] are 1 cm off
    them (centre of mass kept): the summary's largest position error is that centimetre; a start
    2 cm off the targets (r0[1,2], r0[2,2]) is that."""
    r_d = formation_positions("ring", 3)
    done = emff("run", three / "ssp" / "EmffProposed.ssp", "--stop-time", "1", "--no-plot", "--quiet",
                "--set", f"controller.r_d[2,1]={float(r_d[1, 0]) + 0.01!r}",
                "--set", f"controller.r_d[3,1]={float(r_d[2, 0]) - 0.01!r}", "-o", tmp_path / "moved", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    summary = json.loads((tmp_path / "moved" / "summary.json").read_text())
    assert summary["position_error_max"] == pytest.approx(0.01, rel=1e-6)
    started = emff("run", three / "ssp" / "EmffProposed.ssp", "--stop-time", "1", "--no-plot", "--quiet",
                   "--set", f"plant.r0[1,2]={float(r_d[0, 1]) + 0.02!r}",
                   "--set", f"plant.r0[2,2]={float(r_d[1, 1]) - 0.02!r}", "-o", tmp_path / "started", cwd=tmp_path)
    assert started.returncode == 0, started.stderr
    assert json.loads((tmp_path / "started" / "summary.json").read_text())["position_error_max"] == \
        pytest.approx(0.02, rel=1e-6)


def test_a_campaign_on_a_generated_formation_with_targets_set(three, tmp_path):
    r_d = formation_positions("ring", 3)
    out = tmp_path / "c3"
    done = subprocess.run([sys.executable, "-m", "emff_system", "campaign", "--ssp", three / "ssp" / "EmffProposed.ssp",
                           "--samples", "2", "--stop-time", "2", "--position-spread", "0.001", "--workers", "1",
                           "--set", f"controller.r_d[3,3]={float(r_d[2, 2]) + 0.05!r}",
                           "--set", f"controller.r_d[2,3]={float(r_d[1, 2]) - 0.05!r}", "--quiet", "--out", out],
                          cwd=tmp_path, env={**os.environ, "PYTHONPATH": str(ROOT / "src")}, capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    table = ds.dataset(out / "rows").to_table().to_pylist()
    assert len(table) == 2 and all(row["status"] == "ok" for row in table)
    # the start is drawn about the targets set (their centre of mass kept): within 1 mm (2 mm once
    # re-centred) of r_d[3,3] + 5 cm, and the errors are measured against them
    assert all(abs(row["plant.r0[3,3]"] - (r_d[2, 2] + 0.05)) <= 2e-3 for row in table)
    assert all(0.0 < row["position_error_max"] <= 2e-3 for row in table)


def test_fmpy_simulates_a_scenario_fmu_of_three_satellites(three, tmp_path):
    out = tmp_path / "m3.csv"
    done = subprocess.run([str(BIN / "fmpy"), "simulate", str(three / "Maintenance.fmu"), "--stop-time", "2",
                           "--output-interval", "1", "--output-file", str(out)], capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, done.stderr
    lines = out.read_text().splitlines()
    assert len(lines) == 4 and '"r[3,3]"' in lines[0] and '"r[4,1]"' not in lines[0]   # t = 0, 1, 2 s
    assert np.isfinite(np.array(lines[-1].split(","), dtype=float)).all()
