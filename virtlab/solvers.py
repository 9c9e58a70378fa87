"""How a scene is relaxed at prescribed spacing: the Solver interface and the analytic solver.

A solver turns a :class:`~virtlab.scene.Scene` and a sequence of spacings R into
:class:`CellStates`, the one table schema shared by every solver.  The protocols and
measurements only ever talk to this interface, so the discrete-curve solver plugs in beside
the analytic cell.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Protocol, runtime_checkable

import numpy as np

from . import analytic
from .errors import SolverError
from .scene import Scene
from .types import FloatArray


@dataclass(frozen=True)
class CellStates:
    """Relaxed cells, one entry per prescribed spacing; per-cell quantities, kappa = 1, L = 2 pi.

    Attributes
    ----------
    spacing : R, centre-to-centre distance of neighbours
    energy : E per cell (bending minus adhesion, Eq. 1)
    force : dE/dR per cell, positive in tension
    stiffness : d^2E/dR^2 per cell
    contact_length : B, adhesion length of one contact
    height : H, extent across the load (Eq. 29)
    height_slope : dH/dR
    line_tension : gamma, multiplier of the length constraint (Omega = E + gamma L + dp A, Eq. 2)
    pressure_difference : Delta p, multiplier of the area constraint (0 without one)
    min_eigenvalue : smallest eigenvalue of the constrained Hessian, where the solver computes it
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


@runtime_checkable
class Solver(Protocol):
    """What every solver provides.  Physics only: no files, no YAML, no plots."""

    name: str

    def relax(self, scene: Scene, spacings: FloatArray) -> CellStates:
        """Relax at each spacing in order (warm-starting along the sequence where that helps)."""

    def equilibrium(self, scene: Scene) -> CellStates:
        """The force-free state (one entry): R0, E0, and the stiffness and dH/dR there."""

    def failure(self, scene: Scene) -> CellStates:
        """The last state in tension, where the contact length reaches zero (one entry)."""

    def compressed_limit(self, scene: Scene) -> float:
        """The spacing approached under compression, where the model ends (exclusive)."""

    def outline(self, scene: Scene, spacing: float) -> FloatArray:
        """The closed outline of one cell at this spacing, shape (N, 2), centred on the cell."""


class AnalyticSolver:
    """The exact unit cell (paper Sec. III): valid for Delta p = 0 and the symmetric lattices."""

    name = "analytic"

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
