"""Factorisations of the KKT matrix: solves, sensitivities and the inertia that counts unstable directions.

The KKT matrix ``K = [[H, J^T], [J, 0]]`` is symmetric and indefinite.  Dense systems are factorised by
LAPACK's Bunch-Kaufman ``sytrf`` (``K = P L D L^T P^T``, ``D`` with 1x1 and 2x2 blocks), which is faster
than LU here and gives the **inertia** of ``K`` for free.  By Sylvester's law and the theorem of Gould
(1985) / Chabrillac-Crouzeix (1984), when ``J`` (m rows) has full row rank,

    inertia(K) = inertia(Z^T H Z) + (m, m, 0),

``Z`` a basis of the null space of ``J``: the number of negative eigenvalues of ``K`` minus ``m`` is the
number of unstable directions of the constrained Hessian, counted in full, whatever the metric.
Sparse systems (large clusters) use SuperLU; their inertia is computed on request (dense below
:data:`INERTIA_DENSE_LIMIT`, else not available: :class:`InertiaUnavailable`).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..errors import SolverError

INERTIA_DENSE_LIMIT = 6000


class InertiaUnavailable(SolverError):
    """The inertia of a sparse system too large for a dense factorisation."""


@lru_cache(maxsize=64)
def _sytrf_lwork(n: int) -> int:
    return max(1, int(sla.lapack.dsytrf_lwork(n, lower=1)[0]))


@dataclass(frozen=True)
class Inertia:
    positive: int
    negative: int
    zero: int


def _inertia_from_ldl(lu: np.ndarray, ipiv: np.ndarray) -> Inertia:
    """Signs of the 1x1 and 2x2 diagonal blocks of Bunch-Kaufman's D (lower storage, 1-based ipiv)."""
    n = lu.shape[0]
    d = np.diag(lu)
    pos = neg = zero = 0
    k = 0
    while k < n:
        if ipiv[k] > 0 or k == n - 1:
            v = d[k]
            pos, neg, zero = pos + (v > 0), neg + (v < 0), zero + (v == 0)
            k += 1
        else:  # a 2x2 block [[a, b], [b, c]]
            a, b, c = d[k], lu[k + 1, k], d[k + 1]
            det = a * c - b * b
            if det < 0:
                pos, neg = pos + 1, neg + 1
            elif det > 0:
                if a + c > 0:
                    pos += 2
                else:
                    neg += 2
            else:
                zero += 1
                pos, neg = pos + (a + c > 0), neg + (a + c < 0)
            k += 2
    return Inertia(pos, neg, zero)


class Factor:
    """A factorised symmetric KKT matrix (dense Bunch-Kaufman or sparse LU)."""

    def __init__(self, matrix):
        self.sparse = sp.issparse(matrix)
        self.size = matrix.shape[0]
        self._matrix = matrix
        if self.sparse:
            try:
                self._lu = spla.splu(sp.csc_matrix(matrix), permc_spec="COLAMD")
            except RuntimeError as exc:  # "Factor is exactly singular"
                raise SolverError(f"singular KKT matrix ({exc})") from None
            self._inertia = None
        else:
            lu, ipiv, info = sla.lapack.dsytrf(matrix, lower=1, lwork=_sytrf_lwork(self.size))
            if info < 0:
                raise SolverError("invalid KKT matrix (LAPACK dsytrf)")
            self._ldl = (lu, ipiv)
            self._inertia = _inertia_from_ldl(lu, ipiv)
            self.singular = info > 0

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        rhs = np.asarray(rhs, dtype=float)
        if self.sparse:
            out = self._lu.solve(rhs)
        else:
            lu, ipiv = self._ldl
            out, info = sla.lapack.dsytrs(lu, ipiv, rhs, lower=1)
        if not np.all(np.isfinite(out)):
            raise SolverError("singular KKT matrix: the state is at a bifurcation or the constraints are degenerate")
        return out

    @property
    def inertia(self) -> Inertia:
        if self._inertia is None:
            if self.size > INERTIA_DENSE_LIMIT:
                raise InertiaUnavailable(
                    f"the KKT system has {self.size} rows, above {INERTIA_DENSE_LIMIT}: its inertia (the full count of "
                    "unstable directions) is not computed; ask for the lowest eigenvalues instead"
                )
            dense = self._matrix.toarray()
            lu, ipiv, _ = sla.lapack.dsytrf(dense, lower=1, lwork=_sytrf_lwork(self.size))
            self._inertia = _inertia_from_ldl(lu, ipiv)
        return self._inertia


def factorize(matrix) -> Factor:
    return Factor(matrix)


def lu_solver(matrix):
    """A solver for a general (non-symmetric) square matrix, dense or sparse: ``solve(rhs)``."""
    if sp.issparse(matrix):
        try:
            lu = spla.splu(sp.csc_matrix(matrix))
        except RuntimeError as exc:
            raise SolverError(f"singular bordered matrix ({exc})") from None
        return lu.solve
    factor = sla.lu_factor(matrix, check_finite=False)
    return lambda rhs: sla.lu_solve(factor, rhs, check_finite=False)


def rank_margin(jacobian) -> float:
    """Smallest over largest singular value of the row-normalised constraint Jacobian (0: degenerate rows).

    Dense only (the clusters' constraint Jacobians are well-conditioned by construction except at the
    feasibility edge of a fixed-area lattice cell, which is small).
    """
    jac = jacobian.toarray() if sp.issparse(jacobian) else np.asarray(jacobian)
    norms = np.linalg.norm(jac, axis=1, keepdims=True)
    sv = np.linalg.svd(jac / np.where(norms > 0, norms, 1.0), compute_uv=False)
    return float(sv[-1] / sv[0])
