"""Integration tier: FMUs of different builds of the project in one process (lifecycle).

Each build ships its sources in a package named after their digest (build.py: ``namespace``), so
two versions of the OrbitPlant FMU loaded by one Python host run their own code. The variant here
differs in one physical constant (R_E + 1 km, so a different mean motion and gravity gradient).
"""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]

RUN = """
import json, sys
from fmpy import simulate_fmu
out = {}
for key, path in json.loads(sys.argv[1]):
    result = simulate_fmu(path, stop_time=200.0, step_size=0.1, output_interval=100.0)
    out.setdefault(key, []).append([float(x) for x in result["r[2,1]"]] + [float(x) for x in result["r[2,3]"]])
    out["modules"] = sorted(m for m in sys.modules if m.startswith("emff_"))
print(json.dumps(out))
"""


def run_in_one_process(fmus: list[tuple[str, Path]]) -> dict:
    done = subprocess.run([sys.executable, "-c", RUN, json.dumps([(k, str(p)) for k, p in fmus])],
                          capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def namespace_of(fmu: Path) -> str:
    with zipfile.ZipFile(fmu) as z:
        return z.read("resources/slavemodule.txt").decode().split("_orbit_plant_fmu")[0]


@pytest.fixture(scope="module")
def variant_plant(fmu_dir, tmp_path_factory) -> Path:
    """OrbitPlant.fmu built from a copy of the project with R_E one kilometre larger."""
    tree = tmp_path_factory.mktemp("variant")
    for name in ("build.py", "pyproject.toml"):   # the build reads the version from pyproject.toml
        shutil.copy2(ROOT / name, tree)
    shutil.copytree(ROOT / "docs", tree / "docs")   # the FMUs' documentation
    shutil.copytree(ROOT / "src", tree / "src", ignore=shutil.ignore_patterns("__pycache__"))
    env = tree / "src" / "orbit_plant" / "environment.py"
    text = env.read_text()
    assert "R_EARTH = 6378.137e3" in text
    env.write_text(text.replace("R_EARTH = 6378.137e3", "R_EARTH = 6379.137e3"))
    dest = tree / "fmus"
    done = subprocess.run([sys.executable, str(tree / "build.py"), "--only", "OrbitPlant", "--dest", str(dest)],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    return dest / "OrbitPlant.fmu"


def test_two_versions_in_one_process_run_their_own_code(fmu_dir, variant_plant):
    current = fmu_dir / "OrbitPlant.fmu"
    assert namespace_of(current) != namespace_of(variant_plant)
    both = run_in_one_process([("current", current), ("variant", variant_plant), ("current", current)])
    alone = run_in_one_process([("variant", variant_plant)])
    first, again = (np.array(x) for x in both["current"])
    variant = np.array(both["variant"][0])
    np.testing.assert_array_equal(first, again)                      # the first version is untouched
    np.testing.assert_array_equal(variant, np.array(alone["variant"][0]))   # the second runs its own code
    assert np.abs(variant - first).max() > 1e-9                       # and the two really differ
    assert set(both["modules"]) >= {namespace_of(current) + "_orbit_plant_fmu",
                                    namespace_of(variant_plant) + "_orbit_plant_fmu"}


def test_fmus_of_one_build_share_their_package_after_extractions_are_removed(fmu_dir):
    """FMPy removes each FMU's extraction after simulate_fmu; the next FMU of the same build
    still finds the packages it ships (namespace packages follow sys.path)."""
    fmus = [("plant", fmu_dir / "OrbitPlant.fmu"), ("system", fmu_dir / "Maintenance.fmu")]
    out = run_in_one_process(fmus)
    assert len(out["plant"]) == 1 and len(out["system"]) == 1
    np.testing.assert_allclose(out["system"][0][0], out["plant"][0][0])   # same start r[2,1]
