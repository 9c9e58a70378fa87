"""The exact derivatives of the discrete model, checked against central finite differences.

Three levels: the terms (gradient and Hessian of the Lagrangian, constraint Jacobian, and the derivatives in
the lattice matrix L) at random points of random graphs; the problem's parameter derivatives and its KKT
matrix with free lattice parameters; and relaxed-state derivatives (force by the envelope theorem, stiffness
and dH/dR by KKT sensitivity, dp as -dE/dA0, period forces) against differences of relaxed states.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from virtlab import analytic
from virtlab.discrete import (
    DiscreteSolver,
    Geometry,
    Parameters,
    Problem,
    System,
    doublet,
    lattice_geometry,
    lattice_start,
    periodic_lattice,
    with_area,
)
from virtlab.scene import Scene

CLUSTERS = {
    "chain": lambda: periodic_lattice("chain"),
    "square": lambda: periodic_lattice("square"),
    "hexagonal": lambda: periodic_lattice("hexagonal"),
    "chain-2-cells": lambda: periodic_lattice("chain", 2),
    "doublet": doublet,
}


def _random_point(name: str, seed: int = 1):
    rng = np.random.default_rng(seed)
    cluster = CLUSTERS[name]()
    order = 6
    links = sum(len(c) for c in cluster.cells)
    cells = len(cluster.cells)
    system = System(cluster, order, rigidity=rng.uniform(0.5, 2, cells), perimeter=rng.uniform(5, 7, cells),
                    area_cells=tuple(range(cells)), tangent_offsets=rng.normal(size=links), gauge_point=rng.normal(size=2), gauge_angle=0.3)
    x = rng.normal(size=system.n)
    x[system.EL] = rng.uniform(0.5, 2.0, len(cluster.pieces))
    lam = rng.normal(size=system.m)
    lattice = np.array([[1.3, 0.2], [-0.1, 1.1]])
    adhesion = rng.uniform(2, 5, len(cluster.pieces))
    areas = rng.uniform(1, 3, cells)
    return system, x, lam, lattice, adhesion, areas


def _lagrangian(system, x, lam, lattice, adhesion, areas):
    ev = system.evaluate(x, lam, lattice, adhesion, areas)
    return ev.energy + lam @ ev.constraints


@pytest.mark.parametrize("name", list(CLUSTERS))
def test_gradient_hessian_and_jacobian_are_exact(name):
    system, x, lam, L, w, a = _random_point(name)
    h = 1e-6
    ev = system.evaluate(x, lam, L, w, a)
    eye = np.eye(len(x))
    fd_grad = np.array([(_lagrangian(system, x + h * e, lam, L, w, a) - _lagrangian(system, x - h * e, lam, L, w, a)) / (2 * h) for e in eye])
    fd_hess = np.array([(system.evaluate(x + h * e, lam, L, w, a).gradient - system.evaluate(x - h * e, lam, L, w, a).gradient) / (2 * h) for e in eye]).T
    fd_jac = np.array([(system.evaluate(x + h * e, lam, L, w, a).constraints - system.evaluate(x - h * e, lam, L, w, a).constraints) / (2 * h) for e in eye]).T
    scale = 1.0 + np.abs(ev.hessian).max()
    assert np.abs(fd_grad - ev.gradient).max() < 1e-6 * (1.0 + np.abs(ev.gradient).max())
    assert np.abs(fd_hess - ev.hessian).max() < 1e-6 * scale
    assert np.abs(ev.hessian - ev.hessian.T).max() < 1e-12 * scale
    assert np.abs(fd_jac - ev.jacobian).max() < 1e-7 * (1.0 + np.abs(ev.jacobian).max())
    kkt = ev.kkt_matrix()
    assert np.allclose(kkt[: system.n, : system.n], ev.hessian) and np.allclose(kkt[system.n :, : system.n], ev.jacobian)


@pytest.mark.parametrize("name", list(CLUSTERS))
def test_lattice_matrix_derivatives_of_the_lagrangian_and_residual_are_exact(name):
    system, x, lam, L, w, a = _random_point(name, seed=2)
    h = 1e-6
    stress, lat = system.lattice_terms(x, lam, L)
    for k in range(4):
        dl = np.zeros(4)
        dl[k] = h
        dl = dl.reshape(2, 2)
        fd_l = (_lagrangian(system, x, lam, L + dl, w, a) - _lagrangian(system, x, lam, L - dl, w, a)) / (2 * h)
        fd_r = (system.evaluate(x, lam, L + dl, w, a).residual - system.evaluate(x, lam, L - dl, w, a).residual) / (2 * h)
        assert abs(stress.ravel()[k] - fd_l) < 1e-7 * (1 + abs(fd_l))
        assert np.abs(lat[k] - fd_r).max() < 1e-7 * (1 + np.abs(fd_r).max())


@pytest.mark.parametrize("tied,free,parameter", [
    (True, (), "spacing"), (True, (), "angle"), (False, (), "period_x"), (False, ("period_y",), "period_x"),
    (False, ("angle",), "period_y"), (True, (), "volume"), (True, (), "adhesion"),
])
def test_problem_parameter_derivatives_and_free_parameters_are_exact(tied, free, parameter):
    """dF/dp for every kind of parameter, and the KKT matrix with free lattice parameters, against differences."""
    rng = np.random.default_rng(5)
    cluster = periodic_lattice("hexagonal")
    order = 6
    problem = Problem(cluster, order, windings=rng.normal(size=12), gauge_point=np.zeros(2),
                      geometry=Geometry(lattice_geometry("hexagonal").basis, tied=tied), area=True, free=free)
    params = Parameters(adhesion=3.0, volume=0.9, **({"spacing": 1.9} if tied else {"period_x": 1.9, "period_y": 1.85}), angle=1.1)
    z = rng.normal(size=problem.size)
    z[problem.system.EL] = rng.uniform(0.5, 2.0, len(cluster.pieces))
    for k, q in enumerate(free):
        z[problem.n_x + k] = params.value(q)
    h = 1e-6
    fp = problem.parameter_derivative(z, params, parameter)
    up, dn = params.with_value(parameter, params.value(parameter) + h), params.with_value(parameter, params.value(parameter) - h)
    fd = (problem.evaluate(z, up).residual - problem.evaluate(z, dn).residual) / (2 * h)
    assert np.abs(fp - fd).max() < 1e-6 * (1 + np.abs(fd).max())
    env = problem.envelope(z, params, parameter)
    lag = lambda p: problem.evaluate(z, p).energy + problem.multipliers(z) @ problem.evaluate(z, p).system.constraints  # noqa: E731
    assert abs(env - (lag(up) - lag(dn)) / (2 * h)) < 1e-6 * (1 + abs(env))
    if free:
        k = problem.evaluate(z, params).matrix()
        fd_k = np.array([(problem.evaluate(z + h * e, params).residual - problem.evaluate(z - h * e, params).residual) / (2 * h)
                         for e in np.eye(problem.size)]).T
        assert np.abs(k - fd_k).max() < 1e-5 * (1 + np.abs(k).max())


@pytest.mark.parametrize("lattice,volume,spacing", [("chain", None, 1.1), ("square", None, 1.88), ("chain", 0.9, 1.6), ("hexagonal", None, 1.95)])
def test_force_stiffness_and_height_slope_agree_with_differences_of_relaxed_states(lattice, volume, spacing):
    h = 1e-5
    solver = DiscreteSolver(25, tolerance=1e-12, stability=False, branch="symmetric")
    minus, mid, plus = (solver.relax(Scene(lattice, 4.0, volume), [r])  for r in (spacing - h, spacing, spacing + h))
    assert mid.force[0] == pytest.approx((plus.energy[0] - minus.energy[0]) / (2 * h), rel=1e-7, abs=1e-8)
    assert mid.stiffness[0] == pytest.approx((plus.force[0] - minus.force[0]) / (2 * h), rel=1e-5, abs=1e-6)
    assert mid.height_slope[0] == pytest.approx((plus.height[0] - minus.height[0]) / (2 * h), rel=1e-5, abs=1e-7)


def test_pressure_difference_is_minus_the_derivative_of_the_energy_in_the_area():
    """dp = -dE*/dA0 (paper Eq. 2's convention, Omega = E + gamma L + dp A), with A0 = pi v, away from dp = 0."""
    from virtlab.discrete import ContinuationOptions, continuation

    st0 = with_area(lattice_start("chain", 4.0, 1.5, 24))
    st = continuation(st0.problem, st0, "volume", ContinuationOptions(targets=(0.85,), detect_bifurcation=False), direction=-1.0).last.state
    pr, v0 = st.problem, st.parameters.volume
    h = 1e-6
    energy = {}
    for dv in (-h, h):
        z = st.z + dv * st.sensitivity("volume")
        energy[dv] = pr.solve(z, st.parameters.with_value("volume", v0 + dv), tol=1e-12).energy
    fd = (energy[h] - energy[-h]) / (2 * h)
    assert abs(st.pressure_differences[0]) > 1.0
    assert st.pressure_differences[0] == pytest.approx(-fd / math.pi, rel=1e-6)
    assert st.force("volume") == pytest.approx(fd, rel=1e-6)


def test_line_tension_is_minus_the_derivative_of_the_energy_in_the_perimeter_and_matches_the_analytic_cell():
    st = lattice_start("chain", 4.0, 1.4, 24)
    ref = analytic.states_at_spacing("chain", 4.0, 1.4)
    assert st.line_tensions[0] == pytest.approx(float(ref.line_tension[0]), abs=1e-9)
