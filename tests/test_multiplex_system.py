"""System tier: a multiplexed build (``build.py --frequencies groups:2``) through the master, against
the in-process reference loop on the same assignment."""
import numpy as np
import pytest

from cosim.algorithm.master import Master
from emff_system import reference_loop
from emff_system.scenarios import scenarios
from emff_system.systems import SYSTEMS
from orbit_plant.environment import Orbit
from orbit_plant.multiplexing import Multiplexing

ASSIGNMENT = "groups:2"   # n = 5: satellites {1, 2, 3} and {4, 5}, K = 3


@pytest.fixture(scope="module")
def multiplexed_ssp(tmp_path_factory):
    import build

    dest = tmp_path_factory.mktemp("fmus_multiplexed")
    assert build.main(["--frequencies", ASSIGNMENT, "--dest", str(dest), "--ssp-dest", str(dest / "ssp"),
                       "--no-scenarios"]) == 0
    return dest / "ssp" / "EmffProposed.ssp"


def test_the_multiplexed_ssp_wires_the_added_frequencies(multiplexed_ssp):
    with Master(multiplexed_ssp, scenario="maintenance") as master:
        rec = master.run(stop_time=1.0, record=["allocator.mu_sin_3", "plant.f_em"], output_interval=1.0)
    assert np.isfinite(rec.array()).all() and np.any(rec.array()[-1, 1:16])   # frequency 3: satellites 4, 5


def test_the_multiplexed_master_equals_the_reference_loop(multiplexed_ssp):
    """Plant and allocator FMUs with K = 3 through the SSP compute the in-process loop, bitwise."""
    with Master(multiplexed_ssp, scenario="maintenance") as master:
        rec = master.run(stop_time=10.0, record=["plant.r", "plant.h"], output_interval=10.0)
    case = scenarios()["maintenance"]
    for step in reference_loop.steps(case, SYSTEMS["EmffProposed"], orbits=10.0 / Orbit().period,
                                     multiplexing=Multiplexing.parse(ASSIGNMENT, 5)):
        X = step.X
    assert step.allocation.status == 0
    np.testing.assert_array_equal(rec.array()[-1, 1:16].reshape(5, 3), X[0])
    np.testing.assert_array_equal(rec.array()[-1, 16:31].reshape(5, 3), X[4])
