"""The square lattice's rhombus phase (paper Fig. 15a, omega = 4, v = 0.94), its two periods, and square
against hexagonal contact (Fig. 15).

References: the derived feasibility edge (corrected Eq. 47) as a bound, finite differences of the energy for
the period forces, the hexagonal lattice's area per cell (sqrt 3/2) R^2, and a squeezed lattice that must overlap.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from virtlab import estimates
from virtlab.discrete import contact_tilts, lattice_vectors, overlap_depth
from virtlab.phases import (
    hexagonal_optima,
    hexagonal_optimum,
    lowest_physical,
    period_forces,
    period_stiffness,
    relax_two_periods,
    rhombus_phase,
    square_optimum,
    with_two_periods,
)

ORDER = 10


@pytest.fixture(scope="module")
def rhombus():
    return rhombus_phase(0.94, 4.0, order=ORDER)


def test_D4_cell_at_the_volume_is_a_saddle_that_turns_its_contacts(rhombus):
    assert rhombus.d4_start.index == 1
    assert abs(rhombus.d4_start.state.pressure_differences[0]) < 1e-8  # the dp = 0 cell, area pi v
    tilts = contact_tilts(rhombus.optimum)
    assert abs(tilts[0]) > 0.05 and abs(tilts[1]) == pytest.approx(np.pi / 2 - abs(tilts[0]), abs=1e-8)  # both turned alike


def test_rhombus_optimum_is_stable_just_above_the_derived_edge(rhombus):
    opt = rhombus.optimum
    assert opt.index == 0 and abs(opt.force("spacing")) < 1e-8
    edge = estimates.square_rhombus(0.94, 4.0).spacing  # the paper's 1.774 is shown in the report, not asserted
    assert edge < opt.parameters.spacing < edge + 0.01


def test_two_periods_relax_back_to_equal_and_equal_periods_are_a_saddle_of_E(rhombus):
    rel = relax_two_periods(rhombus.optimum, offset=1e-3)
    rx, ry = rel.periods
    assert abs(rx - ry) < 1e-10 and abs(rx - rhombus.optimum.parameters.spacing) < 1e-9
    assert max(abs(f) for f in period_forces(rel.final)) < 1e-9
    hess = period_stiffness(with_two_periods(rhombus.optimum))
    assert 0.5 * (hess[0, 0] - 2 * hess[0, 1] + hess[1, 1]) < 0  # along Rx - Ry the energy falls


def test_period_forces_are_the_derivatives_of_the_energy(rhombus):
    two = with_two_periods(rhombus.optimum)
    r = rhombus.optimum.parameters.spacing
    off = two.problem.solve(two.z, two.parameters.with_value("period_x", r + 2e-3).with_value("period_y", r - 2e-3))
    h = 1e-7  # E is stiff here (d2E/dRx2 ~ 5e3, varying fast near the edge): a small step
    energy = {}
    for dx in (-h, h):
        p = off.parameters.with_value("period_x", r + 2e-3 + dx)
        energy[dx] = off.problem.solve(off.z + dx * off.sensitivity("period_x"), p, tol=1e-13).energy_per_cell
    fx, fy = period_forces(off)
    assert abs(fx) > 1e-3 and abs(fy) > 1e-3  # both periods are loaded away from the optimum
    assert fx == pytest.approx((energy[h] - energy[-h]) / (2 * h), rel=1e-5)
    assert period_stiffness(off)[0, 0] == pytest.approx(off.stiffness("period_x"), rel=1e-9)


@pytest.fixture(scope="module")
def square_states():
    return {v: square_optimum(v, 4.0, order=ORDER) for v in (0.88, 0.94)}


@pytest.fixture(scope="module")
def hexagonal_states():
    states, failures = hexagonal_optima([0.90, 0.97], 4.0, order=ORDER)
    assert not failures
    return states


def _check(s):
    assert abs(s.force) < 1e-8  # F = dE/dR = 0: the least energy over R
    assert s.kkt_residual < 1e-9 and s.area_residual < 1e-10
    assert s.index == 0 and s.index_free_spacing == 0 and s.lowest_eigenvalue > 0 and s.lowest_eigenvalue_free_spacing > 0


def test_compared_states_are_force_free_stable_and_hold_the_area(square_states, hexagonal_states):
    for s in list(square_states.values()) + list(hexagonal_states.values()):
        _check(s)


def test_rhombus_at_094_is_the_papers_fig15a(square_states):
    s = square_states[0.94]
    assert s.shape == "rhombus" and s.neighbours_touching == 4
    edge = estimates.square_rhombus(0.94, 4.0).spacing
    assert edge < s.spacing < edge + 0.01
    assert not s.overlaps and s.neighbour_gap > 0.2


def test_rhombus_at_088_overlaps_its_diagonal_neighbours_and_is_excluded(square_states, hexagonal_states):
    s = square_states[0.88]
    assert s.overlaps and s.overlap_depth > 0.05 and s.neighbour_gap < -0.05
    assert not s.physical and lowest_physical(s, None) == "none"
    assert not hexagonal_states[0.90].overlaps


def test_hexagonal_state_at_090_has_six_curved_contacts_and_a_larger_period(hexagonal_states):
    s = hexagonal_states[0.90]
    assert s.neighbours_touching == 6 and s.shape.startswith("D2")
    b = sorted(s.contact_lengths)
    assert b[0] < 0.5 * b[1] and b[1] == pytest.approx(b[2], rel=1e-8)  # one short pair, two equal long pairs
    assert s.contact_straightness > 1e-3  # curved contacts
    assert s.spacing > math.sqrt(2 * math.pi * 0.9 / math.sqrt(3))  # room for area 0.9 pi: the paper's 1.77 is not


def test_energies_cross_between_096_and_0975_and_two_resolutions_agree():
    def gap(v, order):  # hexagonal minus square least energy per cell
        return hexagonal_optimum(v, 4.0, order=order).energy - square_optimum(v, 4.0, order=order, explore=False).energy

    below, above = gap(0.96, ORDER), gap(0.975, ORDER)
    assert below > 0 > above  # the six-neighbour state becomes the lower one as v rises
    assert abs(gap(0.975, 16) - gap(0.975, 12)) < 1e-8


def test_overlap_test_sees_a_neighbour_pushed_into_the_cell(hexagonal_states):
    st = hexagonal_states[0.97].state
    assert overlap_depth(st) == 0.0
    a1, a2 = lattice_vectors(st)
    assert np.linalg.norm(a1) == pytest.approx(st.parameters.spacing) and np.allclose(a2 / st.parameters.spacing, [0.5, math.sqrt(3) / 2])
    assert overlap_depth(st, image_scale=0.95) > 0.0  # the same shapes on a lattice 5 % tighter
