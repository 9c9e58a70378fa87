"""With the area fixed, the chain's optimum over R lies just above the stadium edge (paper Sec. IV.C)."""

from __future__ import annotations

import pytest

from virtlab import estimates
from virtlab.discrete import DiscreteSolver
from virtlab.scene import Scene


@pytest.mark.parametrize("v", [0.8, 0.9])
def test_area_constrained_optimum_is_stable_force_free_and_below_the_stadium(v):
    omega = 4.0
    state = DiscreteSolver().equilibrium(Scene("chain", omega, v))
    stadium = estimates.chain_stadium(v, omega)  # a feasible state at R_s: a variational upper bound
    assert abs(state.force[0]) < 1e-9 * max(1.0, state.stiffness[0])
    assert state.stiffness[0] > 0 and state.min_eigenvalue[0] > 0
    assert state.spacing[0] > stadium.spacing
    assert state.energy[0] < stadium.energy
    # the paper: the optimal distance is close to R_s (Eq. 44)
    assert state.spacing[0] - stadium.spacing < 0.01
