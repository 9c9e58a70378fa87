"""virtlab against Surface Evolver on the same chain cell, at the same energy error: time ratios in one run.

Optional: needs Surface Evolver (Debian ``evolver-nox``); skipped with a message when it is absent.  The
Evolver side is ``tests/benchmarks/evolver_chain.py`` (a string-model polygon with sliding contact edges,
the detachment kink on the free side, energy error ~ h^2; its energies converge to virtlab's exact value by
Richardson extrapolation).  Errors are relative to the exact analytic cell (case 1) and to virtlab at
25 nodes per piece (case 2; 17 and 25 agree to 2e-12).

Case 1 (issue 9: 4098 vertices, error <= 1.4e-6): omega = 4, R = 1.2, dp = 0; virtlab's relaxation is
Newton from a generic shape (straight contacts and circular arcs) at 7 nodes per piece (error 1.1e-6).
Case 2: omega = 4, v = 0.8, R = 1.1056 (a stadium-like cell next to the feasibility edge); virtlab's
relaxation is the dp = 0 cell at R, its area then continued to pi v, at 13 nodes per piece (error 1e-10);
Evolver at 8194 vertices has error ~5e-5 and cannot reach 1e-9 in reach of this machine.
"""

from __future__ import annotations

import pytest

from virtlab import analytic
from virtlab.discrete import ContinuationOptions, DiscreteSolver, continuation, lattice_start, with_area
from virtlab.scene import Scene

from . import evolver_chain
from ._timing import best_of

EVOLVER = evolver_chain.find_evolver()
pytestmark = pytest.mark.skipif(EVOLVER is None, reason="Surface Evolver not installed (apt-get install evolver-nox)")


def _case1_virtlab():
    return lattice_start("chain", 4.0, 1.2, 6, initial_shape="rounded")


def _case2_virtlab(nodes: int = 13):
    st = with_area(lattice_start("chain", 4.0, 1.1056, nodes - 1))
    opts = ContinuationOptions(targets=(0.8,), detect_bifurcation=False, max_pressure=None, stop_at=frozenset())
    return continuation(st.problem, st, "volume", opts, direction=1.0 if st.parameters.volume < 0.8 else -1.0).targets[-1].state


@pytest.mark.benchmark(group="evolver")
def test_one_relaxation_against_evolver_at_the_same_error(benchmark):
    exact = float(analytic.states_at_spacing("chain", 4.0, [1.2]).energy[0])
    se = evolver_chain.chain_cell_energy(4.0, 1.2, 4098)
    st = benchmark.pedantic(_case1_virtlab, rounds=5, iterations=1)
    err_virtlab, err_se = abs(st.energy - exact) / abs(exact), abs(se.energy - exact) / abs(exact)
    assert err_virtlab <= 1.4e-6 and err_se <= 1.5e-6
    ratio = best_of(_case1_virtlab, 5) / min(se.seconds, evolver_chain.chain_cell_energy(4.0, 1.2, 4098).seconds)
    benchmark.extra_info.update({"virtlab_error": err_virtlab, "evolver_error": err_se, "time_ratio": ratio})
    assert ratio < 1 / 50, ratio


@pytest.mark.benchmark(group="evolver")
def test_fixed_area_state_against_evolver(benchmark):
    reference = _case2_virtlab(25).energy
    st = benchmark.pedantic(_case2_virtlab, rounds=3, iterations=1)
    err_virtlab = abs(st.energy - reference) / abs(reference)
    se = evolver_chain.chain_cell_energy(4.0, 1.1056, 8194, reduced_volume=0.8)
    err_se = abs(se.energy - reference) / abs(reference)
    assert err_virtlab <= 1e-9 < err_se
    ratio = best_of(_case2_virtlab, 3) / se.seconds
    benchmark.extra_info.update({"virtlab_error": err_virtlab, "evolver_error": err_se, "time_ratio": ratio})
    assert ratio < 1 / 50, ratio


def test_the_solver_relaxation_agrees_with_the_engine_path():
    """The protocol solver's state at the same point is the engine's (stable branch, same energy to 1e-11)."""
    got = DiscreteSolver(13, stability=False).relax(Scene("chain", 4.0, 0.8), [1.1056]).energy[0]
    assert got == pytest.approx(_case2_virtlab(13).energy, abs=1e-11)
