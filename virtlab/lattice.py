"""Periodic arrangements of identical cells (seed paper Sec. II.B, Fig. 2).

Each cell of a lattice touches ``n`` neighbours along straight contacts whose normals are
``2*pi/n`` apart; the tangent angle at a contact is ``phi0 = pi/n`` (paper, after Eq. 14).
The lattice also fixes how the per-cell force ``F = dE/dR`` converts to a pressure on the
circumscribed polygon (paper Eqs. 40-41) and which bulk modulus applies (Eqs. 39, 43).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import InputError, quote
from .types import LATTICES, LatticeName


@dataclass(frozen=True)
class Lattice:
    """One of the paper's three periodic arrangements.

    Attributes
    ----------
    name : {"chain", "square", "hexagonal"}
    neighbours : int
        ``n``, the number of adhesive contacts per cell (2, 4, 6).
    """

    name: LatticeName
    neighbours: int

    @property
    def contact_angle(self) -> float:
        """``phi0 = pi/n``, the tangent angle of a contact segment (paper, after Eq. 14)."""
        return math.pi / self.neighbours

    @property
    def pressure_factor(self) -> float | None:
        """``c`` in ``P = c * F / R0``: 1/2 for the square (Eq. 40), sqrt(3)/3 for the hexagon (Eq. 41).

        ``None`` for the chain, which is loaded by a force, not a pressure.
        """
        return {"chain": None, "square": 0.5, "hexagonal": math.sqrt(3.0) / 3.0}[self.name]

    @property
    def loaded_by(self) -> str:
        return "force" if self.name == "chain" else "pressure"


CHAIN = Lattice("chain", 2)
SQUARE = Lattice("square", 4)
HEXAGONAL = Lattice("hexagonal", 6)
_BY_NAME = {lat.name: lat for lat in (CHAIN, SQUARE, HEXAGONAL)}


def get_lattice(name: str | Lattice) -> Lattice:
    """Look a lattice up by name; the one place where lattice names are validated."""
    if isinstance(name, Lattice):
        return name
    try:
        return _BY_NAME[name]
    except (KeyError, TypeError):
        raise InputError("lattice", f"unknown lattice {quote(name)}; allowed: {', '.join(LATTICES)}") from None
