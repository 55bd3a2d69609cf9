"""Integration tier: the SSP in another master, OSP libcosim.

libcosim loads ``EmffProposed.ssp`` as built and steps Jacobi-style; our master's Jacobi option
must agree with it. At 0.02 s, where Jacobi stepping is stable: at 0.1 s it adds a step of delay per
link which, with the paper's gains, makes the loop unstable (why our master and the scenario FMUs
step Gauss-Seidel), so rounding-level differences between the two masters grow (measured: 1e-4
relative in v after 20 s of the reconfiguration start).
"""
from __future__ import annotations

import json
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from cosim.algorithm.master import Master
from emff_system.scenarios import DEFAULT_SCENARIO
from modelbase.names import base_name
from orbit_plant.formation import paper_targets

HERE = Path(__file__).resolve().parent
STOP = 20.0
STEP = 0.02   # Jacobi is unstable at 0.1 s with the paper's gains (rounding-level differences grow)
# relative to each state's magnitude; the reconfiguration transient amplifies rounding differences
# (measured after 20 s at 0.02 s: maintenance ≤ 9e-13; reconfiguration ω 3.0e-6, σ 1.0e-6, v 4.6e-7)
TOLERANCE = {DEFAULT_SCENARIO: 1e-9, "reconfiguration": 1e-5}


def bound_to(ssp: Path, scenario: str, dest: Path) -> Path:
    """A copy of ``ssp`` whose components' ParameterBindings point at ``scenario``'s .ssv files."""
    with zipfile.ZipFile(ssp) as src, zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "SystemStructure.ssd":
                data = data.replace(f"resources/{DEFAULT_SCENARIO}/".encode(), f"resources/{scenario}/".encode())
            dst.writestr(item, data)
    return dest


@pytest.mark.parametrize("scenario", [DEFAULT_SCENARIO, "reconfiguration"])
def test_libcosim_runs_the_ssp_like_our_jacobi_master(ssp_dir, tmp_path, scenario):
    """The SSP as built (maintenance bound, which equals the FMUs' defaults), and a copy bound to
    the reconfiguration parameter sets (wheels on 1–3, geomagnetic field, random start): libcosim
    applies the bindings itself."""
    ssp = ssp_dir / "EmffProposed.ssp"
    if scenario != DEFAULT_SCENARIO:
        ssp = bound_to(ssp, scenario, tmp_path / "EmffProposed.ssp")
    done = subprocess.run([sys.executable, str(HERE / "libcosim_run.py"), str(ssp), str(STOP), str(STEP)],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    theirs = json.loads(done.stdout.splitlines()[-1])

    master = Master(ssp_dir / "EmffProposed.ssp", scenario=scenario, jacobi=True)
    try:
        master.initialise(0.0)
        for _ in range(int(round(STOP / STEP))):
            master.step(STEP)
        ours = dict(zip(theirs, master.probe([f"plant.{name}" for name in theirs]).read()))
    finally:
        master.close()
    for base, scale in (("r", 10.0), ("sigma", 1e-6), ("omega", 1e-6), ("h", 1.0), ("L", 1.0), ("v", 1e-4)):
        keys = [k for k in theirs if base_name(k) == base]
        a, b = np.array([theirs[k] for k in keys]), np.array([ours[k] for k in keys])
        assert np.abs(a - b).max() <= TOLERANCE[scenario] * max(scale, np.abs(b).max()), base
    moved = max(abs(theirs[f"r[{j},{k}]"] - paper_targets()[j - 1, k - 1]) for j in range(1, 6) for k in range(1, 4))
    assert (moved > 1e-4) == (scenario == "reconfiguration")   # the random start (±5 mm) was applied
