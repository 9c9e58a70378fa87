"""The exact derivatives of the discrete model, checked against central finite differences.

Two levels: the KKT pieces (gradient and Hessian of the Lagrangian, constraint Jacobian,
d/dR of the residual) at random points of random graphs, and the relaxed-state derivatives
(force by the envelope theorem, stiffness and dH/dR by KKT sensitivity, dp as -dE/dA0)
against finite differences of relaxed states.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from virtlab import analytic
from virtlab.discrete import DiscreteSolver, doublet, periodic_lattice
from virtlab.discrete._kkt import KKTSystem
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
    system = KKTSystem(cluster, order, 3.0, rng.uniform(1, 3, len(cluster.cells)), rng.normal(size=links), rng.normal(size=2), 0.3)
    lay = system.layout
    x = rng.normal(size=lay.size)
    for p in range(len(cluster.pieces)):
        x[lay.ell(p)] = rng.uniform(0.5, 2.0)
    lam = rng.normal(size=lay.constraints)
    return system, x, lam


def _lagrangian(system, x, lam, spacing):
    ev = system.evaluate(x, lam, spacing)
    return ev.energy + lam @ ev.constraints


@pytest.mark.parametrize("name", list(CLUSTERS))
def test_gradient_hessian_and_jacobian_are_exact(name):
    system, x, lam = _random_point(name)
    spacing, h = 1.3, 1e-6
    ev = system.evaluate(x, lam, spacing)
    eye = np.eye(len(x))
    fd_grad = np.array([(_lagrangian(system, x + h * e, lam, spacing) - _lagrangian(system, x - h * e, lam, spacing)) / (2 * h) for e in eye])
    fd_hess = np.array([(system.evaluate(x + h * e, lam, spacing).gradient - system.evaluate(x - h * e, lam, spacing).gradient) / (2 * h) for e in eye]).T
    fd_jac = np.array([(system.evaluate(x + h * e, lam, spacing).constraints - system.evaluate(x - h * e, lam, spacing).constraints) / (2 * h) for e in eye]).T
    scale = 1.0 + np.abs(ev.hessian).max()
    assert np.abs(fd_grad - ev.gradient).max() < 1e-6 * (1.0 + np.abs(ev.gradient).max())
    assert np.abs(fd_hess - ev.hessian).max() < 1e-6 * scale
    assert np.abs(fd_hess - fd_hess.T).max() < 1e-6 * scale
    assert np.abs(fd_jac - ev.jacobian).max() < 1e-7 * (1.0 + np.abs(ev.jacobian).max())


@pytest.mark.parametrize("name", list(CLUSTERS))
def test_spacing_derivative_of_the_lagrangian_and_residual_is_exact(name):
    system, x, lam = _random_point(name, seed=2)
    spacing, h = 1.3, 1e-5
    d_l, f_r = system.spacing_derivative(x, lam)
    fd_l = (_lagrangian(system, x, lam, spacing + h) - _lagrangian(system, x, lam, spacing - h)) / (2 * h)
    fd_r = (system.evaluate(x, lam, spacing + h).residual - system.evaluate(x, lam, spacing - h).residual) / (2 * h)
    assert abs(d_l - fd_l) < 1e-7 * (1 + abs(d_l))
    assert np.abs(f_r - fd_r).max() < 1e-7 * (1 + np.abs(f_r).max())


@pytest.mark.parametrize(
    "lattice,volume,offset", [("chain", None, 0.1), ("square", None, 0.1), ("chain", 0.9, 0.15), ("square", 0.96, 0.15), ("hexagonal", 0.97, 0.06)]
)
def test_force_stiffness_and_height_slope_agree_with_differences_of_relaxed_states(lattice, volume, offset):
    r0 = float(analytic.equilibrium(lattice, 4.0).spacing[0])
    # with an area, away from the feasibility edge, where the state is stiff (|E'''| ~ 1e4)
    spacing = r0 + offset if volume is None else max(r0, DiscreteSolver(17).compressed_limit(Scene(lattice, 4.0, volume))) + offset
    h = 2e-5
    solver = DiscreteSolver(25, tolerance=1e-12, stability=False)
    minus, mid, plus = solver.relax_states(Scene(lattice, 4.0, volume), [spacing - h, spacing, spacing + h])
    assert abs(mid.force - (plus.energy - minus.energy) / (2 * h)) < 1e-6 * (1 + abs(mid.force))
    assert abs(mid.stiffness - (plus.force - minus.force) / (2 * h)) < 1e-5 * (1 + abs(mid.stiffness))
    assert abs(mid.height_slope - (plus.height - minus.height) / (2 * h)) < 1e-6


@pytest.mark.parametrize("lattice,volume", [("chain", 0.9), ("square", 0.95)])
def test_pressure_difference_is_minus_the_area_derivative_of_the_energy(lattice, volume):
    """Omega = E + gamma L + dp A (paper Eq. 2): dp = -dE*/dA0 with A0 = pi v."""
    spacing = DiscreteSolver(17).compressed_limit(Scene(lattice, 4.0, volume)) + 0.1
    dv = 1e-5
    energies = []
    for v in (volume - dv, volume, volume + dv):
        energies.append(DiscreteSolver(25, tolerance=1e-12, stability=False).relax_states(Scene(lattice, 4.0, v), [spacing])[0])
    fd = -(energies[2].energy - energies[0].energy) / (2 * math.pi * dv)
    assert abs(energies[1].pressure_difference[0] - fd) < 1e-5 * (1 + abs(fd))


@pytest.mark.parametrize("lattice", ["chain", "square", "hexagonal"])
def test_reduced_domain_derivatives_are_exact(lattice):
    from virtlab.discrete._symmetric import UnitSystem
    from virtlab.lattice import get_lattice

    rng = np.random.default_rng(3)
    system = UnitSystem(get_lattice(lattice), 6, 3.0, 2.0)
    lay = system.layout
    x = rng.normal(size=lay.size)
    x[lay.ell(0)], x[lay.ell(1)] = 1.2, 0.7
    lam = rng.normal(size=lay.constraints)
    spacing, h = 1.3, 1e-6
    ev = system.evaluate(x, lam, spacing)
    eye = np.eye(lay.size)
    fd_grad = np.array([(_lagrangian(system, x + h * e, lam, spacing) - _lagrangian(system, x - h * e, lam, spacing)) / (2 * h) for e in eye])
    fd_hess = np.array([(system.evaluate(x + h * e, lam, spacing).gradient - system.evaluate(x - h * e, lam, spacing).gradient) / (2 * h) for e in eye]).T
    fd_jac = np.array([(system.evaluate(x + h * e, lam, spacing).constraints - system.evaluate(x - h * e, lam, spacing).constraints) / (2 * h) for e in eye]).T
    assert np.abs(fd_grad - ev.gradient).max() < 1e-6 * (1 + np.abs(ev.gradient).max())
    assert np.abs(fd_hess - ev.hessian).max() < 1e-6 * (1 + np.abs(ev.hessian).max())
    assert np.abs(fd_jac - ev.jacobian).max() < 1e-7 * (1 + np.abs(ev.jacobian).max())
    d_l, f_r = system.spacing_derivative(x, lam)
    fd_l = (_lagrangian(system, x, lam, spacing + h) - _lagrangian(system, x, lam, spacing - h)) / (2 * h)
    fd_r = (system.evaluate(x, lam, spacing + h).residual - system.evaluate(x, lam, spacing - h).residual) / (2 * h)
    assert abs(d_l - fd_l) < 1e-6 * (1 + abs(d_l))
    assert np.abs(f_r - fd_r).max() < 1e-6 * (1 + np.abs(f_r).max())
