"""The square lattice at fixed area: the rhombus phase of paper Fig. 15a, and its two periods.

Route (derived here, docs/phases.md): the dp = 0 cell whose own area is pi v (a bracketed root in R) is the D4
state at that v.  It is a saddle (one unstable mode at fixed R); continued to smaller R it becomes stable at a
pitchfork, where the branch of *rotated* cells (all four contacts turned the same way: rhombus-like outlines
on the square lattice) is born.  Followed to larger R, that branch is stable and has an interior optimum
F = dE/dR = 0.

Two independent periods: the same graph with ``Geometry(tied=False)`` (parameters ``period_x``, ``period_y``);
their forces ``dE/dRx``, ``dE/dRy`` by the envelope theorem, the 2 x 2 period stiffness from the KKT
sensitivities, and the relaxation of both periods by Newton with both free (exact, no finite differences).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .. import analytic, estimates
from ..discrete import (
    BranchPoint,
    ContinuationOptions,
    Event,
    Geometry,
    Problem,
    State,
    StopReason,
    continuation,
    lattice_start,
    switch_branch,
    with_area,
)
from ..errors import SolverError
from ..roots import bracketed_newton
from ._chain import OPTIONS, zero_force_along


@dataclass(frozen=True, eq=False)
class RhombusPhase:
    volume: float
    adhesion: float
    d4_start: BranchPoint
    birth: Event
    optimum: State


def d4_state(volume: float, adhesion: float, *, order: int = 16) -> State:
    """The dp = 0 square cell whose area is pi v (bracketed Newton on R), with v imposed exactly (dp = 0)."""
    guess = estimates.square_rhombus(volume, adhesion).spacing
    r_min = max(analytic.compressed_limit("square") + 1e-3, guess - 0.03)
    r_max = min(float(analytic.failure("square", adhesion).spacing[0]) - 1e-3, guess + 0.05)
    cache: dict = {}

    def residual(r):
        out, der = [], []
        for ri in np.atleast_1d(r):
            st = with_area(lattice_start("square", adhesion, float(ri), order))
            cache[float(ri)] = st
            # d(area)/dR along the dp = 0 branch from its sensitivity (the area is pi v: d v/dR = dA/dR / pi)
            free = lattice_start("square", adhesion, float(ri), order)
            dz = free.sensitivity("spacing")
            h = 1e-7
            areas = free.problem.system.cell_areas
            da = (areas(free.x + h * dz[: free.problem.n_x], free.lattice * (1 + h / float(ri)))[0]
                  - areas(free.x - h * dz[: free.problem.n_x], free.lattice * (1 - h / float(ri)))[0]) / (2 * h)
            out.append(st.parameters.volume - volume)
            der.append(da / np.pi)
        return np.array(out), np.array(der)

    r = float(bracketed_newton(residual, np.array([r_min]), np.array([r_max]), tol=1e-13, residual_tol=1e-15,
                               what="spacing of the dp = 0 cell with area pi v")[0])
    st = cache.get(r) or with_area(lattice_start("square", adhesion, r, order))
    return st.problem.solve(st.z, replace(st.parameters, volume=volume))


def rhombus_phase(volume: float = 0.94, adhesion: float = 4.0, *, order: int = 16) -> RhombusPhase:
    start = d4_state(volume, adhesion, order=order)
    pr = start.problem
    opts = replace(OPTIONS, step=2e-3, max_step=1e-2, max_points=120, targets=(start.parameters.spacing - 0.05,),
                   stop_at=frozenset({"bifurcation", "feasibility_edge"}))
    br = continuation(pr, start, "spacing", opts, direction=-1.0)
    if br.stop.reason is not StopReason.EVENT or br.stopped_at.kind != "bifurcation":
        raise SolverError(f"no pitchfork on the D4 branch below R = {start.parameters.spacing:.8f}: {br.stop.message}")
    event = br.stopped_at
    rot = switch_branch(pr, event, "spacing", eps=3e-3)
    if rot.parameter < event.parameter:
        rot = switch_branch(pr, event, "spacing", eps=3e-3, sign=-1.0)
    optimum = zero_force_along(rot.state, stop_at=start.parameters.spacing + 0.1)
    return RhombusPhase(volume, adhesion, br.points[0], event, optimum)


def with_two_periods(state: State, free: tuple[str, ...] = ()) -> State:
    """``state`` (equal periods R) as a state of the same graph with independent periods Rx = Ry = R."""
    pr = state.problem
    two = Problem(pr.cluster, pr.order, windings=pr.system.tangent_offsets, gauge_point=pr.system.gauge_point,
                  geometry=Geometry(pr.geometry.basis, tied=False), cells=pr.cells, area=pr.area, free=free)
    r = state.parameters.spacing
    params = replace(state.parameters, spacing=None, period_x=r, period_y=r)
    return two.convert(State(pr, state.z, params))


def period_forces(state: State) -> tuple[float, float]:
    """(dE/dRx, dE/dRy) per cell (envelope theorem)."""
    cells = state.problem.cell_count
    return state.force("period_x") / cells, state.force("period_y") / cells


def period_stiffness(state: State) -> np.ndarray:
    """d^2E/dRi dRj per cell at fixed area, from the KKT sensitivities (exact): ``F_pi . dz/dpj``."""
    cells = state.problem.cell_count
    names = ("period_x", "period_y")
    fp = [state.problem.parameter_derivative(state.z, state.parameters, n) for n in names]
    dz = [state.sensitivity(n) for n in names]
    out = np.array([[fp[i] @ dz[j] for j in range(2)] for i in range(2)]) / cells
    return 0.5 * (out + out.T)


@dataclass(frozen=True, eq=False)
class TwoPeriodRelaxation:
    start: tuple[float, float]
    final: State  # both periods free: dE/dRx = dE/dRy = 0
    periods: tuple[float, float]
    stiffness: np.ndarray  # d^2E/dRi dRj at the end, both periods held


def relax_two_periods(state: State, offset: float = 2e-3) -> TwoPeriodRelaxation:
    """Newton with both periods unknown (their equations: dE/dRx = dE/dRy = 0) from Rx = R + offset, Ry = R - offset."""
    held = with_two_periods(state)
    r = state.parameters.spacing
    params = replace(held.parameters, period_x=r + offset, period_y=r - offset)
    moved = held.problem.solve(held.z, params)
    free = with_two_periods(state, ("period_x", "period_y")).problem
    final = free.solve(free.convert(moved).z, moved.parameters)
    back = held.problem.solve(held.problem.convert(final).z, final.parameters)
    return TwoPeriodRelaxation((r + offset, r - offset), final, (final.parameters.period_x, final.parameters.period_y), period_stiffness(back))


def descend_two_periods(state: State, *, kick: float = 1e-3, steps: int = 12, max_step: float = 5e-3) -> list[dict]:
    """Saddle-free Newton on E(Rx, Ry) (the period stiffness's eigenvalues replaced by their moduli) from a kick
    along Rx - Ry: follows the energy downhill where Newton itself would return to the saddle of equal periods."""
    held = with_two_periods(state)
    r = state.parameters.spacing
    rx, ry = r + kick, r - kick
    current = held
    path = []
    for _ in range(steps):
        try:
            current = current.problem.solve(current.z, replace(current.parameters, period_x=rx, period_y=ry))
        except SolverError as err:
            path.append({"Rx": rx, "Ry": ry, "energy": float("nan"), "note": f"stopped: {err}"})
            break
        f = np.array(period_forces(current))
        hess = period_stiffness(current)
        w, vec = np.linalg.eigh(hess)
        b = current.contact_lengths
        path.append({"Rx": rx, "Ry": ry, "energy": current.energy_per_cell, "Fx": float(f[0]), "Fy": float(f[1]),
                     "contact_x": float(b[0]), "contact_y": float(b[1]), "note": ""})
        step = -vec @ ((vec.T @ f) / np.abs(w))
        scale = min(1.0, max_step / max(float(np.max(np.abs(step))), 1e-300))
        rx, ry = rx + scale * step[0], ry + scale * step[1]
    return path


def rhombus_estimate(volume: float, adhesion: float) -> estimates.ArcCellEstimate:
    return estimates.square_rhombus(volume, adhesion)


