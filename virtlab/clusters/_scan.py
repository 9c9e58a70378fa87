"""Scans of a finite cluster in its reduced volume, contacts free to form and break, on the public engine.

:func:`scan` follows the stable state (:func:`virtlab.discrete.follow` with ``topology="free"``) through a
list of reduced volumes, optionally back again (hysteresis: the contact graph on the way back is compared
with the way out), and describes every state it lands on (:func:`describe`).  :func:`other_minima`
searches for further stable states at one load: kicks along the softest modes, descents that respect
the cells' non-overlap, duplicates removed by energy, contact graph and symmetry (or kept, marked as copies:
states the symmetry maps onto each other).  :func:`barriers` joins each minimum to its nearest other one by a
minimum-energy path (:func:`virtlab.discrete.minimum_energy_path`) and reports the saddle between them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..discrete import (
    IntermediateMinimum,
    Path,
    State,
    StopReason,
    Touching,
    VanishingPiece,
    centroids,
    descend,
    follow,
    least_gap,
    metric,
    minimum_energy_path,
    overlap_depth_of,
    symmetry_of,
    topology_of,
)
from ..errors import SolverError


def _gap(state: State, reach: float = 0.25) -> float:
    g = least_gap(state, reach)
    return math.inf if g >= reach else g  # inf: no free arcs of different cells within reach of each other


def describe(state: State) -> dict:
    """One row about a state: energy, stability (index counted in full, lowest eigenvalue), symmetry, contacts."""
    pr = state.problem
    try:
        lowest = float(state.spectrum(1).eigenvalues[0])
    except SolverError:
        lowest = math.nan
    sym = symmetry_of(state)
    lengths = state.contact_lengths
    free = [p for p, piece in enumerate(pr.cluster.pieces) if piece.kind == "free"]
    dp = state.pressure_differences
    return {
        "reduced_volume": state.parameters.volume,
        "omega": state.parameters.adhesion,
        "energy": state.energy,
        "energy_per_cell": state.energy_per_cell,
        "index": state.index,
        "stable": state.index == 0,
        "lowest_eigenvalue": lowest,
        "symmetry": sym.name,
        "asymmetry": sym.asymmetry,
        "contacts": len(lengths),
        "shortest_contact": float(np.min(lengths)) if len(lengths) else math.nan,
        "shortest_free_arc": float(np.min(state.piece_lengths[free])) if free else math.nan,
        "least_gap": _gap(state),
        "overlap": overlap_depth_of(state),
        "dp_min": float(np.min(dp)),
        "dp_max": float(np.max(dp)),
        "graph": topology_of(pr.cluster).describe(),
    }


@dataclass(frozen=True)
class Leg:
    """One monotone part of a scan: the path and what it was for (``approach``, ``scan`` or ``back``)."""

    role: str
    path: Path


@dataclass(frozen=True)
class Scan:
    start: State
    legs: tuple[Leg, ...]
    targets: tuple[float, ...]
    states: dict = field(default_factory=dict)  # (role, v) -> State landed on

    def rows(self) -> list[dict]:
        out = []
        for (role, v), st in self.states.items():
            row = {"leg": role, "target": v, **describe(st)}
            out.append(row)
        return out

    def events(self) -> list[dict]:
        out = []
        for leg in self.legs:
            for tr in leg.path.transitions:
                out.append({"leg": leg.role, "kind": tr.kind, "action": tr.action, "reduced_volume": tr.parameter,
                            "cells": "" if tr.cells is None else f"{tr.cells[0]}-{tr.cells[1]}",
                            "energy_before": tr.energy_before, "energy_after": tr.energy_after, "released": tr.released,
                            "index_before": tr.index_before, "index_after": tr.index_after, "crossing": tr.crossing,
                            "volume_after": tr.parameter_after, "graph_after": tr.graph or ""})
        return out

    def stops(self) -> list[dict]:
        return [{"leg": leg.role, "reason": leg.path.stop.reason.name, "reduced_volume": leg.path.stop.parameter,
                 "message": leg.path.stop.message} for leg in self.legs]

    def hysteresis(self) -> list[dict]:
        """Targets visited on the way out and back whose contact graphs (or symmetry) differ."""
        out = []
        for (role, v), st in self.states.items():
            if role != "back" or ("scan", v) not in self.states:
                continue
            there = self.states[("scan", v)]
            g_out, g_back = topology_of(there.problem.cluster).describe(), topology_of(st.problem.cluster).describe()
            s_out, s_back = symmetry_of(there).name, symmetry_of(st).name
            if g_out != g_back or s_out != s_back or abs(there.energy - st.energy) > 1e-8 * max(1.0, abs(st.energy)):
                out.append({"reduced_volume": v, "energy_out": there.energy, "energy_back": st.energy, "symmetry_out": s_out,
                            "symmetry_back": s_back, "graph_out": g_out, "graph_back": g_back})
        return out


def scan(start: State, volumes, *, back: bool = False) -> Scan:
    """Follow the stable state of ``start`` to the first of ``volumes``, through all of them, and back if asked."""
    targets = [float(v) for v in volumes]
    legs: list[Leg] = []
    states: dict = {}

    def run(role: str, state: State, values: list[float]) -> State | None:
        if not values:
            return state
        path = follow(state, "volume", values, topology="free")
        legs.append(Leg(role, path))
        for bp in path.targets:
            states[(role, round(bp.parameter, 12))] = bp.state
        if path.stop.reason is StopReason.REACHED and path.targets:
            return path.targets[-1].state
        return None

    first = run("approach", start, targets[:1])
    if first is None:
        return Scan(start, tuple(legs), tuple(targets), states)
    states[("scan", round(targets[0], 12))] = states.pop(("approach", round(targets[0], 12)))
    last = run("scan", first, targets[1:])
    if back and last is not None and len(targets) > 1:
        run("back", last, targets[-2::-1])
    return Scan(start, tuple(legs), tuple(targets), states)


@dataclass(frozen=True)
class Minimum:
    state: State
    source: str  # how it was found
    copy_of: str = ""  # the source of a minimum this one is a symmetric copy of (same graph, symmetry and energy)


SEARCH_FLOOR = 0.1  # the search's descents: saddle-free steps throughout, with this floor (see descend's newton=False)


def other_minima(state: State, modes: int = 4, amplitudes=(0.05, 0.15, 0.6), *, copies: bool = False) -> list[Minimum]:
    """Distinct stable states near ``state`` at its load: the state itself, and descents from kicks along its
    ``modes`` softest modes (both signs, each amplitude) that keep the cells apart (a kick into a contact
    stops there); the descents are saddle-free throughout, which travel further than Newton steps.  States with the
    same contact graph and symmetry and energy within 1e-9 (relative) are the same state or copies of one another
    that the cluster's symmetry maps onto each other: with ``copies`` the copies found at another place are kept
    (``copy_of`` names the first), else removed.  Sorted by energy."""
    found = [Minimum(state, "followed")]
    if modes <= 0:
        return found
    try:
        spec = state.spectrum(modes)
    except SolverError:
        return found
    for k in range(spec.modes.shape[1]):
        m = spec.modes[:, k] / max(float(np.max(np.abs(spec.modes[:, k]))), 1e-300)
        for amp in amplitudes:
            for sign in (1.0, -1.0):
                try:
                    s = descend(state, sign * m, amp, gap=least_gap, floor=SEARCH_FLOOR, newton=False)
                except (Touching, VanishingPiece, SolverError):
                    continue
                if s.index == 0 and least_gap(s) >= -1e-9:
                    found.append(Minimum(s, f"kick {'+' if sign > 0 else '-'}{amp:g} along mode {k}"))
    return _distinct(found, copies)


SAME_PLACE = 1e-6  # distance (metric G, relative to the state's size) below which two minima are one state


def _distance(a: State, b: State) -> float:
    """The distance between two states of one problem in the metric G of the pieces (inf for different problems)."""
    pa, pb = a.problem, b.problem
    if pa is not pb and (pa.n_x + pa.n_q != pb.n_x + pb.n_q or pa.m != pb.m
                         or topology_of(pa.cluster).describe() != topology_of(pb.cluster).describe()):
        return math.inf
    w = metric(a)
    d = a.z[: len(w)] - b.z[: len(w)]
    return float(np.sqrt(d @ (w * d)))


def _distinct(minima: list[Minimum], copies: bool = False) -> list[Minimum]:
    """Remove duplicates (the first found is kept: the followed state before any kicked copy of it); with
    ``copies``, keep the symmetric copies that are at another place, each marked with the first one's source."""
    out: list[Minimum] = []
    for m in minima:
        key = (topology_of(m.state.problem.cluster).describe(), symmetry_of(m.state).name)
        same = [o for o in out if (topology_of(o.state.problem.cluster).describe(), symmetry_of(o.state).name) == key
                and abs(o.state.energy - m.state.energy) <= 1e-9 * max(1.0, abs(m.state.energy))]
        if not same:
            out.append(m)
        elif copies and all(_distance(o.state, m.state) > SAME_PLACE * math.sqrt(float(np.sum(metric(m.state)))) for o in same):
            out.append(Minimum(m.state, m.source, same[0].copy_of or same[0].source))
    return sorted(out, key=lambda m: m.state.energy)


def barriers(minima: list[Minimum], gap=least_gap) -> list[dict]:
    """For each minimum, the nearest other one (metric G) with the same contact graph, and the barrier between them:
    the saddle of the minimum-energy path that joins them (index 1, verified; its descents reach both).  One row
    per minimum: ``nearest`` (its source), ``distance``, ``barrier`` (``E(saddle) - E(this)``), ``saddle_energy``,
    ``saddle_symmetry`` and ``barrier_note`` (why no barrier, when there is none).  Each pair is joined once."""
    paths: dict[tuple[int, int], tuple] = {}
    rows = []
    for i, m in enumerate(minima):
        others = [(_distance(m.state, o.state), j) for j, o in enumerate(minima) if j != i]
        others = [(d, j) for d, j in others if math.isfinite(d)]
        row = {"nearest": "", "distance": math.nan, "barrier": math.nan, "saddle_energy": math.nan, "saddle_symmetry": "",
               "barrier_note": "no other minimum of this contact graph was found"}
        if others:
            d, j = min(others)
            key = (min(i, j), max(i, j))
            if key not in paths:
                try:
                    path = minimum_energy_path(minima[key[0]].state, minima[key[1]].state, gap=gap)
                    paths[key] = (path.saddle, "")
                except IntermediateMinimum as err:
                    paths[key] = (None, f"the path passes another minimum (E = {err.state.energy:.10g})")
                except SolverError as err:
                    paths[key] = (None, str(err).split(";")[0][:160])
            saddle, note = paths[key]
            row.update(nearest=minima[j].source, distance=d, barrier_note=note)
            if saddle is not None:
                row.update(barrier=saddle.energy - m.state.energy, saddle_energy=saddle.energy, saddle_symmetry=symmetry_of(saddle).name)
        rows.append(row)
    return rows


def chain_shape(state: State) -> dict:
    """For a chain of cells: the amplitude (largest distance of a centroid from the end-to-end line) and the number of
    sign changes of the centroids' offsets (half-periods of a wave)."""
    c = centroids(state, 16)
    axis = c[-1] - c[0]
    length = float(np.linalg.norm(axis))
    normal = np.array([-axis[1], axis[0]]) / length
    off = (c - c[0]) @ normal
    signs = np.sign(off[np.abs(off) > 1e-6 * length])
    changes = int(np.sum(signs[1:] != signs[:-1])) if len(signs) > 1 else 0
    return {"amplitude": float(np.max(np.abs(off))), "sign_changes": changes, "end_to_end": length}
