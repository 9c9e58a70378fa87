"""Chebyshev-Lobatto calculus on the unit interval u in [0, 1], one set of matrices per resolution.

Each piece of a cell outline carries its tangent angle theta at the N + 1 Lobatto points
``u_i = (1 - cos(pi i / N)) / 2`` (``u_0 = 0``, ``u_N = 1``).  With ``s = ell * u`` the arc length:

* ``weights``      Clenshaw-Curtis weights, ``int_0^1 f du ~ weights @ f`` (exact for degree <= N)
* ``cumulative``   ``Q[i, j] = int_0^{u_i} l_j(u) du`` (``l_j`` the Lagrange basis), so positions are
                   ``x_i = x_0 + ell * Q @ cos(theta)``; its last row equals ``weights``
* ``stiffness``    ``K[i, j] = int_0^1 l_i'(u) l_j'(u) du`` exactly (Gauss-Legendre, N + 1 points), so the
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

    def interpolation(self, u: FloatArray) -> FloatArray:
        """Matrix that evaluates the interpolant at the points ``u`` (barycentric, stable)."""
        u = np.atleast_1d(np.asarray(u, dtype=float))
        n = self.order
        bary = np.ones(n + 1)
        bary[1::2] = -1.0
        bary[0] *= 0.5
        bary[-1] *= 0.5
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


def _cumulative_rows(n: int, x: FloatArray) -> FloatArray:
    nodes_x = -np.cos(np.pi * np.arange(n + 1) / n)
    to_coef = np.linalg.inv(_vandermonde(n, nodes_x))
    integrated = np.empty((len(x), n + 1))
    for j in range(n + 1):
        unit = np.zeros(n + 1)
        unit[j] = 1.0
        integrated[:, j] = cheb.chebval(x, cheb.chebint(unit, lbnd=-1.0, scl=0.5))
    return integrated @ to_coef


@lru_cache(maxsize=32)
def spectral(order: int) -> Spectral:
    """The cached matrices for ``order + 1`` Lobatto points (``order >= 2``)."""
    if order < 2:
        raise ValueError(f"nodes_per_piece must be >= 3 (got order {order})")
    n = order
    nodes_x = -np.cos(np.pi * np.arange(n + 1) / n)  # ascending on [-1, 1]
    nodes = 0.5 * (nodes_x + 1.0)
    nodes[0], nodes[-1] = 0.0, 1.0
    to_coef = np.linalg.inv(_vandermonde(n, nodes_x))
    cumulative = _cumulative_rows(n, nodes_x)
    cumulative[0] = 0.0
    weights = cumulative[-1].copy()
    # derivative d/du = 2 d/dx of the interpolant, evaluated at Gauss-Legendre points
    gx, gw = roots_legendre(n + 1)
    deriv = np.empty((n + 1, n + 1))
    for j in range(n + 1):
        unit = np.zeros(n + 1)
        unit[j] = 1.0
        deriv[:, j] = 2.0 * cheb.chebval(gx, cheb.chebder(unit))
    d_at_gauss = deriv @ to_coef
    stiffness = d_at_gauss.T @ (0.5 * gw[:, None] * d_at_gauss)
    stiffness = 0.5 * (stiffness + stiffness.T)
    wq = weights[:, None] * cumulative
    area = wq - wq.T
    at_nodes = np.empty((n + 1, n + 1))
    for j in range(n + 1):
        unit = np.zeros(n + 1)
        unit[j] = 1.0
        at_nodes[:, j] = 2.0 * cheb.chebval(nodes_x, cheb.chebder(unit))
    differentiation = at_nodes @ to_coef
    antiderivative = np.empty((n + 2, n + 1))
    for j in range(n + 1):
        unit = np.zeros(n + 1)
        unit[j] = 1.0
        antiderivative[:, j] = cheb.chebint(unit, lbnd=-1.0, scl=0.5)
    antiderivative = antiderivative @ to_coef
    for a in (nodes, weights, cumulative, stiffness, area, differentiation, antiderivative):
        a.setflags(write=False)
    return Spectral(n, nodes, weights, cumulative, stiffness, area, differentiation, antiderivative)
