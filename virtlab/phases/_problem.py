"""The periodic KKT problem with its three parameters (spacing R, reduced volume v, adhesion omega).

An adapter over :mod:`virtlab.discrete` (read-only here): it owns one cluster graph at one
resolution and rebuilds the :class:`~virtlab.discrete._kkt.KKTSystem` whenever v or omega
changes, so that a continuation can treat ``F(z; R, v, omega) = 0`` with ``z = (x, lambda)`` as
one smooth system with exact derivatives in every parameter:

* ``dF/dR`` is the discrete solver's ``spacing_derivative`` (R enters only through the shifts);
* ``dF/dv``: the area rows are ``A_c - pi v``, so ``-pi`` there;
* ``dF/domega``: omega enters the gradient as ``-omega`` on each contact length (energy
  ``-omega ell`` per contact piece, paper Eq. 1), so ``-1`` there.

Sign convention of the multipliers as in paper Eq. 2, ``Omega = E + gamma L + dp A``:
``dp = -dE*/dA0`` (positive when adding area lowers the energy).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..discrete._graph import Cluster, periodic_lattice
from ..discrete._initial import start_vector
from ..discrete._kkt import Evaluation, KKTSystem, Layout
from ..discrete._old_newton import initial_multipliers, newton
from ..discrete._threads import one_thread
from ..errors import SolverError
from ..lattice import get_lattice

Parameter = str  # "spacing" | "volume" | "adhesion"
PARAMETERS = ("spacing", "volume", "adhesion")


@dataclass(frozen=True)
class Point:
    """A point ``(z, R, v, omega)`` of the extended space; ``z = (x, lambda)``."""

    z: np.ndarray
    spacing: float
    volume: float
    adhesion: float

    def value(self, parameter: Parameter) -> float:
        return {"spacing": self.spacing, "volume": self.volume, "adhesion": self.adhesion}[parameter]

    def moved(self, z: np.ndarray, parameter: Parameter, value: float) -> "Point":
        values = {"spacing": self.spacing, "volume": self.volume, "adhesion": self.adhesion}
        values[parameter] = float(value)
        return Point(np.asarray(z, dtype=float), values["spacing"], values["volume"], values["adhesion"])


class PeriodicProblem:
    """Cells of one periodic lattice with the area of every cell fixed to ``pi v``.

    Parameters
    ----------
    lattice : ``"chain"`` or ``"square"`` (one cell per period) ...
    cells_per_period : chain only: 2 gives the zig-zag its room
    order : N, the polynomial degree per piece (N + 1 Lobatto nodes)
    """

    def __init__(self, lattice: str = "chain", cells_per_period: int = 1, order: int = 24, aspect: float = 1.0):
        self.lattice = get_lattice(lattice)
        self.cells_per_period = int(cells_per_period)
        self.order = int(order)
        self.aspect = float(aspect)
        self.cluster: Cluster = stretched(periodic_lattice(self.lattice, self.cells_per_period), self.aspect)
        self.cells = len(self.cluster.cells)
        self.layout = Layout(self.cluster, self.order, True)
        self._offsets: np.ndarray | None = None
        self._pinned: np.ndarray | None = None
        self.shift_map: np.ndarray | None = None  # set by with_shift_map

    def with_aspect(self, aspect: float) -> "PeriodicProblem":
        """The same problem with the periods ``R`` along x and ``aspect * R`` along y (same unknowns' layout)."""
        other = PeriodicProblem(self.lattice, self.cells_per_period, self.order, aspect)
        other._offsets, other._pinned = self._offsets, self._pinned
        return other

    def with_shift_map(self, matrix) -> "PeriodicProblem":
        """The same graph with every periodic shift ``s`` replaced by ``matrix @ s`` (another lattice, same unknowns).

        E.g. the hexagonal graph with ``a2 -> (1, 0)``, ``a3 -> (0, 1)``: a square lattice whose cells also touch one
        pair of diagonal neighbours.  Windings and gauge are taken over from this problem.
        """
        m = np.asarray(matrix, dtype=float)
        other = PeriodicProblem(self.lattice, self.cells_per_period, self.order, 1.0)
        other.cluster = linear_shifts(periodic_lattice(self.lattice, self.cells_per_period), m)
        other.layout = Layout(other.cluster, other.order, True)
        other.shift_map = m
        other._offsets, other._pinned = self._offsets, self._pinned
        return other

    def period_forces(self, point: Point) -> tuple[float, float]:
        """``(dE/dRx, dE/dRy)`` per cell with ``Rx = R``, ``Ry = aspect R`` (envelope theorem, as ``dE/dR``).

        R enters only through the shifts ``R (sx, aspect sy)``, linearly, so each derivative is the discrete
        solver's ``spacing_derivative`` of a copy of the graph with only the x (or only the y) shift components.
        """
        n = self.size
        out = []
        for keep in ((1.0, 0.0), (0.0, 1.0)):
            cl = scaled_shifts(self.cluster, keep[0], keep[1] / self.aspect)
            sys = KKTSystem(cl, self.order, point.adhesion, np.full(self.cells, math.pi * point.volume), self._offsets, self._pinned)
            out.append(sys.spacing_derivative(point.z[:n], point.z[n:])[0] / self.cells)
        return out[0], out[1]

    # -- systems ---------------------------------------------------------------------------------
    @property
    def size(self) -> int:
        return self.layout.size

    @property
    def constraints(self) -> int:
        return self.layout.constraints

    def system(self, volume: float, adhesion: float) -> KKTSystem:
        if self._offsets is None:
            raise RuntimeError("call start_from_dp_zero first (it fixes the windings and the gauge)")
        areas = np.full(self.cells, math.pi * volume)
        return KKTSystem(self.cluster, self.order, adhesion, areas, self._offsets, self._pinned)

    def evaluate(self, point: Point) -> Evaluation:
        n = self.size
        return self.system(point.volume, point.adhesion).evaluate(point.z[:n], point.z[n:], point.spacing)

    def residual(self, point: Point) -> np.ndarray:
        return self.evaluate(point).residual

    def parameter_derivative(self, point: Point, parameter: Parameter) -> np.ndarray:
        """``dF/dp`` at ``point`` (exact, see the module docstring)."""
        n, lay = self.size, self.layout
        sys = self.system(point.volume, point.adhesion)
        if parameter == "spacing":
            return sys.spacing_derivative(point.z[:n], point.z[n:])[1]
        out = np.zeros(n + lay.constraints)
        if parameter == "volume":
            out[n + lay.area_start : n + lay.gauge_start] = -math.pi
        elif parameter == "adhesion":
            for p in self.cluster.contacts:
                out[lay.ell(p)] = -1.0
        else:
            raise ValueError(f"unknown parameter {parameter!r}; one of {PARAMETERS}")
        return out

    # -- measured quantities ---------------------------------------------------------------------
    def energy_per_cell(self, point: Point) -> float:
        return self.evaluate(point).energy / self.cells

    def force_per_cell(self, point: Point) -> float:
        """``dE/dR`` per cell along the branch at fixed v, omega (envelope theorem: ``dL/dR``)."""
        n = self.size
        return self.system(point.volume, point.adhesion).spacing_derivative(point.z[:n], point.z[n:])[0] / self.cells

    def pressure_differences(self, point: Point) -> np.ndarray:
        lay = self.layout
        return point.z[self.size + lay.area_start : self.size + lay.gauge_start].copy()

    def line_tensions(self, point: Point) -> np.ndarray:
        lay = self.layout
        return point.z[self.size + lay.length_start : self.size + lay.length_start + self.cells].copy()

    def contact_lengths(self, point: Point) -> np.ndarray:
        return np.array([point.z[self.layout.ell(p)] for p in self.cluster.contacts])

    def piece_lengths(self, z: np.ndarray) -> np.ndarray:
        return np.array([z[self.layout.ell(p)] for p in range(len(self.cluster.pieces))])

    def areas(self, point: Point) -> np.ndarray:
        sys = self.system(point.volume, point.adhesion)
        return np.array([sys.cell_area(point.z[: self.size], c, point.spacing) for c in range(self.cells)])

    def outlines(self, point: Point, points_per_piece: int = 48) -> list[np.ndarray]:
        """Closed outline of each cell of the period (period frame), finely sampled."""
        sys = self.system(point.volume, point.adhesion)
        u = np.linspace(0.0, 1.0, points_per_piece)
        out = []
        for cell in self.cluster.cells:
            pts = []
            for t in cell:
                seg = sys.positions(point.z[: self.size], t.piece, t.shift, point.spacing, u)
                pts.append(seg[::-1][:-1] if t.reversed else seg[:-1])
            closed = np.vstack(pts)
            out.append(np.vstack([closed, closed[:1]]))
        return out

    def centroids(self, point: Point) -> np.ndarray:
        """Area centroid of each cell of the period (period frame), from its fine outline."""
        out = []
        for pts in self.outlines(point, 96):
            x, y = pts[:, 0], pts[:, 1]
            cross = x[:-1] * y[1:] - x[1:] * y[:-1]
            area = 0.5 * cross.sum()
            out.append([((x[:-1] + x[1:]) * cross).sum() / (6 * area), ((y[:-1] + y[1:]) * cross).sum() / (6 * area)])
        return np.array(out)

    def contact_tilts(self, point: Point) -> np.ndarray:
        """Angle of each contact's chord from the direction normal to the chain axis (radians)."""
        sys = self.system(point.volume, point.adhesion)
        out = []
        for p in self.cluster.contacts:
            pts = sys.positions(point.z[: self.size], p, (0.0, 0.0), point.spacing)
            chord = pts[-1] - pts[0]
            out.append(math.atan2(-chord[0], chord[1]) if chord[1] >= 0 else math.atan2(chord[0], -chord[1]))
        return np.array(out)

    # -- a first point ---------------------------------------------------------------------------
    def start_from_dp_zero(self, spacing: float, adhesion: float, tol: float = 1e-11) -> Point:
        """The exact dp = 0 cell at ``spacing`` (analytic start, Newton), with its own area as the target.

        The returned point solves the area-constrained system at ``v = A/pi`` with ``dp = 0``:
        a regular starting point for a continuation in v (the dp = 0 cell is the minimum).
        """
        x0 = start_vector(self.cluster, self.order, self.lattice, adhesion, spacing, "analytic")
        self._offsets = KKTSystem.tangent_offsets_from(self.cluster, self.order, x0)
        self._pinned = x0[self.layout.junction(0)].copy()
        free = KKTSystem(self.cluster, self.order, adhesion, None, self._offsets, self._pinned)
        conv = newton(free, x0, initial_multipliers(free, x0, spacing), spacing, tol=tol)
        area = float(np.mean([free.cell_area(conv.unknowns, c, spacing) for c in range(self.cells)]))
        lay = self.layout
        lam = np.zeros(lay.constraints)
        lam[: lay.area_start] = conv.multipliers[: lay.area_start]
        lam[lay.gauge_start :] = conv.multipliers[lay.area_start :]
        point = Point(np.concatenate([conv.unknowns, lam]), float(spacing), area / math.pi, float(adhesion))
        return solve_at(self, point, tol=tol)


def scaled_shifts(cluster: Cluster, fx: float, fy: float) -> Cluster:
    """A copy of the graph with every periodic shift ``(sx, sy)`` replaced by ``(fx sx, fy sy)``."""
    pieces = tuple(replace(p, start_shift=(fx * p.start_shift[0], fy * p.start_shift[1]), end_shift=(fx * p.end_shift[0], fy * p.end_shift[1])) for p in cluster.pieces)
    cells = tuple(tuple(replace(t, shift=(fx * t.shift[0], fy * t.shift[1])) for t in cell) for cell in cluster.cells)
    return replace(cluster, pieces=pieces, cells=cells)


def linear_shifts(cluster: Cluster, m: np.ndarray) -> Cluster:
    """A copy of the graph with every periodic shift ``s`` replaced by ``m @ s``."""

    def f(v):
        w = m @ np.asarray(v, dtype=float)
        return (float(w[0]), float(w[1]))

    pieces = tuple(replace(p, start_shift=f(p.start_shift), end_shift=f(p.end_shift)) for p in cluster.pieces)
    cells = tuple(tuple(replace(t, shift=f(t.shift)) for t in cell) for cell in cluster.cells)
    return replace(cluster, pieces=pieces, cells=cells)


def stretched(cluster: Cluster, aspect: float) -> Cluster:
    """Periods R along x and ``aspect R`` along y (rectangular lattices from the square one)."""
    return cluster if aspect == 1.0 else scaled_shifts(cluster, 1.0, aspect)


def rank_margin(ev: Evaluation) -> float:
    """Smallest over largest singular value of the row-normalised constraint Jacobian (0: degenerate)."""
    jac = ev.jacobian / np.linalg.norm(ev.jacobian, axis=1, keepdims=True)
    sv = np.linalg.svd(jac, compute_uv=False)
    return float(sv[-1] / sv[0])


@one_thread
def solve_at(problem: PeriodicProblem, point: Point, *, tol: float = 1e-11, max_iter: int = 40) -> Point:
    """Newton on the KKT system at the point's fixed parameters (residual-norm merit: saddles too).

    Raises SolverError at the feasibility edge (length and area gradients parallel: dp undetermined).
    """
    n = problem.size
    sys = problem.system(point.volume, point.adhesion)
    conv = newton(sys, point.z[:n], point.z[n:], point.spacing, tol=tol, max_iter=max_iter)
    check_regular(problem, conv.evaluation, point)
    return Point(np.concatenate([conv.unknowns, conv.multipliers]), point.spacing, point.volume, point.adhesion)


def check_regular(problem: PeriodicProblem, ev: Evaluation, point: Point, margin: float = 1e-9) -> None:
    if rank_margin(ev) < margin:
        v_max = point.spacing - point.spacing**2 / 4.0
        raise SolverError(
            f"constraint qualification fails at R = {point.spacing:.8g}, v = {point.volume:.8g}: the length and area "
            f"gradients are parallel, so dp is undetermined (the straight-contact bound is v_max(R) = R - R^2/4 = "
            f"{v_max:.8g} for the chain; lower v or increase R)"
        )
