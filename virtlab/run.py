"""The run: a Protocol driven through a Solver, measured into pandas tables (PyBaMM's ``Simulation``).

``run(protocol)`` returns a :class:`Result` with three DataFrames of fixed schema:

* ``curve``: one row per relaxation, with the index (unstable directions) and stability of each state
  (see :data:`CURVE_COLUMNS`);
* ``summary``: one row per omega (see :data:`virtlab.measure.SUMMARY_COLUMNS`);
* ``events``: one row per transition met along the load (bifurcations, folds, pull-off; see :data:`EVENT_COLUMNS`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import pandas as pd

from . import measure
from .errors import InputError, SolverError
from .protocols import Protocol
from .scene import Scene
from .solvers import AnalyticSolver, CellStates, LoadTest, Shape, Solver, get_solver

CURVE_COLUMNS = (
    "lattice",
    "omega",
    "reduced_volume",
    "R",
    "strain",
    "area_strain",
    "energy",
    "force",
    "pressure",
    "stiffness",
    "contact_length",
    "H",
    "line_tension",
    "pressure_difference",
    "min_eigenvalue",
    "index",
    "stable",
    "failure_point",
)

EVENT_COLUMNS = (
    "lattice",
    "omega",
    "kind",
    "action",
    "R",
    "strain",
    "area_strain",
    "energy_before",
    "R_after",
    "energy_after",
    "released",
    "index_before",
    "index_after",
    "crossing",
    "description",
)


@dataclass(frozen=True)
class SceneRun:
    """Everything computed for one scene (one omega)."""

    scene: Scene
    test: LoadTest
    summary: measure.Summary

    @property
    def states(self) -> CellStates:
        return self.test.states

    @property
    def shapes(self) -> tuple[Shape, ...]:
        return self.test.shapes

    @property
    def stopped_at_failure(self) -> bool:
        return self.test.cut

    @property
    def reaches_failure(self) -> bool:
        return self.test.reaches_failure


@dataclass(frozen=True)
class Result:
    """A finished protocol run: ``curve`` (one row per state), ``summary`` (one row per scene), ``events``."""

    protocol: Protocol
    solver_name: str
    runs: tuple[SceneRun, ...]
    curve: pd.DataFrame
    summary: pd.DataFrame
    events: pd.DataFrame
    notes: tuple[str, ...]
    wall_time: float


def choose_solver(protocol: Protocol) -> Solver:
    """``auto`` is the analytic cell where it is exact (Delta p = 0), the discrete solver otherwise."""
    name = protocol.solver
    if name == "auto":
        name = "analytic" if protocol.reduced_volume is None else "discrete"
    options = dict(protocol.solver_options)
    if name == "discrete":
        options.setdefault("branch", protocol.branch)
    try:
        return get_solver(name, **options)
    except (TypeError, ValueError) as exc:
        raise InputError("solver_options", f"not accepted by the {name} solver: {exc}") from None


def run(protocol: Protocol, solver: Solver | None = None) -> Result:
    """Run every scene of the protocol and measure it.

    Raises
    ------
    InputError
        for a load that no state can satisfy (below the compressed limit, or a single state past failure).
    SolverError
        when a relaxation fails; the message says at which omega and spacing.
    """
    started = time.perf_counter()
    solver = solver or choose_solver(protocol)
    runs, frames, event_frames, notes = [], [], [], []
    for scene in protocol.scenes():
        try:
            test = solver.load_test(scene, protocol.load, shapes=protocol.output.shapes)
        except SolverError as exc:
            raise SolverError(f"omega = {scene.adhesion:g}: {exc}", residual=exc.residual, state=exc.state) from None
        summary = measure.summarize(scene.lattice, scene.adhesion, test.reference, test.failure)
        scene_run = SceneRun(scene, test, summary)
        runs.append(scene_run)
        frames.append(_curve_frame(protocol, scene_run))
        event_frames.append(_event_frame(protocol, scene_run))
        s = summary
        if test.cut:
            notes.append(
                f"omega = {s.omega:g}: the schedule runs past failure; the curve ends at the failure point "
                f"(strain {s.failure_strain:.6g}, area strain {s.failure_area_strain:.6g}, R = {s.R0 * (1 + s.failure_strain):.6g})"
            )
        if s.modulus_note:
            notes.append(f"omega = {s.omega:g}: {s.modulus_note}")
    curve = pd.concat(frames, ignore_index=True)
    events = pd.concat(event_frames, ignore_index=True) if event_frames else pd.DataFrame(columns=list(EVENT_COLUMNS))
    summary = summary_frame([r.summary for r in runs])
    if protocol.units is not None:  # SI columns beside the dimensionless ones
        from .units import unit_system

        curve, summary = unit_system(protocol.units).with_si_columns(protocol.lattice, curve, summary)
    return Result(
        protocol=protocol,
        solver_name=solver.name,
        runs=tuple(runs),
        curve=curve,
        summary=summary,
        events=events,
        notes=tuple(notes),
        wall_time=time.perf_counter() - started,
    )


_TEXT_COLUMNS = ("lattice", "modulus_note")
_INT_COLUMNS = ("reference_index",)


def summary_frame(summaries) -> pd.DataFrame:
    """The summary table: one row per scene, nullable floats (empty where a quantity does not apply)."""
    frame = pd.DataFrame([s.row() for s in summaries], columns=list(measure.SUMMARY_COLUMNS))
    for col in measure.SUMMARY_COLUMNS:
        if col in _TEXT_COLUMNS:
            continue
        if col in _INT_COLUMNS:
            frame[col] = pd.array([None if v is None else int(v) for v in frame[col]], dtype="Int64")
        else:
            frame[col] = pd.array([None if v is None else float(v) for v in frame[col]], dtype="Float64")
    return frame


def summary_over_adhesion(solver: AnalyticSolver, lattice, adhesions) -> pd.DataFrame:
    """The analytic cell's summary over a range of omega (the paper's Fig. 4/5 panels, failure boundaries).

    The moduli are those of the symmetric cell (no stability verdict on these dense lines).
    """
    rows = []
    for w in adhesions:
        scene = Scene(lattice, float(w))
        rows.append(measure.summarize(scene.lattice, w, solver.symmetric_reference(scene), solver.failure(scene)))
    return summary_frame(rows)


def _curve_frame(protocol: Protocol, scene_run: SceneRun) -> pd.DataFrame:
    st, s = scene_run.states, scene_run.summary
    p = measure.pressure(protocol.lattice, st.force, s.R0)
    n = len(st)
    at_failure = np.arange(n) == (n - 1) if scene_run.reaches_failure else np.zeros(n, bool)
    eigen = _optional(st.min_eigenvalue, n)
    # at B = 0 the contact piece has zero length and the constrained Hessian is degenerate: no stability verdict
    eigen[at_failure] = pd.NA
    if st.index is None:
        index = pd.array([pd.NA] * n, dtype="Int64")
    else:
        index = pd.array([None if (i < 0 or f) else int(i) for i, f in zip(st.index, at_failure)], dtype="Int64")
    frame = pd.DataFrame(
        {
            "lattice": [protocol.lattice.name] * n,
            "omega": np.full(n, s.omega),
            "reduced_volume": _optional(None if protocol.reduced_volume is None else np.full(n, protocol.reduced_volume), n),
            "R": st.spacing,
            "strain": measure.strain(st.spacing, s.R0),
            "area_strain": measure.area_strain(st.spacing, s.R0),
            "energy": st.energy,
            "force": st.force,
            "pressure": _optional(p, n),
            "stiffness": st.stiffness,
            "contact_length": st.contact_length,
            "H": st.height,
            "line_tension": st.line_tension,
            "pressure_difference": st.pressure_difference,
            "min_eigenvalue": eigen,
            "index": index,
            "stable": pd.array([None if pd.isna(i) else bool(i == 0) for i in index], dtype="boolean"),
            "failure_point": at_failure,
        },
        columns=list(CURVE_COLUMNS),
    )
    return frame


def _event_frame(protocol: Protocol, scene_run: SceneRun) -> pd.DataFrame:
    r0 = scene_run.summary.R0
    rows = [
        {
            "lattice": protocol.lattice.name,
            "omega": scene_run.scene.adhesion,
            "kind": e.kind,
            "action": e.action,
            "R": e.spacing,
            "strain": float(measure.strain(e.spacing, r0)),
            "area_strain": float(measure.area_strain(e.spacing, r0)),
            "energy_before": e.energy_before,
            "R_after": e.spacing_after,
            "energy_after": e.energy_after,
            "released": e.released,
            "index_before": e.index_before,
            "index_after": e.index_after,
            "crossing": e.crossing,
            "description": e.description,
        }
        for e in scene_run.test.events
    ]
    frame = pd.DataFrame(rows, columns=list(EVENT_COLUMNS))
    for col in ("R_after", "energy_after", "released"):
        frame[col] = pd.array([None if v is None else float(v) for v in frame[col]], dtype="Float64")
    for col in ("index_before", "index_after"):
        frame[col] = pd.array([None if (v is None or v < 0) else int(v) for v in frame[col]], dtype="Int64")
    return frame


def _optional(values, n: int) -> pd.api.extensions.ExtensionArray:
    """A nullable float column: missing (written empty) where a quantity does not apply, never NaN."""
    if values is None:
        return pd.array([pd.NA] * n, dtype="Float64")
    return pd.array(np.asarray(values, dtype=float), dtype="Float64")
