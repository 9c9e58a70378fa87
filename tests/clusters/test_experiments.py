"""Virtual experiments (plates, pulls) on the public API, against the independent shooting reference.

``tests/references/cluster_reference.py`` solves the shape equations of a cell between plates (``plate_cell``),
a cell on an adhesive wall (``wall_cell``) and a doublet pulled at its poles (``pulled_doublet``,
``pulled_doublet_detachment``) by shooting, without virtlab.  The stadium bound h = 2 - 2 sqrt(1 - v) is derived
by hand: at the smallest gap the free arcs are half circles of diameter h joined by the two flat contacts, so
the perimeter 2 pi = pi h + 2 B and the area pi v = pi h^2 / 4 + B h give v = h - h^2 / 4.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.references import cluster_reference as ref
from virtlab import load_protocol, run
from virtlab.discrete import cell_on_walls


@pytest.mark.parametrize("gap,omega_w", [(1.38, 0.0), (1.375, 0.1), (1.369, 0.1)])
def test_cell_between_plates_matches_the_shooting_reference(gap, omega_w):
    st = cell_on_walls(0.9, 16, gap=gap, wall_adhesion=omega_w)
    want = ref.plate_cell(gap, 0.9, omega_w)
    assert st.index == 0
    assert st.energy == pytest.approx(want.energy, abs=1e-8)
    assert -st.force("gap") == pytest.approx(want.force, rel=1e-6)  # F = -dE/dh, by the envelope theorem
    plate_pieces = list(st.problem.cluster.wall_pieces)
    # without adhesion the free arcs leave the plates with zero curvature and the energy is flat in B to high
    # order there (the energy converges to 1e-11, B only to ~1e-5 at 17 nodes)
    assert [st.piece_lengths[p] for p in plate_pieces] == pytest.approx([want.B, want.B], abs=2e-5 if omega_w == 0 else 1e-6)


def test_cell_on_an_adhesive_wall_matches_the_shooting_reference():
    st = cell_on_walls(0.9, 16, wall_adhesion=2.0)
    want = ref.wall_cell(2.0, 0.9)
    assert st.index == 0
    assert st.energy == pytest.approx(want.energy, abs=1e-8)
    assert st.piece_lengths[st.problem.cluster.wall_pieces[0]] == pytest.approx(want.B, abs=1e-6)


def test_doublet_separation_follows_the_pull_to_the_located_detachment():
    study = load_protocol({"protocol": "doublet_separation", "omega": 4, "reduced_volume": 0.9, "extension": [0.05, 2.1],
                           "branch": "symmetric", "nodes_per_piece": 17, "output": {"figures": False}})
    result = run(study)
    t = result.tables["states"]
    row = t[abs(t["extension"] - 0.05) < 1e-12].iloc[0]
    want = ref.pulled_doublet(4.0, 0.9, float(row["separation"]))
    assert row["energy"] == pytest.approx(want.energy, abs=1e-8)
    assert row["force"] == pytest.approx(want.force, rel=1e-6)
    det = ref.pulled_doublet_detachment(4.0, 0.9)
    assert result.tables["stops"]["reason"].iloc[0] == "SEPARATED"
    assert result.values["rest_separation"] + result.values["detachment_extension"] == pytest.approx(det.d, abs=1e-6)
    assert result.values["detachment_force"] == pytest.approx(det.force, rel=1e-4)


def test_plates_never_squeeze_a_cell_below_the_stadium_gap():
    v = 0.9
    bound = 2 - 2 * math.sqrt(1 - v)
    study = load_protocol({"protocol": "plate_compression", "reduced_volume": v, "plate_adhesion": 0.1, "strain": [0.004, 0.015, 0.04],
                           "nodes_per_piece": 17, "output": {"figures": False}})
    result = run(study)
    gaps = result.tables["states"]["gap"]
    assert gaps.min() > bound
    compression = result.tables["stops"].iloc[0]
    h0 = result.values["unloaded_height"]
    assert compression["reason"] != "REACHED" and bound < compression["gap"] < h0 * (1 - 0.015)


def test_a_pulled_chain_fails_at_an_end_contact_and_comes_apart():
    # the chain 0-1-2-3-4 is mirror symmetric: its first failure is at an end contact (0-1 or 3-4, by the mirror)
    study = load_protocol({"protocol": "cluster_pull", "cluster": {"shape": "chain", "cells": 3}, "omega": 4, "reduced_volume": 0.9,
                           "extension": [0.1, 4.0], "nodes_per_piece": 13, "output": {"figures": False}})
    result = run(study)
    assert result.tables["stops"]["reason"].iloc[0] == "SEPARATED"
    assert result.values["first_failure"] in ("0-1", "1-2")
    states = result.tables["states"]
    assert (states["stable"]).all() and (states["contact_length"] > 0).all()
    if result.values["first_failure_kind"] == "snap at a fold":  # the barrier before it has the fold's normal form
        snap = result.tables["snap_barrier"]
        ratio = snap["barrier"] / snap["to_fold"] ** 1.5
        assert (snap["barrier"] > 0).all() and ratio.max() < 1.02 * ratio.min()


def test_a_point_contact_carries_the_plate_force_computed_from_the_energy():
    # a cell between plates with its bottom flat contact replaced by a point contact (a pin): the pin's normal force
    # read from the multipliers must equal the plate force from the energy by central differences in the gap (both
    # plates carry the same force: the cell's force balance) -- two independent ways to the same number
    from dataclasses import replace

    from virtlab.discrete import detach, point_forces

    flat = cell_on_walls(0.9, 16, gap=1.3875, wall_adhesion=0.0)
    pinned = detach(flat, 0, point=True)
    pinned = pinned.problem.solve(pinned.z, pinned.parameters)
    h = 1e-5
    energies = []
    for gap in (1.3875 - h, 1.3875 + h):
        params = replace(pinned.parameters, gap=gap)
        energies.append(pinned.problem.solve(pinned.z, params).energy)
    by_energy = -(energies[1] - energies[0]) / (2 * h)
    (pin_force,) = point_forces(pinned)
    assert pin_force > 0  # pressing
    assert pin_force == pytest.approx(by_energy, rel=1e-6)


def test_a_free_cell_starts_to_adhere_to_a_wall_at_omega_w_one_half():
    # closed form, by hand: a contact edge on a wall needs the free arc's curvature sqrt(2 omega_w) there; a free
    # cell of perimeter 2 pi (dp = 0) is the unit circle of curvature 1, so its contact opens from zero length at
    # omega_w = 1/2.  The contact widths just above it, extrapolated to zero, must land there.
    import numpy as np

    ws = np.array([0.52, 0.55, 0.6])
    widths = []
    for w in ws:
        st = cell_on_walls(None, 16, wall_adhesion=float(w), depth=0.01)
        assert st.index == 0
        widths.append(st.piece_lengths[st.problem.cluster.wall_pieces[0]])
        assert widths[-1] == pytest.approx(ref.wall_cell(float(w)).B, abs=1e-8)
    roots = np.roots(np.polyfit(ws, widths, 2))
    onset = min(roots.real, key=lambda r: abs(r - 0.5))
    assert onset == pytest.approx(0.5, abs=2e-3)


def test_the_barrier_before_a_pulled_chain_snaps_vanishes_as_the_three_halves_power():
    """A 3-cell chain pulled on its stable path ends at a fold and snaps.  The barrier to leaving (the saddle
    branch past the fold minus the stable one) must be positive and vanish as (d_fold - d)^(3/2): the normal form
    of a fold, derived by hand (E = E_f + F_f (d - d_f) -+ (2/3) c |d_f - d|^(3/2) + ...), not from the code."""
    from virtlab.discrete import cell_chain, cluster_start, fold_barrier, follow, pulled_apart

    st = follow(cluster_start(cell_chain(3), 4.0, 12), "volume", [0.9], topology="fixed").targets[-1].state
    held = pulled_apart(st)
    d0 = held.parameters.separation
    path = follow(held, "separation", [d0 + 0.1, d0 + 4.0], topology="free")
    fold = next(tr for tr in path.transitions if tr.kind == "fold")
    near = [bp for bp in path.points if bp.index == 0 and fold.parameter - 0.02 < bp.parameter < fold.parameter - 1e-3][-1]
    barrier = fold_barrier(near.state, "separation", step=0.0005)
    assert barrier.fold == pytest.approx(fold.parameter, abs=1e-7)  # the same fold, located twice
    assert len(barrier.values) >= 4 and np.all(barrier.height > 0)
    gap = barrier.fold - barrier.values
    slope = np.polyfit(np.log(gap), np.log(barrier.height), 1)[0]
    assert slope == pytest.approx(1.5, abs=0.02), (gap, barrier.height)
