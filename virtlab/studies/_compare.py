"""Comparison with measured data: fit omega and the rigidity of a protocol's cells to a CSV.

The model of a protocol (lattice, solver) with a ``units:`` block predicts, for an adhesion
potential ``omega`` and a bending rigidity, every measured quantity in physical units:

* a load curve: force per cell (chain) or pressure (lattices) at measured strains;
* the failure strain of a curve (rows marked ``failure``);
* tabulated moduli and failure (one row per sample): Young's or bulk modulus, failure strain,
  failure force or pressure.

Every dimensionless prediction is multiplied by its SI scale (:mod:`virtlab.units`), which is
proportional to the rigidity; the shape of the curve and the failure strain fix ``omega``.
The fit is weighted least squares (:func:`_fit_sample`) on residuals weighted by the measurement
errors; the covariance is ``(J^T J)^-1`` at the optimum (J the Jacobian of the weighted
residuals), where the file gives no errors, one standard deviation per kind
of quantity is estimated from the scatter of the residuals (and the fit repeated).

CSV format (see ``docs/studies.md``): ``#`` lines are comments (kept in the report, for the
data's origin); column names carry their unit in brackets, parsed by pint::

    sample,strain,force [nN],force_error [nN],failure
    A,0.00,0.000,0.05,false
    ...
    A,1.73,4.790,0.05,true

or, for tabulated properties::

    sample,youngs_modulus [Pa],youngs_modulus_error [Pa],failure_strain,failure_strain_error

The virtual experiments (:mod:`virtlab.clusters`) are compared the same way, each with its own
columns (:data:`VOCABULARIES`): ``doublet_separation`` and ``cluster_pull`` force against ``extension``
(a length), or tabulated ``pull_off_force`` and ``detachment_extension`` per sample (omega and the rigidity
fitted; a pulled cluster comes apart where its first contact fails); ``plate_compression`` force against
``gap`` (a length; the rigidity fitted, the cell's reduced volume and the plates' omega_w as the protocol gives
them).

One fitter serves every model (:func:`_fit_sample`): the rigidity enters every force linearly,
so at each omega it is solved in closed form (variable projection); omega is searched on the
model's bracketing grid, then refined by a bounded Brent search in ``log(omega - 1)``.  An
experiment's model evaluation is a run of the experiment (about a second), so the grid is short
and the number of evaluations bounded (cached by omega; counted in the report's notes).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .. import measure
from ..errors import FitError, InputError, SolverError, quote
from ..protocols import ExperimentStudy, LoadSchedule, Protocol
from ..protocols import _schema
from ..run import choose_solver
from ..scene import Scene
from ..inputs import MAX_DATA_BYTES, read_text
from ..units import UNITS, UnitSystem, conversion_factor, resolve_omega, unit_system

_HEADER = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*(?:\[(.+)\])?\s*$")
CURVE_STRAINS = ("strain", "area_strain")
CURVE_RESPONSES = ("force", "pressure")
TABLE_QUANTITIES = ("youngs_modulus", "bulk_modulus", "failure_strain", "failure_area_strain", "failure_force", "failure_pressure")
_SCALE_OF = {"force": "force", "pressure": "pressure", "youngs_modulus": "pressure", "bulk_modulus": "pressure",
             "failure_force": "force", "failure_pressure": "pressure", "failure_strain": None, "failure_area_strain": None,
             "extension": "length", "gap": "length", "pull_off_force": "force", "detachment_extension": "length"}
"""The scale (:attr:`virtlab.units.UnitSystem.scales`) of each measured quantity; None: dimensionless."""
_RIGID_SCALES = ("force", "pressure")
"""Scales proportional to the rigidity (the fitted one); lengths are fixed by the units block's cell size."""


@dataclass(frozen=True)
class Vocabulary:
    """The columns a data file may have for one kind of model.

    Attributes
    ----------
    loads : tuple of str
        The abscissa of a curve (one per file): strains (dimensionless) or lengths.
    responses : tuple of str
        The measured response of a curve (one per file).
    tabulated : tuple of str
        Properties given one row per sample (every one > 0).
    flags : tuple of str
        Boolean columns (``failure`` marks the rupture row of a load curve).
    """

    loads: tuple[str, ...]
    responses: tuple[str, ...]
    tabulated: tuple[str, ...]
    flags: tuple[str, ...] = ()

    @property
    def columns(self) -> set[str]:
        measured = (*self.loads, *self.responses, *self.tabulated)
        return {"sample", *self.flags, *measured, *(f"{q}_error" for q in measured)}


VOCABULARIES = {
    "load": Vocabulary(CURVE_STRAINS, CURVE_RESPONSES, TABLE_QUANTITIES, ("failure",)),
    "doublet_separation": Vocabulary(("extension",), ("force",), ("pull_off_force", "detachment_extension")),
    "cluster_pull": Vocabulary(("extension",), ("force",), ("pull_off_force", "detachment_extension")),
    "plate_compression": Vocabulary(("gap",), ("force",), ()),
}
"""Columns of measured data by the protocol they are compared with (``load``: the load protocols)."""


def vocabulary_of(protocol) -> Vocabulary:
    return VOCABULARIES.get(getattr(protocol, "kind", ""), VOCABULARIES["load"])
DEFAULT_FAILURE_STRAIN_ERROR = 0.02
"""Relative error of a failure strain when the file gives none (stated in the report)."""
_MAX_CONDITION = 1e14  # of J^T J in (log(omega - 1), log ratio): beyond it the covariance is noise
MAX_SAMPLES = 1000
"""Most samples in one data file (each is fitted separately)."""
MAX_MAGNITUDE = 1e100
"""Largest magnitude of a measured value in SI units (far beyond any force, pressure or strain of a cell)."""


# -- reading ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class Measurements:
    """Measured data in SI units, one kind per file.

    Attributes
    ----------
    kind : {"curve", "table"}
    table : DataFrame
        ``sample``, then SI columns named by quantity (``strain``, ``force``, ``force_error``,
        ``failure`` ... or the tabulated quantities and their ``_error``).
    units : dict
        The SI unit of each quantity column (``N``, ``Pa`` or ``N/m``; ``""`` for strains).
    notes : tuple of str
        The file's ``#`` comment lines (its stated origin).
    source : str
    """

    kind: str
    table: pd.DataFrame
    units: dict[str, str]
    notes: tuple[str, ...]
    source: str

    @property
    def samples(self) -> list[str]:
        return list(dict.fromkeys(self.table["sample"]))


def _si_unit(quantity: str, form: str) -> str | None:
    kind = _SCALE_OF.get(quantity.removesuffix("_error"), None)
    if quantity.removesuffix("_error") in CURVE_STRAINS:
        return None
    if kind == "force":
        return "N"
    if kind == "pressure":
        return "Pa" if form == "slab" else "N/m"
    if kind == "length":
        return "m"
    return None


def read_measurements(path: str | Path, system: UnitSystem, vocabulary: Vocabulary | None = None) -> Measurements:
    """Read a measured-data CSV and convert every column to SI (pint), checking dimensions.

    ``vocabulary`` gives the allowed columns (default: those of the load protocols; an
    experiment's: ``VOCABULARIES[kind]``, or :func:`vocabulary_of` a protocol).

    Raises
    ------
    InputError
        naming the column at fault: an unknown column, a unit of the wrong dimension (a
        pressure in Pa needs the slab form of the units block, N/m the line form), a missing
        response, a value that is not a number.
    """
    path = Path(path)
    vocabulary = vocabulary or VOCABULARIES["load"]
    text = read_text(path, "data", MAX_DATA_BYTES)
    notes = tuple(line.lstrip("#").strip() for line in text.splitlines() if line.startswith("#"))
    from io import StringIO

    try:
        raw = pd.read_csv(StringIO(text), comment="#", skipinitialspace=True)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, ValueError) as exc:
        raise InputError(str(path), f"not a CSV table: {quote(str(exc), 200)[1:-1]}") from None
    if raw.empty:
        raise InputError(str(path), "has a header but no data rows")
    columns, units = {}, {}
    for header in raw.columns:
        match = _HEADER.match(str(header))
        if not match:
            raise InputError(f"{path.name}: {header}", "column names are a quantity and an optional [unit], e.g. 'force [nN]'")
        name, unit = match.group(1), match.group(2)
        known = vocabulary.columns
        if name not in known:
            raise InputError(f"{path.name}: {header}", f"unknown column; allowed: {', '.join(sorted(known))}")
        values = raw[header]
        if name == "sample":
            columns[name] = values.astype(str)
            continue
        if name in vocabulary.flags:
            columns[name] = values.astype(str).str.strip().str.lower().isin(("true", "1", "yes"))
            continue
        numbers = pd.to_numeric(values, errors="coerce")
        if numbers.isna().any() and values.notna().any():
            bad = values[numbers.isna() & values.notna()]
            if len(bad):
                raise InputError(f"{path.name}: {header}", f"{quote(bad.iloc[0])} is not a number")
        if np.isinf(numbers).any():
            raise InputError(f"{path.name}: {header}", "contains an infinite value; measured values must be finite")
        if name in vocabulary.tabulated and (numbers.dropna() <= 0).any():
            bad = values[numbers <= 0].iloc[0]
            raise InputError(f"{path.name}: {header}", f"{quote(bad)} is not > 0; a measured {name} must be positive")
        target = _si_unit(name, system.form)
        if target is None:
            if unit not in (None, "", "1"):
                raise InputError(f"{path.name}: {header}", f"a {name.removesuffix('_error').replace('_', ' ')} is dimensionless; "
                                 "write no unit")
            factor = 1.0
        else:
            if not unit:
                raise InputError(f"{path.name}: {header}", f"needs a unit in brackets, e.g. '{name} [{target}]'")
            factor = conversion_factor(f"{path.name}: {header}", unit, target)
        converted = numbers.astype(float) * factor
        if (converted.abs() > MAX_MAGNITUDE).any():
            raise InputError(f"{path.name}: {header}", f"holds {quote(values[converted.abs() > MAX_MAGNITUDE].iloc[0])}, more than "
                             f"{MAX_MAGNITUDE:g} {target or ''} in magnitude: not a measured value".replace("  ", " "))
        columns[name] = converted
        units[name] = target or ""
    table = pd.DataFrame(columns)
    if "sample" not in table:
        table.insert(0, "sample", "sample")
    strains = [c for c in vocabulary.loads if c in table]
    responses = [c for c in vocabulary.responses if c in table]
    tabulated = [c for c in vocabulary.tabulated if c in table]
    loads, answers = " or ".join(vocabulary.loads), " or ".join(vocabulary.responses)
    if strains or responses:
        if len(strains) != 1 or len(responses) != 1 or tabulated:
            raise InputError(path.name, f"a curve file has one load column ({loads}) and one response "
                             f"({answers}), and no tabulated properties")
        kind = "curve"
        if table[[strains[0], responses[0]]].isna().any().any():
            raise InputError(f"{path.name}: {responses[0]}", f"a curve row needs both a {strains[0]} and a {responses[0]}")
    elif tabulated:
        kind = "table"
    else:
        tables = f", or tabulated {', '.join(vocabulary.tabulated)}" if vocabulary.tabulated else ""
        raise InputError(path.name, f"no data columns; give {loads} + {answers}{tables}")
    for column in table.columns:
        if column.endswith("_error") and (table[column].dropna() <= 0).any():
            raise InputError(f"{path.name}: {column}", "errors must be > 0")
    return Measurements(kind, table, units, notes, str(path))


# -- the model ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class Observation:
    """One measured number and how the model predicts it."""

    quantity: str  # force | pressure | failure_strain | youngs_modulus | pull_off_force | ...
    load: float | None  # the abscissa of a curve point (a strain, or a length in m); None for a tabulated value
    value: float  # SI
    error: float | None  # SI, None if the file gives none


class _ScaledModel:
    """What every model shares: SI predictions from dimensionless ones, the rigidity as a linear factor.

    A model has ``dimensionless(omega, observations)``, ``fits_omega`` (False: omega is not a
    parameter, ``fixed_omega`` is used), ``omega_grid(guess)`` (the bracketing scan),
    ``omega_tolerance`` (of the refinement, in ``log(omega - 1)``), ``omega_step`` (of the
    central differences for the covariance), ``load_column``, ``describe()`` and
    ``dense_curve(...)``.
    """

    fits_omega = True
    fixed_omega: float | None = None
    omega_tolerance = 1e-8
    omega_step = 1e-5
    load_column = "strain"

    def __init__(self, system: UnitSystem):
        self.system = system
        self.scales = {kind: float(q.magnitude) for kind, q in system.scales.items()}

    def omega_grid(self, guess: float) -> list[float]:
        return sorted({*np.geomspace(1.02, 200.0, 30), float(guess)})

    def scale_of(self, observations: list[Observation], rigidity_ratio: float) -> np.ndarray:
        out = []
        for o in observations:
            kind = _SCALE_OF[o.quantity]
            out.append(1.0 if kind is None else self.scales[kind] * (rigidity_ratio if kind in _RIGID_SCALES else 1.0))
        return np.array(out)

    def predict(self, omega: float, rigidity_ratio: float, observations: list[Observation]) -> np.ndarray:
        return self.dimensionless(omega, observations) * self.scale_of(observations, rigidity_ratio)

    def dimensionless(self, omega: float, observations: list[Observation]) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError


class _Model(_ScaledModel):
    """Predictions of one load protocol's cells at (omega, rigidity ratio), in SI."""

    def __init__(self, protocol: Protocol, system: UnitSystem, strain_measure: str):
        super().__init__(system)
        self.protocol = protocol
        self.solver = choose_solver(protocol)
        self.schedule = LoadSchedule(strain_measure, 0.0, 0.0, 1)

    def describe(self) -> str:
        p = self.protocol
        return (f"{p.kind} on the {p.lattice.name} lattice ({'force per cell' if p.response == 'force' else 'pressure'} "
                f"against {'strain' if p.response == 'force' else 'area strain'})")

    def dimensionless(self, omega: float, observations: list[Observation]) -> np.ndarray:
        """The dimensionless model value of each observation (curve points past failure: the failure state)."""
        scene = Scene(self.protocol.lattice, float(omega), self.protocol.reduced_volume)
        equilibrium, failure = self.solver.equilibrium(scene), self.solver.failure(scene)
        summary = measure.summarize(scene.lattice, omega, self.solver.reference(scene), failure)
        r0, r_fail = float(equilibrium.spacing[0]), float(failure.spacing[0])
        out = np.empty(len(observations))
        curve_index = [i for i, o in enumerate(observations) if o.load is not None]
        if curve_index:
            limit = self.solver.compressed_limit(scene)
            spacings = np.array([self.schedule.to_spacing(observations[i].load, r0, r_fail) for i in curve_index])
            spacings = np.clip(spacings, limit * (1 + 1e-9), r_fail)  # the model ends at failure and at full contact
            states = self.solver.relax(scene, spacings)
            response = states.force if self.protocol.response == "force" else measure.pressure(scene.lattice, states.force, r0)
            out[curve_index] = response
        row = summary.row()
        for i, o in enumerate(observations):
            if o.load is None:
                value = row[o.quantity]
                if value is None:
                    raise InputError(o.quantity, f"the {scene.lattice.name} lattice has no {o.quantity}; "
                                     "Young's modulus and failure force belong to the chain, bulk modulus and failure pressure to the lattices")
                out[i] = value
        return out

    def dense_curve(self, sample: str, omega: float, ratio: float, obs: list[Observation]) -> pd.DataFrame:
        strains = [o.load for o in obs if o.load is not None]
        scene = Scene(self.protocol.lattice, omega, self.protocol.reduced_volume)
        r0 = float(self.solver.equilibrium(scene).spacing[0])
        r_fail = float(self.solver.failure(scene).spacing[0])
        fail_strain = self.schedule.from_spacing(r_fail, r0)
        top = min(max(max(strains), fail_strain), fail_strain)
        grid = np.linspace(min(strains), top, 120)
        dense = [Observation(obs[0].quantity, float(x), 0.0, None) for x in grid]
        return pd.DataFrame({"sample": sample, self.load_column: grid, "predicted": self.predict(omega, ratio, dense)})


def _observations(data: Measurements, sample: str, vocabulary: Vocabulary) -> list[Observation]:
    rows = data.table[data.table["sample"] == sample]
    obs: list[Observation] = []
    if data.kind == "curve":
        strain = next(c for c in vocabulary.loads if c in rows)
        response = next(c for c in vocabulary.responses if c in rows)
        failed = rows["failure"] if "failure" in rows else pd.Series(False, index=rows.index)
        if failed.sum() > 1:
            raise InputError(f"{Path(data.source).name}: failure", f"sample {quote(sample)} marks {int(failed.sum())} rows; mark only the rupture point")

        def error(row, column):
            value = row.get(column)
            return None if value is None or pd.isna(value) else float(value)

        for _, row in rows[~failed].iterrows():
            obs.append(Observation(response, float(row[strain]), float(row[response]), error(row, f"{response}_error")))
        # the rupture point is not a point of the curve (past it the model has no state): it measures
        # the failure strain and the failure force or pressure, both smooth functions of omega
        for _, row in rows[failed].iterrows():
            value = float(row[strain])
            strain_error = error(row, f"{strain}_error")
            obs.append(Observation(f"failure_{strain}", None, value,
                                    strain_error if strain_error is not None else DEFAULT_FAILURE_STRAIN_ERROR * abs(value)))
            obs.append(Observation(f"failure_{response}", None, float(row[response]), error(row, f"{response}_error")))
    else:
        for quantity in vocabulary.tabulated:
            if quantity not in rows:
                continue
            for _, row in rows.iterrows():
                if pd.isna(row[quantity]):
                    continue
                err = row.get(f"{quantity}_error")
                err = None if err is None or pd.isna(err) else float(err)
                if err is None and quantity in ("failure_strain", "failure_area_strain"):
                    err = DEFAULT_FAILURE_STRAIN_ERROR * abs(float(row[quantity]))
                obs.append(Observation(quantity, None, float(row[quantity]), err))
    return obs


# -- the fit -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class Fit:
    """A fit of a protocol's model to measured data.

    Attributes
    ----------
    parameters : DataFrame
        One row per sample and parameter: ``sample, parameter, value, uncertainty, unit``;
        parameters ``omega`` (when fitted: not for plate_compression) and ``bending_rigidity``,
        ``adhesion_energy`` (derived, ``omega * rigidity / R_cell^2``; for plates with
        omega_w > 0, ``plate_adhesion_energy``), plus ``chi2`` and ``dof``.
    comparison : DataFrame
        Measured against predicted: ``sample, quantity, <load_column>, measured, error, predicted,
        residual, normalised_residual, unit``.
    model_curves : DataFrame
        Dense model curves at the fitted parameters, for overlays (curve data only).
    system : UnitSystem
        From the protocol's units block (cell size, form; nominal rigidity as the unit).
    measurements : Measurements
    protocol : Protocol or ExperimentStudy
    notes : tuple of str
        How the uncertainties were obtained, defaults that were used, model evaluations.
    load_column : str
        The abscissa of curves: ``strain`` (load protocols; strains and area strains), ``extension``
        or ``gap`` (experiments, in m).
    model : str
        What was fitted, in words (for the report).
    """

    parameters: pd.DataFrame
    comparison: pd.DataFrame
    model_curves: pd.DataFrame
    system: UnitSystem
    measurements: Measurements
    protocol: Protocol | ExperimentStudy
    notes: tuple[str, ...] = field(default_factory=tuple)
    load_column: str = "strain"
    model: str = ""

    def value(self, parameter: str, sample: str | None = None) -> tuple[float, float]:
        """``(value, uncertainty)`` of a fitted parameter (of the first sample by default)."""
        rows = self.parameters[self.parameters["parameter"] == parameter]
        if sample is not None:
            rows = rows[rows["sample"] == sample]
        return float(rows["value"].iloc[0]), float(rows["uncertainty"].iloc[0])


@dataclass(frozen=True)
class _SampleFit:
    """The optimum of one sample: omega, rigidity ratio, their covariance, the goodness of fit."""

    omega: float | None  # None when the model does not fit omega
    ratio: float
    covariance: np.ndarray  # of (omega, ratio); the omega row and column are 0 when omega is not fitted
    chi2: float
    dof: int
    estimated_errors: dict[str, float]  # kind -> standard deviation estimated from the scatter
    sigma: np.ndarray  # the error of each observation used in the fit
    evaluations: int  # model evaluations (distinct omegas) spent on this sample


def _fit_sample(model: _ScaledModel, obs: list[Observation], omega_guess: float) -> _SampleFit:
    """Weighted least squares in omega and the rigidity ratio; covariance from the Jacobian.

    Every force, pressure and modulus is linear in the rigidity ratio, so at each omega the best
    ratio is a closed form (variable projection) and only omega is searched: on the model's grid
    (:meth:`omega_grid`), then by a bounded Brent search in ``log(omega - 1)`` between the grid
    neighbours of the best point.  Each omega's dimensionless prediction is computed once (cached).
    The covariance is ``(J^T J)^-1`` at the optimum, J the Jacobian of the weighted residuals in
    ``(log(omega - 1), log ratio)`` (central differences in omega, exact in the ratio), mapped to
    ``(omega, ratio)``.

    Observations without an error share one standard deviation per kind (force, pressure, ...),
    estimated from the scatter of their residuals about a first fit (then the fit is repeated).
    """
    from scipy.optimize import minimize_scalar

    values = np.array([o.value for o in obs])

    def kind(o: Observation) -> str:
        return _SCALE_OF[o.quantity] or o.quantity

    rigid = np.array([_SCALE_OF[o.quantity] in _RIGID_SCALES for o in obs])
    if not rigid.any():
        raise InputError("data", "nothing in the data sets the force scale; give a force, pressure or modulus")
    scaled = [o for o, m in zip(obs, rigid) if m]
    if all(o.value == 0 for o in scaled):
        names = sorted({o.quantity.replace("_", " ") for o in scaled})
        raise FitError(f"every measured {' and '.join(names)} is zero: the data set no force scale, so the rigidity "
                       "(and omega) cannot be fitted")
    missing = {kind(o) for o in obs if o.error is None}
    largest = {k: max(abs(o.value) for o in obs if kind(o) == k) or 1.0 for k in missing}
    sigma = np.array([o.error if o.error is not None else largest[kind(o)] for o in obs])
    parameters = 2 if model.fits_omega else 1
    distinct = len({(o.quantity, o.load) for o in obs})
    if distinct < parameters:  # a number measured twice is one equation: omega and the ratio trade off exactly
        raise FitError(f"the data do not determine omega and the rigidity separately: {distinct} distinct measurement for "
                       f"{parameters} parameters (more points along the curve, or a failure point, are needed)")
    cache: dict[float, np.ndarray] = {}
    failures: list[str] = []

    def unit(omega: float) -> np.ndarray:
        """SI predictions at the protocol's rigidity (ratio 1); the rigid ones are then linear in the ratio."""
        if omega not in cache:
            cache[omega] = model.predict(omega, 1.0, obs)
        return cache[omega]

    def raw_ratio(omega: float, sigma: np.ndarray) -> float:
        """The rigidity ratio minimising the weighted residual at fixed omega (linear in the ratio; any sign)."""
        u = unit(omega)
        a, b = u[rigid] / sigma[rigid], values[rigid] / sigma[rigid]
        return float(a @ b / (a @ a)) if a @ a > 0 else math.nan

    def residuals(omega: float, ratio: float, sigma: np.ndarray) -> np.ndarray:
        u = unit(omega)
        return (np.where(rigid, u * ratio, u) - values) / sigma

    def cost(omega: float, sigma: np.ndarray) -> float:
        try:
            ratio = raw_ratio(omega, sigma)
        except SolverError as exc:  # this omega has no model state at some load: it cannot be the answer
            failures.append(f"omega = {omega:.6g}: {exc}")
            return math.inf
        if not math.isfinite(ratio):
            return math.inf
        return float(np.sum(residuals(omega, max(ratio, 1e-12), sigma) ** 2))

    def solve(sigma: np.ndarray) -> tuple[float, bool]:
        """The best omega and whether it lies at an end of the model's grid (then the data do not fix it)."""
        if not model.fits_omega:
            return float(model.fixed_omega), False
        grid = model.omega_grid(omega_guess)
        costs = [cost(w, sigma) for w in grid]
        if not np.isfinite(costs).any():
            raise SolverError(f"the model has no state for any omega of its grid ({failures[-1] if failures else 'no prediction'})")
        best = int(np.argmin(costs))
        low, high = grid[max(best - 1, 0)], grid[min(best + 1, len(grid) - 1)]
        found = minimize_scalar(lambda t: min(cost(1.0 + math.exp(t), sigma), 1e300), method="bounded",
                                bounds=(math.log(low - 1.0), math.log(high - 1.0)),
                                options={"xatol": model.omega_tolerance, "maxiter": 40})
        omega = 1.0 + math.exp(float(found.x))
        if cost(omega, sigma) > costs[best]:
            omega = grid[best]
        at_end = best in (0, len(grid) - 1) and abs(math.log(omega - 1.0) - math.log(grid[best] - 1.0)) < 10 * model.omega_tolerance
        return omega, at_end

    omega, at_end = solve(sigma)
    estimated = {}
    if missing:
        physical = residuals(omega, max(raw_ratio(omega, sigma), 1e-12), sigma) * sigma
        for k in missing:
            mask = np.array([kind(o) == k and o.error is None for o in obs])
            free = max(int(mask.sum()) - parameters, 1)
            # floor: an exact fit (e.g. duplicated rows) must not make the weights infinite
            scale = float(np.max(np.abs([o.value for o, m in zip(obs, mask) if m]), initial=0.0)) or 1.0
            estimated[k] = max(float(np.sqrt(np.sum(physical[mask] ** 2) / free)), 1e-9 * scale)
        sigma = np.array([o.error if o.error is not None else estimated[kind(o)] for o in obs])
        omega, at_end = solve(sigma)
    unconstrained = raw_ratio(omega, sigma)
    ratio = max(unconstrained, 1e-12) if math.isfinite(unconstrained) else 1e-12
    fun = residuals(omega, ratio, sigma)
    chi2 = float(np.sum(fun**2))
    # the Jacobian in theta = (log(omega - 1), log ratio)
    columns = [np.where(rigid, unit(omega) * ratio, 0.0) / sigma]
    if model.fits_omega:
        h = model.omega_step
        up, down = 1.0 + (omega - 1.0) * math.exp(h), 1.0 + (omega - 1.0) * math.exp(-h)
        columns.insert(0, (residuals(up, ratio, sigma) - residuals(down, ratio, sigma)) / (2 * h))
    jac = np.column_stack(columns)
    normal = jac.T @ jac
    try:
        cov_theta = np.linalg.inv(normal) if np.linalg.cond(normal) < _MAX_CONDITION else np.full(normal.shape, np.nan)
    except np.linalg.LinAlgError:
        cov_theta = np.full(normal.shape, np.nan)
    cov = np.zeros((2, 2))
    if model.fits_omega:
        gradient = np.diag([omega - 1.0, ratio])  # d(omega, ratio)/d(theta)
        cov = gradient @ cov_theta @ gradient.T
    else:
        cov[1, 1] = ratio**2 * cov_theta[0, 0]
    fit = _SampleFit(omega if model.fits_omega else None, ratio, cov, chi2, len(obs) - parameters, estimated, sigma, len(cache))
    _check_physical(fit, unconstrained)
    if at_end:
        grid = model.omega_grid(omega_guess)
        raise FitError(f"the best omega is at an end of the range searched ({grid[0]:.4g} to {grid[-1]:.4g}): the data do not "
                       "determine omega within it")
    return fit


def _check_physical(fit: _SampleFit, unconstrained_ratio: float) -> None:
    """Refuse a fit that the data do not determine or that is not physical (:class:`FitError`)."""
    if not unconstrained_ratio > 0:
        raise FitError("the data ask for a rigidity <= 0: the measured forces, pressures or moduli have the opposite "
                       "sign to the model's (check the sign convention: tension is positive)")
    if not math.isfinite(fit.chi2):
        raise FitError("the fit has no finite chi-square")
    variances = np.diag(fit.covariance)
    if not np.all(np.isfinite(fit.covariance)) or np.any(variances < 0):
        raise FitError("the covariance is singular: the data do not determine omega and the rigidity separately "
                       "(more points along the curve, or a failure point, are needed)")
    checks = [("the rigidity (relative to the protocol's)", fit.ratio, variances[1])]
    if fit.omega is not None:
        checks.insert(0, ("omega", fit.omega, variances[0]))
    for name, value, variance in checks:
        if math.sqrt(variance) >= abs(value):
            raise FitError(f"{name} = {value:.4g} +- {math.sqrt(variance):.2g}: the uncertainty is larger than the value, "
                           "so the data do not determine it")


def _model_for(protocol: Protocol | ExperimentStudy, data: Measurements, system: UnitSystem) -> _ScaledModel:
    """The model of a load protocol or of a virtual experiment, checked against the kind of data."""
    if isinstance(protocol, ExperimentStudy):
        from ._compare_experiments import experiment_model

        return experiment_model(protocol, data, system)
    strain_measure = next((c for c in CURVE_STRAINS if c in data.table), "strain")
    if data.kind == "curve":
        expected = "strain" if protocol.response == "force" else "area_strain"
        response = "force" if protocol.response == "force" else "pressure"
        if strain_measure != expected or response not in data.table:
            raise InputError(Path(data.source).name, f"the {protocol.lattice.name} lattice is loaded by {response} against "
                             f"{expected}; the file has {strain_measure} and {', '.join(c for c in CURVE_RESPONSES if c in data.table)}")
    return _Model(protocol, system, strain_measure)


def fit_measurements(protocol: Protocol | ExperimentStudy, data: Measurements) -> Fit:
    """Fit ``omega`` and the bending rigidity of ``protocol``'s cells to measured data, per sample.

    Parameters
    ----------
    protocol : Protocol or ExperimentStudy
        Gives the model (lattice and solver, or the virtual experiment) and the ``units:`` block
        (cell size, form, and the nominal bending rigidity, used only as the unit of the fitted
        one).  Its (first) omega is a starting guess.  A ``plate_compression`` fits the rigidity
        alone: its reduced volume and plate adhesion omega_w are taken as given.
    data : Measurements
        From :func:`read_measurements` (with the protocol's :func:`vocabulary_of`).

    Returns
    -------
    Fit
    """
    if protocol.units is None:
        raise InputError("units", "comparison with measured data needs a units: block (cell_radius, bending_rigidity, ...)")
    system = unit_system(protocol.units)
    model = _model_for(protocol, data, system)
    vocabulary = vocabulary_of(protocol)
    nominal = system.line_rigidity if system.form == "line" else system.bending_rigidity
    rigidity_unit = "J*m" if system.form == "line" else "J"
    nominal_value = float(nominal.to(rigidity_unit).magnitude)
    adhesion_unit = "J/m^2" if system.form == "slab" else "J/m"
    radius = float(system.cell_radius.to("m").magnitude)
    omega_guess = protocol.omega[0] if isinstance(protocol.omega, tuple) else protocol.omega
    param_rows, comparison_rows, curve_rows = [], [], []
    notes = []
    if len(data.samples) > MAX_SAMPLES:
        raise InputError(f"{Path(data.source).name}: sample", f"names {len(data.samples)} samples; at most {MAX_SAMPLES} "
                         "are fitted from one file (one fit each)")
    for sample in data.samples:
        obs = _observations(data, sample, vocabulary)
        needed = 2 if model.fits_omega else 1
        if len(obs) < needed:
            raise InputError(f"sample {sample}", f"needs at least {needed} measured numbers to fit "
                             f"{'omega and the rigidity' if needed == 2 else 'the rigidity'}")
        try:
            result = _fit_sample(model, obs, omega_guess)
        except SolverError as exc:
            raise SolverError(f"sample {sample}: {exc}") from None
        except FitError as exc:
            raise FitError(f"sample {sample}: {exc}") from None
        omega, ratio, cov = result.omega, result.ratio, result.covariance
        rigidity = ratio * nominal_value
        var_omega, var_ratio, cov_or = cov[0, 0], cov[1, 1], cov[0, 1]
        rows = [("bending_rigidity", rigidity, var_ratio * nominal_value**2, rigidity_unit)]
        if omega is not None:
            # adhesion energy w = omega * rigidity / R^2: first-order propagation with the covariance
            adhesion = omega * rigidity / radius**2
            var_adhesion = (rigidity / radius**2) ** 2 * var_omega + (omega * nominal_value / radius**2) ** 2 * var_ratio \
                + 2 * (rigidity / radius**2) * (omega * nominal_value / radius**2) * cov_or
            rows = [("omega", omega, var_omega, ""), *rows, ("adhesion_energy", adhesion, var_adhesion, adhesion_unit)]
        elif getattr(protocol, "plate_adhesion", 0.0) > 0:
            w = protocol.plate_adhesion  # omega_w as given: the plates' adhesion energy scales with the fitted rigidity
            rows.append(("plate_adhesion_energy", w * rigidity / radius**2, (w * nominal_value / radius**2) ** 2 * var_ratio,
                         adhesion_unit))
        for name, value, variance, unit in rows:
            param_rows.append({"sample": sample, "parameter": name, "value": value,
                               "uncertainty": math.sqrt(variance) if variance >= 0 else math.nan, "unit": unit})
        param_rows.append({"sample": sample, "parameter": "chi2", "value": result.chi2, "uncertainty": math.nan, "unit": ""})
        param_rows.append({"sample": sample, "parameter": "dof", "value": float(result.dof), "uncertainty": math.nan, "unit": ""})
        at = omega if omega is not None else model.fixed_omega
        predicted = model.predict(at, ratio, obs)
        for o, p, s in zip(obs, predicted, result.sigma):
            comparison_rows.append({"sample": sample, "quantity": o.quantity, model.load_column: o.load, "measured": o.value,
                                    "error": o.error, "predicted": float(p), "residual": o.value - float(p),
                                    "normalised_residual": (o.value - float(p)) / s,
                                    "unit": data.units.get(o.quantity, "") if o.quantity in data.units else ""})
        if data.kind == "curve":
            curve_rows.append(model.dense_curve(sample, at, ratio, obs))
        for kind_name, value in result.estimated_errors.items():
            unit = {"force": "N", "pressure": "Pa" if system.form == "slab" else "N/m", "length": "m"}.get(kind_name, "")
            notes.append(f"sample {sample}: the file gives no {kind_name} errors; estimated from the scatter of the "
                         f"residuals about the fit: {value:.3g} {unit}".rstrip())
        if isinstance(protocol, ExperimentStudy):
            runs = "run" if result.evaluations == 1 else "runs"
            notes.append(f"sample {sample}: {result.evaluations} {runs} of the experiment for the fit (one per distinct omega), "
                         "one more for the drawn curve")
    strain_columns = ("strain", "area_strain") if data.kind == "curve" else ("failure_strain", "failure_area_strain")
    uses_default = any(c in data.table and f"{c}_error" not in data.table for c in strain_columns) and (
        data.kind == "table" or ("failure" in data.table and data.table["failure"].any()))
    if uses_default:
        notes.append(f"failure strains without an error are given a relative error of {DEFAULT_FAILURE_STRAIN_ERROR:g}")
    parameters = pd.DataFrame(param_rows, columns=["sample", "parameter", "value", "uncertainty", "unit"])
    comparison = pd.DataFrame(comparison_rows, columns=["sample", "quantity", model.load_column, "measured", "error", "predicted",
                                                        "residual", "normalised_residual", "unit"])
    model_curves = pd.concat(curve_rows, ignore_index=True) if curve_rows else pd.DataFrame()
    return Fit(parameters, comparison, model_curves, system, data, protocol, tuple(notes), model.load_column, model.describe())


# -- synthetic data ---------------------------------------------------------------------------
def synthesize_curve(protocol: Protocol, omega: float, strains, noise: float, *, rigidity_ratio: float = 1.0,
                     failure_strain_noise: float = 0.02, seed: int = 0, sample: str = "synthetic",
                     unit: str | None = None) -> pd.DataFrame:
    """A load curve of the protocol's model with Gaussian noise, in the CSV format.

    The response at each strain is the model's (``omega``, rigidity ``rigidity_ratio`` times
    the units block's) plus noise of standard deviation ``noise`` times the largest response
    (written as the response's ``_error``).  A last row, marked ``failure``, is the rupture:
    the model's failure strain times ``1 + failure_strain_noise * N(0, 1)`` (its
    ``strain_error`` is ``failure_strain_noise`` times the failure strain) and the failure
    force or pressure plus noise.  ``strains`` below the failure strain are kept.
    """
    system = unit_system(protocol.units)
    measure_name = "strain" if protocol.response == "force" else "area_strain"
    response = protocol.response
    model = _Model(protocol, system, measure_name)
    scene = Scene(protocol.lattice, omega, protocol.reduced_volume)
    r0 = float(model.solver.equilibrium(scene).spacing[0])
    fail_strain = model.schedule.from_spacing(float(model.solver.failure(scene).spacing[0]), r0)
    xs = [float(x) for x in strains if x < fail_strain]
    obs = [Observation(response, x, 0.0, None) for x in xs] + [Observation(f"failure_{response}", None, 0.0, None)]
    clean = model.predict(omega, rigidity_ratio, obs)
    sigma = noise * float(np.max(np.abs(clean)))
    rng = np.random.default_rng(seed)
    noisy = clean + rng.normal(0.0, sigma, size=clean.size)
    strain_sigma = failure_strain_noise * abs(fail_strain)
    measured_failure = fail_strain + rng.normal(0.0, strain_sigma) if strain_sigma > 0 else fail_strain
    si = "N" if response == "force" else ("Pa" if system.form == "slab" else "N/m")
    unit = unit or si
    factor = float(UNITS.Quantity(1.0, si).to(unit).magnitude)
    n = len(xs) + 1
    return pd.DataFrame({
        "sample": sample,
        measure_name: [*xs, measured_failure],
        f"{measure_name}_error": [math.nan] * (n - 1) + [strain_sigma if strain_sigma > 0 else math.nan],
        f"{response} [{unit}]": noisy * factor,
        f"{response}_error [{unit}]": np.full(n, sigma * factor),
        "failure": [False] * (n - 1) + [True],
    })


# -- files -------------------------------------------------------------------------------------
def load_protocol_with_units(path: str | Path, overrides=()) -> Protocol | ExperimentStudy:
    """Read a protocol file whose omega may come from ``units.adhesion_energy`` (see :func:`virtlab.units.resolve_omega`).

    A load protocol gives a :class:`~virtlab.protocols.Protocol`, a virtual experiment (``plate_compression``,
    ``doublet_separation``, ``cluster_pull``) an :class:`~virtlab.protocols.ExperimentStudy`; any other kind is refused.
    """
    raw, _ = _schema.read_yaml_file(path, "protocol")
    data = _schema.apply_overrides(raw, list(overrides))
    kind = data.get("protocol")
    if kind in _schema.PHASE_KINDS + _schema.CLUSTER_KINDS:
        raise InputError("protocol", f"{quote(kind)} is a study without a measured counterpart; compare takes a load protocol "
                         f"({', '.join(_schema.PROTOCOL_KINDS)}) or an experiment ({', '.join(_schema.EXPERIMENT_KINDS)})")
    if kind == "plate_compression":
        return ExperimentStudy.from_dict(data)
    data = resolve_omega(data)
    if data.get("omega") is None:
        data["omega"] = 2.0  # only a starting guess for the fit
    if kind in ("doublet_separation", "cluster_pull"):
        return ExperimentStudy.from_dict(data)
    return Protocol.from_dict(data)


def compare_files(protocol_path: str | Path, data_path: str | Path, out_dir: str | Path, overrides=()) -> Fit:
    """Read a protocol and a data CSV, fit, and write the comparison report into ``out_dir``.

    Everything is checked before anything is written; a degenerate or non-physical fit
    raises :class:`~virtlab.errors.FitError` and writes nothing.
    """
    from ..outputs import check_output_folder
    from ._compare_report import write_comparison_report

    protocol = load_protocol_with_units(protocol_path, overrides)
    if protocol.units is None:
        raise InputError("units", f"{protocol_path} has no units: block; measured data need the cell size and rigidity")
    data = read_measurements(data_path, unit_system(protocol.units), vocabulary_of(protocol))
    check_output_folder(out_dir, "compare")
    fit = fit_measurements(protocol, data)
    write_comparison_report(fit, out_dir)
    return fit
