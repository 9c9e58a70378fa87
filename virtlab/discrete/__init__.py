"""The discrete-curve model and its equilibrium engine (docs/discrete_solver.md, docs/engine.md).

Cells are closed elastic curves made of spectral pieces (free arcs and shared contacts); one engine serves
periodic lattices and finite clusters.

Model
-----
Cluster, Piece, Traversal, glue, periodic_lattice, doublet : the graph of cells and contacts
System, Evaluation, Layout : the energy, constraints and exact derivatives (KKT residual and matrix)
Problem, Parameters, Geometry, Cells, State : a problem with its loads as parameters, and its states

Engine
------
newton, initial_multipliers : stationary states (minima and saddles)
constrained_spectrum, Spectrum, energy_along, project_onto_constraints, metric : stability (the index, counted in full)
rigid_modes, quotient_gram, quotient_metric : the rigid motions the gauge pins, and the metric modulo them (the spectrum's)
lowest_modes : the lowest eigenpairs of a sparse KKT system (Lanczos on its factorisation; every unstable one)
augmented_index : the index of a KKT matrix too large for a dense factorisation (from ``H + rho J^T J``)
spectral, Spectral : the nodes, quadrature and differentiation of one spectral piece
continuation, ContinuationOptions, Branch, BranchPoint, Event, Stop, StopReason : one pseudo-arclength engine
critical_modes, switch_branch : branch switching at a located bifurcation
descend : to the stable state an unstable one decays into
follow, Path, Transition : what a real sample does along a load (stable branch, switches, jumps)
fold_barrier, Barrier : the energy barrier between a stable state and the fold where its branch ends (the saddle past it)
minimum_energy_path, EnergyPath, IntermediateMinimum : the path between two minima of one contact graph and the saddle on it

Finite clusters and changing contacts
-------------------------------------
Arrangement, cell_chain, square_stack, hexagonal_stack, from_centres, cluster_start : the paper's clusters and a first state
start_angle, start_shape : the cut-circle start of an arrangement before any solve (its topology and unknowns)
Topology, Contact, topology_of, detach, attach : contact graphs and surgery on them (a state carried over)
Approach, closest_approaches, least_gap, overlap_depth_of : free arcs that touch, cells that overlap
Kiss, Pin, touch, release, point_forces : point contacts (cells, or a cell and a wall, pressing at a point)
zip_point : whether a point contact between cells would rather be a contact piece (seeded there, does it hold?)
Symmetry, symmetry_of : the point group of a state from its geometry

Virtual experiments (rigid plates, pulls)
-----------------------------------------
Wall, WallContact, plates, with_walls, cell_on_walls : flat plates cells touch or adhere to (``gap``, ``wall_adhesion``)
Pull, PullSpec, Anchor, with_pull, pulled_apart, extent : two marked points held apart (``separation``)
free_cell : one cell with nothing attached; ComeApart : the graph has fallen apart (cells separated)

Lattices and the periodic solver
--------------------------------
lattice_start, lattice_geometry, with_area : the paper's lattice cells as problems
DiscreteSolver, choose_resolution, symmetric_cell_stability, feasibility_limit : the Solver of the protocols
"""

from ..solvers import register_solver
from ._continuation import (
    Branch,
    BranchPoint,
    ContinuationOptions,
    Event,
    EventKind,
    Stop,
    StopReason,
    continuation,
    critical_modes,
    switch_branch,
)
from ._arrangements import Arrangement, cell_chain, cluster_start, from_centres, hexagonal_stack, square_stack, start_angle, start_shape
from ._descent import Touching, VanishingPiece, descend
from ._follow import Barrier, Path, Transition, fold_barrier, follow, stabilised, zip_point
from ._geometry import (
    centroid,
    centroids,
    contact_straightness,
    contact_tilts,
    distance_to_polyline,
    lattice_vectors,
    neighbour_gap,
    outline,
    overlap_depth,
    winding_numbers,
)
from ._graph import Cluster, Piece, Pull, Traversal, Wall, doublet, glue, periodic_lattice
from ._lattices import lattice_geometry, lattice_start, with_area
from ._linalg import augmented_index
from ._path import EnergyPath, IntermediateMinimum, minimum_energy_path
from ._newton import initial_multipliers, newton
from ._problem import PARAMETER_NAMES, Cells, Geometry, ParameterName, Parameters, Problem, State
from ._solver import DiscreteSolver, choose_resolution, feasibility_limit, force_free_between, symmetric_cell_stability
from ._spectral import Spectral, spectral
from ._stability import (
    Spectrum,
    constrained_spectrum,
    energy_along,
    lowest_modes,
    metric,
    project_onto_constraints,
    quotient_gram,
    quotient_metric,
    rigid_modes,
)
from ._symmetry import Symmetry, symmetry_of
from ._system import Evaluation, Layout, System
from ._topology import (Anchor, Approach, ComeApart, Kiss, Pin, body_label, point_forces, release, touch, Contact, PullSpec, Topology, WallContact, attach, closest_approaches, detach, least_gap,
                        overlap_depth_of, topology_of, with_pull)
from ._scenes import cell_on_walls, extent, free_cell, plates, pulled_apart, with_walls

register_solver("discrete", DiscreteSolver)

__all__ = [
    "Approach", "Arrangement", "Contact", "Symmetry", "Topology", "Touching", "VanishingPiece", "attach", "cell_chain",
    "closest_approaches", "cluster_start", "start_angle", "start_shape", "detach", "from_centres", "hexagonal_stack", "least_gap", "overlap_depth_of",
    "square_stack", "symmetry_of", "topology_of",
    "Anchor", "ComeApart", "Kiss", "Pin", "body_label", "point_forces", "release", "touch", "Pull", "PullSpec", "Wall", "WallContact", "cell_on_walls", "extent", "free_cell", "plates", "pulled_apart",
    "with_pull", "with_walls",
    "Branch", "BranchPoint", "Cells", "Cluster", "ContinuationOptions", "DiscreteSolver", "Evaluation", "Event", "EventKind",
    "Geometry", "Layout", "PARAMETER_NAMES", "ParameterName", "Parameters", "Path", "Piece", "Problem", "Spectrum", "State",
    "Stop", "StopReason", "System", "Transition", "Traversal", "centroid", "centroids", "choose_resolution",
    "constrained_spectrum", "lowest_modes", "quotient_metric", "contact_straightness", "contact_tilts", "continuation", "critical_modes", "descend",
    "distance_to_polyline", "doublet", "energy_along", "feasibility_limit", "follow", "force_free_between", "glue", "initial_multipliers", "stabilised", "Barrier", "fold_barrier", "EnergyPath", "IntermediateMinimum", "minimum_energy_path", "zip_point",
    "lattice_geometry", "lattice_start", "lattice_vectors", "neighbour_gap", "newton", "outline", "overlap_depth", "periodic_lattice",
    "project_onto_constraints", "Spectral", "spectral", "metric", "quotient_gram", "rigid_modes", "augmented_index",
    "switch_branch", "symmetric_cell_stability", "with_area", "winding_numbers",
]
