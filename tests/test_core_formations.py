"""The formation generators (orbit_plant.formation_generators): spacing, centre of mass, n = 2 … 50,
seeded clouds, clear errors."""
import numpy as np
import pytest

from modelbase.errors import ModelInputError
from orbit_plant.formation import paper_targets
from orbit_plant.formation_generators import (DEFAULT_SPACING, GENERATORS, default_generator, formation_positions,
                                              nearest_spacing)

SIZES = range(2, 51)
EXACT = ("ring", "double-ring", "lattice")   # their nearest spacing is the spacing itself


@pytest.mark.parametrize("generator", EXACT + ("cloud",))
@pytest.mark.parametrize("spacing", (None, 4.0, 12.5))
def test_every_size_is_centred_and_spaced(generator, spacing):
    want = DEFAULT_SPACING if spacing is None else spacing
    for n in SIZES:
        r = formation_positions(generator, n, spacing)
        assert r.shape == (n, 3)
        assert np.abs(r.mean(axis=0)).max() <= 1e-12, (generator, n)
        nearest = nearest_spacing(r)
        assert nearest >= want * (1.0 - 1e-12), (generator, n, nearest)
        if generator in EXACT:
            assert nearest == pytest.approx(want, rel=1e-12), (generator, n)


def test_shapes_are_what_they_say():
    ring = formation_positions("ring", 12)
    assert np.ptp(ring[:, 2]) == 0.0 and np.ptp(np.linalg.norm(ring, axis=1)) < 1e-12   # one circle, x-y plane
    double = formation_positions("double-ring", 9)
    assert len(np.unique(np.round(double[:, 2], 9))) == 2   # two planes
    lattice = formation_positions("lattice", 27)
    assert np.allclose(np.ptp(lattice, axis=0), 2 * DEFAULT_SPACING)   # 3 x 3 x 3
    pair = formation_positions("lattice", 2)
    assert np.linalg.norm(pair[1] - pair[0]) == pytest.approx(DEFAULT_SPACING)


def test_cloud_is_reproducible_per_seed_and_differs_between_seeds():
    a, b = formation_positions("cloud", 20, 5.0, seed=3), formation_positions("cloud", 20, 5.0, seed=3)
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - formation_positions("cloud", 20, 5.0, seed=4)).max() > 1.0


def test_paper_and_defaults():
    np.testing.assert_array_equal(formation_positions("paper", 5), paper_targets())
    assert (default_generator(5), default_generator(4), default_generator(50)) == ("paper", "ring", "ring")


@pytest.mark.parametrize("call, message", [
    (lambda: formation_positions("paper", 6), "paper's formation has 5 satellites, not 6"),
    (lambda: formation_positions("paper", 5, 10.0), "its own spacing"),
    (lambda: formation_positions("ring", 1), "n = 1 satellites must be an integer in 2..1000"),
    (lambda: formation_positions("ring", 4.0), "must be an integer"),
    (lambda: formation_positions("ring", 4, -1.0), "spacing = -1.0 m must be finite and positive"),
    (lambda: formation_positions("lattice", 4, float("nan")), "spacing = nan m"),
    (lambda: formation_positions("ring", 4, seed=1), "for the cloud only"),
    (lambda: formation_positions("spiral", 4), "'spiral': one of ring, double-ring, lattice, cloud, paper"),
    (lambda: formation_positions("cloud", 50, 10.0, radius=10.0), "cannot place satellite"),
])
def test_impossible_requests_say_why(call, message):
    with pytest.raises(ModelInputError, match=message.replace("(", r"\(").replace(".", r"\.")):
        call()


def test_generators_listed():
    assert set(GENERATORS) == {"ring", "double-ring", "lattice", "cloud", "paper"}
