"""The discrete-curve solver: spectral pieces, Newton on the KKT system, continuation in the spacing.

See docs/discrete_solver.md for the formulation.  Per cell, kappa = 1, perimeter 2 pi.
Sign convention (paper Eq. 2): ``Omega = E + gamma L + dp A``; ``gamma = -dE*/dL0`` and
``dp = -dE*/dA0`` with ``A`` the enclosed area (counter-clockwise positive).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np
from scipy.optimize import brentq

from .. import analytic
from ..errors import SolverError
from ..scene import Scene
from ..solvers import CellStates
from ..types import FloatArray
from ._graph import Cluster, periodic_lattice
from ._initial import rounded_polygon_area, start_vector
from ._kkt import KKTSystem, Layout
from ._symmetric import UNIT_CLUSTER, UnitSystem
from ._threads import one_thread
from ._old_newton import Converged, constrained_min_eigenvalue, constraint_rank_margin, initial_multipliers, newton



@dataclass(frozen=True)
class DiscreteState:
    """One relaxed state of the discrete model (per-cell quantities, kappa = 1, L = 2 pi).

    Attributes
    ----------
    spacing, energy, force, stiffness : R, E, dE/dR (envelope theorem), d^2E/dR^2 (KKT sensitivity)
    contact_lengths : length of each contact piece (one per contact of the period)
    height, height_slope : extent of cell 0 along the cluster's height direction, and dH/dR
    line_tension, pressure_difference : gamma_c and dp_c per cell (Omega = E + gamma L + dp A)
    min_eigenvalue : smallest eigenvalue of the constrained Hessian (None if not computed)
    residual, iterations : max-norm of the KKT residual and Newton iterations used
    contact_straightness : largest distance of a contact node from its chord (paper Sec. IV.C check)
    outlines : node positions of each cell's closed outline, in the period's frame
    nodes_per_piece : N + 1 Lobatto points per piece
    unknowns, multipliers, tangent : x, lambda and dz/dR, for warm starts
    """

    spacing: float
    energy: float
    force: float
    stiffness: float
    contact_lengths: FloatArray
    height: float
    height_slope: float
    line_tension: FloatArray
    pressure_difference: FloatArray
    min_eigenvalue: float | None
    residual: float
    iterations: int
    contact_straightness: float
    outlines: tuple[FloatArray, ...]
    nodes_per_piece: int
    unknowns: FloatArray
    multipliers: FloatArray
    tangent: FloatArray

    def __post_init__(self):
        for name in ("energy", "force", "stiffness", "height", "height_slope", "line_tension", "pressure_difference", "contact_lengths"):
            if not np.all(np.isfinite(getattr(self, name))):
                raise SolverError(f"non-finite {name} in a discrete state at R = {self.spacing}")
        if self.min_eigenvalue is not None and not math.isfinite(self.min_eigenvalue):
            raise SolverError(f"non-finite min_eigenvalue in a discrete state at R = {self.spacing}")

    @property
    def contact_length(self) -> float:
        return float(np.min(self.contact_lengths))


class _Model:
    """One scene at one resolution: the cluster graph, the KKT system and the state builders."""

    def __init__(self, scene: Scene, order: int, tol: float, stability: bool, cells_per_period: int, initial_shape: str):
        self.scene = scene
        self.order = order
        self.tol = tol
        self.stability = stability
        self.initial_shape = initial_shape
        self.cluster: Cluster = periodic_lattice(scene.lattice, cells_per_period)
        self.cells = len(self.cluster.cells)
        self.system: KKTSystem | None = None

    # -- building ---------------------------------------------------------------------------
    def _initial(self, spacing: float):
        """Starting unknowns at ``spacing`` and the dp = 0 system."""
        sc = self.scene
        x0 = start_vector(self.cluster, self.order, sc.lattice, sc.adhesion, spacing, self.initial_shape)
        return x0, self._system_for(x0, None)

    def _system_for(self, x: np.ndarray, areas) -> KKTSystem:
        offsets = KKTSystem.tangent_offsets_from(self.cluster, self.order, x)
        pinned = x[Layout(self.cluster, self.order, False).junction(0)].copy()
        return KKTSystem(self.cluster, self.order, self.scene.adhesion, areas, offsets, pinned)

    def start(self, spacing: float) -> DiscreteState:
        """A converged state at ``spacing`` from the analytic cell (or rounded polygon), then the area homotopy."""
        sc = self.scene
        lat = sc.lattice
        r_fail = float(analytic.failure(lat, sc.adhesion).spacing[0])
        r_min = analytic.compressed_limit(lat)
        r_eq = float(analytic.equilibrium(lat, sc.adhesion).spacing[0])
        r_start = spacing
        if sc.reduced_volume is not None:
            # at R0 and in compression the dp = 0 cell is (close to) the rounded polygon, the largest area
            # that fits: the length and area constraints are (nearly) degenerate there.  Change the area
            # at a spacing in tension, then continue in R at fixed area.
            r_start = max(spacing, r_eq + 0.3 * (r_fail - r_eq), self._feasible_start(r_fail))
        # where the starting shape exists: the analytic cell up to failure, the rounded polygon below R = 2
        r_top = r_fail if self.initial_shape == "analytic" else min(r_fail, 2.0)
        r_start = min(max(r_start, r_min + 1e-3 * (r_top - r_min)), r_top * (1 - 1e-3))
        x0, system = self._initial(r_start)
        self.system = system
        conv = newton(system, x0, initial_multipliers(system, x0, r_start), r_start, tol=self.tol)
        state = self.finish(conv, r_start)
        if sc.reduced_volume is not None:
            state = self._area_homotopy(state, math.pi * sc.reduced_volume)
        if r_start != spacing:
            state = self.advance(state, spacing)
        return state

    def _area_homotopy(self, state: DiscreteState, target: float) -> DiscreteState:
        """Move the area of every cell from its dp = 0 value to ``target``: predictor, Newton, step control.

        Near the largest area that fits (the rounded polygon, close to every dp = 0 cell of the
        square and hexagon) dp changes very fast with the area (``d dp/dA ~ 1e5``), so the steps
        are limited by the predicted change of dp as well as by Newton failures.
        """
        spacing, cells = state.spacing, self.cells
        x = state.unknowns
        start_area = np.array([self.system.cell_area(x, c, spacing) for c in range(cells)])
        self.system = self.system.with_areas(start_area)
        lay = self.system.layout
        lam = np.zeros(lay.constraints)  # dp = 0 inserted before the gauge rows
        lam[: lay.area_start] = state.multipliers[: lay.area_start]
        lam[lay.gauge_start :] = state.multipliers[lay.area_start :]
        conv = newton(self.system, x, lam, spacing, tol=self.tol)
        n = lay.size
        dp_rows = slice(n + lay.area_start, n + lay.gauge_start)
        t, h = 0.0, 1.0
        while t < 1.0:
            h = min(h, 1.0 - t)
            direction = conv.sensitivity(self.system.area_target_derivative()) * float(np.mean(target - start_area))
            dp_now = float(np.max(np.abs(conv.multipliers[lay.area_start : lay.gauge_start])))
            dp_rate = float(np.max(np.abs(direction[dp_rows])))
            h = min(h, max(1.0, 0.5 * dp_now) / max(dp_rate, 1e-300))
            trial_sys = self.system.with_areas(start_area + (t + h) * (target - start_area))
            z = np.concatenate([conv.unknowns, conv.multipliers]) + h * direction
            try:
                conv_new = newton(trial_sys, z[:n], z[n:], spacing, tol=self.tol, max_iter=25)
            except SolverError:
                h *= 0.25
                if h < 1e-12:
                    raise SolverError(
                        f"area pi v = {target:.6g} not reached at R = {spacing:.6g} "
                        f"(stalled at {float(np.mean(start_area + t * (target - start_area))):.6g}): "
                        + self._feasibility_hint(spacing),
                        state=state,
                    ) from None
                continue
            self.system, conv, t = trial_sys, conv_new, t + h
            h = 3.0 * h
        return self.finish(conv, spacing)

    def _feasible_start(self, r_fail: float) -> float:
        """A spacing where the target area is comfortably feasible: 30 % of the way from the limit to min(R_fail, 2)."""
        lat, v = self.scene.lattice, self.scene.reduced_volume
        f = lambda r: rounded_polygon_area(lat, r) / math.pi - v  # noqa: E731
        low = analytic.compressed_limit(lat) + 1e-12
        limit = low if f(low) >= 0 else float(brentq(f, low, 2.0, xtol=1e-14))
        return limit + 0.3 * (min(r_fail, 2.0) - limit)

    def _feasibility_hint(self, spacing: float) -> str:
        v_max = rounded_polygon_area(self.scene.lattice, spacing) / math.pi
        return (
            f"between straight contacts a spacing R apart a curve of length 2 pi encloses at most pi v_max, "
            f"v_max = {v_max:.6g} here; at that edge the length and area constraints are degenerate "
            "and the pressure difference is undetermined"
        )

    def check_feasible(self, spacing: float) -> None:
        v = self.scene.reduced_volume
        if v is None:
            return
        lat = self.scene.lattice
        if spacing <= analytic.compressed_limit(lat):
            raise SolverError(f"spacing R = {spacing:.6g} is below the compressed limit of the {lat.name} lattice")
        if spacing < 2.0:
            v_max = rounded_polygon_area(lat, spacing) / math.pi
            if v >= v_max * (1.0 - 1e-9):
                raise SolverError(
                    f"reduced volume v = {v:g} is infeasible at R = {spacing:.6g}: " + self._feasibility_hint(spacing)
                    + "; increase the spacing or lower v"
                )

    # -- continuation ---------------------------------------------------------------------------
    # largest max-norm distance (angles in rad, lengths and positions in units of the perimeter / 2 pi)
    # between the tangent predictor and the converged corrector for a continuation step to be accepted
    corrector_limit = 0.05
    # a converged contact shorter than this is at the failure point (B = 0), not a state to report
    contact_floor = 1e-10

    def advance(self, state: DiscreteState, spacing: float) -> DiscreteState:
        """Continue from ``state`` to ``spacing``: tangent predictor, Newton corrector, step control.

        A step is accepted only if the corrector stays within :attr:`corrector_limit` of the
        predictor.  Otherwise (or when Newton fails) the step is shortened.  Without this check a
        long step from a stiff state, such as the force-free state of a fixed-area square or
        hexagon, which sits about 1e-6 above the feasibility edge where the branch varies like
        sqrt(R - R_edge), lets Newton converge to another branch at the same spacing (dp = 1362
        instead of 68 for the square at v = 0.95) without any error.  The next step is sized from
        the measured predictor error, which grows like h^2.
        """
        self.check_feasible(spacing)
        n = self.system.layout.size
        current = state
        h = spacing - current.spacing
        if h == 0.0:
            return current
        min_step = 1e-9 * max(1.0, abs(spacing))
        previous = None
        while True:
            target = current.spacing + h
            if (h > 0 and target > spacing) or (h < 0 and target < spacing):
                target = spacing
            step = target - current.spacing
            predicted_contact = current.contact_lengths + step * self._contact_slopes(current)
            if np.min(predicted_contact) <= 0.0:
                step = self._towards_failure(current, spacing, step)
                if isinstance(step, DiscreteState):
                    return step
                target = current.spacing + step
            z_pred = np.concatenate([current.unknowns, current.multipliers]) + step * current.tangent
            try:
                conv = newton(self.system, z_pred[:n], z_pred[n:], target, tol=self.tol, max_iter=20)
                deviation = float(np.max(np.abs(conv.unknowns - z_pred[:n])))
                if deviation > self.corrector_limit:
                    raise SolverError(
                        f"the corrector moved {deviation:.3g} from the predictor (another branch, or the step is too long)"
                    )
                contacts = np.array([conv.unknowns[self.system.layout.ell(p)] for p in self.cluster.contacts])
                at_failure = bool(np.min(contacts) <= self.contact_floor)
                new_state = None if at_failure else self.finish(conv, target)
            except SolverError as err:
                h = 0.5 * step
                if abs(h) < min_step:
                    raise SolverError(
                        f"continuation stalled at R = {current.spacing:.10g} towards R = {spacing:.10g}: {err}"
                        + self._fold_hint(previous, current, spacing),
                        state=current,
                    ) from None
                continue
            if at_failure:
                # the target is at (or, with B(R) curving up, just past) the failure point
                step = self._towards_failure(current, spacing, step)
                if isinstance(step, DiscreteState):
                    return step
                h = step
                continue
            previous, current = current, new_state
            if target == spacing:
                return current
            growth = 2.0 if deviation <= 0.0 else min(2.0, max(0.5, math.sqrt(0.25 * self.corrector_limit / deviation)))
            h = growth * step

    def _fold_hint(self, previous: "DiscreteState | None", current: DiscreteState, spacing: float) -> str:
        """Why a continuation stalls: a fold (turning point) in R, where |dx/dR| ~ 1/sqrt|R - R_fold|.

        Estimated from the growth of the tangent over the last accepted step: 1/|dx/dR|^2 is
        linear in R near the fold and vanishes there.
        """
        n = self.system.layout.size
        t2 = float(np.max(np.abs(current.tangent[:n])))
        if previous is None or t2 < 10.0:
            return ""
        t1 = float(np.max(np.abs(previous.tangent[:n])))
        q1, q2 = t1**-2, t2**-2
        r1, r2 = previous.spacing, current.spacing
        if not q2 < q1:
            return ""
        r_fold = r2 - q2 * (r2 - r1) / (q2 - q1)
        if (spacing - r2) * (r_fold - r2) < 0 or abs(r_fold - r2) > abs(spacing - r2):
            return ""
        return (
            f"; the branch turns back (fold in R) at R = {r_fold:.10g}: |dx/dR| = {t2:.3g} and d2E/dR2 = {current.stiffness:.3g} "
            "diverge there, so no state of this branch lies beyond it (another branch continues from the fold)"
        )

    def _towards_failure(self, current: DiscreteState, spacing: float, step: float) -> "float | DiscreteState":
        """The contacts vanish before ``current.spacing + step``: locate the failure point accurately.

        Returns the failure state when ``spacing`` is the failure point itself (B = 0 there, so no
        Newton solve at that spacing: the contact pieces would have zero length), raises the
        pull-off error when ``spacing`` lies beyond it, else returns the step half way to it.
        """
        fail = self.failure(current)
        if abs(spacing - fail.spacing) <= 1e-9 * fail.spacing:
            return fail
        if (step > 0 and spacing >= fail.spacing) or (step < 0 and spacing <= fail.spacing):
            raise SolverError(
                f"contact length reaches zero at R = {fail.spacing:.10g} before R = {spacing:.10g} (pull-off)",
                state=fail,
            )
        return 0.5 * (fail.spacing - current.spacing)

    def _contact_slopes(self, state: DiscreteState) -> np.ndarray:
        lay = self.system.layout
        return np.array([state.tangent[lay.ell(p)] for p in self.cluster.contacts])

    def _failure_spacing_from(self, state: DiscreteState) -> float:
        slopes = self._contact_slopes(state)
        with np.errstate(divide="ignore"):
            steps = np.where(slopes < 0, -state.contact_lengths / slopes, np.inf)
        return state.spacing + float(np.min(steps))

    # -- measuring ----------------------------------------------------------------------------
    def finish(self, conv: Converged, spacing: float) -> DiscreteState:
        """All reported quantities at a converged KKT point."""
        sys, lay, cl = self.system, self.system.layout, self.cluster
        x, lam, ev = conv.unknowns, conv.multipliers, conv.evaluation
        n = lay.size
        lengths = np.array([x[lay.ell(p)] for p in range(len(cl.pieces))])
        if np.any(lengths <= 1e-12):
            p = int(np.argmin(lengths))
            kind = "contact" if cl.pieces[p].kind == "contact" else "free arc"
            raise SolverError(
                f"a piece length vanished at R = {spacing:.10g}: piece {p} ({kind}) has length {lengths[p]:.3e}"
                + ("" if kind == "contact" else " (the free arc closes: the cell would touch itself or a neighbour)"),
                state=None,
            )
        d_l_dr, f_r = sys.spacing_derivative(x, lam)
        tangent = conv.sensitivity(f_r)
        stiffness = float(f_r @ tangent)  # d^2E/dR^2 = F_R . dz/dR (d^2L/dR^2 = 0)
        if sys.areas is not None and constraint_rank_margin(ev) < 1e-9:
            raise SolverError(
                f"the length and area constraints are degenerate at R = {spacing:.6g}: the pressure difference is "
                "undetermined (" + self._feasibility_hint(spacing) + ")"
            )
        height, grad_h, dh_dr = self._height(x, spacing)
        gammas = lam[lay.length_start : lay.length_start + self.cells]
        dps = lam[lay.area_start : lay.area_start + self.cells] if sys.areas is not None else np.zeros(self.cells)
        contacts = np.array([x[lay.ell(p)] for p in cl.contacts])
        straight = 0.0
        for p in cl.contacts:
            pts = sys.positions(x, p, (0.0, 0.0), spacing)
            chord = pts[-1] - pts[0]
            normal = np.array([-chord[1], chord[0]]) / np.linalg.norm(chord)
            straight = max(straight, float(np.max(np.abs((pts - pts[0]) @ normal))))
        return DiscreteState(
            spacing=float(spacing),
            energy=ev.energy / self.cells,
            force=d_l_dr / self.cells,
            stiffness=stiffness / self.cells,
            contact_lengths=contacts,
            height=height,
            height_slope=float(grad_h @ tangent[:n]) + dh_dr,
            line_tension=np.array(gammas),
            pressure_difference=np.array(dps),
            min_eigenvalue=constrained_min_eigenvalue(ev, sys.metric(x)) if self.stability else None,
            residual=conv.residual,
            iterations=conv.iterations,
            contact_straightness=straight,
            outlines=tuple(self.outline_nodes(x, c, spacing) for c in range(self.cells)),
            nodes_per_piece=self.order + 1,
            unknowns=x,
            multipliers=lam,
            tangent=tangent,
        )

    def outline_nodes(self, x: np.ndarray, cell: int, spacing: float, u=None) -> np.ndarray:
        pts = []
        for t in self.cluster.cells[cell]:
            seg = self.system.positions(x, t.piece, t.shift, spacing, u)
            pts.append(seg[::-1][:-1] if t.reversed else seg[:-1])
        closed = np.vstack(pts)
        return np.vstack([closed, closed[:1]])

    def _height(self, x: np.ndarray, spacing: float):
        """Extent of cell 0 along the height direction d, its gradient in x and its explicit R-derivative.

        On each free arc the extreme of ``d . x(u)`` is where ``d . t(u) = 0``; by the envelope
        theorem the derivative of the extreme value is that of ``d . x(u*)`` at fixed ``u*``.
        """
        sys, lay, spec = self.system, self.system.layout, self.system.spec
        d = np.asarray(self.cluster.height_direction)
        fine = np.linspace(0.0, 1.0, 4 * self.order + 1)
        best = {+1: (-np.inf, None), -1: (-np.inf, None)}
        for t in self.cluster.cells[0]:
            if self.cluster.pieces[t.piece].kind != "free":
                continue
            vals = sys.positions(x, t.piece, t.shift, spacing, fine) @ d
            for sign in (+1, -1):
                i = int(np.argmax(sign * vals))
                if sign * vals[i] > best[sign][0]:
                    best[sign] = (sign * vals[i], (t, fine[i]))
        n = lay.size
        total, grad, d_r = 0.0, np.zeros(n), 0.0
        for sign in (+1, -1):
            t, u = best[sign][1]
            p = t.piece
            th, il = lay.theta(p), lay.ell(p)
            c, s = np.cos(x[th]), np.sin(x[th])
            proj = d[0] * c + d[1] * s
            dproj = spec.differentiation @ proj
            for _ in range(30):  # Newton on d . t(u) = 0, inside the piece
                val = float((spec.interpolation([u]) @ proj)[0])
                der = float((spec.interpolation([u]) @ dproj)[0])
                if der == 0.0:
                    break
                u_new = min(max(u - val / der, 0.0), 1.0)
                if abs(u_new - u) < 1e-15:
                    u = u_new
                    break
                u = u_new
            rows = spec.cumulative_at([u])[0]
            piece = self.cluster.pieces[p]
            sh = np.array([piece.start_shift[0] + t.shift[0], piece.start_shift[1] + t.shift[1]])
            point = sys.positions(x, p, t.shift, spacing, [u])[0]
            total += sign * float(point @ d)
            grad[th] += sign * x[il] * rows * (-s * d[0] + c * d[1])
            grad[il] += sign * float(rows @ proj)
            grad[lay.junction(piece.start)] += sign * d
            d_r += sign * float(sh @ d)
        return total, grad, d_r

    # -- the failure point and the equilibrium -----------------------------------------------------
    def failure(self, state: DiscreteState) -> DiscreteState:
        """Newton on R for B(R) = 0 from a state in tension; the last step is an exact linear extrapolation."""
        current = state
        for _ in range(60):
            slopes = self._contact_slopes(current)
            b = current.contact_lengths
            if np.all(slopes >= 0):
                raise SolverError(f"the contacts do not shrink under tension at R = {current.spacing:.6g}", state=current)
            r_zero = self._failure_spacing_from(current)
            if float(np.min(b)) < 1e-7:
                dr = r_zero - current.spacing
                return replace(
                    current,
                    spacing=r_zero,
                    energy=current.energy + current.force * dr + 0.5 * current.stiffness * dr * dr,
                    force=current.force + current.stiffness * dr,
                    height=current.height + current.height_slope * dr,
                    # extrapolated to B = 0; remove the rounding residue of the vanishing contacts
                    contact_lengths=np.where(b + slopes * dr < 1e-9, 0.0, b + slopes * dr),
                )
            # aim at a tenth of the current contact length: geometric approach, Newton-fast near 0
            target_b = 0.05 * float(np.min(b))
            i = int(np.argmin(b))
            r_next = current.spacing + (target_b - b[i]) / slopes[i]
            try:
                current = self.advance(current, r_next)
            except SolverError as err:
                # B(R) bends down faster than its tangent: the continuation met the failure point first
                if isinstance(err.state, DiscreteState) and err.state.contact_length == 0.0:
                    return err.state
                raise
        raise SolverError("failure point not reached", state=current)

    def force_sign_changes(self, failure: DiscreteState, limit: float, points: int = 24) -> list:
        """Consecutive states of opposite force, continuing from failure towards the compressed limit."""
        # even steps, then geometric ones into the compressed limit: with a fixed area the optimum
        # sits just above the feasibility edge (the stadium, paper Eq. 44), within 1e-3 of it
        fractions = np.concatenate([np.linspace(0.98, 0.05, points), np.geomspace(0.03, 1e-6, 16)])
        grid = limit + (failure.spacing - limit) * fractions
        pairs, previous = [], None
        current = failure
        for r in grid:
            try:
                current = self.advance(current, float(r))
            except SolverError:
                break  # the branch ends (fold or degenerate constraints): scan what was reached
            if previous is not None and np.sign(previous.force) != np.sign(current.force):
                pairs.append((previous, current))
            previous = current
        return pairs

    def refine_root(self, a: DiscreteState, b: DiscreteState) -> DiscreteState:
        """F(R) = 0 between two states of opposite force: Newton on R, bisection when it leaves the bracket."""
        lo, hi = (a, b) if a.spacing < b.spacing else (b, a)
        current = a if abs(a.force) < abs(b.force) else b
        for _ in range(60):
            if abs(current.force) <= 1e-12 * max(1.0, abs(current.stiffness)):
                return current
            r_new = current.spacing - current.force / current.stiffness if current.stiffness != 0 else np.nan
            if not (lo.spacing < r_new < hi.spacing):
                r_new = 0.5 * (lo.spacing + hi.spacing)
            nearest = lo if abs(r_new - lo.spacing) < abs(r_new - hi.spacing) else hi
            current = self.advance(current if abs(current.spacing - r_new) < abs(nearest.spacing - r_new) else nearest, float(r_new))
            if np.sign(current.force) == np.sign(lo.force):
                lo = current
            else:
                hi = current
            if hi.spacing - lo.spacing <= 1e-14 * hi.spacing:
                return current
        raise SolverError("force-free spacing not found in its bracket", state=current)

    def equilibrium(self, state: DiscreteState) -> DiscreteState:
        """Newton on R for F(R) = 0 (F = dE/dR, F' = d^2E/dR^2 from the sensitivity)."""
        current = state
        for _ in range(50):
            if current.stiffness <= 0:
                raise SolverError(f"non-positive stiffness at R = {current.spacing:.6g}: no stable equilibrium nearby", state=current)
            dr = -current.force / current.stiffness
            if abs(dr) <= 1e-14 * max(1.0, current.spacing):
                return current
            dr = max(min(dr, 0.1), -0.1)
            current = self.advance(current, current.spacing + dr)
        raise SolverError("equilibrium spacing not found", state=current)


class _UnitModel(_Model):
    """The symmetry-reduced domain (:mod:`._symmetric`): same continuation, smaller KKT system."""

    def __init__(self, scene: Scene, order: int, tol: float, stability: bool, cells_per_period: int, initial_shape: str):
        super().__init__(scene, order, tol, stability, 1, initial_shape)
        self.cluster = UNIT_CLUSTER
        self.cells = 1

    def _initial(self, spacing: float):
        sc = self.scene
        full = periodic_lattice(sc.lattice)
        x_full = start_vector(full, self.order, sc.lattice, sc.adhesion, spacing, self.initial_shape)
        lay_full = Layout(full, self.order, False)
        # contact 0 and the free arc after it (traversal 1 of the cell), cut at their midpoints
        system = UnitSystem(sc.lattice, self.order, sc.adhesion)
        lay = system.layout
        spec = system.spec
        first_half = spec.interpolation(0.5 * spec.nodes)
        second_half = spec.interpolation(0.5 + 0.5 * spec.nodes)
        arc = full.cells[0][1].piece
        x = np.zeros(lay.size)
        x[lay.theta(0)] = second_half @ x_full[lay_full.theta(0)]
        x[lay.ell(0)] = 0.5 * x_full[lay_full.ell(0)]
        x[lay.theta(1)] = first_half @ x_full[lay_full.theta(arc)]
        x[lay.ell(1)] = 0.5 * x_full[lay_full.ell(arc)]
        x[lay.junction] = x_full[lay_full.junction(full.pieces[0].end)]
        return x, system

    def _contact_slopes(self, state: DiscreteState) -> np.ndarray:
        return np.array([2.0 * state.tangent[self.system.layout.ell(0)]])

    def finish(self, conv: Converged, spacing: float) -> DiscreteState:
        sys, lay = self.system, self.system.layout
        x, lam, ev = conv.unknowns, conv.multipliers, conv.evaluation
        if min(x[lay.ell(0)], x[lay.ell(1)]) <= 1e-12:
            which = "contact" if x[lay.ell(0)] <= x[lay.ell(1)] else "free arc"
            raise SolverError(
                f"a piece length vanished at R = {spacing:.10g}: the {which} has length "
                f"{2.0 * min(x[lay.ell(0)], x[lay.ell(1)]):.3e}"
            )
        d_l_dr, f_r = sys.spacing_derivative(x, lam)
        tangent = conv.sensitivity(f_r)
        if sys.areas is not None and constraint_rank_margin(ev) < 1e-9:
            raise SolverError(
                f"the length and area constraints are degenerate at R = {spacing:.6g}: the pressure difference is "
                "undetermined (" + self._feasibility_hint(spacing) + ")"
            )
        height, grad_h = sys.height(x)
        pts = sys.unit_points(x, spacing)[: lay.nodes]
        chord = pts[-1] - pts[0]
        normal = np.array([-chord[1], chord[0]]) / np.linalg.norm(chord)
        return DiscreteState(
            spacing=float(spacing),
            energy=ev.energy,
            force=d_l_dr,
            stiffness=float(f_r @ tangent),
            contact_lengths=np.array([2.0 * x[lay.ell(0)]]),
            height=height,
            height_slope=float(grad_h @ tangent[: lay.size]),
            line_tension=np.array([lam[lay.length_start]]),
            pressure_difference=np.array([lam[lay.area_start] if sys.areas is not None else 0.0]),
            # the reduced domain cannot test symmetry-breaking modes: no stability verdict
            min_eigenvalue=None,
            residual=conv.residual,
            iterations=conv.iterations,
            contact_straightness=float(np.max(np.abs((pts - pts[0]) @ normal))),
            outlines=(sys.outline(x, spacing),),
            nodes_per_piece=self.order + 1,
            unknowns=x,
            multipliers=lam,
            tangent=tangent,
        )

    def outline_nodes(self, x: np.ndarray, cell: int, spacing: float, u=None) -> np.ndarray:
        return self.system.outline(x, spacing, u)


def _states_table(states: list[DiscreteState]) -> CellStates:
    def arr(f):
        return np.array([f(s) for s in states], dtype=float)

    mins = [s.min_eigenvalue for s in states]
    return CellStates(
        spacing=arr(lambda s: s.spacing),
        energy=arr(lambda s: s.energy),
        force=arr(lambda s: s.force),
        stiffness=arr(lambda s: s.stiffness),
        contact_length=arr(lambda s: s.contact_length),
        height=arr(lambda s: s.height),
        height_slope=arr(lambda s: s.height_slope),
        line_tension=arr(lambda s: float(np.mean(s.line_tension))),
        pressure_difference=arr(lambda s: float(np.mean(s.pressure_difference))),
        min_eigenvalue=None if any(m is None for m in mins) else np.array(mins, dtype=float),
    )


class DiscreteSolver:
    """Cells as closed elastic curves made of spectral pieces (docs/discrete_solver.md).

    Parameters
    ----------
    nodes_per_piece : int or None
        Lobatto points per piece (N + 1).  ``None``: the smallest resolution meeting ``tolerance``
        at the scene's equilibrium (:func:`choose_resolution`), at least 17.
    tolerance : float
        Newton stops when the max-norm of the KKT residual is below this.
    cells_per_period : int
        Cells in one period (chain only for > 1).
    initial_shape : ``"analytic"`` (exact dp = 0 cell) or ``"rounded"`` (straight contacts, circular arcs)
    stability : compute the smallest constrained Hessian eigenvalue of every state
    symmetry : ``"full"`` (the whole cell; default), ``"reduced"`` (the basic unit of paper Fig. 3,
        1/2n of the cell: D_2n-symmetric states only, 3-9x faster, no stability verdict) or
        ``"auto"`` (reduced when ``stability=False`` and one cell per period, else full)
    """

    name = "discrete"

    def __init__(
        self,
        nodes_per_piece: int | None = None,
        tolerance: float = 1e-10,
        *,
        cells_per_period: int = 1,
        initial_shape: str = "analytic",
        stability: bool = True,
        symmetry: str = "full",
        **options,
    ):
        if options:
            raise TypeError(f"unknown discrete solver options: {', '.join(sorted(options))}")
        if nodes_per_piece is not None and (isinstance(nodes_per_piece, bool) or not isinstance(nodes_per_piece, (int, np.integer)) or nodes_per_piece < 3):
            raise ValueError(f"nodes_per_piece must be a whole number >= 3 (or omitted), got {nodes_per_piece!r}")
        if isinstance(tolerance, bool) or not isinstance(tolerance, (int, float)) or not (0 < tolerance < 1e-2):
            raise ValueError(f"tolerance must be a number in (0, 1e-2), got {tolerance!r}")
        if isinstance(cells_per_period, bool) or not isinstance(cells_per_period, (int, np.integer)) or cells_per_period < 1:
            raise ValueError(f"cells_per_period must be a whole number >= 1, got {cells_per_period!r}")
        if not isinstance(stability, bool):
            raise ValueError(f"stability must be true or false, got {stability!r}")
        if initial_shape not in ("analytic", "rounded"):
            raise ValueError("initial_shape must be 'analytic' or 'rounded'")
        self.nodes_per_piece = None if nodes_per_piece is None else int(nodes_per_piece)
        self.tolerance = float(tolerance)
        self.cells_per_period = int(cells_per_period)
        self.initial_shape = initial_shape
        if symmetry not in ("full", "reduced", "auto"):
            raise ValueError(
                "symmetry must be 'full' (the whole cell), 'reduced' (the basic unit, 1/2n of the cell) or 'auto'"
            )
        if symmetry == "reduced" and cells_per_period != 1:
            raise ValueError("the reduced domain describes one cell per period")
        if symmetry == "auto":
            # the smallest domain that answers the question: the basic unit, unless a stability verdict
            # (which needs the symmetry-breaking modes of the whole cell) or several cells are asked for
            symmetry = "reduced" if (not stability and cells_per_period == 1) else "full"
        self.symmetry = symmetry
        self.stability = bool(stability)
        self._warm: dict = {}

    def _model(self, scene: Scene) -> _Model:
        nodes = self.nodes_per_piece or choose_resolution(scene, max(self.tolerance, 1e-12))
        key = (scene, nodes)
        if key not in self._warm:
            kind = _UnitModel if self.symmetry == "reduced" else _Model
            self._warm[key] = [kind(scene, nodes - 1, self.tolerance, self.stability, self.cells_per_period, self.initial_shape), None]
        return self._warm[key]

    @one_thread
    def relax_states(self, scene: Scene, spacings) -> list[DiscreteState]:
        """Relaxed states at each spacing in order, warm-started along the sequence."""
        r = np.atleast_1d(np.asarray(spacings, dtype=float))
        if not np.all(np.isfinite(r)):
            raise SolverError("non-finite spacing")
        entry = self._model(scene)
        model, last = entry
        out = []
        for spacing in r:
            model.check_feasible(float(spacing))
            if last is None:
                last = model.start(float(spacing))
            else:
                try:
                    last = model.advance(last, float(spacing))
                except SolverError as err:
                    pulled_off = isinstance(err.state, DiscreteState) and err.state.contact_length == 0.0
                    if pulled_off or out:  # within one sequence, fail loudly
                        raise
                    # a new call far from the previous one (another branch, a fold between): start afresh
                    last = model.start(float(spacing))
            out.append(last)
        entry[1] = last
        return out

    def relax(self, scene: Scene, spacings) -> CellStates:
        return _states_table(self.relax_states(scene, spacings))

    @one_thread
    def equilibrium_state(self, scene: Scene) -> DiscreteState:
        """The force-free state.  dp = 0: Newton on R from the analytic R0.

        With an area: F(R) is scanned along the branch (from tension towards the compressed
        limit, by continuation), each sign change is refined by a safeguarded Newton on R, and the
        root with positive stiffness and lowest energy is returned (else the lowest-energy root;
        its stiffness then says it is unstable in R).
        """
        model, _ = self._model(scene)
        if scene.reduced_volume is None:
            guess = float(analytic.equilibrium(scene.lattice, scene.adhesion).spacing[0])
            return model.equilibrium(self.relax_states(scene, [guess])[0])
        roots = [model.refine_root(a, b) for a, b in model.force_sign_changes(self.failure_state(scene), self.compressed_limit(scene))]
        if not roots:
            raise SolverError(
                f"no force-free spacing on the {scene.lattice.name} branch at omega = {scene.adhesion:g}, v = {scene.reduced_volume:g}: "
                "F = dE/dR keeps one sign between the compressed limit and failure"
            )
        stable = [r for r in roots if r.stiffness > 0]
        return min(stable or roots, key=lambda r: r.energy)

    def equilibrium(self, scene: Scene) -> CellStates:
        return _states_table([self.equilibrium_state(scene)])

    @one_thread
    def failure_state(self, scene: Scene) -> DiscreteState:
        """The contact length reaches zero in tension: Newton on R for B(R) = 0 from a stretched state."""
        model, _ = self._model(scene)
        lat, w = scene.lattice, scene.adhesion
        r0 = float(analytic.equilibrium(lat, w).spacing[0])
        r_fail = float(analytic.failure(lat, w).spacing[0])
        start = r0 if scene.reduced_volume is None else max(r0 + 0.3 * (r_fail - r0), model._feasible_start(r_fail))
        return model.failure(self.relax_states(scene, [start])[0])

    def failure(self, scene: Scene) -> CellStates:
        return _states_table([self.failure_state(scene)])

    def compressed_limit(self, scene: Scene) -> float:
        """dp = 0: the analytic limit (no free arc left).  With an area: where v = v_max(R) (straight contacts)."""
        base = analytic.compressed_limit(scene.lattice)
        v = scene.reduced_volume
        if v is None:
            return base
        lat = scene.lattice
        lo = base + 1e-12
        f = lambda r: rounded_polygon_area(lat, r) / math.pi - v  # noqa: E731
        if f(lo) >= 0:
            return base
        return float(brentq(f, lo, 2.0, xtol=1e-15))

    @one_thread
    def outline(self, scene: Scene, spacing: float, points_per_piece: int = 64) -> FloatArray:
        """Closed outline (N, 2) of cell 0 at this spacing, centred on its area centroid."""
        state = self.relax_states(scene, [spacing])[0]
        model, _ = self._model(scene)
        pts = model.outline_nodes(state.unknowns, 0, spacing, np.linspace(0.0, 1.0, points_per_piece))
        return pts - _centroid(pts)


def _centroid(pts: np.ndarray) -> np.ndarray:
    x, y = pts[:, 0], pts[:, 1]
    cross = x[:-1] * y[1:] - x[1:] * y[:-1]
    area = 0.5 * cross.sum()
    return np.array([((x[:-1] + x[1:]) * cross).sum(), ((y[:-1] + y[1:]) * cross).sum()]) / (6.0 * area)


@lru_cache(maxsize=64)
@one_thread
def choose_resolution(scene: Scene, tolerance: float = 1e-10, candidates: tuple[int, ...] = (9, 13, 17, 25, 33, 49, 65)) -> int:
    """The smallest nodes_per_piece whose energy and force agree with the next finer one to ``tolerance``.

    Compares each candidate with the next (about 1.5 N) at two spacings, one stretched and one
    compressed (at R0 itself the dp = 0 cell has circular arcs, which every N represents
    exactly).  With spectral convergence the finer one is far more accurate, so the difference
    estimates the error of the coarser.  Energies relative to ``max(|E|, 1)``.
    """
    lat = scene.lattice
    r0 = float(analytic.equilibrium(lat, scene.adhesion).spacing[0])
    r_fail = float(analytic.failure(lat, scene.adhesion).spacing[0])
    r_min = analytic.compressed_limit(lat)
    spacings = [r0 - 0.3 * (r0 - r_min), r0 + 0.6 * (r_fail - r0)]
    if scene.reduced_volume is not None:
        low = DiscreteSolver(17).compressed_limit(scene)
        top = max(r_fail, low + 0.1)
        spacings = [low + 0.15 * (top - low), low + 0.3 * (top - low)]
    previous = None
    for nodes in candidates:
        states = DiscreteSolver(nodes, tolerance=min(1e-10, tolerance), stability=False).relax_states(scene, spacings)
        if previous is not None:
            ok = all(
                abs(a.energy - b.energy) <= tolerance * max(1.0, abs(b.energy)) and abs(a.force - b.force) <= tolerance * max(1.0, abs(b.force))
                for a, b in zip(previous[1], states)
            )
            if ok:
                return previous[0]
        previous = (nodes, states)
    return candidates[-1]
