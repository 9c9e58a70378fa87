"""Feasible starting shapes for the lattice cells: the exact analytic cell, or a rounded polygon.

Both give, per piece, the tangent angle at the Lobatto points and the length, and the
junction positions, laid out as in :class:`._kkt.Layout` for :func:`._graph.periodic_lattice`.
Cell ``c`` of a chain with several cells per period is the same shape shifted by ``c R``.
"""

from __future__ import annotations

import math

import numpy as np

from .. import analytic
from ..analytic import _integrals as ig
from ..lattice import Lattice
from ._graph import Cluster, contact_normals
from ._system import Layout
from ._spectral import spectral


def _arc_angles_analytic(q: float, adhesion: float, phi0: float, u: np.ndarray) -> tuple[np.ndarray, float]:
    """Relative tangent angle psi(u) in [-phi0, phi0] on an analytic free arc, and its length 2 s0.

    Inverts ``s(psi)`` (``_integrals.partial_arc``) by Newton with ``ds/dpsi = 1/curvature``.
    """
    k = math.sin(phi0 / 2.0)
    root_w = math.sqrt(adhesion)
    s0 = float(ig.partial_arc(q, k, np.array([phi0]))[0][0]) / root_w
    target = np.abs(2.0 * u - 1.0) * s0
    psi = phi0 * target / s0
    for _ in range(60):
        s = ig.partial_arc(q, k, psi)[0] / root_w
        t = np.sin(psi / 2.0) / k
        curvature = root_w * np.sqrt(q + (1.0 - q) * t * t)
        step = (s - target) * curvature
        psi = np.clip(psi - step, 0.0, phi0)
        if np.max(np.abs(step)) < 1e-15:
            break
    return np.sign(2.0 * u - 1.0) * psi, 2.0 * s0


def _rounded_polygon(lattice: Lattice, spacing: float) -> tuple[float, float]:
    """(contact length, arc radius) of the cell made of straight contacts and circular arcs, perimeter 2 pi.

    Chain: the stadium, arcs of radius R/2.  Square, hexagon: the regular n-gon of apothem
    ``R/2 - r`` offset by ``r``, ``n (R - 2 r) tan(pi/n) + 2 pi r = 2 pi``.  Exists for
    ``compressed_limit < R < 2``.
    """
    n = lattice.neighbours
    if n == 2:
        radius = 0.5 * spacing
        return math.pi * (1.0 - 0.5 * spacing), radius
    tan = math.tan(math.pi / n)
    radius = (2.0 * math.pi - n * spacing * tan) / (2.0 * math.pi - 2.0 * n * tan)
    return (spacing - 2.0 * radius) * tan, radius


def rounded_polygon_area(lattice: Lattice, spacing: float) -> float:
    """Area of the rounded polygon: the largest area of a curve of length 2 pi between straight contacts R apart."""
    contact, radius = _rounded_polygon(lattice, spacing)
    n = lattice.neighbours
    if n == 2:
        return math.pi * radius**2 + contact * spacing
    apothem = 0.5 * spacing - radius
    return 0.5 * n * contact * apothem + n * contact * radius + math.pi * radius**2


def start_vector(cluster: Cluster, order: int, lattice: Lattice, adhesion: float, spacing: float, shape: str = "analytic") -> np.ndarray:
    """Unknowns x of the lattice cell at spacing R: ``shape`` is ``"analytic"`` or ``"rounded"``."""
    lay = Layout(cluster, order, ())
    u = spectral(order).nodes
    n = lattice.neighbours
    phi0 = math.pi / n
    if shape == "analytic":
        st = analytic.states_at_spacing(lattice, adhesion, spacing)
        q = float(st.shape_parameter[0])
        contact = float(st.contact_length[0])
        psi, arc_length = _arc_angles_analytic(q, adhesion, phi0, u)
    elif shape == "rounded":
        contact, radius = _rounded_polygon(lattice, spacing)
        if not (contact > 0 and radius > 0):
            raise ValueError(f"no rounded polygon of perimeter 2 pi at spacing {spacing}")
        psi, arc_length = phi0 * (2.0 * u - 1.0), 2.0 * phi0 * radius
    else:
        raise ValueError(f"unknown starting shape {shape!r}")
    x = np.zeros(lay.size)
    normals = contact_normals(lattice)
    # a contact piece is identified by its start junction; junction 2j/2j+1 of contact j
    cells = len(cluster.cells)
    for p, piece in enumerate(cluster.pieces):
        if piece.kind != "contact":
            continue
        if cells == 1:
            alpha, centre = normals[p], np.zeros(2)
        else:  # chain with several cells: contact c lies right of cell c
            alpha, centre = 0.0, np.array([p * spacing, 0.0])
        tangent = np.array([math.cos(alpha + 0.5 * math.pi), math.sin(alpha + 0.5 * math.pi)])
        mid = centre + 0.5 * spacing * np.array([math.cos(alpha), math.sin(alpha)])
        x[lay.theta(p)] = alpha + 0.5 * math.pi
        x[lay.ell(p)] = contact
        x[lay.junction(piece.start)] = mid - 0.5 * contact * tangent
        x[lay.junction(piece.end)] = mid + 0.5 * contact * tangent
    for cell in cluster.cells:
        # traversal 2i is the i-th contact of the cell (normal alpha_i), 2i+1 the free arc after it
        for i in range(0, len(cell), 2):
            arc = cell[i + 1].piece
            alpha = (normals[i // 2] if cells == 1 else (0.0 if i == 0 else math.pi))
            base = alpha + 0.5 * math.pi + phi0
            x[lay.theta(arc)] = base + psi
            x[lay.ell(arc)] = arc_length
    return x
