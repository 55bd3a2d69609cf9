"""Shared fixtures: FMUs built once per session into a temporary folder, and FMPy drivers."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT))   # build.py

from fmi_adapter.blas import limit_blas_threads  # noqa: E402

limit_blas_threads()  # the core tests' solvers too (the FMUs set it when instantiated)


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory) -> Path:
    """All FMUs of build.py for the paper's five satellites, built and validated once, with the SSPs
    in ``fmu_dir / "ssp"``."""
    import build

    dest = tmp_path_factory.mktemp("fmus")
    assert build.main(["--dest", str(dest), "--ssp-dest", str(dest / "ssp")]) == 0
    return dest


@pytest.fixture(scope="session")
def ssp_dir(fmu_dir) -> Path:
    return fmu_dir / "ssp"


@pytest.fixture
def rng():
    return np.random.default_rng(20261214)
