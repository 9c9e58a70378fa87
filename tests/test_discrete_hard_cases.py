"""Hard cases of the discrete solver: fixed area, feasibility edge, pull-off, extreme adhesion, bad starts.

References are independent of the code under test: the analytic cell (dp = 0), the stadium
bound v_max = R - R^2/4 (derived by hand: two half circles of radius R/2 and two straight
contacts of length pi (1 - R/2)), polygon areas of the outline, and finite differences.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from virtlab import analytic
from virtlab.discrete import DiscreteSolver
from virtlab.errors import SolverError
from virtlab.scene import Scene


def _polygon_area(points: np.ndarray) -> float:
    x, y = points[:, 0], points[:, 1]
    return 0.5 * float(np.sum(x[:-1] * y[1:] - x[1:] * y[:-1]))


# ---------------------------------------------------------------------------------------------
# area constraint


AREA_CASES = [
    ("chain", 0.8, 1.3), ("chain", 0.9, 1.45), ("chain", 0.98, 1.8),
    ("square", 0.8, 1.79), ("square", 0.9, 1.81), ("square", 0.95, 1.9), ("square", 0.98, 1.95),
    ("hexagonal", 0.8, 1.91), ("hexagonal", 0.9, 1.91), ("hexagonal", 0.98, 1.95),
]


@pytest.mark.parametrize("lattice,volume,spacing", AREA_CASES)
def test_fixed_area_is_met_and_costs_energy(lattice, volume, spacing):
    solver = DiscreteSolver(33)
    state = solver.relax_states(Scene(lattice, 4.0, volume), [spacing])[0]
    outline = solver.outline(Scene(lattice, 4.0, volume), spacing, points_per_piece=400)
    assert abs(_polygon_area(outline) - math.pi * volume) < 1e-4
    assert np.isfinite(state.pressure_difference[0]) and state.pressure_difference[0] != 0.0
    free = analytic.states_at_spacing(lattice, 4.0, spacing)
    # the constrained minimum cannot be below the unconstrained one at the same spacing
    assert state.energy >= free.energy[0] - 1e-10


def test_chain_area_between_straight_contacts_is_bounded_by_the_stadium():
    """v = 0.9 needs R >= 2 - 2 sqrt(1 - v) (paper Eq. Rs); below it the solver refuses and says why."""
    scene = Scene("chain", 4.0, 0.9)
    r_edge = 2.0 - 2.0 * math.sqrt(0.1)
    assert abs(DiscreteSolver(17).compressed_limit(scene) - r_edge) < 1e-12
    with pytest.raises(SolverError, match="v_max"):
        DiscreteSolver(17).relax(scene, [1.0])


def test_at_the_feasibility_edge_the_pressure_is_reported_undetermined():
    """omega = 4: v = (2 sqrt(omega) - 1)/omega = 3/4 and R = 2/sqrt(omega) = 1: the stadium is the only curve."""
    with pytest.raises(SolverError, match="undetermined"):
        DiscreteSolver(17).relax(Scene("chain", 4.0, 0.75), [1.0])


def test_near_the_edge_the_pressure_is_large():
    scene = Scene("chain", 4.0, 0.8)
    edge = DiscreteSolver(17).compressed_limit(scene)
    st = DiscreteSolver(33).relax_states(scene, [edge + 0.2, edge + 0.02])
    assert abs(st[1].pressure_difference[0]) > 10.0


def test_reduced_volume_close_to_one_is_solved():
    state = DiscreteSolver(33).relax_states(Scene("chain", 4.0, 0.99), [1.9])[0]
    assert state.residual < 1e-9 and np.isfinite(state.pressure_difference[0])


# ---------------------------------------------------------------------------------------------
# contacts, adhesion and compression at dp = 0


@pytest.mark.parametrize("lattice", ["chain", "square", "hexagonal"])
def test_contact_length_near_zero_still_matches_and_pull_off_is_reported(lattice):
    r_fail = float(analytic.failure(lattice, 4.0).spacing[0])
    r0 = float(analytic.equilibrium(lattice, 4.0).spacing[0])
    spacings = np.linspace(r0, r_fail - 1e-6, 8)
    solver = DiscreteSolver(33, stability=False)
    got = solver.relax(Scene(lattice, 4.0), spacings)
    ref = analytic.states_at_spacing(lattice, 4.0, spacings)
    assert got.contact_length[-1] < 1e-4
    assert np.max(np.abs(got.energy - ref.energy)) < 1e-9
    with pytest.raises(SolverError, match=r"reaches zero at R = ") as err:
        solver.relax(Scene(lattice, 4.0), [r_fail + 0.01])
    assert abs(err.value.state.spacing - r_fail) < 1e-9  # the failure state rides on the error


@pytest.mark.parametrize("omega", [1.01, 50.0])
@pytest.mark.parametrize("lattice", ["chain", "square", "hexagonal"])
def test_extreme_adhesion_matches_the_analytic_cell(lattice, omega):
    r0 = float(analytic.equilibrium(lattice, omega).spacing[0])
    r_fail = float(analytic.failure(lattice, omega).spacing[0])
    spacings = np.array([r0, 0.5 * (r0 + r_fail)])
    got = DiscreteSolver(49, stability=False).relax(Scene(lattice, omega), spacings)
    ref = analytic.states_at_spacing(lattice, omega, spacings)
    assert np.max(np.abs(got.energy - ref.energy) / np.maximum(1.0, np.abs(ref.energy))) < 1e-10
    assert np.max(np.abs(got.force - ref.force)) < 1e-8


@pytest.mark.parametrize("lattice,gap", [("chain", 0.05), ("square", 0.03), ("hexagonal", 0.02)])
def test_deep_compression_matches_the_analytic_cell(lattice, gap):
    spacing = analytic.compressed_limit(lattice) + gap
    got = DiscreteSolver(49, stability=False).relax(Scene(lattice, 4.0), [spacing])
    ref = analytic.states_at_spacing(lattice, 4.0, spacing)
    assert abs(got.energy[0] - ref.energy[0]) < 1e-9 * max(1.0, abs(ref.energy[0]))
    assert abs(got.force[0] - ref.force[0]) < 1e-7 * max(1.0, abs(ref.force[0]))


@pytest.mark.parametrize("lattice,factor", [("chain", 1.4), ("square", 1.06), ("hexagonal", 1.03)])
def test_poor_initial_guess_converges_to_the_same_state(lattice, factor):
    """Start from straight contacts and circular arcs (not a solution away from R0)."""
    spacing = factor * float(analytic.equilibrium(lattice, 4.0).spacing[0])
    got = DiscreteSolver(33, initial_shape="rounded").relax(Scene(lattice, 4.0), [spacing])
    ref = analytic.states_at_spacing(lattice, 4.0, spacing)
    assert abs(got.energy[0] - ref.energy[0]) < 1e-10 * max(1.0, abs(ref.energy[0]))
    assert got.min_eigenvalue[0] > 0


def test_two_cells_per_period_stay_identical_at_zero_pressure():
    spacings = np.array([0.8, 1.0, 1.6])
    one = DiscreteSolver(25).relax_states(Scene("chain", 4.0), spacings)
    two = DiscreteSolver(25, cells_per_period=2).relax_states(Scene("chain", 4.0), spacings)
    for a, b in zip(one, two):
        assert abs(a.energy - b.energy) < 1e-11
        assert abs(a.force - b.force) < 1e-10
        assert abs(a.stiffness - b.stiffness) < 1e-8
        assert np.allclose(b.contact_lengths, a.contact_length, atol=1e-11)
        cell0, cell1 = b.outlines
        assert np.allclose(cell1 - [b.spacing, 0.0], cell0, atol=1e-10)
        assert np.allclose(b.line_tension, a.line_tension[0], atol=1e-10)


def test_failure_of_the_solver_is_loud_not_nan():
    with pytest.raises(SolverError):
        DiscreteSolver(17).relax(Scene("chain", 4.0), [float("nan")])


@pytest.mark.parametrize("volume", [0.9, 0.98])
def test_energy_tends_to_the_stadium_at_the_feasibility_edge(volume):
    """Paper Eqs. Rs, ET1: at R_s = 2 - 2 sqrt(1 - v) the stadium is the only curve, E_t = pi/v + pi (1/v - omega) sqrt(1 - v)."""
    omega = 4.0
    r_s = 2.0 - 2.0 * math.sqrt(1.0 - volume)
    e_stadium = math.pi / volume + math.pi * (1.0 / volume - omega) * math.sqrt(1.0 - volume)
    solver = DiscreteSolver(33, stability=False)
    gaps = [e_stadium - solver.relax_states(Scene("chain", omega, volume), [r_s + d])[0].energy for d in (1e-3, 1e-4, 1e-5)]
    assert all(g > 0 for g in gaps)  # the relaxed cell beats the stadium once there is room
    assert gaps[0] > gaps[1] > gaps[2]  # and tends to it at the edge
    assert gaps[2] < 0.06


def test_force_free_spacing_with_fixed_area():
    solver = DiscreteSolver(33)
    scene = Scene("chain", 4.0, 0.98)
    eq = solver.equilibrium_state(scene)
    assert abs(eq.force) < 1e-9
    assert eq.spacing > solver.compressed_limit(scene)
    near = solver.relax_states(scene, [eq.spacing - 1e-3, eq.spacing + 1e-3])
    assert near[0].energy > eq.energy and near[1].energy > eq.energy  # a minimum in R (stiffness > 0)
    assert eq.stiffness > 0 and eq.min_eigenvalue > 0


def test_relaxing_at_the_failure_spacing_returns_the_failure_state():
    r_fail = float(analytic.failure("square", 4.0).spacing[0])
    got = DiscreteSolver(33, stability=False).relax(Scene("square", 4.0), [1.9, r_fail])
    assert got.contact_length[-1] == 0.0
    assert abs(got.energy[-1] - analytic.failure("square", 4.0).energy[0]) < 1e-9
