"""Stationary states of every kind: Newton on the KKT residual finds saddles, the constrained-Hessian
inertia classifies them, and the energy along each eigenvector (projected back onto the constraints)
rises or falls as the classification says (E - E0 = eps^2/2 mu + O(eps^3) on the constraint manifold)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from virtlab.discrete._initial import start_vector
from virtlab.errors import SolverError
from virtlab.phases import PeriodicProblem, energy_along, solve_at, spectrum_at
from virtlab.phases import _chain as chain
from virtlab.phases._problem import Point, rank_margin

ORDER = 12
OMEGA = 4.0


@pytest.fixture(scope="module")
def staircase():
    problem = PeriodicProblem("chain", 1, order=ORDER)
    bp, _ = chain.staircase_at(problem, 0.8, OMEGA)
    return problem, bp.point


@pytest.fixture(scope="module")
def symmetric_saddle():
    problem = PeriodicProblem("chain", 1, order=ORDER)
    _, branch = chain.symmetric_branch_in_volume(problem, 0.87, OMEGA)
    return problem, branch.points[-1].point


def _check_directions(problem, point, count):
    spec = spectrum_at(problem, point, count)
    for mu, d in zip(spec.eigenvalues, spec.directions.T):
        eps = 1e-3
        de = energy_along(problem, point, d, eps) / problem.cells
        predicted = 0.5 * eps**2 * mu
        assert np.sign(de) == np.sign(mu), (mu, de)
        assert de == pytest.approx(predicted, rel=0.05, abs=1e-10)
    return spec


def test_staircase_is_a_minimum_energy_rises_along_every_constrained_eigenvector(staircase):
    problem, point = staircase
    spec = _check_directions(problem, point, 6)
    assert spec.index == 0 and spec.stability == "stable"


def test_symmetric_cell_below_the_tilt_pitchfork_is_a_saddle_energy_falls_along_its_unstable_directions(symmetric_saddle):
    problem, point = symmetric_saddle
    spec = _check_directions(problem, point, 6)
    assert spec.index >= 2
    assert np.all(spec.eigenvalues[: spec.index] < 0) and np.all(spec.eigenvalues[spec.index :] > 0)


def test_newton_on_the_kkt_residual_returns_to_the_saddle_not_to_a_minimum(symmetric_saddle):
    problem, point = symmetric_saddle
    spec = spectrum_at(problem, point, 6)
    n = problem.size
    z = point.z.copy()
    z[:n] += 1e-3 * spec.directions[:, 0]  # a push downhill
    back = solve_at(problem, Point(z, point.spacing, point.volume, point.adhesion))
    assert np.max(np.abs(back.z[:n] - point.z[:n])) < 1e-7
    assert spectrum_at(problem, back, 6).index == spec.index


def test_gauge_modes_are_removed_no_zero_eigenvalue_at_a_regular_state(staircase):
    problem, point = staircase
    spec = spectrum_at(problem, point, None)
    assert spec.nullity == 0
    assert spec.eigenvalues[0] > 1.0  # the staircase's softest mode at R = 1.3, v = 0.8


def test_the_stadium_at_the_feasibility_edge_is_reported_not_solved():
    """At v = v_max(R) = R - R^2/4 the stadium is the only feasible curve: the length and area gradients
    become dependent (the Jacobian's rank margin collapses as N grows) and Newton raises instead of
    returning an arbitrary dp."""
    spacing = 1.2
    v_max = spacing - spacing**2 / 4.0
    margins = []
    for order in (12, 24):
        problem = PeriodicProblem("chain", 1, order=order)
        regular = problem.start_from_dp_zero(spacing, OMEGA)  # also fixes windings and gauge
        x = start_vector(problem.cluster, order, problem.lattice, OMEGA, spacing, "rounded")
        sys = problem.system(v_max, OMEGA)
        assert sys.cell_area(x, 0, spacing) == pytest.approx(math.pi * v_max, rel=1e-12)
        ev = sys.evaluate(x, np.zeros(problem.constraints), spacing)
        margins.append(rank_margin(ev) / rank_margin(problem.evaluate(regular)))
        point = Point(np.concatenate([x, np.zeros(problem.constraints)]), spacing, v_max, OMEGA)
        with pytest.raises(SolverError):
            solve_at(problem, point)
    assert margins[0] < 1e-1 and margins[1] < 0.5 * margins[0]
