"""Finite clusters: where the cells sit, which touch, and a first equilibrium to start from.

An :class:`Arrangement` is cell centres (in units of the cells' radius r = perimeter / 2 pi), the cells'
radii and the contact pairs.  The builders place the paper's clusters (Sec. IV.A-B): a chain of N cells,
k x k square stacks, hexagonal stacks of rings (1, 7, 19, ... cells); :func:`from_centres` takes any
centres (contacts: the pairs whose circles overlap, unless given) and checks them.

:func:`cluster_start` makes the first state: each cell is its circle of perimeter 2 pi r, cut by the common
chords of the circles it overlaps (the contacts; centres ``2 r cos beta`` apart), the chords are the
contact pieces and the circle's arcs between them the free arcs.  That start closes exactly and has the
cells' perimeters and areas nearly right (a kink of ``beta`` at each junction); Newton with the cells'
areas fixed at the start's mean reduced volume makes it an equilibrium, from which a continuation in ``v``
goes anywhere.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError, SolverError
from ._newton import initial_multipliers
from ._problem import Cells, Parameters, Problem, State
from ._system import Layout, System
from ._topology import Contact, Topology

START_ANGLE = 0.4  # beta: half the angle a contact chord subtends on the starting circle (at most)


@dataclass(frozen=True)
class Arrangement:
    """Cell centres (rows, nominal neighbour distance 1), per-cell radii, and contact pairs ``(a, b)``, a < b."""

    name: str
    centres: np.ndarray
    contacts: tuple[tuple[int, int], ...]
    radii: tuple[float, ...] = ()
    kinds: tuple[int, ...] = field(default=())

    def __post_init__(self):
        c = np.asarray(self.centres, dtype=float).reshape(-1, 2)
        object.__setattr__(self, "centres", c)
        if not self.radii:
            object.__setattr__(self, "radii", (1.0,) * len(c))
        if not self.kinds:
            object.__setattr__(self, "kinds", (0,) * len(c))

    @property
    def cells(self) -> int:
        return len(self.centres)

    def neighbours(self, cell: int) -> list[int]:
        return sorted({b for a, b in self.contacts if a == cell} | {a for a, b in self.contacts if b == cell})


def cell_chain(n: int) -> Arrangement:
    """N cells in a row (the paper's Fig. 6 for N = 10)."""
    _count("cells", n, 2)
    centres = np.column_stack([np.arange(n) - 0.5 * (n - 1), np.zeros(n)])
    return Arrangement(f"chain of {n}", centres, tuple((i, i + 1) for i in range(n - 1)))


def square_stack(k: int) -> Arrangement:
    """k x k cells on a square grid, each touching its four grid neighbours (Fig. 9: k = 3, 5)."""
    _count("size", k, 2)
    idx = [(i, j) for j in range(k) for i in range(k)]
    centres = np.array([(i - 0.5 * (k - 1), j - 0.5 * (k - 1)) for i, j in idx], dtype=float)
    number = {ij: n for n, ij in enumerate(idx)}
    contacts = []
    for (i, j), a in number.items():
        for di, dj in ((1, 0), (0, 1)):
            b = number.get((i + di, j + dj))
            if b is not None:
                contacts.append((min(a, b), max(a, b)))
    return Arrangement(f"{k}x{k} square stack", centres, tuple(sorted(contacts)))


def hexagonal_stack(rings: int) -> Arrangement:
    """A centre cell and ``rings`` hexagonal rings around it: 1, 7, 19, 37, ... cells (Figs. 10-11)."""
    _count("rings", rings, 0)
    a1, a2 = np.array([1.0, 0.0]), np.array([0.5, math.sqrt(3.0) / 2.0])
    pts = []
    for i in range(-rings, rings + 1):
        for j in range(-rings, rings + 1):
            if max(abs(i), abs(j), abs(i + j)) <= rings:
                pts.append(i * a1 + j * a2)
    pts.sort(key=lambda p: (round(float(np.hypot(*p)), 9), math.atan2(p[1], p[0]) % (2 * math.pi)))
    centres = np.array(pts)
    return _with_touching(f"hexagonal stack of {len(centres)}", centres, 1.0 + 1e-9)


def _count(name: str, value, least: int) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < least:
        raise InputError(f"cluster.{name}", f"{value!r} is not an integer >= {least}")


def _with_touching(name: str, centres: np.ndarray, reach: float, radii=None, kinds=()) -> Arrangement:
    d = np.linalg.norm(centres[:, None, :] - centres[None, :, :], axis=2)
    pairs = tuple((int(a), int(b)) for a, b in zip(*np.nonzero(np.triu(d <= reach, 1))))
    return Arrangement(name, centres, pairs, tuple(radii) if radii is not None else (), tuple(kinds))


def from_centres(centres, *, radii=None, contacts=None, kinds=None, name: str = "cluster") -> Arrangement:
    """A cluster from cell centres (in units of r; neighbours about ``r_a + r_b`` apart, i.e. 2 for equal cells).

    ``contacts``: the pairs in contact (default: the pairs whose circles overlap, i.e. centres closer than
    ``r_a + r_b``).  The centres are rescaled so that the start (:func:`cluster_start`) cuts each circle by
    its chords; the checks (cells that touch no other, contacts naming missing cells, crossing contacts, three
    cells overlapping at one place) raise :class:`~virtlab.errors.InputError` naming the field.
    """
    c = np.asarray(centres, dtype=float)
    if c.ndim != 2 or c.shape[1] != 2 or len(c) < 2 or not np.all(np.isfinite(c)):
        raise InputError("cluster.centres", "need at least two [x, y] pairs of finite numbers")
    n = len(c)
    r = np.ones(n) if radii is None else np.asarray(radii, dtype=float)
    if r.shape != (n,) or np.any(~np.isfinite(r)) or np.any(r <= 0):
        raise InputError("cluster.radii", f"need {n} positive numbers (one per cell)")
    d = np.linalg.norm(c[:, None, :] - c[None, :, :], axis=2)
    np.fill_diagonal(d, np.inf)
    if np.any(d < 1e-9):
        a, b = np.unravel_index(int(np.argmin(d)), d.shape)
        raise InputError("cluster.centres", f"cells {a} and {b} sit at the same point")
    reach = r[:, None] + r[None, :]
    if contacts is None:
        pairs = tuple((int(a), int(b)) for a, b in zip(*np.nonzero(np.triu(d < reach, 1))))
    else:
        pairs = []
        for item in contacts:
            if not (isinstance(item, (list, tuple)) and len(item) == 2 and all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in item)):
                raise InputError("cluster.contacts", f"{item!r} is not a pair of cell numbers")
            a, b = int(item[0]), int(item[1])
            if not (0 <= a < n and 0 <= b < n) or a == b:
                raise InputError("cluster.contacts", f"{item!r} names a missing cell (cells are 0 .. {n - 1}) or a cell with itself")
            pairs.append((min(a, b), max(a, b)))
        pairs = tuple(sorted(set(pairs)))
    k = np.asarray(kinds if kinds is not None else np.zeros(n, int))
    arr = Arrangement(name, c, pairs, tuple(float(v) for v in r), tuple(int(v) for v in k))
    check(arr)
    return arr


def check(arr: Arrangement) -> None:
    """Raise InputError unless the arrangement is one connected, planar cluster."""
    n = arr.cells
    seen, todo = {0}, [0]
    while todo:
        a = todo.pop()
        for b in arr.neighbours(a):
            if b not in seen:
                seen.add(b)
                todo.append(b)
    if len(seen) != n:
        lonely = sorted(set(range(n)) - seen)
        raise InputError("cluster.contacts", f"cells {lonely} are not connected to cell 0 through contacts (one cluster is needed)")
    c = arr.centres
    segs = [(c[a], c[b], a, b) for a, b in arr.contacts]
    for i in range(len(segs)):
        for j in range(i + 1, len(segs)):
            p1, p2, a1, b1 = segs[i]
            q1, q2, a2, b2 = segs[j]
            if len({a1, b1, a2, b2}) < 4:
                continue
            if _cross(p1, p2, q1, q2):
                raise InputError("cluster.contacts", f"contacts {a1}-{b1} and {a2}-{b2} cross (the contact graph is not planar as placed)")


def _cross(p1, p2, q1, q2) -> bool:
    def orient(a, b, c):
        return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])

    d1, d2 = orient(q1, q2, p1), orient(q1, q2, p2)
    d3, d4 = orient(p1, p2, q1), orient(p1, p2, q2)
    return d1 * d2 < 0 and d3 * d4 < 0


# -- the starting state --------------------------------------------------------------------------------------
def _scaled(arr: Arrangement, beta: float) -> np.ndarray:
    """Centres scaled so that equal neighbours at nominal distance 1 are ``2 cos(beta)`` apart."""
    d = [np.linalg.norm(arr.centres[a] - arr.centres[b]) / (arr.radii[a] + arr.radii[b]) for a, b in arr.contacts]
    return arr.centres * (2.0 * math.cos(beta) / (2.0 * float(np.mean(d))))


def topology(arr: Arrangement) -> Topology:
    """The contact graph of an arrangement: contact k = ``arr.contacts[k]``, passages ordered counter-clockwise."""
    c = arr.centres
    orders = []
    for cell in range(arr.cells):
        mine = []
        for k, (a, b) in enumerate(arr.contacts):
            if cell in (a, b):
                other = b if cell == a else a
                v = c[other] - c[cell]
                mine.append((math.atan2(v[1], v[0]) % (2 * math.pi), k, cell == b))
        orders.append(tuple(("c", k, rev) for _, k, rev in sorted(mine)))
    return Topology(arr.cells, tuple(Contact(a, b) for a, b in arr.contacts), tuple(orders), True, (0.0, 1.0))


def start_shape(arr: Arrangement, order: int, beta: float = START_ANGLE) -> tuple[Topology, np.ndarray]:
    """The circles cut by their common chords, as the unknowns ``x`` of the cluster's graph."""
    top = topology(arr)
    cluster = top.cluster()
    lay = Layout(cluster, order, ())
    centres = _scaled(arr, beta)
    radii = np.asarray(arr.radii, dtype=float)
    from ._spectral import spectral

    u = spectral(order).nodes
    x = np.zeros(lay.size)
    spans = [[] for _ in range(arr.cells)]  # (angle of the neighbour, half-angle of the chord) per cell
    for k, (a, b) in enumerate(arr.contacts):
        v = centres[b] - centres[a]
        d = float(np.linalg.norm(v))
        ra, rb = radii[a], radii[b]
        if d >= ra + rb or d <= abs(ra - rb):
            raise InputError("cluster.centres", f"cells {a} and {b} are in contact but their circles do not cut each other")
        phi = math.atan2(v[1], v[0])
        half_a = math.acos((d * d + ra * ra - rb * rb) / (2 * d * ra))
        half_b = math.acos((d * d + rb * rb - ra * ra) / (2 * d * rb))
        p1 = centres[a] + ra * np.array([math.cos(phi - half_a), math.sin(phi - half_a)])
        p2 = centres[a] + ra * np.array([math.cos(phi + half_a), math.sin(phi + half_a)])
        x[lay.junction(2 * k)], x[lay.junction(2 * k + 1)] = p1, p2
        x[lay.theta(k)] = phi + 0.5 * math.pi
        x[lay.ell(k)] = float(np.linalg.norm(p2 - p1))
        spans[a].append((k, False, phi % (2 * math.pi), half_a))
        spans[b].append((k, True, (phi + math.pi) % (2 * math.pi), half_b))
    for cell, order_c in enumerate(top.orders):
        info = {("c", k, rev): (ang, half) for k, rev, ang, half in spans[cell]}
        for i, key in enumerate(order_c):
            nxt = order_c[(i + 1) % len(order_c)]
            ang0, half0 = info[key]
            ang1, half1 = info[nxt]
            a0, a1 = ang0 + half0, ang1 - half1
            while a1 <= a0:
                a1 += 2 * math.pi
            if len(order_c) > 1 and a1 - a0 >= 2 * math.pi - 1e-12:
                raise InputError("cluster.centres", f"the contacts of cell {cell} overlap on its circle (three cells at one place)")
            p = top.free_piece(cell, i)
            x[lay.theta(p)] = a0 + 0.5 * math.pi + (a1 - a0) * u
            x[lay.ell(p)] = radii[cell] * (a1 - a0)
        # the chords of one cell must not overlap on its circle
        angs = sorted(info.values())
        for (g0, h0), (g1, h1) in zip(angs, angs[1:] + [(angs[0][0] + 2 * math.pi, angs[0][1])]):
            if len(angs) > 1 and g0 + h0 >= g1 - h1:
                raise InputError("cluster.centres", f"the contacts of cell {cell} overlap on its circle (three cells at one place)")
    return top, x


def start_angle(arr: Arrangement) -> float:
    """The chord half-angle of the start: 0.4, or less where a cell has many contacts (their chords must not meet)."""
    most = max(len(arr.neighbours(c)) for c in range(arr.cells))
    return min(START_ANGLE, 0.8 * math.pi / most)


def cluster_start(arr: Arrangement, adhesion: float, order: int, *, cells: Cells | None = None, adhesion_table: dict | None = None,
                  beta: float | None = None, tol: float = 1e-10, volume: float | None = None) -> State:
    """An equilibrium of the cluster with the cells' areas fixed, every cell at one reduced volume.

    ``volume`` given: one Newton solve with every cell's area fixed at ``pi r^2 volume`` straight from the cut
    circles.  It keeps the start's symmetry (check the state's index: it may be a saddle) and is the route for
    large clusters and for square stacks, whose free-area state (below) is unstable and far from the fixed-area
    one; away from v = 1 (say v <= 0.99) the length and area constraints are well apart.  Otherwise:

    Three solves, each from the last: Newton without area constraint (dp = 0) from the cut circles, where
    the multipliers are well determined (near v = 1 the length and area constraints of a near-circle are
    nearly parallel and Newton with fixed areas fails); the areas fixed where they are (each cell its own);
    then the targets moved together (a homotopy in small steps) to the cells' mean reduced volume, or to
    a cell's own ``cells.volume`` where one is given.  The state's ``volume`` parameter is that mean;
    continue it in ``volume`` to the values wanted.
    """
    top, x = start_shape(arr, order, start_angle(arr) if beta is None else beta)
    cluster = top.cluster()
    lay = Layout(cluster, order, ())
    if cells is None:
        cells = Cells(arr.cells, perimeter=tuple(2 * math.pi * r for r in arr.radii), kind=tuple(arr.kinds))
    windings = System.tangent_offsets_from(cluster, order, x)
    common = dict(windings=windings, gauge_point=x[lay.junction(0)].copy(), gauge_angle=float(x[lay.theta(0)][0]),
                  adhesion_table=adhesion_table)
    if volume is not None:
        if not 0.0 < volume < 1.0:
            raise InputError("volume", f"got {volume!r}; allowed: a reduced volume in (0, 1)")
        pr = Problem(cluster, order, cells=cells, area=True, **common)  # cells without their own v follow ``volume``
        params = Parameters(adhesion=float(adhesion), volume=float(volume))
        try:
            return pr.solve(pr.pack(x, initial_multipliers(pr, x, params), params), params, tol=tol, max_iter=80)
        except SolverError as err:
            raise SolverError(f"no equilibrium of {arr.name} at v = {volume:g} found from the cut circles: {err}",
                              residual=err.residual, state=err.state) from None
    free_cells = Cells(cells.count, cells.perimeter, cells.rigidity, (None,) * cells.count, cells.kind)
    relaxed = Problem(cluster, order, cells=free_cells, area=False, **common)
    params = Parameters(adhesion=float(adhesion))
    try:
        st = relaxed.solve(relaxed.pack(x, initial_multipliers(relaxed, x, params), params), params, tol=tol, max_iter=60)
    except SolverError as err:
        raise SolverError(f"no equilibrium found from the start of {arr.name}: {err}", residual=err.residual, state=err.state) from None
    radii = np.array([cells.radius(c) for c in range(arr.cells)])
    own = relaxed.system.cell_areas(st.x, np.eye(2)) / (math.pi * radii**2)
    mean = float(np.mean(own))
    goal = np.array([mean if v is None else float(v) for v in cells.volume])

    def fixed(volumes) -> Problem:
        return Problem(cluster, order, cells=Cells(cells.count, cells.perimeter, cells.rigidity, tuple(float(v) for v in volumes), cells.kind),
                       area=True, **common)

    lam = np.zeros(fixed(own).m)
    lam[: fixed(own).layout.area_start] = st.multipliers[: relaxed.layout.area_start]
    lam[fixed(own).layout.area_stop :] = st.multipliers[relaxed.layout.area_start :]
    z = np.concatenate([st.x, lam])
    t, step = 0.0, 0.25
    while t < 1.0:
        t_new = min(1.0, t + step)
        pr = fixed((1 - t_new) * own + t_new * goal)
        try:
            st = pr.solve(z, params, tol=tol, max_iter=25)
        except SolverError as err:
            step *= 0.5
            if step < 1e-4:
                raise SolverError(f"could not bring the cells of {arr.name} to one reduced volume {mean:.4f} (at {t:.4f} of the way): {err}",
                                  residual=err.residual, state=err.state) from None
            continue
        z, t = st.z, t_new
        step = min(0.5, 2 * step)
    final = Problem(cluster, order, cells=cells, area=True, **common)
    return final.solve(z, Parameters(adhesion=float(adhesion), volume=mean), tol=tol)
