"""The symmetry group of a state, computed from its geometry (D6, D4, D2, D1, C2, C1, ...).

A rotation by ``2 pi / n`` or a reflection about a line through the cluster's centre is a symmetry when
it maps every cell onto a cell (a permutation found from the cells' centroids) and each cell's shape onto
its image's: the cells' area moments up to third order, computed on outlines sampled uniformly in each
piece's parameter, agree after the map to ``tolerance`` (relative to the cluster's size).  Uniform
sampling maps onto itself under any symmetry of the state (pieces map onto pieces, ``u`` onto ``u`` or
``1 - u``), so a symmetric state passes to rounding and the tolerance only has to cover the solver's.

The group is ``Dn`` (n rotations and n mirror lines) or ``Cn`` (rotations only); ``asymmetry`` is the
largest mismatch of the best candidate that was rejected, to show how clearly a symmetry is broken.
For a periodic lattice the group is that of the cell of the reference period about its centroid.
"""

from __future__ import annotations

import math
from math import comb, factorial
from dataclasses import dataclass

import numpy as np

from ._geometry import outline

SAMPLES = 24  # points per piece for the moments


@dataclass(frozen=True)
class Symmetry:
    """A point group: ``rotations`` n (C_n) and the mirror lines' angles (radians, in [0, pi))."""

    rotations: int
    mirrors: tuple[float, ...]
    centre: tuple[float, float]
    asymmetry: float  # the smallest mismatch among the operations that were not symmetries (inf if none failed)

    @property
    def name(self) -> str:
        return f"{'D' if self.mirrors else 'C'}{self.rotations}"

    def __str__(self) -> str:
        return self.name


def _moments(pts: np.ndarray) -> np.ndarray:
    """Area, centroid, and the central moments of order 2 and 3 of a closed polygon (Green's theorem)."""
    x0, y0 = pts[:-1, 0], pts[:-1, 1]
    x1, y1 = pts[1:, 0], pts[1:, 1]
    cross = x0 * y1 - x1 * y0
    area = 0.5 * cross.sum()
    cx = ((x0 + x1) * cross).sum() / (6 * area)
    cy = ((y0 + y1) * cross).sum() / (6 * area)
    # central moments by the triangle fan from the centroid, exact for the polygon: integrate monomials
    ax, ay, bx, by = x0 - cx, y0 - cy, x1 - cx, y1 - cy
    tri = 0.5 * (ax * by - bx * ay)

    def integral(p, q):
        # int over the triangles (0, a, b) of x^p y^q, exactly: x = s a + t b on the unit simplex, where
        # int s^i t^j = i! j! / (i + j + 2)!, and the Jacobian is 2 |T| (signed)
        res = np.zeros_like(tri)
        for i in range(p + 1):
            for j in range(q + 1):
                # coordinates: x = s ax + t bx, y = s ay + t by over the unit simplex (s, t >= 0, s + t <= 1)
                coef = comb(p, i) * comb(q, j)
                ps, pt = i + j, (p - i) + (q - j)
                simplex = factorial(ps) * factorial(pt) / factorial(ps + pt + 2)
                res = res + coef * (ax**i) * (bx ** (p - i)) * (ay**j) * (by ** (q - j)) * simplex
        return (2 * tri * res).sum()

    m2 = [integral(2, 0), integral(1, 1), integral(0, 2)]
    m3 = [integral(3, 0), integral(2, 1), integral(1, 2), integral(0, 3)]
    return np.array([area, cx, cy, *m2, *m3])


def _transform(moments: np.ndarray, matrix: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """The moments of the image of a cell under ``y = centre + matrix (x - centre)`` (an orthogonal matrix)."""
    area, cx, cy = moments[:3]
    c = centre + matrix @ (np.array([cx, cy]) - centre)
    (a, b), (d, e) = matrix
    xx, xy, yy = moments[3:6]
    n_xx = a * a * xx + 2 * a * b * xy + b * b * yy
    n_xy = a * d * xx + (a * e + b * d) * xy + b * e * yy
    n_yy = d * d * xx + 2 * d * e * xy + e * e * yy
    t = np.zeros((2, 2, 2))
    m30, m21, m12, m03 = moments[6:]
    t[0, 0, 0] = m30
    t[0, 0, 1] = t[0, 1, 0] = t[1, 0, 0] = m21
    t[0, 1, 1] = t[1, 0, 1] = t[1, 1, 0] = m12
    t[1, 1, 1] = m03
    r = np.einsum("ia,jb,kc,abc->ijk", matrix, matrix, matrix, t)
    return np.array([area, c[0], c[1], n_xx, n_xy, n_yy, r[0, 0, 0], r[0, 0, 1], r[0, 1, 1], r[1, 1, 1]])


def _rotation(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


def _reflection(angle: float) -> np.ndarray:
    c, s = math.cos(2 * angle), math.sin(2 * angle)
    return np.array([[c, s], [s, -c]])


def symmetry_of(state, tolerance: float = 1e-6, max_rotations: int = 12) -> Symmetry:
    """The point group of ``state`` (its cells' shapes and places), see the module docstring."""
    pr = state.problem
    cells = [0] if pr.geometry is not None else list(range(pr.cell_count))
    mom = np.array([_moments(outline(state, c, SAMPLES)) for c in cells])
    areas = mom[:, 0]
    centre = (mom[:, 1:3] * areas[:, None]).sum(axis=0) / areas.sum()
    size = max(float(np.max(np.linalg.norm(mom[:, 1:3] - centre, axis=1))), math.sqrt(float(np.mean(areas))))
    scale = np.array([size**2, size, size, size**4, size**4, size**4, size**5, size**5, size**5, size**5])

    def mismatch(matrix: np.ndarray) -> float:
        images = np.array([_transform(m, matrix, centre) for m in mom])
        worst = 0.0
        for img in images:
            d = np.max(np.abs(mom - img) / scale, axis=1)
            worst = max(worst, float(np.min(d)))
        return worst

    rejected = math.inf
    rotations = 1
    for n in range(max_rotations, 1, -1):
        err = mismatch(_rotation(2 * math.pi / n))
        if err <= tolerance:
            rotations = n
            break
        rejected = min(rejected, err)
    # candidate mirror lines: through the centre and a cell centroid, between two, or along the principal axes
    angles = []
    for c in mom[:, 1:3]:
        v = c - centre
        if np.linalg.norm(v) > 1e-9 * size:
            angles.append(math.atan2(v[1], v[0]))
    extra = [0.5 * (a + b) for i, a in enumerate(angles) for b in angles[i + 1 :]]
    whole = mom[:, 3:6].sum(axis=0)
    principal = 0.5 * math.atan2(2 * whole[1], whole[0] - whole[2])
    candidates = [principal, principal + 0.5 * math.pi] + angles + extra
    if rotations > 1:
        candidates += [principal + k * math.pi / rotations for k in range(rotations)]
    found: list[float] = []
    for a in candidates:
        a = a % math.pi
        if any(abs(math.remainder(a - f, math.pi)) < 1e-6 for f in found):
            continue
        err = mismatch(_reflection(a))
        if err <= tolerance:
            found.append(a)
        else:
            rejected = min(rejected, err)
        if len(found) == rotations:
            break
    if found and rotations > 1:  # a group with n rotations and one mirror has n mirrors
        base = found[0]
        found = [(base + k * math.pi / rotations) % math.pi for k in range(rotations)]
    return Symmetry(rotations, tuple(sorted(found)), (float(centre[0]), float(centre[1])), rejected)
