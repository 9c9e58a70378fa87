"""The discrete problem's energy and constraints with exact first and second derivatives, built from terms.

Unknowns ``x`` (docs/discrete_solver.md, Sec. 2): per piece ``p`` the tangent angle ``theta_p`` at the
N + 1 Lobatto points and the length ``ell_p``; per junction its position ``X_j``.  Periodic images are
placed by the *lattice matrix* ``L`` (2 x 2): a piece end or a traversal shifted by the reference vector
``s`` sits at ``X + L s``.  ``L = R I`` for a lattice of spacing R (the reference shifts are the lattice
vectors of unit spacing); ``L = diag(Rx, Ry)`` for two independent periods; any ``L`` shears the lattice.
A finite cluster has no shifts and ``L`` plays no role.

Terms (``c = cos theta``, ``s = sin theta``, ``w`` the quadrature weights, ``K``, ``M`` the stiffness and
area matrices of :mod:`._spectral`, ``S_p = (w.c, w.s)``):

* bending ``sum_p k_p theta_p.K.theta_p / (2 ell_p)``, ``k_p`` the summed rigidity of the membranes on the
  piece (both cells' on a contact, paper Eq. 1);
* adhesion ``- sum_contacts omega_p ell_p`` (the paper's ``-(1/2) omega B`` per cell and contact, for both);
* closure ``g_p = X_end - X_start + L (s_end - s_start) - ell_p S_p = 0``;
* tangent continuity where consecutive traversals of a cell meet (windings fixed);
* length per cell ``sum_t ell_t = perimeter_c``;
* area per cell (optional), Green's formula, grouped per (cell, piece):
  ``a_g = sum sigma_t``, ``B_g = a_g X_start + L m_g`` with ``m_g = sum sigma_t s_t``,
  ``A_c = sum_g [(ell/2) B_g x S_p + a_g (ell^2/2) s.M.c]``;
* gauge: junction 0 pinned and, for a finite cluster, the first tangent angle.

Lagrangian ``Lag = E + mu.g + tau.h + sum_c gamma_c (L_c - perimeter_c) + sum_c dp_c (A_c - A0_c)`` (paper
Eq. 2's sign convention: ``gamma_c = -dE*/dL0``, ``dp_c = -dE*/dA0``).  Everything is assembled at once
for all pieces (no Python loop over pieces) as coordinate triplets, then as a dense matrix for small
problems or a sparse one for clusters.  The lattice matrix enters linearly, so the stress
``sigma = dLag/dL`` and ``d(residual)/dL`` are exact and cheap: they give forces (envelope theorem),
stiffnesses (sensitivities) and free lattice parameters.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import math

import numpy as np
import scipy.sparse as sp

from ._graph import Cluster
from ._spectral import Spectral, spectral

DENSE_LIMIT = 1500  # KKT systems up to this size are assembled and factorised dense


@dataclass(frozen=True)
class Layout:
    """Where each unknown and each constraint sits in the vectors of the KKT system."""

    cluster: Cluster
    order: int  # N: polynomial degree on each piece, N + 1 nodes
    area_cells: tuple[int, ...]  # cells whose area is fixed, in row order

    @cached_property
    def with_area(self) -> bool:
        return bool(self.area_cells)

    @cached_property
    def nodes(self) -> int:
        return self.order + 1

    @cached_property
    def block(self) -> int:
        return self.order + 2

    def theta(self, p: int) -> slice:
        return slice(p * self.block, p * self.block + self.nodes)

    def ell(self, p: int) -> int:
        return p * self.block + self.nodes

    def junction(self, j: int) -> slice:
        base = len(self.cluster.pieces) * self.block
        return slice(base + 2 * j, base + 2 * j + 2)

    @cached_property
    def size(self) -> int:
        return len(self.cluster.pieces) * self.block + 2 * self.cluster.junctions

    # constraint rows
    def closure(self, p: int) -> slice:
        return slice(2 * p, 2 * p + 2)

    @cached_property
    def tangent_start(self) -> int:
        return 2 * len(self.cluster.pieces)

    @cached_property
    def tangent_count(self) -> int:
        return sum(len(c) for c in self.cluster.cells)

    @cached_property
    def length_start(self) -> int:
        return self.tangent_start + self.tangent_count

    @cached_property
    def area_start(self) -> int:
        return self.length_start + len(self.cluster.cells)

    @cached_property
    def area_stop(self) -> int:
        return self.area_start + len(self.area_cells)

    @cached_property
    def wall_start(self) -> int:
        """Per wall piece: its N + 1 angles held at the wall's, then its start junction held on the wall."""
        return self.area_stop

    @cached_property
    def pull_start(self) -> int:
        return self.wall_start + len(self.cluster.wall_pieces) * (self.nodes + 1)

    @cached_property
    def kiss_start(self) -> int:
        """Per point contact between cells: its two junctions at one place (2 rows) and the outlines' tangents there
        antiparallel, ``sin(theta_a - theta_b) = 0`` (1 row: touching, not crossing); then per pin one row."""
        return self.pull_start + 4 * len(self.cluster.pulls)

    @cached_property
    def pin_start(self) -> int:
        return self.kiss_start + 3 * len(self.cluster.kisses)

    @cached_property
    def gauge_start(self) -> int:
        return self.pin_start + len(self.cluster.pins)

    @cached_property
    def constraints(self) -> int:
        return self.gauge_start + len(self.cluster.gauge)

    def lengths(self, x: np.ndarray) -> np.ndarray:
        """All piece lengths."""
        return x[self.block * np.arange(len(self.cluster.pieces)) + self.nodes]


def dense_from(rows, cols, vals, shape) -> np.ndarray:
    """Sum duplicate entries into a dense array (bincount: much faster than ``np.add.at``)."""
    flat = np.bincount(rows * shape[1] + cols, weights=vals, minlength=shape[0] * shape[1])
    return flat.reshape(shape)


@dataclass(frozen=True)
class Pattern:
    """The fixed sparsity pattern of a system's Hessian and Jacobian (coordinate format, duplicates summed)."""

    size: int
    count: int
    hessian_rows: np.ndarray
    hessian_cols: np.ndarray
    jacobian_rows: np.ndarray
    jacobian_cols: np.ndarray

    @cached_property
    def kkt_flat(self) -> np.ndarray:
        """Flat indices of the entries of ``[[H, J^T], [J, 0]]`` in a dense (n + m)^2 array."""
        n, t = self.size, self.size + self.count
        hr, hc, jr, jc = self.hessian_rows, self.hessian_cols, self.jacobian_rows, self.jacobian_cols
        return np.concatenate([hr * t + hc, (jr + n) * t + jc, jc * t + (jr + n)])

    @cached_property
    def hessian_flat(self) -> np.ndarray:
        return self.hessian_rows * self.size + self.hessian_cols

    @cached_property
    def jacobian_flat(self) -> np.ndarray:
        return self.jacobian_rows * self.size + self.jacobian_cols


@dataclass(frozen=True)
class Evaluation:
    """Energy, Lagrangian gradient, constraints and their derivatives at one point ``(x, lam, L)``.

    ``hessian`` and ``jacobian`` are dense for systems up to :data:`DENSE_LIMIT`, sparse (CSR) above.
    """

    energy: float
    gradient: np.ndarray
    constraints: np.ndarray
    pattern: Pattern
    hessian_values: np.ndarray
    jacobian_values: np.ndarray

    @property
    def size(self) -> int:
        return self.pattern.size

    @property
    def count(self) -> int:
        return self.pattern.count

    @property
    def residual(self) -> np.ndarray:
        return np.concatenate([self.gradient, self.constraints])

    @property
    def dense(self) -> bool:
        return self.size + self.count <= DENSE_LIMIT

    @cached_property
    def hessian(self):
        pt, n = self.pattern, self.size
        if self.dense:
            return np.bincount(pt.hessian_flat, weights=self.hessian_values, minlength=n * n).reshape(n, n)
        return sp.csr_matrix((self.hessian_values, (pt.hessian_rows, pt.hessian_cols)), shape=(n, n))

    @cached_property
    def jacobian(self):
        pt, n, m = self.pattern, self.size, self.count
        if self.dense:
            return np.bincount(pt.jacobian_flat, weights=self.jacobian_values, minlength=m * n).reshape(m, n)
        return sp.csr_matrix((self.jacobian_values, (pt.jacobian_rows, pt.jacobian_cols)), shape=(m, n))

    def kkt_matrix(self):
        """``[[H, J^T], [J, 0]]`` (dense or sparse CSC)."""
        pt = self.pattern
        t = self.size + self.count
        vals = np.concatenate([self.hessian_values, self.jacobian_values, self.jacobian_values])
        if self.dense:
            return np.bincount(pt.kkt_flat, weights=vals, minlength=t * t).reshape(t, t)
        rows = np.concatenate([pt.hessian_rows, pt.jacobian_rows + self.size, pt.jacobian_cols])
        cols = np.concatenate([pt.hessian_cols, pt.jacobian_cols, pt.jacobian_rows + self.size])
        return sp.csc_matrix((vals, (rows, cols)), shape=(t, t))


class System:
    """The discrete problem of a cluster at resolution N: the KKT residual and matrix, exactly.

    Parameters
    ----------
    cluster : the graph of pieces
    order : N, polynomial degree of the tangent angle on each piece
    rigidity : bending rigidity per cell (kappa; 1 in the paper's units)
    perimeter : perimeter per cell (2 pi in the paper's units)
    area_cells : the cells whose area is fixed (their targets are arguments of :meth:`evaluate`)
    tangent_offsets : the constant ``2 pi k`` of each tangent-continuity constraint (the windings)
    gauge_point : where junction 0 is pinned; gauge_angle : theta_0(0) of piece 0 (finite clusters)
    """

    def __init__(self, cluster: Cluster, order: int, *, rigidity, perimeter, area_cells: tuple[int, ...], tangent_offsets,
                 gauge_point, gauge_angle: float = 0.0, wall_windings=None):
        self.cluster = cluster
        ncell = len(cluster.cells)
        self.layout = Layout(cluster, order, tuple(int(c) for c in area_cells))
        self.spec: Spectral = spectral(order)
        self.rigidity = np.broadcast_to(np.asarray(rigidity, dtype=float), (ncell,)).copy()
        self.perimeter = np.broadcast_to(np.asarray(perimeter, dtype=float), (ncell,)).copy()
        self.tangent_offsets = np.asarray(tangent_offsets, dtype=float)
        self.gauge_point = np.asarray(gauge_point, dtype=float)
        self.gauge_angle = float(gauge_angle)
        self._index()
        nw = len(self.wall_pieces)
        self.wall_windings = np.zeros(nw) if wall_windings is None else np.asarray(wall_windings, dtype=float).reshape(nw)

    def with_area_cells(self, area_cells: tuple[int, ...]) -> "System":
        """The same graph, windings and gauge with another set of fixed-area cells."""
        return System(self.cluster, self.layout.order, rigidity=self.rigidity, perimeter=self.perimeter, area_cells=area_cells,
                      tangent_offsets=self.tangent_offsets, gauge_point=self.gauge_point, gauge_angle=self.gauge_angle,
                      wall_windings=self.wall_windings)

    # -- index arrays and the sparsity pattern, built once ------------------------------------------------
    def _index(self) -> None:
        cl, lay = self.cluster, self.layout
        P, N1 = len(cl.pieces), lay.nodes
        b = lay.block
        self.n, self.m = lay.size, lay.constraints
        self.TH = (b * np.arange(P))[:, None] + np.arange(N1)[None, :]
        self.EL = b * np.arange(P) + N1
        base = P * b
        js = np.array([p.start for p in cl.pieces])
        je = np.array([p.end for p in cl.pieces])
        self.JS = base + 2 * js  # x-coordinate index of each piece's start junction
        self.JE = base + 2 * je
        self.dn = np.array([np.subtract(p.end_shift, p.start_shift) for p in cl.pieces], dtype=float).reshape(P, 2)
        k = np.zeros(P)
        for cell, kappa in zip(cl.cells, self.rigidity):
            for t in cell:
                k[t.piece] += kappa  # each membrane on a piece adds its rigidity (2 kappa on a contact)
        self.k = k
        self.is_contact = np.array([p.kind == "contact" for p in cl.pieces])
        self.adhesive = np.array([p.kind in ("contact", "wall") for p in cl.pieces])  # adhesion on contacts and on walls
        self.wall_pieces = np.array(cl.wall_pieces, dtype=int)
        arcs = []
        for pull in cl.pulls:
            for j in (pull.a, pull.b):
                before = [i for i, p in enumerate(cl.pieces) if p.kind == "free" and p.end == j]
                after = [i for i, p in enumerate(cl.pieces) if p.kind == "free" and p.start == j]
                if len(before) != 1 or len(after) != 1 or before == after:
                    raise ValueError(f"a pulled anchor (junction {j}) must join two different free arcs")
                arcs.append((before[0], after[0]))
        self.anchor_arcs = tuple(arcs)  # per pulled anchor: the free arcs (before, after) it joins
        self.wall_of = np.array([cl.pieces[p].wall for p in cl.wall_pieces], dtype=int)
        ia, ib, const = [], [], []
        for cell in cl.cells:
            for i, trav in enumerate(cell):
                nxt = cell[(i + 1) % len(cell)]
                ia.append(self.TH[trav.piece, 0] if trav.reversed else self.TH[trav.piece, -1])
                ib.append(self.TH[nxt.piece, -1] if nxt.reversed else self.TH[nxt.piece, 0])
                const.append(np.pi * trav.reversed - np.pi * nxt.reversed)
        self.ia, self.ib, self.tangent_const = np.array(ia, int), np.array(ib, int), np.array(const)
        self.len_cols = np.concatenate([[self.EL[t.piece] for t in c] for c in cl.cells]).astype(int)
        self.len_cell = np.concatenate([np.full(len(c), i) for i, c in enumerate(cl.cells)]).astype(int)
        gp, grow, ga, gm = [], [], [], []
        for r, ci in enumerate(lay.area_cells):
            groups: dict[int, tuple[float, np.ndarray]] = {}
            for t in cl.cells[ci]:
                sigma = -1.0 if t.reversed else 1.0
                shift = np.add(cl.pieces[t.piece].start_shift, t.shift)
                a, msum = groups.get(t.piece, (0.0, np.zeros(2)))
                groups[t.piece] = (a + sigma, msum + sigma * shift)
            for p, (a, msum) in groups.items():
                gp.append(p)
                grow.append(lay.area_start + r)
                ga.append(a)
                gm.append(msum)
        self.gp, self.grow = np.array(gp, int), np.array(grow, int)
        self.ga, self.gm = np.array(ga, float), np.array(gm, float).reshape(-1, 2)
        G = len(self.gp)
        # Hessian pattern, in the order evaluate() writes the values
        idx = np.concatenate([self.TH, self.EL[:, None]], axis=1)
        hr = [np.broadcast_to(idx[:, :, None], (P, N1 + 1, N1 + 1))]
        hc = [np.broadcast_to(idx[:, None, :], (P, N1 + 1, N1 + 1))]
        if G:
            gidx = np.concatenate([self.TH[self.gp], self.EL[self.gp][:, None]], axis=1)
            hr.append(np.broadcast_to(gidx[:, :, None], (G, N1 + 1, N1 + 1)))
            hc.append(np.broadcast_to(gidx[:, None, :], (G, N1 + 1, N1 + 1)))
            jx = np.broadcast_to(self.JS[self.gp][:, None], (G, N1 + 1))
            hr += [gidx, gidx, jx, jx + 1]
            hc += [jx, jx + 1, gidx, gidx]
        # point contacts between cells: the tangent angles ending at each side's junction
        ends = []
        for ja, jb in cl.kisses:
            before = [next(i for i, p in enumerate(cl.pieces) if p.kind == "free" and p.end == j) for j in (ja, jb)]
            ends.append((int(self.TH[before[0], -1]), int(self.TH[before[1], -1])))
        self.kiss_angles = np.array(ends, dtype=int).reshape(-1, 2)
        for ta, tb in self.kiss_angles:
            hr.append(np.array([ta, ta, tb, tb]))
            hc.append(np.array([ta, tb, ta, tb]))
        # Jacobian pattern
        rx, ry = 2 * np.arange(P), 2 * np.arange(P) + 1
        jr = [np.broadcast_to(rx[:, None], (P, N1)), np.broadcast_to(ry[:, None], (P, N1)), rx, ry, rx, ry, rx, ry]
        jc = [self.TH, self.TH, self.EL, self.EL, self.JE, self.JE + 1, self.JS, self.JS + 1]
        trow = lay.tangent_start + np.arange(len(self.ia))
        jr += [trow, trow, lay.length_start + self.len_cell]
        jc += [self.ia, self.ib, self.len_cols]
        if G:
            jr += [np.broadcast_to(self.grow[:, None], (G, N1)), self.grow, self.grow, self.grow]
            jc += [self.TH[self.gp], self.EL[self.gp], self.JS[self.gp], self.JS[self.gp] + 1]
        # walls: the angles of a wall piece are the wall's; its start junction lies on the wall
        nw = len(self.wall_pieces)
        if nw:
            base = lay.wall_start + (N1 + 1) * np.arange(nw)
            jr += [base[:, None] + np.arange(N1)[None, :], base + N1, base + N1]
            jc += [self.TH[self.wall_pieces], self.JS[self.wall_pieces], self.JS[self.wall_pieces] + 1]
        # pulls: e . (X_b - X_a) = separation, and the anchors on one line along e: e_perp . (X_b - X_a) = 0
        # and each pulled anchor held at the middle of its span: the free arcs before and after it equally long
        # (the pipette holds one material point; without this row the anchor would slide freely where F = 0)
        base_j = P * b
        for i, pull in enumerate(cl.pulls):
            row = lay.pull_start + 4 * i
            cols = np.array([base_j + 2 * pull.a, base_j + 2 * pull.a + 1, base_j + 2 * pull.b, base_j + 2 * pull.b + 1])
            jr += [np.full(4, row), np.full(4, row + 1), np.full(2, row + 2), np.full(2, row + 3)]
            jc += [cols, cols, self.EL[list(self.anchor_arcs[2 * i])], self.EL[list(self.anchor_arcs[2 * i + 1])]]
        for i, (ja, jb) in enumerate(cl.kisses):  # X_a - X_b = 0, sin(theta_a - theta_b) = 0
            row = lay.kiss_start + 3 * i
            jr += [np.array([row, row, row + 1, row + 1, row + 2, row + 2])]
            jc += [np.array([base_j + 2 * ja, base_j + 2 * jb, base_j + 2 * ja + 1, base_j + 2 * jb + 1, *self.kiss_angles[i]])]
        for i, (j, w) in enumerate(cl.pins):  # n . X_j = offset
            jr += [np.full(2, lay.pin_start + i)]
            jc += [np.array([base_j + 2 * j, base_j + 2 * j + 1])]
        gs = lay.gauge_start
        j0 = lay.junction(0).start
        gauge_cols = {"x": j0, "y": j0 + 1, "angle": int(self.TH[0, 0])}
        jr.append(gs + np.arange(len(cl.gauge)))
        jc.append(np.array([gauge_cols[g] for g in cl.gauge]))

        def flat(parts):
            return np.concatenate([np.ravel(a) for a in parts]).astype(np.int64)

        self.pattern = Pattern(self.n, self.m, flat(hr), flat(hc), flat(jr), flat(jc))
        ntan = len(self.ia)
        self._jac_const = np.concatenate([np.ones(2 * P), -np.ones(2 * P), np.ones(ntan), -np.ones(ntan), np.ones(len(self.len_cols))])
        self._gauge_vals = np.ones(len(cl.gauge))
        normals = np.array([cl.walls[w].normal for w in self.wall_of], dtype=float).reshape(-1, 2)
        self._wall_vals = np.concatenate([np.ones(nw * N1), normals[:, 0], normals[:, 1]]) if nw else np.zeros(0)
        self._pull_vals = np.concatenate([np.array([-p.direction[0], -p.direction[1], p.direction[0], p.direction[1],
                                                    p.direction[1], -p.direction[0], -p.direction[1], p.direction[0], 1.0, -1.0, 1.0, -1.0])
                                          for p in cl.pulls]) if cl.pulls else np.zeros(0)
        self.pin_normals = np.array([cl.walls[w].normal for _, w in cl.pins], dtype=float).reshape(-1, 2)
        self._pin_vals = self.pin_normals.ravel()
        self.wall_normals = normals
        self.wall_angles = np.array([cl.walls[w].tangent_angle for w in self.wall_of], dtype=float)
        # d(closure)/dL_ij: row 2p + i gets dn_pj
        self._closure_lattice = np.zeros((4, self.m))
        for i in range(2):
            for j in range(2):
                self._closure_lattice[2 * i + j, 2 * np.arange(P) + i] = self.dn[:, j]

    # -- evaluation ----------------------------------------------------------------------------------
    def evaluate(self, x: np.ndarray, lam: np.ndarray, lattice: np.ndarray, adhesion, areas=None, walls=None, separations=None,
                 pins=None) -> Evaluation:
        """Energy, Lagrangian gradient and Hessian in x, constraints and Jacobian at ``(x, lam, L)``.

        ``adhesion``: omega per piece (or one value; used on contacts and wall pieces); ``areas``: target per
        fixed-area cell; ``walls``: the offset of the wall under each wall piece; ``separations``: per pull; ``pins``:
        the offset of the wall under each pin.
        """
        lay, spec = self.layout, self.spec
        n, m = self.n, self.m
        L = np.asarray(lattice, dtype=float).reshape(2, 2)
        w, K, M = spec.weights, spec.stiffness, spec.area
        TH, EL, JS, JE = self.TH, self.EL, self.JS, self.JE
        P, N1 = TH.shape
        theta = x[TH]
        ell = x[EL]
        c, s = np.cos(theta), np.sin(theta)
        kk = self.k
        grad = np.zeros(n)
        g = np.zeros(m)
        # bending, k/(2 ell) theta K theta; K annihilates constants, so theta - theta_0 keeps rounding small
        rel = theta - theta[:, :1]
        kt = rel @ K
        tkt = (rel * kt).sum(axis=1)
        adh = np.where(self.adhesive, adhesion, 0.0)
        energy = float(np.sum(0.5 * kk * tkt / ell) - np.sum(adh * ell))
        grad[TH] = (kk / ell)[:, None] * kt
        grad[EL] = -0.5 * kk * tkt / ell**2 - adh
        blocks = np.zeros((P, N1 + 1, N1 + 1))
        blocks[:, :N1, :N1] = (kk / ell)[:, None, None] * K
        col_tl = -(kk / ell**2)[:, None] * kt
        # closure
        wc, ws = w * c, w * s
        sx, sy = wc.sum(axis=1), ws.sum(axis=1)
        xs = np.stack([x[JS], x[JS + 1]], 1)
        g[0 : 2 * P : 2] = x[JE] - xs[:, 0] + self.dn @ L[0] - ell * sx
        g[1 : 2 * P : 2] = x[JE + 1] - xs[:, 1] + self.dn @ L[1] - ell * sy
        mu_x, mu_y = lam[0 : 2 * P : 2], lam[1 : 2 * P : 2]
        diag = np.arange(N1)
        blocks[:, diag, diag] += ell[:, None] * (mu_x[:, None] * wc + mu_y[:, None] * ws)
        col_tl += mu_x[:, None] * ws - mu_y[:, None] * wc
        blocks[:, :N1, N1] = col_tl
        blocks[:, N1, :N1] = col_tl
        blocks[:, N1, N1] = kk * tkt / ell**3
        hv = [blocks.ravel()]
        jv = [(ell[:, None] * ws).ravel(), (-ell[:, None] * wc).ravel(), -sx, -sy, self._jac_const]
        # tangent continuity and length
        ts = lay.tangent_start
        g[ts : ts + len(self.ia)] = x[self.ia] - x[self.ib] + self.tangent_const - self.tangent_offsets
        ncell = len(self.cluster.cells)
        g[lay.length_start : lay.length_start + ncell] = np.bincount(self.len_cell, weights=x[self.len_cols], minlength=ncell) - self.perimeter
        if len(self.gp):
            gp, grow, ga, gm = self.gp, self.grow, self.ga, self.gm
            dp = lam[grow]
            cg, sg, wcg, wsg = c[gp], s[gp], wc[gp], ws[gp]
            lg = ell[gp]
            Sx, Sy = sx[gp], sy[gp]
            B = ga[:, None] * xs[gp] + gm @ L.T
            mc, ms = cg @ M.T, sg @ M.T
            f = (sg * mc).sum(axis=1)
            gf = cg * mc + sg * ms
            cross = B[:, 0] * Sy - B[:, 1] * Sx
            half_l2 = 0.5 * lg**2
            value = 0.5 * lg * cross + ga * half_l2 * f
            na = len(lay.area_cells)
            arow = grow - lay.area_start
            g[lay.area_start : lay.area_stop] = np.bincount(arow, weights=value, minlength=na) - areas
            d_theta = 0.5 * lg[:, None] * (B[:, :1] * wcg + B[:, 1:] * wsg) + (ga * half_l2)[:, None] * gf
            d_ell = 0.5 * cross + ga * lg * f
            jv += [d_theta.ravel(), d_ell, ga * 0.5 * lg * Sy, -ga * 0.5 * lg * Sx]
            # dp times the second derivatives of the area
            gb = np.zeros((len(gp), N1 + 1, N1 + 1))
            coef = dp * ga * half_l2
            gb[:, :N1, :N1] = coef[:, None, None] * (M[None] * (sg[:, :, None] * cg[:, None, :] - cg[:, :, None] * sg[:, None, :]))
            gb[:, diag, diag] += coef[:, None] * (cg * ms - sg * mc) + (dp * 0.5 * lg)[:, None] * (-B[:, :1] * wsg + B[:, 1:] * wcg)
            tl = dp[:, None] * (0.5 * (B[:, :1] * wcg + B[:, 1:] * wsg) + (ga * lg)[:, None] * gf)
            gb[:, :N1, N1] = tl
            gb[:, N1, :N1] = tl
            gb[:, N1, N1] = dp * ga * f
            hx = np.concatenate([(dp * ga * 0.5 * lg)[:, None] * wcg, (dp * ga * 0.5 * Sy)[:, None]], axis=1)
            hy = np.concatenate([(dp * ga * 0.5 * lg)[:, None] * wsg, (-dp * ga * 0.5 * Sx)[:, None]], axis=1)
            hv += [gb.ravel(), hx.ravel(), hy.ravel(), hx.ravel(), hy.ravel()]
        for i, (ta, tb) in enumerate(self.kiss_angles):  # mu * d2 sin(theta_a - theta_b)
            mu_s = -lam[lay.kiss_start + 3 * i + 2] * math.sin(x[ta] - x[tb])
            hv.append(np.array([mu_s, -mu_s, -mu_s, mu_s]))
        # walls and pulls
        nw = len(self.wall_pieces)
        walls = np.zeros(nw) if walls is None else np.asarray(walls, dtype=float)
        separations = np.zeros(len(self.cluster.pulls)) if separations is None else np.asarray(separations, dtype=float)
        if nw:
            base = lay.wall_start + (N1 + 1) * np.arange(nw)
            g[(base[:, None] + np.arange(N1)[None, :]).ravel()] = (theta[self.wall_pieces] - (self.wall_angles + self.wall_windings)[:, None]).ravel()
            js = np.stack([x[JS[self.wall_pieces]], x[JS[self.wall_pieces] + 1]], axis=1)
            g[base + N1] = np.einsum("ij,ij->i", self.wall_normals, js) - walls
            jv.append(self._wall_vals)
        if self.cluster.pulls:
            jbase = P * lay.block
            for i, pull in enumerate(self.cluster.pulls):
                xa = x[jbase + 2 * pull.a : jbase + 2 * pull.a + 2]
                xb = x[jbase + 2 * pull.b : jbase + 2 * pull.b + 2]
                e = pull.direction
                g[lay.pull_start + 4 * i] = float(e[0] * (xb[0] - xa[0]) + e[1] * (xb[1] - xa[1])) - separations[i]
                g[lay.pull_start + 4 * i + 1] = float(-e[1] * (xb[0] - xa[0]) + e[0] * (xb[1] - xa[1]))
                for r in (0, 1):
                    before, after = self.anchor_arcs[2 * i + r]
                    g[lay.pull_start + 4 * i + 2 + r] = x[self.EL[before]] - x[self.EL[after]]
            jv.append(self._pull_vals)
        # point contacts
        jbase = P * lay.block
        for i, (ja, jb) in enumerate(self.cluster.kisses):
            r = lay.kiss_start + 3 * i
            g[r : r + 2] = x[jbase + 2 * ja : jbase + 2 * ja + 2] - x[jbase + 2 * jb : jbase + 2 * jb + 2]
            ta, tb = self.kiss_angles[i]
            g[r + 2] = math.sin(x[ta] - x[tb])
            c = math.cos(x[ta] - x[tb])
            jv.append(np.array([1.0, -1.0, 1.0, -1.0, c, -c]))
        if self.cluster.pins:
            pins = np.zeros(len(self.cluster.pins)) if pins is None else np.asarray(pins, dtype=float)
            for i, (j, _) in enumerate(self.cluster.pins):
                g[lay.pin_start + i] = float(self.pin_normals[i] @ x[jbase + 2 * j : jbase + 2 * j + 2]) - pins[i]
            jv.append(self._pin_vals)
        # gauge
        gs = lay.gauge_start
        point = x[lay.junction(0)] - self.gauge_point
        values = {"x": point[0], "y": point[1], "angle": x[TH[0, 0]] - self.gauge_angle}
        g[gs : gs + len(self.cluster.gauge)] = [values[k] for k in self.cluster.gauge]
        jv.append(self._gauge_vals)
        jvals = np.concatenate(jv)
        pt = self.pattern
        grad += np.bincount(pt.jacobian_cols, weights=jvals * lam[pt.jacobian_rows], minlength=n)
        return Evaluation(energy, grad, g, pt, np.concatenate(hv), jvals)

    def lattice_terms(self, x: np.ndarray, lam: np.ndarray, lattice: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``stress[i, j] = dLag/dL_ij`` at fixed (x, lam), and ``d(residual)/dL_ij`` as row ``2 i + j``.

        The lattice matrix enters the closure (``L (s_end - s_start)``) and the area (``B_g = a_g X + L m_g``)
        linearly, so both are exact; by the envelope theorem ``stress = dE*/dL`` at a stationary point.
        """
        lay, spec = self.layout, self.spec
        n = self.n
        L = np.asarray(lattice, dtype=float).reshape(2, 2)
        P = len(self.cluster.pieces)
        mu = np.stack([lam[0 : 2 * P : 2], lam[1 : 2 * P : 2]], 0)
        stress = mu @ self.dn
        top = np.zeros((4, n))
        bottom = self._closure_lattice.copy()
        if len(self.gp):
            gp, grow, gm = self.gp, self.grow, self.gm
            dp = lam[grow]
            theta, lg = x[self.TH[gp]], x[self.EL[gp]]
            wcg, wsg = spec.weights * np.cos(theta), spec.weights * np.sin(theta)
            Sx, Sy = wcg.sum(axis=1), wsg.sum(axis=1)
            arow = grow - lay.area_start
            na = len(lay.area_cells)
            tcols = np.concatenate([self.TH[gp].ravel(), self.EL[gp]])
            for j in range(2):
                mj = gm[:, j]
                dval_x, dval_y = 0.5 * lg * mj * Sy, -0.5 * lg * mj * Sx  # d/dL_xj: dB_x = m_j; d/dL_yj: dB_y = m_j
                bottom[j, lay.area_start : lay.area_stop] += np.bincount(arow, weights=dval_x, minlength=na)
                bottom[2 + j, lay.area_start : lay.area_stop] += np.bincount(arow, weights=dval_y, minlength=na)
                stress[0, j] += float(dp @ dval_x)
                stress[1, j] += float(dp @ dval_y)
                cx = (dp * 0.5 * lg * mj)[:, None]
                top[j] += np.bincount(tcols, weights=np.concatenate([(cx * wcg).ravel(), dp * 0.5 * mj * Sy]), minlength=n)
                top[2 + j] += np.bincount(tcols, weights=np.concatenate([(cx * wsg).ravel(), -dp * 0.5 * mj * Sx]), minlength=n)
        return stress, np.concatenate([top, bottom], axis=1)

    # -- parameters that are not lattice entries -------------------------------------------------------
    def metric(self, x: np.ndarray) -> np.ndarray:
        """Diagonal L2 metric for eigenvalues: ``ell_p w_i`` on angles, 1 on lengths and positions."""
        out = np.ones(self.n)
        out[self.TH] = x[self.EL][:, None] * self.spec.weights[None, :]
        return out

    def rigid_modes(self, x: np.ndarray) -> np.ndarray:
        """``(n, k)``: the infinitesimal rigid motions the gauge rows remove, one column per entry of
        ``cluster.gauge`` in its order.  A translation moves every junction by a unit vector; the rotation (about
        junction 0) turns every tangent angle by 1 and every junction ``X_j`` by ``(-(y_j - y_0), x_j - x_0)``.
        Lengths, and the lattice (a lattice has no rotation mode), do not change.  The energy and every constraint
        but the gauge rows are invariant along them."""
        lay = self.layout
        base = len(self.cluster.pieces) * lay.block
        jx = base + 2 * np.arange(self.cluster.junctions)
        out = np.zeros((self.n, len(self.cluster.gauge)))
        for k, g in enumerate(self.cluster.gauge):
            if g == "x":
                out[jx, k] = 1.0
            elif g == "y":
                out[jx + 1, k] = 1.0
            else:
                out[np.ravel(self.TH), k] = 1.0
                out[jx, k] = -(x[jx + 1] - x[jx[0] + 1])
                out[jx + 1, k] = x[jx] - x[jx[0]]
        return out

    # -- geometry --------------------------------------------------------------------------------------
    def point(self, x: np.ndarray, p: int, shift, lattice) -> np.ndarray:
        piece = self.cluster.pieces[p]
        j = piece.start
        s = np.add(piece.start_shift, shift)
        return x[self.layout.junction(j)] + np.asarray(lattice, float).reshape(2, 2) @ s

    def positions(self, x: np.ndarray, p: int, shift, lattice, u=None) -> np.ndarray:
        """Points of piece ``p`` (forward) at the nodes, or at parameters ``u``, placed with ``shift``."""
        th, il = self.layout.theta(p), self.layout.ell(p)
        c, s = np.cos(x[th]), np.sin(x[th])
        rows = self.spec.cumulative if u is None else self.spec.cumulative_at(u)
        return self.point(x, p, shift, lattice) + x[il] * np.column_stack([rows @ c, rows @ s])

    def cell_areas(self, x: np.ndarray, lattice) -> np.ndarray:
        """The enclosed area of every cell (Green's formula on the nodes, exact for the discrete curve)."""
        full = self if len(self.layout.area_cells) == len(self.cluster.cells) else self.with_area_cells(tuple(range(len(self.cluster.cells))))
        ev = full.evaluate(x, np.zeros(full.m), lattice, 0.0, np.zeros(len(self.cluster.cells)))
        lay = full.layout
        return ev.constraints[lay.area_start : lay.area_stop]

    @staticmethod
    def wall_windings_from(cluster: Cluster, order: int, x: np.ndarray) -> np.ndarray:
        """The multiple of 2 pi by which each wall piece's angles differ from its wall's, read from a start."""
        lay = Layout(cluster, order, ())
        out = []
        for p in cluster.wall_pieces:
            ang = cluster.walls[cluster.pieces[p].wall].tangent_angle
            out.append(2.0 * np.pi * np.round((float(np.mean(x[lay.theta(p)])) - ang) / (2.0 * np.pi)))
        return np.array(out)

    @staticmethod
    def tangent_offsets_from(cluster: Cluster, order: int, x: np.ndarray) -> np.ndarray:
        """The winding constants, read from a starting guess (rounded to the right multiple of 2 pi)."""
        lay = Layout(cluster, order, ())
        out = []
        for cell in cluster.cells:
            for i, trav in enumerate(cell):
                nxt = cell[(i + 1) % len(cell)]
                th_a, th_b = lay.theta(trav.piece), lay.theta(nxt.piece)
                end_a = th_a.start if trav.reversed else th_a.stop - 1
                start_b = th_b.stop - 1 if nxt.reversed else th_b.start
                diff = (x[end_a] + np.pi * trav.reversed) - (x[start_b] + np.pi * nxt.reversed)
                out.append(2.0 * np.pi * np.round(diff / (2.0 * np.pi)))
        return np.array(out)
