"""The chain's periodic phases at fixed area (paper Sec. IV.C, Figs. 12-14), found by continuation.

Route to the staircase (derived here, see docs/phases.md): the dp = 0 cell at a spacing in tension
(R = 1.3) is, with its own area as the target, a regular minimum.  Lowering v at fixed R
(pseudo-arclength in v) the symmetric (D2) branch loses stability at a pitchfork where the
contacts start to tilt; the new branch (both tilts are mirror images) is the staircase.  Followed
in R at fixed v it runs down to the feasibility region's end near ``R_s = 2 - 2 sqrt(1 - v)``
(Eq. 44), where it folds back into the mirror staircase (tilt -> 0 at the fold).

The zig-zag candidate of a two-cell period is reached the same way (second pitchfork of the
symmetric two-cell branch: contacts tilted alternately).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import estimates
from ..discrete._threads import one_thread
from ..errors import SolverError
from ._continuation import Branch, BranchPoint, Continuation, Event
from ._problem import PeriodicProblem, Point, solve_at

START_SPACING = 1.3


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
    def stability(self) -> str:
        return "stable" if self.index == 0 else f"saddle ({self.index} unstable)"


def summarise(problem: PeriodicProblem, bp: BranchPoint) -> StateSummary:
    pt = bp.point
    return StateSummary(
        spacing=pt.spacing,
        volume=pt.volume,
        adhesion=pt.adhesion,
        energy=problem.energy_per_cell(pt),
        force=problem.force_per_cell(pt),
        pressure_difference=float(np.mean(problem.pressure_differences(pt))),
        line_tension=float(np.mean(problem.line_tensions(pt))),
        index=bp.index,
        lowest_eigenvalue=float(bp.spectrum.eigenvalues[0]),
        contact_length=float(np.min(problem.contact_lengths(pt))),
        tilt=tuple(float(t) for t in problem.contact_tilts(pt)),
    )


def symmetric_branch_in_volume(problem: PeriodicProblem, volume: float, adhesion: float, spacing: float = START_SPACING) -> tuple[Continuation, Branch]:
    """From the dp = 0 cell at ``spacing`` down in v to ``volume`` (stops at the branch points on the way)."""
    start = problem.start_from_dp_zero(spacing, adhesion)
    if volume >= start.volume:
        raise ValueError(f"v = {volume} is not below the dp = 0 cell's v = {start.volume:.6f} at R = {spacing}")
    cont = Continuation(problem, "volume")
    return cont, cont.run(cont.begin(start, sign=-1.0), stop_at=volume, step=0.01, max_points=400)


def staircase_at(problem: PeriodicProblem, volume: float, adhesion: float, spacing: float = START_SPACING, which: int = 0) -> tuple[BranchPoint, Event]:
    """The tilted branch born at the ``which``-th pitchfork of the symmetric branch, followed in v to ``volume``."""
    start = problem.start_from_dp_zero(spacing, adhesion)
    cont = Continuation(problem, "volume")
    found = []
    current = cont.begin(start, sign=-1.0)
    while len(found) <= which:
        br = cont.run(current, stop_at=volume, step=0.01, max_points=400, stop_on_bifurcation=True)
        if br.stopped != "bifurcation":
            raise SolverError(f"only {len(found)} branch points on the symmetric branch above v = {volume}")
        found.append(br.bifurcations[-1])
        # step past the branch point on the symmetric branch
        current = cont.run(br.points[-1], step=1e-3, max_points=2, locate=False).points[-1]
    event = found[which]
    first = cont.switch(event, eps=0.02, sign=1.0)
    branch = cont.run(first, stop_at=volume, step=0.01, max_points=400)
    if not branch.stopped.startswith("reached"):
        raise SolverError(f"the tilted branch did not reach v = {volume}: {branch.stopped}")
    return branch.points[-1], event


def follow_in_spacing(problem: PeriodicProblem, start: BranchPoint, *, towards: float, max_points: int = 300, step: float = 0.01) -> Branch:
    """Pseudo-arclength continuation in R at fixed v, omega (through folds), towards smaller or larger R."""
    cont = Continuation(problem, "spacing")
    first = cont.begin(start.point, sign=np.sign(towards - start.point.spacing))
    return cont.run(first, stop_at=towards, step=step, max_points=max_points, bounds=(min(towards, start.point.spacing) - 0.05, 2.6))


def lowest_along(problem: PeriodicProblem, branch: Branch) -> tuple[BranchPoint, str]:
    """The branch's least energy over R: an interior optimum (F = dE/dR = 0, refined) or a fold end."""
    energies = np.array([problem.energy_per_cell(bp.point) for bp in branch.points])
    forces = np.array([problem.force_per_cell(bp.point) for bp in branch.points])
    k = int(np.argmin(energies))
    sign_change = [i for i in range(len(forces) - 1) if forces[i] * forces[i + 1] < 0 and energies[i] <= energies[k] + abs(forces[i] * (branch.points[i + 1].point.spacing - branch.points[i].point.spacing))]
    if sign_change:
        i = sign_change[0]
        return refine_optimum(problem, branch.points[i], branch.points[i + 1]), "F = 0"
    if branch.folds:
        # the located branch point at the turn (pitchfork with the D2 branch) is more accurate than the step after it
        best = min(branch.events, key=lambda e: problem.energy_per_cell(e.at.point))
        return best.at, "turning point (branch folds back; F != 0)"
    return branch.points[k], "end of the computed range"


def refine_optimum(problem: PeriodicProblem, a: BranchPoint, b: BranchPoint, iterations: int = 30) -> BranchPoint:
    """Secant/bisection on F(R) = dE/dR between two points of one branch with opposite forces."""
    cont = Continuation(problem, "spacing")
    lo, hi = a, b
    f_lo, f_hi = problem.force_per_cell(lo.point), problem.force_per_cell(hi.point)
    best = lo
    for _ in range(iterations):
        r_lo, r_hi = lo.point.spacing, hi.point.spacing
        r = r_lo - f_lo * (r_hi - r_lo) / (f_hi - f_lo)
        frac = (r - r_lo) / (r_hi - r_lo)
        guess = lo.point.moved(lo.point.z + frac * (hi.point.z - lo.point.z), "spacing", r)
        pt = solve_at(problem, guess)
        bp = cont.begin(pt, direction=lo.tangent)
        f = problem.force_per_cell(pt)
        best = bp
        if abs(f) < 1e-10 or abs(r_hi - r_lo) < 1e-12:
            break
        if f * f_lo > 0:
            lo, f_lo = bp, f
        else:
            hi, f_hi = bp, f
    return best


def stadium(volume: float, adhesion: float) -> estimates.ArcCellEstimate:
    return estimates.chain_stadium(volume, adhesion)


def spacing_edge(volume: float) -> float:
    """R_s = 2 - 2 sqrt(1 - v) (Eq. 44): below it no single cell of area pi v fits between its neighbours."""
    return 2.0 - 2.0 * math.sqrt(1.0 - volume)


# -- the three phases of the chain and their two transitions ------------------------------------------


@dataclass
class ChainPhases:
    """Staircase, D2 ("critical", near-stadium) and zig-zag branches at fixed (v, omega), two cells per period.

    ``staircase_birth`` (R_p) and ``zigzag_birth`` (R_z) are the two pitchforks of the D2 branch;
    ``optimum`` is the D2 state with ``F = dE/dR = 0`` between them (None if F does not change sign there).
    """

    problem: PeriodicProblem
    volume: float
    adhesion: float
    staircase: list
    symmetric: list
    symmetric_saddle: list
    zigzag: list
    staircase_birth: BranchPoint
    zigzag_birth: BranchPoint
    optimum: BranchPoint | None
    at_points: dict  # "a": staircase at the paper's R, "b": D2 optimum, "c": zig-zag at the paper's R


def start_spacing_for(volume: float) -> float:
    """A spacing in tension whose dp = 0 cell holds more than pi v (so v is reached by shedding area)."""
    return START_SPACING if volume < 0.85 else spacing_edge(min(volume + 0.08, 0.995))


@one_thread
def chain_phases(
    volume: float,
    adhesion: float,
    *,
    order: int = 16,
    staircase_spacing: float | None = None,
    zigzag_spacing: float | None = None,
    zigzag_depth: float = 0.03,
    saddle_points: int = 25,
) -> ChainPhases:
    """Find the three branches by continuation and branch switching (docs/phases.md, Sec. 3)."""
    problem = PeriodicProblem("chain", 2, order=order)
    start, _ = staircase_at(problem, volume, adhesion, spacing=start_spacing_for(volume))
    cont = Continuation(problem, "spacing", multiplier_weight=1e-4)
    r_s = spacing_edge(volume)
    at_points: dict = {}
    # staircase down in R (landing on the paper's spacing on the way), until its pitchfork with D2
    first = cont.begin(start.point, sign=-1.0)
    staircase = []
    if staircase_spacing is not None and staircase_spacing < start.point.spacing:
        br = cont.run(first, stop_at=staircase_spacing, step=0.01, max_points=200, stop_on_bifurcation=True)
        staircase += br.points
        if br.stopped.startswith("reached"):
            at_points["a"] = br.points[-1]
            first = br.points[-1]
    for _ in range(6):  # branch points on the way with the tilt still finite (period doubling) are passed
        br = cont.run(first, stop_at=r_s - 0.1, step=0.01, max_points=300, stop_on_bifurcation=True)
        if br.stopped != "bifurcation":
            raise SolverError(f"the staircase did not meet the D2 branch: {br.stopped}")
        staircase += br.points[:-1]
        p_event = br.bifurcations[-1]
        if float(np.max(np.abs(problem.contact_tilts(p_event.at.point)))) < 1e-3:
            break
        first = cont.run(br.points[-1], step=1e-3, max_points=2, locate=False).points[-1]
    else:
        raise SolverError("no pitchfork with the untilted (D2) branch on the staircase")
    # D2 branch below R_p, to its zig-zag pitchfork
    d2 = cont.switch(p_event, eps=3e-3, sign=1.0)
    if d2.point.spacing > p_event.at.point.spacing:
        d2 = cont.switch(p_event, eps=3e-3, sign=-1.0)
    br = cont.run(d2, stop_at=r_s, step=2e-3, max_step=1e-2, max_points=400, stop_on_bifurcation=True)
    if br.stopped != "bifurcation":
        raise SolverError(f"no zig-zag pitchfork on the D2 branch: {br.stopped}")
    symmetric = [p_event.at] + br.points[:-1]
    z_event = br.bifurcations[-1]
    forces = [problem.force_per_cell(bp.point) for bp in symmetric]
    optimum = None
    for i in range(len(symmetric) - 1):
        if forces[i] * forces[i + 1] < 0:
            optimum = refine_optimum(problem, symmetric[i], symmetric[i + 1])
            break
    if optimum is not None:
        at_points["b"] = optimum
    # the rest of the D2 branch (saddle) towards R_s
    after = cont.run(z_event.at, stop_at=r_s, step=2e-3, max_step=1e-2, max_points=saddle_points, locate=False)
    symmetric_saddle = [bp for bp in after.points[1:] if bp.index > 0]
    # zig-zag below R_z
    zz = cont.switch(z_event, eps=1e-2, sign=1.0)
    zigzag = [z_event.at, zz]
    current = zz
    if zigzag_spacing is not None and zigzag_spacing < zz.point.spacing:
        br = cont.run(current, stop_at=zigzag_spacing, step=5e-3, max_step=2e-2, max_points=200)
        zigzag += br.points[1:]
        if br.stopped.startswith("reached"):
            at_points["c"] = br.points[-1]
            current = br.points[-1]
    br = cont.run(current, stop_at=r_s - zigzag_depth, step=5e-3, max_step=2e-2, max_points=200)
    zigzag += br.points[1:]
    return ChainPhases(problem, volume, adhesion, staircase, symmetric, symmetric_saddle, zigzag, p_event.at, z_event.at, optimum, at_points)


@one_thread
def optimal_spacing_state(volume: float, adhesion: float, *, order: int = 16) -> tuple[PeriodicProblem, BranchPoint]:
    """The chain's least-energy state over R at fixed v (one cell per period): the D2 state with F = 0.

    Staircase (from the v pitchfork) -> down in R to its pitchfork with the D2 branch -> along D2 until
    the force changes sign -> secant on F.  Raises SolverError if F keeps its sign to the feasibility edge.
    """
    problem = PeriodicProblem("chain", 1, order=order)
    start, _ = staircase_at(problem, volume, adhesion, spacing=start_spacing_for(volume))
    cont = Continuation(problem, "spacing", multiplier_weight=1e-4)
    r_s = spacing_edge(volume)
    br = cont.run(cont.begin(start.point, sign=-1.0), stop_at=r_s - 0.1, step=0.01, max_points=300, stop_on_bifurcation=True)
    if br.stopped != "bifurcation":
        raise SolverError(f"the staircase did not meet the D2 branch: {br.stopped}")
    event = br.bifurcations[-1]
    d2 = cont.switch(event, eps=3e-3, sign=1.0)
    if d2.point.spacing > event.at.point.spacing:
        d2 = cont.switch(event, eps=3e-3, sign=-1.0)
    return problem, zero_force_along(cont, d2, stop_at=r_s)


def zero_force_along(cont: Continuation, start: BranchPoint, *, stop_at: float, chunk: int = 6, max_chunks: int = 40) -> BranchPoint:
    """Walk a branch in R from ``start`` until F = dE/dR changes sign, then refine the zero (secant on F)."""
    problem = cont.problem
    previous, f_prev = start, problem.force_per_cell(start.point)
    current = start
    for _ in range(max_chunks):
        seg = cont.run(current, stop_at=stop_at, step=2e-3, max_step=1e-2, max_points=chunk, locate=False)
        for bp in seg.points[1:]:
            f = problem.force_per_cell(bp.point)
            if f * f_prev < 0:
                return refine_optimum(problem, previous, bp)
            previous, f_prev = bp, f
        if len(seg.points) < 2 or not seg.stopped.endswith("points"):
            raise SolverError(
                f"F = dE/dR keeps its sign ({f_prev:+.3g}) along the branch down to R = {previous.point.spacing:.10f}: {seg.stopped}"
            )
        current = seg.points[-1]
    raise SolverError(f"F = dE/dR keeps its sign ({f_prev:+.3g}) over {chunk * max_chunks} continuation points")
