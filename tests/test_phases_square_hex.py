"""Four neighbours (square lattice) against six (hexagonal) at omega = 4 (paper Fig. 15; docs/phases.md Sec. 7)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from virtlab import estimates
from virtlab.phases import _square_hex as sh

ORDER = 12


@pytest.fixture(scope="module")
def square_states():
    return {v: sh.square_optimum(v, 4.0, order=ORDER) for v in (0.88, 0.94)}


@pytest.fixture(scope="module")
def hexagonal_states():
    states, failures = sh.hexagonal_optima([0.90, 0.97], 4.0, order=ORDER)
    assert not failures
    return states


def _check_state(s: sh.LatticeState):
    assert abs(s.force) < 1e-8  # F = dE/dR = 0: the least energy over R
    assert s.kkt_residual < 1e-9
    assert s.area_residual < 1e-10
    assert s.index == 0 and s.lowest_eigenvalue > 0  # stable at fixed R
    assert s.lowest_eigenvalue_free_spacing > 0  # and with R free


def test_compared_states_are_force_free_stable_and_hold_the_area(square_states, hexagonal_states):
    for s in list(square_states.values()) + list(hexagonal_states.values()):
        _check_state(s)


def test_rhombus_at_094_is_the_papers_fig15a(square_states):
    s = square_states[0.94]
    assert s.shape == "rhombus" and s.neighbours_touching == 4
    edge = estimates.square_rhombus(0.94, 4.0).spacing  # the derived feasibility edge (corrected Eq. 47)
    assert edge < s.spacing < edge + 0.01  # the paper's 1.774 is shown beside ours in the report, not asserted
    assert not s.overlaps and s.neighbour_gap > 0.2


def test_rhombus_at_088_overlaps_its_diagonal_neighbours_and_is_excluded(square_states, hexagonal_states):
    s = square_states[0.88]
    assert s.overlaps and s.overlap_depth > 0.05 and s.neighbour_gap < -0.05
    assert not s.physical
    assert sh.lowest_physical(s, None) == "none"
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
        return sh.hexagonal_optimum(v, 4.0, order=order).energy - sh.square_optimum(v, 4.0, order=order, explore=False).energy

    below, above = gap(0.96, ORDER), gap(0.975, ORDER)
    assert below > 0 > above  # the six-neighbour state becomes the lower one as v rises
    assert abs(gap(0.975, 16) - above) < 1e-8


def test_overlap_test_sees_a_neighbour_pushed_into_the_cell(hexagonal_states):
    s = hexagonal_states[0.97]
    pt = s.point
    pr = sh.PeriodicProblem("hexagonal", 1, order=ORDER)
    pr.start_from_dp_zero(1.9, 4.0)
    assert sh.overlap_depth(pr, pt) == 0.0
    # the same shapes on a lattice 5 % tighter: neighbours' free arcs enter the cell
    squeezed = sh.Point(pt.z, pt.spacing, pt.volume, pt.adhesion)
    vecs = sh.lattice_vectors(pr, pt.spacing)
    assert np.linalg.norm(vecs[0]) == pytest.approx(pt.spacing)
    assert sh.overlap_depth_at(pr, squeezed, 0.95 * pt.spacing) > 0.0


def test_identity_shift_map_reproduces_the_hexagonal_state(hexagonal_states):
    s = hexagonal_states[0.97]
    pr = sh.PeriodicProblem("hexagonal", 1, order=ORDER)
    pr.start_from_dp_zero(1.9, 4.0)
    same = pr.with_shift_map(np.eye(2))
    assert same.energy_per_cell(s.point) == pytest.approx(s.energy, abs=1e-13)
    assert np.max(np.abs(same.residual(s.point))) < 1e-9
    assert np.allclose(sh.lattice_vectors(same, 1.0)[1], [0.5, math.sqrt(3) / 2])
