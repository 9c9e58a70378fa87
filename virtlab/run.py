"""The run: a Protocol driven through a Solver, measured into pandas tables (PyBaMM's ``Simulation``).

``run(protocol)`` returns a :class:`Result` with two DataFrames of fixed schema:

* ``curve``: one row per relaxation (see :data:`CURVE_COLUMNS`);
* ``summary``: one row per omega (see :data:`virtlab.measure.SUMMARY_COLUMNS`).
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
from .solvers import CellStates, Solver, get_solver
from .types import FloatArray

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
    "stable",
    "failure_point",
)


@dataclass(frozen=True)
class Shape:
    """One cell outline at one load, for figures."""

    label: str
    spacing: float
    outline: FloatArray


@dataclass(frozen=True)
class SceneRun:
    """Everything computed for one scene (one omega)."""

    scene: Scene
    states: CellStates
    summary: measure.Summary
    stopped_at_failure: bool
    reaches_failure: bool
    shapes: tuple[Shape, ...]


@dataclass(frozen=True)
class Result:
    """A finished protocol run."""

    protocol: Protocol
    solver_name: str
    runs: tuple[SceneRun, ...]
    curve: pd.DataFrame
    summary: pd.DataFrame
    notes: tuple[str, ...]
    wall_time: float


def choose_solver(protocol: Protocol) -> Solver:
    """``auto`` is the analytic cell where it is exact (Delta p = 0), the discrete solver otherwise."""
    name = protocol.solver
    if name == "auto":
        name = "analytic" if protocol.reduced_volume is None else "discrete"
    try:
        return get_solver(name, **protocol.solver_options)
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
    runs, frames, notes = [], [], []
    for scene in protocol.scenes():
        try:
            scene_run = _run_scene(protocol, solver, scene)
        except SolverError as exc:
            raise SolverError(f"omega = {scene.adhesion:g}: {exc}", residual=exc.residual, state=exc.state) from None
        runs.append(scene_run)
        frames.append(_curve_frame(protocol, scene_run))
        if scene_run.stopped_at_failure:
            s = scene_run.summary
            notes.append(
                f"omega = {s.omega:g}: the schedule runs past failure; the curve ends at the failure point "
                f"(strain {s.failure_strain:.6g}, area strain {s.failure_area_strain:.6g}, R = {s.R0 * (1 + s.failure_strain):.6g})"
            )
    curve = pd.concat(frames, ignore_index=True)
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
        notes=tuple(notes),
        wall_time=time.perf_counter() - started,
    )


def summary_frame(summaries) -> pd.DataFrame:
    """The summary table: one row per scene, nullable floats (empty where a quantity does not apply)."""
    frame = pd.DataFrame([s.row() for s in summaries], columns=list(measure.SUMMARY_COLUMNS))
    for col in measure.SUMMARY_COLUMNS[1:]:
        frame[col] = pd.array([None if v is None else float(v) for v in frame[col]], dtype="Float64")
    return frame


def summary_over_adhesion(solver: Solver, lattice, adhesions) -> pd.DataFrame:
    """Summary rows over a range of omega (for the paper's Fig. 4/5 panels and failure boundaries)."""
    rows = []
    for w in adhesions:
        scene = Scene(lattice, float(w))
        rows.append(measure.summarize(scene.lattice, w, solver.equilibrium(scene), solver.failure(scene)))
    return summary_frame(rows)


def _run_scene(protocol: Protocol, solver: Solver, scene: Scene) -> SceneRun:
    equilibrium = solver.equilibrium(scene)
    failure = solver.failure(scene)
    r0 = float(equilibrium.spacing[0])
    r_fail = float(failure.spacing[0])
    r_min = solver.compressed_limit(scene)
    schedule = protocol.load
    spacings, cut = schedule.spacings(r0, r_fail)
    w = f"at omega = {scene.adhesion:g}"
    if spacings[0] <= r_min:
        limit = schedule.from_spacing(r_min, r0)
        raise InputError(
            "load.start",
            f"{schedule.start!r} is at or beyond the compressed limit {w} ({schedule.measure} {limit:.6g}, "
            f"R = {r_min:.6g}, below which no admissible state exists); load.start must lie above it",
        )
    if schedule.points == 1 and cut:
        limit = schedule.from_spacing(r_fail, r0)
        raise InputError(
            "load.start",
            f"{schedule.start!r} is past failure {w}: the contacts open at {schedule.measure} {limit:.6g}; "
            "choose a load at or below it, or 'failure'",
        )
    ends_at_failure = bool(np.isclose(spacings[-1], r_fail, rtol=1e-14, atol=0.0))
    if ends_at_failure:  # the last point is the failure state itself, B = 0 exactly
        head = [solver.relax(scene, spacings[:-1])] if len(spacings) > 1 else []
        states = CellStates.concat([*head, failure])
    else:
        states = solver.relax(scene, spacings)
    summary = measure.summarize(scene.lattice, scene.adhesion, equilibrium, failure)
    shapes = _pick_shapes(solver, scene, spacings, r0, r_fail, ends_at_failure, protocol.output.shapes)
    return SceneRun(scene, states, summary, cut, ends_at_failure, shapes)


def _pick_shapes(solver, scene, spacings, r0, r_fail, reaches_failure, count) -> tuple[Shape, ...]:
    measure_name = "strain" if scene.lattice.name == "chain" else "area strain"
    if count == 0:
        return ()
    chosen = np.unique(np.round(np.linspace(0, len(spacings) - 1, count)).astype(int))
    picks = [float(spacings[i]) for i in chosen]
    if spacings[0] < r0 < spacings[-1] and count >= 3:  # always show the unloaded cell
        nearest = int(np.argmin([abs(p - r0) for p in picks[1:-1]])) + 1
        picks[nearest] = r0
    out = []
    for r in picks:
        if abs(r - r0) < 1e-12:
            label = "equilibrium"
        elif reaches_failure and abs(r - r_fail) < 1e-12:
            label = "failure"
        else:
            value = measure.strain(r, r0) if scene.lattice.name == "chain" else measure.area_strain(r, r0)
            label = f"{measure_name} {float(value):+.3f}"
        out.append(Shape(label, r, solver.outline(scene, r)))
    return tuple(out)


def _curve_frame(protocol: Protocol, scene_run: SceneRun) -> pd.DataFrame:
    st, s = scene_run.states, scene_run.summary
    p = measure.pressure(protocol.lattice, st.force, s.R0)
    n = len(st)
    at_failure = np.arange(n) == (n - 1) if scene_run.reaches_failure else np.zeros(n, bool)
    eigen = _optional(st.min_eigenvalue, n)
    # at B = 0 the contact piece has zero length and the constrained Hessian is degenerate: no stability verdict
    eigen[at_failure] = pd.NA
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
            "stable": pd.array([None if pd.isna(e) else bool(e > 0) for e in eigen], dtype="boolean"),
            "failure_point": at_failure,
        },
        columns=list(CURVE_COLUMNS),
    )
    return frame


def _optional(values, n: int) -> pd.api.extensions.ExtensionArray:
    """A nullable float column: missing (written empty) where a quantity does not apply, never NaN."""
    if values is None:
        return pd.array([pd.NA] * n, dtype="Float64")
    return pd.array(np.asarray(values, dtype=float), dtype="Float64")
