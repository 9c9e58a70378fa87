"""The discrete solver converges spectrally to the exact analytic cell at dp = 0 (paper Sec. III).

Reference: ``virtlab.analytic`` (exact to ~1e-15, itself checked against mpmath in test_analytic_cell.py). The
discrete solver follows the symmetric branch here (``branch="symmetric"``), the one the analytic cell
describes.  Energies are compared relative to ``max(|E|, kappa)``: E passes through zero (at omega = 4 the
chain cell has E ~ 0.01), where a plain relative error measures nothing but rounding.
"""

from __future__ import annotations

import numpy as np
import pytest

from virtlab import analytic
from virtlab.discrete import DiscreteSolver, contact_straightness
from virtlab.scene import Scene

OMEGA = 4.0
LATTICES = ["chain", "square", "hexagonal"]


def _spacings(lattice: str, omega: float = OMEGA) -> np.ndarray:
    """One compressed, the force-free and two stretched spacings."""
    r0 = float(analytic.equilibrium(lattice, omega).spacing[0])
    r_fail = float(analytic.failure(lattice, omega).spacing[0])
    r_min = analytic.compressed_limit(lattice)
    return np.array([r0 - 0.3 * (r0 - r_min), r0, r0 + 0.4 * (r_fail - r0), r0 + 0.8 * (r_fail - r0)])


def _errors(lattice: str, nodes: int, spacings: np.ndarray, omega: float = OMEGA) -> dict[str, float]:
    scene = Scene(lattice, omega)
    ref = analytic.states_at_spacing(lattice, omega, spacings)
    got = DiscreteSolver(nodes, tolerance=1e-11, stability=False, branch="symmetric").relax(scene, spacings)
    return {
        "energy": float(np.max(np.abs(got.energy - ref.energy) / np.maximum(np.abs(ref.energy), 1.0))),
        "force": float(np.max(np.abs(got.force - ref.force))),
        "stiffness": float(np.max(np.abs(got.stiffness - ref.stiffness) / np.abs(ref.stiffness))),
        "contact_length": float(np.max(np.abs(got.contact_length - ref.contact_length))),
        "height": float(np.max(np.abs(got.height - ref.height))),
        "height_slope": float(np.max(np.abs(got.height_slope - ref.height_slope))),
        "line_tension": float(np.max(np.abs(got.line_tension - ref.line_tension))),
    }


@pytest.mark.parametrize("lattice", LATTICES)
def test_energy_and_force_match_the_analytic_cell_with_at_most_64_nodes(lattice):
    err = _errors(lattice, 49, _spacings(lattice))
    assert err["energy"] <= 1e-10
    assert err["force"] <= 1e-8
    assert err["stiffness"] <= 1e-6
    assert err["contact_length"] <= 1e-10
    assert err["height"] <= 1e-9
    assert err["height_slope"] <= 1e-7
    assert err["line_tension"] <= 1e-8


@pytest.mark.parametrize("lattice", LATTICES)
def test_convergence_in_the_number_of_nodes_is_spectral(lattice):
    """Doubling N from 9 to 17 gains far more than the factor 4 of a second-order method."""
    spacings = _spacings(lattice)[[0, 2]]
    e9, e17, e33 = (_errors(lattice, n, spacings) for n in (9, 17, 33))
    for key in ("energy", "force"):
        assert e9[key] > 100.0 * e17[key], (key, e9[key], e17[key])
        # by N = 33 rounding is reached (the KKT residual floor grows like N^3 eps)
        assert e33[key] <= max(1e-3 * e9[key], 1e-11), (key, e9[key], e33[key])


@pytest.mark.parametrize("lattice", LATTICES)
def test_free_contacts_come_out_straight_at_zero_pressure(lattice):
    """The paper's Surface Evolver check (Sec. IV.C): without an area constraint the contacts are straight."""
    states = DiscreteSolver(33, branch="symmetric").relax_states(Scene(lattice, OMEGA), _spacings(lattice)[[0, 3]])
    for s in states:
        assert contact_straightness(s) < 1e-12


@pytest.mark.parametrize("lattice", LATTICES)
def test_equilibrium_and_failure_match_the_analytic_cell(lattice):
    solver = DiscreteSolver(33)
    scene = Scene(lattice, OMEGA)
    eq, ref = solver.equilibrium(scene), analytic.equilibrium(lattice, OMEGA)
    assert abs(eq.spacing[0] - ref.spacing[0]) < 1e-11
    assert abs(eq.force[0]) < 1e-11
    assert abs(eq.stiffness[0] - ref.stiffness[0]) < 1e-8 * ref.stiffness[0]
    assert abs(eq.height_slope[0] - ref.height_slope[0]) < 1e-7
    assert eq.index[0] == 0 and eq.min_eigenvalue[0] > 0.0  # the unloaded symmetric cell is stable
    fail, ref = solver.failure(scene), analytic.failure(lattice, OMEGA)
    assert abs(fail.spacing[0] - ref.spacing[0]) < 1e-9
    assert abs(fail.energy[0] - ref.energy[0]) < 1e-9
    assert abs(fail.force[0] - ref.force[0]) < 1e-8
    assert fail.contact_length[0] == 0.0


def test_outline_is_closed_centred_and_of_perimeter_two_pi():
    out = DiscreteSolver(33, branch="symmetric").outline(Scene("square", OMEGA), 1.8, points_per_piece=200)
    assert np.allclose(out[0], out[-1])
    seg = np.linalg.norm(np.diff(out, axis=0), axis=1).sum()
    assert abs(seg - 2 * np.pi) < 1e-4
    assert np.allclose(out[:-1].mean(axis=0), 0.0, atol=1e-2)
