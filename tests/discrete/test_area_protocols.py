"""The shipped fixed-area protocols follow the stable state from the unloaded state to pull-off.

What a referee asked of them (issue 'one equilibrium engine'): only stable states on the curve, an events table
with each bifurcation and its spacing, and no modulus from a state at a kink or next to the feasibility edge.
References: the index of every state (counted in full), the area of each state (Green's formula on a fine
outline, computed here), the energy continuity along the curve (E' = F), and the derived feasibility edge.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from virtlab import load_protocol, run
from virtlab.discrete import feasibility_limit, outline
from virtlab.run import choose_solver

ROOT = Path(__file__).resolve().parents[2]
PROTOCOLS = ("square_pressure_area", "hex_compression_area", "bead_tension_area")


@pytest.fixture(scope="module", params=PROTOCOLS)
def finished(request):
    protocol = load_protocol(ROOT / "protocols" / f"{request.param}.yaml", ["solver_options.nodes_per_piece=13", "load.points=20"])
    solver = choose_solver(protocol)
    return protocol, solver, run(protocol, solver)


def _polygon_area(points: np.ndarray) -> float:
    x, y = points[:, 0], points[:, 1]
    return 0.5 * float(np.sum(x[:-1] * y[1:] - x[1:] * y[:-1]))


def test_every_state_of_the_curve_is_stable_and_the_last_is_pull_off(finished):
    _, _, result = finished
    for omega, rows in result.curve.groupby("omega"):
        assert rows.failure_point.iloc[-1] and rows.contact_length.iloc[-1] == 0.0
        assert (rows.stable.iloc[:-1] == True).all()  # noqa: E712  (nullable booleans)
        assert (rows["index"].iloc[:-1] == 0).all() and rows["index"].isna().iloc[-1]
        assert np.all(rows.contact_length.iloc[:-1] > 0)


def test_the_events_table_lists_each_transition_with_its_spacing_and_ends_at_pull_off(finished):
    _, _, result = finished
    for omega, events in result.events.groupby("omega"):
        rows = result.curve[result.curve.omega == omega]
        assert events.kind.iloc[-1] == "contact_vanishes" and events.R.iloc[-1] == pytest.approx(rows.R.iloc[-1], rel=1e-12)
        inner = events[events.kind.isin(["bifurcation", "fold"])]
        assert len(inner) >= 1
        assert (inner.R.diff().dropna() > 0).all()  # met in the order of the load
        assert set(inner.action) <= {"switched", "jumped"}
        for _, e in inner.iterrows():
            # the followed state lost stability there, or its branch ended at a branch point (index unchanged)
            assert e.index_after > e.index_before or (e.index_after == e.index_before and e.crossing == 1)


def test_no_modulus_is_reported_from_a_state_at_a_kink_or_next_to_the_edge(finished):
    protocol, solver, result = finished
    for _, s in result.summary.iterrows():
        lo, hi = s.linear_strain_low, s.linear_strain_high
        if min(-lo, hi) < 1e-3:
            assert all(s[c] is np.nan or s[c] is None or (hasattr(s[c], "__class__") and str(s[c]) == "<NA>")
                       for c in ("stiffness", "youngs_modulus", "poisson_ratio", "bulk_modulus"))
            assert s.modulus_note and "no two-sided modulus" in s.modulus_note
        scene = next(r.scene for r in result.runs if r.scene.adhesion == s.omega)
        assert s.R0 > feasibility_limit(scene)


def test_the_area_is_held_and_the_energy_integrates_the_force_along_the_curve(finished):
    protocol, solver, result = finished
    for scene_run in result.runs:
        scene = scene_run.scene
        rows = result.curve[result.curve.omega == scene.adhesion]
        states = solver.relax_states(scene, rows.R.to_numpy()[:-1])
        for st in states:
            assert abs(_polygon_area(outline(st, 0, 800)) - math.pi * scene.reduced_volume) < 1e-5
        r, e, f, k = (rows[c].to_numpy(dtype=float)[:-1] for c in ("R", "energy", "force", "stiffness"))
        dr = np.diff(r)
        trapezoid = 0.5 * dr * (f[1:] + f[:-1]) + dr**2 * (k[:-1] - k[1:]) / 12.0
        kinked = np.zeros(len(dr), bool)
        for R in result.events[result.events.omega == scene.adhesion].R:
            kinked |= (r[:-1] < R) & (R < r[1:])
        scale = np.maximum(1.0, np.abs(f[1:]) + np.abs(f[:-1])) * dr
        err = np.abs(np.diff(e) - trapezoid) / scale
        away = (r[:-1] > r[0] + 0.02) & ~kinked  # next to the edge and across a kink the rule is not accurate
        assert np.max(err[away]) < 1e-3
