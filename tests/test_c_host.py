"""Non-Python host: a small C program (tests/c_host/fmu_host.c: dlopen + the FMI 2.0 co-simulation
calls) runs the plant FMU and a whole-system FMU with no LD_PRELOAD and no environment set-up, and
its outputs equal FMPy's run of the same FMU."""
import shutil
import subprocess
from pathlib import Path

import fmpy
import pytest
from fmpy import extract, read_model_description, simulate_fmu

HOST_SOURCE = Path(__file__).parent / "c_host" / "fmu_host.c"


def compile_host(folder: Path) -> Path:
    """tests/c_host/fmu_host.c compiled into ``folder``."""
    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        pytest.fail("the C-host test needs a C compiler (cc)")
    binary = folder / "fmu_host"
    headers = Path(fmpy.__file__).parent / "c-code"
    subprocess.run([compiler, f"-I{headers}", str(HOST_SOURCE), "-o", str(binary), "-ldl"], check=True)
    return binary


@pytest.fixture(scope="module")
def host(tmp_path_factory):
    return compile_host(tmp_path_factory.mktemp("c_host"))


def start_in_c(host, fmu, step, steps, names, env):
    """Run the FMU with the C host in the environment ``env`` (no other variables); the finished
    process (stdout "vr value" lines, stderr the log)."""
    md = read_model_description(str(fmu))
    vrs = {v.name: v.valueReference for v in md.modelVariables}
    folder = Path(extract(str(fmu)))
    binary = folder / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
    try:
        return subprocess.run([str(host), str(binary), (folder / "resources").as_uri(), md.guid, repr(step),
                               str(steps)] + [str(vrs[n]) for n in names], capture_output=True, text=True,
                              timeout=600, env=env)
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def run_in_c(host, fmu, step, steps, names, env=None):
    """The outputs ``names`` after ``steps`` steps of ``step`` s in the C host, exact (%.17g)."""
    done = start_in_c(host, fmu, step, steps, names, env or {"PATH": "/usr/bin:/bin"})
    assert done.returncode == 0, done.stderr
    vrs = {v.name: v.valueReference for v in read_model_description(str(fmu)).modelVariables}
    values = dict(line.split() for line in done.stdout.splitlines())
    return {n: float(values[str(vrs[n])]) for n in names}


@pytest.mark.parametrize("fmu_name, step, steps, names", [
    ("OrbitPlant.fmu", 1.0, 20, ["r[2,1]", "v[3,2]", "sigma[1,1]", "L[3]"]),
    ("Maintenance.fmu", 1.0, 5, ["r[2,1]", "h[1,3]", "L[3]", "residual"]),
])
def test_c_host_matches_fmpy(host, fmu_dir, fmu_name, step, steps, names):
    fmu = fmu_dir / fmu_name
    in_c = run_in_c(host, fmu, step, steps, names)
    reference = simulate_fmu(str(fmu), stop_time=step * steps, step_size=step, output_interval=step, output=names)
    for name in names:
        assert in_c[name] == pytest.approx(float(reference[name][-1]), rel=1e-12, abs=1e-15), name
