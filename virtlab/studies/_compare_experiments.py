"""Models of the virtual experiments for the comparison with measured data (:mod:`._compare`).

Each model evaluation is a run of the experiment (:func:`virtlab.clusters.run_experiment`) at
the measured loads, about a second at 13-17 nodes per piece; the fitter (:func:`._compare._fit_sample`)
caches them by omega and keeps their number bounded (a grid of :data:`OMEGA_GRID_POINTS` and a
Brent refinement to :data:`OMEGA_TOLERANCE` in ``log(omega - 1)``).

* ``doublet_separation`` and ``cluster_pull``: force against extension, or tabulated ``pull_off_force``
  and ``detachment_extension`` per sample.  Parameters: omega and the rigidity.  The force of a point
  past the detachment is 0 (the cells have come apart: nothing pulls); the extension 0 is the
  held doublet (or cluster) at rest.  A cluster comes apart where its first contact fails (the two
  held ends are then in two pieces).
* ``plate_compression``: force against gap.  The force is linear in the rigidity and the cell's
  reduced volume and the plates' omega_w are as the protocol gives them, so one run at the
  measured gaps fits the rigidity (in closed form).

Lengths are converted with the units block's cell radius ``R_cell`` (measured extension or gap in
m divided by ``R_cell``); forces carry the scale ``kappa / R_cell^2`` (N; in the slab form
``kappa = k_b d``, the force on the whole slab of depth d), as every force of :mod:`virtlab.units`.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import InputError, SolverError
from ..protocols import ExperimentStudy
from ..units import UnitSystem
from ._compare import Measurements, Observation, _ScaledModel

OMEGA_GRID_POINTS = 10
"""Omegas of the bracketing scan of a doublet fit, ``1 + geomspace(0.25, 49, 10)`` (omega 1.25 to 50)."""
OMEGA_TOLERANCE = 1e-3
"""Of the Brent refinement, in ``log(omega - 1)``: 0.1 % in omega - 1, far below any measured uncertainty."""
OMEGA_STEP = 1e-2
"""Central-difference step in ``log(omega - 1)`` for the covariance (above the solver's noise)."""
MAX_LOADS = 200
"""Most distinct loads in one sample (an experiment protocol visits at most 200)."""
TABLE_EXTENSIONS = tuple(float(e) for e in np.round(np.arange(0.1, 4.0001, 0.1), 10))
"""The extensions (units of r) run to find the detachment and the pull-off force of a tabulated sample."""


def experiment_model(study: ExperimentStudy, data: Measurements, system: UnitSystem) -> _ScaledModel:
    """The model of ``study`` for ``data`` (loads checked and converted to units of the cell radius)."""
    if study.kind in ("doublet_separation", "cluster_pull"):
        return _PullModel(study, system, data)
    return _PlateModel(study, system, data)


def _loads(data: Measurements, column: str, system: UnitSystem, low: float, high: float, meaning: str) -> dict[float, float]:
    """Every measured load of ``column`` (m) -> the same load in units of r, each checked to lie in [low, high)."""
    radius = float(system.cell_radius.to("m").magnitude)
    out = {}
    for value in data.table[column].dropna().unique():
        reduced = float(value) / radius
        if not low <= reduced < high:
            raise InputError(f"{Path(data.source).name}: {column}", f"{float(value):.6g} m is {reduced:.6g} cell radii; the model "
                             f"{meaning} from {low:g} to below {high:g} cell radii (R_cell = {radius:.6g} m)")
        out[float(value)] = reduced
    if len(out) > MAX_LOADS:
        raise InputError(f"{Path(data.source).name}: {column}", f"has {len(out)} distinct values; at most {MAX_LOADS} per file "
                         "(one run of the experiment visits them all)")
    return out


def _largest_force(states: pd.DataFrame, detachment_force: float | None) -> float:
    """The pull-off force of a continuously recorded pull: the maximum of F(extension) on the followed path.

    The run visits extensions :data:`TABLE_EXTENSIONS` apart; an interior maximum is refined by the vertex of the
    parabola through the largest point and its two neighbours (error of order h^3 times the third derivative, instead
    of h^2 times the second for the largest point alone); the located detachment counts too (the force may be largest
    just before the contact lets go).
    """
    x, f = states["extension"].to_numpy(float), states["force"].to_numpy(float)
    k = int(np.argmax(f))
    best = float(f[k])
    if 0 < k < len(f) - 1:
        (x0, x1, x2), (f0, f1, f2) = x[k - 1:k + 2], f[k - 1:k + 2]
        a = ((f2 - f1) / (x2 - x1) - (f1 - f0) / (x1 - x0)) / (x2 - x0)  # half the second derivative
        slope = (f1 - f0) / (x1 - x0) + a * (x1 - x0)  # the parabola's slope at x1
        if a < 0:
            vertex = x1 - slope / (2 * a)
            if x0 < vertex < x2:
                best = max(best, float(f1 - slope**2 / (4 * a)))
    return max(best, float(detachment_force)) if detachment_force is not None else best


def _cluster_name(study: ExperimentStudy) -> str:
    from ..clusters import arrangement_of

    return arrangement_of(study.cluster).name


class _PullModel(_ScaledModel):
    """A doublet or a cluster held at its two extreme free arcs and pulled apart (``doublet_separation``,
    ``cluster_pull``: one experiment, :func:`virtlab.clusters.run_experiment`)."""

    load_column = "extension"
    omega_tolerance = OMEGA_TOLERANCE
    omega_step = OMEGA_STEP

    def __init__(self, study: ExperimentStudy, system: UnitSystem, data: Measurements):
        super().__init__(system)
        self.study = study
        self.reduced = _loads(data, "extension", system, 0.0, 20.0, "pulls a doublet or a cluster") if "extension" in data.table else {}
        self.what = "the doublet" if study.cluster is None else "the " + _cluster_name(study)

    def omega_grid(self, guess: float) -> list[float]:
        grid = {float(w) for w in 1.0 + np.geomspace(0.25, 49.0, OMEGA_GRID_POINTS)}
        return sorted(grid | ({float(guess)} if 1.25 < guess < 50.0 else set()))

    def describe(self) -> str:
        s = self.study
        held = "two cells" if s.cluster is None else f"the cells of a {_cluster_name(s)}"
        return (f"{s.kind}: {held} of reduced volume v = {s.reduced_volume:g} held at the middles of the two extreme free arcs "
                f"and pulled apart ({s.branch} branch, {s.nodes_per_piece} nodes per piece); force F = dE/d(separation) against the "
                "extension beyond rest; a point past the detachment (the first contact failing) has F = 0")

    def _run(self, omega: float, extensions: tuple[float, ...]):
        from ..clusters import run_experiment

        study = dataclasses.replace(self.study, omega=float(omega), load=extensions,
                                    output=dataclasses.replace(self.study.output, figures=False), units=None)
        return run_experiment(study)

    def dimensionless(self, omega: float, observations: list[Observation]) -> np.ndarray:
        out = np.empty(len(observations))
        curve = [i for i, o in enumerate(observations) if o.load is not None]
        if curve:
            targets = tuple(sorted({self.reduced[observations[i].load] for i in curve} - {0.0}))
            result = self._run(omega, targets)
            states, stop = result.tables["states"], result.tables["stops"].iloc[0]
            reached = list(states["force"].iloc[1:])  # row 0: the held doublet at rest
            if len(reached) < len(targets) and stop["reason"] != "SEPARATED":
                raise SolverError(f"{self.what} at omega = {omega:.6g} stopped at extension {stop['extension']:.6g} before "
                                  f"{targets[len(reached)]:.6g} ({stop['reason']}: {stop['message']})")
            force = {0.0: float(states["force"].iloc[0])}
            force.update({t: (reached[k] if k < len(reached) else 0.0) for k, t in enumerate(targets)})
            for i in curve:
                out[i] = force[self.reduced[observations[i].load]]
        table = [i for i, o in enumerate(observations) if o.load is None]
        if table:
            result = self._run(omega, TABLE_EXTENSIONS)
            values = result.values
            if values.get("detachment_extension") is None:
                stop = result.tables["stops"].iloc[0]
                raise SolverError(f"{self.what} at omega = {omega:.6g} did not come apart by extension {TABLE_EXTENSIONS[-1]:g} "
                                  f"({stop['reason']}: {stop['message']})")
            measured = {"detachment_extension": float(values["detachment_extension"]),
                        "pull_off_force": _largest_force(result.tables["states"], values.get("detachment_force"))}
            for i in table:
                out[i] = measured[observations[i].quantity]
        return out

    def dense_curve(self, sample: str, omega: float, ratio: float, obs: list[Observation]) -> pd.DataFrame:
        radius = float(self.system.cell_radius.to("m").magnitude)
        top = max(o.load for o in obs if o.load is not None) / radius
        grid = tuple(float(e) for e in np.linspace(top / 60, top, 60))
        result = self._run(omega, grid)
        states = result.tables["states"]
        extension = np.concatenate([states["extension"].to_numpy(float), [states["extension"].iloc[-1] + 1e-9]
                                    if len(states) < len(grid) + 1 else []])
        force = np.concatenate([states["force"].to_numpy(float), [0.0] if len(states) < len(grid) + 1 else []])
        scale = self.scales["force"] * ratio
        return pd.DataFrame({"sample": sample, "extension": extension * radius, "predicted": force * scale})


class _PlateModel(_ScaledModel):
    load_column = "gap"
    fits_omega = False

    def __init__(self, study: ExperimentStudy, system: UnitSystem, data: Measurements):
        super().__init__(system)
        self.study = study
        if "gap" not in data.table:
            raise InputError(Path(data.source).name, "a plate_compression is compared with force against gap")
        bound = 2 - 2 * math.sqrt(1 - study.reduced_volume)  # the stadium: free arcs half circles (tests/clusters/test_experiments.py)
        self.reduced = _loads(data, "gap", system, bound, 2.0, f"of reduced volume v = {study.reduced_volume:g} fits between plates")
        self.fixed_omega = 0.0  # not a parameter: one cell, no cell-cell adhesion
        self._forces: dict[float, float] | None = None

    def describe(self) -> str:
        s = self.study
        return (f"plate_compression: one cell of reduced volume v = {s.reduced_volume:g} between rigid plates of adhesion "
                f"omega_w = {s.plate_adhesion:g} ({s.nodes_per_piece} nodes per piece); force F = -dE/d(gap) against the gap; "
                "the rigidity is fitted, v and omega_w are the protocol's")

    def _run(self, gaps: tuple[float, ...]):
        from ..clusters import run_experiment, unloaded_height

        h0 = unloaded_height(self.study)  # the protocol's load is the strain 1 - h/H0 of the unloaded cell
        if max(gaps) >= h0:
            raise SolverError(f"a measured gap of {max(gaps):.6g} cell radii does not touch the cell (its unloaded height is {h0:.6g})")
        strains = tuple(1.0 - g / h0 for g in gaps)
        study = dataclasses.replace(self.study, load=strains, output=dataclasses.replace(self.study.output, figures=False), units=None)
        result = run_experiment(study)
        states, stop = result.tables["states"], result.tables["stops"].iloc[0]
        if len(states) < len(gaps):
            raise SolverError(f"the cell between plates stopped at gap {stop['gap']:.6g} cell radii before {gaps[len(states)]:.6g} "
                              f"({stop['reason']}: {stop['message']})")
        return states

    def dimensionless(self, omega: float, observations: list[Observation]) -> np.ndarray:
        if self._forces is None:  # the prediction does not depend on omega: one run serves the fit
            gaps = tuple(sorted(set(self.reduced.values()), reverse=True))
            states = self._run(gaps)
            self._forces = dict(zip(gaps, states["force"].astype(float)))
        return np.array([self._forces[self.reduced[o.load]] for o in observations])

    def dense_curve(self, sample: str, omega: float, ratio: float, obs: list[Observation]) -> pd.DataFrame:
        radius = float(self.system.cell_radius.to("m").magnitude)
        loads = [self.reduced[o.load] for o in obs]
        grid = tuple(float(g) for g in np.linspace(max(loads), min(loads), 30))
        try:
            states = self._run(grid)
        except SolverError:  # a denser path than the data's may stop at an event the data's skipped: draw the fitted points
            grid = tuple(sorted(set(loads), reverse=True))
            states = pd.DataFrame({"gap": grid, "force": [self._forces[g] for g in grid]})
        return pd.DataFrame({"sample": sample, "gap": states["gap"].to_numpy(float) * radius,
                             "predicted": states["force"].to_numpy(float) * self.scales["force"] * ratio})


__all__ = ["experiment_model"]
