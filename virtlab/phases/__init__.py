"""Stationary states of every kind, their continuation, and the periodic phases of paper Sec. IV.C (docs/phases.md)."""

from ._continuation import Branch, BranchPoint, Continuation, Event
from ._reports import write_phase_reports
from ._problem import PeriodicProblem, Point, solve_at
from ._stationary import Spectrum, constrained_spectrum, energy_along, project_onto_constraints, spectrum_at

__all__ = [
    "Branch",
    "BranchPoint",
    "Continuation",
    "Event",
    "PeriodicProblem",
    "Point",
    "Spectrum",
    "constrained_spectrum",
    "energy_along",
    "project_onto_constraints",
    "solve_at",
    "spectrum_at",
    "write_phase_reports",
]
