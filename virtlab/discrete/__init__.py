"""The discrete-curve solver: cells as closed elastic curves of spectral pieces (docs/discrete_solver.md).

Public API
----------
DiscreteSolver : the Solver of :mod:`virtlab.solvers` (registered as ``"discrete"``)
DiscreteState : the rich result of one relaxed state
choose_resolution : the smallest nodes_per_piece meeting a tolerance
Cluster, Piece, Traversal, periodic_lattice, doublet, glue : the graph of cells and contacts
"""

from ..solvers import register_solver
from ._graph import Cluster, Piece, Traversal, doublet, glue, periodic_lattice
from ._solver import DiscreteSolver, DiscreteState, choose_resolution

register_solver("discrete", DiscreteSolver)

__all__ = [
    "Cluster",
    "DiscreteSolver",
    "DiscreteState",
    "Piece",
    "Traversal",
    "choose_resolution",
    "doublet",
    "glue",
    "periodic_lattice",
]
