"""The symmetry-reduced domain (1/2n of the cell) agrees with the full cell where the state is symmetric."""

from __future__ import annotations

import numpy as np
import pytest

from virtlab import analytic
from virtlab.discrete import DiscreteSolver
from virtlab.scene import Scene


@pytest.mark.parametrize("lattice", ["chain", "square", "hexagonal"])
def test_reduced_domain_matches_the_analytic_cell(lattice):
    r0 = float(analytic.equilibrium(lattice, 4.0).spacing[0])
    r_fail = float(analytic.failure(lattice, 4.0).spacing[0])
    r_min = analytic.compressed_limit(lattice)
    spacings = np.array([r0 - 0.3 * (r0 - r_min), r0, r0 + 0.5 * (r_fail - r0), r0 + 0.9 * (r_fail - r0)])
    got = DiscreteSolver(25, symmetry="reduced").relax(Scene(lattice, 4.0), spacings)
    ref = analytic.states_at_spacing(lattice, 4.0, spacings)
    assert np.max(np.abs(got.energy - ref.energy) / np.maximum(1, np.abs(ref.energy))) < 1e-10
    assert np.max(np.abs(got.force - ref.force)) < 1e-8
    assert np.max(np.abs(got.stiffness - ref.stiffness) / ref.stiffness) < 1e-7
    assert np.max(np.abs(got.height - ref.height)) < 1e-9
    assert np.max(np.abs(got.height_slope - ref.height_slope)) < 1e-7
    assert np.max(np.abs(got.line_tension - ref.line_tension)) < 1e-8
    assert got.min_eigenvalue is None  # no stability verdict from a symmetric domain
    fail = DiscreteSolver(25, symmetry="reduced").failure(Scene(lattice, 4.0))
    assert abs(fail.spacing[0] - r_fail) < 1e-9


@pytest.mark.parametrize("lattice,volume,spacing", [("chain", 0.98, 1.85), ("square", 0.98, 1.95)])
def test_reduced_domain_matches_the_full_cell_with_fixed_area(lattice, volume, spacing):
    scene = Scene(lattice, 4.0, volume)
    full = DiscreteSolver(49, stability=False).relax(scene, [spacing])
    reduced = DiscreteSolver(33, symmetry="reduced").relax(scene, [spacing])
    assert abs(full.energy[0] - reduced.energy[0]) < 1e-9 * max(1.0, abs(full.energy[0]))
    assert abs(full.force[0] - reduced.force[0]) < 1e-7 * max(1.0, abs(full.force[0]))
    assert abs(full.pressure_difference[0] - reduced.pressure_difference[0]) < 1e-7 * abs(full.pressure_difference[0])
    assert abs(full.height[0] - reduced.height[0]) < 1e-8


def test_reduced_outline_is_the_full_outline():
    scene = Scene("hexagonal", 4.0)
    full = DiscreteSolver(25).outline(scene, 1.95, points_per_piece=50)
    reduced = DiscreteSolver(25, symmetry="reduced").outline(scene, 1.95, points_per_piece=50)
    # same closed curve: every point of one is on the other (up to the sampling)
    dist = np.min(np.linalg.norm(reduced[:, None, :] - full[None, :, :], axis=2), axis=1)
    assert dist.max() < 2e-2
    assert abs(np.linalg.norm(np.diff(reduced, axis=0), axis=1).sum() - 2 * np.pi) < 1e-3
