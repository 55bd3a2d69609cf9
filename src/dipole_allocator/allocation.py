"""AC dipole allocation ("dipole inversion", paper eqs. 3-2-1-2, 4-1).

Unknowns ``x = [μs_1 … μs_n, μc_1 … μc_n]`` (6n, A·m², frame I). With the averaged model of
:mod:`orbit_plant.electromagnetics` (μdc does not interact with the AC parts on average):

    f_j(x) = ½ Σ_k [F(μs_k, μs_j) + F(μc_k, μc_j)],   τ_j(x) = ½ Σ_k [μs_j × B(μs_k) + μc_j × B(μc_k)]

* objective 0 (proposed law): minimise |x|² subject to f_j = f_cmd,j and τ_j = τ_cmd,j, j = 2..n;
* objective 1 (conventional law): minimise Σ_j |τ_j|² subject to f_j = f_cmd,j, j = 2..n.

Satellite 1 then follows from Σ f = 0 and Σ (r × f + τ) = 0, so a command must satisfy them (to
``formulas.CONSERVATION_TOLERANCE``); the residual is measured on satellites 2..n. The constraints are
bilinear (:mod:`~dipole_allocator.derivatives`). The sine and cosine sets decouple and each is
invariant under a common rotation of the (μs, μc) phase, so the minimum-norm solutions form a
one-parameter family; a small Levenberg term keeps the Newton-KKT matrix regular
(:mod:`~dipole_allocator.kkt`) and makes warm-started solutions follow the family continuously.
The objectives are in :mod:`~dipole_allocator.objectives`, their formulas in
:mod:`~dipole_allocator.formulas`, the Newton iteration in :mod:`~dipole_allocator.kkt` and the
globalised path (feasibility, descent along the constraints) in :mod:`~dipole_allocator.feasibility`
(compiled); a warm solve runs compiled from end to end (:func:`~dipole_allocator.kkt.warm_solve`),
anything else in Python on the same functions.

Statuses: SOLVED (a local minimum of the objective within ``tolerance`` and ``mu_max``), FEASIBLE
(the constraints met within ``tolerance`` and ``mu_max`` where the descent did not reach a minimum:
the dipoles are used), HELD (no dipoles found: the last solution held), NO_SOLUTION (none found
yet: zeros). After a failed step the allocator retries from one point only — the smallest-peak
dipoles that met the constraints, else where it started — with short feasibility and descent
phases and no restarts, until a step succeeds: a failing step stays cheap.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np

from modelbase.names import element_name
from orbit_plant.attitude import cross
from orbit_plant.electromagnetics import PairGeometry

from .formulas import ANGULAR, BAD_F, BAD_R, COMMAND_OK, LINEAR, MAX_COMMAND, MAX_POSITION, command_check
from .kkt import warm_solve
from .objectives import OBJECTIVES
from .problem import Attempt, Problem
from .settings import AllocatorSettings
from .unknowns import Unknowns

SOLVED, HELD, NO_SOLUTION, FEASIBLE = 0, 1, 2, 3
REALISED = (SOLVED, FEASIBLE)   # the statuses whose dipoles realise the command
STATUS_DESCRIPTION = "0 solved, 1 held the last solution, 2 no solution yet, 3 feasible (constraints met, minimum " \
                     "not reached)"
MAX_RESIDUAL = 1e300    # the residual of a held solution where it cannot be evaluated (never inf or NaN)


@dataclass
class Allocation:
    """Result of one allocation (frame I)."""

    mu_sin: np.ndarray          # (M, 3) A·m²: one row per satellite and AC frequency it uses (unknowns.Unknowns;
    mu_cos: np.ndarray          # (M, 3) A·m²   one frequency: (n, 3))
    residual: float             # max relative constraint error over satellites 2..n (see DipoleAllocator.residual)
    iterations: int
    status: int                 # SOLVED, HELD, NO_SOLUTION, FEASIBLE
    message: str = ""
    multipliers: np.ndarray | None = None   # KKT multipliers of the physical constraints


def _lapack_safe(solve, *args) -> Attempt | None:
    """``solve(*args)``, or None where LAPACK fails on its iterates (non-finite values)."""
    try:
        return solve(*args)
    except np.linalg.LinAlgError:
        return None


def _flat(a: Allocation) -> np.ndarray:
    return np.concatenate((a.mu_sin.ravel(), a.mu_cos.ravel()))


@dataclass(frozen=True)
class WarmStart:
    """What the next solve continues from: the last solution (its dipoles and multipliers), the
    predictor's previous point ``(x, multipliers)`` of the solution before it (None unless ``last``
    continued it), and after a failed step the point to retry from (``retry``, 6n, A·m², frame I;
    None while steps succeed)."""

    last: Allocation | None = None
    previous: tuple[np.ndarray, np.ndarray | None] | None = None
    retry: np.ndarray | None = None

    @cached_property
    def flat_last(self) -> np.ndarray:
        """The last solution as ``x = [μs; μc]`` (6n, A·m², frame I)."""
        return _flat(self.last)

    @cached_property
    def usable(self) -> bool:
        """A previous solution to continue from (not the trivial zero of a zero command)."""
        last = self.last
        return last is not None and last.status in REALISED and bool(np.any(last.mu_sin) or np.any(last.mu_cos))

    def prediction(self):
        """Start ``(x, multipliers)``: the last solution, linearly extrapolated from the previous one if
        there is one (commands change smoothly, so this predictor leaves a second-order residual)."""
        x, nu = self.flat_last, self.last.multipliers
        if self.previous is not None:
            x_prev, nu_prev = self.previous
            x = 2.0 * x - x_prev
            if nu_prev is not None and nu is not None:
                nu = 2.0 * nu - nu_prev
        return x, nu

    def after(self, solution: Allocation, continued: bool) -> WarmStart:
        """The memory once ``solution`` is accepted (``continued``: from this memory's prediction)."""
        return WarmStart(solution, (self.flat_last, self.last.multipliers) if continued else None)

    def to_json(self) -> dict:
        def pack(x):
            return None if x is None else np.asarray(x).tolist()
        last, previous = self.last, self.previous
        return {"last": None if last is None else [pack(last.mu_sin), pack(last.mu_cos), last.residual,
                                                   last.iterations, last.status, last.message,
                                                   pack(last.multipliers)],
                "previous": None if previous is None else [pack(previous[0]), pack(previous[1])],
                "retry": pack(self.retry)}

    @classmethod
    def from_json(cls, state: dict) -> WarmStart:
        def unpack(x):
            return None if x is None else np.asarray(x, dtype=float)
        last, previous = state.get("last"), state.get("previous")
        return cls(None if last is None else Allocation(unpack(last[0]), unpack(last[1]), last[2], last[3],
                                                        last[4], last[5], unpack(last[6])),
                   None if previous is None else (unpack(previous[0]), unpack(previous[1])),
                   unpack(state["retry"]))


class DipoleAllocator:
    """Stateful allocator of ``n`` satellites: warm starts from the previous solution (:attr:`warm`),
    tries seeded random restarts if that fails, holds the last solution if all fail (and then, until
    a step succeeds, retries from it without restarts).

    ``settings.mu_max`` bounds the peak dipole of every coil axis, ``sqrt(μs_j,k² + μc_j,k²)`` (A·m²);
    ``settings.tolerance`` is the largest accepted relative residual (see :meth:`residual`).
    """

    def __init__(self, n: int, settings: AllocatorSettings = AllocatorSettings()):
        settings.validate()
        self.n, self.settings = n, settings
        self.objective = OBJECTIVES[settings.objective]()
        self.unknowns = Unknowns.of(n, settings.multiplexing)
        self.warm = WarmStart()

    # -- warm-start state (JSON-friendly, for FMU rollback) ----------------------------------
    def state(self) -> dict:
        """The warm-start memory: last solution and the predictor's previous point."""
        return self.warm.to_json()

    def restore(self, state: dict) -> None:
        self.warm = WarmStart.from_json(state)

    # -- evaluation --------------------------------------------------------------------------
    def residual(self, g: PairGeometry, s, c, f_cmd, tau_cmd) -> float:
        """``max(|Δf|∞ d̄, |Δτ|∞) / max(|f_cmd|∞ d̄, |τ_cmd|∞)`` over satellites 2..n (satellite 1
        follows from conservation), d̄ the mean separation (objective 1: forces only).

        Parameters
        ----------
        g : PairGeometry
            The positions (frame I).
        s, c : ndarray (M, 3)
            Sine and cosine rows, A·m², frame I (:mod:`~dipole_allocator.unknowns`).
        f_cmd, tau_cmd : ndarray (n, 3)
            Commanded forces (N) and torques (N·m), frame I.

        Returns
        -------
        float
            Dimensionless.
        """
        f, t = self.unknowns.averaged(g, s, c)
        return self.objective.metric(g, f, t, f_cmd, tau_cmd)

    def _peak(self, s, c) -> float:
        return self.unknowns.peak(s, c)

    # -- public ------------------------------------------------------------------------------
    def solve(self, r: np.ndarray, f_cmd: np.ndarray, tau_cmd: np.ndarray) -> Allocation:
        """Dipoles realising the commands.

        Parameters
        ----------
        r : array_like (n, 3)
            Positions, m, frame I.
        f_cmd, tau_cmd : array_like (n, 3)
            Commanded forces (N) and torques (N·m), frame I.

        Returns
        -------
        Allocation
            mu_sin, mu_cos (M, 3; one frequency (n, 3)), A·m², frame I, with residual and status.
        """
        r, f_cmd, tau_cmd = (np.ascontiguousarray(a, dtype=float) for a in (r, f_cmd, tau_cmd))
        if self.warm.usable and self.warm.retry is None:
            solution = self._warm_solve(r, f_cmd, tau_cmd)
            if solution is not None:
                return solution
        g = PairGeometry(r)
        reason = self._check_command(r, f_cmd, tau_cmd)
        if reason is not None:   # (a bad input: the next step starts as it would have)
            return self._hold(g, f_cmd, tau_cmd, 0, reason)
        if self.objective.command_scale(g, f_cmd, tau_cmd) == 0.0:
            zeros = np.zeros((self.unknowns.count, 3))
            self.warm = WarmStart(Allocation(zeros, zeros.copy(), 0.0, 0, SOLVED), self.warm.previous)
            return self.warm.last
        problem = Problem.of(g, f_cmd, tau_cmd, self.objective, self.settings)
        mu_max, tolerance = self.settings.mu_max, self.settings.tolerance
        total, best, tried = 0, None, 0   # best: (peak, x) of the smallest-peak point meeting the constraints
        retrying = self.warm.retry is not None
        for attempt, continued, start in self._attempts(problem, self.warm.usable and not retrying, retrying):
            tried += start
            if attempt is None:   # LAPACK failed: a command at the edge of floating point (e.g. 1e-300 N)
                continue
            total += attempt.iterations
            if not attempt.ok:
                continue
            s, c, res = attempt.mu_sin, attempt.mu_cos, attempt.residual
            if res <= tolerance and self._peak(s, c) <= mu_max:
                solution = Allocation(s.copy(), c.copy(), res, total, SOLVED if attempt.minimum else FEASIBLE,
                                      multipliers=attempt.multipliers)
                self.warm = self.warm.after(solution, continued)
                return solution
            if res <= tolerance and (best is None or self._peak(s, c) < best[0]):
                best = (self._peak(s, c), attempt.x)
        message = self._failure(tried, None if best is None else best[0], retrying)
        held = self._hold(g, f_cmd, tau_cmd, total, message)
        self.warm = replace(self.warm, retry=best[1] if best is not None else self._retry_point(problem))
        return held

    def _warm_solve(self, r, f_cmd, tau_cmd) -> Allocation | None:
        """The compiled warm path (:func:`~dipole_allocator.kkt.warm_solve`): the solution if it
        succeeds, else None (then :meth:`solve` starts again in Python, with the same result)."""
        warm, n, unknowns = self.warm, self.n, self.unknowns
        nu_last = warm.last.multipliers
        if nu_last is None:   # (a restored state without multipliers: Python's least-squares start)
            return None
        x_previous, nu_previous = warm.previous if warm.previous is not None else (None, None)
        sets, nu = np.empty((unknowns.column.shape[0], n, 3)), np.empty(nu_last.size)
        solved, iterations, residual = warm_solve(
            self.objective.code, self.objective.regularisation, self.settings.tolerance, self.settings.mu_max,
            r, f_cmd, tau_cmd, warm.flat_last, nu_last, x_previous is not None,
            warm.flat_last if x_previous is None else x_previous, nu_last if nu_previous is None else nu_previous,
            nu_previous is not None, unknowns.column, sets, nu)
        if not solved:
            return None
        s, c = unknowns.rows_of(sets)
        solution = Allocation(s, c, float(residual), int(iterations), SOLVED, multipliers=nu)
        self.warm = warm.after(solution, True)
        return solution

    def _check_command(self, r, f_cmd, tau_cmd) -> str | None:
        """Why the command cannot be allocated (non-finite, beyond :data:`~dipole_allocator.formulas.MAX_POSITION`
        or :data:`~dipole_allocator.formulas.MAX_COMMAND`, or not conserving momentum), or None
        (:func:`~dipole_allocator.formulas.command_check`)."""
        verdict, j, k = command_check(self.objective.code, r, f_cmd, tau_cmd)
        if verdict == COMMAND_OK:
            return None
        if verdict == LINEAR:
            return f"command violates linear momentum conservation: sum of f_cmd = {f_cmd.sum(0)} N"
        if verdict == ANGULAR:
            lsum = cross(r, f_cmd).sum(0) + tau_cmd.sum(0)
            return f"command violates angular momentum conservation: sum of r x f_cmd + tau_cmd = {lsum} N.m"
        name, value, limit, unit = {BAD_R: ("r", r, MAX_POSITION, "m"), BAD_F: ("f_cmd", f_cmd, MAX_COMMAND, "N")}.get(
            verdict, ("tau_cmd", tau_cmd, MAX_COMMAND, "N.m"))
        return (f"{element_name(name, (j + 1, k + 1))} = {float(value[j, k])!r} {unit} is "
                + ("not finite" if not np.isfinite(value[j, k]) else f"beyond {limit:g} {unit} in magnitude "
                   f"(the solver's floating-point range)") + f" (satellite {j + 1})")

    def _failure(self, tried: int, best: float | None, retrying: bool) -> str:
        """Why no allocation was accepted: the smallest peak dipole of the points meeting the
        constraints (``best``, A·m²) if there were any, else that none was found."""
        mu_max, tolerance = self.settings.mu_max, self.settings.tolerance
        if best is not None:
            reason = (f"no dipoles within mu_max = {mu_max:.4g} A.m2 realise the command: the smallest found "
                      f"needs a peak dipole of {best:.4g} A.m2")
        else:
            reason = f"no dipoles found that realise the command to tolerance {tolerance:.3g}"
        return reason + f" (after {tried} start(s){'; retrying from the held solution' if retrying else ''})"

    def _attempts(self, problem: Problem, warm: bool, retrying: bool):
        """``(attempt, continued, start)`` from each start in turn (attempt None: LAPACK failed); where
        SLSQP globalised them, then the globalised path from the first start (``start`` False: not a
        new start)."""
        objective, first = self.objective, None
        for index, (x0, nu0) in enumerate(self._starts(problem, warm)):
            first = x0 if first is None else first
            continued = warm and index == 0
            yield _lapack_safe(objective.solve_from, problem, x0, nu0, continued, retrying), continued, True
        if first is not None and objective.uses_slsqp(problem, retrying):
            yield _lapack_safe(objective.globalise, problem, first, retrying), warm, False

    def _retry_point(self, problem: Problem) -> np.ndarray | None:
        """Where a failed step that met the constraints nowhere retries from: the point it retried
        from, else the warm prediction, else the first random start; None with ``restarts`` = 0 and
        neither (the next step starts as this one did: with no start at all)."""
        if self.warm.retry is not None:
            return self.warm.retry
        if self.warm.usable:
            return self.warm.prediction()[0]
        return next((x0 for x0, _ in self._random_starts(problem, min(1, self.settings.restarts))), None)

    def _starts(self, problem: Problem, warm: bool):
        """``(x0, multipliers)``: after a failed step its retry point alone; else the warm prediction
        first, then seeded random starts scaled to the commanded force (lazily)."""
        if self.warm.retry is not None:
            yield self.warm.retry, None
            return
        if warm:
            yield self.warm.prediction()
        yield from self._random_starts(problem, self.settings.restarts)

    def _random_starts(self, problem: Problem, count: int):
        """``count`` seeded random starts ``(x0, None)`` scaled to the commanded force (lazily)."""
        rng = np.random.default_rng(self.settings.seed)
        target = np.abs(problem.f_cmd).max()
        for _ in range(count):
            sets = rng.normal(size=(2, self.unknowns.count, 3))
            f, _ = self.unknowns.averaged(problem.g, sets[0], sets[1])
            achieved = np.abs(f).max()
            scale = np.sqrt(target / achieved) if target > 0.0 and achieved > 0.0 else problem.scaling.dipole
            yield scale * sets.ravel(), None

    def _hold(self, g, f_cmd, tau_cmd, iterations, message) -> Allocation:
        """The last solution held, or zeros without one."""
        last = self.warm.last
        if last is not None:
            s, c = last.mu_sin, last.mu_cos
            res = self.residual(g, s, c, f_cmd, tau_cmd) if np.all(np.abs(f_cmd) <= MAX_COMMAND) else MAX_RESIDUAL
            return Allocation(s.copy(), c.copy(), float(np.fmin(res, MAX_RESIDUAL)), iterations, HELD, message)
        zeros = np.zeros((self.unknowns.count, 3))
        return Allocation(zeros, zeros.copy(), 1.0, iterations, NO_SOLUTION, message)
