"""Geometric estimates of the area-constrained periodic states (seed paper Sec. IV.C, Eqs. 44-47).

Each is the cell made of circular arcs of one radius r and straight contacts of one length l,
with perimeter 2 pi and area pi v fixed; derived here, not copied from the paper:

* **chain stadium** (two half circles, two contacts; Fig. 12b): 2 pi r + 2 l = 2 pi and
  pi r^2 + 2 r l = pi v give r^2 - 2 r + v = 0, so r = 1 - sqrt(1 - v) and
  ``R_s = 2 r = 2 - 2 sqrt(1 - v)`` (Eq. 44); the energy pi/r - omega l is
  ``E_t = pi/v + pi (1/v - omega) sqrt(1 - v)`` (Eq. 45), smallest at
  ``v* = (2 sqrt(omega) - 1)/omega`` (Eq. 46), where R_s = 2/sqrt(omega) is the Delta p = 0 spacing.
* **square rhombus cell** (four quarter circles, four contacts; Fig. 15a): 2 pi r + 4 l = 2 pi and
  (l + 2 r)^2 - (4 - pi) r^2 = pi v give (4 - pi) r^2 - 2 (4 - pi) r - (pi - 4 v) = 0, so
  r = 1 - 2 sqrt((1 - v)/(4 - pi)) and ``R_s = l + 2 r = 2 - sqrt((1 - v)(4 - pi))``.
  The paper prints Eq. 47 as 2 - 2 sqrt((1 - v)(4 - pi)), a factor 2 too many under the root's
  coefficient: at v = 0.94 that gives 1.546, while the paper's own quoted value, 1.773, is the
  value of the corrected form (1.77305).

The largest area a length 2 pi can enclose between two parallel contacts a distance R apart is the
stadium's: ``v_max(R) = R - R^2/4`` (used as the feasibility edge of the chain).
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class ArcCellEstimate:
    """A cell of circular arcs of radius ``radius`` and straight contacts of length ``contact_length``."""

    spacing: float
    radius: float
    contact_length: float
    energy: float


def _check_volume(reduced_volume: float) -> None:
    if not 0.0 < reduced_volume < 1.0:
        raise ValueError(f"reduced volume {reduced_volume!r} must lie in (0, 1)")


def chain_stadium(reduced_volume: float, adhesion: float) -> ArcCellEstimate:
    """The stadium cell of the chain at fixed area (Eqs. 44-45)."""
    _check_volume(reduced_volume)
    root = math.sqrt(1.0 - reduced_volume)
    radius = 1.0 - root
    contact = math.pi * root  # (2 pi - 2 pi r)/2
    # bending: two half circles = one full circle, pi/r; adhesion: two contacts, -omega B/2 each
    energy = math.pi / radius - adhesion * contact
    return ArcCellEstimate(2.0 * radius, radius, contact, energy)


def optimal_reduced_volume(adhesion: float) -> float:
    """v* = (2 sqrt(omega) - 1)/omega, where the stadium energy of Eq. 45 is least (Eq. 46)."""
    return (2.0 * math.sqrt(adhesion) - 1.0) / adhesion


def square_rhombus(reduced_volume: float, adhesion: float) -> ArcCellEstimate:
    """Four quarter circles and four equal straight contacts at fixed area (corrected Eq. 47)."""
    _check_volume(reduced_volume)
    root = math.sqrt((1.0 - reduced_volume) / (4.0 - math.pi))
    radius = 1.0 - 2.0 * root
    if radius <= 0.0:
        raise ValueError(f"no quarter-circle cell of perimeter 2 pi has reduced volume {reduced_volume!r}")
    contact = 0.5 * math.pi * (1.0 - radius)
    # bending: four quarter circles = one circle, pi/r; adhesion: four contacts, -omega B/2 each
    energy = math.pi / radius - 2.0 * adhesion * contact
    return ArcCellEstimate(contact + 2.0 * radius, radius, contact, energy)


def chain_max_reduced_volume(spacing: float) -> float:
    """Largest reduced volume of a length-2 pi curve between straight contacts ``spacing`` apart."""
    return spacing - spacing * spacing / 4.0
