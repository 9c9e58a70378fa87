"""Load tests follow what a real sample does: the stable state, switching where it stops being a minimum.

References: the index of every reported state (counted in full), the energy of the symmetric branch at the same
spacing (the stable path may not be above it), the envelope theorem along the path (E' = F, so no state was
jumped over where the report says 'switched'), finite differences of the force (one-sided stiffnesses), and
the analytic cell (the symmetric square cell loses stability just below R0).
"""

from __future__ import annotations

import numpy as np
import pytest

from virtlab import analytic, measure
from virtlab.discrete import DiscreteSolver, contact_tilts
from virtlab.protocols import LoadSchedule
from virtlab.scene import Scene
from virtlab.solvers import STRAIN_TOLERANCE

NODES = 13
CHAIN = Scene("chain", 4.0, 0.9)


@pytest.fixture(scope="module")
def chain_stable():
    solver = DiscreteSolver(NODES)
    return solver, solver.load_test(CHAIN, LoadSchedule("spacing", 1.368, "failure", 25), shapes=3)


@pytest.fixture(scope="module")
def chain_symmetric():
    solver = DiscreteSolver(NODES, branch="symmetric")
    return solver, solver.load_test(CHAIN, LoadSchedule("spacing", 1.368, 2.4, 25))


def test_every_state_of_the_stable_load_test_is_a_minimum(chain_stable):
    _, lt = chain_stable
    assert lt.reaches_failure
    assert np.all(lt.states.index[:-1] == 0) and lt.states.index[-1] == -1  # no verdict at B = 0
    kinds = [(e.kind, e.action) for e in lt.events]
    assert kinds == [("bifurcation", "switched"), ("bifurcation", "switched"), ("contact_vanishes", "stopped")]
    assert all(s.stable for s in lt.shapes[:-1])


def test_the_staircase_is_followed_between_the_two_pitchforks(chain_stable):
    solver, lt = chain_stable
    r_on, r_off = lt.events[0].spacing, lt.events[1].spacing
    assert 1.3675 < r_on < 1.372 and 2.40 < r_off < 2.41
    inside = [r for r in lt.states.spacing if r_on + 0.01 < r < r_off - 0.01]
    for st in solver.relax_states(CHAIN, inside[::4]):
        assert abs(contact_tilts(st)[0]) > 1e-3 and st.index == 0  # tilted contacts, stable
    outside = solver.relax_states(CHAIN, [1.3685, 2.43])
    assert all(abs(contact_tilts(st)[0]) < 1e-8 for st in outside)  # straight (D2) outside the window


def test_the_stable_path_is_never_above_the_symmetric_branch_and_the_symmetric_one_is_unstable_inside(chain_stable, chain_symmetric):
    _, stable = chain_stable
    _, sym = chain_symmetric
    r_on, r_off = stable.events[0].spacing, stable.events[1].spacing
    e_stable = dict(zip(np.round(stable.states.spacing, 12), stable.states.energy))
    for r, e, idx in zip(sym.states.spacing, sym.states.energy, sym.states.index):
        if round(r, 12) in e_stable:
            assert e_stable[round(r, 12)] <= e + 1e-10
        if r_on + 1e-3 < r < r_off - 1e-3:
            assert idx > 0  # the old behaviour: the symmetric cell followed although it is a saddle
    assert [e.action for e in sym.events if e.kind == "bifurcation"] == ["followed"] * len([e for e in sym.events if e.kind == "bifurcation"])


def test_energy_along_the_stable_path_integrates_the_force_across_the_switches(chain_stable):
    """dE = integral of F dR (Hermite rule with the stiffness): a switch labelled continuous keeps E continuous."""
    _, lt = chain_stable
    st = lt.states
    r, e, f, k = st.spacing[:-1], st.energy[:-1], st.force[:-1], st.stiffness[:-1]
    dr = np.diff(r)
    hermite = 0.5 * dr * (f[1:] + f[:-1]) + dr**2 * (k[:-1] - k[1:]) / 12.0
    # a kink at each switch (the stiffness jumps) spoils the Hermite rule on that interval only: use the trapezoid there
    trapezoid = 0.5 * dr * (f[1:] + f[:-1])
    kinks = np.zeros(len(dr), bool)
    for ev in lt.events[:2]:
        kinks |= (r[:-1] < ev.spacing) & (ev.spacing < r[1:])
    rule = np.where(kinks, trapezoid, hermite)
    tol = np.where(kinks, 5e-3, 1e-5) * np.maximum(1.0, np.abs(f[1:]) + np.abs(f[:-1])) * dr
    first = r[:-1] > r[0] + 1e-3  # next to the feasibility edge E ~ sqrt(R - R_edge) is not smooth on this grid
    assert np.all(np.abs(np.diff(e) - rule)[first] < tol[first])


def test_the_unloaded_state_is_force_free_and_stable_but_has_no_two_sided_modulus(chain_stable):
    solver, lt = chain_stable
    ref = lt.reference
    eq = solver.equilibrium(CHAIN)
    assert abs(eq.force[0]) < 1e-9 * eq.stiffness[0] and ref.index == 0
    assert not ref.modulus_defined and "kink" in ref.note
    lo, hi = ref.linear_range
    assert hi - ref.spacing < STRAIN_TOLERANCE * ref.spacing  # the staircase pitchfork is 6e-4 above R0
    summary = measure.summarize(CHAIN.lattice, 4.0, ref, lt.failure)
    assert summary.youngs_modulus is None and summary.poisson_ratio is None and summary.stiffness is None
    # the one-sided stiffnesses are secants of the force over the strain tolerance, on the stable path
    step = STRAIN_TOLERANCE * ref.spacing
    plus, minus = solver.relax(CHAIN, [ref.spacing + step]), solver.relax(CHAIN, [ref.spacing - step])
    assert ref.stiffness_tension == pytest.approx((plus.force[0] - eq.force[0]) / step, rel=1e-8)
    assert ref.stiffness_compression == pytest.approx((eq.force[0] - minus.force[0]) / step, rel=1e-8)


def test_square_cell_in_compression_leaves_the_symmetric_branch_at_its_tilt_bifurcation():
    """dp = 0: the analytic (symmetric) square cell is a saddle once compressed by ~7e-4 in strain; the stable
    path switches to a tilted cell of lower energy there."""
    scene = Scene("square", 4.0)
    r0 = float(analytic.equilibrium("square", 4.0).spacing[0])
    lt = DiscreteSolver(NODES).load_test(scene, LoadSchedule("strain", 0.0, -0.05, 11))
    assert np.all(lt.states.index == 0)
    switch = [e for e in lt.events if e.kind == "bifurcation"][0]
    assert r0 * (1 - 1e-3) < switch.spacing < r0 and switch.action == "switched"
    ref = analytic.states_at_spacing("square", 4.0, lt.states.spacing)
    below = lt.states.spacing < switch.spacing - 1e-3
    assert np.all(lt.states.energy[below] < ref.energy[below] - 1e-9)
    assert lt.reference.modulus_defined is False or lt.reference.linear_range[0] < switch.spacing
