"""Descent to a local minimum at fixed parameters: projected saddle-free Newton on the constraint manifold.

Newton on the KKT system converges to whatever stationary point is near, saddles included
(:mod:`._problem`).  To reach the *stable* state that an unstable one decays into, this module
walks downhill in energy on ``g(x) = 0`` instead:

* multipliers by least squares, ``lambda = argmin |grad E + J^T lambda|``;
* the reduced Hessian of the Lagrangian on the null space ``Z`` of ``J`` in the L2 metric ``G``
  (as :func:`._stationary.constrained_spectrum`), with each eigenvalue ``mu`` replaced by
  ``max(|mu|, floor)`` (saddle-free Newton: negative directions are descended, not ascended);
* a step ``dx = -Z U diag(1/|mu|) U^T Z^T grad L``, projected back onto the constraints
  (:func:`._stationary.project_onto_constraints`), with backtracking on the energy.

Once the reduced Hessian is positive and the reduced gradient small, Newton on the full KKT
system (:func:`._problem.solve_at`) polishes the minimum to ``tol``.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from ..discrete._threads import one_thread
from ..errors import SolverError
from ._problem import PeriodicProblem, Point, solve_at


def project(problem: PeriodicProblem, sys, x: np.ndarray, spacing: float, *, tol: float = 1e-13, max_iter: int = 60, max_step: float = 0.05) -> np.ndarray:
    """Damped minimum-norm Gauss-Newton onto ``g(x) = 0`` (steps capped at ``max_step``, piece lengths kept positive)."""
    lam0 = np.zeros(problem.constraints)
    for _ in range(max_iter):
        ev = sys.evaluate(x, lam0, spacing)
        g = ev.constraints
        if not np.all(np.isfinite(g)):
            break
        if float(np.max(np.abs(g))) <= tol:
            return x
        dx, *_ = np.linalg.lstsq(ev.jacobian, -g, rcond=None)
        big = float(np.max(np.abs(dx)))
        alpha = min(1.0, max_step / big) if big > 0 else 1.0
        while np.any(problem.piece_lengths(x + alpha * dx) <= 0):
            alpha *= 0.5
            if alpha < 1e-6:
                raise SolverError("projection onto the constraints collapses a piece")
        x = x + alpha * dx
    raise SolverError("projection onto the constraints did not converge")


def _multipliers(jac: np.ndarray, grad_e: np.ndarray) -> np.ndarray:
    lam, *_ = np.linalg.lstsq(jac.T, -grad_e, rcond=None)
    return lam


def reduced_problem(sys, x: np.ndarray, lam: np.ndarray, spacing: float, free_spacing: bool):
    """Lagrangian gradient, null-space basis Z and the eigenpairs of Z^T H Z in the metric (R appended if free)."""
    n = len(x)
    ev = sys.evaluate(x, lam, spacing)
    grad, jac, hess, metric = ev.gradient, ev.jacobian, ev.hessian, sys.metric(x)
    if free_spacing:
        force, d_r = sys.spacing_derivative(x, lam)
        jac = np.hstack([jac, d_r[n:, None]])
        grad = np.concatenate([grad, [force]])
        hess = np.block([[hess, d_r[:n, None]], [d_r[None, :n], np.zeros((1, 1))]])
        metric = np.concatenate([metric, [1.0]])
    m = jac.shape[0]
    q, _ = np.linalg.qr(jac.T, mode="complete")
    z = q[:, m:]
    hr = z.T @ hess @ z
    gr = z.T @ (metric[:, None] * z)
    mu, u = sla.eigh(0.5 * (hr + hr.T), 0.5 * (gr + gr.T))
    return grad, z, mu, u


@one_thread
def spacing_free_eigenvalues(problem: PeriodicProblem, point: Point, count: int = 4) -> np.ndarray:
    """Lowest eigenvalues of the constrained Hessian with R an unknown too (all > 0: stable in shape and in R)."""
    sys = problem.system(point.volume, point.adhesion)
    n = problem.size
    _, _, mu, _ = reduced_problem(sys, point.z[:n], point.z[n:], point.spacing, True)
    return mu[:count]


@one_thread
def descend(
    problem: PeriodicProblem,
    point: Point,
    direction: np.ndarray | None = None,
    eps: float = 0.0,
    *,
    free_spacing: bool = False,
    floor: float = 0.1,
    max_step: float = 0.1,
    max_iter: int = 400,
    polish_at: float = 1e-5,
    tol: float = 1e-11,
) -> Point:
    """The local minimum reached downhill from ``point`` (optionally kicked by ``eps * direction`` first).

    ``free_spacing``: R is an unknown too (least energy over R at fixed v: the force F = dE/dR is the
    R-component of the Lagrangian gradient, ``d^2 L/dR^2 = 0``); the minimum is polished by Newton on the
    KKT system extended by ``F = 0`` (:func:`solve_with_spacing`).
    """
    sys = problem.system(point.volume, point.adhesion)
    n, r = problem.size, point.spacing
    zero = np.zeros(problem.constraints)
    x = point.z[:n].copy()
    if direction is not None and eps:
        x = x + eps * direction
    x = project(problem, sys, x, r)
    energy = sys.evaluate(x, zero, r).energy
    last = None
    stalled = 0
    for _ in range(max_iter):
        ev0 = sys.evaluate(x, zero, r)
        lam = _multipliers(ev0.jacobian, ev0.gradient)
        grad, z, mu, u = reduced_problem(sys, x, lam, r, free_spacing)
        rg = z.T @ grad
        coef = (u.T @ rg) / np.maximum(np.abs(mu), floor)
        dy = -z @ (u @ coef)
        last = Point(np.concatenate([x, lam]), r, point.volume, point.adhesion)
        gnorm = float(np.max(np.abs(grad)))
        if np.min(mu) > 0 and (gnorm < polish_at or (gnorm < 1e-2 and stalled >= 3)):
            try:
                return solve_with_spacing(problem, last, tol=tol) if free_spacing else solve_at(problem, last, tol=tol)
            except SolverError:
                pass
        big = float(np.max(np.abs(dy)))
        alpha = min(1.0, max_step / big) if big > 0 else 1.0
        while True:
            try:
                r_new = r + alpha * dy[n] if free_spacing else r
                x_new = project(problem, sys, x + alpha * dy[:n], r_new)
                e_new = sys.evaluate(x_new, zero, r_new).energy
                if e_new <= energy + 1e-14 * max(1.0, abs(energy)):
                    break
            except SolverError:
                pass
            alpha *= 0.5
            if alpha < 1e-9:
                return solve_with_spacing(problem, last, tol=tol) if free_spacing else solve_at(problem, last, tol=tol)
        stalled = stalled + 1 if energy - e_new < 1e-12 * max(1.0, abs(energy)) else 0
        x, r, energy = x_new, r_new, e_new
    raise SolverError(f"descent did not reach a minimum in {max_iter} steps (E = {energy:.8g})")


@one_thread
def solve_with_spacing(problem: PeriodicProblem, point: Point, *, tol: float = 1e-11, max_iter: int = 30) -> Point:
    """Newton on ``(grad_x L, dL/dR, g) = 0`` in ``(x, R, lambda)``: a stationary state with F = dE/dR = 0."""
    sys = problem.system(point.volume, point.adhesion)
    n, m = problem.size, problem.constraints
    x, lam, r = point.z[:n].copy(), point.z[n:].copy(), point.spacing
    for _ in range(max_iter):
        ev = sys.evaluate(x, lam, r)
        force, d_r = sys.spacing_derivative(x, lam)
        res = np.concatenate([ev.gradient, [force], ev.constraints])
        if float(np.max(np.abs(res))) <= tol:
            return Point(np.concatenate([x, lam]), r, point.volume, point.adhesion)
        k = np.zeros((n + 1 + m, n + 1 + m))
        k[:n, :n] = ev.hessian
        k[:n, n] = k[n, :n] = d_r[:n]
        k[:n, n + 1 :] = ev.jacobian.T
        k[n + 1 :, :n] = ev.jacobian
        k[n + 1 :, n] = k[n, n + 1 :] = d_r[n:]
        step = np.linalg.solve(k, -res)
        alpha = 1.0
        while np.any(problem.piece_lengths(x + alpha * step[:n]) <= 0):
            alpha *= 0.5
        x, r, lam = x + alpha * step[:n], r + alpha * step[n], lam + alpha * step[n + 1 :]
    raise SolverError(f"Newton with the spacing free did not converge (residual {float(np.max(np.abs(res))):.2e})")
