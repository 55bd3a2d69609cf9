"""Relocation (docs/runtime.md): FMUs built in a throwaway venv, copied elsewhere, run after that venv
is deleted from a fresh venv holding only fmpy and the FMU's requirements.txt, in FMPy, the C host
(tests/c_host/fmu_host.c) and the ecos CLI, with the build environment's outputs bitwise; a host
started with PYTHONHOME for another Python; the one missing-runtime message; doctor's verdicts."""
import json
import os
import shutil
import subprocess
import sys
import zipfile
from importlib import metadata
from pathlib import Path
from types import SimpleNamespace

import pytest

import build
from ecos_tools import ecos_of, moving, simulate, tbb_problem
from emff_system import cli
from test_c_host import compile_host, run_in_c, start_in_c

RUNS = {   # FMU: (communication step in s, steps, outputs compared)
    "OrbitPlant.fmu": (1.0, 20, ["r[2,1]", "v[3,2]", "sigma[1,1]", "L[3]"]),
    "Maintenance.fmu": (1.0, 5, ["r[2,1]", "h[1,3]", "L[3]", "residual"]),
}
ECOS_RUNS = {"OrbitPlant.fmu": (1.0, 20), "Maintenance.fmu": (0.1, 10)}   # ecos 0.7.2 dies of SIGFPE
# running Maintenance.fmu at 1 s steps (at 228bc55 too)
FMPY_RUN = """import json, sys
from fmpy import simulate_fmu
fmu, step, steps, names = sys.argv[1], float(sys.argv[2]), int(sys.argv[3]), sys.argv[4:]
result = simulate_fmu(fmu, stop_time=step * steps, step_size=step, output_interval=step, output=names)
print(json.dumps({n: float(result[n][-1]).hex() for n in names}))
"""
MESSAGE = "No suitable Python runtime for this FMU"


def run(command, **kwargs):
    done = subprocess.run([str(c) for c in command], capture_output=True, text=True, timeout=900, **kwargs)
    assert done.returncode == 0, f"{command}: {done.stdout[-2000:]}\n{done.stderr[-2000:]}"
    return done


def venv(path: Path, *requirements: str) -> Path:
    """A fresh venv at ``path`` with the pip arguments ``requirements`` installed; its python."""
    run([sys.executable, "-m", "venv", path])
    if requirements:
        run([path / "bin" / "python", "-m", "pip", "install", "--quiet", "--disable-pip-version-check",
             *requirements])
    return path / "bin" / "python"


def clean_env(path: str = "/usr/bin:/bin", **extra) -> dict:
    return {"PATH": path, "HOME": os.environ.get("HOME", "/root"), **extra}


def run_fmpy(python, fmu, env):
    step, steps, names = RUNS[fmu.name]
    done = run([python, "-c", FMPY_RUN, fmu, step, steps, *names], env=env)
    return json.loads(done.stdout.splitlines()[-1])


def run_ecos(ecos, fmu, folder: Path, env) -> dict:
    """The columns of the CSV ecos writes for the FMU's run (in ``folder``), as written; fails if
    the first compared output reads 0 (ecos exits 0 with zeros when an FMU fails to instantiate)."""
    (step, steps), names = ECOS_RUNS[fmu.name], RUNS[fmu.name][2]
    columns = simulate(ecos, fmu, folder, step * steps, step, env=env)
    moving(columns, names[0], fmu.name)
    return columns


@pytest.fixture(scope="module")
def relocated(tmp_path_factory):
    """Build in a throwaway venv (the project's pinned runtime packages), record every host's
    outputs there, move the FMUs, delete the venv and make a fresh one from the FMU's
    requirements.txt."""
    tmp = tmp_path_factory.mktemp("relocation")
    host = compile_host(tmp)
    ecos_skip = tbb_problem()
    pins = tmp / "build-requirements.txt"
    pins.write_text(build.requirements(needs_fmpy=True))
    built, moved = tmp / "built", tmp / "moved"
    build_only = f"markdown=={metadata.version('markdown')}"   # the FMUs' documentation, at build time only
    build_python = venv(tmp / "build-venv", "-r", pins, build_only, *(() if ecos_skip else ("ecospy",)))
    run([build_python, build.ROOT / "build.py", "--dest", built, "--ssp-dest", built / "ssp"], env=clean_env())
    reference = {}
    for name in RUNS:
        fmu = built / name
        reference[name] = {"fmpy": run_fmpy(build_python, fmu, clean_env()),
                           "c": run_in_c(host, fmu, *RUNS[name], env=clean_env())}
        if not ecos_skip:
            reference[name]["ecos"] = run_ecos(ecos_of(build_python), fmu, tmp / "ecos-build" / name, clean_env())
    shutil.copytree(built, moved)
    shutil.rmtree(built)
    shutil.rmtree(tmp / "build-venv")
    requirements = tmp / "requirements.txt"
    requirements.write_bytes(zipfile.ZipFile(moved / "Maintenance.fmu").read("resources/requirements.txt"))
    python = venv(tmp / "fresh-venv", "fmpy", "-r", requirements, *(() if ecos_skip else ("ecospy",)))
    return SimpleNamespace(tmp=tmp, host=host, fmus=moved, python=python, reference=reference,
                           ecos_skip=ecos_skip, path=f"{python.parent}:/usr/bin:/bin")


@pytest.mark.parametrize("name", RUNS)
def test_fmpy_after_relocation(relocated, name):
    assert run_fmpy(relocated.python, relocated.fmus / name, clean_env()) == relocated.reference[name]["fmpy"]


@pytest.mark.parametrize("name", RUNS)
def test_c_host_after_relocation(relocated, name):
    fmu = relocated.fmus / name
    assert run_in_c(relocated.host, fmu, *RUNS[name], env=clean_env(relocated.path)) == \
        relocated.reference[name]["c"]


@pytest.mark.parametrize("name", RUNS)
def test_ecos_after_relocation(relocated, name):
    if relocated.ecos_skip:
        pytest.skip(relocated.ecos_skip)
    ecos = ecos_of(relocated.python)
    columns = run_ecos(ecos, relocated.fmus / name, relocated.tmp / "ecos-moved" / name, clean_env(relocated.path))
    assert columns == relocated.reference[name]["ecos"]


@pytest.mark.parametrize("home", ["/nonexistent", "/usr"])
def test_host_with_pythonhome_of_another_python(relocated, home):
    """The host's PYTHONHOME/PYTHONPATH are neither read nor changed: same outputs, no abort."""
    env = clean_env(relocated.path, PYTHONHOME=home, PYTHONPATH=home)
    assert run_in_c(relocated.host, relocated.fmus / "OrbitPlant.fmu", *RUNS["OrbitPlant.fmu"], env=env) == \
        relocated.reference["OrbitPlant.fmu"]["c"]


@pytest.fixture(scope="module")
def bare_python(relocated):
    """A Python of the right version without the FMU's packages."""
    return venv(relocated.tmp / "bare-venv")


def failed_instantiation(relocated, env):
    done = start_in_c(relocated.host, relocated.fmus / "OrbitPlant.fmu", *RUNS["OrbitPlant.fmu"], env=env)
    assert done.returncode == 3, done.stderr     # fmu_host: fmi2Instantiate returned NULL
    messages = [line for line in done.stderr.splitlines() if MESSAGE in line]
    assert len(messages) == 1, done.stderr
    assert messages[0].startswith("[3] c_host: ")   # status fmi2Error, to the host's logger
    return messages[0]


def test_missing_runtime_message_emff_fmi_python(relocated, bare_python):
    message = failed_instantiation(relocated, clean_env(relocated.path, EMFF_FMI_PYTHON=str(bare_python)))
    assert f"1. EMFF_FMI_PYTHON={bare_python} (when set, the only Python tried): numpy missing" in message
    assert "2. " not in message
    assert "/resources/requirements.txt. Tried: " in message
    assert "Fix: pip install -r requirements.txt (the FMU's resources/requirements.txt) into a Python with a " \
        "shared libpython of that version, then set EMFF_FMI_PYTHON" in message


def test_missing_runtime_message_lists_every_candidate(relocated, bare_python):
    message = failed_instantiation(relocated, clean_env(f"{bare_python.parent}:/usr/bin:/bin"))
    for part in ("1. EMFF_FMI_PYTHON: not set", "2. the host process: runs no Python",
                 "3. the build environment's Python ", "/build-venv/bin/python: not found",
                 "4. python3 on PATH: numpy missing (needs numpy=="):
        assert part in message


def test_host_python_without_the_packages(relocated):
    """A Python host (FMPy) whose interpreter does not fit gets the message through its logger."""
    fmu = relocated.tmp / "needs-other-numpy" / "OrbitPlant.fmu"
    fmu.parent.mkdir()
    with zipfile.ZipFile(relocated.fmus / "OrbitPlant.fmu") as src, zipfile.ZipFile(fmu, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "resources/requirements.txt":
                data = b"".join(b"numpy==0.1.0\n" if line.startswith(b"numpy==") else line
                                for line in data.splitlines(keepends=True))
            dst.writestr(item, data)
    script = ("import sys\nfrom fmpy import simulate_fmu\n"
              "def logger(*args):\n    print('LOG', *args, flush=True)\n"
              "try:\n    simulate_fmu(sys.argv[1], stop_time=1.0, step_size=1.0, logger=logger)\n"
              "except Exception as exc:\n    print('FAILED', exc)\n")
    done = subprocess.run([str(relocated.python), "-c", script, str(fmu)], capture_output=True, text=True,
                          timeout=300, env=clean_env(relocated.path))
    assert "FAILED" in done.stdout, done.stdout + done.stderr
    messages = [line for line in done.stdout.splitlines() if MESSAGE in line]
    assert len(messages) == 1, done.stdout
    assert "the Python running in the host process" in messages[0]
    assert "numpy 2." in messages[0] and "needs 0.1.x" in messages[0]
    assert "into the Python this host runs." in messages[0]


def test_doctor_finds_python3_on_path(relocated, monkeypatch, capsys):
    monkeypatch.setenv("PATH", relocated.path)
    monkeypatch.delenv("EMFF_FMI_PYTHON", raising=False)
    assert cli.main(["doctor", str(relocated.fmus / "Maintenance.fmu")]) == 0
    out = capsys.readouterr().out
    assert "/build-venv/bin/python: not found" in out
    assert "2. python3 on PATH: ok (used)" in out
    assert "fmpy==" in out.splitlines()[0]


def test_doctor_says_what_to_install(relocated, bare_python):
    """Run from a Python without the packages, EMFF_FMI_PYTHON at another such: exit 1 and the fix."""
    script = f"import sys\nsys.path.insert(0, {str(build.SRC)!r})\nfrom fmi_adapter.runtime import doctor\n" \
             "sys.exit(doctor(sys.argv[1]))\n"
    done = subprocess.run([str(bare_python), "-c", script, str(relocated.fmus / "OrbitPlant.fmu")],
                          capture_output=True, text=True, timeout=300,
                          env=clean_env(relocated.path, EMFF_FMI_PYTHON=str(bare_python)))
    assert done.returncode == 1, done.stdout + done.stderr
    assert f"1. EMFF_FMI_PYTHON={bare_python} (when set, the only one tried): numpy missing" in done.stdout
    assert "not runnable here. Fix: pip install -r requirements.txt" in done.stdout
