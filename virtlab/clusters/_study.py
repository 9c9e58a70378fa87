"""Running a cluster study (protocol ``cluster_scan``): build the arrangement, scan each omega, collect tables."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from ..discrete import Arrangement, State, cell_chain, cluster_start, follow, from_centres, hexagonal_stack, square_stack, symmetry_of
from ..errors import SolverError
from ..protocols import ClusterStudy
from ._scan import Scan, barriers, chain_shape, describe, other_minima, scan


def arrangement_of(spec: dict[str, Any]) -> Arrangement:
    shape = spec["shape"]
    if shape == "chain":
        return cell_chain(spec["cells"])
    if shape == "square":
        return square_stack(spec["size"])
    if shape == "hexagonal":
        return hexagonal_stack(spec["rings"])
    return from_centres(spec["centres"], contacts=spec.get("contacts"), radii=spec.get("radii"))


@dataclass(frozen=True)
class ShapeRecord:
    """Outlines of a state for the figures: per cell a closed polyline, per contact a polyline."""

    omega: float
    reduced_volume: float
    leg: str
    cells: tuple[np.ndarray, ...]
    contacts: tuple[np.ndarray, ...]
    symmetry: str
    stable: bool


def _record(state: State, leg: str) -> ShapeRecord:
    pr = state.problem
    cells = tuple(state.outline(c, 24) for c in range(pr.cell_count))
    contacts = tuple(pr.system.positions(state.x, p, (0.0, 0.0), state.lattice, np.linspace(0, 1, 12)) for p in pr.contacts)
    from ..discrete import symmetry_of

    return ShapeRecord(state.parameters.adhesion, state.parameters.volume, leg, cells, contacts, symmetry_of(state).name, state.index == 0)


@dataclass(frozen=True, eq=False)
class ClusterResult:
    study: ClusterStudy
    arrangement: Arrangement
    tables: dict[str, pd.DataFrame]
    values: dict[str, Any]
    shapes: tuple[ShapeRecord, ...]
    failures: tuple[str, ...] = ()
    seconds: float = 0.0
    scans: dict = field(default_factory=dict, repr=False)


def _energy_minima(rows: pd.DataFrame) -> list[tuple[float, float, bool]]:
    """The local minima of the stable scan's energy in v, ``(v, E, same_graph)``, by the envelope theorem: dE/dv =
    -pi sum dp_c rises through zero between two targets; v by linear interpolation of dE/dv, E by the cubic Hermite
    interpolant of E and dE/dv there.  ``same_graph`` is False where the contact graph changes between the two
    targets: the minimum is there, but it may be a kink at the event rather than where the interpolation puts it."""
    rows = rows[(rows["leg"] == "scan") & rows["stable"]].sort_values("reduced_volume")
    if len(rows) < 3:
        return []
    v, d, e = (rows[c].to_numpy() for c in ("reduced_volume", "dE_dv", "energy"))
    graph = rows["graph"].to_numpy()
    out = []
    for i in range(len(v) - 1):
        if not d[i] <= 0 < d[i + 1]:
            continue
        h = v[i + 1] - v[i]
        t = -d[i] / (d[i + 1] - d[i])
        h00, h10, h01, h11 = 2 * t**3 - 3 * t**2 + 1, t**3 - 2 * t**2 + t, -2 * t**3 + 3 * t**2, t**3 - t**2
        out.append((float(v[i] + t * h), float(h00 * e[i] + h10 * h * d[i] + h01 * e[i + 1] + h11 * h * d[i + 1]),
                    bool(graph[i] == graph[i + 1])))
    return out


RESOLUTION_OFFSETS = (-6, -4, -2, 0, 4, 8)  # nodes per piece relative to the study's, for the resolution table


def _started_at(arr: Arrangement, omega: float, order: int, volume: float) -> State:
    """The cluster at ``volume``: the direct start, or (where Newton from the cut circles fails, e.g. a long chain at
    large omega) the default start continued in v on its contact graph."""
    try:
        return cluster_start(arr, omega, order, volume=volume)
    except SolverError:
        path = follow(cluster_start(arr, omega, order), "volume", [volume], topology="fixed")
        if not path.stop.success:
            raise SolverError(f"not reached at this resolution: {path.stop.message}") from None
        return path.targets[-1].state


START_ROUTES = {
    "direct": "the cells start as circles cut by their common chords and are solved in one Newton with each cell's area fixed "
              "at the first reduced volume (a stable state there)",
    "free-area": "the cells start as circles cut by their common chords, relax without area constraint, then with each cell's "
                 "area fixed and brought to one reduced volume",
}


def _study_start(arr: Arrangement, omega: float, order: int, first: float) -> tuple[State, str]:
    """Where a scan starts: the cluster solved directly at the first target ``first`` when that state is stable,
    else the free-area start (:func:`cluster_start` without a volume), which the scan follows to ``first``.

    The direct route is the one for square stacks and large clusters: their free-area state is unstable (a
    5 x 5 stack's has index 9) and far from the fixed-area one, and finding the stable state it decays into
    takes a descent along each unstable mode and its opposite.  Where the direct state is a saddle, or Newton from the cut
    circles fails (a long chain at large omega), the scan takes the other route and the follow decides.
    """
    try:
        direct = cluster_start(arr, omega, order, volume=first)
    except SolverError:
        direct = None
    if direct is not None and direct.index == 0:
        return direct, "direct"
    return cluster_start(arr, omega, order), "free-area"


def resolution_table(arr: Arrangement, omega: float, volume: float, nodes: int) -> pd.DataFrame:
    """The same state at several resolutions: the cluster started directly at ``volume`` (one fixed-area Newton
    from the cut circles, so each resolution finds the state of the start's symmetry; :func:`_started_at`), its energy, index and
    symmetry, and the change from the finest.  Spectral convergence shows as changes falling geometrically."""
    rows = []
    for n in sorted({max(5, nodes + k) for k in RESOLUTION_OFFSETS}):
        t = time.perf_counter()
        try:
            st = _started_at(arr, omega, n - 1, volume)
        except SolverError as err:
            rows.append({"nodes_per_piece": n, "energy": math.nan, "index": None, "symmetry": "", "seconds": time.perf_counter() - t,
                         "note": str(err)[:120]})
            continue
        rows.append({"nodes_per_piece": n, "energy": st.energy, "index": st.index, "symmetry": symmetry_of(st).name,
                     "seconds": time.perf_counter() - t, "note": ""})
    table = pd.DataFrame(rows)
    finest = table["energy"].dropna()
    table["change_from_finest"] = (table["energy"] - finest.iloc[-1]).abs() if len(finest) else math.nan
    return table


def run_cluster_study(study: ClusterStudy) -> ClusterResult:
    started = time.perf_counter()
    arr = arrangement_of(study.cluster)
    order = study.nodes_per_piece - 1
    state_rows, event_rows, stop_rows, hyst_rows, eq_rows = [], [], [], [], []
    shapes: list[ShapeRecord] = []
    failures: list[str] = []
    scans: dict[float, Scan] = {}
    routes: dict[float, str] = {}
    for w in study.omega:
        try:
            start, route = _study_start(arr, w, order, study.reduced_volume[0])
            routes[w] = route
        except SolverError as err:
            failures.append(f"omega = {w:g}: {err}")
            continue
        sc = scan(start, study.reduced_volume, back=study.back)
        scans[w] = sc
        for (leg, v), st in sc.states.items():
            row = {"omega": w, "leg": leg, "target": v, **describe(st), "dE_dv": st.force("volume")}
            if study.cluster["shape"] == "chain":
                row.update(chain_shape(st))
            state_rows.append(row)
            if leg == "scan":
                shapes.append(_record(st, leg))
            if study.equilibria and leg == "scan":
                minima = other_minima(st, study.equilibria, copies=True)
                joined = barriers(minima) if study.barriers and len(minima) > 1 else [{} for _ in minima]
                for m, b in zip(minima, joined):
                    eq_rows.append({"omega": w, "reduced_volume": v, "source": m.source, "copy_of": m.copy_of,
                                    **{k: val for k, val in describe(m.state).items() if k not in ("reduced_volume", "omega")},
                                    "above_followed": m.state.energy - st.energy, **b})
        event_rows += [{"omega": w, **e} for e in sc.events()]
        stop_rows += [{"omega": w, **s} for s in sc.stops()]
        hyst_rows += [{"omega": w, **h} for h in sc.hysteresis()]
    tables = {
        "states": pd.DataFrame(state_rows),
        "events": pd.DataFrame(event_rows, columns=["omega", "leg", "kind", "action", "reduced_volume", "cells", "energy_before",
                                                    "energy_after", "released", "index_before", "index_after", "crossing",
                                                    "volume_after", "graph_after"]),
        "stops": pd.DataFrame(stop_rows, columns=["omega", "leg", "reason", "reduced_volume", "message"]),
    }
    if study.back:
        tables["hysteresis"] = pd.DataFrame(hyst_rows, columns=["omega", "reduced_volume", "energy_out", "energy_back", "symmetry_out",
                                                                "symmetry_back", "graph_out", "graph_back"])
    if study.equilibria:
        tables["equilibria"] = pd.DataFrame(eq_rows)
    tables["resolution"] = resolution_table(arr, study.omega[0], max(study.reduced_volume), study.nodes_per_piece)
    values: dict[str, Any] = {"cells": arr.cells, "contacts_at_start": len(arr.contacts), "start": routes}
    states = tables["states"]
    if len(states):
        for w in study.omega:
            sub = states[states["omega"] == w]
            if len(sub):
                minima = _energy_minima(sub)
                values[f"energy_minima[{w:g}]"] = minima
                values[f"energy_minimum_volume[{w:g}]"] = min(minima, key=lambda m: m[1])[0] if minima else None
    return ClusterResult(study, arr, tables, values, tuple(shapes), tuple(failures), time.perf_counter() - started, scans)
