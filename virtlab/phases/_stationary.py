"""Classification of a KKT point by the inertia of the constrained Hessian, and constrained perturbations.

At a KKT point ``(x, lambda)`` of ``min E(x)`` subject to ``g(x) = 0`` (closure, tangent
continuity, length, area, gauge), the second-order test is on the Hessian of the Lagrangian
``H = d^2 L/dx^2`` restricted to the null space ``Z`` of the constraint Jacobian ``J``: the
generalised eigenproblem ``Z^T H Z u = mu Z^T G Z u`` with ``G`` the L2 metric of the pieces
(:meth:`KKTSystem.metric`).  The gauge rows of ``J`` pin a junction (the translations), so no
gauge mode remains in ``Z``; the tangent-angle unknowns have no tangential node motion.  The
number of negative ``mu`` is the *index* (0: stable, k: saddle with k unstable directions).

A perturbation ``x(eps) = x + eps Z u`` projected back onto ``g = 0`` (minimum-norm Gauss-Newton,
quadratic convergence) changes the energy by ``E(x(eps)) - E(x) = eps^2/2 u^T Z^T H Z u + O(eps^3)``:
on the constraint manifold ``E = L`` and ``grad L = 0``.  This is what the tests check.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ..discrete._kkt import Evaluation, KKTSystem
from ..discrete._threads import one_thread
from ..errors import SolverError
from ._problem import PeriodicProblem, Point


@dataclass(frozen=True)
class Spectrum:
    """Eigenvalues (ascending) of the constrained Hessian and the eigenvectors as directions in x."""

    eigenvalues: np.ndarray
    directions: np.ndarray  # (size, k): column j is Z u_j, G-normalised
    zero_tolerance: float

    @property
    def index(self) -> int:
        """Number of unstable directions (negative eigenvalues beyond the zero tolerance)."""
        return int(np.sum(self.eigenvalues < -self.zero_tolerance))

    @property
    def nullity(self) -> int:
        return int(np.sum(np.abs(self.eigenvalues) <= self.zero_tolerance))

    @property
    def stability(self) -> str:
        if self.nullity:
            return "degenerate"
        return "stable" if self.index == 0 else f"saddle-{self.index}"


def constrained_spectrum(ev: Evaluation, metric: np.ndarray, count: int | None = None) -> Spectrum:
    """All (or the ``count`` lowest) eigenpairs of ``H`` on the null space of ``J`` in the metric ``G``."""
    jac = ev.jacobian
    m = jac.shape[0]
    q, r = np.linalg.qr(jac.T, mode="complete")
    if np.min(np.abs(np.diag(r))) < 1e-10 * np.max(np.abs(np.diag(r))):
        raise SolverError("constraint Jacobian is rank deficient: the null space (and the inertia) is undefined")
    z = q[:, m:]
    reduced = z.T @ ev.hessian @ z
    gram = z.T @ (metric[:, None] * z)
    subset = None if count is None else [0, min(count, z.shape[1]) - 1]
    mu, u = sla.eigh(0.5 * (reduced + reduced.T), 0.5 * (gram + gram.T), subset_by_index=subset)
    scale = max(1.0, float(np.max(np.abs(mu))) if count is None else 1.0)
    return Spectrum(mu, z @ u, 1e-9 * scale)


@one_thread
def spectrum_at(problem: PeriodicProblem, point: Point, count: int | None = 12) -> Spectrum:
    sys = problem.system(point.volume, point.adhesion)
    ev = sys.evaluate(point.z[: problem.size], point.z[problem.size :], point.spacing)
    return constrained_spectrum(ev, sys.metric(point.z[: problem.size]), count)


def project_onto_constraints(system: KKTSystem, x: np.ndarray, spacing: float, tol: float = 1e-13, max_iter: int = 30) -> np.ndarray:
    """Nearest point (to first order) with ``g(x) = 0``: Gauss-Newton steps ``dx = -J^+ g``."""
    lam0 = np.zeros(system.layout.constraints)
    for _ in range(max_iter):
        ev = system.evaluate(x, lam0, spacing)
        g = ev.constraints
        if float(np.max(np.abs(g))) <= tol:
            return x
        dx, *_ = np.linalg.lstsq(ev.jacobian, -g, rcond=None)
        x = x + dx
    raise SolverError("projection onto the constraints did not converge")


@one_thread
def energy_along(problem: PeriodicProblem, point: Point, direction: np.ndarray, eps: float) -> float:
    """``E(P(x + eps d)) - E(x)`` per period, with ``P`` the projection back onto the constraints."""
    sys = problem.system(point.volume, point.adhesion)
    n = problem.size
    x = point.z[:n]
    lam0 = np.zeros(problem.constraints)
    e0 = sys.evaluate(x, lam0, point.spacing).energy
    moved = project_onto_constraints(sys, x + eps * direction, point.spacing)
    return sys.evaluate(moved, lam0, point.spacing).energy - e0
