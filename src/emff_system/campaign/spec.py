"""What a campaign runs: the scenario, its length, the dispersions, gain ranges and grids, and the
draw of each sample's parameter values (docs/campaigns.md).

A spec comes from a TOML file (``--spec``) and the command line, the command line winning. Its
``key`` (everything that decides the samples' results, not how many samples or where they run)
is kept in the output folder: a rerun with the same key resumes, one with another is refused.

Sample ``i`` is replicate ``i // P`` at grid point ``i % P`` (P grid points, 1 without a grid):
the points are covered evenly however far a campaign got, and every point sees the same random
draws (replicate ``r`` draws from ``seed_of(seed, r)``), so that a gain sweep compares the gains
on the same starts and plants.

Dispersions (uniform, independently per satellite and axis; 0 = not dispersed: the scenario's
value stays):

* ``position`` (m), ``attitude`` (MRP): r0 = r_d + δ, σ0 = σ_d + δ about the controller's targets
  (which replaces a scenario's own start);
* ``velocity`` (m/s), ``rate`` (rad/s): v0 = δ, ω0 = δ (body frame);
* ``mass``, ``inertia`` (relative): the plant's truth m_j (1 + ε_j) and S J_j S with
  S = diag(√(1 + ε_jk)) (principal moments of a diagonal J scaled by 1 + ε_jk), the controller
  keeping the model m_j, J_j;
* with a mass error the starts are about the formation the laws can reach with the true masses
  (:func:`reachable`: satellite 1 moved), not about r_d, whose centre of mass with the true masses
  is off the origin; with a position spread or a mass error, r0 and v0 are then moved so that the
  true centre of mass is the origin at rest (frame I's origin is the formation's centre of mass:
  an offset would drift under the tidal terms, out of the internal EM forces' reach);
* ``ac_frequency`` (rad/s, [low, high]) and ``vary`` (``"component.parameter" = [low, high]``):
  uniform in the range; ``grid`` (``"component.parameter" = [values]``): every combination, the
  names in sorted order (the first varies slowest).
"""
from __future__ import annotations

import hashlib
import itertools
import math
import re
import sys
import zlib
from dataclasses import asdict, dataclass, field, fields
from functools import cached_property
from pathlib import Path

import numpy as np

from modelbase.names import base_name, element_name

from ..errors import UsageError

if sys.version_info >= (3, 11):
    import tomllib
else:   # pragma: no cover
    import tomli as tomllib

SPREADS = ("position", "velocity", "attitude", "rate", "mass", "inertia")
SPREAD_UNITS = {"position": "m", "velocity": "m/s", "attitude": "MRP", "rate": "rad/s", "mass": "relative",
                "inertia": "relative"}
MAX_RELATIVE_ERROR = 0.5   # mass and inertia errors: a truth between half and 1.5 times the model
NAME = re.compile(r"\w+\.[\w\[\],]+")
# the plant parameters each dispersion writes (mass errors also re-centre r0 and v0)
WRITES = {"position": ("r0",), "velocity": ("v0",), "attitude": ("sigma0",), "rate": ("omega0",),
          "mass": ("mass", "r0", "v0"), "inertia": ("inertia",), "ac_frequency": ("ac_frequency",)}


class SpecError(UsageError, ValueError):
    """A spec that cannot run: a message naming the key."""


class CampaignError(UsageError):
    """The SSP or the output folder cannot take this campaign."""


@dataclass(frozen=True)
class Spec:
    """One campaign; see the module docstring. ``stop_time`` in s (None: ``orbits``, else the
    scenario's length); ``step_size`` in s or "ac" (None: the scenario's for ``em_model``)."""

    ssp: str = ""
    scenario: str = "maintenance"
    samples: int = 16
    seed: int = 0
    orbits: float | None = None
    stop_time: float | None = None
    step_size: float | str | None = None
    em_model: int = 0
    output_interval: float = 10.0
    position: float = 0.0
    velocity: float = 0.0
    attitude: float = 0.0
    rate: float = 0.0
    mass: float = 0.0
    inertia: float = 0.0
    ac_frequency: tuple[float, float] | None = None
    vary: dict[str, tuple[float, float]] = field(default_factory=dict)
    grid: dict[str, tuple[float, ...]] = field(default_factory=dict)
    set: dict[str, float] = field(default_factory=dict)
    converged_position: float = 1e-3   # m: converged when the final position error is at most this ...
    converged_attitude: float = 1e-4   # ... and the final |sigma| at most this
    diverged_position: float = 1.0     # m: a position error grown this far above its start stops the sample
    sample_timeout: float | None = None   # s of wall time after which a sample stops as failed
    record: bool = False               # per-sample time series

    def __post_init__(self):
        check(self)

    @cached_property
    def points(self) -> list[dict[str, float]]:
        """The grid points, each ``{"component.parameter": value}`` (one empty point without a grid)."""
        names = sorted(self.grid)   # the order of the options or the file does not matter (the key ignores it)
        return [dict(zip(names, values)) for values in itertools.product(*(self.grid[n] for n in names))]

    @property
    def total(self) -> int:
        """Samples in all: ``samples`` replicates at each grid point."""
        return self.samples * len(self.points)

    def key(self, ssp: bytes) -> dict:
        """What decides the results (JSON): every field but ``samples``, ``record`` and
        ``sample_timeout``, the SSP as its file name and the SHA-256 of ``ssp``, its bytes."""
        data = asdict(self)
        del data["samples"], data["record"], data["sample_timeout"]
        data["ssp"] = Path(self.ssp).name
        data["ssp_sha256"] = hashlib.sha256(ssp).hexdigest()
        return json_ready(data)


def json_ready(value):
    """Tuples as lists, recursively (JSON's and TOML's arrays)."""
    if isinstance(value, dict):
        return {k: json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    return value


def check(spec: Spec) -> None:
    """Raise :class:`SpecError` for a value no campaign can run."""
    if spec.samples < 1:
        raise SpecError(f"samples = {spec.samples}: need at least 1")
    if spec.seed < 0:
        raise SpecError(f"seed = {spec.seed}: need an integer >= 0")
    if spec.step_size not in (None, "ac") and not (math.isfinite(spec.step_size) and spec.step_size > 0):
        raise SpecError(f"step_size = {spec.step_size}: need a finite positive number of s, or 'ac'")
    for name in ("output_interval", "diverged_position", "sample_timeout"):
        if getattr(spec, name) is not None and not (math.isfinite(getattr(spec, name)) and getattr(spec, name) > 0):
            raise SpecError(f"{name} = {getattr(spec, name)}: need a finite positive number")
    for name in ("orbits", "stop_time"):
        value = getattr(spec, name)
        if value is not None and not (math.isfinite(value) and value > 0):
            raise SpecError(f"{name} = {value}: need a finite positive number")
    if spec.em_model not in (0, 1, 2):
        raise SpecError(f"em_model = {spec.em_model}: 0 (averaged), 1 (instantaneous) or 2 (near-field)")
    for name in SPREADS + ("output_interval", "converged_position", "converged_attitude", "diverged_position"):
        value = getattr(spec, name)
        if not (math.isfinite(value) and value >= 0):
            raise SpecError(f"{name} = {value}: need a finite number >= 0")
    for name in ("mass", "inertia"):
        if getattr(spec, name) >= MAX_RELATIVE_ERROR:
            raise SpecError(f"{name} = {getattr(spec, name)}: a relative error below {MAX_RELATIVE_ERROR}")
    ranges = dict(spec.vary, **({"ac_frequency": spec.ac_frequency} if spec.ac_frequency is not None else {}))
    for name, bounds in ranges.items():
        if len(bounds) != 2 or not all(math.isfinite(b) for b in bounds) or bounds[0] > bounds[1]:
            raise SpecError(f"{name} = {list(bounds)}: need [low, high], finite, low <= high")
    if spec.ac_frequency is not None and spec.ac_frequency[0] <= 0:
        raise SpecError(f"ac_frequency = {list(spec.ac_frequency)}: omega_f must be positive")
    for name, values in spec.grid.items():
        if not values or not all(math.isfinite(v) for v in values):
            raise SpecError(f"grid {name} = {list(values)}: need one or more finite values")
    names = [*spec.vary, *spec.grid, *spec.set]
    for name in names:
        if not NAME.fullmatch(name):
            raise SpecError(f"{name!r} is not component.parameter (e.g. controller.k1_position)")
    doubled = sorted({name for name in names if names.count(name) > 1})
    if doubled:
        raise SpecError(f"{', '.join(doubled)}: given in more than one of vary, grid and set")
    active = [d for d in WRITES if (getattr(spec, d) is not None if d == "ac_frequency" else getattr(spec, d))]
    for name in names:
        component, _, variable = name.partition(".")
        for dispersion in active:
            if component == "plant" and base_name(variable) in WRITES[dispersion]:
                raise SpecError(f"{name}: the {dispersion} dispersion sets it; leave out one of the two")


# -- reading -----------------------------------------------------------------------------------

SECTIONS = {"dispersion": SPREADS + ("ac_frequency",), "converged": ("position", "attitude"),
            "diverged": ("position",)}
TOP = ("ssp", "scenario", "samples", "seed", "orbits", "stop_time", "step_size", "em_model", "output_interval",
       "record", "sample_timeout")
TABLES = ("vary", "grid", "set")


def from_toml(path: Path) -> dict:
    """The spec file's values as :class:`Spec` field names; :class:`SpecError` for an unknown key."""
    try:
        data = tomllib.loads(Path(path).read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise SpecError(f"{path}: {exc}") from None
    out = {}
    for key, value in data.items():
        if key in TOP:
            out[key] = value
        elif key in TABLES and isinstance(value, dict):
            out[key] = value
        elif key in SECTIONS and isinstance(value, dict):
            for name, item in value.items():
                if name not in SECTIONS[key]:
                    raise SpecError(f"{path}: [{key}] has no key {name!r}; its keys: {', '.join(SECTIONS[key])}")
                out[name if key == "dispersion" else f"{key}_{name}"] = item
        else:
            raise SpecError(f"{path}: unknown key {key!r}; the keys: {', '.join(TOP)}; the tables: "
                            f"[{'], ['.join((*SECTIONS, *TABLES))}]")
    return out


def make(values: dict) -> Spec:
    """A :class:`Spec` from field values of the types TOML gives (lists for ranges)."""
    known = {f.name for f in fields(Spec)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise SpecError(f"unknown spec field {', '.join(unknown)}")
    values = dict(values)
    convert = {**dict.fromkeys(("samples", "seed", "em_model"), _integer),
               **dict.fromkeys(("orbits", "stop_time", "output_interval", *SPREADS, "converged_position",
                                "converged_attitude", "diverged_position", "sample_timeout"), lambda name, v: float(v)),
               "ac_frequency": lambda name, v: tuple(float(x) for x in v),
               "step_size": lambda name, v: v if v == "ac" else float(v),
               "vary": lambda name, v: {k: tuple(float(x) for x in b) for k, b in v.items()},
               "grid": lambda name, v: {k: tuple(float(x) for x in b) for k, b in v.items()},
               "set": lambda name, v: {k: x if isinstance(x, bool) else float(x) for k, x in v.items()},
               "record": _boolean}
    for name, value in list(values.items()):
        if name in convert and value is not None:
            try:
                values[name] = convert[name](name, value)
            except SpecError:
                raise
            except (TypeError, ValueError, AttributeError):
                raise SpecError(f"{name} = {value!r}: not of its type (see docs/campaigns.md)") from None
    return Spec(**values)


def _integer(name: str, value) -> int:
    if isinstance(value, bool) or int(value) != value:
        raise SpecError(f"{name} = {value!r}: need an integer")
    return int(value)


def _boolean(name: str, value) -> bool:
    if not isinstance(value, bool):
        raise SpecError(f"{name} = {value!r}: true or false")
    return value


# -- drawing -----------------------------------------------------------------------------------

def seed_of(seed: int, replicate: int) -> int:
    """The 63-bit seed of ``replicate``'s draws (the rows' ``seed``)."""
    return int(np.random.SeedSequence([seed, replicate]).generate_state(1, np.uint64)[0] >> np.uint64(1))


@dataclass(frozen=True)
class Nominal:
    """What the draws are about: the controller's targets r_d (n, 3) m frame I and σ_d (n, 3), the
    model masses (n,) kg and inertias (n, 3, 3) kg·m² body frames, the scenario's start r0 (n, 3) m
    and v0 (n, 3) m/s frame I."""

    r_d: np.ndarray
    sigma_d: np.ndarray
    mass: np.ndarray
    inertia: np.ndarray
    r0: np.ndarray
    v0: np.ndarray

    def inertia_limit(self) -> float:
        """The largest inertia error for which every truth S J S of a diagonal J stays a rigid
        body's (each principal moment at most the sum of the other two): min over satellites and
        axes k of (O_k − J_k)/(O_k + J_k), O_k the sum of the other two."""
        limit = MAX_RELATIVE_ERROR
        for J in self.inertia:
            d = np.diag(J)
            other = d.sum() - d
            limit = min(limit, float(np.min((other - d) / (other + d))))
        return limit


def check_against(spec: Spec, nominal: Nominal) -> None:
    """Raise :class:`SpecError` for dispersions the nominal satellites cannot take."""
    if spec.inertia and any(np.count_nonzero(J - np.diag(np.diag(J))) for J in nominal.inertia):
        raise SpecError(f"inertia = {spec.inertia}: inertia errors scale principal moments, so they need diagonal "
                        f"model inertias")
    limit = nominal.inertia_limit()
    if spec.inertia > limit:
        raise SpecError(f"inertia = {spec.inertia}: a truth could break J_k <= J_l + J_m (no rigid body has it) "
                        f"for these inertias: at most {limit:.3g}")


def reachable(r_d: np.ndarray, mass: np.ndarray) -> np.ndarray:
    """The positions (n, 3) m frame I the laws steer to: r_jd for the satellites they control
    (2 … n), and satellite 1 where the true masses ``mass`` put it with the centre of mass at the
    origin, −Σ_{j≥2} m_j r_jd / m_1 (r_1d itself when the targets are centred with these masses)."""
    out = np.array(r_d, dtype=float)
    out[0] = -(mass[1:] @ r_d[1:]) / mass[0]
    return out


def draw(spec: Spec, nominal: Nominal, sample: int) -> dict[str, dict[str, float]]:
    """Sample ``sample``'s parameter values, ``{component: {variable: value}}``: the fixed ``set``
    values, its grid point's and its replicate's dispersed draws (see the module docstring). The
    draws are made in a fixed order whether or not each quantity is dispersed, so that turning one
    dispersion on leaves the others' values as they were."""
    points = spec.points
    replicate, point = divmod(sample, len(points))
    rng = np.random.default_rng(seed_of(spec.seed, replicate))
    n = len(nominal.mass)
    unit = {name: rng.uniform(-1.0, 1.0, size=(n, 3)) for name in ("position", "velocity", "attitude", "rate",
                                                                   "inertia")}
    unit["mass"] = rng.uniform(-1.0, 1.0, size=n)
    fraction = {name: np.random.default_rng([seed_of(spec.seed, replicate), zlib.crc32(name.encode())]).uniform()
                for name in ["plant.ac_frequency", *spec.vary]}   # one stream per name: adding one changes no other
    out: dict[str, dict[str, float]] = {}

    def put(name: str, value) -> None:
        component, _, variable = name.partition(".")
        out.setdefault(component, {})[variable] = value

    for name, value in spec.set.items():
        put(name, value)
    mass = nominal.mass * (1.0 + spec.mass * unit["mass"]) if spec.mass else nominal.mass
    if spec.mass:
        for j in range(n):
            put("plant." + element_name("mass", (j + 1,)), float(mass[j]))
    if spec.inertia:
        for j in range(n):
            s = np.sqrt(1.0 + spec.inertia * unit["inertia"][j])
            truth = s[:, None] * nominal.inertia[j] * s[None, :]
            truth = 0.5 * (truth + truth.T)   # exactly symmetric (s_k J_kl s_l rounds unlike s_l J_lk s_k)
            for k, l in zip(*np.nonzero(nominal.inertia[j])):
                put("plant." + element_name("inertia", (j + 1, k + 1, l + 1)), float(truth[k, l]))
    if spec.position or spec.mass:
        target = reachable(nominal.r_d, mass) if spec.mass else nominal.r_d
        r0 = target + spec.position * unit["position"] if spec.position else nominal.r0 + (target - nominal.r_d)
        _expand(put, "plant.r0", r0 - mass @ r0 / mass.sum())
    if spec.velocity or spec.mass:
        v0 = spec.velocity * unit["velocity"] if spec.velocity else nominal.v0
        _expand(put, "plant.v0", v0 - mass @ v0 / mass.sum())
    if spec.attitude:
        _expand(put, "plant.sigma0", nominal.sigma_d + spec.attitude * unit["attitude"])
    if spec.rate:
        _expand(put, "plant.omega0", spec.rate * unit["rate"])
    if spec.ac_frequency is not None:
        low, high = spec.ac_frequency
        put("plant.ac_frequency", low + (high - low) * fraction["plant.ac_frequency"])
    for name, (low, high) in spec.vary.items():
        put(name, low + (high - low) * fraction[name])
    for name, value in points[point].items():
        put(name, value)
    return out


def _expand(put, name: str, array: np.ndarray) -> None:
    for (j, k), value in np.ndenumerate(array):
        put(element_name(name, (j + 1, k + 1)), float(value))
