"""The chain's three phases near R_s (paper Figs. 12-13) at omega = 4, v = 0.8, at a coarse resolution:
staircase and zig-zag born at two pitchforks of the D2 branch, the D2 optimum between them, no barrier."""

from __future__ import annotations

import numpy as np
import pytest

from virtlab import estimates
from virtlab.phases import _chain as chain

ORDER = 10
OMEGA, VOLUME = 4.0, 0.8


@pytest.fixture(scope="module")
def phases():
    return chain.chain_phases(VOLUME, OMEGA, order=ORDER, zigzag_spacing=1.10, saddle_points=5, zigzag_depth=0.006)


def test_staircase_and_zigzag_are_born_at_two_pitchforks_just_above_R_s(phases):
    r_s = chain.spacing_edge(VOLUME)
    r_p, r_z = phases.staircase_birth.point.spacing, phases.zigzag_birth.point.spacing
    assert r_s < r_z < phases.optimum.point.spacing < r_p < r_s + 3e-4


def test_staircase_tilts_all_cells_alike_and_zigzag_alternates_them(phases):
    pr = phases.problem
    stair = pr.contact_tilts(phases.staircase[len(phases.staircase) // 2].point)
    zz = pr.contact_tilts(phases.at_points["c"].point)
    assert stair[0] == pytest.approx(stair[1], rel=1e-8) and abs(stair[0]) > 1e-2
    assert zz[0] == pytest.approx(-zz[1], rel=1e-8) and abs(zz[0]) > 1e-2
    heights = pr.centroids(phases.at_points["c"].point)[:, 1]
    assert abs(heights[0] - heights[1]) > 1e-2  # consecutive cells offset up and down


def test_every_branch_is_stable_at_fixed_spacing_and_pressures_have_the_papers_signs(phases):
    pr = phases.problem
    for pts in (phases.staircase[:-2], phases.symmetric[2:-2], phases.zigzag[3:]):
        assert all(bp.index == 0 for bp in pts)
    assert all(bp.index >= 1 for bp in phases.symmetric_saddle)
    dp = lambda bp: float(np.mean(pr.pressure_differences(bp.point)))  # noqa: E731
    assert dp(phases.staircase[0]) > 0 > dp(phases.at_points["c"])  # paper: +2.48 and -2.65


def test_D2_optimum_has_zero_force_least_energy_and_no_barrier(phases):
    pr = phases.problem
    e_opt = pr.energy_per_cell(phases.optimum.point)
    assert abs(pr.force_per_cell(phases.optimum.point)) < 1e-8
    e_path = [pr.energy_per_cell(bp.point) for bp in phases.symmetric]
    assert e_opt <= min(e_path) + 1e-12
    assert e_opt < pr.energy_per_cell(phases.staircase_birth.point)
    assert e_opt < pr.energy_per_cell(phases.zigzag_birth.point)
    assert e_opt < estimates.chain_stadium(VOLUME, OMEGA).energy
    # away from the transition both branches pull towards it: F > 0 on the staircase, F < 0 on the zig-zag
    assert pr.force_per_cell(phases.staircase[0].point) > 0 > pr.force_per_cell(phases.zigzag[-1].point)
