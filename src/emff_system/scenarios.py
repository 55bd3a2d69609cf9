"""The paper's three numerical cases (Sec. V) as data: targets, initial state, FMU parameters per
instance, length, step, the scenario FMUs that run them and their acceptance checks.

A scenario's values are those that differ from the FMUs' defaults (paper satellites: 200 kg,
J = diag(107, 107, 134) kg·m², 700 km, gravity gradient on, paper gains). ``build.py`` writes
them into every SSP (``resources/<scenario>/<instance>.ssv``); the systems name the scenario FMUs
that run them (:attr:`emff_system.systems.System.scenario_fmus`); ``python -m emff_system paper``
runs those systems and checks the scenario's :attr:`Scenario.acceptance`.

Choices the paper leaves open:

* simulation length: whole orbits (maintenance 2, reconfiguration 2, unloading 3);
* communication step 0.1 s (the attitude loop, poles near −5 rad/s, needs it); one AC period in the
  instantaneous model (:meth:`Scenario.step_for`);
* the conventional run uses ω_f = 8π like the proposed one (the paper says both 4π and 8π);
* reconfiguration start: seed 2026, positions r_d + U(−RECONFIG_POSITION_SPREAD, +…) per axis
  (centre of mass kept at the origin), attitudes σ0 ~ U(−RECONFIG_MRP_SPREAD, +…) per axis, at rest.

Formations of any size (:class:`FormationSpec`, ``build.py --satellites N --formation …``): the
maintenance and reconfiguration cases on a generated formation (:mod:`orbit_plant.formation_generators`)
under the same conditions (ω_f, Earth's field, length, start rules), wheels on satellites 1 … m
(default all); the unloading case is the paper's alone (its targets are the paper's with two z
targets swapped, its chief satellite 5).
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np

from emff_controller.unloading import PAPER_K_DC
from modelbase.names import indexed_elements
from orbit_plant.environment import Orbit
from orbit_plant.formation import PAPER_AC_FREQUENCY, default_positions, paper_targets
from orbit_plant.formation_generators import DEFAULT_SPACING, formation_positions

from . import metrics

RECONFIG_SEED = 2026
RECONFIG_POSITION_SPREAD = 0.005  # m
RECONFIG_MRP_SPREAD = 0.005        # MRP, about 1.1° of rotation per axis
DEFAULT_SCENARIO = "maintenance"   # the one an SSP binds; a master selects another by name
UNLOADER = {"chief": 5, "k_dc": PAPER_K_DC}   # the paper's chief and gain (Sec. V-C)

Check = tuple[str, bool, str]   # (what is checked, passed, what was measured)


def expand(name: str, array) -> dict[str, float]:
    """``{"r0[1,1]": …}`` for every element of ``array`` (1-based structured names)."""
    array = np.asarray(array, dtype=float)
    return {full: float(array[index]) for index, full in indexed_elements(name, array.shape)}


def ac_phase_drift(step: float, ac_frequency: float) -> str | None:
    """Why a step of ``step`` s is not AC-synchronous at ω_f = ``ac_frequency`` (not a whole number
    of AC periods, so the controller samples the oscillation at a moving phase), or None."""
    period = 2.0 * np.pi / ac_frequency
    periods = step / period
    if abs(periods - round(periods)) <= 1e-9 * max(1.0, periods):
        return None
    return (f"is not a whole number of AC periods ({period:g} s): the controller samples the AC oscillation "
            f"at a different phase every step")


@dataclass(frozen=True, kw_only=True)
class Scenario:
    """One case. ``formation`` holds shared parameters (:data:`emff_system.systems.FORMATION`),
    given to every instance whose FMU declares them; ``parameters`` the other values per instance."""

    name: str
    title: str
    orbits: float                                # simulated length in orbits
    targets: np.ndarray                          # r_d (n, 3), m, frame I
    r0: np.ndarray | None = None                 # initial positions (n, 3), m, frame I; default the targets
    sigma0: np.ndarray | None = None             # initial MRPs of B_j relative to I (n, 3); default 0
    formation: dict[str, float] = field(default_factory=dict)
    parameters: dict[str, dict[str, float]] = field(default_factory=dict)
    step_size: float = 0.1                       # communication step (s) in the averaged model
    acceptance: Callable[[dict[str, dict], int], list[Check]] = lambda runs, m: []
    """Checks of the runs of this scenario, ``{system: {"run": arrays, "summary": figures}}``
    (:mod:`emff_system.metrics`), for the systems present
    (:func:`emff_system.systems.systems_running`), with wheels on satellites 1 … m (:meth:`checks`)."""

    @property
    def rw_count(self) -> int:
        """m, the number of wheel-carrying satellites."""
        return int(self.formation["rw_count"])

    def checks(self, runs: dict[str, dict]) -> list[Check]:
        """The :attr:`acceptance` checks of ``runs`` with this scenario's wheel count."""
        return self.acceptance(runs, self.rw_count)

    def in_effect(self, targets: np.ndarray, rw_count: int) -> Scenario:
        """This scenario with the targets r_d (n, 3) m frame I and wheel count a run used (its
        parameter values, ``--set`` ones included)."""
        return replace(self, targets=np.asarray(targets, dtype=float),
                       formation={**self.formation, "rw_count": rw_count})

    @property
    def stop_time(self) -> float:
        """``orbits`` in s."""
        return self.orbits * Orbit().period

    def values(self, instance: str) -> dict[str, float]:
        """The instance's own FMU parameter values: its ``parameters`` and, expanded per element,
        the initial state (plant) or the targets (controller)."""
        values = dict(self.parameters.get(instance, {}))
        if instance == "plant":
            values.update(expand("r0", self.targets if self.r0 is None else self.r0))
            if self.sigma0 is not None:
                values.update(expand("sigma0", self.sigma0))
        elif instance == "controller":
            values.update(expand("r_d", self.targets))
        return values

    @property
    def ac_period(self) -> float:
        """2π/ω_f (s)."""
        return 2.0 * np.pi / self.formation["ac_frequency"]

    def step_for(self, em_model: int) -> float:
        """Communication step: ``step_size`` in the averaged model; in the instantaneous model one AC
        period, so that the dipole amplitudes are held over whole AC cycles (as the averaged model
        and the allocation assume) and the controller samples the oscillating state at the same AC
        phase every step. (At 0.1 s and ω_f = 16π the ω_f oscillation of μ×B_e aliases into the
        commands: τ_cmd jumps between 0.05 and 0.37 N·m from step to step in the reconfiguration,
        against 0.023 N·m in the averaged model.) The near-field model (2) steps as the instantaneous one."""
        return self.ac_period if em_model else self.step_size


def reconfiguration_start(targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The seeded random initial positions and MRPs of the reconfiguration case."""
    rng = np.random.default_rng(RECONFIG_SEED)
    r0 = targets + rng.uniform(-RECONFIG_POSITION_SPREAD, RECONFIG_POSITION_SPREAD, size=targets.shape)
    r0 -= r0.mean(axis=0)  # equal masses: keep the centre of mass at the origin
    sigma0 = rng.uniform(-RECONFIG_MRP_SPREAD, RECONFIG_MRP_SPREAD, size=targets.shape)
    return r0, sigma0


def maintenance_acceptance(runs: dict[str, dict], m: int) -> list[Check]:
    """Proposed law: wheels within 1 % of L/m, positions within 1 mm, |σ| ≤ 1e-4, for any n. Conventional
    law: the h_j spread apart after one orbit and keep spreading, while Σ h_j ≈ the same periodic L."""
    checks = []
    p = runs.get("EmffProposed")
    if p:
        s = p["summary"]
        checks += [
            (f"maintenance, proposed: max |h_j - L/{m}| <= 1% of max |L|", s["wheel_spread_max"] <= 0.01,
             f"{100 * s['wheel_spread_max']:.3g} %"),
            ("maintenance, proposed: position error <= 1 mm", s["position_error_max"] <= 1e-3,
             f"{1e3 * s['position_error_max']:.3g} mm"),
            ("maintenance, proposed: |sigma| <= 1e-4", s["sigma_max"] <= 1e-4, f"{s['sigma_max']:.3g}")]
    conventional = runs.get("EmffConventional")
    if conventional:
        run, orbit = conventional["run"], Orbit().period
        if run["t"][-1] >= 2.0 * orbit * (1.0 - 1e-4):   # the last step may end short of it
            one, two = np.interp([orbit, 2.0 * orbit], run["t"], metrics.wheel_spread(run, m))
            checks += [
                (f"maintenance, conventional: max |h_j - L/{m}| after 1 orbit > the proposed law's 1% bound",
                 one > 0.01, f"{100 * one:.3g} %"),
                ("maintenance, conventional: the spread grows secularly (after 2 orbits >= 1.5x after 1)",
                 two >= 1.5 * one, f"{100 * two:.3g} % vs {100 * one:.3g} %")]
        if p:
            difference = metrics.momentum_difference(run, p["run"])
            checks.append(("maintenance, conventional: L within 1% of max |L| of the proposed law's L",
                           difference <= 0.01, f"{100 * difference:.3g} %"))
    return [(name, bool(ok), measured) for name, ok, measured in checks]


def reconfiguration_acceptance(runs: dict[str, dict], m: int) -> list[Check]:
    """At the end: positions within 1 mm, |σ| ≤ 1e-4, wheels within 1 % of L/m."""
    r = runs.get("EmffProposed")
    if not r:
        return []
    s = r["summary"]
    return [(name, bool(ok), measured) for name, ok, measured in (
        ("reconfiguration: final position error <= 1 mm", s["position_error_final"] <= 1e-3,
         f"{1e3 * s['position_error_final']:.3g} mm"),
        ("reconfiguration: final |sigma| <= 1e-4", s["sigma_final"] <= 1e-4, f"{s['sigma_final']:.3g}"),
        (f"reconfiguration: final |h_j - L/{m}| <= 1% of max |L|", s["wheel_spread_final"] <= 0.01,
         f"{100 * s['wheel_spread_final']:.3g} %"))]


def unloading_acceptance(runs: dict[str, dict], m: int) -> list[Check]:
    """The chief's unloading keeps the growth of |L| to a third of the growth without, wheels uniform."""
    u, o = runs.get("EmffUnloading"), runs.get("EmffProposed")
    if not (u and o):
        return []
    grow_u, grow_o = (float(np.linalg.norm(x["run"]["L"], axis=1)[-1]) for x in (u, o))
    return [(name, bool(ok), measured) for name, ok, measured in (
        ("unloading: growth of |L| with unloading <= 1/3 of without", grow_u <= grow_o / 3.0,
         f"|L| at the end {grow_u:.4g} vs {grow_o:.4g} N m s"),
        ("unloading: h_j uniform within 1% of max |L|", u["summary"]["wheel_spread_max"] <= 0.01,
         f"{100 * u['summary']['wheel_spread_max']:.3g} %"))]


def scenarios() -> dict[str, Scenario]:
    maintenance, unloading = paper_targets("maintenance"), paper_targets("unloading")
    r0, sigma0 = reconfiguration_start(maintenance)
    cases = (
        Scenario(name="maintenance", title="Formation maintenance (paper Sec. V-A)", orbits=2.0,
                 targets=maintenance,
                 formation={"rw_count": 5, "ac_frequency": PAPER_AC_FREQUENCY["maintenance"], "geomagnetic_field": False},
                 parameters={"unloader": UNLOADER}, acceptance=maintenance_acceptance),
        Scenario(name="reconfiguration", title="Formation reconfiguration from a seeded random start, wheels on "
                                               "1-3 (paper Sec. V-B)", orbits=2.0,
                 targets=maintenance, r0=r0, sigma0=sigma0,
                 formation={"rw_count": 3, "ac_frequency": PAPER_AC_FREQUENCY["reconfiguration"],
                            "geomagnetic_field": True},
                 parameters={"unloader": UNLOADER}, acceptance=reconfiguration_acceptance),
        Scenario(name="unloading", title="Momentum accumulation and the chief's unloading, z targets of 2 and 3 "
                                         "swapped (paper Sec. V-C)", orbits=3.0,
                 targets=unloading,
                 formation={"rw_count": 5, "ac_frequency": PAPER_AC_FREQUENCY["unloading"], "geomagnetic_field": True},
                 parameters={"unloader": UNLOADER}, acceptance=unloading_acceptance),
    )
    return {case.name: case for case in cases}


@dataclass(frozen=True)
class FormationSpec:
    """A formation of n satellites for :func:`formation_scenarios`: its generator, spacing (m,
    None: the generator's default), seed (cloud only) and wheel count m (wheels on 1 … m)."""

    generator: str
    satellites: int
    spacing: float | None = None
    seed: int | None = None
    rw_count: int | None = None     # None: every satellite

    @property
    def m(self) -> int:
        return self.satellites if self.rw_count is None else self.rw_count

    def targets(self) -> np.ndarray:
        """r_d (n, 3), m, frame I, centred (:func:`~orbit_plant.formation_generators.formation_positions`)."""
        return formation_positions(self.generator, self.satellites, self.spacing, self.seed)

    @property
    def label(self) -> str:
        """E.g. "8 satellites, lattice, 10 m spacing"."""
        spacing = "" if self.generator == "paper" else f", {self.spacing or DEFAULT_SPACING:g} m spacing"
        seed = "" if self.seed is None else f", seed {self.seed}"
        return f"{self.satellites} satellites, {self.generator}{spacing}{seed}"


def formation_scenarios(spec: FormationSpec) -> dict[str, Scenario]:
    """The maintenance and reconfiguration cases on the formation ``spec``: the paper's conditions,
    the targets generated, the reconfiguration's seeded start about them, wheels on 1 … m."""
    paper = scenarios()
    targets, m = spec.targets(), spec.m
    r0, sigma0 = reconfiguration_start(targets)
    maintenance, reconfiguration = paper["maintenance"], paper["reconfiguration"]
    return {
        "maintenance": replace(maintenance, title=f"Formation maintenance, {spec.label} (paper Sec. V-A conditions)",
                               targets=targets, formation={**maintenance.formation, "rw_count": m}),
        "reconfiguration": replace(reconfiguration, title=f"Formation reconfiguration from a seeded random start, "
                                                          f"{spec.label} (paper Sec. V-B conditions)",
                                   targets=targets, r0=r0, sigma0=sigma0,
                                   formation={**reconfiguration.formation, "rw_count": m}),
    }


def formation_maintenance(n: int) -> Scenario:
    """The maintenance case for a formation of n satellites: targets and start
    :func:`~orbit_plant.formation.default_positions` (the paper's for n = 5), wheels on all (the
    benchmarks' cost against n)."""
    case = scenarios()["maintenance"]
    return replace(case, targets=default_positions(n), formation={**case.formation, "rw_count": n})
