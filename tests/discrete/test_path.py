"""The minimum-energy path between two minima and its saddle, on the public API.

The case: the periodic chain cell (omega = 4, v = 0.9) inside the window where its contacts tilt.  Its two
stable states are mirror images (contacts tilted one way or the other); the state with straight contacts
between them is computed independently, by the solver's symmetric branch, which never leaves the straight
shape.  References:

* that symmetric state, where it has index 1: the saddle the path finds must be it (energy, straight contacts);
* the normal form of a supercritical pitchfork, derived by hand: with ``E = E_s - alpha eps a^2/2 + beta a^4/4``
  the symmetric state's eigenvalue is ``mu = -alpha eps``, the minima sit at ``a^2 = alpha eps / beta`` and the
  barrier is ``alpha^2 eps^2 / (4 beta) = |mu| a^2 / 4``, with ``a`` the distance (metric G) from the symmetric
  state to a minimum.  So near the pitchfork the barrier vanishes as ``eps^2`` and ``barrier / (|mu| a^2 / 4)``
  tends to 1, its error falling like ``eps``;
* where the symmetric state has index 2 (deeper in the window), the path must go around it: its saddle is
  lower.
"""

from __future__ import annotations

import numpy as np
import pytest

from virtlab.discrete import (
    ContinuationOptions,
    DiscreteSolver,
    EnergyPath,
    contact_tilts,
    continuation,
    descend,
    metric,
    minimum_energy_path,
    quotient_gram,
)
from virtlab.errors import InputError, SolverError
from virtlab.scene import Scene

CHAIN = Scene("chain", 4.0, 0.9)
SYMMETRIC = DiscreteSolver(13, branch="symmetric")


def _mirror_minima(spacing: float):
    """The straight state at ``spacing`` and the two stable states its unstable mode descends to."""
    straight = SYMMETRIC.relax_states(CHAIN, [spacing])[0]
    mode = straight.spectrum(1).modes[:, 0]
    mode = mode / np.max(np.abs(mode))
    return straight, descend(straight, mode, 0.05), descend(straight, -mode, 0.05)


@pytest.fixture(scope="module")
def pitchfork():
    """Where the straight state restabilises at the top of the tilt window (located by the continuation)."""
    straight = SYMMETRIC.relax_states(CHAIN, [2.35])[0]
    br = continuation(straight.problem, straight, "spacing", ContinuationOptions(targets=(2.45,), stop_at=frozenset({"bifurcation"})),
                      direction=1.0)
    e = br.stopped_at
    assert e is not None and e.kind == "bifurcation" and (e.index_before, e.index_after) == (1, 0)
    return e.parameter


def test_the_saddle_between_the_mirror_states_is_the_straight_state():
    straight, a, b = _mirror_minima(2.3)
    assert straight.index == 1 and a.index == b.index == 0
    ta, tb = contact_tilts(a)[0], contact_tilts(b)[0]
    assert ta * tb < 0 and abs(ta + tb) < 1e-8  # mirror images
    path = minimum_energy_path(a, b)
    assert isinstance(path, EnergyPath)
    assert path.saddle.index == 1
    assert abs(contact_tilts(path.saddle)[0]) < 1e-8
    assert path.saddle.energy == pytest.approx(straight.energy, abs=1e-10)
    assert path.barrier == pytest.approx(straight.energy - a.energy, abs=1e-10)
    assert path.barrier_back == pytest.approx(path.barrier, abs=1e-10)  # the ends are mirror images
    # the images: from a to b, none above the saddle, none below the ends
    assert path.images[0] is a and path.images[-1] is b and any(s is path.saddle for s in path.images)
    assert np.all(path.energies <= path.saddle.energy + 1e-12) and np.all(path.energies >= a.energy - 1e-12)
    assert np.all(np.diff(path.arclength) > 0)


def test_the_barrier_vanishes_as_the_pitchfork_normal_form_says(pitchfork):
    ratios, barriers = [], []
    distances = (0.02, 0.01, 0.005)
    for eps in distances:
        straight, a, b = _mirror_minima(pitchfork - eps)
        path = minimum_energy_path(a, b)
        n = len(metric(straight))
        d = a.z[:n] - straight.z[:n]  # its length modulo rigid motions, the metric of the eigenvalue
        normal_form = abs(straight.spectrum(1).lowest) * float(quotient_gram(straight, d[:, None])[0, 0]) / 4.0
        ratios.append(path.barrier / normal_form)
        barriers.append(path.barrier)
    errors = np.abs(np.array(ratios) - 1.0)
    assert errors[-1] < 0.03, ratios
    assert np.all(errors[1:] < 0.6 * errors[:-1]), ratios  # falling like eps
    slopes = np.diff(np.log(barriers)) / np.diff(np.log(distances))
    assert abs(slopes[-1] - 2.0) < 0.02, slopes


def test_where_the_straight_state_has_index_two_the_path_goes_around_it():
    straight, a, b = _mirror_minima(2.0)
    assert straight.index == 2
    path = minimum_energy_path(a, b)
    assert path.saddle.index == 1
    assert path.barrier < straight.energy - a.energy - 1e-3
    assert path.barrier_back == pytest.approx(path.barrier, abs=1e-9)


def test_a_path_needs_two_distinct_minima_at_one_load():
    straight, a, b = _mirror_minima(2.3)
    with pytest.raises(InputError, match="same state"):
        minimum_energy_path(a, a)
    other = SYMMETRIC.relax_states(CHAIN, [2.31])[0]
    with pytest.raises(InputError, match="different loads"):
        minimum_energy_path(a, other)
    with pytest.raises(InputError, match="images"):
        minimum_energy_path(a, b, images=2)
    with pytest.raises(SolverError, match="index 0 and 1"):
        minimum_energy_path(a, straight)  # the straight state is a saddle, not a minimum


def test_barriers_join_each_minimum_to_its_nearest_and_report_the_straight_saddle():
    from virtlab.clusters import Minimum, barriers

    straight, a, b = _mirror_minima(2.3)
    rows = barriers([Minimum(a, "tilted up"), Minimum(b, "tilted down")])
    assert [r["nearest"] for r in rows] == ["tilted down", "tilted up"]
    for r, m in zip(rows, (a, b)):
        assert r["barrier"] == pytest.approx(straight.energy - m.energy, abs=1e-10)
        assert r["saddle_energy"] == pytest.approx(straight.energy, abs=1e-10)
        assert r["barrier_note"] == ""
    w = metric(a)
    d = a.z[: len(w)] - b.z[: len(w)]
    assert rows[0]["distance"] == pytest.approx(float(np.sqrt(d @ (w * d))), rel=1e-12)
