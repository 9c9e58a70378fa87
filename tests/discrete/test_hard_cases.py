"""Hard cases of the discrete solver: fixed area, feasibility edge, pull-off, extreme adhesion, bad starts.

References are independent of the code under test: the analytic cell (dp = 0), the stadium bound
v_max = R - R^2/4 (derived by hand: two half circles of radius R/2 and two straight contacts of length
pi (1 - R/2)), polygon areas of the outline, and finite differences.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from virtlab import analytic, estimates
from virtlab.discrete import DiscreteSolver, choose_resolution, feasibility_limit, outline
from virtlab.errors import SolverError
from virtlab.scene import Scene


def _polygon_area(points: np.ndarray) -> float:
    x, y = points[:, 0], points[:, 1]
    return 0.5 * float(np.sum(x[:-1] * y[1:] - x[1:] * y[:-1]))


AREA_CASES = [("chain", 0.8, 1.3), ("chain", 0.98, 1.8), ("square", 0.9, 1.81), ("square", 0.98, 1.95), ("hexagonal", 0.97, 1.95)]


@pytest.mark.parametrize("lattice,volume,spacing", AREA_CASES)
def test_fixed_area_is_met_and_costs_energy(lattice, volume, spacing):
    state = DiscreteSolver(25).relax_states(Scene(lattice, 4.0, volume), [spacing])[0]
    assert abs(_polygon_area(outline(state, 0, 400)) - math.pi * volume) < 1e-4
    assert state.index == 0  # the load test reports the stable state there
    free = analytic.states_at_spacing(lattice, 4.0, spacing)
    # the constrained minimum cannot be below the unconstrained one at the same spacing
    assert state.energy_per_cell >= free.energy[0] - 1e-10


def test_chain_area_between_straight_contacts_is_bounded_by_the_stadium():
    """v = 0.9 needs R >= 2 - 2 sqrt(1 - v) (paper Eq. 44); below it the solver refuses and says why."""
    scene = Scene("chain", 4.0, 0.9)
    assert abs(feasibility_limit(scene) - (2.0 - 2.0 * math.sqrt(0.1))) < 1e-12
    with pytest.raises(SolverError, match="v_max"):
        DiscreteSolver(17).relax(scene, [1.0])


def test_at_the_optimum_volume_the_stadium_is_the_only_curve_and_the_solver_says_so():
    """omega = 4: v* = (2 sqrt(omega) - 1)/omega = 3/4, where R_s = 2/sqrt(omega) = 1 and the stadium is both the
    dp = 0 cell and the only feasible curve at R = 1: the constraints are degenerate there."""
    with pytest.raises(SolverError):
        DiscreteSolver(17).relax(Scene("chain", 4.0, 0.75), [1.0])


def test_a_lattice_whose_stable_state_needs_another_contact_graph_says_so():
    """Hexagonal, v = 0.9: past a bifurcation every stable continuation loses a contact (a topology change the
    periodic six-contact graph cannot represent): the solver stops and says why instead of reporting a saddle."""
    with pytest.raises(SolverError, match="another contact graph"):
        DiscreteSolver(17).relax(Scene("hexagonal", 4.0, 0.9), [1.91])


def test_reduced_volume_close_to_one_is_solved():
    st = DiscreteSolver(33).relax(Scene("chain", 4.0, 0.99), [1.9])
    assert np.isfinite(st.pressure_difference[0]) and st.index[0] == 0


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
    with pytest.raises(SolverError, match=r"reaches zero at R = "):
        solver.relax(Scene(lattice, 4.0), [r_fail + 0.01])


@pytest.mark.parametrize("omega", [1.01, 50.0])
@pytest.mark.parametrize("lattice", ["chain", "square", "hexagonal"])
def test_extreme_adhesion_matches_the_analytic_cell(lattice, omega):
    r0 = float(analytic.equilibrium(lattice, omega).spacing[0])
    r_fail = float(analytic.failure(lattice, omega).spacing[0])
    spacings = np.array([r0, 0.5 * (r0 + r_fail)])
    got = DiscreteSolver(49, stability=False, branch="symmetric").relax(Scene(lattice, omega), spacings)
    ref = analytic.states_at_spacing(lattice, omega, spacings)
    assert np.max(np.abs(got.energy - ref.energy) / np.maximum(1.0, np.abs(ref.energy))) < 1e-10
    assert np.max(np.abs(got.force - ref.force)) < 1e-8


@pytest.mark.parametrize("lattice,gap", [("chain", 0.05), ("square", 0.03), ("hexagonal", 0.02)])
def test_deep_compression_of_the_symmetric_cell_matches_the_analytic_cell(lattice, gap):
    spacing = analytic.compressed_limit(lattice) + gap
    got = DiscreteSolver(49, stability=False, branch="symmetric").relax(Scene(lattice, 4.0), [spacing])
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
    assert got.min_eigenvalue[0] > 0 and got.index[0] == 0


def test_two_cells_per_period_stay_identical_at_zero_pressure():
    spacings = np.array([0.8, 1.0, 1.6])
    one = DiscreteSolver(25).relax(Scene("chain", 4.0), spacings)
    two_solver = DiscreteSolver(25, cells_per_period=2)
    two = two_solver.relax(Scene("chain", 4.0), spacings)
    assert np.max(np.abs(one.energy - two.energy)) < 1e-11
    assert np.max(np.abs(one.force - two.force)) < 1e-10
    assert np.max(np.abs(one.stiffness - two.stiffness)) < 1e-8
    assert np.max(np.abs(one.line_tension - two.line_tension)) < 1e-10
    for st in two_solver.relax_states(Scene("chain", 4.0), spacings):
        cell0, cell1 = outline(st, 0), outline(st, 1)
        assert np.allclose(cell1 - [st.parameters.spacing, 0.0], cell0, atol=1e-10)


def test_failure_of_the_solver_is_loud_not_nan():
    with pytest.raises(SolverError):
        DiscreteSolver(17).relax(Scene("chain", 4.0), [float("nan")])


@pytest.mark.parametrize("volume", [0.9, 0.98])
def test_energy_tends_to_the_stadium_at_the_feasibility_edge(volume):
    """Paper Eqs. 44-45: at R_s = 2 - 2 sqrt(1 - v) the stadium is the only curve, E_t = pi/v + pi (1/v - omega) sqrt(1 - v)."""
    omega = 4.0
    r_s = 2.0 - 2.0 * math.sqrt(1.0 - volume)
    e_stadium = math.pi / volume + math.pi * (1.0 / volume - omega) * math.sqrt(1.0 - volume)
    solver = DiscreteSolver(33, stability=False)
    gaps = [e_stadium - solver.relax(Scene("chain", omega, volume), [r_s + d]).energy[0] for d in (1e-3, 1e-4, 1e-5)]
    assert all(g > 0 for g in gaps)  # the relaxed cell beats the stadium once there is room
    assert gaps[0] > gaps[1] > gaps[2]  # and tends to it at the edge
    assert gaps[2] < 0.06


@pytest.mark.parametrize("v", [0.8, 0.9])
def test_area_constrained_optimum_is_stable_force_free_and_below_the_stadium(v):
    omega = 4.0
    solver = DiscreteSolver(25)
    state = solver.equilibrium(Scene("chain", omega, v))
    stadium = estimates.chain_stadium(v, omega)  # a feasible state at R_s: a variational upper bound
    assert abs(state.force[0]) < 1e-9 * max(1.0, state.stiffness[0])
    assert state.index[0] == 0 and state.min_eigenvalue[0] > 0
    assert stadium.spacing < state.spacing[0] < stadium.spacing + 0.01  # the paper: close to R_s (Eq. 44)
    assert state.energy[0] < stadium.energy
    near = solver.relax(Scene("chain", omega, v), [state.spacing[0] * (1 - 1e-6), state.spacing[0] * (1 + 1e-6)])
    assert np.all(near.energy > state.energy[0])  # the least energy over R


def test_relaxing_at_the_failure_spacing_returns_the_failure_state():
    r_fail = float(analytic.failure("square", 4.0).spacing[0])
    got = DiscreteSolver(33, stability=False).relax(Scene("square", 4.0), [1.9, r_fail])
    assert got.contact_length[-1] == 0.0 and got.index[-1] == -1
    assert abs(got.energy[-1] - analytic.failure("square", 4.0).energy[0]) < 1e-9


def test_chosen_resolution_meets_the_tolerance_against_the_analytic_cell():
    scene = Scene("square", 4.0)
    loose, tight = choose_resolution(scene, 1e-6), choose_resolution(scene, 1e-10)
    assert loose < tight <= 65
    r0 = float(analytic.equilibrium("square", 4.0).spacing[0])
    for nodes, tol in ((loose, 1e-6), (tight, 1e-10)):
        got = DiscreteSolver(nodes, stability=False).relax(scene, [r0 * 1.02])
        ref = analytic.states_at_spacing("square", 4.0, r0 * 1.02)
        assert abs(got.energy[0] - ref.energy[0]) <= 10 * tol * max(1.0, abs(ref.energy[0]))
    st = DiscreteSolver(tolerance=1e-10, stability=False).relax_states(scene, [r0 * 1.02])[0]
    assert st.problem.order + 1 == tight


def test_an_error_passed_on_with_its_residual_says_the_residual_once():
    """A caller that adds what it was doing to a solver's error, and passes the residual on, does not repeat it."""
    inner = SolverError("Newton did not converge in 80 iterations", residual=5.031e-2)
    outer = SolverError(f"no equilibrium found from the cut circles: {inner}", residual=inner.residual)
    assert str(outer).count("(residual 5.031e-02)") == 1 and str(outer).endswith("(residual 5.031e-02)")
