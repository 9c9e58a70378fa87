"""Shared type aliases and option names (one place, as in xarray's ``types.py``)."""

from __future__ import annotations

from typing import Literal

import numpy as np
import numpy.typing as npt

LatticeName = Literal["chain", "square", "hexagonal"]
"""The periodic arrangements of the seed paper, Fig. 2: n = 2, 4, 6 contacts per cell."""

ProtocolKind = Literal["uniaxial_pull", "biaxial_pressure", "hexagonal_compression"]
SolverName = Literal["analytic", "discrete", "auto"]
ScheduleMeasure = Literal["strain", "area_strain", "spacing"]

FloatArray = npt.NDArray[np.float64]

LATTICES: tuple[LatticeName, ...] = ("chain", "square", "hexagonal")
PROTOCOL_KINDS: tuple[ProtocolKind, ...] = ("uniaxial_pull", "biaxial_pressure", "hexagonal_compression")
SOLVER_NAMES: tuple[SolverName, ...] = ("analytic", "discrete", "auto")
SCHEDULE_MEASURES: tuple[ScheduleMeasure, ...] = ("strain", "area_strain", "spacing")
