"""The constrained spectrum: stability of a stationary state, and the modes that make it unstable.

At a KKT point of ``min E(x)`` subject to ``g(x) = 0`` the second-order test is on the Hessian of the
Lagrangian ``H`` restricted to the null space ``Z`` of the constraint Jacobian ``J``: the generalised
eigenproblem ``Z^T H Z u = mu Z^T G Z u`` with ``G`` the L2 metric of the pieces (``ell_p w_i`` on the
angles, so the eigenvalues converge with N instead of scaling like 1/N; 1 on lengths, positions and free
lattice parameters).  The gauge rows of ``J`` pin the translations (and, for a finite cluster, the
rotation); the tangent-angle unknowns have no sliding modes.

The metric is taken on the quotient by the rigid motions ``R`` (:func:`rigid_modes`), not on the gauge's
slice of them: ``Z^T G Z - Z^T G R (R^T G R)^-1 R^T G Z``, the G-norm of the shortest vector in ``Z u + span R``.
The energy is invariant along ``R``, so ``Z^T H Z`` is already a form on the quotient; with the quotient
metric the eigenvalues are those of the problem without gauge rows on the G-orthogonal complement of ``R``,
and do not depend on which junction and angle the gauge pins (a state and its mirror image, numbered
differently, have the same spectrum).  With ``G`` itself they would.

The *index* (number of negative ``mu``) is always counted in full from the inertia of the KKT matrix
(:mod:`._linalg`), so a request for a few eigenvalues never caps it.  A perturbation ``x + eps Z u``
projected back onto ``g = 0`` changes the energy by ``eps^2/2 u^T Z^T H Z u + O(eps^3)``
(:func:`energy_along`), which the tests use to check the sign of each eigenvalue independently.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from ..errors import SolverError
from ._linalg import gram_solve
from ._threads import one_thread


@dataclass(frozen=True)
class Spectrum:
    """The lowest eigenvalues (ascending) of the constrained Hessian, their modes, and the full index."""

    eigenvalues: np.ndarray
    modes: np.ndarray  # (unknowns in x and free parameters, k): column j is Z u_j, of unit norm modulo rigid motions
    index: int  # negative eigenvalues, counted in full

    @property
    def lowest(self) -> float:
        return float(self.eigenvalues[0])

    @property
    def stable(self) -> bool:
        return self.index == 0

    def critical(self, tolerance: float) -> np.ndarray:
        """Columns of ``modes`` whose eigenvalue lies within ``tolerance`` of zero."""
        return self.modes[:, np.abs(self.eigenvalues) <= tolerance]


def metric(state) -> np.ndarray:
    pr = state.problem
    return np.concatenate([pr.system.metric(state.x), np.ones(pr.n_q)])


def rigid_modes(state) -> np.ndarray:
    """``(n, k)`` over ``x`` and the free parameters: the rigid motions the gauge rows pin (translations, and for a
    finite cluster the rotation about junction 0), in the order of ``cluster.gauge``."""
    pr = state.problem
    r = pr.system.rigid_modes(state.x)
    return np.vstack([r, np.zeros((pr.n_q, r.shape[1]))])


def quotient_gram(state, basis: np.ndarray) -> np.ndarray:
    """The metric on ``basis`` modulo the rigid motions: ``B^T G B - B^T G R (R^T G R)^-1 R^T G B``."""
    g = metric(state)
    gram = basis.T @ (g[:, None] * basis)
    r = rigid_modes(state)
    if r.shape[1]:
        gb = r.T @ (g[:, None] * basis)
        gram = gram - gb.T @ np.linalg.solve(r.T @ (g[:, None] * r), gb)
    return 0.5 * (gram + gram.T)


def null_space(jacobian: np.ndarray) -> np.ndarray:
    """An orthonormal basis of the null space of a full-row-rank Jacobian (complete QR of J^T)."""
    m = jacobian.shape[0]
    q, r = np.linalg.qr(jacobian.T, mode="complete")
    diag = np.abs(np.diag(r))
    if diag.size and np.min(diag) < 1e-12 * np.max(diag):
        raise SolverError("constraint Jacobian is rank deficient: the null space (and the inertia) is undefined")
    return q[:, m:]


@one_thread
def constrained_spectrum(state, count: int | None = 6) -> Spectrum:
    """The ``count`` lowest eigenpairs (all if None) of the constrained Hessian at ``state``."""
    ev = state.evaluation
    jac = ev.constraint_jacobian
    jac = jac.toarray() if sp.issparse(jac) else np.asarray(jac)
    hess = ev.hessian
    z = null_space(jac)
    reduced = z.T @ hess @ z
    k = z.shape[1] if count is None else min(count, z.shape[1])
    mu, u = sla.eigh(0.5 * (reduced + reduced.T), quotient_gram(state, z), subset_by_index=[0, k - 1])
    return Spectrum(mu, z @ u, state.index)


def least_norm_step(jac, rhs: np.ndarray) -> np.ndarray:
    """The least-norm ``dx`` with ``J dx = rhs``: ``J^T (J J^T)^-1 rhs`` by a sparse factorisation for a sparse
    ``J`` of full row rank (a large cluster), else (or if ``J J^T`` is singular) dense least squares."""
    y = gram_solve(jac, rhs)
    if y is not None:
        return jac.T @ y
    dx, *_ = np.linalg.lstsq(jac.toarray() if sp.issparse(jac) else np.asarray(jac), rhs, rcond=None)
    return dx


def project_onto_constraints(state, x: np.ndarray, *, tol: float = 1e-13, max_iter: int = 60, max_step: float | None = None) -> np.ndarray:
    """Nearest point (to first order) of ``(x, q)`` with ``g = 0``: damped minimum-norm Gauss-Newton steps.

    ``x`` holds the curve unknowns and the free lattice parameters; piece lengths are kept positive.
    """
    pr, params = state.problem, state.parameters
    lam0 = np.zeros(pr.m)
    ell = pr.system.EL
    for _ in range(max_iter):
        ev = pr.evaluate(np.concatenate([x, lam0]), params)
        g = ev.system.constraints
        if not np.all(np.isfinite(g)):
            break
        if float(np.max(np.abs(g))) <= tol:
            return x
        dx = least_norm_step(ev.constraint_jacobian, -g)
        alpha = 1.0
        if max_step is not None:
            big = float(np.max(np.abs(dx)))
            alpha = min(1.0, max_step / big) if big > 0 else 1.0
        while np.any(x[ell] + alpha * dx[ell] <= 0):
            alpha *= 0.5
            if alpha < 1e-6:
                raise SolverError("projection onto the constraints collapses a piece")
        x = x + alpha * dx
    raise SolverError("projection onto the constraints did not converge")


def energy_along(state, direction: np.ndarray, eps: float) -> float:
    """``E(P(x + eps d)) - E(x)`` with ``P`` the projection back onto the constraints (d over x and q)."""
    pr = state.problem
    n = pr.n_x + pr.n_q
    x = state.z[:n]
    moved = project_onto_constraints(state, x + eps * direction)
    lam0 = np.zeros(pr.m)
    return pr.evaluate(np.concatenate([moved, lam0]), state.parameters).energy - state.energy
