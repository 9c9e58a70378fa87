"""What the seed paper quotes, for comparison in reports only (never used as output).

Each entry names the equation and the place in the paper.  Closed forms the paper gives are
evaluated here so that the report can put them beside virtlab's computed values.
"""

from __future__ import annotations

import math

POISSON_RATIO_CHAIN = 0.6369
"""Eq. 34: mu = -dH/dR at R0 for the chain, quoted as 0.6369."""


def equilibrium_energy(omega: float) -> float:
    """Eq. 36 (text after it): E = 2 pi sqrt(omega) - pi omega."""
    return 2.0 * math.pi * math.sqrt(omega) - math.pi * omega


def equilibrium_spacing(omega: float, neighbours: int) -> float:
    """Eq. 37: R0 = 2/sqrt(omega) + 2 (1 - 1/sqrt(omega)) phi0 cot phi0, phi0 = pi/n."""
    phi0 = math.pi / neighbours
    cot = 0.0 if neighbours == 2 else math.cos(phi0) / math.sin(phi0)
    return 2.0 / math.sqrt(omega) + 2.0 * (1.0 - 1.0 / math.sqrt(omega)) * phi0 * cot
