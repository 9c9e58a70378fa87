"""Pseudo-arclength continuation: branch points found by the sign of the bordered determinant and
switched onto, folds passed through, and the staircase's turn at the feasibility edge R_s (Eq. 44)."""

from __future__ import annotations

import numpy as np
import pytest

from virtlab import estimates
from virtlab.phases import PeriodicProblem
from virtlab.phases import _chain as chain

ORDER = 12
OMEGA = 4.0
VOLUME = 0.8


@pytest.fixture(scope="module")
def staircase():
    problem = PeriodicProblem("chain", 1, order=ORDER)
    bp, event = chain.staircase_at(problem, VOLUME, OMEGA)
    branch = chain.follow_in_spacing(problem, bp, towards=chain.spacing_edge(VOLUME) - 0.05, max_points=60)
    return problem, bp, event, branch


def test_tilt_pitchfork_is_detected_on_the_symmetric_branch_and_the_new_branch_tilts(staircase):
    problem, bp, event, _ = staircase
    assert event.kind == "bifurcation"
    assert abs(event.at.spectrum.eigenvalues[0]) < 1e-3  # the critical eigenvalue crosses zero there
    # the symmetric branch starts from the dp = 0 cell at R = 1.3 (its own area) and loses stability on the way to v = 0.8
    assert VOLUME < event.at.point.volume < 1.0
    s = chain.summarise(problem, bp)
    assert abs(s.tilt[0]) > 0.3 and s.index == 0
    assert s.pressure_difference > 0  # Omega = E + gamma L + dp A: the staircase wants to shed area


def test_both_sides_of_the_pitchfork_are_mirror_staircases(staircase):
    problem, _, event, _ = staircase
    from virtlab.phases import Continuation

    cont = Continuation(problem, "volume")
    plus, minus = cont.switch(event, 0.02, 1.0), cont.switch(event, 0.02, -1.0)
    t_plus, t_minus = problem.contact_tilts(plus.point)[0], problem.contact_tilts(minus.point)[0]
    assert t_plus * t_minus < 0 and abs(t_plus + t_minus) < 1e-4 * max(abs(t_plus), 1e-3) + 1e-6


def test_continuation_in_R_runs_through_the_turn_at_the_feasibility_edge(staircase):
    problem, _, _, branch = staircase
    r_s = chain.spacing_edge(VOLUME)
    assert branch.folds, branch.stopped
    r = branch.values()
    turn = int(np.argmin(r))
    assert 0 < turn < len(r) - 1  # points on both sides of the turn
    assert r.min() == pytest.approx(r_s, abs=5e-4) and r.min() >= r_s
    tilts = np.array([problem.contact_tilts(bp.point)[0] for bp in branch.points])
    assert tilts[0] * tilts[-1] < 0  # through the turn onto the mirror staircase
    assert all(bp.index == 0 for k, bp in enumerate(branch.points) if abs(k - turn) > 2)


def test_staircase_least_energy_is_at_the_turn_and_below_the_stadium_estimate(staircase):
    problem, _, _, branch = staircase
    low, how = chain.lowest_along(problem, branch)
    e = problem.energy_per_cell(low.point)
    assert "turn" in how
    assert 0.0 < e < estimates.chain_stadium(VOLUME, OMEGA).energy


def test_bordered_determinant_changes_sign_only_at_branch_points(staircase):
    _, _, _, branch = staircase
    signs = np.array([bp.bordered_sign for bp in branch.points])
    changes = int(np.sum(signs[1:] != signs[:-1]))
    assert changes == len(branch.bifurcations)


@pytest.mark.parametrize("volume", [0.6, 0.8])
def test_switch_from_the_staircase_onto_the_D2_branch_finds_the_zero_force_optimum(volume):
    problem, bp = chain.optimal_spacing_state(volume, OMEGA, order=ORDER)
    r_s = chain.spacing_edge(volume)
    assert abs(problem.force_per_cell(bp.point)) < 1e-8
    assert r_s < bp.point.spacing < r_s + 5e-4
    assert abs(problem.contact_tilts(bp.point)[0]) < 1e-8  # on the D2 branch, not back on the staircase
    assert bp.index == 0


def test_continuation_in_adhesion_follows_the_envelope_theorem(staircase):
    """dE/domega along a branch at fixed R, v is -(contact length) per cell (energy -omega B per contact piece)."""
    from virtlab.phases import Continuation

    problem, bp, _, _ = staircase
    cont = Continuation(problem, "adhesion")
    branch = cont.run(cont.begin(bp.point, sign=1.0), stop_at=4.05, step=0.01, max_points=40)
    assert branch.stopped.startswith("reached")
    omegas = branch.values()
    energies = np.array([problem.energy_per_cell(p.point) for p in branch.points])
    slopes = -np.array([problem.contact_lengths(p.point)[0] for p in branch.points])
    integral = np.sum(0.5 * (slopes[1:] + slopes[:-1]) * np.diff(omegas))
    assert energies[-1] - energies[0] == pytest.approx(integral, rel=1e-4)
    assert all(p.point.spacing == bp.point.spacing and p.point.volume == VOLUME for p in branch.points)
