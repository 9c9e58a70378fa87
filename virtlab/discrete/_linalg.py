"""Factorisations of the KKT matrix: solves, sensitivities and the inertia that counts unstable directions.

The KKT matrix ``K = [[H, J^T], [J, 0]]`` is symmetric and indefinite.  Dense systems are factorised by
LAPACK's Bunch-Kaufman ``sytrf`` (``K = P L D L^T P^T``, ``D`` with 1x1 and 2x2 blocks), which is faster
than LU here and gives the **inertia** of ``K`` for free.  By Sylvester's law and the theorem of Gould
(1985) / Chabrillac-Crouzeix (1984), when ``J`` (m rows) has full row rank,

    inertia(K) = inertia(Z^T H Z) + (m, m, 0),

``Z`` a basis of the null space of ``J``: the number of negative eigenvalues of ``K`` minus ``m`` is the
number of unstable directions of the constrained Hessian, counted in full, whatever the metric.
Sparse systems (large clusters) use SuperLU; their index is counted from the augmented Hessian
``A = H + rho J^T J`` (Finsler/Debreu): writing ``x = Z a + Y b`` with ``Y`` spanning the rows of ``J``, the
Schur complement of ``A``'s ``Y`` block is ``Z^T H Z - O(|H|^2 / (rho s^2))`` (``s`` the least singular
value of ``J``), so for ``rho`` large enough ``A`` has exactly ``index`` negative eigenvalues.  ``A`` has no
zero block, so SuperLU in symmetric mode with diagonal pivots (``P A P^T = L D L^T``) gives its inertia
by Sylvester's law.  The count never rises with ``rho``; it is accepted when it is the same at two ``rho``
a hundred times apart and no pivot is negligible; otherwise the dense inertia decides it (up to :data:`INERTIA_DENSE_LIMIT` rows), or
:class:`InertiaUnavailable` says why.
"""

from __future__ import annotations

import math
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

    def constrained_index(self, m: int) -> int:
        """Unstable directions of the constrained Hessian (``m`` constraint rows last), counted in full."""
        if self.sparse and self._inertia is None:
            try:
                return augmented_index(self._matrix, m)
            except InertiaUnavailable:
                if self.size > INERTIA_DENSE_LIMIT:
                    raise
        neg = self.inertia.negative - m
        if neg < 0:
            raise SolverError("the constraint Jacobian is rank deficient here: the index is undefined")
        return int(neg)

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


AUGMENTED_RHO = (1e4, 1e6, 1e8)  # rho in units of max|H| / median |J_i|^2: two in a row must agree
PIVOT_FLOOR = 1e-11  # a diagonal pivot below this times max|H| makes the count unreliable


def _negative_pivots(matrix, scale: float) -> int:
    lu = spla.splu(sp.csc_matrix(matrix), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options=dict(SymmetricMode=True))
    if not np.array_equal(lu.perm_r, lu.perm_c):
        raise InertiaUnavailable("the augmented Hessian needed off-diagonal pivots: its inertia is not read off the factorisation")
    d = lu.U.diagonal()
    if float(np.min(np.abs(d))) <= PIVOT_FLOOR * scale:
        raise InertiaUnavailable("a pivot of the augmented Hessian is negligible (the state is at or near a bifurcation): the index is not decided")
    return int(np.count_nonzero(d < 0))


def augmented_index(matrix, m: int) -> int:
    """The index of a sparse KKT matrix ``[[H, J^T], [J, 0]]`` (``m`` constraint rows) from ``H + rho J^T J``."""
    k = sp.csc_matrix(matrix)
    n = k.shape[0] - m
    h, j = k[:n, :n], k[n:, :n]
    rows = np.asarray(j.multiply(j).sum(axis=1)).ravel()
    if np.any(rows == 0):
        raise SolverError("the constraint Jacobian has a zero row: the index is undefined")
    scale = float(abs(h).max())
    unit = scale / float(np.median(rows))
    jtj = (j.T @ j).tocsc()
    counts = []
    for f in AUGMENTED_RHO:  # the count can only fall as rho grows (the Schur complement rises to Z^T H Z)
        counts.append(_negative_pivots(h + (f * unit) * jtj, scale))
        if len(counts) >= 2 and counts[-1] == counts[-2]:
            return counts[-1]
    raise InertiaUnavailable(f"the augmented count changes with rho ({', '.join(map(str, counts))} negative pivots at rho = "
                             f"{', '.join(f'{f:.0e}' for f in AUGMENTED_RHO)}): the state is too near a bifurcation for the index to be decided")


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


def gram_solve(jacobian, rhs: np.ndarray) -> np.ndarray | None:
    """``(J J^T)^-1 rhs`` by a sparse factorisation, for a sparse ``J`` of full row rank (a large cluster's constraints);
    None for a dense ``J`` or a singular ``J J^T`` (the caller's dense least squares then decides)."""
    if not sp.issparse(jacobian):
        return None
    try:
        return spla.splu(sp.csc_matrix(jacobian @ jacobian.T)).solve(rhs)
    except RuntimeError:  # rank deficient
        return None


def rank_margin(jacobian) -> float:
    """Smallest over largest singular value of the row-normalised constraint Jacobian (0: degenerate rows).

    A sparse Jacobian (a large cluster) gets the extreme eigenvalues of ``J J^T`` by Lanczos (shift-invert
    at 0 for the least; a singular ``J J^T`` is margin 0).
    """
    if sp.issparse(jacobian):
        rows = np.sqrt(np.asarray(jacobian.multiply(jacobian).sum(axis=1)).ravel())
        jn = sp.diags(1.0 / np.where(rows > 0, rows, 1.0)) @ jacobian
        gram = sp.csc_matrix(jn @ jn.T)
        try:
            least = spla.eigsh(gram, k=1, sigma=0.0, which="LM", return_eigenvectors=False)[0]
        except RuntimeError:  # exactly singular
            return 0.0
        most = spla.eigsh(gram, k=1, which="LA", return_eigenvectors=False)[0]
        return float(math.sqrt(max(least, 0.0) / most))
    jac = np.asarray(jacobian)
    norms = np.linalg.norm(jac, axis=1, keepdims=True)
    sv = np.linalg.svd(jac / np.where(norms > 0, norms, 1.0), compute_uv=False)
    return float(sv[-1] / sv[0])
