"""Pseudo-arclength continuation of KKT points in one parameter, through folds, with branch switching.

The branch is a curve ``y(s) = (z(s), p(s))`` of solutions of ``F(z; p) = 0`` (the KKT residual,
:mod:`._problem`).  A step predicts ``y + ds t`` along the unit tangent ``t`` (kernel of
``[F_z  F_p]``) and corrects by Newton on the bordered system

    F(z; p) = 0,    t . W (y - y_pred) = 0,        Jacobian  [[F_z, F_p], [t^T W]]

(Keller's method; ``W`` a diagonal weight: 1 on the shape unknowns and the parameter, small on
the multipliers, whose size near the feasibility edge would otherwise swallow the arclength).
The bordered Jacobian stays regular at a fold (where ``F_z`` is singular and ``dp/ds`` changes
sign), so the continuation runs through folds; at a simple bifurcation point it is singular and
its determinant changes sign: that is how branch points are detected.  The point is then
located by bisection on the sign, and the second kernel vector of ``[F_z F_p]`` (W-orthogonal
to the tangent) gives the direction of the new branch (branch switching).  Newton's merit is
the residual norm (no energy line search), so saddles are followed as well as minima.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..discrete._old_newton import kkt_matrix
from ..discrete._threads import one_thread
from ..errors import SolverError
from ._problem import Parameter, PeriodicProblem, Point, check_regular, solve_at
from ._stationary import Spectrum, spectrum_at

MULTIPLIER_WEIGHT = 1e-2


@dataclass(frozen=True)
class BranchPoint:
    """One solution on a branch with its unit tangent (in the W metric) and stability."""

    point: Point
    tangent: np.ndarray  # (dz/ds, dp/ds)
    spectrum: Spectrum
    bordered_sign: float  # sign of det [[F_z, F_p], [t^T W]]

    @property
    def index(self) -> int:
        return self.spectrum.index


@dataclass(frozen=True)
class Event:
    """A fold (``dp/ds`` changes sign) or a branch point (bordered determinant changes sign)."""

    kind: str  # "fold" | "bifurcation"
    at: BranchPoint
    direction: np.ndarray | None = None  # for a bifurcation: the new branch's direction


@dataclass
class Branch:
    parameter: Parameter
    points: list[BranchPoint] = field(default_factory=list)
    events: list[Event] = field(default_factory=list)
    stopped: str = ""

    def values(self) -> np.ndarray:
        return np.array([bp.point.value(self.parameter) for bp in self.points])

    @property
    def folds(self) -> list[Event]:
        return [e for e in self.events if e.kind == "fold"]

    @property
    def bifurcations(self) -> list[Event]:
        return [e for e in self.events if e.kind == "bifurcation"]


class Continuation:
    """Pseudo-arclength continuation of one problem in one parameter (the others held fixed)."""

    def __init__(self, problem: PeriodicProblem, parameter: Parameter, *, tol: float = 1e-10, spectrum_count: int = 8, multiplier_weight: float = MULTIPLIER_WEIGHT):
        self.problem = problem
        self.parameter = parameter
        self.tol = tol
        self.spectrum_count = spectrum_count
        n, m = problem.size, problem.constraints
        self.weight = np.concatenate([np.ones(n), np.full(m, multiplier_weight), [1.0]])

    # -- linear algebra of the extended system ------------------------------------------------------
    def _jacobian(self, point: Point) -> tuple[np.ndarray, np.ndarray]:
        ev = self.problem.evaluate(point)
        top = np.hstack([kkt_matrix(ev), self.problem.parameter_derivative(point, self.parameter)[:, None]])
        return top, ev.residual

    def tangent(self, point: Point, previous: np.ndarray | None = None, sign: float = 1.0) -> np.ndarray:
        """Unit tangent; oriented along ``previous`` if given, else with ``sign * dp/ds > 0``."""
        top, _ = self._jacobian(point)
        if previous is None:
            _, _, vt = np.linalg.svd(top)
            t = vt[-1]
            if sign * t[-1] < 0:
                t = -t
        else:
            bordered = np.vstack([top, (self.weight * previous)[None, :]])
            rhs = np.zeros(bordered.shape[0])
            rhs[-1] = 1.0
            t = np.linalg.solve(bordered, rhs)
        return t / np.sqrt(t @ (self.weight * t))

    def bordered_sign(self, point: Point, tangent: np.ndarray) -> float:
        top, _ = self._jacobian(point)
        sign, _ = np.linalg.slogdet(np.vstack([top, (self.weight * tangent)[None, :]]))
        return float(sign)

    def _as_vector(self, point: Point) -> np.ndarray:
        return np.concatenate([point.z, [point.value(self.parameter)]])

    def _as_point(self, like: Point, y: np.ndarray) -> Point:
        return like.moved(y[:-1], self.parameter, y[-1])

    def correct(self, like: Point, y_pred: np.ndarray, normal: np.ndarray, offset: float = 0.0, max_iter: int = 15) -> Point:
        """Newton on ``F = 0, normal . W (y - y_pred) = offset`` from ``y_pred`` (residual-norm backtracking)."""
        problem = self.problem
        ell = np.array([problem.layout.ell(p) for p in range(len(problem.cluster.pieces))])
        wn = self.weight * normal
        y = y_pred.copy()
        if np.any(y[ell] <= 0):
            raise SolverError("predictor leaves a non-positive piece length")

        def full_residual(yy):
            pt = self._as_point(like, yy)
            top, res = self._jacobian(pt)
            return top, np.concatenate([res, [wn @ (yy - y_pred) - offset]])

        top, r = full_residual(y)
        for _ in range(max_iter):
            norm = float(np.max(np.abs(r)))
            if not np.isfinite(norm):
                raise SolverError("non-finite residual in the corrector")
            if norm <= self.tol:
                return self._as_point(like, y)
            jac = np.vstack([top, wn[None, :]])
            step = -np.linalg.solve(jac, r)
            alpha = 1.0
            shrinking = step[ell] < 0
            if np.any(shrinking):
                alpha = min(1.0, 0.9 * float(np.min(-y[ell][shrinking] / step[ell][shrinking])))
            merit = float(r @ r)
            while True:
                y_new = y + alpha * step
                top_new, r_new = full_residual(y_new)
                if np.all(np.isfinite(r_new)) and float(r_new @ r_new) <= (1 - 1e-4 * alpha) * merit:
                    break
                alpha *= 0.5
                if alpha < 1e-4:
                    raise SolverError("corrector line search failed", residual=norm)
            y, top, r = y_new, top_new, r_new
        if float(np.max(np.abs(r))) <= 1e2 * self.tol:
            return self._as_point(like, y)
        raise SolverError("corrector did not converge", residual=float(np.max(np.abs(r))))

    def _branch_point(self, point: Point, tangent: np.ndarray) -> BranchPoint:
        ev = self.problem.evaluate(point)
        check_regular(self.problem, ev, point)
        spec = spectrum_at(self.problem, point, self.spectrum_count)
        return BranchPoint(point, tangent, spec, self.bordered_sign(point, tangent))

    @one_thread
    def begin(self, point: Point, sign: float = 1.0, direction: np.ndarray | None = None) -> BranchPoint:
        t = self.tangent(point, direction, sign)
        return self._branch_point(point, t)

    # -- the walk ----------------------------------------------------------------------------------
    @one_thread
    def run(
        self,
        start: BranchPoint,
        *,
        stop_at: float | None = None,
        bounds: tuple[float, float] = (-np.inf, np.inf),
        step: float = 0.02,
        max_step: float = 0.05,
        min_step: float = 1e-6,
        max_points: int = 200,
        locate: bool = True,
        stop_on_bifurcation: bool = False,
        max_pressure: float = 1e3,
    ) -> Branch:
        """Follow the branch from ``start`` until the parameter reaches ``stop_at`` (landing exactly on it),
        leaves ``bounds``, the feasibility edge is met, or ``max_points`` are taken."""
        branch = Branch(self.parameter, [start])
        current, ds = start, step
        while len(branch.points) < max_points:
            y0 = self._as_vector(current.point)
            y_pred = y0 + ds * current.tangent
            try:
                new_point = self.correct(current.point, y_pred, current.tangent)
                t_new = self.tangent(new_point, current.tangent)
                new = self._branch_point(new_point, t_new)
                if float(np.max(np.abs(self.problem.pressure_differences(new_point)))) > max_pressure:
                    raise SolverError(f"|dp| > {max_pressure:g}: the feasibility edge is near")
                if t_new @ (self.weight * current.tangent) < 0.5:  # too sharp a turn: smaller step
                    raise SolverError("tangent turned by more than 60 degrees")
            except SolverError as err:
                ds *= 0.5
                if ds < min_step:
                    branch.stopped = f"step below {min_step:g} at {self.parameter} = {current.point.value(self.parameter):.10g}: {err}"
                    return branch
                continue
            p_old, p_new = current.point.value(self.parameter), new.point.value(self.parameter)
            # landing on the requested parameter value
            if stop_at is not None and (p_old - stop_at) * (p_new - stop_at) <= 0 and p_new != p_old:
                frac = (stop_at - p_old) / (p_new - p_old)
                guess = current.point.moved(current.point.z + frac * (new.point.z - current.point.z), self.parameter, stop_at)
                landed = solve_at(self.problem, guess, tol=self.tol)
                branch.points.append(self._branch_point(landed, self.tangent(landed, current.tangent)))
                branch.stopped = f"reached {self.parameter} = {stop_at:.10g}"
                return branch
            if np.sign(new.tangent[-1]) != np.sign(current.tangent[-1]):
                branch.events.append(Event("fold", new))
            if new.bordered_sign != current.bordered_sign:
                event = self._locate_bifurcation(current, ds) if locate else Event("bifurcation", new)
                branch.events.append(event)
                if stop_on_bifurcation:
                    branch.points.append(event.at)
                    branch.stopped = "bifurcation"
                    return branch
            branch.points.append(new)
            if not bounds[0] <= p_new <= bounds[1]:
                branch.stopped = f"left the bounds {bounds}"
                return branch
            current = new
            ds = min(max_step, 1.5 * ds)
        branch.stopped = f"{max_points} points"
        return branch

    def _locate_bifurcation(self, before: BranchPoint, ds: float, iterations: int = 16) -> Event:
        """Bisection on the bordered determinant's sign between ``before`` and ``before + ds``."""
        lo, hi = 0.0, ds
        y0 = self._as_vector(before.point)
        best = None
        for _ in range(iterations):
            mid = 0.5 * (lo + hi)
            pt = self.correct(before.point, y0 + mid * before.tangent, before.tangent)
            t = self.tangent(pt, before.tangent)
            if self.bordered_sign(pt, t) == before.bordered_sign:
                lo = mid
            else:
                hi = mid
            best = (pt, t)
        pt, t = best
        d = self.critical_direction(pt, before.tangent)  # t itself is ill-determined at the branch point
        return Event("bifurcation", self._branch_point(pt, t), d)

    def critical_direction(self, point: Point, tangent: np.ndarray) -> np.ndarray:
        """Direction of the other branch at a simple branch point.

        The kernel of ``[F_z F_p]`` is spanned there by ``phi = (phi_x, phi_lambda, 0)`` -- ``phi_x = Z u``
        the critical eigenvector of the constrained Hessian, ``J^T phi_lambda = -H phi_x`` -- and by
        ``q = (y, 1)`` with ``F_z y = -F_p``, ``phi_x . y_x = 0`` (a bordered solve, regular at a simple branch
        point).  The other branch leaves along the combination W-orthogonal to the current tangent.
        (An SVD of ``[F_z F_p]`` would do in exact arithmetic, but near the feasibility edge the constraint
        Jacobian is nearly rank deficient and a multiplier-only near-kernel vector is picked instead.)
        """
        problem = self.problem
        spec = spectrum_at(problem, point, 4)
        k = int(np.argmin(np.abs(spec.eigenvalues)))
        phi_x = spec.directions[:, k]
        ev = problem.evaluate(point)
        phi_l, *_ = np.linalg.lstsq(ev.jacobian.T, -ev.hessian @ phi_x, rcond=None)
        phi_z = np.concatenate([phi_x, phi_l])
        phi_z /= np.linalg.norm(phi_z)
        top, _ = self._jacobian(point)
        kkt, f_p = top[:, :-1], top[:, -1]
        size = kkt.shape[0]
        bordered = np.zeros((size + 1, size + 1))
        bordered[:size, :size] = kkt
        border = np.concatenate([phi_x, np.zeros(size - len(phi_x))])  # fix y's phi_x content by the shape part only:
        bordered[:size, size] = border  # the multiplier part of phi can dominate near the feasibility edge
        bordered[size, :size] = border
        sol = np.linalg.solve(bordered, np.concatenate([-f_p, [0.0]]))
        phi = np.concatenate([phi_z, [0.0]])
        q = np.concatenate([sol[:size], [1.0]])
        wt = self.weight * tangent
        d = -(q @ wt) * phi + (phi @ wt) * q
        return d / np.sqrt(d @ (self.weight * d))

    @one_thread
    def switch(self, event: Event, eps: float = 1e-2, sign: float = 1.0) -> BranchPoint:
        """The first point of the new branch at a bifurcation: ``d . W (y - y_b) = sign eps`` with ``F = 0``."""
        d = sign * event.direction
        y_b = self._as_vector(event.at.point)
        pt = self.correct(event.at.point, y_b + eps * d, d)
        return self._branch_point(pt, self.tangent(pt, d))
