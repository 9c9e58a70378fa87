"""A straightforward scipy.integrate.quad implementation of the unit-cell integrals (the baseline).

What a careful user would write without virtlab: the free-arc integrals of paper Eqs. 23, 26
and 30 by adaptive quadrature over the tangent angle, and R -> shape by Brent's method.  Used
only to measure virtlab's speed against; written independently of virtlab's Carlson forms.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
from scipy.integrate import IntegrationWarning, quad
from scipy.optimize import brentq

_OPTS = dict(epsabs=1e-13, epsrel=1e-12, limit=200)


def cell(n: int, omega: float, q: float) -> dict:
    """Per-cell quantities at shape parameter q (phidot^2 = omega (q + (1-q) sin^2(phi/2)/sin^2(phi0/2)))."""
    phi0 = math.pi / n
    k2 = math.sin(phi0 / 2) ** 2

    def rate(phi):
        return math.sqrt(omega * (q + (1 - q) * math.sin(phi / 2) ** 2 / k2))

    s0 = quad(lambda p: 1 / rate(p), 0, phi0, **_OPTS)[0]
    x0 = quad(lambda p: math.cos(p) / rate(p), 0, phi0, **_OPTS)[0]
    y0 = quad(lambda p: math.sin(p) / rate(p), 0, phi0, **_OPTS)[0]
    bend = quad(lambda p: 0.5 * rate(p), 0, phi0, **_OPTS)[0]
    contact = 2 * (phi0 - s0)
    cot = 0.0 if n == 2 else math.cos(phi0) / math.sin(phi0)
    spacing = 2 * x0 / math.sin(phi0) + contact * cot
    height = 2 * x0 * cot + contact / math.sin(phi0) + 2 * y0
    energy = (2 * math.pi / phi0) * (bend - omega * contact / 4)
    return {"spacing": spacing, "energy": energy, "contact_length": contact, "height": height}


def curve(n: int, omega: float, spacings: np.ndarray) -> dict[str, np.ndarray]:
    """Relaxed cells at prescribed spacings: brentq on log q for each spacing."""
    out = {key: [] for key in ("spacing", "energy", "contact_length", "height")}
    with warnings.catch_warnings():
        # quad warns when it cannot prove the requested tolerance; the benchmark checks the error itself
        warnings.simplefilter("ignore", IntegrationWarning)
        return _curve(n, omega, spacings, out)


def _curve(n, omega, spacings, out):
    for r in spacings:
        u = brentq(lambda u: cell(n, omega, math.exp(u))["spacing"] - r, -40.0, 40.0, xtol=1e-15, rtol=1e-15)
        for key, value in cell(n, omega, math.exp(u)).items():
            out[key].append(value)
    return {key: np.array(values) for key, values in out.items()}
