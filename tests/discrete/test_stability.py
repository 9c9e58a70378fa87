"""Stability: the index (unstable directions, counted in full from the KKT inertia) against independent checks.

Two references that do not use the inertia: the full spectrum of the constrained Hessian (dense
``Z^T H Z u = mu Z^T G Z u``, every eigenvalue) and the energy itself along each mode, restored onto the
constraints: ``E(x(eps)) - E(x) = (eps^2/2) mu |u|^2 + O(eps^3)`` on the constraint manifold, ``|u|`` the
norm modulo rigid motions.  The eigenvalues do not depend on the gauge: they are checked against the
problem with no gauge rows at all (SciPy's null space of the other rows, the rigid motions' zero
eigenvalues dropped).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

from virtlab import analytic
from virtlab.discrete import ContinuationOptions, continuation, energy_along, lattice_start, with_area
from virtlab.discrete import cell_chain, cluster_start, follow, hexagonal_stack, metric, quotient_gram, rigid_modes, square_stack


def _symmetric_chain_saddle(order: int = 12):
    """The symmetric chain cell at R = 1.6 brought to v = 0.87 at fixed R: a saddle of index 3 (several tilt modes)."""
    st = with_area(lattice_start("chain", 4.0, 1.6, order))
    br = continuation(st.problem, st, "volume", ContinuationOptions(targets=(0.87,), detect_bifurcation=False), direction=-1.0)
    return br.last.state


def _states():
    out = {"chain minimum": lattice_start("chain", 4.0, 1.2, 12), "square compressed": lattice_start("square", 4.0, 1.66, 12),
           "hexagonal compressed": lattice_start("hexagonal", 4.0, 1.84, 12), "chain saddle": _symmetric_chain_saddle()}
    return out


STATES = _states()


@pytest.mark.parametrize("name", list(STATES))
def test_index_from_the_kkt_inertia_counts_every_negative_eigenvalue(name):
    st = STATES[name]
    full = st.spectrum(None)  # every eigenvalue of the constrained Hessian, dense
    negative = int(np.sum(full.eigenvalues < 0))
    assert st.index == negative
    few = st.spectrum(2)  # asking for two eigenpairs never caps the count
    assert few.index == negative and len(few.eigenvalues) == 2
    assert np.allclose(few.eigenvalues, full.eigenvalues[:2])


def _clusters():
    chain = follow(cluster_start(cell_chain(3), 4.0, 10), "volume", [0.9], topology="free")
    return {"7-cell stack": cluster_start(hexagonal_stack(1), 4.0, 10), "3x3 stack at v = 0.95 (a saddle)":
            cluster_start(square_stack(3), 4.0, 10, volume=0.95), "3-cell chain": chain.targets[-1].state}


CLUSTERS = _clusters()


@pytest.mark.parametrize("name", ["square compressed", "chain saddle", "7-cell stack", "3x3 stack at v = 0.95 (a saddle)",
                                  "3-cell chain"])
def test_the_spectrum_is_the_gauge_free_one(name):
    """The constrained eigenvalues against the same problem without gauge rows: every eigenvalue of
    ``Z^T H Z u = mu Z^T G Z u`` on the full null space of the other constraints (SciPy's ``null_space``), where the
    rigid motions give one zero each.  The gauge rows are the rows of the Jacobian with a single entry (a pinned
    coordinate); the other kinds of row all have two or more."""
    st = STATES[name] if name in STATES else CLUSTERS[name]
    n = len(metric(st))
    jac = st.evaluation.constraint_jacobian
    jac = (jac.toarray() if hasattr(jac, "toarray") else np.asarray(jac))[:, :n]
    hess = st.evaluation.hessian
    hess = (hess.toarray() if hasattr(hess, "toarray") else np.asarray(hess))[:n, :n]
    pinned = np.count_nonzero(jac, axis=1) == 1
    k = len(st.problem.cluster.gauge)
    assert np.sum(pinned) == k
    rigid = rigid_modes(st)
    assert np.max(np.abs(jac[~pinned] @ rigid)) < 1e-12  # rigid motions keep every other constraint
    assert np.linalg.matrix_rank(jac[pinned] @ rigid) == k  # and the gauge rows pin each of them
    t = sla.null_space(jac[~pinned])
    g = metric(st)
    mu = sla.eigh(t.T @ hess @ t, t.T @ (g[:, None] * t), eigvals_only=True)
    by_size = np.argsort(np.abs(mu))
    assert np.all(np.abs(mu[by_size[:k]]) < 1e-9)  # the rigid motions
    free = np.sort(mu[by_size[k:]])
    spec = st.spectrum(None)
    assert np.allclose(spec.eigenvalues, free, rtol=1e-9, atol=1e-9)
    assert st.index == int(np.sum(free < 0))


def test_a_compressed_symmetric_square_cell_has_several_unstable_directions():
    assert STATES["square compressed"].index == 4 and STATES["chain saddle"].index == 3


@pytest.mark.parametrize("name", ["chain minimum", "chain saddle", "square compressed"])
def test_energy_along_each_constrained_eigenvector_follows_its_eigenvalue(name):
    st = STATES[name]
    spec = st.spectrum(5)
    for mu, mode in zip(spec.eigenvalues, spec.modes.T):
        predicted_curvature = mu * float(quotient_gram(st, mode[:, None])[0, 0])
        for eps in (1e-3, 5e-4):
            change = energy_along(st, mode, eps)
            assert np.sign(change) == np.sign(mu), (mu, change)
            assert abs(change / eps**2 - 0.5 * predicted_curvature) < 0.03 * abs(predicted_curvature) + 1e-6


def test_symmetric_square_cell_is_stable_from_just_below_R0_to_failure_and_a_saddle_below():
    """The symmetric square cell at dp = 0, omega = 4: stable in tension, unstable once compressed by a few 1e-4 in
    strain (the analytic cell cannot see this mode); the sign is checked by the energy along the mode."""
    r0 = float(analytic.equilibrium("square", 4.0).spacing[0])
    r_fail = float(analytic.failure("square", 4.0).spacing[0])
    for spacing in (r0, r0 + 0.5 * (r_fail - r0), r0 + 0.95 * (r_fail - r0)):
        assert lattice_start("square", 4.0, spacing, 12).index == 0
    st = lattice_start("square", 4.0, r0 * (1 - 3e-3), 12)
    spec = st.spectrum(1)
    assert st.index == 1 and spec.lowest < 0 and energy_along(st, spec.modes[:, 0], 1e-3) < 0


def test_the_rigid_motions_keep_every_constraint_but_the_gauge_with_pulls_and_plates():
    """A pulled chain (gauge x, y: the pull fixes the rotation) and a chain pressed between plates (gauge x): along each
    rigid mode every constraint but the gauge rows is unchanged to first order, and the gauge rows see each mode.
    (The gauge rows are the last rows of the Jacobian, as ``Layout`` orders them; the single-entry test above does not
    apply, since a wall row pins one tangent angle too.)"""
    from virtlab.discrete import extent, plates, pulled_apart, with_walls

    st = follow(cluster_start(cell_chain(3), 4.0, 10), "volume", [0.9], topology="fixed").targets[-1].state
    held = pulled_apart(st)
    held = held.problem.solve(held.z, held.parameters)
    (_, _, y0), (_, _, y1) = extent(st, (0.0, 1.0))
    pressed = with_walls(st, plates(0.5 * (y0 + y1)), gap=1.002 * (y1 - y0), wall_adhesion=1.0)
    pressed = follow(pressed, "gap", [0.99 * (y1 - y0)], topology="free").targets[-1].state
    for s, gauge in ((held, ("x", "y")), (pressed, ("x",))):
        assert s.problem.cluster.gauge == gauge
        jac = s.evaluation.constraint_jacobian
        jac = jac.toarray() if hasattr(jac, "toarray") else np.asarray(jac)
        rigid = rigid_modes(s)
        k = rigid.shape[1]
        assert k == len(gauge)
        assert np.max(np.abs(jac[:-k, : rigid.shape[0]] @ rigid)) < 1e-12
        assert np.allclose(jac[-k:, : rigid.shape[0]] @ rigid, np.eye(k))
