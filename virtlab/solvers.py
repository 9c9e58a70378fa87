"""How a scene is relaxed along a load: the Solver interface, its result types, and the analytic solver.

A solver turns a :class:`~virtlab.scene.Scene` and a load schedule into a :class:`LoadTest`: the unloaded
(force-free) reference state, the states at the prescribed spacings R (:class:`CellStates`, the one table
schema shared by every solver), the failure point, the transitions between branches met on the way
(:class:`LoadEvent`) and cell outlines.  The protocols and measurements only ever talk to this interface,
so the discrete-curve solver plugs in beside the analytic cell.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

from . import analytic
from .errors import SolverError
from .scene import Scene
from .types import FloatArray

if TYPE_CHECKING:  # pragma: no cover
    from .protocols import LoadSchedule


@dataclass(frozen=True)
class CellStates:
    """Relaxed cells, one entry per prescribed spacing; per-cell quantities, kappa = 1, L = 2 pi.

    Attributes
    ----------
    spacing : R, centre-to-centre distance of neighbours
    energy : E per cell (bending minus adhesion, Eq. 1)
    force : dE/dR per cell, positive in tension
    stiffness : d^2E/dR^2 per cell, along the branch the state is on
    contact_length : B, adhesion length of one contact (the shortest, if they differ)
    height : H, extent across the load (Eq. 29)
    height_slope : dH/dR
    line_tension : gamma, multiplier of the length constraint (Omega = E + gamma L + dp A, Eq. 2)
    pressure_difference : Delta p, multiplier of the area constraint (0 without one)
    min_eigenvalue : smallest eigenvalue of the constrained Hessian (L2 metric modulo rigid motions), where computed
    index : unstable directions of the constrained Hessian, counted in full (0: stable; -1: no verdict, e.g.
        at the failure point B = 0 where the constrained Hessian is degenerate), where computed
    """

    spacing: FloatArray
    energy: FloatArray
    force: FloatArray
    stiffness: FloatArray
    contact_length: FloatArray
    height: FloatArray
    height_slope: FloatArray
    line_tension: FloatArray
    pressure_difference: FloatArray
    min_eigenvalue: FloatArray | None = None
    index: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.spacing)

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if value is not None and not np.all(np.isfinite(value)):
                raise SolverError(f"non-finite {f.name} in a relaxed state")

    @staticmethod
    def concat(parts: "list[CellStates]") -> "CellStates":
        out = {}
        for f in fields(CellStates):
            values = [getattr(p, f.name) for p in parts]
            out[f.name] = None if any(v is None for v in values) else np.concatenate(values)
        return CellStates(**out)

    def take(self, index) -> "CellStates":
        return CellStates(
            **{
                f.name: (None if getattr(self, f.name) is None else np.atleast_1d(getattr(self, f.name)[index]))
                for f in fields(self)
            }
        )


@dataclass(frozen=True)
class LoadEvent:
    """A transition met along a load: what happened, where, and what it did to the state.

    ``kind``: ``bifurcation`` (the followed state loses stability to another branch), ``fold`` (the branch
    turns back), ``contact_vanishes`` (pull-off), ``feasibility_edge``, ``unstable_start``; ``action``:
    ``switched`` (continuously onto the other branch), ``jumped`` (to a distant stable state, energy
    released), ``followed`` (``branch: symmetric``: the unstable branch is kept), ``stopped``, ``descended``.
    """

    kind: str
    action: str
    spacing: float
    energy_before: float
    energy_after: float | None
    index_before: int
    index_after: int
    crossing: int
    description: str
    spacing_after: float | None = None
    released: float | None = None


@dataclass(frozen=True)
class Reference:
    """The unloaded (force-free) state and the response about it.

    ``stiffness`` and ``height_slope`` are d^2E/dR^2 and dH/dR on the branch through the state; they are
    moduli only if ``modulus_defined``: the state is stable and the followed path is smooth over
    ``linear_range`` (spacings between the nearest kinks of E(R) -- a switch or jump between branches, a
    fold -- or the edges of the admissible loads) by more than :data:`STRAIN_TOLERANCE` on both sides.
    ``stable_range`` is where the followed branch is stable around the state (narrower than the linear
    range when the branch is kept through a loss of stability, ``branch: symmetric``).  Without a modulus,
    ``stiffness_compression`` / ``stiffness_tension`` are one-sided secant stiffnesses over that strain
    (None where the side is not admissible) and ``note`` says why.
    """

    spacing: float
    energy: float
    height: float
    stiffness: float
    height_slope: float
    index: int | None
    linear_range: tuple[float, float]
    stable_range: tuple[float, float]
    modulus_defined: bool
    stiffness_compression: float | None = None
    stiffness_tension: float | None = None
    note: str = ""


@dataclass(frozen=True)
class Shape:
    """One cell outline (and its neighbours' placement) at one load, for figures."""

    label: str
    spacing: float
    outline: FloatArray
    stable: bool | None = None


@dataclass(frozen=True)
class LoadTest:
    """A scene taken through a load schedule by a solver.

    ``states`` has one row per prescribed spacing (cut at failure); ``reaches_failure``: its last row is
    the failure state itself (B = 0); ``cut``: the schedule ran past failure.  ``stability`` says how the
    index of each state was decided.
    """

    scene: Scene
    reference: Reference
    failure: CellStates | None
    states: CellStates
    cut: bool
    reaches_failure: bool
    events: tuple[LoadEvent, ...]
    shapes: tuple[Shape, ...]
    compressed_limit: float
    stability: str
    nodes_per_piece: int | None = None
    tolerance: float | None = None
    branch: str = "stable"


@runtime_checkable
class Solver(Protocol):
    """What every solver provides.  Physics only: no files, no YAML, no plots."""

    name: str

    def load_test(self, scene: Scene, schedule: "LoadSchedule", shapes: int = 0) -> LoadTest:
        """The reference state, the states along the schedule, the failure point, transitions and shapes."""

    def relax(self, scene: Scene, spacings: FloatArray) -> CellStates:
        """Relax at each spacing in order (the same branch choice as ``load_test``)."""

    def equilibrium(self, scene: Scene) -> CellStates:
        """The force-free state (one entry): R0, E0, and the stiffness and dH/dR there."""

    def failure(self, scene: Scene) -> CellStates:
        """The last state in tension, where the contact length reaches zero (one entry)."""

    def compressed_limit(self, scene: Scene) -> float:
        """The spacing approached under compression, where the model ends (exclusive)."""

    def reference(self, scene: Scene) -> Reference:
        """The unloaded state and the response about it (moduli where defined)."""


STRAIN_TOLERANCE = 1e-3  # a modulus needs the branch smooth over at least this strain on both sides


def pick_shapes(spacings: FloatArray, r0: float, r_fail: float, reaches_failure: bool, count: int, lattice_name: str) -> list[tuple[float, str, int | None]]:
    """Which loads to draw: ``count`` evenly spaced rows (by row number), with the unloaded state among them.

    Returns ``(spacing, label, row)``; ``row`` None for the unloaded state when it is not a row.  Rule:
    rows ``round(linspace(0, n - 1, count))``; if R0 lies inside the schedule and ``count >= 3``, the inner
    pick nearest R0 is replaced by R0 itself.  Labels give the strain (chain) or area strain (lattices).
    """
    n = len(spacings)
    if count == 0 or n == 0:
        return []
    rows = list(np.unique(np.round(np.linspace(0, n - 1, min(count, n))).astype(int)))
    picks: list[tuple[float, int | None]] = [(float(spacings[i]), int(i)) for i in rows]
    if len(picks) >= 3 and spacings[0] < r0 < spacings[-1]:
        inner = min(range(1, len(picks) - 1), key=lambda k: abs(picks[k][0] - r0))
        picks[inner] = (r0, None)
    out = []
    for r, row in picks:
        if row is None or abs(r - r0) < 1e-12 * max(1.0, r0):
            label = "unloaded (R0)"
        elif reaches_failure and row == n - 1:
            label = "failure"
        elif lattice_name == "chain":
            label = f"strain {(r - r0) / r0:+.3f}"
        else:
            label = f"area strain {(r / r0) ** 2 - 1:+.3f}"
        out.append((r, label, row))
    return out


class AnalyticSolver:
    """The exact unit cell (paper Sec. III): valid for Delta p = 0 and the symmetric lattices.

    ``stability=True``: the index of the symmetric cell at each spacing is decided by the full-cell
    discrete solver (the analytic cell cannot see symmetry-breaking modes), ``stability_nodes`` per piece.
    """

    name = "analytic"

    def __init__(self, stability: bool = True, stability_nodes: int = 13):
        if not isinstance(stability, bool):
            raise ValueError(f"stability must be true or false, got {stability!r}")
        self.stability = stability
        self.stability_nodes = int(stability_nodes)

    @staticmethod
    def _check(scene: Scene) -> None:
        if scene.reduced_volume is not None:
            raise SolverError(
                "the analytic cell has no area constraint (Delta p = 0); "
                "use solver: discrete for reduced_volume"
            )

    def relax(self, scene: Scene, spacings) -> CellStates:
        self._check(scene)
        return _from_analytic(analytic.states_at_spacing(scene.lattice, scene.adhesion, spacings))

    def equilibrium(self, scene: Scene) -> CellStates:
        self._check(scene)
        return _from_analytic(analytic.equilibrium(scene.lattice, scene.adhesion))

    def failure(self, scene: Scene) -> CellStates:
        self._check(scene)
        return _from_analytic(analytic.failure(scene.lattice, scene.adhesion))

    def compressed_limit(self, scene: Scene) -> float:
        return analytic.compressed_limit(scene.lattice)

    def outline(self, scene: Scene, spacing: float) -> FloatArray:
        st = analytic.states_at_spacing(scene.lattice, scene.adhesion, spacing)
        return analytic.outline(scene.lattice, scene.adhesion, float(st.shape_parameter[0]))

    def reference(self, scene: Scene) -> Reference:
        """The analytic cell's unloaded state (its stability is decided by :meth:`load_test` only)."""
        return self.symmetric_reference(scene)

    def symmetric_reference(self, scene: Scene) -> Reference:
        """The analytic cell's unloaded state as a reference, without a stability verdict (dense omega lines)."""
        self._check(scene)
        eq = self.equilibrium(scene)
        r_min, r_fail = self.compressed_limit(scene), float(self.failure(scene).spacing[0])
        return Reference(float(eq.spacing[0]), float(eq.energy[0]), float(eq.height[0]), float(eq.stiffness[0]),
                         float(eq.height_slope[0]), None, (r_min, r_fail), (r_min, r_fail), True)

    def load_test(self, scene: Scene, schedule: "LoadSchedule", shapes: int = 0) -> LoadTest:
        self._check(scene)
        eq, fail = self.equilibrium(scene), self.failure(scene)
        r0, r_fail = float(eq.spacing[0]), float(fail.spacing[0])
        r_min = self.compressed_limit(scene)
        spacings, cut = schedule.spacings(r0, r_fail)
        check_schedule(schedule, spacings, cut, r0, r_fail, r_min, scene)
        reaches = bool(np.isclose(spacings[-1], r_fail, rtol=1e-14, atol=0.0))
        head = [self.relax(scene, spacings[:-1])] if (reaches and len(spacings) > 1) else []
        states = CellStates.concat([*head, fail]) if reaches else self.relax(scene, spacings)
        index, stable_range, note = None, (r_min, r_fail), "not decided (the analytic cell has no symmetry-breaking modes)"
        if self.stability:
            from .discrete import symmetric_cell_stability

            intervals = symmetric_cell_stability(scene, float(np.min(states.spacing)), r_fail, self.stability_nodes)
            index = np.array([_index_in(intervals, r) for r in states.spacing])
            if reaches:
                index[-1] = -1  # at B = 0 the constrained Hessian is degenerate: no verdict
            stable_range = _stable_range_around(intervals, r0, r_min, r_fail)
            note = (f"the index of the symmetric cell (unstable directions of the constrained Hessian, counted in full) "
                    f"from the full-cell discrete solver at {self.stability_nodes} nodes per piece")
            states = _with_index(states, index)
        idx0 = None if index is None else _index_in(intervals, r0)
        # the analytic branch is smooth from the compressed limit to failure: a modulus where R0 is stable
        defined = idx0 in (None, 0)
        ref = Reference(r0, float(eq.energy[0]), float(eq.height[0]), float(eq.stiffness[0]), float(eq.height_slope[0]), idx0,
                        (r_min, r_fail), stable_range, defined, note="" if defined else "the symmetric cell is unstable at R0")
        picked = []
        for r, label, row in pick_shapes(spacings, r0, r_fail, reaches, shapes, scene.lattice.name):
            stable = None if index is None or row is None else bool(index[row] == 0) if index[row] >= 0 else None
            picked.append(Shape(label, r, self.outline(scene, r), stable))
        return LoadTest(scene, ref, fail, states, cut, reaches, (), tuple(picked), r_min, note,
                        None if not self.stability else self.stability_nodes, None, "symmetric")


def _index_in(intervals, r: float) -> int:
    for lo, hi, idx in intervals:
        if lo - 1e-12 <= r <= hi + 1e-12:
            return int(idx)
    return int(intervals[-1][2]) if r > intervals[-1][1] else int(intervals[0][2])


def _stable_range_around(intervals, r0: float, r_min: float, r_fail: float) -> tuple[float, float]:
    for lo, hi, idx in intervals:
        if lo - 1e-12 <= r0 <= hi + 1e-12:
            return (lo, hi) if idx == 0 else (r0, r0)
    return (r_min, r_fail)


def _with_index(states: CellStates, index: np.ndarray) -> CellStates:
    kw = {f.name: getattr(states, f.name) for f in fields(states)}
    kw["index"] = np.asarray(index, dtype=int)
    return CellStates(**kw)


def check_schedule(schedule, spacings, cut: bool, r0: float, r_fail: float, r_min: float, scene: Scene) -> None:
    """Refuse a load that no state can satisfy: below the compressed limit, or a single state past failure."""
    from .errors import InputError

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


def _from_analytic(st: analytic.AnalyticStates) -> CellStates:
    return CellStates(
        spacing=st.spacing,
        energy=st.energy,
        force=st.force,
        stiffness=st.stiffness,
        contact_length=st.contact_length,
        height=st.height,
        height_slope=st.height_slope,
        line_tension=st.line_tension,
        pressure_difference=np.zeros_like(st.spacing),
    )


_SOLVERS: dict[str, type] = {"analytic": AnalyticSolver}


def register_solver(name: str, factory: type) -> None:
    """Make a solver available to protocols under ``solver: name``."""
    _SOLVERS[name] = factory


def get_solver(name: str, **options) -> Solver:
    from .errors import InputError

    if name == "discrete" and name not in _SOLVERS:
        try:  # the discrete solver registers itself on import
            from . import discrete  # noqa: F401
        except ImportError:
            pass
    if name not in _SOLVERS:
        raise InputError("solver", f"unknown or unavailable solver {name!r}; available: {', '.join(sorted(_SOLVERS))}")
    return _SOLVERS[name](**options)


__all__ = ["AnalyticSolver", "CellStates", "LoadEvent", "LoadTest", "Reference", "Shape", "Solver", "check_schedule",
           "get_solver", "pick_shapes", "register_solver", "STRAIN_TOLERANCE"]
