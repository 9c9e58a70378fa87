"""Automatic resolution and the speed-versus-error report of the discrete solver."""

from __future__ import annotations

import numpy as np

from virtlab import analytic
from virtlab.bench import write_speed_vs_error
from virtlab.discrete import DiscreteSolver, choose_resolution
from virtlab.scene import Scene


def test_chosen_resolution_meets_the_tolerance_against_the_analytic_cell():
    scene = Scene("square", 4.0)
    loose, tight = choose_resolution(scene, 1e-6), choose_resolution(scene, 1e-10)
    assert loose < tight <= 65
    r0 = float(analytic.equilibrium("square", 4.0).spacing[0])
    for nodes, tol in ((loose, 1e-6), (tight, 1e-10)):
        got = DiscreteSolver(nodes, stability=False).relax(scene, [r0 * 1.02])
        ref = analytic.states_at_spacing("square", 4.0, r0 * 1.02)
        assert abs(got.energy[0] - ref.energy[0]) <= 10 * tol * max(1.0, abs(ref.energy[0]))


def test_solver_without_nodes_uses_the_chosen_resolution():
    solver = DiscreteSolver(tolerance=1e-10, stability=False)
    state = solver.relax_states(Scene("chain", 4.0), [1.2])[0]
    assert state.nodes_per_piece == choose_resolution(Scene("chain", 4.0), 1e-10)


def test_speed_vs_error_report_is_written(tmp_path):
    table = write_speed_vs_error(tmp_path, lattices=("chain",), resolutions=(9, 17))
    for name in ("table.csv", "speed_vs_error.png", "README.md"):
        assert (tmp_path / name).exists()
    assert list(table["nodes_per_piece"]) == [9, 17, 9, 17]  # full, then reduced
    assert table["energy_error"].iloc[1] < 1e-2 * table["energy_error"].iloc[0]
    assert np.all(table["seconds_per_state_warm"] > 0)
    assert "| chain | reduced | 17 |" in (tmp_path / "README.md").read_text()
