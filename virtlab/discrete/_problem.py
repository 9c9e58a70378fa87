"""A discrete problem (cells and contacts, resolution, loads, free lattice parameters) and its states.

The residual is the KKT system ``F(z; p) = 0`` of the energy of :mod:`._system` with ``z = (x, q, lambda)``:
``x`` the curve unknowns, ``q`` the *free* lattice parameters (relaxed: their equation is
``dLag/dq = 0``, the period's stress along ``q`` vanishes) and ``lambda`` the multipliers; ``p`` are the
prescribed :class:`Parameters`.  Every parameter enters with an exact derivative ``dF/dp``:

* lattice parameters (``spacing`` R, ``period_x``, ``period_y``, ``angle``) through the lattice matrix
  ``L = A(p) B^-1`` (:class:`Geometry`), on which the residual depends linearly;
* ``volume`` v through the area targets ``A0_c = pi v (P_c / 2 pi)^2`` of the cells that follow it;
* ``adhesion`` omega through ``-omega ell`` on the contacts that follow it (paper Eq. 1);
* ``wall_adhesion`` omega_w through ``-omega_w ell`` on the wall pieces;
* ``gap`` through the walls' offsets (``offset + moves * gap``), ``separation`` through the pulls.

By the envelope theorem the derivative of the stationary energy in any parameter is the partial
derivative of the Lagrangian at fixed ``z`` (:meth:`Problem.envelope`): forces and stresses need no extra
solve; sensitivities ``dz/dp = -K^-1 dF/dp`` need one solve with the factorised KKT matrix.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from functools import cached_property
from typing import Literal

import numpy as np
import scipy.sparse as sp

from ..errors import SolverError
from ._graph import Cluster
from ._linalg import Factor, factorize, rank_margin
from ._system import Evaluation, Layout, System

ParameterName = Literal["spacing", "period_x", "period_y", "angle", "volume", "adhesion", "gap", "separation", "wall_adhesion"]
LATTICE_PARAMETERS: tuple[ParameterName, ...] = ("spacing", "period_x", "period_y", "angle")
PARAMETER_NAMES: tuple[ParameterName, ...] = LATTICE_PARAMETERS + ("volume", "adhesion", "gap", "separation", "wall_adhesion")


@dataclass(frozen=True)
class Parameters:
    """The prescribed (or, for free lattice parameters, current) values of a problem's parameters.

    ``volume`` None: no area constraint.  Lattice parameters that a geometry does not use stay None.
    """

    adhesion: float
    volume: float | None = None
    spacing: float | None = None
    period_x: float | None = None
    period_y: float | None = None
    angle: float | None = None
    gap: float | None = None  # moves the walls with ``moves != 0`` (the distance between two plates)
    separation: float | None = None  # the prescribed separation of every pull's anchors
    wall_adhesion: float | None = None  # omega_w of every wall piece (None: 0, the walls only push)

    def value(self, name: ParameterName) -> float:
        v = getattr(self, name)
        if v is None:
            raise ValueError(f"parameter {name!r} is not set")
        return float(v)

    def with_value(self, name: ParameterName, value: float) -> "Parameters":
        return replace(self, **{name: float(value)})

    def as_dict(self) -> dict[str, float]:
        return {f.name: getattr(self, f.name) for f in fields(self) if getattr(self, f.name) is not None}


@dataclass(frozen=True)
class Geometry:
    """A periodic lattice: the reference lattice vectors ``B`` (columns, unit spacing) and how they deform.

    ``A = [[p1, p2 cos(angle)], [0, p2 sin(angle)]]`` are the lattice vectors and ``L = A B^-1`` the matrix that
    places periodic images (``X + L s`` for a reference shift ``s``).  ``tied``: one ``spacing`` R for both
    periods (``p1 = p2 = R``); otherwise ``period_x`` (p1) and ``period_y`` (p2).  The angle defaults to the
    reference angle (pi/2 square, pi/3 hexagonal), so that ``L = R I`` for the regular lattice.
    """

    basis: tuple[tuple[float, float], tuple[float, float]] = ((1.0, 0.0), (0.0, 1.0))  # rows of B
    tied: bool = True

    @cached_property
    def _basis_inverse(self) -> np.ndarray:
        return np.linalg.inv(np.array(self.basis, dtype=float))

    @property
    def reference_angle(self) -> float:
        b = np.array(self.basis, dtype=float)
        return math.atan2(b[1, 1], b[0, 1])

    @property
    def names(self) -> tuple[ParameterName, ...]:
        return ("spacing", "angle") if self.tied else ("period_x", "period_y", "angle")

    def _values(self, params: Parameters) -> tuple[float, float, float]:
        if self.tied:
            r = params.value("spacing")
            p1 = p2 = r
        else:
            p1, p2 = params.value("period_x"), params.value("period_y")
        angle = self.reference_angle if params.angle is None else float(params.angle)
        return p1, p2, angle

    def matrix(self, params: Parameters) -> np.ndarray:
        p1, p2, a = self._values(params)
        A = np.array([[p1, p2 * math.cos(a)], [0.0, p2 * math.sin(a)]])
        return A @ self._basis_inverse

    def derivative(self, params: Parameters, name: ParameterName) -> np.ndarray:
        """``dL/dp`` for a lattice parameter."""
        p1, p2, a = self._values(params)
        c, s = math.cos(a), math.sin(a)
        d1 = np.array([[1.0, 0.0], [0.0, 0.0]])
        d2 = np.array([[0.0, c], [0.0, s]])
        if name == "spacing" and self.tied:
            dA = d1 + d2
        elif name == "period_x" and not self.tied:
            dA = d1
        elif name == "period_y" and not self.tied:
            dA = d2
        elif name == "angle":
            dA = np.array([[0.0, -p2 * s], [0.0, p2 * c]])
        else:
            raise ValueError(f"{name!r} is not a parameter of this lattice (its parameters: {', '.join(self.names)})")
        return dA @ self._basis_inverse

    def second_derivative(self, params: Parameters, a_name: ParameterName, b_name: ParameterName) -> np.ndarray:
        """``d^2 L / dp_a dp_b`` (nonzero only through the angle)."""
        p1, p2, a = self._values(params)
        c, s = math.cos(a), math.sin(a)
        names = {a_name, b_name}
        if names == {"angle"}:
            dA = np.array([[0.0, -p2 * c], [0.0, -p2 * s]])
        elif "angle" in names and (names & {"spacing", "period_y"}):
            dA = np.array([[0.0, -s], [0.0, c]])
        else:
            return np.zeros((2, 2))
        return dA @ self._basis_inverse


@dataclass(frozen=True)
class Cells:
    """Per-cell properties (default: the paper's identical cells, perimeter 2 pi, kappa = 1).

    ``volume``: a cell's own reduced volume, or None to follow the problem's ``volume`` parameter;
    ``kind``: the cell's type, for an adhesion table between types.
    """

    count: int
    perimeter: tuple[float, ...] = ()
    rigidity: tuple[float, ...] = ()
    volume: tuple[float | None, ...] = ()
    kind: tuple[int, ...] = ()

    def __post_init__(self):
        defaults = {"perimeter": 2.0 * math.pi, "rigidity": 1.0, "volume": None, "kind": 0}
        for name, value in defaults.items():
            got = getattr(self, name)
            if not got:
                object.__setattr__(self, name, (value,) * self.count)
            elif len(got) != self.count:
                raise ValueError(f"cells.{name}: {len(got)} values for {self.count} cells")

    def radius(self, cell: int) -> float:
        """``P_c / 2 pi``: the radius of the circle of the cell's perimeter (area ``pi v r^2``)."""
        return self.perimeter[cell] / (2.0 * math.pi)


class Problem:
    """Cells and contacts at one resolution, with the loads that enter as parameters.

    Parameters
    ----------
    cluster : the graph of pieces (periodic shifts, if any, in reference lattice coordinates)
    order : N, polynomial degree per piece (N + 1 Lobatto nodes)
    windings : tangent offsets of the graph (read from a starting shape, :meth:`System.tangent_offsets_from`)
    gauge_point, gauge_angle : the pinned junction 0 and, for a finite cluster, the first tangent angle
    geometry : the lattice (None for a finite cluster)
    cells : per-cell properties (default: identical cells)
    area : the cells' areas are fixed (to ``pi v r_c^2``)
    free : lattice parameters that are unknowns (relaxed), e.g. ``("period_y",)`` or ``("angle",)``
    adhesion_table : ``{(kind_a, kind_b): omega}`` for contacts between those cell types (others follow
        the ``adhesion`` parameter)
    """

    def __init__(self, cluster: Cluster, order: int, *, windings, gauge_point, gauge_angle: float = 0.0,
                 geometry: Geometry | None = None, cells: Cells | None = None, area: bool = False,
                 free: tuple[ParameterName, ...] = (), adhesion_table: dict | None = None, wall_windings=None):
        self.cluster = cluster
        self.order = int(order)
        self.geometry = geometry
        self.cells = cells or Cells(len(cluster.cells))
        if self.cells.count != len(cluster.cells):
            raise ValueError(f"{self.cells.count} cell properties for {len(cluster.cells)} cells")
        self.area = bool(area)
        for name in free:
            if geometry is None or name not in geometry.names:
                raise ValueError(f"free parameter {name!r} is not a lattice parameter of this problem")
        self.free = tuple(free)
        self.adhesion_table = dict(adhesion_table or {})
        area_cells = tuple(range(len(cluster.cells))) if self.area else ()
        self.system = System(cluster, self.order, rigidity=self.cells.rigidity, perimeter=self.cells.perimeter,
                             area_cells=area_cells, tangent_offsets=windings, gauge_point=gauge_point, gauge_angle=gauge_angle,
                             wall_windings=wall_windings)
        self.layout: Layout = self.system.layout
        self.n_x = self.layout.size
        self.n_q = len(self.free)
        self.m = self.layout.constraints
        self.size = self.n_x + self.n_q + self.m
        self._piece_cells = self._cells_of_pieces()
        self._table_pieces = np.array([self._pair(p) is not None for p in range(len(cluster.pieces))])

    # -- the graph ------------------------------------------------------------------------------------
    def _cells_of_pieces(self) -> list[tuple[int, ...]]:
        out: list[list[int]] = [[] for _ in self.cluster.pieces]
        for c, cell in enumerate(self.cluster.cells):
            for t in cell:
                if c not in out[t.piece]:
                    out[t.piece].append(c)
        return [tuple(v) for v in out]

    def _pair(self, p: int):
        if self.cluster.pieces[p].kind != "contact" or not self.adhesion_table:
            return None
        cells = self._piece_cells[p]
        kinds = tuple(sorted(self.cells.kind[c] for c in (cells if len(cells) == 2 else cells * 2)))
        for key, value in self.adhesion_table.items():
            if tuple(sorted(key)) == kinds:
                return float(value)
        return None

    @property
    def contacts(self) -> tuple[int, ...]:
        return self.cluster.contacts

    @property
    def cell_count(self) -> int:
        return len(self.cluster.cells)

    def with_free(self, free: tuple[ParameterName, ...]) -> "Problem":
        """The same problem with other free lattice parameters (a state's ``z`` must be converted: :meth:`convert`)."""
        return Problem(self.cluster, self.order, windings=self.system.tangent_offsets, gauge_point=self.system.gauge_point,
                       gauge_angle=self.system.gauge_angle, geometry=self.geometry, cells=self.cells, area=self.area,
                       free=free, adhesion_table=self.adhesion_table, wall_windings=self.system.wall_windings)

    def convert(self, state: "State") -> "State":
        """``state`` (of the same graph, windings and constraints, other free parameters) as a state of this problem."""
        other = state.problem
        params = state.parameters
        z = self.pack(state.x, other.multipliers(state.z), params)
        return State(self, z, params, state.residual, state.iterations)

    def with_area(self, area: bool) -> "Problem":
        return Problem(self.cluster, self.order, windings=self.system.tangent_offsets, gauge_point=self.system.gauge_point,
                       gauge_angle=self.system.gauge_angle, geometry=self.geometry, cells=self.cells, area=area,
                       free=self.free, adhesion_table=self.adhesion_table, wall_windings=self.system.wall_windings)

    # -- parameters -------------------------------------------------------------------------------------
    def lattice(self, params: Parameters) -> np.ndarray:
        return np.eye(2) if self.geometry is None else self.geometry.matrix(params)

    def piece_adhesion(self, params: Parameters) -> np.ndarray:
        out = np.full(len(self.cluster.pieces), float(params.adhesion))
        for p in np.flatnonzero(self._table_pieces):
            out[p] = self._pair(int(p))
        walls = self.system.wall_pieces
        if len(walls):
            out[walls] = 0.0 if params.wall_adhesion is None else float(params.wall_adhesion)
        return out

    def wall_offsets(self, params: Parameters) -> np.ndarray:
        """The offset of the wall under each wall piece (the gap moves the walls that move with it)."""
        cl = self.cluster
        gap = 0.0 if params.gap is None else float(params.gap)
        if any(w.moves for w in cl.walls) and params.gap is None and len(self.system.wall_pieces):
            raise ValueError("the walls move with the gap but no gap is given")
        return np.array([cl.walls[w].offset + cl.walls[w].moves * gap for w in self.system.wall_of], dtype=float)

    def wall_offset(self, params: Parameters, wall: int) -> float:
        """Where wall ``wall`` is under ``params``: its line is ``normal . X = wall_offset``."""
        w = self.cluster.walls[wall]
        return float(w.offset + w.moves * (0.0 if params.gap is None else float(params.gap)))

    def pin_offsets(self, params: Parameters) -> np.ndarray:
        """The offset of the wall under each pin (a point contact with a wall)."""
        return np.array([self.wall_offset(params, w) for _, w in self.cluster.pins], dtype=float)

    def separations(self, params: Parameters) -> np.ndarray:
        if not self.cluster.pulls:
            return np.zeros(0)
        if params.separation is None:
            raise ValueError("the cluster has pulls but no separation is given")
        return np.full(len(self.cluster.pulls), float(params.separation))

    def area_targets(self, params: Parameters) -> np.ndarray | None:
        if not self.area:
            return None
        out = []
        for c in range(self.cell_count):
            v = self.cells.volume[c]
            if v is None:
                if params.volume is None:
                    raise ValueError("the cells' areas are fixed but no volume parameter is given")
                v = params.volume
            out.append(math.pi * float(v) * self.cells.radius(c) ** 2)
        return np.array(out)

    def parameters_from(self, z: np.ndarray, params: Parameters) -> Parameters:
        """``params`` with the free lattice parameters read from ``z``."""
        for k, name in enumerate(self.free):
            params = params.with_value(name, float(z[self.n_x + k]))
        return params

    # -- slices of z -----------------------------------------------------------------------------------
    def x(self, z: np.ndarray) -> np.ndarray:
        return z[: self.n_x]

    def multipliers(self, z: np.ndarray) -> np.ndarray:
        return z[self.n_x + self.n_q :]

    def pack(self, x: np.ndarray, lam: np.ndarray, params: Parameters) -> np.ndarray:
        q = [params.value(name) for name in self.free]
        return np.concatenate([x, q, lam])

    # -- the residual and its derivatives ----------------------------------------------------------------
    def evaluate(self, z: np.ndarray, params: Parameters) -> "ProblemEvaluation":
        params = self.parameters_from(z, params)
        L = self.lattice(params)
        ev = self.system.evaluate(z[: self.n_x], self.multipliers(z), L, self.piece_adhesion(params), self.area_targets(params),
                                  self.wall_offsets(params), self.separations(params), self.pin_offsets(params))
        return ProblemEvaluation(self, z, params, ev)

    def parameter_derivative(self, z: np.ndarray, params: Parameters, name: ParameterName) -> np.ndarray:
        """``dF/dp`` at ``(z, p)``, exact."""
        params = self.parameters_from(z, params)
        n, nq = self.n_x, self.n_q
        out = np.zeros(self.size)
        lay = self.layout
        if name in LATTICE_PARAMETERS:
            if self.geometry is None:
                raise ValueError(f"a finite cluster has no lattice parameter {name!r}")
            if name in self.free:
                raise ValueError(f"{name!r} is free (an unknown) in this problem, not a parameter")
            stress, lat = self.system.lattice_terms(z[:n], self.multipliers(z), self.lattice(params))
            dl = self.geometry.derivative(params, name).ravel()
            full = dl @ lat
            out[:n] = full[:n]
            out[n + nq :] = full[n:]
            for k, q in enumerate(self.free):
                out[n + k] = float(np.sum(stress * self.geometry.second_derivative(params, q, name)))
        elif name == "volume":
            for r, c in enumerate(lay.area_cells):
                if self.cells.volume[c] is None:
                    out[n + nq + lay.area_start + r] = -math.pi * self.cells.radius(c) ** 2
        elif name == "adhesion":
            mask = np.array([p.kind == "contact" for p in self.cluster.pieces]) & ~self._table_pieces
            out[self.system.EL[mask]] = -1.0
        elif name == "wall_adhesion":
            out[self.system.EL[self.system.wall_pieces]] = -1.0
        elif name == "gap":
            rows = lay.wall_start + (lay.nodes + 1) * np.arange(len(self.system.wall_pieces)) + lay.nodes
            moves = np.array([self.cluster.walls[w].moves for w in self.system.wall_of])
            out[n + nq + rows] = -moves
            pin_moves = np.array([self.cluster.walls[w].moves for _, w in self.cluster.pins])
            out[n + nq + lay.pin_start + np.arange(len(self.cluster.pins))] = -pin_moves
        elif name == "separation":
            out[n + nq + lay.pull_start + 4 * np.arange(len(self.cluster.pulls))] = -1.0
        else:
            raise ValueError(f"unknown parameter {name!r}; one of {', '.join(PARAMETER_NAMES)}")
        return out

    def envelope(self, z: np.ndarray, params: Parameters, name: ParameterName) -> float:
        """``dLag/dp`` at fixed ``z``: at a stationary state, ``dE*/dp`` (envelope theorem)."""
        params = self.parameters_from(z, params)
        lam = self.multipliers(z)
        lay = self.layout
        if name in LATTICE_PARAMETERS:
            stress, _ = self.system.lattice_terms(z[: self.n_x], lam, self.lattice(params))
            return float(np.sum(stress * self.geometry.derivative(params, name)))
        if name == "volume":
            dp = lam[lay.area_start : lay.area_stop]
            return float(sum(-dp[r] * math.pi * self.cells.radius(c) ** 2 for r, c in enumerate(lay.area_cells) if self.cells.volume[c] is None))
        if name == "adhesion":
            x = z[: self.n_x]
            return float(-sum(x[lay.ell(p)] for p in self.contacts if not self._table_pieces[p]))
        if name == "wall_adhesion":
            return float(-np.sum(z[self.system.EL[self.system.wall_pieces]]))
        if name == "gap":
            rows = lay.wall_start + (lay.nodes + 1) * np.arange(len(self.system.wall_pieces)) + lay.nodes
            moves = np.array([self.cluster.walls[w].moves for w in self.system.wall_of])
            pin_moves = np.array([self.cluster.walls[w].moves for _, w in self.cluster.pins])
            pins = lam[lay.pin_start : lay.pin_start + len(self.cluster.pins)]
            return float(-np.sum(moves * lam[rows]) - np.sum(pin_moves * pins))
        if name == "separation":
            return float(-np.sum(lam[lay.pull_start : lay.pull_start + 4 * len(self.cluster.pulls) : 4]))
        raise ValueError(f"unknown parameter {name!r}")

    # -- solving ----------------------------------------------------------------------------------------
    def solve(self, z: np.ndarray, params: Parameters, *, tol: float = 1e-10, max_iter: int = 40) -> "State":
        """Newton on the KKT system from ``z`` at fixed ``params`` (minima and saddles alike)."""
        from ._newton import newton

        return newton(self, z, params, tol=tol, max_iter=max_iter)

    def state(self, z: np.ndarray, params: Parameters, residual: float = float("nan"), iterations: int = 0) -> "State":
        """A :class:`State` at ``(z, params)`` without solving (e.g. for a state known to be stationary)."""
        return State(self, np.asarray(z, dtype=float), self.parameters_from(z, params), residual, iterations)


@dataclass(frozen=True)
class ProblemEvaluation:
    """The residual and KKT matrix of a problem at ``(z, params)``, with free lattice parameters folded in."""

    problem: Problem
    z: np.ndarray
    params: Parameters
    system: Evaluation

    @property
    def energy(self) -> float:
        return self.system.energy

    @cached_property
    def _lattice(self):
        pr = self.problem
        if not pr.n_q:
            return None
        return pr.system.lattice_terms(self.z[: pr.n_x], pr.multipliers(self.z), pr.lattice(self.params))

    @cached_property
    def residual(self) -> np.ndarray:
        pr, ev = self.problem, self.system
        if not pr.n_q:
            return ev.residual
        stress, _ = self._lattice
        rq = [float(np.sum(stress * pr.geometry.derivative(self.params, q))) for q in pr.free]
        return np.concatenate([ev.gradient, rq, ev.constraints])

    def matrix(self):
        """The KKT matrix in ``z = (x, q, lambda)`` (dense or sparse)."""
        pr, ev = self.problem, self.system
        base = ev.kkt_matrix()
        if not pr.n_q:
            return base
        n, nq = pr.n_x, pr.n_q
        stress, lat = self._lattice
        cols = np.stack([pr.geometry.derivative(self.params, q).ravel() @ lat for q in pr.free], axis=1)  # (n + m, nq)
        hqq = np.array([[float(np.sum(stress * pr.geometry.second_derivative(self.params, a, b))) for b in pr.free] for a in pr.free])
        if sp.issparse(base):
            c = sp.csr_matrix(cols)
            return sp.bmat([[base[:n, :n], c[:n], base[:n, n:]], [c[:n].T, sp.csr_matrix(hqq), c[n:].T],
                            [base[n:, :n], c[n:], base[n:, n:]]], format="csc")
        out = np.zeros((pr.size, pr.size))
        idx = np.concatenate([np.arange(n), np.arange(n + nq, pr.size)])
        out[np.ix_(idx, idx)] = base
        out[idx, n : n + nq] = cols
        out[n : n + nq, idx] = cols.T
        out[n : n + nq, n : n + nq] = hqq
        return out

    @property
    def constraint_jacobian(self):
        """``dg/d(x, q)``."""
        pr, ev = self.problem, self.system
        if not pr.n_q:
            return ev.jacobian
        _, lat = self._lattice
        jq = np.stack([pr.geometry.derivative(self.params, q).ravel() @ lat[:, pr.n_x :] for q in pr.free], axis=1)
        jac = ev.jacobian.toarray() if sp.issparse(ev.jacobian) else ev.jacobian
        return np.hstack([jac, jq])

    @property
    def hessian(self):
        """Hessian of the Lagrangian in ``(x, q)``."""
        pr = self.problem
        k = self.matrix()
        n = pr.n_x + pr.n_q
        return k[:n, :n] if not sp.issparse(k) else k[:n, :n].toarray()


@dataclass(frozen=True, eq=False)
class State:
    """A point ``(z, params)`` of a problem, normally stationary: what is reported about it is derived here.

    Quantities are totals over the cluster (or one period of a lattice); ``per_cell`` divides by the cells.
    """

    problem: Problem
    z: np.ndarray
    parameters: Parameters
    residual: float = float("nan")
    iterations: int = 0
    factor: Factor | None = field(default=None, repr=False)

    # -- raw pieces of z ------------------------------------------------------------------------------
    @property
    def x(self) -> np.ndarray:
        return self.z[: self.problem.n_x]

    @property
    def multipliers(self) -> np.ndarray:
        return self.problem.multipliers(self.z)

    @cached_property
    def evaluation(self) -> ProblemEvaluation:
        return self.problem.evaluate(self.z, self.parameters)

    @cached_property
    def kkt_factor(self) -> Factor:
        return self.factor if self.factor is not None else factorize(self.evaluation.matrix())

    # -- energies and multipliers -----------------------------------------------------------------------
    @cached_property
    def energy(self) -> float:
        """Total bending energy minus adhesion (paper Eq. 1) over the cluster or period."""
        return self.evaluation.energy

    @property
    def energy_per_cell(self) -> float:
        return self.energy / self.problem.cell_count

    @property
    def line_tensions(self) -> np.ndarray:
        lay = self.problem.layout
        return self.multipliers[lay.length_start : lay.length_start + self.problem.cell_count].copy()

    @property
    def pressure_differences(self) -> np.ndarray:
        """``dp_c = -dE*/dA0_c`` per fixed-area cell (zeros without an area constraint)."""
        lay = self.problem.layout
        if not lay.area_cells:
            return np.zeros(self.problem.cell_count)
        return self.multipliers[lay.area_start : lay.area_stop].copy()

    @property
    def piece_lengths(self) -> np.ndarray:
        return self.problem.layout.lengths(self.x)

    @property
    def contact_lengths(self) -> np.ndarray:
        lay = self.problem.layout
        return np.array([self.x[lay.ell(p)] for p in self.problem.contacts])

    def force(self, name: ParameterName = "spacing") -> float:
        """``dE*/dp`` (envelope theorem) over the cluster or period."""
        return self.problem.envelope(self.z, self.parameters, name)

    @property
    def lattice(self) -> np.ndarray:
        return self.problem.lattice(self.parameters)

    # -- sensitivities and stability ---------------------------------------------------------------------
    def sensitivity(self, name: ParameterName) -> np.ndarray:
        """``dz/dp = -K^-1 dF/dp`` along the branch through this state (one solve)."""
        return -self.kkt_factor.solve(self.problem.parameter_derivative(self.z, self.parameters, name))

    def stiffness(self, name: ParameterName = "spacing") -> float:
        """``d^2 E*/dp^2`` along the branch: ``dF/dp . dz/dp`` plus ``d^2 Lag/dp^2`` at fixed z (angle only)."""
        fp = self.problem.parameter_derivative(self.z, self.parameters, name)
        out = float(fp @ self.sensitivity(name))
        geo = self.problem.geometry
        if geo is not None and name in geo.names:
            stress, _ = self.problem.system.lattice_terms(self.x, self.multipliers, self.lattice)
            out += float(np.sum(stress * geo.second_derivative(self.parameters, name, name)))
        return out

    @cached_property
    def index(self) -> int:
        """Unstable directions of the constrained Hessian, counted in full (KKT inertia minus constraints)."""
        return self.kkt_factor.constrained_index(self.problem.m)

    @property
    def stable(self) -> bool:
        return self.index == 0

    def constraint_margin(self) -> float:
        """Rank margin of the row-normalised constraint Jacobian (near 0: constraint qualification fails)."""
        return rank_margin(self.evaluation.constraint_jacobian)

    def spectrum(self, count: int | None = 6):
        """The lowest eigenpairs of the constrained Hessian (:func:`._stability.constrained_spectrum`)."""
        from ._stability import constrained_spectrum

        return constrained_spectrum(self, count)

    # -- geometry ----------------------------------------------------------------------------------------
    def outline(self, cell: int, points_per_piece: int | None = None) -> np.ndarray:
        """Closed outline (last point = first) of one cell, at the nodes or at ``points_per_piece`` per piece."""
        from ._geometry import outline

        return outline(self, cell, points_per_piece)

    def with_parameters(self, params: Parameters) -> "State":
        return State(self.problem, self.z, params, self.residual, self.iterations)
