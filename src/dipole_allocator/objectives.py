"""The allocation's two objectives (paper eqs. 3-2-1-2, 4-1), as hooks of the one Newton loop.

* :class:`MinNorm` (objective 0, proposed law): min ½|x̂|² s.t. the forces and torques of
  satellites 2..n;
* :class:`MinTorque` (objective 1, conventional law): min ½|τ̂|² + ½ε|x̂|² over all n satellites
  s.t. the forces of satellites 2..n.

:class:`Objective` holds what they share: the force constraints, a minimum-norm quadratic (exact
Newton steps), and the cold start, SLSQP on the minimum norm (:mod:`~dipole_allocator.slsqp`)
refined by Newton.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from orbit_plant.attitude import cross
from orbit_plant.electromagnetics import PairGeometry

from .newton import newton_kkt
from .null_space import lowest_curvature_direction, reduced_min_eigenvalue
from .problem import Attempt, Problem
from .settings import MIN_NORM, MIN_TORQUE
from .slsqp import slsqp_min_norm

# A command may miss momentum conservation by this much (relative), e.g. one computed for positions
# one step old (Jacobi stepping): satellites 2..n get the command, satellite 1 the difference.
CONSERVATION_TOLERANCE = 1e-3
# objective 1 minimises Σ|τ̂|² + ε|x̂|² (scaled units): the minimum-torque solutions form a manifold,
# and ε picks the smallest dipoles on it; a cold start reaches ε along this homotopy
MIN_TORQUE_REGULARISATION = 3e-3
MIN_TORQUE_HOMOTOPY = (1.0, 0.3, 0.1, 0.03, 0.01, MIN_TORQUE_REGULARISATION)
HOMOTOPY_ITERATIONS = 300   # per stage: the quartic objective is flat, the globalised steps short
INERTIA_MARGIN = 1e-3   # globalised objective-1 Newton steps keep the reduced Hessian ≥ this
TRACKING_MARGIN = 1e-3  # warm objective-1 Newton steps keep it ≥ this·ε (near-exact: fast when tracking)
ESCAPE_STEP = 0.1       # step off a saddle of objective 1, relative to max(1, |x̂|∞)


def full_step(x, dx, nu, dnu, objective_grad, local, res_hat, shrink) -> float:
    """Step length of an exact Newton step: as proposed."""
    return shrink


class Objective:
    """Minimum ½|x̂|² subject to the forces of satellites 2..n (the part both objectives share)."""

    flat_curvature = 0.0   # reduced-Hessian curvature this small counts as flat (second-order check)

    # -- constraints -------------------------------------------------------------------------
    def command_scale(self, g: PairGeometry, f_cmd, tau_cmd) -> float:
        """Size of the constrained command: ``|f_cmd|∞ d̄`` (N·m)."""
        return float(np.abs(f_cmd).max() * g.mean_separation)

    def row_scale(self, force: float, length: float, m3: int) -> np.ndarray:
        """Scale of each constraint row (:class:`~dipole_allocator.scaling.Scaling`)."""
        return np.full(m3, 1.0 / force)

    def residuals(self, f, t, Jf_all, Jt_all, f_cmd, tau_cmd):
        """Constraint residuals and Jacobian (rows × 6n), satellites 2..n, physical units."""
        return (f - f_cmd)[1:].ravel(), Jf_all[3:]

    def error(self, g: PairGeometry, f, t, f_cmd, tau_cmd) -> float:
        """Constraint error of averaged force ``f`` and torque ``t``: ``|Δf|∞ d̄`` over satellites 2..n (N·m)."""
        return np.abs(f - f_cmd)[1:].max() * g.mean_separation

    def metric(self, g: PairGeometry, f, t, f_cmd, tau_cmd) -> float:
        """Relative residual, :meth:`error` / :meth:`command_scale` (satellite 1 follows from conservation)."""
        error, scale = self.error(g, f, t, f_cmd, tau_cmd), self.command_scale(g, f_cmd, tau_cmd)
        return float(error / scale) if scale > 0.0 else float(error)

    def momentum_violation(self, g: PairGeometry, r, f_cmd, tau_cmd) -> str | None:
        """Why the command cannot be met (beyond linear momentum, checked by the allocator), or None."""
        return None

    # -- Newton hooks (scaled units) ---------------------------------------------------------
    def gradient(self, problem: Problem, x, t, Jt_all):
        """(∇φ at x̂, what the other hooks need of this point)."""
        return x, None

    def hessian(self, local, eye) -> np.ndarray:
        """∇²φ (a new array: the loop adds the constraints' terms in place)."""
        return eye * 1.0

    def torque_weights(self, problem: Problem, local, torque_multipliers) -> np.ndarray:
        """β (n, 3) of the Lagrangian's torque terms Σ β_j·τ_j (physical units)."""
        return np.zeros((problem.n, 3))

    def correct_inertia(self, H, J_hat, eye, tracking: bool) -> np.ndarray:
        return H

    def line_search(self, problem: Problem):
        """Step-length rule of one Newton solve (a fresh one per solve)."""
        return full_step

    def escape_saddle(self, problem: Problem, saddle: Attempt, x, H, J_hat) -> Attempt:
        """Converged to ``saddle`` (not a minimum): what to return."""
        return saddle

    # -- strategy ----------------------------------------------------------------------------
    def solve_from(self, problem: Problem, x0: np.ndarray, nu0: np.ndarray | None, warm: bool) -> Attempt:
        """From ``x0`` (6n, A·m²): ``warm`` (continuing the previous minimum, multipliers ``nu0``),
        Newton first; else, or if that fails, SLSQP on the minimum norm then :meth:`refine`."""
        if warm:  # fast path: Newton on the KKT conditions from the previous minimum
            attempt = newton_kkt(problem, x0, nu0, tracking=True)
            if attempt.ok:
                return attempt
            attempt = self.retry_warm(problem, x0, nu0, attempt)
            if attempt is not None:
                return attempt
        start = slsqp_min_norm(problem, x0)
        if not start.ok:
            return start
        return self.refine(problem, start)

    def retry_warm(self, problem: Problem, x0, nu0, failed: Attempt) -> Attempt | None:
        """A second try from the warm start after ``failed``, or None (go cold)."""
        return None

    def refine(self, problem: Problem, start: Attempt) -> Attempt:
        """Newton from the SLSQP minimum-norm point ``start``."""
        attempt = newton_kkt(problem, np.concatenate((start.mu_sin.ravel(), start.mu_cos.ravel())))
        return replace(attempt, iterations=start.iterations + attempt.iterations)


class MinNorm(Objective):
    """Objective 0: minimum |x|² subject to the forces and torques of satellites 2..n."""

    def command_scale(self, g, f_cmd, tau_cmd) -> float:
        """``max(|f_cmd|∞ d̄, |τ_cmd|∞)`` (N·m)."""
        return float(max(super().command_scale(g, f_cmd, tau_cmd), np.abs(tau_cmd).max()))

    def row_scale(self, force, length, m3) -> np.ndarray:
        return np.concatenate((super().row_scale(force, length, m3), np.full(m3, 1.0 / (force * length))))

    def residuals(self, f, t, Jf_all, Jt_all, f_cmd, tau_cmd):
        res, J = super().residuals(f, t, Jf_all, Jt_all, f_cmd, tau_cmd)
        return np.concatenate((res, (t - tau_cmd)[1:].ravel())), np.concatenate((J, Jt_all[3:]))

    def error(self, g, f, t, f_cmd, tau_cmd) -> float:
        """Also the torques: ``max(|Δf|∞ d̄, |Δτ|∞)`` over satellites 2..n (N·m)."""
        return max(super().error(g, f, t, f_cmd, tau_cmd), np.abs(t - tau_cmd)[1:].max())

    def momentum_violation(self, g, r, f_cmd, tau_cmd) -> str | None:
        """Angular momentum: ``Σ (r × f_cmd + τ_cmd) = 0`` to CONSERVATION_TOLERANCE."""
        lsum = cross(r, f_cmd).sum(0) + tau_cmd.sum(0)
        if np.abs(lsum).max() > CONSERVATION_TOLERANCE * self.command_scale(g, f_cmd, tau_cmd):
            return f"command violates angular momentum conservation: sum of r x f_cmd + tau_cmd = {lsum} N.m"
        return None

    def torque_weights(self, problem, local, torque_multipliers) -> np.ndarray:
        beta = np.zeros((problem.n, 3))
        beta[1:] = torque_multipliers.reshape(problem.n - 1, 3)
        return beta


@dataclass(frozen=True)
class MinTorque(Objective):
    """Objective 1: min φ = ½|τ̂|² + ½ε|x̂|², τ̂ = τ/T_s on all n satellites, subject to the forces.

    φ's exact Hessian is J_τ̂ᵀJ_τ̂ + Σ τ̂_i ∇²τ̂_i + εE. φ is nearly flat: Newton steps lift the
    reduced Hessian to INERTIA_MARGIN (globalised, slow) or, tracking a nearby minimum, to
    TRACKING_MARGIN·ε (fast), and backtrack on an ℓ1 merit. The path of minima meets pitchforks (a
    minimum turns into a saddle between two new ones): converged to a saddle, Newton escapes once
    along the negative curvature. A cold start follows the homotopy MIN_TORQUE_HOMOTOPY in ε.
    """

    regularisation: float = MIN_TORQUE_REGULARISATION   # ε

    @property
    def flat_curvature(self) -> float:
        """φ is flat to within ε in many directions: curvature noise below ε/100 is flat."""
        return 0.01 * self.regularisation

    def value(self, tau_hat, x) -> float:
        """φ at x̂ with scaled torques τ̂ (3n)."""
        return 0.5 * tau_hat @ tau_hat + 0.5 * self.regularisation * x @ x

    def gradient(self, problem, x, t, Jt_all):
        T_s = problem.scaling.torque
        tau_hat = t.ravel() / T_s
        Jt_hat = Jt_all * (problem.scaling.dipole / T_s)
        return Jt_hat.T @ tau_hat + self.regularisation * x, (tau_hat, Jt_hat)

    def hessian(self, local, eye) -> np.ndarray:
        _, Jt_hat = local
        return eye * self.regularisation + Jt_hat.T @ Jt_hat

    def torque_weights(self, problem, local, torque_multipliers) -> np.ndarray:
        """Σ τ̂_i ∇²τ̂_i, in physical second derivatives."""
        tau_hat, _ = local
        return tau_hat.reshape(problem.n, 3) / problem.scaling.torque

    def correct_inertia(self, H, J_hat, eye, tracking: bool) -> np.ndarray:
        """Descend to a minimum, not a saddle of the quartic: reduced Hessian ≥ the margin."""
        lowest = reduced_min_eigenvalue(H, J_hat)   # (≈ 0 always: the phase symmetry)
        floor = TRACKING_MARGIN * self.regularisation if tracking else INERTIA_MARGIN
        if lowest < floor:
            H = H + (floor - lowest) * eye
        return H

    def line_search(self, problem):
        return L1Merit(problem, self)

    def escape_saddle(self, problem, saddle, x, H, J_hat) -> Attempt:
        x_out = x + ESCAPE_STEP * max(1.0, np.abs(x).max()) * lowest_curvature_direction(H, J_hat)
        attempt = newton_kkt(problem, x_out * problem.scaling.dipole, saddle.multipliers,
                             max_iterations=HOMOTOPY_ITERATIONS, escape=False)
        return replace(attempt, iterations=saddle.iterations + attempt.iterations)

    def retry_warm(self, problem, x0, nu0, failed) -> Attempt | None:
        """The minimum moved far or vanished: globalised Newton from the same start."""
        attempt = newton_kkt(problem, x0, nu0, max_iterations=HOMOTOPY_ITERATIONS)
        return replace(attempt, iterations=failed.iterations + attempt.iterations) if attempt.ok else None

    def refine(self, problem, start) -> Attempt:
        """Homotopy ε = 1 → MIN_TORQUE_REGULARISATION from the minimum norm subject to the forces; an
        intermediate stage's last iterate seeds the next."""
        s, c, total = start.mu_sin, start.mu_cos, start.iterations
        for regularisation in MIN_TORQUE_HOMOTOPY:
            attempt = newton_kkt(problem.with_objective(replace(self, regularisation=regularisation)),
                                 np.concatenate((s.ravel(), c.ravel())), max_iterations=HOMOTOPY_ITERATIONS)
            s, c, total = attempt.mu_sin, attempt.mu_cos, total + attempt.iterations
        return replace(attempt, iterations=total)


class L1Merit:
    """Backtracking on φ + ρ|ĉ|₁, ρ above the largest multiplier (kept over one Newton solve)."""

    def __init__(self, problem: Problem, objective: MinTorque):
        self.problem, self.objective, self.rho = problem, objective, 0.0

    def __call__(self, x, dx, nu, dnu, objective_grad, local, res_hat, shrink) -> float:
        problem, objective = self.problem, self.objective
        tau_hat, _ = local
        self.rho = rho = max(self.rho, 1.1 * np.abs(nu + dnu).max())
        merit = objective.value(tau_hat, x) + rho * np.abs(res_hat).sum()
        slope = objective_grad @ dx - rho * np.abs(res_hat).sum()
        for _ in range(20):
            x_try = x + shrink * dx
            r_t, _, _, t_t, _ = problem.constraints(*problem.dipoles(x_try))
            trial = (objective.value(t_t.ravel() / problem.scaling.torque, x_try)
                     + rho * np.abs(r_t * problem.scaling.rows).sum())
            if trial <= merit + 1e-4 * shrink * min(slope, 0.0):
                break
            shrink *= 0.5
        return shrink


OBJECTIVES = {MIN_NORM: MinNorm, MIN_TORQUE: MinTorque}
