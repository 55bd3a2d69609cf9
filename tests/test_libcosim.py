"""Integration tier: the SSP in another master, OSP libcosim (issue 5).

libcosim loads ``EmffProposed.ssp`` as built and steps Jacobi-style; our master's Jacobi option
must agree with it to rounding. (Jacobi at 0.1 s adds a step of delay per link; with the paper's
gains it drifts over minutes, which is why our master and the scenario FMUs step Gauss-Seidel.)
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from emff_system.master import Master

HERE = Path(__file__).resolve().parent
STOP = 20.0


def test_libcosim_runs_the_ssp_like_our_jacobi_master(ssp_dir):
    ssp = ssp_dir / "EmffProposed.ssp"
    done = subprocess.run([sys.executable, str(HERE / "libcosim_run.py"), str(ssp), str(STOP)],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    theirs = json.loads(done.stdout.splitlines()[-1])

    master = Master(ssp, jacobi=True)
    try:
        master.initialise(0.0)
        for _ in range(int(round(STOP / 0.1))):
            master.step(0.1)
        plant = master.components["plant"]
        ours = dict(zip(theirs, plant.slave.getReal([plant.variables[name].valueReference for name in theirs])))
    finally:
        master.close()
    for base, scale in (("r", 10.0), ("v", 1e-4), ("sigma", 1e-6), ("omega", 1e-6), ("h", 1.0), ("L", 1.0)):
        keys = [k for k in theirs if k.split("[")[0] == base]
        a, b = np.array([theirs[k] for k in keys]), np.array([ours[k] for k in keys])
        assert np.abs(a - b).max() <= 1e-9 * max(scale, np.abs(b).max()), base
