"""Measurements on relaxed states: strains, pressures, moduli and failure (paper Sec. III).

Pure functions of :class:`~virtlab.solvers.CellStates`; every solver's output is measured the
same way, so the analytic and discrete solvers are compared like for like.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .lattice import Lattice
from .solvers import CellStates
from .types import FloatArray

SUMMARY_COLUMNS = (
    "lattice",
    "omega",
    "R0",
    "H0",
    "E0",
    "stiffness",
    "youngs_modulus",
    "poisson_ratio",
    "bulk_modulus",
    "failure_strain",
    "failure_area_strain",
    "failure_force",
    "failure_pressure",
)


def strain(spacing: FloatArray, r0: float) -> FloatArray:
    """Uniaxial strain ``xi = (R - R0)/R0`` (Eq. 36)."""
    return (np.asarray(spacing) - r0) / r0


def area_strain(spacing: FloatArray, r0: float) -> FloatArray:
    """Area ('volume') strain ``sigma = R^2/R0^2 - 1`` (after Eq. 41)."""
    ratio = np.asarray(spacing) / r0
    return (ratio - 1.0) * (ratio + 1.0)  # no cancellation near R0


def pressure(lattice: Lattice, force: FloatArray, r0: float) -> FloatArray | None:
    """Pressure on the circumscribed polygon, ``P = c F / R0`` (Eqs. 40, 41); None for the chain.

    The paper divides by the reference spacing R0 (an engineering pressure), not by R.
    """
    c = lattice.pressure_factor
    return None if c is None else c * np.asarray(force) / r0


def bulk_modulus(lattice: Lattice, stiffness: float) -> float | None:
    """``K_A = dP/dsigma`` at R0: ``K/4`` for the square (Eqs. 38-39), ``sqrt(3) K/6`` (Eqs. 42-43)."""
    if lattice.name == "square":
        return 0.25 * stiffness  # K_A = K_S/2, K_S = K/2
    if lattice.name == "hexagonal":
        return math.sqrt(3.0) / 2.0 * stiffness / 3.0  # K_A = (sqrt 3/2) K_H, K_H = K/3
    return None


@dataclass(frozen=True)
class Summary:
    """The headline numbers of one scene; ``None`` where the paper defines no such quantity."""

    lattice: str
    omega: float
    R0: float
    H0: float
    E0: float
    stiffness: float
    youngs_modulus: float | None
    poisson_ratio: float | None
    bulk_modulus: float | None
    failure_strain: float
    failure_area_strain: float
    failure_force: float | None
    failure_pressure: float | None

    def row(self) -> dict:
        return {name: getattr(self, name) for name in SUMMARY_COLUMNS}


def summarize(lattice: Lattice, omega: float, equilibrium: CellStates, failure: CellStates) -> Summary:
    """Moduli at the equilibrium and strength at failure (Eqs. 32-43)."""
    r0 = float(equilibrium.spacing[0])
    h0 = float(equilibrium.height[0])
    k = float(equilibrium.stiffness[0])
    r_fail = float(failure.spacing[0])
    f_fail = float(failure.force[0])
    chain = lattice.name == "chain"
    p_fail = pressure(lattice, f_fail, r0)
    return Summary(
        lattice=lattice.name,
        omega=float(omega),
        R0=r0,
        H0=h0,
        E0=float(equilibrium.energy[0]),
        stiffness=k,
        youngs_modulus=k * r0 / h0 if chain else None,  # Eq. 33
        poisson_ratio=-float(equilibrium.height_slope[0]) if chain else None,  # Eq. 34
        bulk_modulus=bulk_modulus(lattice, k),
        failure_strain=float(strain(r_fail, r0)),
        failure_area_strain=float(area_strain(r_fail, r0)),
        failure_force=f_fail if chain else None,
        failure_pressure=None if p_fail is None else float(p_fail),
    )
