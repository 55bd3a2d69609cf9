"""Self-describing FMUs and their first run.

Validated: every built FMU (``fmu_dir``) holds ``documentation/index.html``, standalone HTML whose
variable table is that of its own model description and which states its runtime requirements and a
command that runs it; the model descriptions name EMFF-FMI and its version as the generating tool,
the scenario FMUs' description is their scenario's title, ``needsExecutionTool`` is false; a
component FMU built for 3 satellites documents 3 satellites; and after build.py a new process runs
an FMU through FMPy, a scenario FMU and the master's command line without compiling a kernel.
"""
from __future__ import annotations

import re
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description

import build
from emff_system import docs
from emff_system.variable_rows import variable_rows

ROOT = Path(__file__).resolve().parents[1]
INDEX = "documentation/index.html"
COMPILING = "emff: compiling"


def documentation(fmu: Path) -> str:
    with zipfile.ZipFile(fmu) as archive:
        return archive.read(INDEX).decode("utf-8")


def test_every_fmu_documents_its_own_variables_and_runtime(fmu_dir):
    fmus = sorted(fmu_dir.glob("*.fmu"))
    assert len(fmus) == 10
    for fmu in fmus:
        md = read_model_description(str(fmu))
        page = documentation(fmu)
        assert page.count(docs.html_table(variable_rows(md))) == 1, fmu.name
        assert "also has" not in page, fmu.name   # the other scenario FMUs' tables are not this one's
        assert "<h2>Runtime requirements</h2>" in page and f"CPython {sys.version_info.major}.{sys.version_info.minor}" in page
        assert "docs/runtime.md" in page and f"fmpy simulate {md.modelName}.fmu" in page
        with zipfile.ZipFile(fmu) as archive:
            if docs.REQUIREMENTS in archive.namelist():
                pins = [line for line in archive.read(docs.REQUIREMENTS).decode().splitlines()
                        if line.strip() and not line.startswith("#")]
                assert all(f"<code>{pin}</code>" in page for pin in pins), fmu.name
        assert not re.search(r"<script|<link|<img|src=", page), f"{fmu.name}: the documentation needs other files"
        assert "](" not in page and not re.search(r'href="(?![a-z]+:|#)', page), fmu.name   # no links to files


def test_model_descriptions_say_what_made_them(fmu_dir):
    from pythonfmu import __version__ as pythonfmu_version

    titles = {c.name: dict(c.config)["title"] for c in build.scenario_components(fmu_dir / "ssp")}
    for fmu in sorted(fmu_dir.glob("*.fmu")):
        md = read_model_description(str(fmu))
        assert md.generationTool == f"EMFF-FMI {build.project_version()} (pythonfmu {pythonfmu_version})"
        assert md.version == build.project_version() == "0.1.0"
        assert md.coSimulation.needsExecutionTool is False
        assert md.author
        assert md.description == titles.get(md.modelName, md.description) and len(md.description) > 20
    assert len(titles) == 5 and len(set(titles.values())) == 5


def test_documentation_follows_the_number_of_satellites(tmp_path):
    assert build.main(["--satellites", "3", "--only", "OrbitPlant", "--dest", str(tmp_path)]) == 0
    page = documentation(tmp_path / "OrbitPlant.fmu")
    assert "<td>r[j,k]</td><td>3×3</td>" in page and "5×3" not in page


def run(command: list[str], cwd: Path) -> subprocess.CompletedProcess:
    result = subprocess.run(command, cwd=cwd, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout + result.stderr
    return result


def test_after_the_build_a_new_process_compiles_nothing(fmu_dir, tmp_path):
    """The fixture ran build.py, which filled the kernel cache (the environment's, as a user's)."""
    fmpy = [sys.executable, "-m", "fmpy.cli", "simulate"]
    runs = [fmpy + [str(fmu_dir / "OrbitPlant.fmu"), "--stop-time", "1", "--output-file", str(tmp_path / "p.csv")],
            fmpy + [str(fmu_dir / "Maintenance.fmu"), "--stop-time", "1", "--output-interval", "1",
                    "--output-file", str(tmp_path / "m.csv")],
            [sys.executable, "-m", "emff_system", "run", str(fmu_dir / "ssp" / "EmffProposed.ssp"), "--stop-time", "1",
             "--results", str(tmp_path), "--no-plot", "--quiet"]]
    for command in runs:
        assert COMPILING not in run(command, tmp_path).stderr, command


@pytest.mark.parametrize("model", ["OrbitPlant", "Unloading"])
def test_the_documented_command_runs(fmu_dir, tmp_path, model):
    command = re.search(r"<pre><code>(fmpy simulate [^<]+)</code></pre>", documentation(fmu_dir / f"{model}.fmu"))[1]
    words = command.split()
    words[words.index(f"{model}.fmu")] = str(fmu_dir / f"{model}.fmu")
    run([sys.executable, "-m", "fmpy.cli"] + words[1:], tmp_path)
    assert (tmp_path / f"{model}.csv").read_text().count("\n") == 62   # header, t = 0 … 60 s
