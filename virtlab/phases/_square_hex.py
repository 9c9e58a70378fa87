"""Four neighbours (square lattice, rhombus phase) against six (hexagonal lattice) as v falls (paper Fig. 15).

For each v both lattices are brought to their least energy over the spacing R at fixed area, one cell
per period, equal periods:

* square: the D4 cell with dp = 0 and area pi v (:func:`._square.d4_state`) is a saddle at fixed R; it is
  kicked along its unstable mode (the contacts turn alike) and descended with R free
  (:func:`._descent.descend`): the stable rhombus state with F = dE/dR = 0;
* hexagonal: the dp = 0 D6 cell at R = 1.9 (v = 0.973, stable) is walked in v by the same descent with R
  free, from one v to the next; wherever the state reached is unstable it is kicked along its unstable
  mode(s) and descended again, and a few kicks along the softest modes test for a lower minimum.

Every state reported is checked: residual of the full KKT system with F = 0, area residual, index of the
constrained Hessian at fixed R and with R free, and overlap of the cell's outline with its periodic
images (the model has no non-overlap constraint between neighbours' free arcs).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..discrete._graph import unit_vectors
from ..discrete._threads import one_thread
from ..errors import SolverError
from ._descent import descend, spacing_free_eigenvalues
from ._problem import PeriodicProblem, Point  # noqa: F401 (Point re-exported for tests)
from ._square import d4_state
from ._stationary import spectrum_at

HEX_START_SPACING = 1.9
VERBOSE = False


@dataclass(frozen=True)
class LatticeState:
    """One stationary state with its checks (per cell)."""

    lattice: str
    volume: float
    adhesion: float
    order: int
    spacing: float
    energy: float
    force: float
    pressure_difference: float
    kkt_residual: float
    area_residual: float
    index: int  # constrained Hessian at fixed R
    lowest_eigenvalue: float
    lowest_eigenvalue_free_spacing: float  # with R an unknown too
    contact_lengths: tuple[float, ...]
    contact_straightness: float  # largest distance of a contact point from its chord
    overlap_depth: float  # largest depth of a neighbour's free-arc point inside the cell (0: none)
    neighbour_gap: float  # closest approach to the neighbours without a contact (negative: overlap)
    tilts: tuple[float, ...] = ()
    point: Point | None = None

    @property
    def stable(self) -> bool:
        return self.index == 0 and self.lowest_eigenvalue_free_spacing > 0

    @property
    def overlaps(self) -> bool:
        return self.overlap_depth > 1e-9

    @property
    def physical(self) -> bool:
        return self.stable and not self.overlaps

    @property
    def shape(self) -> str:
        """square: 'rhombus' (contacts turned) or 'D4' (symmetric); hexagonal: 'D6', 'equal curved contacts' or 'D2'."""
        b = np.array(self.contact_lengths)
        if self.lattice == "square":
            turned = min(abs(self.tilts[0]), abs(abs(self.tilts[0]) - math.pi / 2)) if self.tilts else 0.0
            return "rhombus" if turned > 1e-5 else "D4"
        if np.ptp(b) < 1e-6 * np.max(b):
            return "D6" if self.contact_straightness < 1e-8 else "equal curved contacts"
        return "D2 (one contact pair shorter)"

    @property
    def neighbours_touching(self) -> int:
        return 2 * sum(1 for b in self.contact_lengths if b > 1e-6)


def lattice_vectors(problem: PeriodicProblem, spacing: float) -> list[np.ndarray]:
    """The two lattice vectors of the period (square: R e_x, aspect R e_y; hexagonal: R (1, 0), R (1/2, sqrt3/2))."""
    units = unit_vectors(problem.lattice)
    if problem.shift_map is not None:
        return [spacing * (problem.shift_map @ np.array(units[0])), spacing * (problem.shift_map @ np.array(units[1]))]
    if problem.lattice.name == "square":
        return [spacing * np.array(units[0]), spacing * problem.aspect * np.array(units[1])]
    if problem.lattice.name == "hexagonal":
        return [spacing * np.array(units[0]), spacing * np.array(units[1])]
    return [spacing * np.array(units[0])]


def _winding(polygon: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Winding number of the closed polygon (last vertex = first) about each point."""
    a = polygon[None, :-1, :] - pts[:, None, :]
    b = polygon[None, 1:, :] - pts[:, None, :]
    cross = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    dot = a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1]
    return np.sum(np.arctan2(cross, dot), axis=1) / (2 * math.pi)


def _distance_to_polyline(polygon: np.ndarray, pts: np.ndarray) -> np.ndarray:
    a, b = polygon[:-1], polygon[1:]
    ab = b - a
    t = np.clip(np.einsum("pkd,kd->pk", pts[:, None, :] - a[None], ab) / np.maximum(np.einsum("kd,kd->k", ab, ab), 1e-300), 0.0, 1.0)
    proj = a[None] + t[..., None] * ab[None]
    return np.min(np.linalg.norm(pts[:, None, :] - proj, axis=2), axis=1)


def overlap_depth(problem: PeriodicProblem, point: Point, samples: int = 60, images: int = 2) -> float:
    return overlap_depth_at(problem, point, point.spacing, samples, images)


def overlap_depth_at(problem: PeriodicProblem, point: Point, image_spacing: float, samples: int = 60, images: int = 2) -> float:
    """Largest depth by which a periodic neighbour's free-arc point lies inside the cell (0 if none).

    Polygon test on the finely sampled outline: the free arcs of every image ``i a1 + j a2``
    (|i|, |j| <= ``images``, not the cell itself) against the cell's closed outline (winding number),
    the depth being the distance to the outline.  Shared contacts are one curve and are not tested.
    The cell's own free arcs are tested against its outline too (self-intersection, as a non-simple
    outline gives a winding number away from 0 and 1 at points near it).
    """
    sys = problem.system(point.volume, point.adhesion)
    outline = problem.outlines(point, 64)[0]
    u = np.linspace(0.02, 0.98, samples)
    free = [p for p, piece in enumerate(problem.cluster.pieces) if piece.kind == "free"]
    arc = np.vstack([sys.positions(point.z[: problem.size], p, (0.0, 0.0), point.spacing, u) for p in free])
    vecs = lattice_vectors(problem, image_spacing)
    shifts = []
    rng = range(-images, images + 1)
    if len(vecs) == 2:
        shifts = [i * vecs[0] + j * vecs[1] for i in rng for j in rng if (i, j) != (0, 0)]
    else:
        shifts = [i * vecs[0] for i in rng if i != 0]
    depth = 0.0
    for s in shifts:
        pts = arc + s
        near = np.linalg.norm(pts - outline.mean(axis=0), axis=1) < 2.5 * point.spacing
        if not np.any(near):
            continue
        pts = pts[near]
        inside = np.abs(_winding(outline, pts)) > 0.5
        if np.any(inside):
            depth = max(depth, float(np.max(_distance_to_polyline(outline, pts[inside]))))
    return depth


def neighbour_gap(problem: PeriodicProblem, point: Point, samples: int = 80, images: int = 2) -> float:
    """Signed closest approach of the cell to the neighbours it has no contact with (negative: they overlap).

    Square lattice: the diagonal neighbours (the paper's 'two untouched neighbours' of Fig. 15a).  The distance
    is from the images' free-arc points to the cell's outline, negative where a point lies inside it.
    """
    sys = problem.system(point.volume, point.adhesion)
    outline = problem.outlines(point, 96)[0]
    u = np.linspace(0.0, 1.0, samples)
    free = [p for p, piece in enumerate(problem.cluster.pieces) if piece.kind == "free"]
    arc = np.vstack([sys.positions(point.z[: problem.size], p, (0.0, 0.0), point.spacing, u) for p in free])
    vecs = lattice_vectors(problem, point.spacing)
    if problem.shift_map is not None:
        touching = [point.spacing * (problem.shift_map @ np.array(e)) for e in unit_vectors(problem.lattice)]
    else:
        touching = [point.spacing * np.array(e) * (problem.aspect if k == 1 and problem.lattice.name == "square" else 1.0)
                    for k, e in enumerate(unit_vectors(problem.lattice))]
    rng = range(-images, images + 1)
    gap = np.inf
    for i in rng:
        for j in rng:
            s = i * vecs[0] + j * vecs[1]
            if (i, j) == (0, 0) or any(np.allclose(s, t) or np.allclose(s, -t) for t in touching):
                continue
            pts = arc + s
            d = _distance_to_polyline(outline, pts)
            inside = np.abs(_winding(outline, pts)) > 0.5
            gap = min(gap, float(np.min(np.where(inside, -d, d))))
    return gap


def contact_straightness(problem: PeriodicProblem, point: Point) -> float:
    """Largest distance of a contact's points from its chord (0 for straight contacts)."""
    sys = problem.system(point.volume, point.adhesion)
    worst = 0.0
    for p in problem.cluster.contacts:
        pts = sys.positions(point.z[: problem.size], p, (0.0, 0.0), point.spacing, np.linspace(0.0, 1.0, 101))
        chord = pts[-1] - pts[0]
        length = float(np.linalg.norm(chord))
        if length < 1e-12:
            continue
        normal = np.array([-chord[1], chord[0]]) / length
        worst = max(worst, float(np.max(np.abs((pts - pts[0]) @ normal))))
    return worst


def full_residual(problem: PeriodicProblem, point: Point) -> float:
    """max |(grad L, F, g)| -- the KKT residual with the force equation F = dE/dR = 0 appended."""
    return float(max(np.max(np.abs(problem.residual(point))), abs(problem.force_per_cell(point) * problem.cells)))


def describe(problem: PeriodicProblem, point: Point, keep_point: bool = True) -> LatticeState:
    spec = spectrum_at(problem, point, 4)
    free = spacing_free_eigenvalues(problem, point, 2)
    return LatticeState(
        lattice=problem.lattice.name,
        volume=point.volume,
        adhesion=point.adhesion,
        order=problem.order,
        spacing=point.spacing,
        energy=problem.energy_per_cell(point),
        force=problem.force_per_cell(point),
        pressure_difference=float(np.mean(problem.pressure_differences(point))),
        kkt_residual=full_residual(problem, point),
        area_residual=float(np.max(np.abs(problem.areas(point) - math.pi * point.volume))),
        index=spec.index,
        lowest_eigenvalue=float(spec.eigenvalues[0]),
        lowest_eigenvalue_free_spacing=float(free[0]),
        contact_lengths=tuple(float(b) for b in problem.contact_lengths(point)),
        contact_straightness=contact_straightness(problem, point),
        overlap_depth=overlap_depth(problem, point),
        neighbour_gap=neighbour_gap(problem, point),
        tilts=tuple(float(t) for t in problem.contact_tilts(point)),
        point=point if keep_point else None,
    )


def _stabilise(problem: PeriodicProblem, point: Point, eps: float = 0.05, rounds: int = 4) -> Point:
    """Kick along the unstable mode (fixed R, or with R free) and descend until the state is stable with R free."""
    for _ in range(rounds):
        spec = spectrum_at(problem, point, 4)
        if spec.index == 0 and spacing_free_eigenvalues(problem, point, 1)[0] > 0:
            return point
        direction = spec.directions[:, 0] if spec.index > 0 else None
        if direction is None:  # unstable only in R: the descent with R free moves R
            point = descend(problem, Point(point.z, point.spacing * (1 + 1e-3), point.volume, point.adhesion), free_spacing=True)
            continue
        candidates = []
        for sign in (1.0, -1.0):
            try:
                candidates.append(descend(problem, point, sign * direction, eps, free_spacing=True))
            except SolverError:
                continue
        if not candidates:
            raise SolverError("both kicks along the unstable mode failed")
        point = min(candidates, key=problem.energy_per_cell)
    raise SolverError("no stable state reached by kicks along the unstable modes")


def _explore(problem: PeriodicProblem, point: Point, modes: int = 3, eps: float = 0.2) -> Point:
    """Kicks of size ``eps`` along the softest modes and descent: keep the lowest stable minimum found."""
    best, e_best = point, problem.energy_per_cell(point)
    spec = spectrum_at(problem, point, modes)
    for k in range(modes):
        for s in (1.0, -1.0):
            try:
                cand = _stabilise(problem, descend(problem, point, s * spec.directions[:, k], eps, free_spacing=True))
            except SolverError:
                continue
            e = problem.energy_per_cell(cand)
            if e < e_best - 1e-9:
                best, e_best = cand, e
    return best


@one_thread
def square_optimum(volume: float, adhesion: float = 4.0, *, order: int = 16, start: Point | None = None, explore: bool = True) -> LatticeState:
    """The stable square-lattice (rhombus) state of least energy over R at fixed v."""
    problem = PeriodicProblem("square", 1, order=order)
    d4 = d4_state(problem, volume, adhesion)  # also fixes windings and gauge
    if start is not None:
        point = descend(problem, Point(start.z, start.spacing, volume, adhesion), free_spacing=True)
    else:
        spec = spectrum_at(problem, d4, 4)
        try:
            point = descend(problem, d4, spec.directions[:, 0], 0.05, free_spacing=True) if spec.index else descend(problem, d4, free_spacing=True)
        except SolverError:
            point = descend(problem, d4, spec.directions[:, 0], 0.02, free_spacing=True, max_iter=1500)
    point = _stabilise(problem, point)
    return describe(problem, _explore(problem, point) if explore else point)


@one_thread
def hexagonal_optima(volumes, adhesion: float = 4.0, *, order: int = 16, explore: bool = True, step: float = 0.01) -> tuple[dict[float, LatticeState], dict[float, str]]:
    """The stable hexagonal-lattice state of least energy over R at each v, walked in v from the dp = 0 cell."""
    problem = PeriodicProblem("hexagonal", 1, order=order)
    start = problem.start_from_dp_zero(HEX_START_SPACING, adhesion)
    point = _stabilise(problem, descend(problem, start, free_spacing=True))
    out: dict[float, LatticeState] = {}
    failures: dict[float, str] = {}
    targets = sorted(volumes, key=lambda v: abs(v - start.volume))
    above = sorted(v for v in targets if v >= start.volume)
    below = sorted((v for v in targets if v < start.volume), reverse=True)
    for group in (below, above):
        current = point
        for v in group:
            try:
                current = walk_in_volume(problem, current, v, step)
            except SolverError as err:
                failures[v] = f"walk in v stopped near v = {current.volume:.4f}: {err}"
                for rest in group[group.index(v) + 1 :]:
                    failures[rest] = f"not reached (the walk in v stopped near v = {current.volume:.4f})"
                break
            best = _explore(problem, current) if explore else current
            out[v] = describe(problem, best)
            if VERBOSE:
                d = out[v]
                print(f"hex v = {v}: R = {d.spacing:.6f}, E = {d.energy:.6f}, contacts {np.round(d.contact_lengths, 4)}, overlap {d.overlap_depth:.2e}")
            current = best
    return out, failures


def walk_in_volume(problem: PeriodicProblem, point: Point, volume: float, step: float = 0.01, min_step: float = 1e-4) -> Point:
    """From ``point`` to ``volume`` by steps in v (halved on failure), each a descent with R free, kept stable."""
    current, h = point, step
    while abs(current.volume - volume) > 1e-14:
        vi = volume if abs(volume - current.volume) <= h else current.volume + math.copysign(h, volume - current.volume)
        try:
            current = _stabilise(problem, descend(problem, Point(current.z, current.spacing, float(vi), current.adhesion), free_spacing=True))
            h = min(step, 1.5 * h)
        except SolverError as err:
            h *= 0.5
            if VERBOSE:
                print(f"walk: v = {current.volume:.5f} -> {vi:.5f} failed ({err}); step {h:g}")
            if h < min_step:
                raise
    return current


def crossing(volumes, de) -> float:
    """v where ``de(v)`` (hexagonal minus square energy) changes sign, by linear interpolation (nan if none)."""
    vs, ds = np.asarray(volumes, float), np.asarray(de, float)
    for i in range(len(vs) - 1):
        if np.isfinite(ds[i]) and np.isfinite(ds[i + 1]) and ds[i] * ds[i + 1] <= 0 and ds[i] != ds[i + 1]:
            return float(vs[i] - ds[i] * (vs[i + 1] - vs[i]) / (ds[i + 1] - ds[i]))
    return float("nan")


def hexagonal_optimum(volume: float, adhesion: float = 4.0, *, order: int = 16, explore: bool = True) -> LatticeState:
    states, failures = hexagonal_optima([volume], adhesion, order=order, explore=explore)
    if volume not in states:
        raise SolverError(f"no stable hexagonal state at v = {volume}: {failures.get(volume, '')}")
    return states[volume]


def regula_falsi(f, lo: float, hi: float, f_lo: float, f_hi: float, tol: float = 1e-7, max_iter: int = 30) -> float:
    """Root of ``f`` in [lo, hi] with ``f_lo f_hi < 0`` (Illinois variant of the false position)."""
    side = 0
    x = lo
    for _ in range(max_iter):
        x = hi - f_hi * (hi - lo) / (f_hi - f_lo)
        fx = f(x)
        if fx * f_hi > 0:
            hi, f_hi = x, fx
            if side == 1:
                f_lo *= 0.5
            side = 1
        else:
            lo, f_lo = x, fx
            if side == -1:
                f_hi *= 0.5
            side = -1
        if abs(hi - lo) < tol or fx == 0:
            break
    return float(x)


@dataclass
class SquareHexComparison:
    adhesion: float
    order: int
    square: dict  # v -> LatticeState (or None)
    hexagonal: dict
    failures: dict  # (lattice, v) -> message
    crossing: float  # v where E_hex = E_square (nan if none)
    crossing_states: tuple | None  # (square, hexagonal) at the crossing
    touching: float  # v where the square state's diagonal neighbours touch (gap = 0; nan if not bracketed)
    touching_state: LatticeState | None


def _square_or_none(v, adhesion, order, failures):
    try:
        return square_optimum(v, adhesion, order=order)
    except SolverError as err:
        failures[("square", v)] = str(err)
        return None


@one_thread
def compare_square_hexagonal(volumes, adhesion: float = 4.0, *, order: int = 16, refine: bool = True) -> SquareHexComparison:
    """Both lattices' least-energy stable states over R at each v, the energy crossing and the touching volume."""
    failures: dict = {}
    square = {v: _square_or_none(v, adhesion, order, failures) for v in volumes}
    hexagonal, hex_fail = hexagonal_optima(volumes, adhesion, order=order)
    failures.update({("hexagonal", v): m for v, m in hex_fail.items()})
    vs = sorted(volumes)
    de = [hexagonal[v].energy - square[v].energy if square.get(v) and v in hexagonal else np.nan for v in vs]
    v_cross, cross_states = crossing(vs, de), None
    if refine and np.isfinite(v_cross):
        i = max(k for k in range(len(vs) - 1) if vs[k] <= v_cross)
        cache = {}

        def diff(v):
            cache[v] = (square_optimum(v, adhesion, order=order), hexagonal_optimum(v, adhesion, order=order))
            return cache[v][1].energy - cache[v][0].energy

        v_cross = regula_falsi(diff, vs[i], vs[i + 1], de[i], de[i + 1], tol=1e-6)
        cross_states = cache.get(v_cross) or (square_optimum(v_cross, adhesion, order=order), hexagonal_optimum(v_cross, adhesion, order=order))
    gaps = [square[v].neighbour_gap if square.get(v) else np.nan for v in vs]
    v_touch, touch_state = crossing(vs, gaps), None
    if refine and np.isfinite(v_touch):
        i = max(k for k in range(len(vs) - 1) if vs[k] <= v_touch)
        cache = {}

        def gap(v):
            cache[v] = square_optimum(v, adhesion, order=order)
            return cache[v].neighbour_gap

        v_touch = regula_falsi(gap, vs[i], vs[i + 1], gaps[i], gaps[i + 1], tol=1e-6)
        touch_state = cache.get(v_touch) or square_optimum(v_touch, adhesion, order=order)
    return SquareHexComparison(adhesion, order, square, hexagonal, failures, v_cross, cross_states, v_touch, touch_state)


def lowest_physical(square: LatticeState | None, hexagonal: LatticeState | None) -> str:
    """Label of the stable, non-overlapping state of least energy: 'square: rhombus', 'hexagonal: D6', ... or 'none'."""
    cands = [s for s in (square, hexagonal) if s is not None and s.physical]
    if not cands:
        return "none"
    best = min(cands, key=lambda s: s.energy)
    return f"{best.lattice}: {best.shape}"


@one_thread
def square_phase_map(volumes=(0.86, 0.9, 0.94, 0.98), adhesions=(3.0, 4.0, 6.0, 8.0), *, order: int = 12) -> list[dict]:
    """At each (v, omega): the square lattice's stable optimum (rhombus or D4), the hexagonal one, and the lowest physical."""
    rows = []
    for omega in adhesions:
        failures: dict = {}
        hexagonal, hex_fail = hexagonal_optima(volumes, omega, order=order)
        for v in volumes:
            sq = _square_or_none(v, omega, order, failures)
            hx = hexagonal.get(v)
            rows.append({"omega": omega, "v": v, "square": sq, "hexagonal": hx, "lowest": lowest_physical(sq, hx),
                         "square_failure": failures.get(("square", v), ""), "hexagonal_failure": hex_fail.get(v, "")})
    return rows


__all__ = ["LatticeState", "SquareHexComparison", "compare_square_hexagonal", "hexagonal_optimum", "lowest_physical", "square_phase_map", "crossing", "describe", "hexagonal_optima", "overlap_depth", "square_optimum"]
