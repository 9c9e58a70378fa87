"""What is simulated: identical cells on a lattice, their adhesion and (optionally) their area."""

from __future__ import annotations

import math
from dataclasses import dataclass

from .lattice import Lattice, get_lattice


@dataclass(frozen=True)
class Scene:
    """Identical cells of perimeter 2 pi and bending rigidity kappa = 1 on a periodic lattice.

    Parameters
    ----------
    lattice : Lattice or name
        ``chain`` (n = 2), ``square`` (n = 4) or ``hexagonal`` (n = 6), paper Fig. 2.
    adhesion : float
        Dimensionless adhesion potential omega (work of adhesion, Eq. 1), > 1.
    reduced_volume : float or None
        Fixed area pi*v (paper Sec. II.C); ``None`` means no area constraint (Delta p = 0).
    """

    lattice: Lattice
    adhesion: float
    reduced_volume: float | None = None

    def __post_init__(self):
        object.__setattr__(self, "lattice", get_lattice(self.lattice))
        object.__setattr__(self, "adhesion", float(self.adhesion))

    @property
    def equilibrium_radius(self) -> float:
        """r0 = 1/sqrt(omega), radius of the free arcs at Delta p = 0 (after Eq. 36)."""
        return 1.0 / math.sqrt(self.adhesion)

    def with_adhesion(self, adhesion: float) -> "Scene":
        return Scene(self.lattice, adhesion, self.reduced_volume)
