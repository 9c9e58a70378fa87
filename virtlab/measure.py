"""Measurements on relaxed states: strains, pressures, moduli and failure (paper Sec. III).

Pure functions of :class:`~virtlab.solvers.CellStates`; every solver's output is measured the
same way, so the analytic and discrete solvers are compared like for like.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .lattice import Lattice
from .solvers import CellStates, Reference
from .types import FloatArray

SUMMARY_COLUMNS = (
    "lattice",
    "omega",
    "R0",
    "H0",
    "E0",
    "reference_index",
    "stiffness",
    "youngs_modulus",
    "poisson_ratio",
    "bulk_modulus",
    "stiffness_compression",
    "stiffness_tension",
    "linear_strain_low",
    "linear_strain_high",
    "stable_strain_low",
    "stable_strain_high",
    "failure_strain",
    "failure_area_strain",
    "failure_force",
    "failure_pressure",
    "modulus_note",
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
    """The headline numbers of one scene; ``None`` where the paper defines no such quantity, or where it is
    not defined for this state (see ``modulus_note``).

    Moduli (stiffness, Young's modulus, Poisson ratio, bulk modulus) are given only where the unloaded state
    is stable and the followed path is smooth about it over the strain tolerance (:class:`~virtlab.solvers.Reference`);
    otherwise the one-sided secant stiffnesses say what a small compression or extension measures.
    ``linear_strain_*`` bound the strains over which the path is smooth, ``stable_strain_*`` where its branch is stable.
    """

    lattice: str
    omega: float
    R0: float
    H0: float
    E0: float
    reference_index: int | None
    stiffness: float | None
    youngs_modulus: float | None
    poisson_ratio: float | None
    bulk_modulus: float | None
    stiffness_compression: float | None
    stiffness_tension: float | None
    linear_strain_low: float
    linear_strain_high: float
    stable_strain_low: float
    stable_strain_high: float
    failure_strain: float
    failure_area_strain: float
    failure_force: float | None
    failure_pressure: float | None
    modulus_note: str

    def row(self) -> dict:
        return {name: getattr(self, name) for name in SUMMARY_COLUMNS}


def summarize(lattice: Lattice, omega: float, reference: Reference, failure: CellStates) -> Summary:
    """Moduli at the unloaded state (where defined) and strength at failure (Eqs. 32-43)."""
    r0, h0, k = reference.spacing, reference.height, reference.stiffness
    r_fail = float(failure.spacing[0])
    f_fail = float(failure.force[0])
    chain = lattice.name == "chain"
    p_fail = pressure(lattice, f_fail, r0)
    ok = reference.modulus_defined
    return Summary(
        lattice=lattice.name,
        omega=float(omega),
        R0=r0,
        H0=h0,
        E0=reference.energy,
        reference_index=reference.index,
        stiffness=k if ok else None,
        youngs_modulus=(k * r0 / h0 if chain else None) if ok else None,  # Eq. 33
        poisson_ratio=(-reference.height_slope if chain else None) if ok else None,  # Eq. 34
        bulk_modulus=bulk_modulus(lattice, k) if ok else None,
        stiffness_compression=reference.stiffness_compression,
        stiffness_tension=reference.stiffness_tension,
        linear_strain_low=float(strain(reference.linear_range[0], r0)),
        linear_strain_high=float(strain(reference.linear_range[1], r0)),
        stable_strain_low=float(strain(reference.stable_range[0], r0)),
        stable_strain_high=float(strain(reference.stable_range[1], r0)),
        failure_strain=float(strain(r_fail, r0)),
        failure_area_strain=float(area_strain(r_fail, r0)),
        failure_force=f_fail if chain else None,
        failure_pressure=None if p_fail is None else float(p_fail),
        modulus_note=reference.note,
    )
