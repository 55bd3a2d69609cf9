"""AC dipole allocation ("dipole inversion", paper eqs. 3-2-1-2, 4-1; shared/spec/model.md).

Unknowns ``x = [μs_1 … μs_n, μc_1 … μc_n]`` (6n, A·m², frame I). With the averaged model of
:mod:`orbit_plant.electromagnetics` (μdc does not interact with the AC parts on average):

    f_j(x) = ½ Σ_k [F(μs_k, μs_j) + F(μc_k, μc_j)],   τ_j(x) = ½ Σ_k [μs_j × B(μs_k) + μc_j × B(μc_k)]

* objective 0 (proposed law): minimise |x|² subject to f_j = f_cmd,j and τ_j = τ_cmd,j, j = 2..n;
* objective 1 (conventional law): minimise Σ_j |τ_j|² subject to f_j = f_cmd,j, j = 2..n.

Satellite 1 then follows from Σ f = 0 and Σ (r × f + τ) = 0, so a command must satisfy them (to
``CONSERVATION_TOLERANCE``); the residual is measured on satellites 2..n. The constraints are bilinear: Jacobians and the exact
Lagrangian Hessian come from the bilinear forms Φ, Γ of :class:`PairGeometry`. The sine and cosine
sets decouple and each is invariant under a common rotation of the (μs, μc) phase, so the
minimum-norm solutions form a one-parameter family; a small Levenberg term keeps the Newton-KKT
matrix regular and makes warm-started solutions follow the family continuously.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from orbit_plant.attitude import cross
from orbit_plant import kernels
from orbit_plant.electromagnetics import PairGeometry
from orbit_plant.errors import ModelInputError
from orbit_plant.kernels import MU0_OVER_4PI

MIN_NORM, MIN_TORQUE = 0, 1
SOLVED, HELD, NO_SOLUTION = 0, 1, 2
# objective 1 minimises Σ|τ̂|² + ε|x̂|² (scaled units): the minimum-torque solutions form a manifold,
# and ε picks the smallest dipoles on it; a cold start reaches ε along this homotopy
MIN_TORQUE_REGULARISATION = 3e-3
MIN_TORQUE_HOMOTOPY = (1.0, 0.3, 0.1, 0.03, 0.01, MIN_TORQUE_REGULARISATION)
HOMOTOPY_ITERATIONS = 300   # per stage: the quartic objective is flat, the globalised steps short
INERTIA_MARGIN = 1e-3   # globalised objective-1 Newton steps keep the reduced Hessian ≥ this
TRACKING_MARGIN = 1e-3  # warm objective-1 Newton steps keep it ≥ this·ε (near-exact: fast when tracking)
ESCAPE_STEP = 0.1       # step off a saddle of objective 1, relative to max(1, |x̂|∞)
# A command may miss momentum conservation by this much (relative), e.g. one computed for positions
# one step old (Jacobi stepping): satellites 2..n get the command, satellite 1 the difference.
CONSERVATION_TOLERANCE = 1e-3


def set_force_torque(g: PairGeometry, s: np.ndarray):
    """Force and torque of dipole sets ``s`` (..., n, 3) on every satellite: ``Σ_k F(s_k, s_j)`` and
    ``s_j × B_j``, each (..., n, 3)."""
    return g.force_torque(s, s)


def set_jacobians(g: PairGeometry, s: np.ndarray):
    """Jacobians of the sets' force and torque, each (..., n, 3, n, 3): ``[j, i, k, p] = ∂(·)_j,i / ∂s_k,p``.

    ``∂f_j/∂s_k = Γ_jk[·, ·, s_j]`` (k ≠ j), ``∂f_j/∂s_j = Σ_k Γ_jk[·, s_k, ·]``;
    ``∂τ_j/∂s_k = s~_j Φ_jk`` (k ≠ j), ``∂τ_j/∂s_j = −B~_j`` with ``B_j = Σ_k Φ_jk s_k``
    (:func:`orbit_plant.kernels.set_jacobians`).
    """
    n = s.shape[-2]
    sets = np.ascontiguousarray(np.reshape(s, (-1, n, 3)), dtype=float)
    Jf, Jt = np.empty((sets.shape[0], n, 3, n, 3)), np.empty((sets.shape[0], n, 3, n, 3))
    kernels.set_jacobians(g.r_N, sets, Jf, Jt)
    batch = s.shape[:-2]
    return Jf.reshape(batch + (n, 3, n, 3)), Jt.reshape(batch + (n, 3, n, 3))


def set_hessian(g: PairGeometry, alpha: np.ndarray, beta: np.ndarray) -> np.ndarray:
    """Hessian (3n × 3n) of ``Σ_j α_j·f_j(s) + β_j·τ_j(s)`` for one set (constant: bilinear).

    ``Σ_j α_j·f_j + β_j·τ_j = Σ_{j,k} s_kᵀ W_jk s_j`` with ``W_jk = Γ_jk[α_j, ·, ·] + Φ_jk β~_j``
    (:func:`orbit_plant.kernels.set_hessian`).
    """
    n = alpha.shape[0]
    H = np.empty((3 * n, 3 * n))
    kernels.set_hessian(g.r_N, np.ascontiguousarray(alpha, dtype=float), np.ascontiguousarray(beta, dtype=float), H)
    return H


def null_space(J: np.ndarray) -> np.ndarray:
    """Orthonormal basis Z of null(J) for a full-row-rank J (rows < columns)."""
    Q, _ = np.linalg.qr(J.T, mode="complete")
    return Q[:, J.shape[0]:]


def reduced_min_eigenvalue(H: np.ndarray, J: np.ndarray) -> float:
    """Smallest eigenvalue of the reduced Hessian ZᵀHZ on null(J)."""
    Z = null_space(J)
    return float(np.linalg.eigvalsh(Z.T @ H @ Z)[0])


def lowest_curvature_direction(H: np.ndarray, J: np.ndarray) -> np.ndarray:
    """Unit vector in null(J) along the reduced Hessian's lowest eigenvalue."""
    Z = null_space(J)
    return Z @ np.linalg.eigh(Z.T @ H @ Z)[1][:, 0]


def is_local_minimum(H: np.ndarray, J: np.ndarray, tol: float = 1e-8, atol: float = 0.0) -> bool:
    """Second-order condition: the Lagrangian Hessian is positive semi-definite on null(J), to
    ``tol·max(1, |H|) + atol``."""
    Z = null_space(J)
    try:
        np.linalg.cholesky(Z.T @ H @ Z + (tol * max(1.0, np.abs(H).max()) + atol) * np.eye(Z.shape[1]))
    except np.linalg.LinAlgError:
        return False
    return True


@dataclass
class Allocation:
    """Result of one allocation (frame I)."""

    mu_sin: np.ndarray          # (n, 3) A·m²
    mu_cos: np.ndarray          # (n, 3) A·m²
    residual: float             # max relative constraint error over all n satellites
    iterations: int
    status: int                 # SOLVED, HELD, NO_SOLUTION
    message: str = ""
    multipliers: np.ndarray | None = None   # KKT multipliers of the physical constraints (objective 0)


class DipoleAllocator:
    """Stateful allocator: warm starts from the previous solution, re-initialises on failure.

    ``mu_max`` bounds the peak dipole of every coil axis, ``sqrt(μs_j,k² + μc_j,k²)`` (A·m²);
    ``tolerance`` is the largest accepted relative residual (see :meth:`residual`).
    """

    def __init__(self, n: int, objective: int = MIN_NORM, mu_max: float = 1e6, tolerance: float = 1e-9,
                 max_iterations: int = 30, restarts: int = 16, seed: int = 0):
        if objective not in (MIN_NORM, MIN_TORQUE):
            raise ModelInputError(f"objective = {objective} must be 0 (minimum dipole norm) or 1 (minimum torque)")
        if not (np.isfinite(mu_max) and mu_max > 0.0):
            raise ModelInputError(f"mu_max = {mu_max!r} A.m2 must be finite and positive")
        if not (np.isfinite(tolerance) and 0.0 < tolerance < 1.0):
            raise ModelInputError(f"tolerance = {tolerance!r} must lie in (0, 1)")
        self.n, self.objective, self.mu_max, self.tolerance = n, objective, mu_max, tolerance
        self.max_iterations, self.restarts, self.seed = max_iterations, restarts, seed
        self.last: Allocation | None = None
        self._multipliers: np.ndarray | None = None
        self._residual: float | None = None      # all-satellite residual of the last Newton solve
        self._previous = None                     # (x, multipliers) before self.last, for the predictor
        self._warm_multipliers = None

    # -- warm-start state (JSON-friendly, for FMU rollback) ----------------------------------
    def state(self) -> dict:
        """The warm-start memory: last solution and the predictor's previous point."""
        def pack(x):
            return None if x is None else np.asarray(x).tolist()
        last = self.last
        return {"last": None if last is None else [pack(last.mu_sin), pack(last.mu_cos), last.residual,
                                                   last.iterations, last.status, last.message,
                                                   pack(last.multipliers)],
                "previous": None if self._previous is None else [pack(self._previous[0]), pack(self._previous[1])]}

    def restore(self, state: dict) -> None:
        def unpack(x):
            return None if x is None else np.asarray(x, dtype=float)
        last = state.get("last")
        self.last = None if last is None else Allocation(unpack(last[0]), unpack(last[1]), last[2], last[3],
                                                         last[4], last[5], unpack(last[6]))
        previous = state.get("previous")
        self._previous = None if previous is None else (unpack(previous[0]), unpack(previous[1]))

    # -- evaluation --------------------------------------------------------------------------
    def residual(self, g: PairGeometry, s, c, f_cmd, tau_cmd) -> float:
        """``max(|Δf|∞ d̄, |Δτ|∞) / max(|f_cmd|∞ d̄, |τ_cmd|∞)`` over satellites 2..n (satellite 1
        follows from conservation), d̄ the mean separation (objective 1: forces only)."""
        f, t = set_force_torque(g, np.stack((s, c)))
        return self._metric(g, 0.5 * (f[0] + f[1]), 0.5 * (t[0] + t[1]), f_cmd, tau_cmd)

    def _metric(self, g, f, t, f_cmd, tau_cmd) -> float:
        d_ref = self._d_ref(g)
        df = np.abs(f - f_cmd)[1:].max() * d_ref
        scale = np.abs(f_cmd).max() * d_ref
        if self.objective == MIN_NORM:
            df = max(df, np.abs(t - tau_cmd)[1:].max())
            scale = max(scale, np.abs(tau_cmd).max())
        return float(df / scale) if scale > 0.0 else float(df)

    @staticmethod
    def _d_ref(g: PairGeometry) -> float:
        return g.mean_separation

    def _peak(self, s, c) -> float:
        return float(np.sqrt(s ** 2 + c ** 2).max())

    # -- public ------------------------------------------------------------------------------
    def solve(self, r: np.ndarray, f_cmd: np.ndarray, tau_cmd: np.ndarray) -> Allocation:
        """Dipoles realising the commands at positions ``r`` (all (n, 3), frame I)."""
        n = self.n
        g = PairGeometry(r)
        problem = self._check_command(g, r, f_cmd, tau_cmd)
        if problem is None and self._command_scale(f_cmd, tau_cmd, g) == 0.0:
            self._multipliers = None
            return self._accept(np.zeros((n, 3)), np.zeros((n, 3)), 0.0, 0)
        starts = () if problem else self._starts(g, f_cmd, tau_cmd)
        total, best, tried = 0, None, 0
        warm = self._warm()
        for index, x0 in enumerate(starts):
            self._residual = None
            s, c, iterations, ok = self._solve_from(g, x0, f_cmd, tau_cmd, warm=warm and index == 0)
            total, tried = total + iterations, tried + 1
            if not ok:
                continue
            res = self._residual if self._residual is not None else self.residual(g, s, c, f_cmd, tau_cmd)
            if res <= self.tolerance and self._peak(s, c) <= self.mu_max:
                continued = warm and index == 0
                self._previous = ((np.concatenate((self.last.mu_sin.ravel(), self.last.mu_cos.ravel())),
                                   self.last.multipliers) if continued else None)
                return self._accept(s, c, res, total)
            best = best or f"residual {res:.3g}, peak dipole {self._peak(s, c):.4g} A.m2"
        if problem is None:
            problem = (f"no solution within mu_max = {self.mu_max:.4g} A.m2 and tolerance {self.tolerance:.3g} "
                       f"after {tried} start(s)" + (f" (best: {best})" if best else ""))
        return self._hold(g, f_cmd, tau_cmd, total, problem)

    def _check_command(self, g, r, f_cmd, tau_cmd) -> str | None:
        """Why the command cannot be allocated (non-finite, or not conserving momentum), or None."""
        if not (np.isfinite(r).all() and np.isfinite(f_cmd).all() and np.isfinite(tau_cmd).all()):
            for name, value in (("r", r), ("f_cmd", f_cmd), ("tau_cmd", tau_cmd)):
                bad = np.argwhere(~np.isfinite(value))
                if bad.size:
                    j, k = bad[0]
                    return f"{name}[{j + 1},{k + 1}] = {float(value[j, k])!r} is not finite (satellite {j + 1})"
        f_max = np.abs(f_cmd).max()
        if np.abs(f_cmd.sum(0)).max() > CONSERVATION_TOLERANCE * f_max:
            return f"command violates linear momentum conservation: sum of f_cmd = {f_cmd.sum(0)} N"
        if self.objective == MIN_NORM:
            lsum = cross(r, f_cmd).sum(0) + tau_cmd.sum(0)
            scale = max(f_max * g.mean_separation, np.abs(tau_cmd).max())
            if np.abs(lsum).max() > CONSERVATION_TOLERANCE * scale:
                return (f"command violates angular momentum conservation: sum of r x f_cmd + tau_cmd = "
                        f"{lsum} N.m")
        return None

    def _command_scale(self, f_cmd, tau_cmd, g) -> float:
        scale = np.abs(f_cmd).max() * self._d_ref(g)
        return float(max(scale, np.abs(tau_cmd).max()) if self.objective == MIN_NORM else scale)

    def _starts(self, g, f_cmd, tau_cmd):
        """Warm start first (linearly extrapolated from the last two continued solutions: commands
        change smoothly, so this predictor leaves a second-order residual), then seeded random
        starts scaled to the commanded force (lazily)."""
        n = self.n
        if self._warm():
            x = np.concatenate((self.last.mu_sin.ravel(), self.last.mu_cos.ravel()))
            self._warm_multipliers = self.last.multipliers
            if self._previous is not None:
                x_prev, nu_prev = self._previous
                x = 2.0 * x - x_prev
                if nu_prev is not None and self.last.multipliers is not None:
                    self._warm_multipliers = 2.0 * self.last.multipliers - nu_prev
            yield x
        rng = np.random.default_rng(self.seed)
        target = np.abs(f_cmd).max()
        for _ in range(self.restarts):
            sets = rng.normal(size=(2, n, 3))
            f, _ = set_force_torque(g, sets)
            achieved = np.abs(0.5 * (f[0] + f[1])).max()
            scale = (np.sqrt(target / achieved) if target > 0.0 and achieved > 0.0
                     else self._scales(g, f_cmd, tau_cmd)[2])
            yield scale * sets.ravel()

    def _warm(self) -> bool:
        """A previous solution to continue from (not the trivial zero of a zero command)."""
        last = self.last
        return last is not None and last.status == SOLVED and bool(np.any(last.mu_sin) or np.any(last.mu_cos))

    def _accept(self, s, c, res, iterations) -> Allocation:
        multipliers = self._multipliers
        self._multipliers = None
        self.last = Allocation(s.copy(), c.copy(), res, iterations, SOLVED, multipliers=multipliers)
        return self.last

    def _hold(self, g, f_cmd, tau_cmd, iterations, message) -> Allocation:
        if self.last is not None:
            s, c = self.last.mu_sin, self.last.mu_cos
            res = self.residual(g, s, c, f_cmd, tau_cmd) if np.all(np.isfinite(f_cmd)) else float("inf")
            return Allocation(s.copy(), c.copy(), min(res, 1e300), iterations, HELD, message)
        zeros = np.zeros((self.n, 3))
        return Allocation(zeros, zeros.copy(), 1.0, iterations, NO_SOLUTION, message)

    # -- solvers -----------------------------------------------------------------------------
    def _solve_from(self, g, x0, f_cmd, tau_cmd, warm: bool):
        if warm:  # fast path: Newton on the KKT conditions from the previous minimum
            s, c, iterations, ok = self._newton_kkt(g, x0, f_cmd, tau_cmd, nu0=self._warm_multipliers,
                                                    tracking=True)
            if ok:
                return s, c, iterations, True
            if self.objective == MIN_TORQUE:  # the minimum moved far or vanished: globalised, same start
                s, c, more, ok = self._newton_kkt(g, x0, f_cmd, tau_cmd, nu0=self._warm_multipliers,
                                                  max_iterations=HOMOTOPY_ITERATIONS)
                if ok:
                    return s, c, iterations + more, True
        # cold: SLSQP on the minimum norm (for objective 1 subject to the forces only), then Newton;
        # objective 1 follows a homotopy ε = 1 → MIN_TORQUE_REGULARISATION from that minimum norm
        s, c, total, ok = self._slsqp_min_norm(g, x0, f_cmd, tau_cmd)
        if not ok:
            return s, c, total, False
        if self.objective == MIN_NORM:
            s, c, iterations, ok = self._newton_kkt(g, np.concatenate((s.ravel(), c.ravel())), f_cmd, tau_cmd)
            return s, c, total + iterations, ok
        for regularisation in MIN_TORQUE_HOMOTOPY:  # an intermediate stage's last iterate seeds the next
            s, c, iterations, ok = self._newton_kkt(g, np.concatenate((s.ravel(), c.ravel())), f_cmd, tau_cmd,
                                                    regularisation=regularisation, max_iterations=HOMOTOPY_ITERATIONS)
            total += iterations
        return s, c, total, ok

    def _scales(self, g, f_cmd, tau_cmd):
        """(d̄, F_s, μ_s, row scale of the constraints) making scaled quantities O(1)."""
        m3 = 3 * self.n - 3
        d_ref = self._d_ref(g)
        F_s = max(self._command_scale(f_cmd, tau_cmd, g) / d_ref, 1e-300)
        mu_s = np.sqrt(F_s * d_ref ** 4 / (3.0 * MU0_OVER_4PI))
        row_scale = np.full(m3, 1.0 / F_s)
        if self.objective == MIN_NORM:
            row_scale = np.concatenate((row_scale, np.full(m3, 1.0 / (F_s * d_ref))))
        return d_ref, F_s, mu_s, row_scale

    def _slsqp_min_norm(self, g, x0, f_cmd, tau_cmd):
        """Globalised cold start: SLSQP on min |x̂|² s.t. ĉ(x̂) = 0, scaled, analytic Jacobian."""
        n = self.n
        _, _, mu_s, row_scale = self._scales(g, f_cmd, tau_cmd)

        def unpack(xh):
            return (xh[:3 * n] * mu_s).reshape(n, 3), (xh[3 * n:] * mu_s).reshape(n, 3)

        def fun(xh):
            return self._constraints(g, *unpack(xh), f_cmd, tau_cmd)[0] * row_scale

        def jac(xh):
            return self._constraints(g, *unpack(xh), f_cmd, tau_cmd)[1] * row_scale[:, None] * mu_s

        result = minimize(lambda xh: (xh @ xh, 2.0 * xh), x0 / mu_s, jac=True, method="SLSQP",
                          constraints=[{"type": "eq", "fun": fun, "jac": jac}],
                          options={"maxiter": 300, "ftol": 1e-12})
        s, c = unpack(result.x)
        return s, c, int(result.nit), bool(np.all(np.isfinite(result.x)))

    def _constraints(self, g, s, c, f_cmd, tau_cmd):
        """Residuals and Jacobian (rows × 6n) of the equality constraints on satellites 2..n
        (objective 0: forces and torques; 1: forces), physical units; the averaged force and
        torque on all n satellites, and the torque Jacobian of all n (3n × 6n).

        Force and torque are homogeneous quadratics of each set, so ``f_set = ½ J_f s`` (Euler).
        """
        n = self.n
        sets = np.stack((s, c))
        Jf, Jt = set_jacobians(g, sets)                                   # (2, n, 3, n, 3)
        flat = sets.reshape(2, 3 * n, 1)
        f = 0.25 * (Jf.reshape(2, 3 * n, 3 * n) @ flat).sum(0).reshape(n, 3)
        t = 0.25 * (Jt.reshape(2, 3 * n, 3 * n) @ flat).sum(0).reshape(n, 3)
        Jf_all = 0.5 * np.concatenate((Jf[0].reshape(3 * n, 3 * n), Jf[1].reshape(3 * n, 3 * n)), axis=1)
        Jt_all = 0.5 * np.concatenate((Jt[0].reshape(3 * n, 3 * n), Jt[1].reshape(3 * n, 3 * n)), axis=1)
        if self.objective == MIN_TORQUE:
            return (f - f_cmd)[1:].ravel(), Jf_all[3:], f, t, Jt_all
        res = np.concatenate(((f - f_cmd)[1:].ravel(), (t - tau_cmd)[1:].ravel()))
        return res, np.concatenate((Jf_all[3:], Jt_all[3:])), f, t, Jt_all

    def _newton_kkt(self, g, x0, f_cmd, tau_cmd, nu0=None, damping: float = 1e-6, regularisation=None,
                    max_iterations=None, escape: bool = True, tracking: bool = False):
        """Newton's method on the KKT conditions, in scaled units x̂ = x/μ_s, ĉ = c/F_s (all O(1)).

        Objective 0: min ½|x̂|² s.t. ĉ(x̂) = 0 (forces and torques of satellites 2..n).
        Objective 1: min ½|τ̂(x̂)|² + ½ε|x̂|² s.t. the forces of satellites 2..n, τ̂ = τ/(F_s d̄) on all
        n satellites; its exact Hessian is J_τ̂ᵀJ_τ̂ + Σ τ̂_i ∇²τ̂_i + εE.
        The Lagrangian Hessian is exact (the constraints are bilinear); ``damping`` (Levenberg) only
        regularises the flat phase direction. ``nu0`` are warm-start multipliers of the physical
        constraints; on convergence to a local minimum they are kept in ``self._multipliers``.
        Objective 1 is nearly flat: its steps lift the reduced Hessian to INERTIA_MARGIN (globalised,
        slow) or, ``tracking`` a nearby minimum, to TRACKING_MARGIN·ε (fast). It meets pitchforks
        along the path of minima (a minimum turns into a saddle between two new ones): converged to
        a saddle, it ``escape``s once along the negative curvature.
        """
        n = self.n
        m3 = 3 * n - 3
        torque_objective = self.objective == MIN_TORQUE
        if regularisation is None:
            regularisation = MIN_TORQUE_REGULARISATION
        d_ref, F_s, mu_s, row_scale = self._scales(g, f_cmd, tau_cmd)
        T_s = F_s * d_ref
        x = x0 / mu_s
        nu = None if nu0 is None else nu0 / row_scale
        n_x, n_c = 6 * n, row_scale.size
        rho = 0.0
        K = np.zeros((n_x + n_c, n_x + n_c))
        eye = np.eye(n_x)
        max_iterations = max_iterations or self.max_iterations
        for iteration in range(1, max_iterations + 1):
            s, c = (x[:3 * n] * mu_s).reshape(n, 3), (x[3 * n:] * mu_s).reshape(n, 3)
            res, J, f, t, Jt_all = self._constraints(g, s, c, f_cmd, tau_cmd)
            res_hat, J_hat = res * row_scale, J * row_scale[:, None] * mu_s
            if torque_objective:
                tau_hat = t.ravel() / T_s
                Jt_hat = Jt_all * (mu_s / T_s)
                objective_grad = Jt_hat.T @ tau_hat + regularisation * x
            else:
                objective_grad = x
            if nu is None:
                nu = -np.linalg.lstsq(J_hat.T, objective_grad, rcond=None)[0]
            grad = objective_grad + J_hat.T @ nu
            converged = (np.abs(res_hat).max() <= 0.01 * self.tolerance
                         and np.abs(grad).max() <= 1e-9 * max(1.0, np.abs(x).max()))
            alpha = np.zeros((n, 3))
            beta = np.zeros((n, 3))
            phys = nu * row_scale       # multipliers of the physical constraints
            alpha[1:] = phys[:m3].reshape(n - 1, 3)
            if torque_objective:
                beta = tau_hat.reshape(n, 3) / T_s   # Σ τ̂_i ∇²τ̂_i, in physical second derivatives
            else:
                beta[1:] = phys[m3:].reshape(n - 1, 3)
            Hq = 0.5 * set_hessian(g, alpha, beta) * mu_s ** 2
            H = eye * (regularisation if torque_objective else 1.0)
            if torque_objective:
                H = H + Jt_hat.T @ Jt_hat
            H[:3 * n, :3 * n] += Hq
            H[3 * n:, 3 * n:] += Hq
            if converged:
                self._multipliers = phys
                self._residual = self._metric(g, f, t, f_cmd, tau_cmd)
                # objective 1 is flat to within ε in many directions: curvature noise below ε/100 is flat
                atol = 0.01 * regularisation if torque_objective else 0.0
                if is_local_minimum(H, J_hat, atol=atol):
                    return s, c, iteration, True
                if not (torque_objective and escape):
                    return s, c, iteration, False
                x_out = x + ESCAPE_STEP * max(1.0, np.abs(x).max()) * lowest_curvature_direction(H, J_hat)
                s, c, more, ok = self._newton_kkt(g, x_out * mu_s, f_cmd, tau_cmd, nu0=phys, damping=damping,
                                                  regularisation=regularisation,
                                                  max_iterations=HOMOTOPY_ITERATIONS, escape=False)
                return s, c, iteration + more, ok
            if torque_objective:  # inertia correction: descend to a minimum, not a saddle of the quartic
                lowest = reduced_min_eigenvalue(H, J_hat)   # (≈ 0 always: the phase symmetry)
                floor = TRACKING_MARGIN * regularisation if tracking else INERTIA_MARGIN
                if lowest < floor:
                    H = H + (floor - lowest) * eye
            K[:n_x, :n_x] = H + damping * eye
            K[:n_x, n_x:] = J_hat.T
            K[n_x:, :n_x] = J_hat
            try:
                step = np.linalg.solve(K, -np.concatenate((grad, res_hat)))
            except np.linalg.LinAlgError:
                return s, c, iteration, False
            if not np.all(np.isfinite(step)):
                return s, c, iteration, False
            dx, dnu = step[:n_x], step[n_x:]
            limit = 2.0 * max(1.0, np.abs(x).max())
            shrink = min(1.0, limit / max(np.abs(dx).max(), 1e-300))   # guard against wild steps
            if torque_objective:  # backtracking on the ℓ1 merit φ = ½|τ̂|² + ½ε|x̂|² + ρ|ĉ|₁
                rho = max(rho, 1.1 * np.abs(nu + dnu).max())
                merit = 0.5 * tau_hat @ tau_hat + 0.5 * regularisation * x @ x + rho * np.abs(res_hat).sum()
                slope = objective_grad @ dx - rho * np.abs(res_hat).sum()
                for _ in range(20):
                    x_try = x + shrink * dx
                    s_t, c_t = (x_try[:3 * n] * mu_s).reshape(n, 3), (x_try[3 * n:] * mu_s).reshape(n, 3)
                    r_t, _, _, t_t, _ = self._constraints(g, s_t, c_t, f_cmd, tau_cmd)
                    tau_t = t_t.ravel() / T_s
                    trial = (0.5 * tau_t @ tau_t + 0.5 * regularisation * x_try @ x_try
                             + rho * np.abs(r_t * row_scale).sum())
                    if trial <= merit + 1e-4 * shrink * min(slope, 0.0):
                        break
                    shrink *= 0.5
            x, nu = x + shrink * dx, nu + shrink * dnu
            if np.abs(x).max() * mu_s > 1e3 * self.mu_max:
                return s, c, iteration, False
        return s, c, max_iterations, False
