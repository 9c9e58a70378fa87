"""The shipped area-constrained protocols run from the force-free state to contact failure.

Regression tests for two solver bugs (docs/discrete_solver.md, Sec. 5):

* square / hexagon: the fixed-area force-free state sits ~1e-6 above the feasibility edge, where the
  branch varies like sqrt(R - R_edge).  A long continuation step from it let Newton converge to
  another branch at the same spacing (square, v = 0.95: dp = 1362 instead of 268), which then
  stalled ("Newton line search failed").  Steps are now accepted only when the corrector stays
  close to the predictor.
* hexagon: relaxing at exactly the failure spacing (the failure shape of the report) solved for a
  contact of length ~1e-13 and raised "a piece length vanished"; it now returns the failure state.

Physics asserted on each curve: F = 0 and positive stiffness at R0, zero contact length at the
failure point, the area constraint to 1e-10, dp finite, and an energy that is continuous along
the curve (E agrees with the integral of F on a refined grid, so no branch was jumped).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from virtlab import load_protocol, run
from virtlab.discrete import DiscreteSolver
from virtlab.errors import SolverError
from virtlab.run import choose_solver
from virtlab.scene import Scene

ROOT = Path(__file__).resolve().parent.parent
PROTOCOLS = ("square_pressure_area", "hex_compression_area", "bead_tension_area")


@pytest.fixture(scope="module", params=PROTOCOLS)
def finished(request):
    protocol = load_protocol(ROOT / "protocols" / f"{request.param}.yaml")
    solver = choose_solver(protocol)
    return protocol, solver, run(protocol, solver)


def _scene_rows(result):
    for scene_run in result.runs:
        yield scene_run, result.curve[result.curve.omega == scene_run.scene.adhesion]


def test_curve_runs_from_the_force_free_state_to_failure(finished):
    protocol, solver, result = finished
    for scene_run, rows in _scene_rows(result):
        eq = solver.equilibrium_state(scene_run.scene)
        assert eq.stiffness > 0
        assert abs(eq.force / eq.stiffness) < 1e-11  # F = 0 to 1e-11 in R
        assert rows.failure_point.iloc[-1] and rows.contact_length.iloc[-1] == 0.0
        assert np.all(rows.contact_length.iloc[:-1] > 0)
        assert np.all(np.isfinite(rows.pressure_difference.to_numpy(dtype=float)))
        assert np.all(np.isfinite(rows.force)) and np.all(np.isfinite(rows.energy))
        if protocol.load.measure != "spacing":  # the load starts at the force-free state
            assert rows.R.iloc[0] == pytest.approx(eq.spacing, rel=1e-14)
            assert rows.energy.iloc[0] == pytest.approx(eq.energy, rel=1e-10, abs=1e-12)


def test_area_constraint_and_energy_continuity_along_the_curve(finished):
    protocol, solver, result = finished
    for scene_run, rows in _scene_rows(result):
        scene = scene_run.scene
        r = rows.R.to_numpy()
        edge = solver.compressed_limit(scene)
        # refine each interval 4x, and the first one geometrically towards the feasibility edge too
        fine = [np.linspace(a, b, 5)[:-1] for a, b in zip(r[:-2], r[1:-1])]
        first = edge + (r[0] - edge) * np.geomspace(1.0, (r[1] - edge) / (r[0] - edge), 24)
        grid = np.unique(np.concatenate([first, *fine, r[-2:-1]]))
        states = solver.relax_states(scene, grid)
        model = solver._model(scene)[0]
        for s in states:
            area = model.system.cell_area(s.unknowns, 0, s.spacing)
            assert abs(area - math.pi * scene.reduced_volume) < 1e-10
            assert np.all(np.isfinite(s.pressure_difference))
        # the states of the run lie on the refined curve (the same branch)
        energy = {s.spacing: s.energy for s in states}
        for R, E in zip(r[:-1], rows.energy.to_numpy()[:-1]):
            assert energy[R] == pytest.approx(E, rel=1e-9, abs=1e-10)
        # dE = integral of F (Hermite rule with the stiffness) on every refined interval
        R = np.array([s.spacing for s in states])
        E = np.array([s.energy for s in states])
        F = np.array([s.force for s in states])
        K = np.array([s.stiffness for s in states])
        dr = np.diff(R)
        hermite = 0.5 * dr * (F[1:] + F[:-1]) + dr**2 * (K[:-1] - K[1:]) / 12.0
        scale = np.maximum(1.0, np.abs(F[1:]) + np.abs(F[:-1])) * dr
        error = np.abs(np.diff(E) - hermite) / scale
        # next to the edge E ~ sqrt(R - R_edge) is not smooth on the refined grid: a looser bound; a jump to
        # another branch would be an error of order 1
        near = R[1:] <= r[1]
        assert np.max(error[near]) < 1e-2
        assert np.max(error[~near]) < 1e-4
        # the last relaxed state continues smoothly into the failure state
        fail = solver.failure_state(scene)
        assert fail.contact_length == 0.0
        assert fail.energy == pytest.approx(rows.energy.iloc[-1], rel=1e-12)
        step = fail.spacing - R[-1]
        last = 0.5 * step * (F[-1] + fail.force) + step**2 * (K[-1] - fail.stiffness) / 12.0
        assert abs(fail.energy - E[-1] - last) < 1e-3 * max(1.0, abs(F[-1]) + abs(fail.force)) * step


def test_relaxing_at_the_failure_spacing_gives_the_failure_state():
    scene = Scene("hexagonal", 4.0, 0.98)
    solver = DiscreteSolver(25, stability=False)
    fail = solver.failure_state(scene)
    near = solver.relax_states(scene, [fail.spacing - 0.01, fail.spacing])
    assert near[0].contact_length > 0
    assert near[1].contact_length == 0.0 and near[1].spacing == pytest.approx(fail.spacing, rel=1e-9)
    with pytest.raises(SolverError, match="pull-off"):
        solver.relax_states(scene, [fail.spacing * 1.001])


def test_a_fold_in_R_is_reported_where_the_branch_turns_back():
    # square, v = 0.9: followed down from failure, the symmetric branch turns back ~1.2e-4 above the edge
    scene = Scene("square", 4.0, 0.9)
    solver = DiscreteSolver(25, stability=False)
    model = solver._model(scene)[0]
    state = solver.failure_state(scene)
    edge = solver.compressed_limit(scene)
    with pytest.raises(SolverError, match=r"fold in R\) at R = ") as info:
        for d in np.geomspace(0.3, 1e-6, 30):
            state = model.advance(state, edge + d)
    import re

    where = float(re.search(r"fold in R\) at R = ([0-9.]+)", str(info.value)).group(1))
    assert edge < where < edge + 1e-3  # turns back just above the feasibility edge
