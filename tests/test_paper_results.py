"""The paper's results reproduced through the SSPs and the Gauss-Seidel master (slow: ~6 min).

Acceptance numbers (averaged model, paper gains; the scenarios' checks in emff_system.scenarios):
maintenance over 2 orbits, proposed max_t,j |h_j − L/5| ≤ 1 % of max_t |L|, position error ≤ 1 mm and
|σ| ≤ 1e-4; conventional ("the h_j spread apart after one orbit while Σh_j ≈ the same periodic L")
beyond the 1 % bound after one orbit, growing secularly (≥ 1.5× after two) and with L within 1 % of the proposed law's;
reconfiguration (m = 3, seeded start) within 1 mm, |σ| ≤ 1e-4 and h_j within 1 % of L/3 at the end;
unloading over 3 orbits, |L| growth with the chief's unloading ≤ 1/3 of the growth without, h_j
uniform within 1 %. The same checks are printed by ``python -m emff_system paper``.
"""
import pytest

from emff_system.runs import RunOptions, run_case
from emff_system.scenarios import scenarios
from emff_system.systems import systems_running


@pytest.mark.slow
def test_paper_cases_meet_the_acceptance_numbers(ssp_dir, tmp_path):
    checks = []
    for case in scenarios().values():
        options = RunOptions(tmp_path, scenario=case.name, orbits=case.orbits, plot=False, progress=False)
        runs = {system: run_case(ssp_dir / f"{system}.ssp", options).as_case() for system in systems_running(case.name)}
        checks += case.checks(runs)
    assert len(checks) == 11
    failed = [f"{name}: {measured}" for name, ok, measured in checks if not ok]
    assert not failed, failed
