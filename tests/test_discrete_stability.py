"""The stability eigenvalue says what the energy does along feasible paths (checked by energies alone).

For the mode v of the smallest constrained eigenvalue lambda, a feasible curve x(eps) = x + eps v
+ O(eps^2) (restored onto the constraints by Gauss-Newton) has
E(x(eps)) - E(x) = (eps^2 / 2) v.H_L.v = (eps^2 / 2) lambda v.G.v + O(eps^3).
"""

from __future__ import annotations

import numpy as np
import pytest

from virtlab import analytic
from virtlab.discrete._old_newton import constrained_min_eigenpair
from virtlab.discrete._solver import _Model
from virtlab.scene import Scene


def _restore(system, x, spacing):
    for _ in range(20):
        ev = system.evaluate(x, np.zeros(system.layout.constraints), spacing)
        if np.max(np.abs(ev.constraints)) < 1e-14:
            break
        x = x - np.linalg.lstsq(ev.jacobian, ev.constraints, rcond=None)[0]
    return x, ev.energy


@pytest.mark.parametrize("lattice,factor,sign", [("chain", 1.0, +1), ("square", 0.98, -1), ("hexagonal", 0.98, -1)])
def test_energy_along_the_softest_feasible_mode_follows_the_eigenvalue(lattice, factor, sign):
    spacing = factor * float(analytic.equilibrium(lattice, 4.0).spacing[0])
    model = _Model(Scene(lattice, 4.0), 24, 1e-12, True, 1, "analytic")
    state = model.start(spacing)
    system = model.system
    ev = system.evaluate(state.unknowns, state.multipliers, spacing)
    value, mode = constrained_min_eigenpair(ev, system.metric(state.unknowns))
    assert np.sign(value) == sign
    curvature = value * float(mode @ (system.metric(state.unknowns) * mode))
    for eps in (1e-3, 5e-4):
        _, energy = _restore(system, state.unknowns + eps * mode, spacing)
        change = energy - ev.energy
        assert abs(change / eps**2 - 0.5 * curvature) < 0.02 * abs(curvature) + 1e-6
