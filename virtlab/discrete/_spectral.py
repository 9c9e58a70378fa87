"""Lobatto-point calculus on the unit interval u in [0, 1], one set of matrices per resolution.

Each piece of a cell outline carries its tangent angle theta at the N + 1 Lobatto points
(Legendre-Gauss-Lobatto by default, ``u_0 = 0``, ``u_N = 1``).  With ``s = ell * u`` the arc length:

* ``weights``      Gauss-Lobatto weights (exact for degree <= 2N - 1; Clenshaw-Curtis for the
                   Chebyshev family, exact for degree <= N), ``int_0^1 f du ~ weights @ f``
* ``cumulative``   ``Q[i, j] = int_0^{u_i} l_j(u) du`` (``l_j`` the Lagrange basis), so positions are
                   ``x_i = x_0 + ell * Q @ cos(theta)``; its last row equals ``weights``
* ``stiffness``    ``K[i, j] = int_0^1 l_i'(u) l_j'(u) du`` exactly (``D^T W D``), so the
                   bending energy of a piece is ``theta @ K @ theta / (2 ell)`` with no quadrature error
* ``area``         ``M = W Q - Q^T W`` (antisymmetric), ``int_0^1 C(u) x t(u) du ~ sin(theta) @ M @ cos(theta)``
* ``differentiation``  ``D[i, j] = l_j'(u_i)``

Derived here; the matrices are built once per N and cached.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.polynomial import chebyshev as cheb
from numpy.polynomial import legendre as leg
from scipy.special import roots_legendre

from ..types import FloatArray


@dataclass(frozen=True)
class Spectral:
    """Lobatto-point matrices for polynomials of degree ``order`` on [0, 1]."""

    order: int
    nodes: FloatArray
    weights: FloatArray
    cumulative: FloatArray
    stiffness: FloatArray
    area: FloatArray
    differentiation: FloatArray
    antiderivative: FloatArray  # nodal values -> Chebyshev coefficients (degree N + 1) of int_0^u
    barycentric: FloatArray  # barycentric interpolation weights of the nodes
    family: str = "legendre"

    def interpolation(self, u: FloatArray) -> FloatArray:
        """Matrix that evaluates the interpolant at the points ``u`` (barycentric, stable)."""
        u = np.atleast_1d(np.asarray(u, dtype=float))
        bary = self.barycentric
        diff = u[:, None] - self.nodes[None, :]
        exact = diff == 0.0
        with np.errstate(divide="ignore", invalid="ignore"):
            terms = bary / diff
            out = terms / terms.sum(axis=1, keepdims=True)
        rows = exact.any(axis=1)
        out[rows] = exact[rows].astype(float)
        return out

    def cumulative_at(self, u: FloatArray) -> FloatArray:
        """Rows ``int_0^{u} l_j`` at arbitrary points (for positions between nodes)."""
        x = 2.0 * np.atleast_1d(np.asarray(u, dtype=float)) - 1.0
        return cheb.chebvander(x, self.order + 1) @ self.antiderivative


def _vandermonde(n: int, x: FloatArray) -> FloatArray:
    return cheb.chebvander(x, n)


def _lobatto_points(n: int, family: str) -> tuple[FloatArray, FloatArray | None]:
    """Ascending Lobatto points on [-1, 1] (and the Gauss-Lobatto weights for the Legendre family)."""
    if family == "chebyshev":
        return -np.cos(np.pi * np.arange(n + 1) / n), None
    if family != "legendre":
        raise ValueError(f"unknown node family {family!r}")
    # interior points: roots of P_n', from the Chebyshev points, polished by Newton on P_n'
    c = np.zeros(n + 1)
    c[-1] = 1.0
    d1, d2 = leg.legder(c), leg.legder(c, 2)
    x = -np.cos(np.pi * np.arange(n + 1) / n)
    inner = np.sort(leg.legroots(d1).real) if n > 1 else np.array([])
    for _ in range(5):
        inner = inner - leg.legval(inner, d1) / leg.legval(inner, d2)
    x[1:-1] = inner
    weights = 2.0 / (n * (n + 1) * leg.legval(x, c) ** 2)
    return x, weights


@lru_cache(maxsize=32)
def spectral(order: int, family: str = "legendre") -> Spectral:
    """The cached matrices for ``order + 1`` Lobatto points (``order >= 2``).

    ``family="legendre"`` (default): Legendre-Gauss-Lobatto points and weights.  The quadrature is
    exact to degree 2N - 1, so ``K = D^T W D`` is the exact stiffness and the same weights serve the
    closure and area terms: the discrete equations are those of a spectral element method, and the
    natural boundary conditions at the junctions (the contact-point condition, paper Eq. OB1)
    converge spectrally.  ``family="chebyshev"``: Chebyshev-Lobatto points with Clenshaw-Curtis
    weights (exact K by Gauss-Legendre); energies converge spectrally too, but the end curvature
    only like N^-3.5, because the exact K meets the lumped quadrature (docs/discrete_solver.md).
    """
    if order < 2:
        raise ValueError(f"nodes_per_piece must be >= 3 (got order {order})")
    n = order
    nodes_x, lobatto_weights = _lobatto_points(n, family)
    nodes = 0.5 * (nodes_x + 1.0)
    nodes[0], nodes[-1] = 0.0, 1.0
    to_coef = np.linalg.inv(_vandermonde(n, nodes_x))
    antiderivative = np.empty((n + 2, n + 1))
    at_nodes = np.empty((n + 1, n + 1))
    for j in range(n + 1):
        unit = np.zeros(n + 1)
        unit[j] = 1.0
        antiderivative[:, j] = cheb.chebint(unit, lbnd=-1.0, scl=0.5)
        at_nodes[:, j] = 2.0 * cheb.chebval(nodes_x, cheb.chebder(unit))
    antiderivative = antiderivative @ to_coef
    differentiation = at_nodes @ to_coef
    cumulative = cheb.chebvander(nodes_x, n + 1) @ antiderivative
    cumulative[0] = 0.0
    if lobatto_weights is None:
        weights = cumulative[-1].copy()  # Clenshaw-Curtis: the integrals of the Lagrange basis
        # exact stiffness by Gauss-Legendre with N + 1 points (theta'^2 has degree 2N - 2)
        gx, gw = roots_legendre(n + 1)
        deriv = np.empty((n + 1, n + 1))
        for j in range(n + 1):
            unit = np.zeros(n + 1)
            unit[j] = 1.0
            deriv[:, j] = 2.0 * cheb.chebval(gx, cheb.chebder(unit))
        d_at_gauss = deriv @ to_coef
        stiffness = d_at_gauss.T @ (0.5 * gw[:, None] * d_at_gauss)
    else:
        weights = 0.5 * lobatto_weights
        stiffness = differentiation.T @ (weights[:, None] * differentiation)
    stiffness = 0.5 * (stiffness + stiffness.T)
    wq = weights[:, None] * cumulative
    area = wq - wq.T
    diff = nodes_x[:, None] - nodes_x[None, :]
    np.fill_diagonal(diff, 1.0)
    barycentric = 1.0 / np.prod(2.0 * diff, axis=1)  # scaled by 2 per factor against under/overflow
    barycentric /= np.max(np.abs(barycentric))
    for a in (nodes, weights, cumulative, stiffness, area, differentiation, antiderivative, barycentric):
        a.setflags(write=False)
    return Spectral(n, nodes, weights, cumulative, stiffness, area, differentiation, antiderivative, barycentric, family)
