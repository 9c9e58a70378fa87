"""Newton's method on the KKT system of a :class:`~._problem.Problem`: stationary states of every kind.

The step solves ``K dz = -F`` with the exact KKT matrix (:mod:`._system`).  The merit is the residual
norm ``|F|^2`` (Armijo backtracking), not the energy, so saddles are found as well as minima; whether a
state is stable is then read off the inertia of the same factorised matrix (:attr:`State.index`).
Globalisation: a fraction-to-the-boundary rule keeps every piece length positive and steps in the angles
are capped at one radian.
"""

from __future__ import annotations

import numpy as np

from ..errors import SolverError
from ._linalg import factorize, gram_solve
from ._problem import Parameters, Problem, State
from ._threads import one_thread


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
    lay = problem.layout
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
    for it in range(max_iter + 1):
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
        alpha = 1.0
        d_ell = step[ell_idx]
        shrinking = d_ell < 0
        if np.any(shrinking):
            alpha = min(alpha, 0.9 * float(np.min(-z[ell_idx][shrinking] / d_ell[shrinking])))
        biggest = float(np.max(np.abs(step[theta_idx])))
        if biggest > 1.0:
            alpha = min(alpha, 1.0 / biggest)
        merit = float(res_vec @ res_vec)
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
