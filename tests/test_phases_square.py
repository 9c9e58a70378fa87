"""The square lattice's rhombus phase (paper Fig. 15a, omega = 4, v = 0.94) and its two periods."""

from __future__ import annotations

import numpy as np
import pytest

from virtlab import estimates
from virtlab.phases import _square as square

ORDER = 10


@pytest.fixture(scope="module")
def rhombus():
    return square.rhombus_phase(0.94, 4.0, order=ORDER)


def test_D4_cell_at_the_volume_is_a_saddle_that_turns_its_contacts(rhombus):
    pr = rhombus.problem
    assert rhombus.d4_start.index == 1
    assert abs(pr.pressure_differences(rhombus.d4_start.point)[0]) < 1e-8  # the dp = 0 cell, area pi v
    tilts = pr.contact_tilts(rhombus.optimum.point)
    assert abs(tilts[0]) > 0.05 and abs(tilts[1]) == pytest.approx(np.pi / 2 - abs(tilts[0]), abs=1e-8)  # both turned alike


def test_rhombus_optimum_is_stable_at_the_papers_spacing(rhombus):
    pr, opt = rhombus.problem, rhombus.optimum
    assert opt.index == 0
    assert abs(pr.force_per_cell(opt.point)) < 1e-8
    # just above the feasibility edge, the quarter-circle cell of the corrected Eq. 47 (the paper's value is
    # shown beside ours in reports/phases_square, not asserted here)
    edge = estimates.square_rhombus(0.94, 4.0).spacing
    assert edge < opt.point.spacing < edge + 0.01


def test_two_periods_relax_back_to_equal_and_both_forces_vanish(rhombus):
    rel = square.relax_two_periods(rhombus.problem, rhombus.optimum.point, offset=1e-3)
    rx, ry = rel.periods[-1]
    assert abs(rx - ry) < 1e-7 and abs(rx - rhombus.optimum.point.spacing) < 1e-7
    assert max(abs(f) for f in rel.forces[-1]) < 1e-8


def test_period_forces_are_the_derivatives_of_the_energy(rhombus):
    pr, pt = rhombus.problem, rhombus.optimum.point
    h = 3e-7
    r = pt.spacing
    p_up, s_up, _ = square._forces(pr, pt, r + 2e-3 + h, r - 2e-3)
    p_dn, s_dn, _ = square._forces(pr, pt, r + 2e-3 - h, r - 2e-3)
    p0, s0, f = square._forces(pr, pt, r + 2e-3, r - 2e-3)
    fd = (p_up.energy_per_cell(s_up) - p_dn.energy_per_cell(s_dn)) / (2 * h)
    assert f[0] == pytest.approx(fd, rel=1e-4)
