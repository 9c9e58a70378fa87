"""The one continuation engine: through folds, bifurcations found by the index, typed events and stops.

References: the analytic cell (failure point), the sign of det(KKT) computed separately with numpy (a
determinant test would miss a pair of eigenvalues crossing together), the full constrained spectrum on
both sides of an event, mirror symmetry, and the envelope theorem (dE/domega = -B along a branch).
"""

from __future__ import annotations

import numpy as np
import pytest

from virtlab import analytic
from virtlab.discrete import (
    ContinuationOptions,
    StopReason,
    contact_tilts,
    continuation,
    feasibility_limit,
    lattice_start,
    switch_branch,
    with_area,
)
from virtlab.scene import Scene


def _volume_branch(lattice: str, spacing: float, drop: float, order: int = 12):
    st = with_area(lattice_start(lattice, 4.0, spacing, order))
    opts = ContinuationOptions(targets=(st.parameters.volume - drop,), max_pressure=None, stop_at=frozenset({"feasibility_edge"}))
    return continuation(st.problem, st, "volume", opts, direction=-1.0)


def _kkt_det_sign(state) -> float:
    return float(np.linalg.slogdet(state.evaluation.matrix())[0])


@pytest.mark.parametrize("lattice,spacing", [("square", 1.9), ("hexagonal", 1.95)])
def test_a_pair_of_eigenvalues_crossing_together_is_one_event_that_a_determinant_would_miss(lattice, spacing):
    """D4 (square) and D6 (hexagonal) cells: modes of a two-dimensional representation cross zero in pairs."""
    br = _volume_branch(lattice, spacing, 0.02)
    doubles = [e for e in br.events if e.kind == "bifurcation" and e.crossing == 2]
    assert doubles, [(e.parameter, e.crossing) for e in br.events]
    e = doubles[0]
    assert e.index_after - e.index_before == 2
    others = [abs(o.parameter - e.parameter) for o in br.events if o is not e]
    delta = 0.2 * min(others + [1e-4])
    pr = e.state.problem
    side = {}
    for name, dv in (("before", delta), ("after", -delta)):  # v decreases along the branch
        z = e.state.z + dv * e.state.sensitivity("volume")
        side[name] = pr.solve(z, e.state.parameters.with_value("volume", e.parameter + dv))
    full_b, full_a = side["before"].spectrum(None), side["after"].spectrum(None)
    assert int(np.sum(full_b.eigenvalues < 0)) == e.index_before and int(np.sum(full_a.eigenvalues < 0)) == e.index_after
    assert _kkt_det_sign(side["before"]) == _kkt_det_sign(side["after"])  # an even number of eigenvalues changed sign
    # the two eigenvalues that cross are degenerate (a two-dimensional representation)
    crossing = full_a.eigenvalues[e.index_before : e.index_after]
    assert np.all(crossing < 0) and abs(crossing[1] - crossing[0]) < 1e-6 * np.max(np.abs(full_a.eigenvalues))
    assert np.all(full_b.eigenvalues[e.index_before : e.index_after] > 0)


def test_the_symmetric_square_branch_passes_a_fold_just_above_the_feasibility_edge():
    """Square, v = 0.9: followed down in R the symmetric branch turns back ~1e-4 above the edge (a fold: dp/ds
    changes sign and one eigenvalue crosses), and the continuation goes on past it."""
    scene = Scene("square", 4.0, 0.9)
    edge = feasibility_limit(scene)
    st = with_area(lattice_start("square", 4.0, 1.95, 16))
    st = continuation(st.problem, st, "volume", ContinuationOptions(targets=(0.9,), detect_bifurcation=False, max_pressure=None),
                      direction=-1.0).last.state
    opts = ContinuationOptions(max_points=400, max_pressure=1e4, stop_at=frozenset({"feasibility_edge"}), bounds=(edge, 2.0))
    br = continuation(st.problem, st, "spacing", opts, direction=-1.0)
    folds = br.of_kind("fold")
    assert folds, (br.stop, [(e.kind, e.parameter) for e in br.events])
    f = folds[0]
    assert edge < f.parameter < edge + 1e-3
    assert abs(f.index_after - f.index_before) == 1
    r = br.values()
    k = int(np.argmin(r))
    assert 0 < k < len(r) - 1 and r[-1] > r[k]  # through the fold: the branch comes back up in R
    assert r[k] == pytest.approx(f.parameter, abs=1e-7)


@pytest.mark.parametrize("lattice", ["chain", "square", "hexagonal"])
def test_contact_vanishing_is_located_at_the_analytic_failure_point(lattice):
    r0 = float(analytic.equilibrium(lattice, 4.0).spacing[0])
    st = lattice_start(lattice, 4.0, r0, 24)
    br = continuation(st.problem, st, "spacing", ContinuationOptions(), direction=1.0)
    assert br.stop.reason is StopReason.EVENT and not br.stop.success
    e = br.stopped_at
    assert e.kind == "contact_vanishes"
    assert e.parameter == pytest.approx(float(analytic.failure(lattice, 4.0).spacing[0]), abs=1e-10)


def test_targets_are_landed_on_exactly_and_in_order():
    st = lattice_start("chain", 4.0, 1.0, 16)
    targets = (1.05, 1.2, 1.2000001, 1.7)
    br = continuation(st.problem, st, "spacing", ContinuationOptions(targets=targets), direction=1.0)
    assert br.stop.reason is StopReason.REACHED and br.stop.success
    assert [bp.parameter for bp in br.targets] == list(targets)
    ref = analytic.states_at_spacing("chain", 4.0, np.array(targets))
    got = np.array([bp.state.energy for bp in br.targets])
    assert np.max(np.abs(got - ref.energy)) < 1e-10
    behind = continuation(st.problem, st, "spacing", ContinuationOptions(targets=(0.9,)), direction=1.0)
    assert behind.stop.reason is StopReason.BEHIND and not behind.stop.success


def test_switching_at_the_tilt_pitchfork_gives_two_mirror_staircases():
    st = with_area(lattice_start("chain", 4.0, 1.3, 12))
    br = continuation(st.problem, st, "volume", ContinuationOptions(targets=(0.8,), stop_at=frozenset({"bifurcation"})), direction=-1.0)
    e = br.stopped_at
    assert e.kind == "bifurcation" and e.crossing == 1 and e.index_before == 0 and e.index_after == 1
    assert abs(e.state.spectrum(1).lowest) < 1e-3  # the critical eigenvalue crosses zero there
    plus = switch_branch(st.problem, e, "volume", eps=0.02)
    minus = switch_branch(st.problem, e, "volume", eps=0.02, sign=-1.0)
    tp, tm = contact_tilts(plus.state)[0], contact_tilts(minus.state)[0]
    assert tp * tm < 0 and abs(tp + tm) < 1e-6 and abs(tp) > 1e-3
    assert plus.state.energy == pytest.approx(minus.state.energy, abs=1e-10)
    assert plus.index == 0 and minus.index == 0  # the staircase is stable (a supercritical pitchfork)


def test_continuation_in_adhesion_follows_the_envelope_theorem():
    """dE/domega along a branch at fixed R is -(total contact length): energy -omega B per contact piece."""
    st = lattice_start("square", 4.0, 1.9, 16)
    br = continuation(st.problem, st, "adhesion", ContinuationOptions(targets=(4.5,)), direction=1.0)
    assert br.stop.reason is StopReason.REACHED
    w = br.values()
    e = np.array([bp.state.energy for bp in br.points])
    slope = -np.array([bp.state.contact_lengths.sum() for bp in br.points])
    integral = np.sum(0.5 * (slope[1:] + slope[:-1]) * np.diff(w))
    assert e[-1] - e[0] == pytest.approx(integral, rel=1e-3)
    assert np.allclose([bp.state.force("adhesion") for bp in br.points], slope, atol=1e-12)
    assert all(bp.state.parameters.spacing == 1.9 for bp in br.points)
