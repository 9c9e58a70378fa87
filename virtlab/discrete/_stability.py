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

A sparse system (a large cluster) gets its lowest eigenpairs by Lanczos (ARPACK) in shift-invert mode about 0
without forming ``Z``: ``OP b = x``, ``[[H, J^T], [J, 0]] [x; y] = [b; 0]`` (one factorisation of the KKT matrix), is
``Z (Z^T H Z)^-1 Z^T b``, self-adjoint in the metric, whose eigenvalues ``1/mu`` are largest for the least
positive ``mu`` and negative for the unstable ones (all ``index`` of them are its most negative eigenvalues).
The metric may be semi-definite on the whole space (the quotient's is zero on ``R``) as long as it is definite
on ``Z``, which ARPACK's shift-invert mode allows.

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
import scipy.sparse.linalg as spla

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
    if sp.issparse(jac) and count is not None:
        n = state.problem.n_x + state.problem.n_q
        mu, modes = lowest_modes(state.kkt_factor, n, quotient_metric(state), state.index, count=min(count, n - 1))
        return Spectrum(mu[:count], modes[:, :count], state.index)
    jac = jac.toarray() if sp.issparse(jac) else np.asarray(jac)
    hess = ev.hessian
    z = null_space(jac)
    reduced = z.T @ hess @ z
    k = z.shape[1] if count is None else min(count, z.shape[1])
    mu, u = sla.eigh(0.5 * (reduced + reduced.T), quotient_gram(state, z), subset_by_index=[0, k - 1])
    return Spectrum(mu, z @ u, state.index)


def quotient_metric(state):
    """The metric modulo the rigid motions as a function ``v -> G v - G R (R^T G R)^-1 R^T G v`` (a low-rank
    correction of the diagonal ``G``; :func:`quotient_gram` is its matrix on a basis)."""
    g = metric(state)
    r = rigid_modes(state)
    if not r.shape[1]:
        return lambda v: g * v
    gr = g[:, None] * r
    inv = np.linalg.inv(r.T @ gr)
    return lambda v: g * v - gr @ (inv @ (gr.T @ v))


LANCZOS_TOL = 1e-12  # relative accuracy of the Ritz values (ARPACK's tol)
MODES_LIMIT = 400  # eigenpairs below a threshold that a sparse system may need: more than this is an error
LANCZOS_RESTARTS = 1000  # ARPACK restarts: a bound on the time; not converging within it is an error with the reason


def lowest_modes(factor, n: int, gmul, index: int, *, count: int | None = None, below: float | None = None):
    """``(mu, V)``, ascending, of the constrained Hessian of a sparse KKT system, ``V`` normalised in the metric.

    ``factor``: the factorised KKT matrix ``[[H, J^T], [J, 0]]`` (``n`` unknowns first); ``gmul``: ``v -> G v``, the
    metric (definite on the null space of ``J``); ``index``: the number of negative eigenvalues (counted in full
    from the inertia; with it, Lanczos is asked for exactly the negative ``1/mu``, never for one of the crowd of
    small positive ones, which it resolves slowly).  Returns all ``index`` unstable pairs and then the least positive ones: ``count`` pairs in
    all, or (``below``) every pair whose eigenvalue is below ``below``.  Lanczos in shift-invert mode about 0:
    ``OP = Z (Z^T H Z)^-1 Z^T G`` by one solve with the factor per product (see the module's text).
    """
    def solve(b):
        return factor.solve(np.concatenate([b, np.zeros(factor.size - n)]))[:n]

    op = spla.LinearOperator((n, n), matvec=solve, dtype=float)
    m_op = spla.LinearOperator((n, n), matvec=gmul, dtype=float)
    a_op = spla.LinearOperator((n, n), matvec=lambda v: v, dtype=float)  # not used in shift-invert mode (OPinv is)
    rng = np.random.default_rng(0)
    v0 = solve(gmul(rng.standard_normal(n)))  # a start in the null space of J (OP's range)

    def pairs(k: int, which: str):
        try:
            mu, v = spla.eigsh(a_op, k=k, M=m_op, sigma=0.0, which=which, OPinv=op, v0=v0, tol=LANCZOS_TOL,
                               ncv=min(n - 1, max(2 * k + 1, k + 20)), maxiter=LANCZOS_RESTARTS)
        except spla.ArpackNoConvergence as exc:
            raise SolverError(f"Lanczos did not converge to the {k} lowest eigenpairs ({len(exc.eigenvalues)} found)") from None
        return mu, v

    mus, vs = [], []
    if index > 0:  # the most negative 1/mu are exactly the unstable pairs
        mu, v = pairs(index, "SA")
        if np.count_nonzero(mu < 0) != index:
            raise SolverError(f"Lanczos found {np.count_nonzero(mu < 0)} of the {index} unstable directions the inertia counts")
        mus.append(mu), vs.append(v)
    want = None if count is None else count - index
    k = want if want is not None else 6
    while k > 0:
        mu, v = pairs(min(k, n - 2), "LA")
        mu, v = mu[mu > 0], v[:, mu > 0]
        if want is not None or (len(mu) and np.max(mu) >= below) or k >= n - 2:
            if below is not None:
                mu, v = mu[mu < below], v[:, mu < below]
            mus.append(mu), vs.append(v)
            break
        if k >= MODES_LIMIT:
            raise SolverError(f"more than {MODES_LIMIT} eigenvalues of the constrained Hessian lie below {below:g}")
        k = min(2 * k, MODES_LIMIT)
    mu = np.concatenate(mus) if mus else np.zeros(0)
    v = np.hstack(vs) if vs else np.zeros((n, 0))
    order = np.argsort(mu)
    mu, v = mu[order], v[:, order]
    norms = np.sqrt(np.maximum(np.einsum("ij,ij->j", v, np.column_stack([gmul(v[:, j]) for j in range(v.shape[1])]) if v.shape[1] else v), 0.0))
    return mu, v / np.where(norms > 0, norms, 1.0)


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
