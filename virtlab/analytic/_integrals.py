"""The elliptic integrals of the analytic unit cell, in forms that stay accurate everywhere.

Derived here (see ``docs/analytic_cell.md``).  On a free arc of the unit cell the first
integral (paper Eq. 21) with the contact condition (Eq. 19) gives

    phidot**2 = omega * (q + (1 - q) * t**2),      t = sin(phi/2) / sin(phi0/2),

where ``q = (C - 1)/(C - cos phi0)`` is the squared ratio of the curvature at the arc's
midpoint to the curvature at the contact.  ``q = 1`` is the equilibrium (circular arcs), ``q < 1``
tension, ``q > 1`` compression.  Unlike the paper's elliptic parameter ``m = 2/(1 - C)``, which
passes through 0 at the equilibrium and diverges at failure, ``q`` is smooth over the whole
admissible range.  With ``D = sqrt(1 - k**2 t**2)``, ``w = q + (1 - q) t**2`` and ``k = sin(phi0/2)``
the arc needs only

    I0 = int_0^1 dt / (D sqrt(w))            = R_F(q, q a, 1)
    I2 = int_0^1 t**2 dt / (D sqrt(w))       = (q/3) R_D(q a, 1, q)
    M  = int_0^1 (1 - t**2)**2 dt / (D w**1.5)

with ``a = 1 - k**2`` (substitution ``t**2 = 1/(s + 1)`` in Carlson's definitions, DLMF 19.16).
``dI0/dq`` follows from ``dR_F/dz = -R_D(x, y, z)/6`` (DLMF 19.18.1).  ``M`` is the integral that
carries every derivative of R, E and H with respect to q (``dR/dq`` is proportional to ``-M``).
"""

from __future__ import annotations

import numpy as np
from scipy.special import elliprd, elliprf, roots_legendre

from ..types import FloatArray

# M near q = 1 by Gauss-Legendre: the integrand is even in t and analytic in a Bernstein
# ellipse of parameter rho >= 2.1 for q in [0.4, 2.5] (nearest singularity: w = 0 at
# t = +-i sqrt(q/(1-q)) or t = sqrt(q/(q-1)), D = 0 at t = 1/k >= sqrt 2), so 48 nodes on
# [-1, 1] are exact to rounding (rho**-96 < 1e-30).  Outside that band the closed form below
# loses at most log10(1/|c-1|) < 0.5 digits to the divided difference.
_GL_BAND = (0.4, 2.5)
_GL_NODES, _GL_WEIGHTS = roots_legendre(48)


def first_kind(q: FloatArray, k: float) -> FloatArray:
    """``I0(q) = int_0^1 dt / sqrt((1 - k^2 t^2)(q + (1 - q) t^2))``."""
    return elliprf(q, q * (1.0 - k * k), 1.0)


def second_moment(q: FloatArray, k: float) -> FloatArray:
    """``I2(q) = int_0^1 t^2 dt / sqrt((1 - k^2 t^2)(q + (1 - q) t^2))``."""
    return q / 3.0 * elliprd(q * (1.0 - k * k), 1.0, q)


def first_kind_derivative(q: FloatArray, k: float) -> FloatArray:
    """``dI0/dq = -(1/2) int_0^1 (1 - t^2) dt / (D w^{3/2})``, exact."""
    a = 1.0 - k * k
    return -(elliprd(q * a, 1.0, q) + a * elliprd(q, 1.0, q * a)) / 6.0


def stiffness_integral(q: FloatArray, k: float) -> FloatArray:
    """``M(q) = int_0^1 (1 - t^2)^2 dt / (sqrt(1 - k^2 t^2) (q + (1 - q) t^2)^{3/2})`` (> 0).

    Outside the band around ``q = 1``:  with ``c = 1/q`` and ``s^2 = (s+1)(s+c) - (1+c)(s+1) + 1``,
    ``2 q^{3/2} M = 2 R_F(1,a,c) - (2/3)(1+c) R_D(1,a,c) + (2/3)(R_D(c,a,1) - R_D(1,a,c))/(c-1)``.
    """
    q = np.asarray(q, dtype=float)
    a = 1.0 - k * k
    out = np.empty_like(q)
    band = (q >= _GL_BAND[0]) & (q <= _GL_BAND[1])
    if np.any(band):
        t = _GL_NODES[None, :]
        qb = q[band][:, None]
        w = qb + (1.0 - qb) * t * t
        f = (1.0 - t * t) ** 2 / (np.sqrt(1.0 - k * k * t * t) * w * np.sqrt(w))
        out[band] = 0.5 * (f @ _GL_WEIGHTS)
    far = ~band
    if np.any(far):
        qf = q[far]
        c = 1.0 / qf
        rd_1ac = elliprd(1.0, a, c)
        n = (
            2.0 * elliprf(1.0, a, c)
            - (2.0 / 3.0) * (1.0 + c) * rd_1ac
            + (2.0 / 3.0) * (elliprd(c, a, 1.0) - rd_1ac) / (c - 1.0)
        )
        out[far] = n / (2.0 * qf * np.sqrt(qf))
    return out


def partial_arc(q: float, k: float, angle: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Arc length, x and y (towards the cell centre) from the arc midpoint to tangent angle ``angle``.

    In units of ``1/sqrt(omega)``.  Same substitution with the upper limit ``T = sin(angle/2)/k``:
    ``int_0^T dt/(D sqrt w) = T R_F(q, q(1 - k^2 T^2), q + (1-q) T^2)`` and likewise for ``t^2``.
    """
    T = np.sin(np.asarray(angle, dtype=float) / 2.0) / k
    y_arg = q * (1.0 - k * k * T * T)
    z_arg = q + (1.0 - q) * T * T
    i0 = T * elliprf(q, y_arg, z_arg)
    i2 = T**3 * q / 3.0 * elliprd(y_arg, z_arg, q)
    s = 2.0 * k * i0
    x = 2.0 * k * (i0 - 2.0 * k * k * i2)
    y = 4.0 * k * k * T * T / (np.sqrt(z_arg) + np.sqrt(q))
    return s, x, y
