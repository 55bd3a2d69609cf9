"""Formation generators: target positions of n satellites, frame I, centred.

Every generator returns positions (n, 3) in m, frame I, with the centre of mass at the origin
(equal masses) and the nearest-neighbour distance ``spacing`` (m; default :data:`DEFAULT_SPACING`,
about the paper's 10.2 m between the chief and the others):

* ``ring``: n points evenly on a circle in the x-y plane, neighbours ``spacing`` apart;
* ``double-ring``: two parallel rings in planes z = ±h/2, ⌈n/2⌉ and ⌊n/2⌋ points, the second
  turned by half the angle between neighbours (staggered); h is chosen so that every point's
  nearest neighbours on either ring are ``spacing`` away;
* ``lattice``: the first n points of a cubic lattice of pitch ``spacing`` filling a near-cubic box
  of ⌈n^(1/3)⌉ × … points (x fastest, then y, then z);
* ``cloud``: random points (generator seeded with ``seed``) in a ball, each at least ``spacing``
  from every other (random sequential addition; the ball's radius gives a packing density of
  :data:`CLOUD_PACKING` unless ``radius`` is given); the nearest distance is ``spacing`` or more;
* ``paper``: the paper's formation (n = 5 only, its own spacing, 10.2 m).

n = 2 gives a pair ``spacing`` apart along x for every generator but ``paper``.
"""
from __future__ import annotations

import math

import numpy as np

from modelbase.errors import ModelInputError

from .formation import PAPER_SATELLITES, paper_targets

DEFAULT_SPACING = 10.0       # m, nearest-neighbour distance of the generated formations
DEFAULT_GENERATOR = "ring"   # for n other than the paper's five
CLOUD_PACKING = 0.15         # volume fraction of the cloud's ball taken by spheres of diameter spacing
CLOUD_ATTEMPTS = 10_000      # random draws per point before the cloud gives up
MAX_SATELLITES = 1000        # a sanity bound on n


def _pair(spacing: float) -> np.ndarray:
    return np.array([[-0.5 * spacing, 0.0, 0.0], [0.5 * spacing, 0.0, 0.0]])


def _circle(count: int, radius: float, offset: float, z: float) -> np.ndarray:
    """``count`` points on a circle of ``radius`` (m) in the plane at ``z``, the first at angle ``offset``."""
    a = offset + 2.0 * np.pi * np.arange(count) / count
    return np.column_stack((radius * np.cos(a), radius * np.sin(a), np.full(count, z)))


def ring(n: int, spacing: float) -> np.ndarray:
    """n points evenly on a circle in the x-y plane, neighbours ``spacing`` apart."""
    if n == 2:
        return _pair(spacing)
    return _circle(n, spacing / (2.0 * math.sin(math.pi / n)), 0.0, 0.0)


def double_ring(n: int, spacing: float) -> np.ndarray:
    """Two staggered parallel rings of ⌈n/2⌉ and ⌊n/2⌋ points (the second on the first's grid
    turned by half a step), chord and nearest cross distance both ``spacing``."""
    if n == 2:
        return _pair(spacing)
    k = (n + 1) // 2
    radius = spacing / (2.0 * math.sin(math.pi / k))
    cross = 2.0 * radius * math.sin(math.pi / (2 * k))   # horizontal distance to the nearest point of the other ring
    height = math.sqrt(spacing ** 2 - cross ** 2)
    second = _circle(k, radius, math.pi / k, 0.5 * height)[: n - k]
    return np.vstack((_circle(k, radius, 0.0, -0.5 * height), second))


def lattice_shape(n: int) -> tuple[int, int, int]:
    """Points per axis (x, y, z) of the near-cubic box holding n lattice points."""
    nx = math.ceil(round(n ** (1.0 / 3.0), 9))
    ny = math.ceil(math.sqrt(n / nx) - 1e-9)
    return nx, ny, math.ceil(n / (nx * ny))


def lattice(n: int, spacing: float) -> np.ndarray:
    """The first n points (x fastest) of a cubic lattice of pitch ``spacing`` in a near-cubic box."""
    nx, ny, nz = lattice_shape(n)
    index = np.arange(n)
    return spacing * np.column_stack((index % nx, (index // nx) % ny, index // (nx * ny))).astype(float)


def cloud(n: int, spacing: float, seed: int, radius: float | None = None) -> np.ndarray:
    """n random points in a ball of ``radius`` (m; default from :data:`CLOUD_PACKING`), each at
    least ``spacing`` from the others; :class:`ModelInputError` if they cannot be placed."""
    if radius is None:
        radius = spacing * (n / (8.0 * CLOUD_PACKING)) ** (1.0 / 3.0)
    if not (math.isfinite(radius) and radius > 0.0):
        raise ModelInputError(f"cloud radius = {radius!r} m must be finite and positive")
    rng = np.random.default_rng(seed)
    points = np.empty((0, 3))
    for j in range(n):
        for _ in range(CLOUD_ATTEMPTS):
            p = rng.uniform(-radius, radius, 3)
            if p @ p <= radius ** 2 and (len(points) == 0 or np.min(np.linalg.norm(points - p, axis=1)) >= spacing):
                points = np.vstack((points, p))
                break
        else:
            raise ModelInputError(f"cloud: cannot place satellite {j + 1} of {n} at least {spacing:g} m from the "
                                  f"others in a ball of radius {radius:g} m after {CLOUD_ATTEMPTS} draws; "
                                  f"use a smaller spacing or fewer satellites")
    return points


def paper(n: int) -> np.ndarray:
    """The paper's formation (:func:`~orbit_plant.formation.paper_targets`), five satellites only."""
    if n != PAPER_SATELLITES:
        raise ModelInputError(f"formation paper: the paper's formation has {PAPER_SATELLITES} satellites, not {n}")
    return paper_targets()


GENERATORS = ("ring", "double-ring", "lattice", "cloud", "paper")


def default_generator(n: int) -> str:
    """The generator of the default formation of n satellites that ``build.py`` puts the scenarios
    on: ``paper`` for five, else ``ring``. (The FMUs' own start values for r0 and r_d, which an SSP
    overrides, are :func:`~orbit_plant.formation.default_positions`.)"""
    return "paper" if n == PAPER_SATELLITES else DEFAULT_GENERATOR


def formation_positions(generator: str, n: int, spacing: float | None = None, seed: int | None = None,
                        radius: float | None = None) -> np.ndarray:
    """Target positions of n satellites on ``generator`` (module docstring).

    Parameters
    ----------
    generator : str
        One of :data:`GENERATORS`.
    n : int
        Number of satellites, 2 … :data:`MAX_SATELLITES` (5 for ``paper``).
    spacing : float, optional
        Nearest-neighbour distance, m (the cloud's smallest); default :data:`DEFAULT_SPACING`;
        not for ``paper``.
    seed : int, optional
        The cloud's random seed (default 0); only for ``cloud``.
    radius : float, optional
        The cloud's ball radius, m; only for ``cloud``.

    Returns
    -------
    ndarray (n, 3)
        m, frame I, centre of mass (equal masses) at the origin.
    """
    if generator not in GENERATORS:
        raise ModelInputError(f"formation {generator!r}: one of {', '.join(GENERATORS)}")
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 2 <= n <= MAX_SATELLITES:
        raise ModelInputError(f"formation {generator}: n = {n!r} satellites must be an integer in 2..{MAX_SATELLITES}")
    if generator != "cloud" and (seed is not None or radius is not None):
        raise ModelInputError(f"formation {generator}: a seed and a radius are for the cloud only")
    if generator == "paper":
        if spacing is not None:
            raise ModelInputError("formation paper: the paper's formation has its own spacing; give none")
        return paper(n)
    spacing = DEFAULT_SPACING if spacing is None else spacing
    if not (math.isfinite(spacing) and spacing > 0.0):
        raise ModelInputError(f"formation {generator}: spacing = {spacing!r} m must be finite and positive")
    r = (cloud(n, spacing, 0 if seed is None else seed, radius) if generator == "cloud" else
         {"ring": ring, "double-ring": double_ring, "lattice": lattice}[generator](n, spacing))
    return r - r.mean(axis=0)


def nearest_spacing(r: np.ndarray) -> float:
    """The smallest distance between two of the positions ``r`` (n, 3), m."""
    d = np.linalg.norm(r[:, None, :] - r[None, :, :], axis=2)
    return float(d[~np.eye(len(r), dtype=bool)].min())
