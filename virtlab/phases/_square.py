"""The square lattice at fixed area: the rhombus phase of paper Fig. 15a, and its two periods.

Route (derived here, see docs/phases.md): the dp = 0 cell whose own area is pi v (found by a
bracketed root in R) is the D4 state at that v.  It is a saddle (one unstable mode at fixed R);
continued to smaller R it becomes stable at a pitchfork, where the branch of *rotated* cells
(all four contacts turned the same way: rhombus-like outlines on the square lattice) is born.
Followed to larger R, that branch is stable and has an interior optimum F = dE/dR = 0.

Two independent periods: :meth:`PeriodicProblem.with_aspect` stretches the y shifts, and
:meth:`PeriodicProblem.period_forces` gives (dE/dRx, dE/dRy) by the envelope theorem.  Newton on
both forces (finite-difference Jacobian of the exact forces) relaxes the two periods from an
unequal start.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import analytic, estimates
from ..discrete._threads import one_thread
from ..errors import SolverError
from ..roots import bracketed_newton
from ._chain import summarise, zero_force_along
from ._continuation import BranchPoint, Continuation
from ._problem import PeriodicProblem, Point, solve_at


@dataclass
class RhombusPhase:
    problem: PeriodicProblem
    volume: float
    adhesion: float
    d4_start: BranchPoint
    birth: BranchPoint
    optimum: BranchPoint


def d4_state(problem: PeriodicProblem, volume: float, adhesion: float) -> Point:
    """The dp = 0 square cell whose area is pi v (bisection-safeguarded root in R), with v imposed exactly."""
    # the dp = 0 cell is close to the rounded square of the largest area, so its area is pi v near the
    # spacing of the corrected Eq. 47; bracket around it (the far ends of the analytic range are stiff)
    guess = estimates.square_rhombus(volume, adhesion).spacing
    r_min = max(analytic.compressed_limit("square") + 1e-3, guess - 0.03)
    r_max = min(float(analytic.failure("square", adhesion).spacing[0]) - 1e-3, guess + 0.05)
    cache: dict = {}

    def residual(r):
        out, der = [], []
        for ri in np.atleast_1d(r):
            pt = problem.start_from_dp_zero(float(ri), adhesion)
            h = 1e-7
            up = problem.start_from_dp_zero(float(ri) + h, adhesion)
            cache[float(ri)] = pt
            out.append(pt.volume - volume)
            der.append((up.volume - pt.volume) / h)
        return np.array(out), np.array(der)

    r = float(bracketed_newton(residual, np.array([r_min]), np.array([r_max]), tol=1e-13, what="spacing of the dp = 0 cell with area pi v")[0])
    pt = problem.start_from_dp_zero(r, adhesion)
    return solve_at(problem, Point(pt.z, pt.spacing, volume, adhesion))


@one_thread
def rhombus_phase(volume: float = 0.94, adhesion: float = 4.0, *, order: int = 16) -> RhombusPhase:
    problem = PeriodicProblem("square", 1, order=order)
    start = d4_state(problem, volume, adhesion)
    cont = Continuation(problem, "spacing", multiplier_weight=1e-4)
    first = cont.begin(start, sign=-1.0)
    br = cont.run(first, stop_at=start.spacing - 0.05, step=2e-3, max_step=1e-2, max_points=120, stop_on_bifurcation=True)
    if br.stopped != "bifurcation":
        raise SolverError(f"no pitchfork on the D4 branch below R = {start.spacing:.8f}: {br.stopped}")
    event = br.bifurcations[-1]
    rot = cont.switch(event, eps=3e-3, sign=1.0)
    if rot.point.spacing < event.at.point.spacing:
        rot = cont.switch(event, eps=3e-3, sign=-1.0)
    optimum = zero_force_along(cont, rot, stop_at=start.spacing + 0.1)
    return RhombusPhase(problem, volume, adhesion, first, event.at, optimum)


@dataclass(frozen=True)
class TwoPeriodRelaxation:
    periods: list[tuple[float, float]]  # (Rx, Ry) at each Newton step
    forces: list[tuple[float, float]]
    energies: list[float]
    hessian: np.ndarray  # d^2 E / dR_i dR_j at the end (finite differences of the exact forces)
    final: Point
    final_problem: PeriodicProblem


def _state_at(problem: PeriodicProblem, guess: Point, rx: float, ry: float) -> tuple[PeriodicProblem, Point]:
    p = problem.with_aspect(ry / rx)
    return p, solve_at(p, Point(guess.z, rx, guess.volume, guess.adhesion))


def _forces(problem, guess, rx, ry):
    p, pt = _state_at(problem, guess, rx, ry)
    return p, pt, np.array(p.period_forces(pt))


@one_thread
def relax_two_periods(problem: PeriodicProblem, point: Point, offset: float = 2e-3, *, h: float = 1e-6, tol: float = 1e-9, max_iter: int = 20) -> TwoPeriodRelaxation:
    """Newton on (dE/dRx, dE/dRy) = 0 from ``Rx = R + offset``, ``Ry = R - offset`` (warm starts; FD Jacobian)."""
    rx, ry = point.spacing + offset, point.spacing - offset
    guess = point
    periods, forces, energies = [], [], []
    jac = None
    for _ in range(max_iter):
        p, pt, f = _forces(problem, guess, rx, ry)
        periods.append((rx, ry))
        forces.append((float(f[0]), float(f[1])))
        energies.append(p.energy_per_cell(pt))
        guess = pt
        jac = np.column_stack([(_forces(problem, pt, rx + h, ry)[2] - f) / h, (_forces(problem, pt, rx, ry + h)[2] - f) / h])
        if float(np.max(np.abs(f))) < tol:
            break
        step = -np.linalg.solve(jac, f)
        scale = min(1.0, 2e-3 / max(float(np.max(np.abs(step))), 1e-300))
        rx, ry = rx + scale * step[0], ry + scale * step[1]
    else:
        raise SolverError("the two periods did not relax (Newton on both forces)")
    return TwoPeriodRelaxation(periods, forces, energies, 0.5 * (jac + jac.T), pt, p)


def rhombus_estimate(volume: float, adhesion: float) -> estimates.ArcCellEstimate:
    return estimates.square_rhombus(volume, adhesion)


__all__ = ["RhombusPhase", "TwoPeriodRelaxation", "d4_state", "relax_two_periods", "rhombus_phase", "summarise"]


def period_hessian(problem: PeriodicProblem, point: Point, h: float = 1e-5) -> np.ndarray:
    """d^2 E/dR_i dR_j per cell at equal periods, by central differences of the exact forces."""
    r = point.spacing
    cols = []
    for e in (np.array([1.0, 0.0]), np.array([0.0, 1.0])):
        fp = _forces(problem, point, r + h * e[0], r + h * e[1])[2]
        fm = _forces(problem, point, r - h * e[0], r - h * e[1])[2]
        cols.append((fp - fm) / (2 * h))
    hess = np.column_stack(cols)
    return 0.5 * (hess + hess.T)


@one_thread
def descend_two_periods(problem: PeriodicProblem, point: Point, *, kick: float = 1e-3, steps: int = 12, max_step: float = 5e-3, h: float = 1e-6) -> list[dict]:
    """Saddle-free Newton on E(Rx, Ry) (Hessian eigenvalues replaced by their moduli) from a small kick
    along Rx - Ry: follows the energy downhill where Newton itself would return to a saddle."""
    rx, ry, guess = point.spacing + kick, point.spacing - kick, point
    path = []
    for _ in range(steps):
        try:
            p, q, f = _forces(problem, guess, rx, ry)
        except SolverError as err:
            path.append({"Rx": rx, "Ry": ry, "energy": float("nan"), "note": f"stopped: {err}"})
            break
        guess = q
        jac = np.column_stack([(_forces(problem, q, rx + h, ry)[2] - f) / h, (_forces(problem, q, rx, ry + h)[2] - f) / h])
        w, vec = np.linalg.eigh(0.5 * (jac + jac.T))
        path.append({"Rx": rx, "Ry": ry, "energy": p.energy_per_cell(q), "Fx": float(f[0]), "Fy": float(f[1]),
                     "contact_x": float(p.contact_lengths(q)[0]), "contact_y": float(p.contact_lengths(q)[1]), "note": ""})
        step = -vec @ ((vec.T @ f) / np.abs(w))
        scale = min(1.0, max_step / max(float(np.max(np.abs(step))), 1e-300))
        rx, ry = rx + scale * step[0], ry + scale * step[1]
    return path
