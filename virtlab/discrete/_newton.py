"""Newton's method on the KKT system of a :class:`~._problem.Problem`: stationary states of every kind.

The step solves ``K dz = -F`` with the exact KKT matrix (:mod:`._system`).  The merit is the residual
norm ``|F|^2`` (Armijo backtracking), not the energy, so saddles are found as well as minima; whether a
state is stable is then read off the inertia of the same factorised matrix (:attr:`State.index`).
Globalisation: a fraction-to-the-boundary rule keeps every piece length positive and steps in the angles
are capped at one radian; a step that does not decrease the merit is given one look ahead (the watchdog of
Chamberlain et al., Math. Prog. Study 16, 1 (1982)): the Newton step from its end is taken too, and the two
are kept if together they decrease the merit (Armijo, from the point they started at); otherwise the first is
backtracked.  The look ahead matters where the constraints are curved and the multipliers large: a load step
of a 100-cell stack (the areas changed by 0.1 %) raises the residual 350-fold in its first full step and
lowers it a millionfold in the second, where halving the first step to keep the merit monotone takes twelve
iterations instead of four.
"""

from __future__ import annotations

import numpy as np

from ..errors import SolverError
from ._linalg import factorize, gram_solve
from ._problem import Parameters, Problem, State
from ._threads import one_thread


def _largest_step(z: np.ndarray, step: np.ndarray, ell_idx, theta_idx) -> float:
    """The largest fraction of ``step`` (at most 1) that keeps every piece length above a tenth of its value and
    moves no angle by more than one radian."""
    alpha = 1.0
    d_ell = step[ell_idx]
    shrinking = d_ell < 0
    if np.any(shrinking):
        alpha = min(alpha, 0.9 * float(np.min(-z[ell_idx][shrinking] / d_ell[shrinking])))
    biggest = float(np.max(np.abs(step[theta_idx])))
    if biggest > 1.0:
        alpha = min(alpha, 1.0 / biggest)
    return alpha


def _full_step(problem: Problem, params: Parameters, z: np.ndarray, step: np.ndarray, merit: float, ell_idx, theta_idx,
               look_ahead: bool):
    """The full Newton ``step`` from ``z``, kept if it decreases the merit ``|F|^2`` (Armijo), or else if the Newton
    step from its end brings the merit below ``merit`` (the look ahead, a watchdog step).  Returns
    ``(iterations, z, evaluation, F)`` for the point kept (1 or 2 steps), or None: the caller backtracks from ``z``."""
    z_1 = z + step
    ev_1 = problem.evaluate(z_1, params)
    r_1 = ev_1.residual
    if not np.all(np.isfinite(r_1)):
        return None
    if float(r_1 @ r_1) <= (1.0 - 1e-4) * merit:
        return 1, z_1, ev_1, r_1
    if not look_ahead:
        return None
    step_1 = -factorize(ev_1.matrix()).solve(r_1)
    z_2 = z_1 + _largest_step(z_1, step_1, ell_idx, theta_idx) * step_1
    ev_2 = problem.evaluate(z_2, params)
    r_2 = ev_2.residual
    if np.all(np.isfinite(r_2)) and float(r_2 @ r_2) <= (1.0 - 1e-4) * merit:
        return 2, z_2, ev_2, r_2
    return None


def initial_multipliers(problem: Problem, x: np.ndarray, params: Parameters) -> np.ndarray:
    """Least-squares multipliers at a starting point: minimise ``|grad E + J^T lam|``."""
    z = problem.pack(x, np.zeros(problem.m), params)
    ev = problem.evaluate(z, params)
    jac = ev.constraint_jacobian
    grad = ev.residual[: problem.n_x + problem.n_q]
    lam = gram_solve(jac, -(jac @ grad))  # normal equations J J^T lam = -J grad, for a large sparse J
    if lam is not None:
        return lam
    jac = jac.toarray() if hasattr(jac, "toarray") else jac
    lam, *_ = np.linalg.lstsq(jac.T, -grad, rcond=None)
    return lam


@one_thread
def newton(problem: Problem, z: np.ndarray, params: Parameters, *, tol: float = 1e-10, max_iter: int = 40) -> State:
    """Solve ``F(z; params) = 0`` from ``z``; raises SolverError (with the residual) when it fails."""
    z = np.array(z, dtype=float)
    n = problem.n_x
    ell_idx = problem.system.EL
    theta_idx = problem.system.TH.ravel()
    if np.any(z[ell_idx] <= 0):
        raise SolverError("starting point with a non-positive piece length")
    ev = problem.evaluate(z, params)
    res_vec = ev.residual
    if not np.all(np.isfinite(res_vec)):
        raise SolverError("non-finite KKT residual at the starting point")
    res = float(np.max(np.abs(res_vec)))
    it = -1
    while it < max_iter:
        it += 1
        factor = factorize(ev.matrix())
        step = -factor.solve(res_vec)
        dx = step[: n + problem.n_q]
        step_size = float(np.max(np.abs(dx)))
        # converged: residual below tol and the next correction negligible (quadratic convergence), or
        # the correction at rounding level (the residual floor grows like N^3 eps |theta|)
        if (res <= tol and step_size <= 1e-9) or (res <= 1e3 * tol and step_size <= 1e-13):
            return State(problem, z, problem.parameters_from(z, params), res, it, factor)
        if it == max_iter:
            break
        alpha = _largest_step(z, step, ell_idx, theta_idx)
        merit = float(res_vec @ res_vec)
        if alpha == 1.0:  # a full Newton step: kept if it decreases the merit, or if the next one does
            taken = _full_step(problem, params, z, step, merit, ell_idx, theta_idx, look_ahead=it + 1 < max_iter)
            if taken is not None:
                used, z, ev, res_vec = taken
                res = float(np.max(np.abs(res_vec)))
                it += used - 1  # the look ahead was an iteration
                continue
            alpha = 0.5  # the full step was tried: backtrack from half of it
        while True:
            z_new = z + alpha * step
            ev_new = problem.evaluate(z_new, params)
            r_new = ev_new.residual
            if np.all(np.isfinite(r_new)) and float(r_new @ r_new) <= (1.0 - 1e-4 * alpha) * merit:
                break
            alpha *= 0.5
            if alpha < 1e-6:
                if res <= 1e3 * tol and step_size <= 1e-9:  # at the rounding floor already
                    return State(problem, z, problem.parameters_from(z, params), res, it, factor)
                raise SolverError("Newton line search failed (no decrease of the KKT residual)", residual=res,
                                  state=State(problem, z, problem.parameters_from(z, params), res, it))
        z, ev, res_vec = z_new, ev_new, r_new
        res = float(np.max(np.abs(res_vec)))
    raise SolverError(f"Newton did not converge in {max_iter} iterations", residual=res,
                      state=State(problem, z, problem.parameters_from(z, params), res, max_iter))
