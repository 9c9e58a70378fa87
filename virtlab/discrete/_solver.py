"""The discrete-curve solver of the periodic protocols, on the equilibrium engine of this package.

For a lattice scene (chain, square, hexagonal; optionally a fixed area) it finds

* a starting state: the exact dp = 0 cell (analytic, or a rounded polygon) at a spacing in tension, its
  area moved to ``pi v`` by continuation in ``volume`` (:func:`._continuation.continuation`), made stable
  by a descent along its unstable modes when it is a saddle;
* the **reference** (unloaded) state: the stable force-free state of least energy, from the roots of
  ``F = dE/dR`` along the stable path (:func:`._follow.follow`) between the feasibility edge and failure;
  with ``dp = 0`` the analytic R0, refined;
* the **failure** (pull-off) state: where a contact's length reaches zero, loading up from the reference;
* the states along a load schedule, following what a real sample would do (``branch="stable"``: switch or
  jump where the followed state stops being a minimum) or the symmetric branch (``branch="symmetric"``).

Force ``F = dE/dR`` by the envelope theorem, stiffness ``d^2E/dR^2`` from the KKT sensitivity, stability
from the inertia of the KKT matrix (the index, counted in full), the smallest constrained eigenvalue from
the constrained spectrum.  Per cell, kappa = 1, perimeter 2 pi; ``Omega = E + gamma L + dp A``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np

from .. import analytic
from ..errors import SolverError
from ..roots import bracketed_newton
from ..scene import Scene
from ..solvers import STRAIN_TOLERANCE, CellStates, LoadEvent, LoadTest, Reference, Shape, check_schedule, pick_shapes
from ._continuation import ContinuationOptions, StopReason, continuation
from ._follow import Path, Transition, follow, stabilised
from ._initial import rounded_polygon_area
from ._lattices import lattice_start, with_area
from ._problem import State
from ._threads import one_thread

OPTIONS = ContinuationOptions(step=0.01, max_step=0.25, max_points=600, max_pressure=1e5)


def feasibility_limit(scene: Scene) -> float:
    """dp = 0: the analytic compressed limit.  With an area: where ``v = v_max(R)`` (the rounded polygon)."""
    base = analytic.compressed_limit(scene.lattice)
    v = scene.reduced_volume
    if v is None:
        return base
    lat = scene.lattice

    def residual(r):
        r = np.atleast_1d(r)
        f = np.array([rounded_polygon_area(lat, float(x)) / math.pi - v for x in r])
        h = 1e-7
        df = np.array([(rounded_polygon_area(lat, float(x) + h) - rounded_polygon_area(lat, float(x) - h)) / (2 * h * math.pi) for x in r])
        return f, df

    lo = base + 1e-12
    if residual(lo)[0][0] >= 0:
        return base
    return float(bracketed_newton(residual, np.array([lo]), np.array([2.0]), tol=1e-15, what="feasibility edge")[0])


def feasibility_hint(scene: Scene, spacing: float) -> str:
    v_max = rounded_polygon_area(scene.lattice, spacing) / math.pi if spacing < 2.0 else 1.0
    return (
        f"between straight contacts a spacing R apart a curve of length 2 pi encloses at most pi v_max, "
        f"v_max = {v_max:.6g} here; at that edge the length and area constraints are degenerate "
        "and the pressure difference is undetermined"
    )


def _height(state: State) -> tuple[float, float]:
    """Extent H of cell 0 along the cluster's height direction (paper Eq. 29), and dH/dR along the branch.

    On each free arc the extreme of ``d . x(u)`` is where ``d . t(u) = 0`` (Newton on the interpolant); by
    the envelope theorem the derivative of the extreme value is that of ``d . x(u*)`` at fixed ``u*``.
    """
    pr = state.problem
    sys, lay, spec = pr.system, pr.layout, pr.system.spec
    x, L = state.x, state.lattice
    d = np.asarray(pr.cluster.height_direction, dtype=float)
    fine = np.linspace(0.0, 1.0, 4 * pr.order + 1)
    best = {+1: (-np.inf, None), -1: (-np.inf, None)}
    for t in pr.cluster.cells[0]:
        if pr.cluster.pieces[t.piece].kind != "free":
            continue
        vals = sys.positions(x, t.piece, t.shift, L, fine) @ d
        for sign in (+1, -1):
            i = int(np.argmax(sign * vals))
            if sign * vals[i] > best[sign][0]:
                best[sign] = (sign * vals[i], (t, fine[i]))
    grad = np.zeros(pr.size)
    total = 0.0
    dl = pr.geometry.derivative(state.parameters, "spacing") if "spacing" in pr.geometry.names else np.zeros((2, 2))
    explicit = 0.0
    for sign in (+1, -1):
        t, u = best[sign][1]
        p = t.piece
        th, il = lay.theta(p), lay.ell(p)
        c, s = np.cos(x[th]), np.sin(x[th])
        proj = d[0] * c + d[1] * s
        dproj = spec.differentiation @ proj
        for _ in range(30):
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
        piece = pr.cluster.pieces[p]
        shift = np.add(piece.start_shift, t.shift)
        point = sys.positions(x, p, t.shift, L, [u])[0]
        total += sign * float(point @ d)
        grad[th] += sign * x[il] * rows * (-s * d[0] + c * d[1])
        grad[il] += sign * float(rows @ proj)
        grad[lay.junction(piece.start)] += sign * d
        explicit += sign * float((dl @ shift) @ d)
    slope = float(grad @ state.sensitivity("spacing")) + explicit
    return total, slope


def _row(state: State, with_eigenvalue: bool) -> dict:
    """The reported per-cell quantities of one state (one row of CellStates)."""
    cells = state.problem.cell_count
    height, slope = _height(state)
    eig = None
    if with_eigenvalue:
        eig = state.spectrum(1).lowest
    return dict(
        spacing=state.parameters.value("spacing"),
        energy=state.energy / cells,
        force=state.force("spacing") / cells,
        stiffness=state.stiffness("spacing") / cells,
        contact_length=float(np.min(state.contact_lengths)),
        height=height,
        height_slope=slope,
        line_tension=float(np.mean(state.line_tensions)),
        pressure_difference=float(np.mean(state.pressure_differences)),
        min_eigenvalue=eig,
        index=state.index,
    )


def _failure_row(last: State, r_fail: float) -> dict:
    """The failure point (B = 0) by a second-order Taylor step from the last regular state (error O(dR^3))."""
    row = _row(last, False)
    dr = r_fail - row["spacing"]
    row.update(
        spacing=r_fail,
        energy=row["energy"] + row["force"] * dr + 0.5 * row["stiffness"] * dr * dr,
        force=row["force"] + row["stiffness"] * dr,
        height=row["height"] + row["height_slope"] * dr,
        contact_length=0.0,
        min_eigenvalue=None,
        index=-1,  # at B = 0 the constrained Hessian is degenerate: no stability verdict
    )
    return row


def _table(rows: list[dict]) -> CellStates:
    def col(name):
        return np.array([r[name] for r in rows], dtype=float)

    eig = [r["min_eigenvalue"] for r in rows]
    return CellStates(
        spacing=col("spacing"), energy=col("energy"), force=col("force"), stiffness=col("stiffness"),
        contact_length=col("contact_length"), height=col("height"), height_slope=col("height_slope"),
        line_tension=col("line_tension"), pressure_difference=col("pressure_difference"),
        min_eigenvalue=None if any(e is None for e in eig) else np.array(eig, dtype=float),
        index=np.array([r["index"] for r in rows], dtype=int),
    )


def _event(tr: Transition, cells: int) -> LoadEvent:
    what = {
        ("bifurcation", "switched"): "the state loses stability at a bifurcation and moves continuously onto the stable branch born there",
        ("bifurcation", "jumped"): "the state loses stability at a bifurcation with no stable branch nearby: it jumps to a distant stable state",
        ("fold", "switched"): "the followed branch turns back where it meets another branch (a pitchfork seen from the bifurcated branch): the state continues on that branch",
        ("fold", "jumped"): "the followed branch ends at a fold: the state jumps to the stable state beyond it",
        ("bifurcation", "followed"): "branch: symmetric: the followed branch changes stability here and is kept",
        ("fold", "followed"): "branch: symmetric: the followed branch turns back here",
        ("contact_vanishes", "stopped"): "a contact's length reaches zero: the cells separate (pull-off)",
        ("free_arc_vanishes", "stopped"): "a free arc's length reaches zero: the cell touches itself or a neighbour",
        ("feasibility_edge", "stopped"): "the feasibility edge: no curve of this length encloses the area here",
        ("unstable_start", "descended"): "the starting state was a saddle: it was descended to the stable state",
    }.get((tr.kind, tr.action), tr.action)
    if tr.crossing > 1:
        what += f" ({tr.crossing} eigenvalues cross zero together)"
    return LoadEvent(tr.kind, tr.action, tr.parameter, tr.energy_before / cells, None if tr.energy_after is None else tr.energy_after / cells,
                     tr.index_before, tr.index_after, tr.crossing, what, tr.parameter_after,
                     None if tr.released is None else tr.released / cells)


@dataclass(frozen=True, eq=False)
class _Scenario:
    """What is computed once per scene and resolution: the reference and failure states and their paths."""

    reference: State
    reference_info: Reference
    failure_spacing: float
    failure_last: State  # the last regular state before B = 0
    edge: float  # where the stable path ends in compression
    events_below: tuple[Transition, ...]


class DiscreteSolver:
    """Cells as closed elastic curves made of spectral pieces (docs/discrete_solver.md), on the engine.

    Parameters
    ----------
    nodes_per_piece : int or None
        Lobatto points per piece (N + 1).  ``None``: the smallest resolution meeting ``tolerance`` at the
        scene (:func:`choose_resolution`).
    tolerance : float
        Newton stops when the max-norm of the KKT residual is below this.
    cells_per_period : int
        Cells in one period (chain only for > 1): stability is judged against perturbations of the period.
    initial_shape : ``"analytic"`` (exact dp = 0 cell) or ``"rounded"`` (straight contacts, circular arcs)
    stability : also report the smallest constrained eigenvalue of every state (the index is always given)
    branch : ``"stable"`` (what a real sample does: switch or jump where a state stops being a minimum) or
        ``"symmetric"`` (the branch of the symmetric start, through its bifurcations; the index says which
        states are unstable)
    """

    name = "discrete"

    def __init__(self, nodes_per_piece: int | None = None, tolerance: float = 1e-10, *, cells_per_period: int = 1,
                 initial_shape: str = "analytic", stability: bool = True, branch: str = "stable", **options):
        if options:
            raise TypeError(f"unknown discrete solver options: {', '.join(sorted(options))}")
        if nodes_per_piece is not None and (isinstance(nodes_per_piece, bool) or not isinstance(nodes_per_piece, (int, np.integer)) or not 3 <= nodes_per_piece <= 129):
            raise ValueError(f"nodes_per_piece must be a whole number from 3 to 129 (or omitted), got {nodes_per_piece!r}")
        if isinstance(tolerance, bool) or not isinstance(tolerance, (int, float)) or not (1e-14 <= tolerance < 1e-2):
            raise ValueError(f"tolerance must be a number in [1e-14, 1e-2), got {tolerance!r}")
        if isinstance(cells_per_period, bool) or not isinstance(cells_per_period, (int, np.integer)) or not 1 <= cells_per_period <= 8:
            raise ValueError(f"cells_per_period must be a whole number from 1 to 8, got {cells_per_period!r}")
        if not isinstance(stability, bool):
            raise ValueError(f"stability must be true or false, got {stability!r}")
        if initial_shape not in ("analytic", "rounded"):
            raise ValueError("initial_shape must be 'analytic' or 'rounded'")
        if branch not in ("stable", "symmetric"):
            raise ValueError("branch must be 'stable' (follow what a real sample does) or 'symmetric' (keep the symmetric branch)")
        self.nodes_per_piece = None if nodes_per_piece is None else int(nodes_per_piece)
        self.tolerance = float(tolerance)
        self.cells_per_period = int(cells_per_period)
        self.initial_shape = initial_shape
        self.stability = bool(stability)
        self.branch = branch
        self._scenarios: dict = {}

    # -- set-up ------------------------------------------------------------------------------------
    def _order(self, scene: Scene) -> int:
        if scene.lattice.name != "chain" and self.cells_per_period != 1:
            raise ValueError("several cells per period are implemented for the chain only")
        nodes = self.nodes_per_piece or choose_resolution(scene, max(self.tolerance, 1e-12))
        return nodes - 1

    def _options(self) -> ContinuationOptions:
        return replace(OPTIONS, tol=self.tolerance)

    def _start(self, scene: Scene, order: int) -> State:
        """A converged state of the scene in tension (with its area), stable when ``branch="stable"``."""
        lat, w = scene.lattice, scene.adhesion
        r0 = float(analytic.equilibrium(lat, w).spacing[0])
        r_fail = float(analytic.failure(lat, w).spacing[0])
        r_min = analytic.compressed_limit(lat)
        if scene.reduced_volume is None:
            r_start = r0
        else:
            # at R0 and in compression the dp = 0 cell is (close to) the rounded polygon, the largest area that
            # fits: the constraints are nearly degenerate there.  Change the area at a spacing in tension.
            edge = feasibility_limit(scene)
            r_start = edge + 0.3 * (min(r_fail, 2.0) - edge)
        r_top = r_fail if self.initial_shape == "analytic" else min(r_fail, 2.0)
        r_start = min(max(r_start, r_min + 1e-3 * (r_top - r_min)), r_top * (1 - 1e-3))
        state = lattice_start(lat, w, r_start, order, cells_per_period=self.cells_per_period, initial_shape=self.initial_shape, tol=self.tolerance)
        if scene.reduced_volume is not None:
            state = with_area(state)
            v0 = state.parameters.volume
            v = scene.reduced_volume
            if self.branch == "symmetric":
                # the homotopy in v at fixed R along the symmetric branch: its bifurcations are not located (not reported)
                opts = replace(self._options(), targets=(v,), max_pressure=None, detect_bifurcation=False, max_step=0.2)
                br = continuation(state.problem, state, "volume", opts, direction=1.0 if v > v0 else -1.0)
                reached, where, last = br.stop.reason is StopReason.REACHED, br.stop, br.last.state
            else:
                # the area is changed as a sample would take it: keeping the state stable (the dp = 0 cell is a minimum)
                path = follow(state, "volume", (v,), options=replace(self._options(), max_pressure=None, max_step=0.2))
                reached, where = path.stop.reason is StopReason.REACHED, path.stop
                last = path.targets[-1].state if reached else (path.points[-1].state if path.points else state)
            if not reached:
                raise SolverError(
                    f"area pi v = {math.pi * v:.6g} not reached at R = {r_start:.6g} (the continuation in v "
                    f"{where.reason.value} at v = {where.parameter:.6g}: {where.message})", state=last)
            state = last
        return state

    def _scenario(self, scene: Scene) -> _Scenario:
        order = self._order(scene)
        key = (scene, order)
        if key not in self._scenarios:
            self._scenarios[key] = self._build(scene, order)
        return self._scenarios[key]

    @one_thread
    def _build(self, scene: Scene, order: int) -> _Scenario:
        start = self._start(scene, order)
        opts = self._options()
        edge = feasibility_limit(scene)
        reference = None
        if scene.reduced_volume is None:
            reference = self._refine_dp0(start)
            if self.branch == "stable" and reference.index > 0:
                reference = None  # the symmetric cell is a saddle at R0: search the stable path
        origin = reference or (stabilised(start) if self.branch == "stable" else start)
        if reference is None:
            below = follow(origin, "spacing", (), branch=self.branch, direction=-1.0, options=replace(opts, bounds=(edge, math.inf)))
        else:  # dp = 0: only the neighbourhood of R0 matters below it (a modulus needs the branch smooth there)
            r0 = reference.parameters.spacing
            below = follow(origin, "spacing", (max(r0 * (1 - 2 * STRAIN_TOLERANCE), edge + 0.5 * (r0 - edge)),), branch=self.branch, options=opts)
        above = follow(origin, "spacing", (), branch=self.branch, direction=1.0, options=opts)
        if reference is None:
            reference = self._force_free(scene, [below, above])
        vanish = [t for t in above.transitions if t.kind == "contact_vanishes"]
        if not vanish:
            raise SolverError(f"no pull-off found loading up from R = {origin.parameters.spacing:.10g}: {above.stop.message}", state=origin)
        r_fail, last = vanish[0].parameter, vanish[0].before
        low_end = below.points[-1].parameter if below.points else reference.parameters.spacing
        if below.stop.reason is StopReason.REACHED and scene.reduced_volume is None:
            low_end = edge  # the dp = 0 branch was only followed near R0; the model ends at the compressed limit
        transitions = [t for t in below.transitions + above.transitions if t.kind in ("bifurcation", "fold")]
        info = self._reference_info(reference, transitions, low_end, r_fail)
        return _Scenario(reference, info, r_fail, last, max(low_end, edge) if scene.reduced_volume is not None else edge, ())

    def _refine_dp0(self, start: State) -> State:
        """Newton on R for F = dE/dR = 0 from the analytic R0 (the branch's own sensitivity as F')."""
        state = start
        cells = state.problem.cell_count
        for _ in range(20):
            f = state.force("spacing") / cells
            k = state.stiffness("spacing") / cells
            if k <= 0:
                break
            dr = -f / k
            if abs(dr) <= 1e-14 * max(1.0, state.parameters.spacing):
                return state
            state = self._land(state, state.parameters.spacing + max(min(dr, 0.05), -0.05))
        return state

    def _land(self, state: State, spacing: float) -> State:
        """The state at ``spacing`` on the followed path from ``state``.

        A small move is a tangent predictor and Newton (kept if it stays on the branch: same index, small
        correction); otherwise the path is followed.
        """
        if abs(spacing - state.parameters.spacing) <= 1e-15 * max(1.0, spacing):
            return state
        dr = spacing - state.parameters.spacing
        if abs(dr) <= 1e-3 * max(1.0, spacing):
            try:
                z = state.z + dr * state.sensitivity("spacing")
                got = state.problem.solve(z, state.parameters.with_value("spacing", spacing), tol=self.tolerance, max_iter=12)
                if got.index == state.index and float(np.max(np.abs(got.x - z[: state.problem.n_x]))) < 1e-2:
                    return got
            except SolverError:
                pass
        path = follow(state, "spacing", (spacing,), branch=self.branch, options=self._options())
        if path.stop.reason is not StopReason.REACHED or not path.targets:
            raise SolverError(f"no state at R = {spacing:.10g} along the followed path: {path.stop.message}", state=state)
        return path.targets[-1].state

    def _force_free(self, scene: Scene, paths: list[Path]) -> State:
        """The stable force-free state of least energy: the roots of F along the paths, refined."""
        cells = paths[0].points[0].state.problem.cell_count
        candidates: list[State] = []
        for path in paths:
            for a, b in zip(path.points, path.points[1:]):
                fa, fb = a.state.force("spacing"), b.state.force("spacing")
                if fa * fb > 0 or fa == fb:
                    continue
                lo, hi = (a, b) if a.parameter < b.parameter else (b, a)
                if self.branch == "stable" and lo.state.force("spacing") > 0:
                    continue  # F decreasing through zero: an energy maximum in R
                candidates.append(self._root(lo.state, hi.state))
        if not candidates:
            lowest = min((bp for path in paths for bp in path.points), key=lambda bp: bp.parameter)
            if scene.reduced_volume is not None and lowest.state.force("spacing") > 0 and (self.branch == "symmetric" or lowest.index == 0):
                # E rises with R everywhere: unloaded, the sample contracts onto its feasibility edge (a hard wall)
                return lowest.state
            raise SolverError(
                f"no force-free spacing on the {scene.lattice.name} lattice at omega = {scene.adhesion:g}, v = {scene.reduced_volume}: "
                "F = dE/dR keeps one sign along the followed path between the feasibility edge and failure")
        stable = [s for s in candidates if s.index == 0 and s.stiffness("spacing") > 0]
        pool = stable if (stable or self.branch == "stable") else candidates
        if not pool:
            raise SolverError(f"the force-free states at omega = {scene.adhesion:g} are all unstable", state=candidates[0])
        return min(pool, key=lambda s: s.energy)

    def _root(self, lo: State, hi: State) -> State:
        """F(R) = 0 between two states of opposite force (:func:`force_free_between`, bracketed Newton as fallback)."""
        try:
            return force_free_between(lo, hi, tol=self.tolerance, same_branch=self.branch == "stable")
        except SolverError:
            return self._bracketed_root(lo, hi)

    def _bracketed_root(self, lo: State, hi: State) -> State:
        """F(R) = 0 between two states of opposite force: a bracketed Newton on R (roots.bracketed_newton)."""
        cache = {lo.parameters.spacing: lo, hi.parameters.spacing: hi}
        cells = lo.problem.cell_count

        def nearest(r):
            return min(cache.values(), key=lambda s: abs(s.parameters.spacing - r))

        def residual(r):
            out, der = [], []
            for ri in np.atleast_1d(r):
                ri = float(ri)
                st = cache.get(ri) or self._land(nearest(ri), ri)
                cache[ri] = st
                out.append(st.force("spacing") / cells)
                der.append(st.stiffness("spacing") / cells)
            return np.array(out), np.array(der)

        r = float(bracketed_newton(residual, np.array([lo.parameters.spacing]), np.array([hi.parameters.spacing]), tol=1e-14,
                                   max_iter=80, what="force-free spacing", residual_tol=1e-10 * max(1.0, abs(lo.stiffness("spacing")) / cells) * 1e-3)[0])
        return cache.get(r) or self._land(nearest(r), r)

    def _reference_info(self, ref: State, transitions: list[Transition], low_end: float, r_fail: float) -> Reference:
        cells = ref.problem.cell_count
        r0 = ref.parameters.spacing
        height, slope = _height(ref)
        # kinks of E(R) on the followed path: every switch, jump or fold; on a kept (symmetric) branch only folds
        kinks = [t.parameter for t in transitions if t.action != "followed" or t.kind == "fold"]
        lo = max([r for r in kinks if r < r0] + [low_end])
        hi = min([r for r in kinks if r > r0] + [r_fail])
        changes = [t.parameter for t in transitions]
        stable_lo = max([r for r in changes if r < r0] + [low_end])
        stable_hi = min([r for r in changes if r > r0] + [r_fail])
        defined = ref.index == 0 and (r0 - lo) >= STRAIN_TOLERANCE * r0 and (hi - r0) >= STRAIN_TOLERANCE * r0
        k_minus = k_plus = None
        note = ""
        if not defined:
            f0 = ref.force("spacing") / cells
            step = STRAIN_TOLERANCE * r0
            try:
                k_plus = (self._land(ref, r0 + step).force("spacing") / cells - f0) / step
            except SolverError:
                k_plus = None
            if r0 - step > low_end:
                try:
                    k_minus = (f0 - self._land(ref, r0 - step).force("spacing") / cells) / step
                except SolverError:
                    k_minus = None
            reasons = []
            if abs(ref.force("spacing")) > 1e-6 * max(1.0, abs(ref.stiffness("spacing"))):
                reasons.append(f"no force-free state: F = dE/dR > 0 from the feasibility edge to failure, so the unloaded sample sits on the "
                               f"edge (R0 here is the stable state nearest to it, F = {ref.force('spacing') / cells:.4g})")
            if ref.index != 0:
                reasons.append(f"the force-free state is unstable (index {ref.index})")
            if (r0 - lo) < STRAIN_TOLERANCE * r0:
                kind = "the edge of the admissible spacings" if lo == low_end else "a kink (a transition between branches)"
                reasons.append(f"{kind} lies {(r0 - lo) / r0:.2e} below R0 in strain")
            if (hi - r0) < STRAIN_TOLERANCE * r0:
                reasons.append(("pull-off" if hi == r_fail else "a kink (a transition between branches)") + f" lies {(hi - r0) / r0:.2e} above R0 in strain")
            note = ("no two-sided modulus: " + "; ".join(reasons) + f" (tolerance {STRAIN_TOLERANCE:g}); the one-sided stiffnesses are "
                    f"secants over a strain of {STRAIN_TOLERANCE:g}" + ("" if k_minus is not None else ", none in compression (the edge is closer)"))
        return Reference(r0, ref.energy / cells, height, ref.stiffness("spacing") / cells, slope, ref.index, (lo, hi),
                         (stable_lo, stable_hi) if ref.index == 0 else (r0, r0), defined, k_minus, k_plus, note)

    # -- the load test ----------------------------------------------------------------------------
    @one_thread
    def load_test(self, scene: Scene, schedule, shapes: int = 0) -> LoadTest:
        sc = self._scenario(scene)
        r0, r_fail = sc.reference.parameters.spacing, sc.failure_spacing
        spacings, cut = schedule.spacings(r0, r_fail)
        check_schedule(schedule, spacings, cut, r0, r_fail, sc.edge, scene)
        reaches = bool(np.isclose(spacings[-1], r_fail, rtol=1e-14, atol=0.0))
        regular = spacings[:-1] if reaches else spacings
        states, transitions = self._along(sc, regular)
        rows = [_row(s, self.stability) for s in states]
        last_r = r_fail
        if reaches:
            # on from the last load to pull-off along the same path: the transitions in between, and the failure
            # state of this loading history (not of another path)
            last_state, last_r = sc.failure_last, r_fail
            if states:
                tail = follow(states[-1], "spacing", (), branch=self.branch, direction=1.0, options=self._options())
                transitions += [t for t in tail.transitions if t.kind in ("bifurcation", "fold")]
                gone = [t for t in tail.transitions if t.kind == "contact_vanishes"]
                if gone:
                    last_state, last_r = gone[0].before, gone[0].parameter
            rows.append(_failure_row(last_state, last_r))
        table = _table(rows)
        cells = sc.reference.problem.cell_count
        events = tuple(_event(t, cells) for t in transitions)
        if reaches:
            last_index = rows[-2]["index"] if len(rows) > 1 else sc.reference.index
            events += (LoadEvent("contact_vanishes", "stopped", last_r, rows[-1]["energy"], None, last_index, -1, 0,
                                 "a contact's length reaches zero: the cells separate (pull-off)"),)
        picked = []
        by_row = {i: s for i, s in enumerate(states)}
        for r, label, row in pick_shapes(spacings, r0, r_fail, reaches, shapes, scene.lattice.name):
            st = sc.reference if row is None else by_row.get(row, sc.failure_last)
            pts = st.outline(0, 64)
            stable = None if (reaches and row == len(spacings) - 1) else bool(st.index == 0)
            picked.append(Shape(label, r, pts - _centroid(pts), stable))
        how = ("the index of every state (unstable directions of the constrained Hessian on the whole period, "
               f"{self.cells_per_period} cell(s), counted in full from the inertia of the KKT matrix) at "
               f"{sc.reference.problem.order + 1} nodes per piece")
        return LoadTest(scene, sc.reference_info, _table([_failure_row(sc.failure_last, r_fail)]), table, cut, reaches, events,
                        tuple(picked), sc.edge, how, sc.reference.problem.order + 1, self.tolerance, self.branch)

    def _along(self, sc: _Scenario, spacings) -> tuple[list[State], list[Transition]]:
        """The states at ``spacings`` (in order) reached from the reference by the followed path.

        From the unloaded state to the first load, then through the loads in order (split into monotone runs).
        """
        out: list[State] = []
        transitions: list[Transition] = []
        state = sc.reference
        for run in _monotone_runs([float(r) for r in spacings]):
            if abs(run[0] - state.parameters.spacing) > 1e-15 * max(1.0, run[0]):
                approach = follow(state, "spacing", (run[0],), branch=self.branch, options=self._options())
                transitions += list(approach.transitions)
                if approach.stop.reason is not StopReason.REACHED:
                    raise SolverError(f"the followed path stops before R = {run[0]:.10g}: {approach.stop.message}", state=state)
                state = approach.targets[-1].state
            out.append(state)
            if len(run) > 1:
                path = follow(state, "spacing", run[1:], branch=self.branch, options=self._options())
                transitions += list(path.transitions)
                if path.stop.reason is not StopReason.REACHED:
                    last = path.points[-1].state if path.points else state
                    raise SolverError(f"the followed path stops at R = {path.stop.parameter:.10g} before the schedule ends: {path.stop.message}", state=last)
                got = [bp.state for bp in path.targets]
                out += got
                state = got[-1]
        return out, [t for t in transitions if t.kind != "contact_vanishes"]

    # -- the Solver interface -----------------------------------------------------------------------
    def relax_states(self, scene: Scene, spacings) -> list[State]:
        """The engine's states at each spacing in order, reached from the reference by the followed path."""
        r = np.atleast_1d(np.asarray(spacings, dtype=float))
        if not np.all(np.isfinite(r)):
            raise SolverError("non-finite spacing")
        sc = self._scenario(scene)
        if np.any(r > sc.failure_spacing * (1 + 1e-12)):
            raise SolverError(f"contact length reaches zero at R = {sc.failure_spacing:.10g} before R = {float(np.max(r)):.10g} (pull-off)")
        if np.any(r <= sc.edge):
            raise SolverError(f"spacing R = {float(np.min(r)):.6g} is at or below the compressed limit R = {sc.edge:.6g}: "
                              + (feasibility_hint(scene, float(np.min(r))) if scene.reduced_volume is not None else "no free arc is left"))
        states, _ = self._along(sc, r)
        return states

    @one_thread
    def relax(self, scene: Scene, spacings) -> CellStates:
        r = np.atleast_1d(np.asarray(spacings, dtype=float))
        sc = self._scenario(scene)
        at_fail = np.isclose(r, sc.failure_spacing, rtol=1e-9, atol=0.0)
        rows = [_row(s, self.stability) for s in self.relax_states(scene, r[~at_fail])]
        out, k = [], 0
        for flag in at_fail:
            if flag:
                out.append(_failure_row(sc.failure_last, sc.failure_spacing))
            else:
                out.append(rows[k])
                k += 1
        return _table(out)

    def equilibrium(self, scene: Scene) -> CellStates:
        sc = self._scenario(scene)
        return _table([_row(sc.reference, self.stability)])

    def reference(self, scene: Scene) -> Reference:
        return self._scenario(scene).reference_info

    def equilibrium_state(self, scene: Scene) -> State:
        return self._scenario(scene).reference

    def failure(self, scene: Scene) -> CellStates:
        sc = self._scenario(scene)
        return _table([_failure_row(sc.failure_last, sc.failure_spacing)])

    def compressed_limit(self, scene: Scene) -> float:
        return feasibility_limit(scene)

    def outline(self, scene: Scene, spacing: float, points_per_piece: int = 64) -> np.ndarray:
        """Closed outline (N, 2) of cell 0 at this spacing, centred on its area centroid."""
        state = self.relax_states(scene, [spacing])[0]
        pts = state.outline(0, points_per_piece)
        return pts - _centroid(pts)


def _monotone_runs(values: list[float]) -> list[list[float]]:
    runs: list[list[float]] = []
    for v in values:
        if runs and (len(runs[-1]) == 1 or np.sign(v - runs[-1][-1]) == np.sign(runs[-1][-1] - runs[-1][-2])) and v != runs[-1][-1]:
            runs[-1].append(v)
        else:
            runs.append([v])
    return runs


def _centroid(pts: np.ndarray) -> np.ndarray:
    from ._geometry import centroid

    return centroid(pts)


@one_thread
def force_free_between(lo: State, hi: State, parameter: str = "spacing", *, tol: float = 1e-10, same_branch: bool = True) -> State:
    """The state with ``dE/dp = 0`` between two states of opposite force on one branch.

    Newton on the KKT system with ``p`` an unknown (its equation is ``dE/dp = 0``), from the end of smaller
    |dE/dp|, then from the other: quadratic, and well-behaved next to a feasibility edge where the branch
    varies like sqrt(p - p_edge).  Kept if ``p`` stays in the bracket and (``same_branch``) the index at fixed
    ``p`` is the bracket end's.  Raises SolverError otherwise.
    """
    a, b = sorted((lo, hi), key=lambda s: s.parameters.value(parameter))
    free = a.problem.with_free((parameter,))
    for end in sorted((a, b), key=lambda s: abs(s.force(parameter))):
        try:
            got = free.solve(free.convert(end).z, end.parameters, tol=tol, max_iter=30)
        except SolverError:
            continue
        p = got.parameters.value(parameter)
        if a.parameters.value(parameter) <= p <= b.parameters.value(parameter):
            fixed = a.problem.solve(a.problem.convert(got).z, got.parameters, tol=tol)
            if fixed.index == end.index or not same_branch:
                return fixed
    raise SolverError(f"no state with dE/d{parameter} = 0 found between {a.parameters.value(parameter):.10g} and {b.parameters.value(parameter):.10g}")


@lru_cache(maxsize=64)
@one_thread
def choose_resolution(scene: Scene, tolerance: float = 1e-10, candidates: tuple[int, ...] = (9, 13, 17, 25, 33, 49, 65)) -> int:
    """The smallest nodes_per_piece whose energy and force agree with the next finer one to ``tolerance``.

    Compares each candidate with the next (about 1.5 N) at two spacings of the symmetric branch, one
    stretched and one compressed (at R0 itself the dp = 0 cell has circular arcs, which every N represents
    exactly).  With spectral convergence the finer one is far more accurate, so the difference estimates
    the error of the coarser.  Energies relative to ``max(|E|, 1)``.
    """
    lat = scene.lattice
    r0 = float(analytic.equilibrium(lat, scene.adhesion).spacing[0])
    r_fail = float(analytic.failure(lat, scene.adhesion).spacing[0])
    r_min = analytic.compressed_limit(lat)
    spacings = [r0 - 0.3 * (r0 - r_min), r0 + 0.6 * (r_fail - r0)]
    if scene.reduced_volume is not None:
        low = feasibility_limit(scene)
        top = max(r_fail, low + 0.1)
        spacings = [low + 0.3 * (top - low), low + 0.15 * (top - low)]
    previous = None
    for nodes in candidates:
        solver = DiscreteSolver(nodes, tolerance=min(1e-10, tolerance), stability=False, branch="symmetric")
        start = solver._start(scene, nodes - 1)
        got = []
        for r in spacings:
            path = follow(start, "spacing", (r,), branch="symmetric", options=solver._options())
            got.append(path.targets[-1].state if path.stop.reason is StopReason.REACHED else None)
        if any(s is None for s in got):
            previous = None
            continue
        values = [(s.energy_per_cell, s.force("spacing") / s.problem.cell_count) for s in got]
        if previous is not None:
            ok = all(abs(a[0] - b[0]) <= tolerance * max(1.0, abs(b[0])) and abs(a[1] - b[1]) <= tolerance * max(1.0, abs(b[1]))
                     for a, b in zip(previous[1], values))
            if ok:
                return previous[0]
        previous = (nodes, values)
    return candidates[-1]


@lru_cache(maxsize=128)
@one_thread
def symmetric_cell_stability(scene: Scene, low: float, high: float, nodes_per_piece: int = 13) -> tuple[tuple[float, float, int], ...]:
    """Where the symmetric dp = 0 lattice cell (the analytic cell) is stable: ``(R_lo, R_hi, index)`` intervals.

    The full-cell discrete model is continued along the symmetric branch from the analytic R0 down to
    ``low`` and up to ``high`` (or failure) without switching; each change of the index (counted in full) is
    located to 1e-9 in R.  Index 0 is stable; the analytic cell cannot see these symmetry-breaking modes.
    """
    if scene.reduced_volume is not None:
        raise ValueError("the symmetric-cell stability is defined for the dp = 0 cell (no area constraint)")
    lat, w = scene.lattice, scene.adhesion
    r0 = float(analytic.equilibrium(lat, w).spacing[0])
    start = lattice_start(lat, w, r0, nodes_per_piece - 1)
    opts = replace(OPTIONS, stop_at=frozenset({"contact_vanishes", "free_arc_vanishes"}), max_points=2000)
    cuts: list[tuple[float, int, int]] = []
    if low < r0:
        down = continuation(start.problem, start, "spacing", replace(opts, bounds=(low, math.inf)), direction=-1.0)
        cuts += [(e.parameter, e.index_after, e.index_before) for e in down.events if e.kind in ("bifurcation", "fold")]
    if high > r0:
        up = continuation(start.problem, start, "spacing", replace(opts, bounds=(-math.inf, high)), direction=1.0)
        cuts += [(e.parameter, e.index_before, e.index_after) for e in up.events if e.kind in ("bifurcation", "fold")]
    cuts.sort()
    intervals = []
    lo = low
    index = cuts[0][1] if cuts else start.index
    for where, below, above in cuts:
        intervals.append((lo, where, below))
        lo, index = where, above
    intervals.append((lo, high, index))
    return tuple((float(a), float(b), int(i)) for a, b, i in intervals)
