"""The exact analytic unit cell (seed paper Sec. III): straight contacts, Delta p = 0."""

from ._cell import (
    AnalyticStates,
    check_adhesion,
    compressed_limit,
    equilibrium,
    failure,
    failure_shape_parameter,
    outline,
    states,
    states_at_spacing,
)

__all__ = [
    "AnalyticStates",
    "check_adhesion",
    "compressed_limit",
    "equilibrium",
    "failure",
    "failure_shape_parameter",
    "outline",
    "states",
    "states_at_spacing",
]
