"""Virtual experiments: a cell squeezed between plates, a doublet pulled apart (protocols ``plate_compression``,
``doublet_separation``), on the public engine with contacts (and plate contacts) free to form and break.

Forces come from the envelope theorem: the plate force ``F = -dE/dgap`` (> 0: the cell pushes the plates apart),
the pull ``F = dE/dseparation`` (> 0: the pipettes pull).  Every state is described with its stability (the
constrained Hessian's index, counted in full) and symmetry; the load test follows the stable branch unless the
protocol asks for the symmetric one.

The apparent surface tension is what an experimenter computes from the plate force with the 2D form of the
Laplace relation used for aggregates between plates (Foty et al. 1996): the plates press with the pressure
``F / B`` over the contact width ``B``, and a liquid drop that does not wet the plates has a free surface of
radius ``R1 = gap / 2``, so ``sigma_app = F R1 / B = F gap / (2 B)``.  For a liquid drop it equals the tension;
for an elastic cell it does not, and the report shows it beside the Laplace value from the exact pressure,
``dp gap / 2``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from ..discrete import (State, StopReason, body_label, cell_chain, cell_on_walls, cluster_start, extent, fold_barrier, follow, free_cell, plates,
                        pulled_apart, symmetry_of,
                        topology_of, with_walls)
from ..errors import SolverError
from ..protocols import ExperimentStudy
from ._study import arrangement_of


@dataclass(frozen=True)
class Frame:
    """Outlines of one state for the pictures: per cell a closed polyline, the contacts, where the plates are."""

    load: float
    cells: tuple[np.ndarray, ...]
    contacts: tuple[np.ndarray, ...]
    plates: tuple[float, ...]
    stable: bool
    force: float


@dataclass(frozen=True, eq=False)
class ExperimentResult:
    study: ExperimentStudy
    tables: dict[str, pd.DataFrame]
    values: dict[str, Any]
    frames: tuple[Frame, ...]
    failures: tuple[str, ...] = ()
    seconds: float = 0.0


def _frame(state: State, load: float, force: float) -> Frame:
    pr = state.problem
    cells = tuple(state.outline(c, 32) for c in range(pr.cell_count))
    pieces = [p for p, piece in enumerate(pr.cluster.pieces) if piece.kind in ("contact", "wall")]
    contacts = tuple(pr.system.positions(state.x, p, (0.0, 0.0), state.lattice, np.linspace(0, 1, 12)) for p in pieces)
    plates = tuple(pr.wall_offset(state.parameters, w) * w_.normal[1] for w, w_ in enumerate(pr.cluster.walls))
    return Frame(load, cells, contacts, plates, state.index == 0, force)


def _row(state: State) -> dict[str, Any]:
    top = topology_of(state.problem.cluster)
    lengths = state.piece_lengths
    pr = state.problem
    return {"energy": state.energy, "index": state.index, "stable": state.index == 0, "symmetry": symmetry_of(state).name,
            "dp": float(np.mean(state.pressure_differences)), "graph": top.describe(),
            "contact_length": float(sum(lengths[p] for p in pr.contacts)) if pr.contacts else 0.0,
            "plate_contact": float(np.mean(lengths[list(pr.cluster.wall_pieces)])) if pr.cluster.wall_pieces else 0.0}


def _events(path, load: str) -> list[dict[str, Any]]:
    out = []
    for tr in path.transitions:
        cells = "" if tr.cells is None else "-".join(body_label(c) for c in tr.cells)
        out.append({"kind": tr.kind, "action": tr.action, load: tr.parameter, "bodies": cells, "energy_before": tr.energy_before,
                    "energy_after": tr.energy_after, "index_before": tr.index_before, "index_after": tr.index_after})
    return out


def _unloaded(study: ExperimentStudy, order: int) -> tuple[State | None, float, float, float]:
    """The unloaded sample (None for one cell: its start is made between the plates), its height H0, width W0 and
    the height of its middle."""
    if study.cluster is None:
        free = free_cell(study.reduced_volume, order)
        sample = None
    else:
        start = cluster_start(arrangement_of(study.cluster), study.omega, order)
        path = follow(start, "volume", [study.reduced_volume], topology="free")
        if path.stop.reason != StopReason.REACHED:
            raise SolverError(f"the cluster could not be brought to v = {study.reduced_volume:g}: {path.stop.message}")
        free = sample = path.points[-1].state
    (_, _, y0), (_, _, y1) = extent(free, (0.0, 1.0))
    (_, _, x0), (_, _, x1) = extent(free, (1.0, 0.0))
    return sample, y1 - y0, x1 - x0, 0.5 * (y0 + y1)


def unloaded_height(study: ExperimentStudy) -> float:
    """The height H0 of a plate_compression's sample before the plates touch it (its load is the strain 1 - h/H0)."""
    return _unloaded(study, study.nodes_per_piece - 1)[1]


def _plate(study: ExperimentStudy) -> ExperimentResult:
    order = study.nodes_per_piece - 1
    sample, h0, w0, centre = _unloaded(study, order)
    gaps = [h0 * (1.0 - e) for e in study.load]
    if sample is None:
        start = cell_on_walls(study.reduced_volume, order, gap=gaps[0], wall_adhesion=study.plate_adhesion)
        legs = (("compression", gaps[1:]), ("release", [1.999]))
    else:  # the plates close in from just outside the cluster; the cells touch them on the way (contact events)
        start = with_walls(sample, plates(centre), gap=h0 * 1.002, wall_adhesion=study.plate_adhesion)
        legs = (("compression", gaps),)
    rows, frames, stops, events = [], [], [], []
    for leg, targets in legs:
        path = follow(start, "gap", list(targets), topology="free")
        events += [{"leg": leg, **e} for e in _events(path, "gap")]
        stops.append({"leg": leg, "reason": path.stop.reason.name, "gap": path.stop.parameter, "message": path.stop.message})
        if leg != "compression":
            continue
        states = ([start] if sample is None else []) + [bp.state for bp in path.points if bp.target]
        for st in states:
            g = st.parameters.gap
            F = -st.force("gap")
            r = _row(st)
            B = r["plate_contact"]
            rows.append({"strain": 1.0 - g / h0, "gap": g, "force": F, **r,
                         "apparent_tension": F * g / (2 * B) if B > 0 else math.nan, "laplace_tension": r["dp"] * g / 2})
            frames.append(_frame(st, g, F))
    table = pd.DataFrame(rows)
    if len(table) >= 3:  # tangent modulus: 2D stress F / W0 against the strain, central differences
        table["tangent_modulus"] = np.gradient(table["force"].to_numpy() / w0, table["strain"].to_numpy())
    values: dict[str, Any] = {"unloaded_height": h0, "unloaded_width": w0}
    stable = table[table["stable"]] if len(table) else table
    if "tangent_modulus" in table and len(stable):
        last = stable.iloc[-1]
        values["tangent_modulus_at_largest_strain"] = float(last["tangent_modulus"])
        values["largest_strain"] = float(last["strain"])
    if len(table):
        values["max_force"] = float(table["force"].max())
    tables = {"states": table, "events": pd.DataFrame(events, columns=["leg", "kind", "action", "gap", "bodies", "energy_before", "energy_after",
                                                                       "index_before", "index_after"]),
              "stops": pd.DataFrame(stops)}
    return ExperimentResult(study, tables, values, tuple(frames))


def _pull(study: ExperimentStudy) -> ExperimentResult:
    """A doublet (doublet_separation) or any cluster (cluster_pull) held at its two extreme free arcs along x and pulled."""
    order = study.nodes_per_piece - 1
    arr = cell_chain(2) if study.cluster is None else arrangement_of(study.cluster)
    start = cluster_start(arr, study.omega, order)
    v = study.reduced_volume
    if abs(start.parameters.volume - v) > 1e-12:
        to_v = follow(start, "volume", [v], topology="free")
        if to_v.stop.reason != StopReason.REACHED:
            raise SolverError(f"the doublet could not be brought to v = {v:g}: {to_v.stop.message}")
        start = to_v.points[-1].state
    held = pulled_apart(start)
    held = held.problem.solve(held.z, held.parameters)
    d0 = held.parameters.separation
    targets = [d0 + e for e in study.load]
    path = follow(held, "separation", targets, topology="free", branch=study.branch)
    rows, frames = [], []
    for st in [held] + [bp.state for bp in path.points if bp.target]:
        d = st.parameters.separation
        F = st.force("separation")
        rows.append({"extension": d - d0, "separation": d, "force": F, **_row(st)})
        frames.append(_frame(st, d - d0, F))
    table = pd.DataFrame(rows)
    events = [{"leg": "pull", **e} for e in _events(path, "separation")]
    for e in events:
        e["extension"] = e["separation"] - d0
    stops = [{"leg": "pull", "reason": path.stop.reason.name, "separation": path.stop.parameter, "extension": path.stop.parameter - d0,
              "message": path.stop.message}]
    values: dict[str, Any] = {"rest_separation": d0, "rest_energy": held.energy}
    tables_extra: dict[str, pd.DataFrame] = {}
    det = [tr for tr in path.transitions if tr.kind == "contact_vanishes"]
    failed = [tr for tr in path.transitions if tr.cells is not None and (tr.kind == "contact_vanishes" or tr.action == "stopped")]
    if failed:
        values["first_failure"] = "-".join(body_label(c) for c in failed[0].cells)
        values["first_failure_extension"] = failed[0].parameter - d0
        values["first_failure_kind"] = "snap at a fold" if failed[0].kind == "fold" else "contact length reaches zero"
        if failed[0].kind == "fold":
            snap = _snap_barrier(path, failed[0].parameter, d0)
            if snap is not None:
                tables_extra["snap_barrier"] = snap
                values["snap_barrier_coefficient"] = float(np.median(snap["barrier"] / snap["to_fold"] ** 1.5))
    if path.stop.reason == StopReason.SEPARATED:
        values["detachment_extension"] = path.stop.parameter - d0
        if det:
            values["detachment_force"] = float(det[-1].before.force("separation"))
    # the pull-off force: the largest force on the followed path (the targets and the located detachment)
    forces = list(table["force"]) + ([values["detachment_force"]] if "detachment_force" in values else [])
    values["pull_off_force"] = float(max(forces)) if forces else None
    tables = {"states": table, "events": pd.DataFrame(events), "stops": pd.DataFrame(stops), **tables_extra}
    return ExperimentResult(study, tables, values, tuple(frames))


def _snap_barrier(path, fold: float, d0: float) -> pd.DataFrame | None:
    """The barrier before the fold where the pulled sample snaps (:func:`virtlab.discrete.fold_barrier`), from the
    last stable state of the path within 0.02 of the fold; None if there is none or the saddle branch is not found."""
    near = [bp for bp in path.points if bp.index == 0 and fold - 0.02 < bp.parameter < fold - 1e-4]
    if not near:
        return None
    try:
        b = fold_barrier(near[-1].state, "separation", step=0.001)
    except SolverError:
        return None
    return pd.DataFrame({"extension": b.values - d0, "to_fold": b.fold - b.values, "barrier": b.height})


def run_experiment(study: ExperimentStudy) -> ExperimentResult:
    """Run a virtual experiment protocol (``plate_compression`` or ``doublet_separation``).

    With a ``units:`` block every table gains SI columns (``force_N``, ``gap_m``, ``extension_m`` ...) and ``values``
    SI entries (``pull_off_force_N`` ...), by the scales of :class:`virtlab.units.UnitSystem`: forces ``kappa/R_cell^2``
    (N; in the slab form ``kappa = k_b d``, the force on the whole slab), lengths ``R_cell`` (m).
    """
    started = time.perf_counter()
    res = _plate(study) if study.kind == "plate_compression" else _pull(study)
    tables, values = res.tables, res.values
    if study.units is not None:  # SI columns and values beside the dimensionless ones (virtlab.units)
        from ..units import unit_system

        system = unit_system(study.units)
        tables = {name: system.with_si(frame) for name, frame in tables.items()}
        values = {**values, **system.si_values(values)}
    return ExperimentResult(res.study, tables, values, res.frames, res.failures, time.perf_counter() - started)
