"""Newton's method on the KKT system, and what a converged point yields: sensitivities and stability.

The step solves ``[[H, J^T], [J, 0]] (dx, dlam) = -(grad L, g)`` with the exact Hessian of the
Lagrangian and Jacobian of the constraints (:mod:`._kkt`).  Globalisation: a fraction-to-the-
boundary rule keeps every piece length positive, steps in the angles are capped at one radian,
and a backtracking line search asks the residual norm to decrease (Armijo on ``|F|^2``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ..errors import SolverError
from ._kkt import Evaluation, KKTSystem
from ._threads import one_thread


@dataclass(frozen=True)
class Converged:
    """A KKT point and the factorised KKT matrix there."""

    unknowns: np.ndarray
    multipliers: np.ndarray
    evaluation: Evaluation
    iterations: int
    residual: float
    factor: tuple  # scipy.linalg.lu_factor of the KKT matrix

    def sensitivity(self, residual_derivative: np.ndarray) -> np.ndarray:
        """``dz/dp = -KKT^{-1} dF/dp`` for a parameter ``p`` (one extra linear solve)."""
        out = -sla.lu_solve(self.factor, residual_derivative)
        if not np.all(np.isfinite(out)):
            raise SolverError("singular KKT matrix: the state is at a bifurcation or the constraints are degenerate")
        return out


def kkt_matrix(ev: Evaluation) -> np.ndarray:
    n, m = ev.hessian.shape[0], ev.jacobian.shape[0]
    out = np.zeros((n + m, n + m))
    out[:n, :n] = ev.hessian
    out[:n, n:] = ev.jacobian.T
    out[n:, :n] = ev.jacobian
    return out


def initial_multipliers(system: KKTSystem, x: np.ndarray, spacing: float) -> np.ndarray:
    """Least-squares multipliers at a starting point: minimise ``|grad E + J^T lam|``."""
    m = system.layout.constraints
    ev = system.evaluate(x, np.zeros(m), spacing)
    lam, *_ = np.linalg.lstsq(ev.jacobian.T, -ev.gradient, rcond=None)
    return lam


@one_thread
def newton(system: KKTSystem, x: np.ndarray, lam: np.ndarray, spacing: float, *, tol: float, max_iter: int = 40) -> Converged:
    """Solve the KKT system from (x, lam); raises SolverError when the line search or the budget fails."""
    lay = system.layout
    n = lay.size
    ell_idx = np.array([lay.ell(p) for p in range(len(system.cluster.pieces))])
    theta_mask = np.zeros(n, dtype=bool)
    for p in range(len(system.cluster.pieces)):
        theta_mask[lay.theta(p)] = True
    if np.any(x[ell_idx] <= 0):
        raise SolverError("starting point with a non-positive piece length")
    ev = system.evaluate(x, lam, spacing)
    res_vec = ev.residual
    if not np.all(np.isfinite(res_vec)):
        raise SolverError("non-finite KKT residual at the starting point")
    res = float(np.max(np.abs(res_vec)))
    for it in range(max_iter + 1):
        kkt = kkt_matrix(ev)
        factor = sla.lu_factor(kkt, check_finite=False)
        step = -sla.lu_solve(factor, res_vec, check_finite=False)
        if not np.all(np.isfinite(step)):
            raise SolverError("singular KKT matrix during Newton", residual=res)
        dx, dl = step[:n], step[n:]
        step_size = float(np.max(np.abs(dx)))
        # converged: residual below tol and the next correction negligible (quadratic convergence), or
        # the correction at rounding level (the residual floor grows like N^3 eps |theta|)
        if (res <= tol and step_size <= 1e-9) or (res <= 1e3 * tol and step_size <= 1e-13):
            return Converged(x, lam, ev, it, res, factor)
        if it == max_iter:
            break
        alpha = 1.0
        d_ell = dx[ell_idx]
        shrinking = d_ell < 0
        if np.any(shrinking):
            alpha = min(alpha, 0.9 * float(np.min(-x[ell_idx][shrinking] / d_ell[shrinking])))
        biggest = float(np.max(np.abs(dx[theta_mask])))
        if biggest > 1.0:
            alpha = min(alpha, 1.0 / biggest)
        merit = float(res_vec @ res_vec)
        while True:
            x_new, lam_new = x + alpha * dx, lam + alpha * dl
            ev_new = system.evaluate(x_new, lam_new, spacing)
            r_new = ev_new.residual
            if np.all(np.isfinite(r_new)) and float(r_new @ r_new) <= (1.0 - 1e-4 * alpha) * merit:
                break
            alpha *= 0.5
            if alpha < 1e-6:
                if res <= 1e3 * tol and step_size <= 1e-9:  # at the rounding floor already
                    return Converged(x, lam, ev, it, res, factor)
                raise SolverError("Newton line search failed (no decrease of the KKT residual)", residual=res)
        x, lam, ev, res_vec = x_new, lam_new, ev_new, r_new
        res = float(np.max(np.abs(res_vec)))
    raise SolverError(f"Newton did not converge in {max_iter} iterations", residual=res)


@one_thread
def constrained_min_eigenpair(ev: Evaluation, metric: np.ndarray) -> tuple[float, np.ndarray]:
    """The smallest eigenvalue of :func:`constrained_min_eigenvalue` and its mode in x (G-normalised)."""
    jac = ev.jacobian
    m = jac.shape[0]
    q, _ = np.linalg.qr(jac.T, mode="complete")
    z = q[:, m:]
    reduced = z.T @ ev.hessian @ z
    gram = z.T @ (metric[:, None] * z)
    values, vectors = sla.eigh(0.5 * (reduced + reduced.T), 0.5 * (gram + gram.T), subset_by_index=[0, 0])
    return float(values[0]), z @ vectors[:, 0]


@one_thread
def constrained_min_eigenvalue(ev: Evaluation, metric: np.ndarray) -> float:
    """Smallest eigenvalue of the Lagrangian's Hessian on the null space of the constraint Jacobian.

    Generalised problem ``Z^T H Z v = lambda Z^T G Z v`` with ``G = diag(metric)``: the L2 metric
    ``ell_p w_i`` on the angles (so the eigenvalue converges with N instead of scaling like 1/N)
    and 1 on lengths and positions.  The null space ``Z`` comes from a complete QR of ``J^T``; the
    gauge rows remove translations (and rotation), and the tangent-angle form has no tangential
    node motion (docs/discrete_solver.md).
    """
    return constrained_min_eigenpair(ev, metric)[0]


def constraint_rank_margin(ev: Evaluation) -> float:
    """Smallest over largest singular value of the row-normalised constraint Jacobian."""
    jac = ev.jacobian / np.linalg.norm(ev.jacobian, axis=1, keepdims=True)
    sv = np.linalg.svd(jac, compute_uv=False)
    return float(sv[-1] / sv[0])
