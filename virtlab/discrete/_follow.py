"""What a real sample does under a slowly changing load: follow the stable state, switch or jump where it ends.

:func:`follow` drives :func:`._continuation.continuation` through a list of parameter values (a load
schedule) and, with ``branch="stable"``, keeps the state a minimum:

* where the followed branch loses stability at a **bifurcation** (the index rises from 0), the state moves
  to the stable state just past it: kicks along the critical modes and a descent at fixed load
  (:mod:`._descent`); a supercritical pitchfork gives a continuous *switch* onto the new branch (the
  staircase, the rhombus, ...), a subcritical one a *jump*;
* where the branch ends at a **fold** (it turns back in the load), the state *jumps* to the stable state
  that exists beyond it (the energy released is reported);
* a vanishing contact (pull-off) or the feasibility edge ends the path; with ``topology="free"`` a contact
  whose length reaches zero **detaches** and two free arcs that touch **attach** (:mod:`._topology`): the
  state is carried over to the new contact graph, relaxed to the stable state there, and followed on.  A
  cell left with no contact ends the path (the cluster has come apart).

``branch="symmetric"`` follows the branch of the start through its bifurcations, unstable or not (the
index of every state says which), and stops where it folds back.  Every transition is a typed
:class:`Transition`: what happened, at which load, the energy and index before and after.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from ..errors import SolverError
from ._continuation import (
    BranchPoint,
    ContinuationOptions,
    Event,
    Stop,
    StopReason,
    continuation,
    critical_modes,
    switch_branch,
)
from ._descent import descend
from ._problem import ParameterName, State
from ._threads import one_thread
from ._topology import ComeApart, attach, body_label, detach, least_gap, point_forces, release, topology_of, touch

BranchChoice = Literal["stable", "symmetric"]
TopologyChoice = Literal["fixed", "free"]
Action = Literal["switched", "jumped", "followed", "stopped", "descended"]


@dataclass(frozen=True, eq=False)
class Transition:
    """A special point met along a followed path and what the path did there."""

    kind: Literal["bifurcation", "fold", "contact_vanishes", "free_arc_vanishes", "contact_forms", "point_releases", "feasibility_edge",
                  "unstable_start"]
    action: Action
    parameter: float  # where the event is located
    energy_before: float  # at the event, on the followed branch
    energy_after: float | None  # at ``parameter_after``, on the branch the path continues on
    index_before: int
    index_after: int
    crossing: int
    before: State
    after: State | None = None
    parameter_after: float | None = None  # the load just past the event where the path resumes
    released: float | None = None  # old branch's energy minus the new one at ``parameter_after`` (None: no old branch there)
    cells: tuple[int, int] | None = None  # the two cells of a contact that detached or formed
    graph: str | None = None  # the contact graph after a topology change (cell pairs)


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


_STOP_EVENTS = frozenset({"fold", "bifurcation", "contact_vanishes", "free_arc_vanishes", "contact_forms", "point_releases", "feasibility_edge"})
_TOPOLOGY_EVENTS = frozenset({"contact_vanishes", "contact_forms", "point_releases"})


@one_thread
def follow(start: State, parameter: ParameterName, targets=(), *, branch: BranchChoice = "stable", direction: float | None = None,
           options: ContinuationOptions = ContinuationOptions(), max_segments: int = 60, topology: TopologyChoice = "fixed") -> Path:
    """Follow ``start`` in ``parameter`` through ``targets`` (monotone), keeping it stable if asked.

    ``topology="free"``: contacts detach and attach on the way (finite clusters; see the module docstring).
    """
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
        stable = stabilised(state)
        transitions.append(Transition("unstable_start", "descended", p0, state.energy, stable.energy, state.index, 0, 0, state, stable, p0,
                                      state.energy - stable.energy))
        state = stable
    remaining = list(targets)
    stop_events = _STOP_EVENTS if branch == "stable" else _STOP_EVENTS - {"fold", "bifurcation"}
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
        if br.stop.reason is StopReason.REACHED:
            return Path(parameter, tuple(points), tuple(transitions), br.stop)
        if br.stop.reason is not StopReason.EVENT and br.stop.reason is not StopReason.FEASIBILITY_EDGE:
            return Path(parameter, tuple(points), tuple(transitions), br.stop)
        e = br.stopped_at
        if topology == "free" and e.kind in _TOPOLOGY_EVENTS:
            if points and e.kind == "contact_forms" and not points[-1].target:
                points.pop()  # the located touching state: the path goes on from the relaxed state on the new graph
            outcome = _change_topology(e, parameter, sense, remaining)
            if isinstance(outcome, Stop):
                transitions.append(Transition(e.kind, "stopped", e.parameter, e.energy, None, e.index_before, e.index_before, 0, e.state,
                                              cells=_event_cells(e)))
                return Path(parameter, tuple(points), tuple(transitions), outcome)
            after, p_next, released = outcome
            moved = _shape_change(e.state, after)
            continuous = moved < 0.05 and abs(released) < 1e-6 * max(1.0, abs(e.energy))
            transitions.append(Transition(e.kind, "switched" if continuous else "jumped", e.parameter, e.energy, after.energy, e.index_before,
                                          after.index, 0, e.state, after, p_next, released, _event_cells(e),
                                          topology_of(after.problem.cluster).describe()))
            state = after
            if remaining and abs(p_next - remaining[0]) <= 1e-14 * max(1.0, abs(p_next)):
                points.append(BranchPoint(after, np.zeros(len(after.z) + 1), p_next, after.index, True))
                remaining.pop(0)
                if not remaining:
                    return Path(parameter, tuple(points), tuple(transitions), Stop(StopReason.REACHED, f"reached {parameter} = {p_next:.10g}", p_next))
            continue
        if e.kind in ("contact_vanishes", "free_arc_vanishes", "contact_forms", "feasibility_edge"):
            transitions.append(Transition(e.kind, "stopped", e.parameter, e.energy, None, e.index_before, e.index_after, e.crossing, e.state))
            return Path(parameter, tuple(points), tuple(transitions), br.stop)
        if branch == "symmetric":
            return Path(parameter, tuple(points), tuple(transitions), br.stop)
        # the point after the event is past it (unstable, or on the far side of a fold): not part of the path;
        # a target landed on there is landed on again from the stable state beyond
        last = points.pop()
        if last.target:
            remaining.insert(0, last.parameter)
        # the stable branch ends or loses stability here: find the stable state just beyond
        modes = _modes(e)
        after, p_next, old_energy = None, None, None
        for scale in (1.0, 1e-1, 1e-2, 1e-3):  # nearer when the event is close to an edge of the admissible loads
            p_next = _beyond(e.parameter, sense, remaining, scale)
            try:
                after, old_energy = _stabilise(e.state, modes, parameter, p_next, with_reference=True,
                                               switched=_switched_branches(e, modes, parameter, p_next, options))
                break
            except SolverError as err:
                failure = err
        if after is None and topology == "free":  # the sample snaps: downhill from the event, the contact graph free to change
            p_next = _beyond(e.parameter, sense, remaining, 1e-1)
            try:
                after = _snap(e.state, modes, parameter, p_next)
                old_energy = None
            except ComeApart as err:
                transitions.append(Transition(e.kind, "stopped", e.parameter, e.energy, None, e.index_before, e.index_after, e.crossing, e.state,
                                              cells=err.cells))
                return Path(parameter, tuple(points), tuple(transitions),
                            Stop(StopReason.SEPARATED, f"{e.kind} at {parameter} = {e.parameter:.10g}: the sample snaps and {err}", e.parameter))
            except SolverError as err:
                failure = err
        if after is None:
            return Path(parameter, tuple(points), tuple(transitions),
                        Stop(StopReason.UNRESOLVED, f"{e.kind} at {parameter} = {e.parameter:.10g} (index {e.index_before} -> {e.index_after}): "
                             f"{failure}", e.parameter))
        same_graph = after.problem.cluster == e.state.problem.cluster
        moved = float(np.max(np.abs(after.x - e.state.x))) if same_graph else _shape_change(e.state, after)
        # energy released: the old branch's energy at the same load (if it still exists there) minus the new one
        released = (old_energy - after.energy) if old_energy is not None else None
        continuous = moved < 0.05 and (released is None or abs(released) < 1e-6 * max(1.0, abs(e.energy)))
        action: Action = "switched" if continuous else "jumped"
        transitions.append(Transition(e.kind, action, e.parameter, e.energy, after.energy, e.index_before, e.index_after, e.crossing, e.state, after,
                                      p_next, released))
        state = after
        if remaining and abs(p_next - remaining[0]) <= 1e-14 * max(1.0, abs(p_next)):
            points.append(BranchPoint(after, np.zeros(len(after.z) + 1), p_next, after.index, True))
            remaining.pop(0)
            if not remaining:
                return Path(parameter, tuple(points), tuple(transitions), Stop(StopReason.REACHED, f"reached {parameter} = {p_next:.10g}", p_next))
    return Path(parameter, tuple(points), tuple(transitions), Stop(StopReason.MAX_POINTS, f"{max_segments} branch segments", state.parameters.value(parameter)))


BEYOND = 1e-5  # how far past an event (relative) the stable state is looked for


def _event_cells(e: Event) -> tuple[int, int] | None:
    if e.kind == "contact_forms" and e.approach is not None:
        return (e.approach.cell_a, e.approach.cell_b)
    if e.kind == "point_releases" and e.piece is not None:
        top = topology_of(e.state.problem.cluster)
        return (top.kisses + top.pins)[e.piece].cells
    if e.kind == "contact_vanishes" and e.piece is not None:
        return topology_of(e.state.problem.cluster).piece_cells(e.piece)
    return None


def _shape_change(before: State, after: State) -> float:
    """How far the cells moved: the largest change of a cell's centroid (graphs differ, so not of x)."""
    from ._geometry import centroids

    return float(np.max(np.linalg.norm(centroids(before, 16) - centroids(after, 16), axis=1)))


_PRESSED = ("cells {} and {} press on each other at a point without adhering (a contact between them shrinks to zero, and "
            "without it they would overlap): the stable state has a point force between them, which this model does not represent")
PULLING = 1e-9  # a point contact whose force is below -PULLING (relative) pulls: it is released
TOUCHING = 1e-7  # arcs this close at a located touching event touch too (a symmetric cluster touches in several places at once)


def zip_point(state: State, k: int, half_length: float = 1e-2) -> State | None:
    """Whether point contact ``k`` (a kiss between cells, or a cell and its periodic image) would rather be a contact
    piece: the kiss released, a piece of length ``2 half_length`` seeded where the two arcs touch, and the descent.
    Returns the stable state that keeps the piece, or None if the piece shrinks back (or no stable state is found)."""
    from ._descent import Touching, VanishingPiece
    from ._topology import closest_approaches

    kisses = topology_of(state.problem.cluster).kisses
    if not 0 <= k < len(kisses):
        raise ValueError(f"point contact {k} does not exist (the state has {len(kisses)} between cells)")
    pair = {kisses[k].a, kisses[k].b}
    freed = release(state, "k", k)
    found = [a for a in closest_approaches(freed, 0.05) if {a.cell_a, a.cell_b} == pair]
    if not found:
        return None
    try:
        out = descend(attach(freed, found[0], half_length), gap=least_gap)
    except (VanishingPiece, Touching, SolverError):
        return None
    return out if out.index == 0 and least_gap(out) >= -1e-9 else None


def _attach_all(state: State, first) -> State:
    """Attach at ``first`` and at every other place where free arcs touch at the same load (to TOUCHING)."""
    from ._topology import closest_approaches

    carried = _joined(state, first)
    for _ in range(64):
        more = [a for a in closest_approaches(carried) if a.distance < TOUCHING]
        if not more:
            return carried
        carried = _joined(carried, more[0])
    return carried


def _joined(state: State, approach) -> State:
    """A contact piece where two free arcs touch, or a point contact where there is no room for one (the touching
    point lies within a contact's half length of a free arc's end: a contact would meet another at a point)."""
    try:
        return attach(state, approach)
    except SolverError:
        if not (0.0 < approach.u_a < 1.0) or (approach.cell_b >= 0 and not 0.0 < approach.u_b < 1.0):
            raise
        return touch(state, approach)


def _settle(state: State, newton_first: bool, max_changes: int = 12, released_pairs=(), joined_pairs=()) -> State:
    """The stable state a carried-over state relaxes to, the contact graph changing on the way if it must.

    Newton first where the change is expected to be continuous (a contact that has just detached), else a
    descent (a contact that has just formed zips open or lets go).  A large cluster (a sparse KKT system, where
    a descent step costs several factorisations and a Lanczos run) tries Newton first always; its state is taken only
    if it is stable, overlap-free and no point contact pulls, else the descent decides.  A contact that the descent shortens to zero
    detaches and the descent goes on on the new graph (a cell zipping onto one neighbour can let go of
    another); a free arc shortened to zero, or cells left overlapping, end it with the reason.
    """
    from ._descent import Touching, VanishingPiece

    released: set[tuple[int, int]] = set(released_pairs)
    joined: set[tuple[int, int]] = set(joined_pairs)
    pressed: set[tuple[int, int]] = set()
    for _ in range(max_changes):
        candidate = None
        if newton_first or not state.evaluation.system.dense:
            try:
                s = state.problem.solve(state.z, state.parameters, max_iter=20)
                forces = point_forces(s)
                pulls = not newton_first and len(forces) and forces.min() < 0  # a descent would release it: let it decide
                if s.index == 0 and least_gap(s) >= -1e-9 and not pulls:
                    candidate = s
            except SolverError:
                pass
        if candidate is None:
            try:
                candidate = descend(state, gap=least_gap, touch=0.1 * TOUCHING)
            except Touching as err:
                from ._topology import closest_approaches

                found = [a for a in closest_approaches(err.state) if a.distance < 10 * TOUCHING]
                if not found:
                    raise SolverError("cells touch during the relaxation but no touching pair is found", state=err.state) from None
                pair = tuple(sorted((found[0].cell_a, found[0].cell_b)))
                if pair in released or pair in pressed:  # they let go of a contact piece and press again: a point contact
                    if pair in pressed:
                        raise SolverError(_PRESSED.format(*(body_label(c) for c in pair)), state=err.state) from None
                    pressed.add(pair)
                    state = touch(err.state, found[0])
                    newton_first = True
                    continue
                joined.add(pair)
                state = _attach_all(err.state, found[0])
                newton_first = False
                continue
            except VanishingPiece as err:
                piece = state.problem.cluster.pieces[err.piece]
                if piece.kind == "free":
                    raise SolverError("a free arc closes while the cells relax (three cells would meet at a point)", state=err.state) from None
                pair = tuple(sorted(topology_of(err.state.problem.cluster).piece_cells(err.piece)))
                if pair in joined or pair in pressed:  # a contact just formed shrinks away while they press: a point contact
                    if pair in pressed:
                        raise SolverError(_PRESSED.format(*(body_label(c) for c in pair)), state=err.state) from None
                    pressed.add(pair)
                    state = detach(err.state, err.piece, point=True)
                    newton_first = True
                    continue
                released.add(pair)
                state = detach(err.state, err.piece)
                newton_first = False
                continue
        if least_gap(candidate) < -1e-9:
            raise SolverError("the relaxed state on the new contact graph has overlapping cells", state=candidate)
        forces = point_forces(candidate)
        if len(forces) and forces.min() < -PULLING * max(1.0, float(np.max(np.abs(forces)))):
            k = int(np.argmin(forces))  # a point contact that pulls: the bodies let go of each other there
            top = topology_of(candidate.problem.cluster)
            pair = tuple(sorted((top.kisses + top.pins)[k].cells))
            released.add(pair)
            state = release(candidate, "k", k) if k < len(top.kisses) else release(candidate, "p", k - len(top.kisses))
            newton_first = True
            continue
        return candidate
    raise SolverError(f"the contact graph changed {max_changes} times while the cells relaxed", state=state)


def _change_topology(e: Event, parameter: ParameterName, sense: float, remaining: list[float]):
    """The stable state on the new contact graph just past a topology event, or a :class:`Stop` saying why not.

    Returns ``(state, parameter value, energy released)``; the energy released is the old graph's energy minus the
    new state's, both at the new state's load (a relative :data:`BEYOND` past the event): the old graph's is carried
    there to first order, ``E + dE/dp (p_next - p)``, with ``dE/dp`` its load's conjugate force (envelope theorem), so
    a contact that vanishes continuously releases nothing, to ``O(BEYOND^2)``, rather than the work of the load step.
    """
    try:
        if e.kind == "point_releases":
            top = topology_of(e.state.problem.cluster)
            carried = release(e.state, "k", e.piece) if e.piece < len(top.kisses) else release(e.state, "p", e.piece - len(top.kisses))
        else:
            carried = detach(e.state, e.piece) if e.kind == "contact_vanishes" else _attach_all(e.state, e.approach)
    except SolverError as err:
        reason = StopReason.SEPARATED if isinstance(err, ComeApart) else StopReason.UNRESOLVED
        return Stop(reason, f"{e.kind.replace('_', ' ')} at {parameter} = {e.parameter:.10g}: {err}", e.parameter)
    failure = None
    for scale in (1.0, 1e-1, 1e-2):
        p_next = _beyond(e.parameter, sense, remaining, scale)
        at = carried.with_parameters(carried.parameters.with_value(parameter, p_next))
        pair = _event_cells(e)
        pairs = {"released_pairs": (tuple(sorted(pair)),)} if e.kind in ("contact_vanishes", "point_releases") and pair else \
                {"joined_pairs": (tuple(sorted(pair)),)} if pair else {}
        try:
            s = _settle(at, newton_first=e.kind in ("contact_vanishes", "point_releases"), **pairs)
        except SolverError as err:
            failure = err
            continue
        return s, p_next, e.energy + e.state.force(parameter) * (p_next - e.parameter) - s.energy
    return Stop(StopReason.UNRESOLVED, f"{e.kind.replace('_', ' ')} at {parameter} = {e.parameter:.10g}: no stable state on the new contact "
                f"graph ({failure})", e.parameter)


def _snap(near: State, modes: list[np.ndarray], parameter: ParameterName, value: float) -> State:
    """Where a sample goes when its stable branch ends (a fold) and no stable state is near: downhill from the event
    kicked along its critical modes, contacts detaching or attaching on the way (:func:`_settle`); the state of
    least energy.  Raises :class:`ComeApart` when every way down separates the cluster."""
    at = near.with_parameters(near.parameters.with_value(parameter, value))
    pr = near.problem
    n = pr.n_x + pr.n_q
    found, apart = [], None
    for m in modes[:2] or [np.zeros(n)]:
        m = m / max(float(np.max(np.abs(m))), 1e-300)
        for sign in (1.0, -1.0):
            z = at.z.copy()
            z[:n] += sign * 2e-2 * m
            if np.any(z[pr.system.EL] <= 0):
                continue
            try:
                found.append(_settle(pr.state(z, at.parameters), newton_first=False))
            except ComeApart as err:
                apart = err
            except SolverError:
                pass
    if found:
        return min(found, key=lambda s: s.energy)
    if apart is not None:
        raise apart
    raise SolverError(f"no stable state found at {parameter} = {value:.10g} downhill from the event", state=near)


def stabilised(state: State) -> State:
    """``state`` if it is stable, else the stable state it decays into (kicks along its unstable modes, descents)."""
    if state.index == 0:
        return state
    spec = state.spectrum(state.index)
    parameter = "volume" if state.parameters.spacing is None else "spacing"
    return _stabilise(state, [spec.modes[:, k] for k in range(spec.modes.shape[1])], parameter, state.parameters.value(parameter))


def _beyond(value: float, sense: float, remaining: list[float], scale: float = 1.0) -> float:
    """A load just past an event (relative :data:`BEYOND`), or the next target if that comes first.

    Far enough that the new branch's amplitude and lowest eigenvalue are resolved (its index is then
    reliable), near enough that no other transition is expected in between.
    """
    step = scale * BEYOND * max(1.0, abs(value))
    p_next = value + sense * step
    if remaining and (remaining[0] - value) * sense <= step:
        p_next = remaining[0]
    return p_next


NEAR_ZERO = 1e-3  # eigenvalues this close to zero at a located event are critical too (a pair split by rounding)


def _modes(event: Event) -> list[np.ndarray]:
    """Kick directions at an event: each critical mode (the crossing ones, and any other eigenvalue within
    :data:`NEAR_ZERO` of zero: a pair of a two-dimensional representation, split slightly) and, for two, their
    sum and difference (the branches of the two isotropy subgroups)."""
    try:
        spec = event.state.spectrum(max(event.crossing, 1) + 3)
    except SolverError:
        return []
    order = np.argsort(np.abs(spec.eigenvalues))
    k = max(max(event.crossing, 1), int(np.sum(np.abs(spec.eigenvalues) < NEAR_ZERO)))
    crit = spec.modes[:, order[:k]]
    out = [crit[:, j] for j in range(crit.shape[1])]
    if crit.shape[1] == 2:
        out += [crit[:, 0] + crit[:, 1], crit[:, 0] - crit[:, 1]]
    return out


def _switched_branches(event: Event, modes: list[np.ndarray], parameter: ParameterName, value: float,
                       options: ContinuationOptions) -> list[State]:
    """Stable states at ``parameter = value`` on the branches through a bifurcation: branch switching along each
    critical mode (both signs), then continuation along the new branch to ``value``.  Where the new branch is
    supercritical this is the continuous path; the energy landscape there is too flat for a descent."""
    if event.kind != "bifurcation":
        return []
    out: list[State] = []
    pr = event.state.problem
    opts = replace(options, targets=(value,), stop_at=frozenset({"fold", "bifurcation", "contact_vanishes", "free_arc_vanishes",
                                                                 "feasibility_edge"}), max_points=60)
    for m in modes:
        for sign in (1.0, -1.0):
            for eps in (1e-3, 1e-2):
                try:
                    first = switch_branch(pr, event, parameter, m, eps=eps, sign=sign, options=options)
                except SolverError:
                    continue
                if first.index != 0:
                    continue
                if abs(first.parameter - value) <= 1e-14 * max(1.0, abs(value)):
                    out.append(first.state)
                    break
                br = continuation(pr, first.state, parameter, opts, direction=1.0 if value > first.parameter else -1.0)
                if br.stop.reason is StopReason.REACHED and br.targets and br.targets[-1].index == 0:
                    out.append(br.targets[-1].state)
                    break
            if out and len(modes) == 1:
                return out  # a simple pitchfork: the mirror branch has the same energy
    if not out and len(modes) > 1:
        # a pair: the branches may leave along any combination; descents from the combinations decide below
        return out
    return out


def _stabilise(near: State, modes: list[np.ndarray], parameter: ParameterName, value: float, with_reference: bool = False,
               switched: list[State] | None = None):
    """The stable state at ``parameter = value`` that a sample at ``near`` goes to.

    Candidates: Newton from ``near`` itself, then, along each critical mode and its opposite, Newton from
    kicks of growing size (a supercritical branch is found this way, continuously) and, only where no kick
    gives a stable state, a descent from the kick.  A continuous candidate (close to ``near`` in shape and
    energy) is preferred; among several the one of least energy (mirror images tie; the first is kept).
    """
    at = near.with_parameters(near.parameters.with_value(parameter, value))
    pr = near.problem
    n = pr.n_x + pr.n_q
    candidates: list[State] = list(switched or [])
    tried = degenerate = 0

    def newton_from(z) -> State | None:
        try:
            s = pr.solve(z, at.parameters, max_iter=12)
        except SolverError:
            return None
        return s if s.index == 0 else None

    reference = None  # the state that continues ``near``'s branch at the new load, stable or not
    try:
        continued = pr.solve(at.z, at.parameters, max_iter=12)
        if continued.index == 0:
            candidates.append(continued)  # the branch ends here (or turns): Newton finds the stable one beyond
        elif float(np.max(np.abs(continued.x - near.x))) < 0.05:
            reference = continued.energy  # the followed branch goes on, unstable
    except SolverError:
        pass
    for m in ([] if candidates else modes):  # kicks only where branch switching found nothing
        m = m / max(float(np.max(np.abs(m))), 1e-300)
        for sign in (1.0, -1.0):
            found = None
            for eps in (3e-3, 1e-2, 3e-2):
                z = at.z.copy()
                z[:n] += sign * eps * m
                if np.any(z[pr.system.EL] <= 0):
                    continue
                found = newton_from(z)
                if found is not None:
                    break
            if found is None:
                tried += 1
                try:
                    found = descend(at, sign * m, 2e-2)
                except SolverError as err:
                    from ._descent import VanishingPiece

                    degenerate += isinstance(err, VanishingPiece) or "piece length" in str(err)
                    found = None
            if found is not None:
                candidates.append(found)
    if not candidates:
        try:
            candidates.append(descend(at))
        except SolverError:
            pass
    if not candidates:
        why = "; every descent from the critical modes ends where a piece's length reaches zero: the stable state beyond has " \
              "another contact graph (a contact detaches or a free arc closes)" if degenerate and degenerate == tried else ""
        raise SolverError(f"no stable state found at {parameter} = {value:.10g} near the event{why}", state=near)
    scale = max(1.0, abs(near.energy))
    continuous = [s for s in candidates if float(np.max(np.abs(s.x - near.x))) < 0.1 and abs(s.energy - near.energy) < 1e-3 * scale]
    pool = continuous or candidates
    best = min(s.energy for s in pool)
    chosen = next(s for s in pool if s.energy <= best + 1e-12 * scale)
    return (chosen, reference) if with_reference else chosen


@dataclass(frozen=True, eq=False)
class Barrier:
    """The energy a stable state needs to leave its branch before the fold where the branch ends.

    Past the fold the branch turns back as a saddle (index 1); at each load of the stable branch near the fold,
    ``height = saddle - stable`` is the barrier a perturbation must supply.  It vanishes at the fold as
    ``(p_fold - p)^(3/2)`` (the fold's normal form).
    """

    parameter: ParameterName
    fold: float
    values: np.ndarray  # loads on the stable branch, where the saddle branch is known
    stable: np.ndarray  # the stable branch's energies there
    saddle: np.ndarray  # the saddle branch's energies at the same loads

    @property
    def height(self) -> np.ndarray:
        return self.saddle - self.stable


def fold_barrier(state: State, parameter: ParameterName, *, direction: float = 1.0, reach: float = 0.05, step: float = 0.002) -> Barrier:
    """The barrier between the stable ``state`` and the fold ahead of it in ``parameter`` (``direction``).

    One continuation, contacts fixed, from ``state`` through the fold and back a distance ``reach`` on the
    saddle branch.  Both branches are smooth in ``s = sqrt(|p_fold - p|)`` (their energies have a square-root
    singularity in ``p``), so the saddle's energy is interpolated in ``s`` (cubic spline) at the stable
    branch's points.  Raises SolverError when no fold is met within the branch.
    """
    from scipy.interpolate import CubicSpline

    if state.index != 0:
        raise SolverError(f"fold_barrier starts from a stable state; this one has index {state.index}", state=state)
    sense = 1.0 if direction > 0 else -1.0
    p0 = state.parameters.value(parameter)
    bounds = (p0 - reach, np.inf) if sense > 0 else (-np.inf, p0 + reach)
    opts = ContinuationOptions(watch_contacts=False, max_points=600, step=step, max_step=5 * step, bounds=bounds)
    br = continuation(state.problem, state, parameter, opts, direction=sense)
    folds = br.of_kind("fold")
    if not folds:
        raise SolverError(f"no fold ahead of this stable state in {parameter} (branch ended: {br.stop.message})", state=br.last.state)
    pf = folds[0].parameter
    turn = next(i for i, bp in enumerate(br.points) if bp.dp_ds * sense < 0)
    ahead = [bp for bp in br.points[:turn] if bp.index == 0]
    back = []
    for bp in br.points[turn:]:
        if bp.index != 1:
            break
        back.append(bp)
    if len(back) < 4 or not ahead:
        raise SolverError(f"the saddle branch past the fold at {parameter} = {pf:.10g} is too short to interpolate", state=br.last.state)
    s_back = np.sqrt(np.abs(pf - np.array([bp.parameter for bp in back])))
    e_back = np.array([bp.state.energy for bp in back])
    order = np.argsort(s_back)
    s_back, e_back = s_back[order], e_back[order]
    keep = np.concatenate([[True], np.diff(s_back) > 1e-12])
    spline = CubicSpline(s_back[keep], e_back[keep])
    p_ahead = np.array([bp.parameter for bp in ahead])
    s_ahead = np.sqrt(np.abs(pf - p_ahead))
    inside = (s_ahead >= s_back[0]) & (s_ahead <= s_back[-1])
    return Barrier(parameter, pf, p_ahead[inside], np.array([bp.state.energy for bp in ahead])[inside], spline(s_ahead[inside]))
