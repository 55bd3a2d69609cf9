"""Test tiers and shared fixtures (FMUs built once per session into a temporary folder).

Every test module belongs to one tier, marked here so that each runs alone (``./test.sh -m core``):
``core`` the physics, laws and metrics against analytic values and invariants (seconds);
``adapter`` the FMU classes in-process, without building FMUs; ``fmu`` the built FMUs through
FMPy, C hosts and fmpy validate; ``system`` the closed loop through the master, SSPs, scenario
FMUs and libcosim. ``slow`` (the paper's acceptance numbers) is deselected by default.
"""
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

TIERS = {
    "core": ("test_core_allocation", "test_core_allocation_scale", "test_core_ac_phase", "test_core_attitude", "test_core_controller",
             "test_core_dynamics", "test_core_electromagnetics", "test_core_coils", "test_core_environment",
             "test_core_igrf", "test_core_kernels", "test_core_multiplexing", "test_core_purity", "test_names",
             "test_core_swap_ins", "test_metrics", "test_plots", "test_limit_loop", "test_campaign_spec",
             "test_core_formations"),
    "adapter": ("test_plant_adapter", "test_control_adapters", "test_robust_values", "test_multiplex_adapters"),
    "fmu": ("test_plant_fmu", "test_control_fmus", "test_c_host", "test_isolation", "test_docs",
            "test_fmu_docs", "test_relocation", "test_robust_fmus", "test_fmi_misuse", "test_fuzz", "test_fmi2_states"),
    "system": ("test_system", "test_libcosim", "test_paper_results", "test_contract", "test_cli",
               "test_native_controller", "test_template", "test_results_kept", "test_master_checks", "test_campaign",
               "test_formations_cli", "test_multiplex_system"),
}
TIER_OF = {module: tier for tier, modules in TIERS.items() for module in modules}


def pytest_collection_modifyitems(config, items):
    """Mark each test with its module's tier; a module without one is an error."""
    for item in items:
        module = item.path.stem
        if module not in TIER_OF:
            raise pytest.UsageError(f"{item.path.name} has no tier: add it to TIERS in tests/conftest.py")
        item.add_marker(getattr(pytest.mark, TIER_OF[module]))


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
