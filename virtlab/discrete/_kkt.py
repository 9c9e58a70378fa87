"""Energy, constraints and their exact first and second derivatives for a cluster of pieces.

Unknowns ``x`` (docs/discrete_solver.md, Sec. 2): per piece ``p`` the tangent angle
``theta_p`` at the N + 1 Lobatto points and its length ``ell_p``; per junction its position
``X_j``.  With ``c = cos theta``, ``s = sin theta``, ``w`` the Lobatto quadrature weights,
``K``, ``Q``, ``M`` the matrices of :mod:`._spectral` and ``S_p = (w.c, w.s)``:

* energy (total over the period, paper Eq. 1)
  ``E = sum_p  m_p theta_p.K.theta_p / (2 ell_p)  -  omega sum_contacts ell_p``
  (``m_p = 2`` on a contact: both membranes bend; ``-omega B`` per contact is the paper's
  ``-(1/2) omega B`` per cell and contact, counted for both cells);
* closure of each piece
  ``g_p = X_end + R s_end - X_start - R s_start - ell_p S_p = 0``;
* tangent continuity where consecutive traversals of a cell meet
  ``theta_a(1) [+ pi if reversed] - theta_b(0) [+ pi] = 2 pi k``;
* length of each cell ``sum_{t in cell} ell_t - 2 pi = 0``;
* area of each cell (optional), Green's formula ``A = (1/2) oint x dy - y dx``:
  ``A_c = sum_t sigma_t [ (ell/2) P_t x S + (ell^2/2) s.M.c ]`` with ``P_t`` the forward start
  point of the traversal in the cell's frame and ``sigma_t = -1`` for a reversed traversal;
* gauge: one junction pinned (translations) and, for a finite cluster, one tangent angle.

The Lagrangian is ``L = E + mu.g + tau.h + sum_c gamma_c (L_c - 2 pi) + sum_c dp_c (A_c - A0_c)``:
the same sign convention as paper Eq. 2 (``Omega = E + gamma L + dp A``), so at a stationary
point ``gamma_c = -dE*/dL0`` and ``dp_c = -dE*/dA0``.  The spacing ``R`` enters only through the
shifts, linearly, so ``dE*/dR = dL/dR`` (envelope theorem) needs no extra solve.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._graph import Cluster
from ._spectral import Spectral, spectral


def _cross(a, b) -> float:
    return a[0] * b[1] - a[1] * b[0]


@dataclass(frozen=True)
class Layout:
    """Where each unknown and each constraint sits in the vectors of the KKT system."""

    cluster: Cluster
    order: int  # N: polynomial degree on each piece, N + 1 nodes
    with_area: bool

    @property
    def nodes(self) -> int:
        return self.order + 1

    @property
    def block(self) -> int:
        return self.order + 2

    def theta(self, p: int) -> slice:
        return slice(p * self.block, p * self.block + self.nodes)

    def ell(self, p: int) -> int:
        return p * self.block + self.nodes

    def junction(self, j: int) -> slice:
        base = len(self.cluster.pieces) * self.block
        return slice(base + 2 * j, base + 2 * j + 2)

    @property
    def size(self) -> int:
        return len(self.cluster.pieces) * self.block + 2 * self.cluster.junctions

    # constraint rows
    def closure(self, p: int) -> slice:
        return slice(2 * p, 2 * p + 2)

    @property
    def tangent_start(self) -> int:
        return 2 * len(self.cluster.pieces)

    @property
    def tangent_count(self) -> int:
        return sum(len(c) for c in self.cluster.cells)

    @property
    def length_start(self) -> int:
        return self.tangent_start + self.tangent_count

    @property
    def area_start(self) -> int:
        return self.length_start + len(self.cluster.cells)

    @property
    def gauge_start(self) -> int:
        return self.area_start + (len(self.cluster.cells) if self.with_area else 0)

    @property
    def constraints(self) -> int:
        return self.gauge_start + 2 + (1 if self.cluster.free_rotation else 0)


@dataclass(frozen=True)
class Evaluation:
    """Everything Newton needs at one point: energy, Lagrangian gradient, constraints, Hessian, Jacobian."""

    energy: float
    gradient: np.ndarray  # of the Lagrangian in x
    constraints: np.ndarray
    hessian: np.ndarray  # of the Lagrangian in x
    jacobian: np.ndarray

    @property
    def residual(self) -> np.ndarray:
        return np.concatenate([self.gradient, self.constraints])


class KKTSystem:
    """The discrete problem of a cluster at resolution N: evaluates the KKT residual and matrix exactly.

    Parameters
    ----------
    cluster : the graph of pieces
    order : N, polynomial degree of the tangent angle on each piece
    adhesion : omega
    areas : target area per cell (``pi v``) or None
    tangent_offsets : the constant ``2 pi k (+ pi)`` of each tangent-continuity constraint
    gauge_point : where junction 0 is pinned; gauge_angle : theta_0(0) of piece 0 (finite clusters)
    """

    def __init__(self, cluster: Cluster, order: int, adhesion: float, areas, tangent_offsets, gauge_point, gauge_angle=0.0):
        self.cluster = cluster
        self.layout = Layout(cluster, order, areas is not None)
        self.spec: Spectral = spectral(order)
        self.adhesion = float(adhesion)
        self.areas = None if areas is None else np.asarray(areas, dtype=float)
        self.tangent_offsets = np.asarray(tangent_offsets, dtype=float)
        self.gauge_point = np.asarray(gauge_point, dtype=float)
        self.gauge_angle = float(gauge_angle)
        self._links = self._tangent_links()

    def with_areas(self, areas) -> "KKTSystem":
        return KKTSystem(self.cluster, self.layout.order, self.adhesion, areas, self.tangent_offsets, self.gauge_point, self.gauge_angle)

    def _tangent_links(self):
        """(index of theta at the end of traversal a, sign flip a, index at the start of b, flip b)."""
        lay = self.layout
        out = []
        for cell in self.cluster.cells:
            for i, trav in enumerate(cell):
                nxt = cell[(i + 1) % len(cell)]
                th_a = lay.theta(trav.piece)
                th_b = lay.theta(nxt.piece)
                end_a = th_a.start if trav.reversed else th_a.stop - 1
                start_b = th_b.stop - 1 if nxt.reversed else th_b.start
                out.append((end_a, trav.reversed, start_b, nxt.reversed))
        return out

    @staticmethod
    def tangent_offsets_from(cluster: Cluster, order: int, x: np.ndarray) -> np.ndarray:
        """The winding constants, read from a starting guess (rounded to the right multiple of pi)."""
        sys = KKTSystem(cluster, order, 1.0, None, np.zeros(sum(len(c) for c in cluster.cells)), np.zeros(2))
        out = []
        for end_a, rev_a, start_b, rev_b in sys._links:
            diff = (x[end_a] + np.pi * rev_a) - (x[start_b] + np.pi * rev_b)
            out.append(2.0 * np.pi * np.round(diff / (2.0 * np.pi)))
        return np.array(out)

    # ------------------------------------------------------------------------------------------
    def point(self, x: np.ndarray, p: int, shift, spacing: float) -> np.ndarray:
        j = self.cluster.pieces[p].start
        s = self.cluster.pieces[p].start_shift
        return x[self.layout.junction(j)] + spacing * np.array([s[0] + shift[0], s[1] + shift[1]])

    def evaluate(self, x: np.ndarray, lam: np.ndarray, spacing: float) -> Evaluation:
        """Energy, Lagrangian gradient and Hessian in x, constraint values and Jacobian at (x, lam, R)."""
        lay, spec, cl = self.layout, self.spec, self.cluster
        n, m = lay.size, lay.constraints
        w, K, Mm = spec.weights, spec.stiffness, spec.area
        grad = np.zeros(n)
        hess = np.zeros((n, n))
        g = np.zeros(m)
        jac = np.zeros((m, n))
        energy = 0.0
        trig = []
        for p, piece in enumerate(cl.pieces):
            th, il = lay.theta(p), lay.ell(p)
            theta, ell = x[th], x[il]
            c, s = np.cos(theta), np.sin(theta)
            trig.append((c, s))
            # bending, m/(2 ell) theta K theta
            rel = theta - theta[0]  # K annihilates constants; this keeps rounding at |dtheta|, not |theta|
            kt = K @ rel
            tkt = rel @ kt
            mem = piece.membranes
            energy += 0.5 * mem * tkt / ell
            grad[th] += mem * kt / ell
            grad[il] += -0.5 * mem * tkt / ell**2
            hess[th, th] += (mem / ell) * K
            hess[th, il] += -(mem / ell**2) * kt
            hess[il, th] += -(mem / ell**2) * kt
            hess[il, il] += mem * tkt / ell**3
            if piece.kind == "contact":
                energy -= self.adhesion * ell
                grad[il] -= self.adhesion
            # closure g = X_end + R s_end - X_start - R s_start - ell S
            wc, ws = w * c, w * s
            sx, sy = wc.sum(), ws.sum()
            rows = lay.closure(p)
            j_s, j_e = lay.junction(piece.start), lay.junction(piece.end)
            shift = np.subtract(piece.end_shift, piece.start_shift)
            g[rows] = x[j_e] + spacing * shift - x[j_s] - ell * np.array([sx, sy])
            r0, r1 = rows.start, rows.start + 1
            jac[r0, th] = ell * ws
            jac[r1, th] = -ell * wc
            jac[r0, il] = -sx
            jac[r1, il] = -sy
            jac[rows, j_e] += np.eye(2)
            jac[rows, j_s] -= np.eye(2)
            mu_x, mu_y = lam[r0], lam[r1]
            idx = np.arange(th.start, th.stop)
            hess[idx, idx] += ell * (mu_x * wc + mu_y * ws)
            cross_l = mu_x * ws - mu_y * wc
            hess[th, il] += cross_l
            hess[il, th] += cross_l
        # tangent continuity
        for k, (a, rev_a, b, rev_b) in enumerate(self._links):
            row = lay.tangent_start + k
            g[row] = (x[a] + np.pi * rev_a) - (x[b] + np.pi * rev_b) - self.tangent_offsets[k]
            jac[row, a] += 1.0
            jac[row, b] -= 1.0
        # length of each cell
        for ci, cell in enumerate(cl.cells):
            row = lay.length_start + ci
            g[row] = sum(x[lay.ell(t.piece)] for t in cell) - 2.0 * np.pi
            for t in cell:
                jac[row, lay.ell(t.piece)] += 1.0
        # area of each cell: traversals of one piece by one cell are merged (linear in the start point)
        if self.areas is not None:
            for ci in range(len(cl.cells)):
                row = lay.area_start + ci
                dp = lam[row]
                value = 0.0
                for p, (count, point) in self._area_groups(x, ci, spacing).items():
                    c, s = trig[p]
                    value += self._area_term(x, p, count, point, c, s, jac[row], hess, dp)
                g[row] = value - self.areas[ci]
        # gauge
        gs = lay.gauge_start
        g[gs : gs + 2] = x[lay.junction(0)] - self.gauge_point
        jac[gs : gs + 2, lay.junction(0)] = np.eye(2)
        if cl.free_rotation:
            i0 = lay.theta(0).start
            g[gs + 2] = x[i0] - self.gauge_angle
            jac[gs + 2, i0] = 1.0
        grad += jac.T @ lam
        return Evaluation(energy, grad, g, hess, jac)

    def _area_groups(self, x: np.ndarray, cell: int, spacing: float) -> dict:
        """Per piece of a cell: ``a = sum sigma_t`` and ``B = sum sigma_t P_t`` over its traversals."""
        groups: dict = {}
        for t in self.cluster.cells[cell]:
            sigma = -1.0 if t.reversed else 1.0
            count, point = groups.get(t.piece, (0.0, np.zeros(2)))
            groups[t.piece] = (count + sigma, point + sigma * self.point(x, t.piece, t.shift, spacing))
        return groups

    def _area_term(self, x, p, count, point, c, s, jac_row, hess, dp) -> float:
        """Green's-formula area ``(ell/2) B x S + a (ell^2/2) s.M.c`` of the traversals of piece ``p``.

        ``a = sum sigma_t`` and ``B = sum sigma_t P_t`` (``P_t = X_start + R shift_t``, so
        ``dB/dX_start = a``).  Adds the gradient to ``jac_row`` and ``dp`` times the Hessian to ``hess``.
        """
        lay, spec = self.layout, self.spec
        w, Mm = spec.weights, spec.area
        th, il = lay.theta(p), lay.ell(p)
        ell = x[il]
        wc, ws = w * c, w * s
        S = np.array([wc.sum(), ws.sum()])
        value = 0.5 * ell * _cross(point, S)
        d_theta = 0.5 * ell * (point[0] * wc + point[1] * ws)
        d_ell = 0.5 * _cross(point, S)
        if count != 0.0:
            mc, ms = Mm @ c, Mm @ s
            f = s @ mc
            gf = c * mc + s * ms
            value += count * 0.5 * ell**2 * f
            d_theta = d_theta + count * 0.5 * ell**2 * gf
            d_ell += count * ell * f
        jac_row[th] += d_theta
        jac_row[il] += d_ell
        js = lay.junction(self.cluster.pieces[p].start)
        if count != 0.0:
            jac_row[js] += count * 0.5 * ell * np.array([S[1], -S[0]])
        if dp != 0.0:
            h_tt = np.zeros((len(c), len(c)))
            h_tl = 0.5 * (point[0] * wc + point[1] * ws)
            h_ll = 0.0
            if count != 0.0:
                h_tt = (count * 0.5 * ell**2) * (Mm * (np.outer(s, c) - np.outer(c, s)))
                h_tt[np.diag_indices_from(h_tt)] += count * 0.5 * ell**2 * (c * ms - s * mc)
                h_tl = h_tl + count * ell * gf
                h_ll = count * f
                h_tp = count * 0.5 * ell * np.column_stack([wc, ws])
                hess[th, js] += dp * h_tp
                hess[js, th] += dp * h_tp.T
                h_lp = count * 0.5 * np.array([S[1], -S[0]])
                hess[il, js] += dp * h_lp
                hess[js, il] += dp * h_lp
            h_tt[np.diag_indices_from(h_tt)] += 0.5 * ell * (-point[0] * ws + point[1] * wc)
            hess[th, th] += dp * h_tt
            hess[th, il] += dp * h_tl
            hess[il, th] += dp * h_tl
            hess[il, il] += dp * h_ll
        return value

    def metric(self, x: np.ndarray) -> np.ndarray:
        """Diagonal L2 metric for eigenvalues: ``ell_p w_i`` on angles, 1 on lengths and positions."""
        lay = self.layout
        out = np.ones(lay.size)
        for p in range(len(self.cluster.pieces)):
            out[lay.theta(p)] = x[lay.ell(p)] * self.spec.weights
        return out

    # ------------------------------------------------------------------------------------------
    def spacing_derivative(self, x: np.ndarray, lam: np.ndarray) -> tuple[float, np.ndarray]:
        """``dL/dR`` at fixed (x, lam) and ``F_R = d(KKT residual)/dR`` (exact: R enters linearly).

        The closure rows give ``s_end - s_start``; the area rows ``sum_t sigma_t (ell/2) s_t x S``
        with ``s_t`` the total shift of the traversal's start; the gradient block is ``dp`` times the
        x-gradient of the latter.
        """
        lay, cl, w = self.layout, self.cluster, self.spec.weights
        n, m = lay.size, lay.constraints
        top = np.zeros(n)
        bottom = np.zeros(m)
        for p, piece in enumerate(cl.pieces):
            bottom[lay.closure(p)] = np.subtract(piece.end_shift, piece.start_shift)
        if self.areas is not None:
            for ci, cell in enumerate(cl.cells):
                row = lay.area_start + ci
                dp = lam[row]
                for t in cell:
                    p = t.piece
                    piece = cl.pieces[p]
                    th, il = lay.theta(p), lay.ell(p)
                    theta, ell = x[th], x[il]
                    c, s = np.cos(theta), np.sin(theta)
                    sigma = -1.0 if t.reversed else 1.0
                    sh = (piece.start_shift[0] + t.shift[0], piece.start_shift[1] + t.shift[1])
                    S = (w @ c, w @ s)
                    bottom[row] += sigma * 0.5 * ell * _cross(sh, S)
                    top[th] += dp * sigma * 0.5 * ell * (sh[0] * w * c + sh[1] * w * s)
                    top[il] += dp * sigma * 0.5 * _cross(sh, S)
        return float(lam @ bottom), np.concatenate([top, bottom])

    def area_gradients(self, x: np.ndarray, spacing: float) -> np.ndarray:
        """Rows dA_c/dx per cell."""
        out = np.zeros((len(self.cluster.cells), self.layout.size))
        for ci in range(len(self.cluster.cells)):
            for p, (count, point) in self._area_groups(x, ci, spacing).items():
                th = self.layout.theta(p)
                self._area_term(x, p, count, point, np.cos(x[th]), np.sin(x[th]), out[ci], None, 0.0)
        return out

    def area_target_derivative(self) -> np.ndarray:
        """``d(KKT residual)/dA0_c`` summed over cells (all targets move together)."""
        lay = self.layout
        out = np.zeros(lay.size + lay.constraints)
        if self.areas is not None:
            out[lay.size + lay.area_start : lay.size + lay.area_start + len(self.cluster.cells)] = -1.0
        return out

    # ------------------------------------------------------------------------------------------
    def positions(self, x: np.ndarray, p: int, shift, spacing: float, u=None) -> np.ndarray:
        """Points of piece ``p`` (forward) at the nodes, or at parameters ``u``, placed with ``shift``."""
        th, il = self.layout.theta(p), self.layout.ell(p)
        c, s = np.cos(x[th]), np.sin(x[th])
        rows = self.spec.cumulative if u is None else self.spec.cumulative_at(u)
        return self.point(x, p, shift, spacing) + x[il] * np.column_stack([rows @ c, rows @ s])

    def cell_area(self, x: np.ndarray, cell: int, spacing: float) -> float:
        total = 0.0
        for p, (count, point) in self._area_groups(x, cell, spacing).items():
            c, s = np.cos(x[self.layout.theta(p)]), np.sin(x[self.layout.theta(p)])
            total += self._area_term(x, p, count, point, c, s, np.zeros(self.layout.size), None, 0.0)
        return total
