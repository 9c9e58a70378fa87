"""A finite cluster is the same model without periodic images; the contact-point condition holds.

Reference: the paper's boundary condition at a detachment point (Eq. OB1, kappa_i = kappa_j = 1),
``k_a^2 + k_b^2 - 2 k_c^2 = 2 omega``: with a straight contact (k_c = 0) and mirror-symmetric arcs
(k_a = k_b) the free arcs leave the contact with curvature sqrt(omega), whatever dp is.  It is a
natural boundary condition, met weakly; on Legendre-Gauss-Lobatto points it converges spectrally
(on Chebyshev points with Clenshaw-Curtis weights only like N^-3.5, see docs/discrete_solver.md).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from virtlab.discrete import DiscreteSolver, doublet
from virtlab.discrete._kkt import KKTSystem, Layout
from virtlab.discrete._old_newton import constrained_min_eigenvalue, initial_multipliers, newton
from virtlab.discrete._solver import _Model
from virtlab.discrete._spectral import spectral
from virtlab.scene import Scene


def _end_curvatures(x, lay, piece, order):
    d = spectral(order).differentiation @ x[lay.theta(piece)]
    return d[0] / x[lay.ell(piece)], d[-1] / x[lay.ell(piece)]


def test_doublet_relaxes_from_a_crude_start_to_two_identical_cells():
    omega, order = 4.0, 48
    cluster = doublet()
    lay = Layout(cluster, order, False)
    u = spectral(order).nodes
    x = np.zeros(lay.size)
    contact = 0.8
    x[lay.theta(0)], x[lay.ell(0)] = 0.5 * math.pi, contact
    x[lay.junction(0)], x[lay.junction(1)] = (0.0, -0.5 * contact), (0.0, 0.5 * contact)
    for piece, start in ((1, 0.5 * math.pi), (2, 1.5 * math.pi)):  # full turns, not closed: a poor start
        x[lay.theta(piece)], x[lay.ell(piece)] = start + 2 * math.pi * u, 2 * math.pi - contact
    offsets = KKTSystem.tangent_offsets_from(cluster, order, x)
    system = KKTSystem(cluster, order, omega, None, offsets, x[lay.junction(0)].copy(), 0.5 * math.pi)
    conv = newton(system, x, initial_multipliers(system, x, 1.0), 1.0, tol=1e-11, max_iter=100)
    xs = conv.unknowns
    assert abs(xs[lay.ell(1)] - xs[lay.ell(2)]) < 1e-10
    gammas = conv.multipliers[lay.length_start : lay.length_start + 2]
    assert abs(gammas[0] - gammas[1]) < 1e-9
    assert np.ptp(xs[lay.theta(0)]) < 1e-10  # straight contact
    for piece in (1, 2):
        start, end = _end_curvatures(xs, lay, piece, order)
        assert abs(start - math.sqrt(omega)) < 1e-8 and abs(end - math.sqrt(omega)) < 1e-8
    assert constrained_min_eigenvalue(conv.evaluation, system.metric(xs)) > 0


@pytest.mark.parametrize("lattice,volume,spacing", [("chain", None, 1.6), ("chain", 0.9, 1.45), ("square", 0.98, 1.95), ("hexagonal", None, 1.95)])
def test_free_arcs_leave_the_contacts_with_curvature_root_omega(lattice, volume, spacing):
    omega = 4.0
    worst = {}
    for order in (12, 40):
        model = _Model(Scene(lattice, omega, volume), order, 1e-12, False, 1, "analytic")
        state = model.start(spacing)
        lay = model.system.layout
        errors = [
            abs(k - math.sqrt(omega))
            for piece, p in enumerate(model.cluster.pieces)
            if p.kind == "free"
            for k in _end_curvatures(state.unknowns, lay, piece, order)
        ]
        worst[order] = max(errors)
    assert worst[40] < 1e-8
    assert worst[40] < 1e-2 * worst[12]


def test_lattice_solver_accepts_any_lattice_cell_count_only_on_the_chain():
    with pytest.raises(ValueError):
        DiscreteSolver(17, cells_per_period=2).relax(Scene("square", 4.0), [1.8])
