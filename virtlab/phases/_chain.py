"""The chain's periodic phases at fixed area (paper Sec. IV.C, Figs. 12-14), by continuation on the engine.

Route (derived here, docs/phases.md): the dp = 0 cell at a spacing in tension (R = 1.3) is, with its own area
as the target, a regular minimum.  Lowering v at fixed R (pseudo-arclength in ``volume``) the symmetric (D2)
branch loses stability at a pitchfork where the contacts start to tilt (the index rises by one); the new
branch (both tilts are mirror images) is the **staircase**.  Followed in R at fixed v it runs down to its
pitchfork with the D2 branch near ``R_s = 2 - 2 sqrt(1 - v)`` (Eq. 44).  With two cells per period the D2
branch below that meets a second pitchfork, where the **zig-zag** (tilts alternate) is born.

Everything here is a route through the public engine of :mod:`virtlab.discrete` (continuation, events,
branch switching, the force-free state); no numerics of its own.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from .. import estimates
from ..discrete import (
    BranchPoint,
    ContinuationOptions,
    Event,
    State,
    StopReason,
    contact_tilts,
    continuation,
    force_free_between,
    lattice_start,
    switch_branch,
    with_area,
)
from ..errors import SolverError

START_SPACING = 1.3
OPTIONS = ContinuationOptions(step=0.01, max_step=0.05, max_points=400, max_pressure=1e3)


@dataclass(frozen=True)
class StateSummary:
    """The reported quantities of one stationary state (per cell)."""

    spacing: float
    volume: float
    adhesion: float
    energy: float
    force: float
    pressure_difference: float
    line_tension: float
    index: int
    lowest_eigenvalue: float
    contact_length: float
    tilt: tuple[float, ...]

    @property
    def stable(self) -> bool:
        return self.index == 0

    @property
    def stability(self) -> str:
        return "stable" if self.index == 0 else f"saddle ({self.index} unstable)"


def summarise(state: State) -> StateSummary:
    cells = state.problem.cell_count
    return StateSummary(
        spacing=state.parameters.spacing,
        volume=state.parameters.volume,
        adhesion=state.parameters.adhesion,
        energy=state.energy / cells,
        force=state.force("spacing") / cells,
        pressure_difference=float(np.mean(state.pressure_differences)),
        line_tension=float(np.mean(state.line_tensions)),
        index=state.index,
        lowest_eigenvalue=state.spectrum(1).lowest,
        contact_length=float(np.min(state.contact_lengths)),
        tilt=tuple(float(t) for t in contact_tilts(state)),
    )


def spacing_edge(volume: float) -> float:
    """R_s = 2 - 2 sqrt(1 - v) (Eq. 44): below it no single cell of area pi v fits between its neighbours."""
    return 2.0 - 2.0 * math.sqrt(1.0 - volume)


def start_spacing_for(volume: float) -> float:
    """A spacing in tension whose dp = 0 cell holds more than pi v (so v is reached by shedding area)."""
    return START_SPACING if volume < 0.85 else spacing_edge(min(volume + 0.08, 0.995))


def symmetric_start(adhesion: float, *, order: int, cells_per_period: int = 1, spacing: float = START_SPACING) -> State:
    """The dp = 0 chain cell at ``spacing`` as a fixed-area state (its own area, dp = 0: a regular minimum)."""
    return with_area(lattice_start("chain", adhesion, spacing, order, cells_per_period=cells_per_period))


def _bifurcations_on_the_way(state: State, parameter: str, target: float, count: int, options: ContinuationOptions) -> tuple[list[Event], State]:
    """Continue from ``state`` towards ``target`` and collect the first ``count`` bifurcations (each located)."""
    found: list[Event] = []
    current = state
    direction = 1.0 if target > state.parameters.value(parameter) else -1.0
    opts = replace(options, targets=(target,), stop_at=frozenset({"bifurcation", "feasibility_edge"}))
    while len(found) < count:
        br = continuation(current.problem, current, parameter, opts, direction=direction)
        if br.stop.reason is not StopReason.EVENT or br.stopped_at.kind != "bifurcation":
            raise SolverError(f"only {len(found)} branch points between {parameter} = {state.parameters.value(parameter):.6g} and "
                              f"{target:.6g}: {br.stop.message}")
        found.append(br.stopped_at)
        current = br.last.state  # just past the branch point, on the same branch
    return found, current


def staircase_at(volume: float, adhesion: float, *, order: int = 16, cells_per_period: int = 1, spacing: float = START_SPACING,
                 which: int = 0) -> tuple[BranchPoint, Event]:
    """The tilted branch born at the ``which``-th pitchfork of the symmetric branch, followed in v to ``volume``."""
    start = symmetric_start(adhesion, order=order, cells_per_period=cells_per_period, spacing=spacing)
    if volume >= start.parameters.volume:
        raise ValueError(f"v = {volume} is not below the dp = 0 cell's v = {start.parameters.volume:.6f} at R = {spacing}")
    found, _ = _bifurcations_on_the_way(start, "volume", volume, which + 1, OPTIONS)
    event = found[which]
    first = switch_branch(start.problem, event, "volume", eps=0.02)
    br = continuation(start.problem, first.state, "volume", replace(OPTIONS, targets=(volume,)), tangent=first.tangent)
    if br.stop.reason is not StopReason.REACHED:
        raise SolverError(f"the tilted branch did not reach v = {volume}: {br.stop.message}")
    return br.last, event


def follow_in_spacing(start: State, *, towards: float, max_points: int = 300, step: float = 0.01):
    """Pseudo-arclength continuation in R at fixed v, omega (through folds), towards smaller or larger R."""
    r0 = start.parameters.spacing
    opts = replace(OPTIONS, step=step, max_points=max_points, targets=(towards,), bounds=(min(towards, r0) - 0.05, 2.6),
                   stop_at=frozenset({"feasibility_edge", "contact_vanishes"}))
    return continuation(start.problem, start, "spacing", opts, direction=float(np.sign(towards - r0)))


def lowest_along(branch) -> tuple[State, str]:
    """A branch's least energy over R: an interior optimum (F = dE/dR = 0, refined) or a fold's end."""
    states = [bp.state for bp in branch.points]
    energies = np.array([s.energy for s in states])
    forces = np.array([s.force("spacing") for s in states])
    k = int(np.argmin(energies))
    for i in range(len(forces) - 1):
        if forces[i] * forces[i + 1] < 0 and energies[i] <= energies[k] + abs(forces[i] * (states[i + 1].parameters.spacing - states[i].parameters.spacing)):
            return force_free_between(states[i], states[i + 1], same_branch=False), "F = 0"
    folds = branch.of_kind("fold")
    if folds:
        best = min(folds, key=lambda e: e.state.energy)
        return best.state, "turning point (branch folds back; F != 0)"
    return states[k], "end of the computed range"


def zero_force_along(start: State, *, stop_at: float, max_points: int = 240) -> State:
    """Walk a branch in R from ``start`` until F = dE/dR changes sign, then the force-free state between."""
    r0 = start.parameters.spacing
    opts = replace(OPTIONS, step=2e-3, max_step=1e-2, max_points=max_points, targets=(stop_at,),
                   stop_at=frozenset({"feasibility_edge", "contact_vanishes"}))
    br = continuation(start.problem, start, "spacing", opts, direction=float(np.sign(stop_at - r0)))
    states = [bp.state for bp in br.points]
    for a, b in zip(states, states[1:]):
        if a.force("spacing") * b.force("spacing") < 0:
            return force_free_between(a, b, same_branch=False)
    raise SolverError(f"F = dE/dR keeps its sign ({states[-1].force('spacing'):+.3g}) along the branch down to "
                      f"R = {states[-1].parameters.spacing:.10f}: {br.stop.message}")


def stadium(volume: float, adhesion: float) -> estimates.ArcCellEstimate:
    return estimates.chain_stadium(volume, adhesion)


# -- the three phases of the chain and their two transitions ------------------------------------------


@dataclass(frozen=True)
class PaperPoints:
    """The paper's Fig. 12 states recomputed: a (staircase at its R), b (D2 optimum), c (zig-zag at its R)."""

    a: BranchPoint | None
    b: State | None
    c: BranchPoint | None


@dataclass(frozen=True, eq=False)
class ChainPhases:
    """Staircase, D2 ("critical", near-stadium) and zig-zag branches at fixed (v, omega), two cells per period.

    ``staircase_birth`` (R_p) and ``zigzag_birth`` (R_z) are the two pitchforks of the D2 branch (located
    events); ``optimum`` is the D2 state with ``F = dE/dR = 0`` between them (None if F does not change sign).
    """

    volume: float
    adhesion: float
    order: int
    staircase: tuple[BranchPoint, ...]
    symmetric: tuple[BranchPoint, ...]
    symmetric_saddle: tuple[BranchPoint, ...]
    zigzag: tuple[BranchPoint, ...]
    staircase_birth: Event
    zigzag_birth: Event
    optimum: State | None
    paper_points: PaperPoints

    def barrier(self) -> tuple[float, bool]:
        """Barrier along the least-energy path from the staircase's lowest state to the zig-zag's.

        Each of the two branches is least where it is born (its pitchfork with the D2 branch); between the two
        pitchforks the path runs along the D2 branch, so the barrier is ``max E on that path`` minus the higher of
        the two end energies (>= 0).  Returns (barrier per cell, whether the D2 path is stable throughout).
        """
        cells = self.staircase_birth.state.problem.cell_count
        e_p, e_z = self.staircase_birth.state.energy / cells, self.zigzag_birth.state.energy / cells
        path = [bp.state.energy / cells for bp in self.symmetric]
        return max(0.0, max(path) - max(e_p, e_z)), all(bp.index == 0 for bp in self.symmetric[1:])


def chain_phases(volume: float, adhesion: float, *, order: int = 16, staircase_spacing: float | None = None,
                 zigzag_spacing: float | None = None, zigzag_depth: float = 0.03, saddle_points: int = 25) -> ChainPhases:
    """Find the three branches by continuation and branch switching (docs/phases.md, Sec. 3)."""
    start_bp, _ = staircase_at(volume, adhesion, order=order, cells_per_period=2, spacing=start_spacing_for(volume))
    start = start_bp.state
    pr = start.problem
    r_s = spacing_edge(volume)
    a = c = None
    staircase: list[BranchPoint] = []
    opts = replace(OPTIONS, stop_at=frozenset({"bifurcation", "feasibility_edge"}))
    current, tangent = start, None
    if staircase_spacing is not None and staircase_spacing < start.parameters.spacing:
        br = continuation(pr, current, "spacing", replace(opts, targets=(staircase_spacing,)), direction=-1.0)
        staircase += br.points
        if br.stop.reason is StopReason.REACHED:
            a = br.points[-1]
            current = a.state
    p_event = None
    for _ in range(6):  # branch points on the way with the tilt still finite (period doubling) are passed
        br = continuation(pr, current, "spacing", replace(opts, targets=(r_s - 0.1,)), direction=-1.0)
        if br.stop.reason is not StopReason.EVENT or br.stopped_at.kind != "bifurcation":
            raise SolverError(f"the staircase did not meet the D2 branch: {br.stop.message}")
        staircase += br.points[:-1]
        p_event = br.stopped_at
        if float(np.max(np.abs(contact_tilts(p_event.state)))) < 1e-3:
            break
        current = br.last.state
    else:
        raise SolverError("no pitchfork with the untilted (D2) branch on the staircase")
    # D2 branch below R_p, to its zig-zag pitchfork
    d2 = switch_branch(pr, p_event, "spacing", eps=3e-3)
    if d2.parameter > p_event.parameter:
        d2 = switch_branch(pr, p_event, "spacing", eps=3e-3, sign=-1.0)
    br = continuation(pr, d2.state, "spacing", replace(opts, step=2e-3, max_step=1e-2, targets=(r_s,)), tangent=d2.tangent)
    if br.stop.reason is not StopReason.EVENT or br.stopped_at.kind != "bifurcation":
        raise SolverError(f"no zig-zag pitchfork on the D2 branch: {br.stop.message}")
    birth = BranchPoint(p_event.state, p_event.tangent, p_event.parameter, p_event.state.index)
    staircase.append(birth)
    symmetric = [birth] + list(br.points[:-1])
    z_event = br.stopped_at
    optimum = None
    for s1, s2 in zip(symmetric, symmetric[1:]):
        if s1.state.force("spacing") * s2.state.force("spacing") < 0:
            optimum = force_free_between(s1.state, s2.state)
            break
    # the rest of the D2 branch (saddles) towards R_s
    rest = continuation(pr, br.last.state, "spacing", replace(OPTIONS, step=2e-3, max_step=1e-2, max_points=saddle_points + 1,
                                                              targets=(r_s,), detect_bifurcation=False), direction=-1.0)
    symmetric_saddle = [replace(bp, index=bp.state.index) for bp in rest.points[1:] if bp.state.index > 0]
    # zig-zag below R_z
    zz = switch_branch(pr, z_event, "spacing", eps=1e-2)
    zigzag = [zz]
    current = zz
    zopts = replace(OPTIONS, step=5e-3, max_step=2e-2, max_points=200, stop_at=frozenset({"feasibility_edge"}))
    if zigzag_spacing is not None and zigzag_spacing < zz.parameter:
        br = continuation(pr, current.state, "spacing", replace(zopts, targets=(zigzag_spacing,)), tangent=current.tangent)
        zigzag += br.points[1:]
        if br.stop.reason is StopReason.REACHED:
            c = br.points[-1]
            current = c
    br = continuation(pr, current.state, "spacing", replace(zopts, targets=(r_s - zigzag_depth,)), direction=-1.0)
    zigzag += br.points[1:]
    return ChainPhases(volume, adhesion, order, tuple(staircase), tuple(symmetric), tuple(symmetric_saddle), tuple(zigzag),
                       p_event, z_event, optimum, PaperPoints(a, optimum, c))


def optimal_spacing_state(volume: float, adhesion: float, *, order: int = 16) -> State:
    """The chain's least-energy state over R at fixed v (one cell per period): the D2 state with F = 0.

    Staircase (from the v pitchfork) -> down in R to its pitchfork with the D2 branch -> along D2 until the
    force changes sign -> the force-free state.  Raises SolverError if F keeps its sign to the feasibility edge.
    """
    start, _ = staircase_at(volume, adhesion, order=order, cells_per_period=1, spacing=start_spacing_for(volume))
    pr = start.state.problem
    r_s = spacing_edge(volume)
    opts = replace(OPTIONS, stop_at=frozenset({"bifurcation", "feasibility_edge"}), targets=(r_s - 0.1,))
    br = continuation(pr, start.state, "spacing", opts, direction=-1.0)
    if br.stop.reason is not StopReason.EVENT or br.stopped_at.kind != "bifurcation":
        raise SolverError(f"the staircase did not meet the D2 branch: {br.stop.message}")
    event = br.stopped_at
    d2 = switch_branch(pr, event, "spacing", eps=3e-3)
    if d2.parameter > event.parameter:
        d2 = switch_branch(pr, event, "spacing", eps=3e-3, sign=-1.0)
    return zero_force_along(d2.state, stop_at=r_s)
