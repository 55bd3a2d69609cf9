"""Parameters of the formation and the plant (SI units), declared once with their validation.

Each field carries its default, unit and description (:mod:`modelbase.declared`): the FMU
adapters register their parameters from these declarations, the docs quote them. The paper's
values are the named constants of :mod:`orbit_plant.formation`.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import NamedTuple

import numpy as np

from modelbase.compiled import record
from modelbase.declared import N, declarations, default_for, group, parameter
from modelbase.errors import ModelInputError, check_finite

from .attitude import mrp_shadow
from .coils import overlapping_pair
from .electromagnetics import AVERAGED, INSTANTANEOUS, NEAR_FIELD, check_separation
from .environment import DIPOLE, IGRF, Orbit
from .errors import SeparationError
from .formation import DEFAULT_COIL_RADIUS, PAPER_AC_FREQUENCY, PAPER_INERTIA, PAPER_MASS, default_positions
from .igrf import check_epoch
from .multiplexing import Multiplexing


def validate_formation(mass: np.ndarray, inertia: np.ndarray, rw_count: int) -> None:
    """Raise :class:`ModelInputError` for unusable counts, masses, inertias or wheel count of a
    formation, as every FMU checks them.

    Parameters
    ----------
    mass : ndarray (n,)
        kg.
    inertia : ndarray (n, 3, 3)
        kg·m², body frames.
    rw_count : int
        Wheel-carrying satellites 1..rw_count.
    """
    n = int(mass.shape[0])
    if mass.shape != (n,) or inertia.shape != (n, 3, 3):
        raise ModelInputError(f"inconsistent counts: mass has shape {mass.shape}, "
                              f"inertia {inertia.shape}, expected ({n},) and ({n}, 3, 3)")
    if n < 2:
        raise ModelInputError(f"an EMFF formation needs at least 2 satellites, got {n}")
    if not 1 <= rw_count <= n:
        raise ModelInputError(f"rw_count = {rw_count} must lie in 1..{n}")
    for j in range(n):
        m = mass[j]
        if not np.isfinite(m) or m <= 0.0:
            raise ModelInputError(f"mass[{j + 1}] = {float(m)!r} kg of satellite {j + 1} must be finite and positive")
        J = inertia[j]
        if not np.all(np.isfinite(J)):
            raise ModelInputError(f"inertia[{j + 1},*,*] of satellite {j + 1} is not finite")
        if not np.allclose(J, J.T, rtol=1e-12, atol=1e-12 * np.abs(J).max()):
            raise ModelInputError(f"inertia[{j + 1},*,*] of satellite {j + 1} is not symmetric")
        if np.linalg.eigvalsh(J).min() <= 0.0:
            raise ModelInputError(f"inertia[{j + 1},*,*] of satellite {j + 1} is not positive definite")


def check_coils_apart(r_I: np.ndarray, coil_radius: np.ndarray) -> None:
    """Raise :class:`SeparationError` for the first pair at most a_j + a_k apart.

    Parameters
    ----------
    r_I : array_like (n, 3)
        Positions, m, frame I.
    coil_radius : array_like (n,)
        m.
    """
    d, j, k = overlapping_pair(np.ascontiguousarray(r_I, dtype=float), np.ascontiguousarray(coil_radius, dtype=float))
    if d >= 0.0:
        a_j, a_k = float(coil_radius[j]), float(coil_radius[k])
        raise SeparationError(int(j), int(k), float(d), a_j + a_k, (a_j, a_k))


def check_ac_frequency(value: float) -> None:
    """Raise :class:`ModelInputError` unless the AC frequency is finite and positive.

    Parameters
    ----------
    value : float
        ω_f, rad/s.
    """
    if not (np.isfinite(value) and value > 0.0):
        raise ModelInputError(f"ac_frequency = {value!r} rad/s must be finite and positive")


MAX_ALTITUDE = 1e9   # m: beyond it the Earth's gravity no longer dominates (sphere of influence 0.9e9 m)
MAX_SUBSTEPS = 10 ** 6   # RK4 substeps in one communication step (about 5 s of work, 72 MB of field samples)


def validate_orbit(o: Orbit) -> None:
    """Raise :class:`ModelInputError` unless the orbit and field parameters are finite, the altitude
    in (0, MAX_ALTITUDE], the field model known, the dipole moment non-negative (0: no field) and
    the IGRF epoch inside IGRF_EPOCHS, as every FMU checks them.

    Parameters
    ----------
    o : Orbit
        The orbit (SI units, angles in rad).
    """
    for name in ("altitude", "inclination", "raan", "arg_latitude0", "phase0", "greenwich0", "dipole_longitude",
                 "earth_dipole_moment", "earth_dipole_tilt", "igrf_epoch"):
        if not np.isfinite(getattr(o, name)):
            raise ModelInputError(f"{name} = {getattr(o, name)!r} is not finite")
    if not 0.0 < o.altitude <= MAX_ALTITUDE:
        raise ModelInputError(f"altitude = {o.altitude!r} m must be positive and at most {MAX_ALTITUDE:g} m "
                              f"(an Earth orbit)")
    if o.earth_field_model not in (DIPOLE, IGRF):
        raise ModelInputError(f"earth_field_model = {o.earth_field_model} must be 0 (tilted dipole) or 1 (IGRF)")
    if o.earth_dipole_moment < 0.0:
        raise ModelInputError(f"earth_dipole_moment = {o.earth_dipole_moment!r} A.m2 must be non-negative "
                              f"(0: no geomagnetic field)")
    check_epoch(o.igrf_epoch)


@record
class PlantConstants(NamedTuple):
    """:class:`PlantParams` as the compiled equations of motion take them (one numba record)."""

    mass: np.ndarray          # (n,) kg
    inertia: np.ndarray       # (n, 3, 3) kg·m², body frames
    inertia_inv: np.ndarray   # (n, 3, 3) 1/(kg·m²), body frames
    wheels: np.ndarray        # (n,) 1.0 for satellites with wheels, else 0.0
    em_mode: int              # AVERAGED, INSTANTANEOUS or NEAR_FIELD
    coil_radius: np.ndarray   # (n,) m, the near-field model's coils
    omega_f: float            # AC frequency ω_f, rad/s
    gravity_gradient: bool    # tidal force and gravity-gradient torque
    mean_motion: float        # n, rad/s
    phase0: float             # angle of ô from I's x axis at t = 0, rad
    geomagnetic: bool         # μ_j × B_e torque
    min_distance: float       # m


@dataclass(frozen=True, kw_only=True)
class PlantParams:
    """Physical parameters of the formation (SI units)."""

    mass: np.ndarray = parameter(unit="kg", description="mass of satellite {j}", shape=(N,),
                                 default_for=lambda n: np.full(n, PAPER_MASS))
    inertia: np.ndarray = parameter(unit="kg.m2", description="inertia of satellite {j} without the wheels' spin "
                                    "inertia, element ({k},{l}), body frame B_{j}", shape=(N, 3, 3),
                                    default_for=lambda n: np.tile(PAPER_INERTIA, (n, 1, 1)))
    rw_count: int = parameter(unit=None, description="number of wheel-carrying satellites: 1..rw_count carry "
                              "3-axis wheels", default_for=lambda n: n)
    orbit: Orbit = group(Orbit, "circular reference orbit and its orientation")
    ac_frequency: float = parameter(PAPER_AC_FREQUENCY["maintenance"], "rad/s",
                                    "AC angular frequency omega_f of the coil dipoles")
    em_model: int = parameter(AVERAGED, None, "electromagnetic model: 0 averaged over the AC period, 1 instantaneous, "
                              "2 instantaneous near-field (finite coils)")
    coil_radius: np.ndarray = parameter(None, unit="m", description="radius of the three orthogonal circular coils of "
                                        "satellite {j}, centred at its centre of mass along the axes of B_{j} "
                                        "(em_model 2)", shape=(N,), default_for=lambda n: np.full(n, DEFAULT_COIL_RADIUS))
    gravity_gradient: bool = parameter(True, None, "include the gravity-gradient (tidal) force and torque")
    geomagnetic_field: bool = parameter(False, None, "include the torque mu_j x B_e of the Earth's field")
    min_distance: float = parameter(1.0, "m", "smallest separation allowed by the far-field dipole model")
    multiplexing: Multiplexing | None = field(default=None)
    """The AC frequencies q·ac_frequency and the satellites on each (:mod:`orbit_plant.multiplexing`):
    structural like n (the FMU's build option ``--frequencies``), not an FMU parameter; None: one frequency."""

    def __post_init__(self):
        if self.coil_radius is None:   # omitted (it acts in em_model 2 only): the declared default
            declaration = next(f for f in declarations(PlantParams) if f.name == "coil_radius")
            object.__setattr__(self, "coil_radius", default_for(declaration, self.n))
        if self.multiplexing is None:
            object.__setattr__(self, "multiplexing", Multiplexing.one(self.n))

    @property
    def n(self) -> int:
        return int(self.mass.shape[0])

    @cached_property
    def constants(self) -> PlantConstants:
        """These parameters as one record for the compiled loops, built once."""
        inertia = np.ascontiguousarray(self.inertia, dtype=float)
        return PlantConstants(
            mass=np.ascontiguousarray(self.mass, dtype=float), inertia=inertia, inertia_inv=np.linalg.inv(inertia),
            wheels=(np.arange(self.n) < self.rw_count).astype(float), em_mode=int(self.em_model),
            coil_radius=np.ascontiguousarray(self.coil_radius, dtype=float),
            omega_f=float(self.ac_frequency), gravity_gradient=bool(self.gravity_gradient),
            mean_motion=float(self.orbit.mean_motion), phase0=float(self.orbit.phase0),
            geomagnetic=bool(self.geomagnetic_field), min_distance=float(self.min_distance))

    def validate(self) -> None:
        """Raise :class:`ModelInputError` naming the first unusable parameter (FMU variable names)."""
        validate_formation(self.mass, self.inertia, self.rw_count)
        validate_orbit(self.orbit)
        if self.em_model not in (AVERAGED, INSTANTANEOUS, NEAR_FIELD):
            raise ModelInputError(f"em_model = {self.em_model} must be 0 (averaged), 1 (instantaneous) or "
                                  f"2 (near-field)")
        if self.coil_radius.shape != (self.n,):
            raise ModelInputError(f"coil_radius has shape {self.coil_radius.shape}, expected ({self.n},)")
        for j, a in enumerate(self.coil_radius):
            if not (np.isfinite(a) and a > 0.0):
                raise ModelInputError(f"coil_radius[{j + 1}] = {float(a)!r} m of satellite {j + 1} must be finite "
                                      f"and positive")
        check_ac_frequency(self.ac_frequency)
        self.multiplexing.validate(self.n)
        if not np.isfinite(self.min_distance) or self.min_distance <= 0.0:
            raise ModelInputError(f"min_distance = {self.min_distance!r} m must be finite and positive")


@dataclass(frozen=True, kw_only=True)
class IntegratorSettings:
    """How the plant integrates between communication points (RK4 substeps) and what it publishes."""

    max_step: float = parameter(0.1, "s", "largest RK4 substep")
    steps_per_ac_period: int = parameter(16, None, "RK4 substeps per AC period 2*pi/omega_f (instantaneous and "
                                                   "near-field models)")
    step_mean_outputs: bool = parameter(False, None, "publish r, v, sigma, omega, h as their means over the last "
                                                     "communication step instead of their end values (L, P, f_em, "
                                                     "tau_em stay end values)")

    def validate(self) -> None:
        """Raise :class:`ModelInputError` for unusable settings."""
        if not (np.isfinite(self.max_step) and self.max_step > 0.0):
            raise ModelInputError(f"max_step = {self.max_step!r} s must be finite and positive")
        if self.steps_per_ac_period < 4:
            raise ModelInputError(f"steps_per_ac_period = {self.steps_per_ac_period} must be at least 4")

    def check_work(self, duration: float, p: PlantParams) -> None:
        """Raise :class:`ModelInputError` if a communication step of ``duration`` s needs more than
        :data:`MAX_SUBSTEPS` RK4 substeps (of at most ``max_step``, and 2π/ω_f/``steps_per_ac_period``
        in the instantaneous model), before any work or memory is spent on it."""
        longest = longest_substep(p, self.max_step, self.steps_per_ac_period)
        if not duration <= MAX_SUBSTEPS * longest:
            raise ModelInputError(
                f"communicationStepSize = {duration!r} s needs more than {MAX_SUBSTEPS:.0e} RK4 substeps of at most "
                f"{longest:.6g} s (max_step = {self.max_step!r} s" + (
                    f", ac_frequency = {p.ac_frequency!r} rad/s, steps_per_ac_period = {self.steps_per_ac_period}"
                    if p.em_model != AVERAGED else "") + "): take shorter communication steps")


def longest_substep(p: PlantParams, max_step: float, steps_per_ac_period: int) -> float:
    """Longest RK4 substep: ``max_step``, in the instantaneous and near-field models also
    2π/(K ω_f)/``steps_per_ac_period`` (K ω_f the highest AC frequency).

    Parameters
    ----------
    p : PlantParams
        The plant's parameters (EM model, ω_f).
    max_step : float
        s.
    steps_per_ac_period : int
        Substeps per AC period.

    Returns
    -------
    float
        s.
    """
    if p.em_model != AVERAGED:
        return min(max_step, 2.0 * np.pi / (p.ac_frequency * p.multiplexing.frequencies) / steps_per_ac_period)
    return max_step


def substeps(duration: float, p: PlantParams, max_step: float, steps_per_ac_period: int) -> int:
    """Number of equal RK4 substeps for a communication step; instantaneous mode resolves 2π/ω_f.

    Parameters
    ----------
    duration, max_step : float
        The communication step and the longest substep, s.
    p : PlantParams
        The plant's parameters (EM model, ω_f).
    steps_per_ac_period : int
        Substeps per AC period 2π/ω_f (instantaneous and near-field models).

    Returns
    -------
    int
        At least 1.
    """
    return max(1, int(np.ceil(duration / longest_substep(p, max_step, steps_per_ac_period) - 1e-9)))


@dataclass(frozen=True, kw_only=True)
class InitialState:
    """The formation's state at the start time (frames as in :mod:`orbit_plant.dynamics`)."""

    r0: np.ndarray = parameter(unit="m", description="initial position of satellite {j}, {axis}, frame I",
                               shape=(N, 3), default_for=default_positions)
    v0: np.ndarray = parameter(unit="m/s", description="initial velocity of satellite {j}, {axis}, frame I",
                               shape=(N, 3), default_for=lambda n: np.zeros((n, 3)))
    sigma0: np.ndarray = parameter(unit="1", description="initial MRP of B_{j} relative to I, {axis}",
                                   shape=(N, 3), default_for=lambda n: np.zeros((n, 3)))
    omega0: np.ndarray = parameter(unit="rad/s", description="initial angular velocity of B_{j} relative to I, "
                                   "{axis}, body frame B_{j}", shape=(N, 3), default_for=lambda n: np.zeros((n, 3)))
    h0: np.ndarray = parameter(unit="N.m.s", description="initial wheel angular momentum of satellite {j}, {axis}, "
                               "body frame B_{j} (0 without wheels)", shape=(N, 3),
                               default_for=lambda n: np.zeros((n, 3)))

    def validate(self, p: PlantParams) -> None:
        """Raise :class:`ModelInputError` (or :class:`~orbit_plant.errors.SeparationError`) for a
        state the plant ``p`` cannot start from."""
        for name in ("r0", "v0", "sigma0", "omega0", "h0"):
            check_finite(name, getattr(self, name))
        far = np.argwhere(np.abs(self.r0) >= p.orbit.radius)
        if far.size:
            j, k = far[0]
            raise ModelInputError(f"r0[{j + 1},{k + 1}] = {float(self.r0[j, k])!r} m of satellite {j + 1} is beyond "
                                  f"the orbit radius {p.orbit.radius:.6g} m (the relative orbit is linearised for "
                                  f"|r| << R0)")
        for j in range(p.rw_count, p.n):
            if np.any(self.h0[j] != 0.0):
                raise ModelInputError(f"h0[{j + 1},*] must be 0: satellite {j + 1} carries no wheels "
                                      f"(rw_count = {p.rw_count})")
        check_separation(self.r0, p.min_distance)
        if p.em_model == NEAR_FIELD:
            check_coils_apart(self.r0, p.coil_radius)

    def state(self) -> np.ndarray:
        """The state X (5, n, 3), MRPs switched to the shadow set where |σ| > 1."""
        return np.array((self.r0, self.v0, mrp_shadow(self.sigma0), self.omega0, self.h0), dtype=float)
