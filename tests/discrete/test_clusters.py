"""A finite cluster is the same model without periodic images; checked against a second method.

Reference: ``tests/references/cluster_reference.py``, a shooting method on the shape equations (paper Eqs.
EqG/Eq01-EqH with the contact conditions OB1-OB3), written independently of virtlab (mpmath-verified to 1e-13).
The doublet of two identical cells: straight contact, each free arc an elastica turning by 2 pi, leaving the
contact with curvature sqrt(omega) (paper Eq. W1).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from virtlab.discrete import Layout, Parameters, Problem, System, doublet, initial_multipliers
from virtlab.discrete import spectral
from tests.references import cluster_reference as ref


def _crude_doublet(order: int, contact: float = 0.8):
    """Two cells: a vertical contact and two free arcs that are full turns of a circle (not closed: a poor start)."""
    cluster = doublet()
    lay = Layout(cluster, order, ())
    u = spectral(order).nodes
    x = np.zeros(lay.size)
    x[lay.theta(0)], x[lay.ell(0)] = 0.5 * math.pi, contact
    x[lay.junction(0)], x[lay.junction(1)] = (0.0, -0.5 * contact), (0.0, 0.5 * contact)
    for piece, start in ((1, 0.5 * math.pi), (2, 1.5 * math.pi)):
        x[lay.theta(piece)], x[lay.ell(piece)] = start + 2 * math.pi * u, 2 * math.pi - contact
    windings = System.tangent_offsets_from(cluster, order, x)
    return cluster, x, windings


def _solve_doublet(omega: float, volume: float | None, order: int = 40):
    cluster, x, windings = _crude_doublet(order)
    problem = Problem(cluster, order, windings=windings, gauge_point=x[Layout(cluster, order, ()).junction(0)].copy(),
                      gauge_angle=0.5 * math.pi, area=False)
    params = Parameters(adhesion=omega)
    st = problem.solve(problem.pack(x, initial_multipliers(problem, x, params), params), params, tol=1e-11, max_iter=100)
    if volume is not None:
        from virtlab.discrete import ContinuationOptions, continuation
        from virtlab.discrete import with_area

        st = with_area(st)
        st = continuation(st.problem, st, "volume", ContinuationOptions(targets=(volume,), detect_bifurcation=False, max_pressure=None),
                          direction=1.0 if volume > st.parameters.volume else -1.0).last.state
    return st


def _end_curvatures(state, piece):
    lay, order = state.problem.layout, state.problem.order
    d = spectral(order).differentiation @ state.x[lay.theta(piece)]
    return d[0] / state.x[lay.ell(piece)], d[-1] / state.x[lay.ell(piece)]


@pytest.mark.parametrize("omega", [1.5, 4.0, 8.0])
def test_doublet_matches_the_shooting_reference_without_area_constraint(omega):
    st = _solve_doublet(omega, None)
    r = ref.doublet(omega)
    assert st.energy == pytest.approx(r.energy, abs=1e-9)
    assert st.contact_lengths[0] == pytest.approx(r.B, abs=1e-9)
    assert np.allclose(st.line_tensions, r.gamma, atol=1e-8)
    assert np.ptp(st.x[st.problem.layout.theta(0)]) < 1e-10  # the contact is straight
    for piece in (1, 2):
        for k in _end_curvatures(st, piece):
            assert abs(k - math.sqrt(omega)) < 1e-7  # paper Eq. W1
    assert st.index == 0


@pytest.mark.parametrize("omega,volume", [(4.0, 0.8), (4.0, 0.95), (8.0, 0.9)])
def test_doublet_with_fixed_area_matches_the_shooting_reference(omega, volume):
    st = _solve_doublet(omega, volume)
    r = ref.doublet(omega, volume)
    assert st.energy == pytest.approx(r.energy, abs=1e-9)
    assert st.contact_lengths[0] == pytest.approx(r.B, abs=1e-9)
    assert np.allclose(st.line_tensions, r.gamma, atol=1e-8)
    assert np.allclose(st.pressure_differences, r.dp, atol=1e-8)
    assert np.allclose(st.problem.system.cell_areas(st.x, st.lattice), math.pi * volume, atol=1e-12)


def test_a_load_step_of_a_square_stack_takes_the_undamped_newton_iterates():
    """Changing a 5 x 5 stack's areas by 0.1 %: the first full Newton step raises the KKT residual (the constraints'
    curvature times large multipliers) and the second lowers it far below the start.  Newton keeps the pair (its look
    ahead), so it lands in 4 iterations on the state that undamped Newton, written here with SciPy's sparse solver,
    reaches in 4; halving the first step to keep the residual monotone took 7."""
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    from virtlab.discrete import cluster_start, square_stack

    st = cluster_start(square_stack(5), 4.0, 8, volume=0.985)
    params = Parameters(adhesion=4.0, volume=0.984)
    pr = st.problem
    z = np.array(st.z)
    residuals = []
    for _ in range(8):
        ev = pr.evaluate(z, params)
        residuals.append(float(np.max(np.abs(ev.residual))))
        if residuals[-1] < 1e-11:
            break
        z = z - spla.spsolve(sp.csc_matrix(ev.matrix()), ev.residual)
    assert residuals[1] > residuals[0] and residuals[-1] < 1e-11 and len(residuals) <= 6, residuals
    relaxed = pr.solve(st.z, params)
    assert relaxed.iterations <= len(residuals) - 1
    assert np.max(np.abs(relaxed.z - z)) < 1e-9
