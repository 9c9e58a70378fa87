"""What a real sample does under a slowly changing load: follow the stable state, switch or jump where it ends.

:func:`follow` drives :func:`._continuation.continuation` through a list of parameter values (a load
schedule) and, with ``branch="stable"``, keeps the state a minimum:

* where the followed branch loses stability at a **bifurcation** (the index rises from 0), the state moves
  to the stable state just past it: kicks along the critical modes and a descent at fixed load
  (:mod:`._descent`); a supercritical pitchfork gives a continuous *switch* onto the new branch (the
  staircase, the rhombus, ...), a subcritical one a *jump*;
* where the branch ends at a **fold** (it turns back in the load), the state *jumps* to the stable state
  that exists beyond it (the energy released is reported);
* a vanishing contact (pull-off) or the feasibility edge ends the path.

``branch="symmetric"`` follows the branch of the start through its bifurcations, unstable or not (the
index of every state says which), and stops where it folds back.  Every transition is a typed
:class:`Transition`: what happened, at which load, the energy and index before and after.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from ..errors import SolverError
from ._continuation import (
    Branch,
    BranchPoint,
    ContinuationOptions,
    Event,
    Stop,
    StopReason,
    continuation,
    critical_modes,
)
from ._descent import descend
from ._problem import ParameterName, State
from ._threads import one_thread

BranchChoice = Literal["stable", "symmetric"]
Action = Literal["switched", "jumped", "followed", "stopped", "descended"]


@dataclass(frozen=True, eq=False)
class Transition:
    """A special point met along a followed path and what the path did there."""

    kind: Literal["bifurcation", "fold", "contact_vanishes", "free_arc_vanishes", "feasibility_edge", "unstable_start"]
    action: Action
    parameter: float
    energy_before: float
    energy_after: float | None
    index_before: int
    index_after: int
    crossing: int
    before: State
    after: State | None = None

    @property
    def released(self) -> float | None:
        """Energy released by the transition (before minus after; ~0 for a continuous switch)."""
        return None if self.energy_after is None else self.energy_before - self.energy_after


@dataclass(frozen=True, eq=False)
class Path:
    """The states met along a load schedule (targets landed on exactly) and the transitions between branches."""

    parameter: ParameterName
    points: tuple[BranchPoint, ...]
    transitions: tuple[Transition, ...]
    stop: Stop

    @property
    def targets(self) -> tuple[BranchPoint, ...]:
        return tuple(bp for bp in self.points if bp.target)


_STOP_EVENTS = frozenset({"fold", "bifurcation", "contact_vanishes", "free_arc_vanishes", "feasibility_edge"})


@one_thread
def follow(start: State, parameter: ParameterName, targets=(), *, branch: BranchChoice = "stable", direction: float | None = None,
           options: ContinuationOptions = ContinuationOptions(), max_segments: int = 60) -> Path:
    """Follow ``start`` in ``parameter`` through ``targets`` (monotone), keeping it stable if asked."""
    targets = [float(t) for t in targets]
    p0 = start.parameters.value(parameter)
    if direction is None:
        direction = 1.0 if not targets or targets[-1] >= p0 else -1.0
    sense = 1.0 if direction >= 0 else -1.0
    if any((b - a) * sense < 0 for a, b in zip(targets, targets[1:])):
        raise ValueError("targets must be monotone in the direction of travel")
    transitions: list[Transition] = []
    points: list[BranchPoint] = []
    state = start
    if branch == "stable" and state.index > 0:
        spec = state.spectrum(state.index)
        stable = _stabilise(state, [spec.modes[:, k] for k in range(spec.modes.shape[1])], parameter, p0)
        transitions.append(Transition("unstable_start", "descended", p0, state.energy, stable.energy, state.index, 0, 0, state, stable))
        state = stable
    remaining = list(targets)
    stop_events = _STOP_EVENTS if branch == "stable" else frozenset({"contact_vanishes", "free_arc_vanishes", "feasibility_edge"})
    for _ in range(max_segments):
        opts = replace(options, targets=tuple(remaining), stop_at=stop_events)
        br = continuation(state.problem, state, parameter, opts, direction=sense)
        new_points = list(br.points)
        if points and new_points and abs(new_points[0].parameter - points[-1].parameter) <= 1e-14 * max(1.0, abs(points[-1].parameter)):
            if new_points[0].target and not points[-1].target:
                points[-1] = new_points[0]
            new_points = new_points[1:]
        points.extend(new_points)
        reached = sum(1 for bp in br.points if bp.target)
        remaining = remaining[reached:]
        if branch == "symmetric":
            for e in br.events:
                if e.kind in ("bifurcation", "fold"):
                    transitions.append(Transition(e.kind, "followed", e.parameter, e.energy, e.energy, e.index_before, e.index_after, e.crossing, e.state, e.state))
            folds = [e for e in br.events if e.kind == "fold"]
            if folds and remaining:
                f = folds[0]
                return Path(parameter, tuple(points), tuple(transitions),
                            Stop(StopReason.EVENT, f"the branch turns back (fold) at {parameter} = {f.parameter:.10g} before reaching "
                                 f"{remaining[0]:.10g}: no state of this branch lies beyond it", f.parameter))
        if br.stop.reason is StopReason.REACHED or (not remaining and targets):
            return Path(parameter, tuple(points), tuple(transitions), br.stop)
        if br.stop.reason is not StopReason.EVENT and br.stop.reason is not StopReason.FEASIBILITY_EDGE:
            return Path(parameter, tuple(points), tuple(transitions), br.stop)
        e = br.events[-1]
        if e.kind in ("contact_vanishes", "free_arc_vanishes", "feasibility_edge"):
            transitions.append(Transition(e.kind, "stopped", e.parameter, e.energy, None, e.index_before, e.index_after, e.crossing, e.state))
            return Path(parameter, tuple(points), tuple(transitions), br.stop)
        if branch == "symmetric":
            return Path(parameter, tuple(points), tuple(transitions), br.stop)
        # the stable branch ends or loses stability here: find the stable state just beyond
        p_next = _beyond(e.parameter, sense, remaining)
        modes = _modes(e)
        after = _stabilise(e.state, modes, parameter, p_next)
        moved = float(np.max(np.abs(after.x - e.state.x)))
        action: Action = "switched" if moved < 0.05 and abs(after.energy - e.energy) < 1e-4 * max(1.0, abs(e.energy)) else "jumped"
        transitions.append(Transition(e.kind, action, e.parameter, e.energy, after.energy, e.index_before, e.index_after, e.crossing, e.state, after))
        state = after
        if remaining and abs(p_next - remaining[0]) <= 1e-14 * max(1.0, abs(p_next)):
            points.append(BranchPoint(after, np.zeros(len(after.z) + 1), p_next, after.index, True))
            remaining.pop(0)
            if not remaining:
                return Path(parameter, tuple(points), tuple(transitions), Stop(StopReason.REACHED, f"reached {parameter} = {p_next:.10g}", p_next))
    return Path(parameter, tuple(points), tuple(transitions), Stop(StopReason.MAX_POINTS, f"{max_segments} branch segments", state.parameters.value(parameter)))


def _beyond(value: float, sense: float, remaining: list[float]) -> float:
    """A load just past an event (a relative 1e-6), or the next target if that comes first."""
    step = 1e-6 * max(1.0, abs(value))
    p_next = value + sense * step
    if remaining and (remaining[0] - value) * sense <= step:
        p_next = remaining[0]
    return p_next


def _modes(event: Event) -> list[np.ndarray]:
    """Kick directions at an event: each critical mode and, for a double crossing, their sum and difference."""
    try:
        crit = critical_modes(event, max(event.crossing, 1))
    except SolverError:
        return []
    out = [crit[:, k] for k in range(crit.shape[1])]
    if crit.shape[1] == 2:
        out += [crit[:, 0] + crit[:, 1], crit[:, 0] - crit[:, 1]]
    return out


def _stabilise(near: State, modes: list[np.ndarray], parameter: ParameterName, value: float, eps: float = 2e-2) -> State:
    """The lowest stable state at ``parameter = value`` reached from ``near``: Newton, then descents from kicks."""
    at = near.with_parameters(near.parameters.with_value(parameter, value))
    candidates: list[State] = []
    try:
        s = near.problem.solve(at.z, at.parameters)
        if s.index == 0:
            candidates.append(s)
    except SolverError:
        pass
    moved_load = near.parameters.value(parameter) != value
    kicks = ([(None, 0.0)] if moved_load or not modes else []) + [(sign * m / max(np.max(np.abs(m)), 1e-300), eps) for m in modes for sign in (1.0, -1.0)]
    for direction, size in kicks:
        if direction is not None and not np.any(direction):
            continue
        try:
            candidates.append(descend(at, direction, size))
        except SolverError:
            continue
    if not candidates:
        raise SolverError(f"no stable state found at {parameter} = {value:.10g} near the event", state=near)
    return min(candidates, key=lambda s: s.energy)
