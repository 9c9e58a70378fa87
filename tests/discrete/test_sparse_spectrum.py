"""The lowest eigenpairs of a sparse system (Lanczos on the KKT factorisation) and the descent built on them.

A 5 x 5 square stack at 8 nodes a piece has a sparse KKT matrix (1813 rows).  Started from the cut circles at
v = 0.91 it converges to a symmetric state of index 3.  The references are dense and written here: a QR null space
``Z`` of the constraint Jacobian, the reduced Hessian ``Z^T H Z`` and the quotient metric assembled from the public
``metric`` and ``rigid_modes``, every eigenpair by ``scipy.linalg.eigh``.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse as sp

from virtlab.discrete import cluster_start, descend, metric, project_onto_constraints, rigid_modes, square_stack


@pytest.fixture(scope="module")
def saddle():
    st = cluster_start(square_stack(5), 4.0, 8, volume=0.91)
    assert sp.issparse(st.evaluation.matrix()) and st.index == 3
    return st


def _null_space(jac) -> np.ndarray:
    """An orthonormal basis of the null space of a full-row-rank ``J`` (the trailing columns of a complete QR of J^T)."""
    jac = jac.toarray()
    q, r = np.linalg.qr(jac.T, mode="complete")
    assert np.min(np.abs(np.diag(r))) > 1e-10 * np.max(np.abs(np.diag(r)))
    return q[:, jac.shape[0]:]


def _dense_reference(state):
    """``(mu, Z, Z^T H Z, Z^T G_q Z)``: the 10 lowest eigenvalues of the constrained Hessian in the quotient metric
    (of the whole dense pencil)."""
    ev = state.evaluation
    z = _null_space(ev.constraint_jacobian)
    h = ev.hessian.toarray() if sp.issparse(ev.hessian) else ev.hessian
    g = metric(state)
    r = rigid_modes(state)
    gz, gr = g[:, None] * z, g[:, None] * r
    gram = z.T @ gz - (gr.T @ z).T @ np.linalg.solve(r.T @ gr, gr.T @ z)
    reduced = z.T @ h @ z
    mu = sla.eigh(0.5 * (reduced + reduced.T), 0.5 * (gram + gram.T), eigvals_only=True, subset_by_index=[0, 9])
    return mu, z, reduced, gram


def test_the_lowest_eigenpairs_of_a_sparse_system_are_the_dense_ones(saddle):
    spec = saddle.spectrum(7)  # the 3 unstable pairs (the most negative Lanczos values) and the 4 least positive
    mu, z, reduced, gram = _dense_reference(saddle)
    assert np.count_nonzero(mu < 0) == 3 == spec.index
    np.testing.assert_allclose(spec.eigenvalues, mu[:7], rtol=1e-8, atol=1e-10)
    for j in range(7):  # each mode: in the null space of J, an eigenvector of the reduced pencil, of unit quotient norm
        u = z.T @ spec.modes[:, j]
        assert np.linalg.norm(z @ u - spec.modes[:, j]) < 1e-9
        assert np.linalg.norm(reduced @ u - spec.eigenvalues[j] * (gram @ u)) < 1e-7 * np.linalg.norm(reduced @ u) + 1e-10
        assert u @ gram @ u == pytest.approx(1.0, rel=1e-9)


def test_the_sparse_steps_are_the_dense_ones(saddle):
    """Reaches inside (``_descent._step``, ``_descent.steps_at``): the steps are not public, and their equality with
    the dense formulas (plain metric ``G``, ``U`` the G-orthonormal eigenvectors of the reduced pencil) is what makes the
    sparse descent and string the same algorithms as the dense ones: the saddle-free step
    ``-Z U diag(1/max(|mu|, floor)) U^T Z^T grad L``, the natural gradient ``-Z U U^T Z^T grad L`` and Newton's
    ``-Z U diag(1/mu) U^T Z^T grad L``.  Taken away from the stationary saddle, where the gradient is not zero."""
    from virtlab.discrete._descent import _multipliers, _step, steps_at

    pr = saddle.problem
    n = pr.n_x + pr.n_q
    spec = saddle.spectrum(3)
    x = project_onto_constraints(saddle, saddle.z[:n] + 0.02 * (spec.modes[:, 0] + spec.modes[:, 2]))
    lam = _multipliers(saddle, x)
    ev = pr.evaluate(np.concatenate([x, lam]), saddle.parameters)
    grad, step, stable = _step(saddle, x, lam, ev, 0.01, True)
    steps = steps_at(saddle, x, 0.01)
    z = _null_space(ev.constraint_jacobian)
    h = ev.hessian.toarray() if sp.issparse(ev.hessian) else ev.hessian
    g = np.concatenate([pr.system.metric(x), np.ones(pr.n_q)])
    mu, u = sla.eigh(z.T @ h @ z, z.T @ (g[:, None] * z))
    rg = u.T @ (z.T @ grad)
    dense = {"saddle_free": -z @ (u @ (rg / np.maximum(np.abs(mu), 0.01))), "natural": -z @ (u @ rg), "newton": -z @ (u @ (rg / mu))}
    assert not stable and np.min(mu) < 0 and np.count_nonzero(mu < 0.01) >= 4  # negative and soft pairs both altered
    assert steps.negatives == np.count_nonzero(mu < 0)
    np.testing.assert_allclose(steps.grad, grad, rtol=0, atol=1e-14)
    for name, ref in dense.items():
        assert np.max(np.abs(getattr(steps, name) - ref)) < 1e-8 * np.max(np.abs(ref)), name
    assert np.max(np.abs(step - dense["saddle_free"])) < 1e-8 * np.max(np.abs(dense["saddle_free"]))


def test_a_sparse_system_descends_from_its_saddle_to_a_stable_state(saddle):
    spec = saddle.spectrum(1)
    out = descend(saddle, spec.modes[:, 0], 0.05)
    assert out.index == 0 and out.residual < 1e-9
    assert out.energy < saddle.energy - 0.1  # the saddle's 3 unstable directions release energy of order 0.6


def test_where_the_inertia_is_undecided_the_step_takes_the_pairs_below_the_floor_from_the_shifted_pencil(saddle):
    """Reaches inside (``_descent._sparse_saddle_free``, not public): with the index unknown (as near a bifurcation,
    where the sparse inertia is not decided) the pairs below the floor come from ``H - floor G``; the step is the
    one with the index given, and the count of unstable pairs is the dense pencil's."""
    from virtlab.discrete._descent import _multipliers, _sparse_saddle_free

    pr = saddle.problem
    n = pr.n_x + pr.n_q
    spec = saddle.spectrum(3)
    x = project_onto_constraints(saddle, saddle.z[:n] + 0.02 * (spec.modes[:, 0] - spec.modes[:, 1]))
    lam = _multipliers(saddle, x)
    ev = pr.evaluate(np.concatenate([x, lam]), saddle.parameters)
    g = np.concatenate([pr.system.metric(x), np.ones(pr.n_q)])
    factor = pr.state(np.concatenate([x, lam]), saddle.parameters).kkt_factor
    known, count = _sparse_saddle_free(factor, ev, g, ev.residual[:n], 3, 0.05)
    unknown, counted = _sparse_saddle_free(factor, ev, g, ev.residual[:n], None, 0.05)
    assert count == counted == 3
    assert np.max(np.abs(known - unknown)) < 1e-8 * np.max(np.abs(known))
