"""The symmetry-reduced domain: the basic unit of a D_2n-symmetric lattice cell (paper Fig. 3).

A regular lattice cell (n contacts, mirror lines along the lattice vectors and the arc
bisectors) is 2n copies of one unit: a half contact (piece 0) from the contact midpoint
``P0 = (R/2, 0)`` to the detachment point J, and a half free arc (piece 1) from J to the arc
midpoint Y on the bisector at angle ``phi0 = pi/n``.  Mirror symmetry fixes the tangent at
both ends.  Per cell (kappa = 1):

    E = 2n [ theta_c.K.theta_c/(2 ell_c) + theta_a.K.theta_a/(2 ell_a) - (omega/2) ell_c ]

(each cell bends its own membrane; the paper's -(1/2) omega B per cell and contact, B = 2 ell_c),
with the constraints

    theta_c = pi/2 at every node (the contact is its own mirror image under x -> R - x, the cell's
                                  mirror composed with the lattice translation: it is straight, and the
                                  neighbour's glued membrane takes the arc's normal force at J),
    J - P0 - ell_c S_c = 0,  theta_a(0) = theta_c(1),  theta_a(1) = phi0 + pi/2,
    nhat . (J + ell_a S_a) = 0   (Y on the bisector, nhat = (-sin phi0, cos phi0)),
    2n (ell_c + ell_a) = 2 pi,   [2n A_unit = pi v],

``A_unit = (1/2)[ell_c P0 x S_c + ell_c^2 s_c.M.c_c + ell_a J x S_a + ell_a^2 s_a.M.c_a]`` (the
radial edges of the sector add nothing to Green's formula).  The Lagrangian has the same sign
convention as the full model, so gamma and dp are the per-cell multipliers of paper Eq. 2.

The KKT matrix has 2N + 6 + N + 8 rows instead of ~(3n/2)(N + 2) + 2n + 3n + 3: a 1-cell hexagon at
N = 24 shrinks from 289 to 62.  It cannot represent, nor judge stability against, the
symmetry-breaking modes of the full cell (docs/discrete_solver.md, Sec. 8).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..lattice import Lattice
from ._graph import Cluster, Piece
from ._kkt import Evaluation
from ._spectral import spectral


def _cross(a, b) -> float:
    return a[0] * b[1] - a[1] * b[0]


@dataclass(frozen=True)
class UnitLayout:
    """Unknowns ``(theta_c, ell_c, theta_a, ell_a, J)`` and constraint rows of the basic unit."""

    order: int
    with_area: bool

    @property
    def length_start(self) -> int:
        return self.order + 6

    @property
    def area_start(self) -> int:
        return self.order + 7

    @property
    def nodes(self) -> int:
        return self.order + 1

    def theta(self, p: int) -> slice:
        return slice(p * (self.order + 2), p * (self.order + 2) + self.nodes)

    def ell(self, p: int) -> int:
        return p * (self.order + 2) + self.nodes

    @property
    def junction(self) -> slice:
        return slice(2 * (self.order + 2), 2 * (self.order + 2) + 2)

    @property
    def size(self) -> int:
        return 2 * (self.order + 2) + 2

    @property
    def gauge_start(self) -> int:
        return self.area_start + (1 if self.with_area else 0)

    @property
    def constraints(self) -> int:
        return self.gauge_start


UNIT_CLUSTER = Cluster((Piece("contact", 0, 0), Piece("free", 0, 0)), 1, ())


class UnitSystem:
    """The basic unit's KKT pieces, with the interface :func:`._newton.newton` uses."""

    def __init__(self, lattice: Lattice, order: int, adhesion: float, area: float | None = None):
        self.lattice = lattice
        self.copies = 2 * lattice.neighbours
        self.phi0 = math.pi / lattice.neighbours
        self.bisector = np.array([math.cos(self.phi0), math.sin(self.phi0)])
        if lattice.neighbours == 2:
            self.bisector = np.array([0.0, 1.0])
        self.normal = np.array([-self.bisector[1], self.bisector[0]])
        self.layout = UnitLayout(order, area is not None)
        self.cluster = UNIT_CLUSTER
        self.spec = spectral(order)
        self.adhesion = float(adhesion)
        self.areas = None if area is None else np.array([float(area)])

    def with_areas(self, areas) -> "UnitSystem":
        return UnitSystem(self.lattice, self.layout.order, self.adhesion, None if areas is None else float(np.mean(areas)))

    # ------------------------------------------------------------------------------------------
    def _sector_area(self, x, spacing, grad, hess, dp):
        """``A_unit`` with its gradient (into ``grad``) and ``dp`` x Hessian (into ``hess``, if given)."""
        lay, w, Mm = self.layout, self.spec.weights, self.spec.area
        total = 0.0
        for p in (0, 1):
            th, il = lay.theta(p), lay.ell(p)
            theta, ell = x[th], x[il]
            c, s = np.cos(theta), np.sin(theta)
            wc, ws = w * c, w * s
            S = np.array([wc.sum(), ws.sum()])
            point = np.array([0.5 * spacing, 0.0]) if p == 0 else x[lay.junction]
            mc, ms = Mm @ c, Mm @ s
            f = s @ mc
            gf = c * mc + s * ms
            total += 0.5 * ell * _cross(point, S) + 0.5 * ell**2 * f
            grad[th] += 0.5 * ell * (point[0] * wc + point[1] * ws) + 0.5 * ell**2 * gf
            grad[il] += 0.5 * _cross(point, S) + ell * f
            if p == 1:
                grad[lay.junction] += 0.5 * ell * np.array([S[1], -S[0]])
            if hess is not None and dp != 0.0:
                h_tt = (0.5 * ell**2) * (Mm * (np.outer(s, c) - np.outer(c, s)))
                h_tt[np.diag_indices_from(h_tt)] += 0.5 * ell**2 * (c * ms - s * mc) + 0.5 * ell * (-point[0] * ws + point[1] * wc)
                hess[th, th] += dp * h_tt
                h_tl = 0.5 * (point[0] * wc + point[1] * ws) + ell * gf
                hess[th, il] += dp * h_tl
                hess[il, th] += dp * h_tl
                hess[il, il] += dp * f
                if p == 1:
                    js = lay.junction
                    h_tp = 0.5 * ell * np.column_stack([wc, ws])
                    hess[th, js] += dp * h_tp
                    hess[js, th] += dp * h_tp.T
                    h_lp = 0.5 * np.array([S[1], -S[0]])
                    hess[il, js] += dp * h_lp
                    hess[js, il] += dp * h_lp
        return total

    def evaluate(self, x: np.ndarray, lam: np.ndarray, spacing: float) -> Evaluation:
        lay, spec = self.layout, self.spec
        n, m = lay.size, lay.constraints
        w, K = spec.weights, spec.stiffness
        k2 = self.copies
        grad, hess = np.zeros(n), np.zeros((n, n))
        g, jac = np.zeros(m), np.zeros((m, n))
        energy = 0.0
        trig = []
        for p in (0, 1):
            th, il = lay.theta(p), lay.ell(p)
            theta, ell = x[th], x[il]
            rel = theta - theta[0]
            kt = K @ rel
            tkt = rel @ kt
            energy += k2 * 0.5 * tkt / ell
            grad[th] += k2 * kt / ell
            grad[il] += -k2 * 0.5 * tkt / ell**2
            hess[th, th] += (k2 / ell) * K
            hess[th, il] += -(k2 / ell**2) * kt
            hess[il, th] += -(k2 / ell**2) * kt
            hess[il, il] += k2 * tkt / ell**3
            trig.append((np.cos(theta), np.sin(theta)))
        energy -= k2 * 0.5 * self.adhesion * x[lay.ell(0)]
        grad[lay.ell(0)] -= k2 * 0.5 * self.adhesion
        th_c, th_a = lay.theta(0), lay.theta(1)
        il_c, il_a = lay.ell(0), lay.ell(1)
        js = lay.junction
        c_c, s_c = trig[0]
        c_a, s_a = trig[1]
        # rows 0..N: the contact is straight along x = R/2 (it is its own mirror image under x -> R - x,
        # the cell's mirror composed with the lattice translation)
        nc = lay.nodes
        g[:nc] = x[th_c] - 0.5 * math.pi
        jac[np.arange(nc), np.arange(th_c.start, th_c.stop)] = 1.0
        # rows N+1, N+2: closure of the half contact
        r1, r2 = nc, nc + 1
        ell_c = x[il_c]
        S_c = np.array([w @ c_c, w @ s_c])
        g[r1 : r2 + 1] = x[js] - np.array([0.5 * spacing, 0.0]) - ell_c * S_c
        jac[r1, th_c] = ell_c * w * s_c
        jac[r2, th_c] = -ell_c * w * c_c
        jac[r1, il_c] = -S_c[0]
        jac[r2, il_c] = -S_c[1]
        jac[r1 : r2 + 1, js] = np.eye(2)
        mu_x, mu_y = lam[r1], lam[r2]
        idx = np.arange(th_c.start, th_c.stop)
        hess[idx, idx] += ell_c * (mu_x * w * c_c + mu_y * w * s_c)
        hess[th_c, il_c] += mu_x * w * s_c - mu_y * w * c_c
        hess[il_c, th_c] += mu_x * w * s_c - mu_y * w * c_c
        # row N+3: tangent continuity at J; row N+4: tangent at the arc midpoint
        r3, r4, r5 = nc + 2, nc + 3, nc + 4
        g[r3] = x[th_a.start] - x[th_c.stop - 1]
        jac[r3, th_a.start], jac[r3, th_c.stop - 1] = 1.0, -1.0
        g[r4] = x[th_a.stop - 1] - (self.phi0 + 0.5 * math.pi)
        jac[r4, th_a.stop - 1] = 1.0
        # row N+5: the arc midpoint Y = J + ell_a S_a lies on the bisector
        ell_a = x[il_a]
        S_a = np.array([w @ c_a, w @ s_a])
        nx, ny = self.normal
        g[r5] = self.normal @ (x[js] + ell_a * S_a)
        jac[r5, th_a] = ell_a * w * (-nx * s_a + ny * c_a)
        jac[r5, il_a] = self.normal @ S_a
        jac[r5, js] = self.normal
        nu = lam[r5]
        idx = np.arange(th_a.start, th_a.stop)
        hess[idx, idx] += nu * ell_a * w * (-nx * c_a - ny * s_a)
        hess[th_a, il_a] += nu * w * (-nx * s_a + ny * c_a)
        hess[il_a, th_a] += nu * w * (-nx * s_a + ny * c_a)
        # perimeter
        rl = lay.length_start
        g[rl] = k2 * (ell_c + ell_a) - 2.0 * math.pi
        jac[rl, il_c] = jac[rl, il_a] = k2
        # area
        ra = lay.area_start
        if self.areas is not None:
            dp = lam[ra]
            row = np.zeros(n)
            sub = np.zeros((n, n))
            value = self._sector_area(x, spacing, row, sub, dp)
            g[ra] = k2 * value - self.areas[0]
            jac[ra] = k2 * row
            hess += k2 * sub
        grad += jac.T @ lam
        return Evaluation(energy, grad, g, hess, jac)

    def spacing_derivative(self, x: np.ndarray, lam: np.ndarray) -> tuple[float, np.ndarray]:
        """R enters through ``P0 = (R/2, 0)``: closure row ``-1/2``, area ``2n (ell_c/2)(1/2, 0) x S_c``."""
        lay, w = self.layout, self.spec.weights
        n, m = lay.size, lay.constraints
        top, bottom = np.zeros(n), np.zeros(m)
        bottom[lay.nodes] = -0.5
        if self.areas is not None:
            th, il = lay.theta(0), lay.ell(0)
            c, s = np.cos(x[th]), np.sin(x[th])
            ell = x[il]
            dp = lam[lay.area_start]
            bottom[lay.area_start] = self.copies * 0.5 * ell * 0.5 * (w @ s)
            top[th] += dp * self.copies * 0.25 * ell * w * c
            top[il] += dp * self.copies * 0.25 * (w @ s)
        return float(lam @ bottom), np.concatenate([top, bottom])

    def area_target_derivative(self) -> np.ndarray:
        out = np.zeros(self.layout.size + self.layout.constraints)
        if self.areas is not None:
            out[self.layout.size + self.layout.area_start] = -1.0
        return out

    def metric(self, x: np.ndarray) -> np.ndarray:
        out = np.ones(self.layout.size)
        for p in (0, 1):
            out[self.layout.theta(p)] = x[self.layout.ell(p)] * self.spec.weights
        return out

    def cell_area(self, x: np.ndarray, cell: int, spacing: float) -> float:
        return self.copies * self._sector_area(x, spacing, np.zeros(self.layout.size), None, 0.0)

    # ------------------------------------------------------------------------------------------
    def unit_points(self, x: np.ndarray, spacing: float, u=None) -> np.ndarray:
        """The unit curve from the contact midpoint through J to the arc midpoint."""
        lay, spec = self.layout, self.spec
        rows = spec.cumulative if u is None else spec.cumulative_at(u)
        out = []
        start = np.array([0.5 * spacing, 0.0])
        for p in (0, 1):
            th = x[lay.theta(p)]
            seg = start + x[lay.ell(p)] * np.column_stack([rows @ np.cos(th), rows @ np.sin(th)])
            out.append(seg if p == 0 else seg[1:])
            start = x[lay.junction]
        return np.vstack(out)

    def outline(self, x: np.ndarray, spacing: float, u=None) -> np.ndarray:
        """The closed cell outline from the unit by the cell's 2n mirror images (counter-clockwise)."""
        unit = self.unit_points(x, spacing, u)
        c2, s2 = math.cos(2 * self.phi0), math.sin(2 * self.phi0)
        mirror = np.array([[c2, s2], [s2, -c2]])
        sector = np.vstack([unit, (unit @ mirror.T)[::-1][1:]])
        pieces = []
        for j in range(self.lattice.neighbours):
            a = 2 * j * self.phi0
            rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
            pieces.append((sector @ rot.T)[:-1])
        closed = np.vstack(pieces)
        return np.vstack([closed, closed[:1]])

    def height(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        """H = 2 max_u d.x(u) on the half arc (the cell is centrally symmetric; at dp = 0 the maximum is the
        arc midpoint, H = 2 d.Y, paper Eq. 29), and its gradient in x at fixed u* (envelope theorem)."""
        lay, spec = self.layout, self.spec
        th, il = lay.theta(1), lay.ell(1)
        c, s = np.cos(x[th]), np.sin(x[th])
        d = self.bisector
        proj = d[0] * c + d[1] * s
        fine = np.linspace(0.0, 1.0, 4 * lay.order + 1)
        values = (spec.cumulative_at(fine) @ proj) * x[il]
        u = float(fine[int(np.argmax(values))])
        if 0.0 < u < 1.0:
            dproj = spec.differentiation @ proj
            for _ in range(30):  # Newton on d.t(u) = 0
                val = float((spec.interpolation([u]) @ proj)[0])
                der = float((spec.interpolation([u]) @ dproj)[0])
                if der == 0.0:
                    break
                u_new = min(max(u - val / der, 0.0), 1.0)
                done = abs(u_new - u) < 1e-15
                u = u_new
                if done:
                    break
        rows = spec.cumulative_at([u])[0]
        grad = np.zeros(lay.size)
        grad[lay.junction] = 2.0 * d
        grad[th] = 2.0 * x[il] * rows * (-d[0] * s + d[1] * c)
        grad[il] = 2.0 * float(rows @ proj)
        return 2.0 * float(d @ x[lay.junction] + x[il] * (rows @ proj)), grad
