"""Finite clusters on the public API, each number against an independent reference.

References: ``tests/references/cluster_reference.py`` (a shooting method on the shape equations, written
without virtlab, mpmath-verified) for the doublet and the straight three-cell chain; brute-force geometry
(dense outlines, point-in-polygon) for symmetry groups, touching and overlap; the constrained spectrum on
either side of a located bifurcation for eigenvalue crossings.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.references import cluster_reference as ref
from virtlab.discrete import (
    ContinuationOptions,
    augmented_index,
    cell_chain,
    cluster_start,
    continuation,
    follow,
    hexagonal_stack,
    square_stack,
    symmetry_of,
    topology_of,
)


def _at_volume(arr, omega, v, nodes):
    start = cluster_start(arr, omega, nodes - 1)
    path = follow(start, "volume", [v], topology="free")
    assert path.stop.success, path.stop.message
    return path.targets[-1].state


# -- against the shooting reference ------------------------------------------------------------------------
@pytest.mark.parametrize("omega,v", [(4.0, 0.8), (4.0, 0.95), (8.0, 0.9)])
def test_doublet_built_as_a_cluster_matches_the_shooting_reference(omega, v):
    st = _at_volume(cell_chain(2), omega, v, 25)
    r = ref.doublet(omega, v)
    assert st.energy == pytest.approx(r.energy, abs=1e-9)
    assert st.contact_lengths[0] == pytest.approx(r.B, abs=1e-9)
    assert np.allclose(np.sort(st.pressure_differences), np.sort(r.dp), atol=1e-8)
    assert np.allclose(np.sort(st.line_tensions), np.sort(r.gamma), atol=1e-8)
    assert st.index == 0


def test_the_resolution_table_converges_spectrally_to_the_shooting_reference():
    """A cluster report's resolution table, on the doublet: the changes fall geometrically with the nodes per
    piece and the finest energy is the shooting reference's (an independent method)."""
    from virtlab.clusters import resolution_table

    table = resolution_table(cell_chain(2), 4.0, 0.95, 17)
    assert list(table["nodes_per_piece"]) == [11, 13, 15, 17, 21, 25]
    assert (table["index"] == 0).all()
    assert table["energy"].iloc[-1] == pytest.approx(ref.doublet(4.0, 0.95).energy, abs=1e-9)
    err = np.abs(table["energy"].to_numpy()[:-1] - ref.doublet(4.0, 0.95).energy)
    assert err[0] > 1e-7 and np.all(err[1:] < 0.5 * err[:-1] + 1e-11), err


@pytest.mark.parametrize("omega,v", [(4.0, 0.9), (6.0, 0.85)])
def test_three_cell_chain_with_curved_contacts_matches_the_shooting_reference(omega, v):
    st = _at_volume(cell_chain(3), omega, v, 25)
    r = ref.chain3(omega, v)
    assert st.energy == pytest.approx(r.energy, abs=1e-8)
    assert np.allclose(st.contact_lengths, r.B, atol=1e-8)
    # cells 0 and 2 are the end cells (mirror images), cell 1 the middle one
    assert np.allclose(st.pressure_differences, r.dp, atol=1e-7)
    assert np.allclose(st.line_tensions, r.gamma, atol=1e-7)
    # the contacts are curves, not chords: their largest distance from the chord
    from virtlab.discrete import contact_straightness

    assert contact_straightness(st, 401) == pytest.approx(abs(r.contact_deviation), abs=1e-6)
    assert abs(r.contact_deviation) > 1e-3  # the check is not of a straight contact
    assert symmetry_of(st).name == "D2"


# -- symmetry from geometry ---------------------------------------------------------------------------------
def _points(state, per_piece=200):
    return [state.outline(c, per_piece) for c in range(state.problem.cell_count)]


def _image_mismatch(state, matrix, centre) -> float:
    """Largest distance of a mapped outline point to the nearest outline (dense polylines): a second method."""
    from virtlab.discrete import distance_to_polyline

    outs = _points(state)
    worst = 0.0
    for o in outs:
        mapped = centre + (o[::7] - centre) @ matrix.T
        d = np.min(np.stack([distance_to_polyline(p, mapped) for p in outs]), axis=0)
        worst = max(worst, float(np.max(d)))
    return worst


def _rot(a):
    return np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])


def _ref(a):
    return np.array([[math.cos(2 * a), math.sin(2 * a)], [math.sin(2 * a), -math.cos(2 * a)]])


@pytest.mark.parametrize("arr,expected", [(hexagonal_stack(1), "D6"), (square_stack(3), "D4"), (cell_chain(4), "D2")])
def test_symmetry_group_agrees_with_brute_force_images(arr, expected):
    st = cluster_start(arr, 4.0, 10)
    sym = symmetry_of(st)
    assert sym.name == expected
    centre = np.array(sym.centre)
    n = sym.rotations
    assert _image_mismatch(st, _rot(2 * math.pi / n), centre) < 1e-4
    assert all(_image_mismatch(st, _ref(a), centre) < 1e-4 for a in sym.mirrors)
    # and no larger group: the next rotation is not a symmetry
    assert _image_mismatch(st, _rot(2 * math.pi / (2 * n)), centre) > 1e-2


def test_a_kicked_state_loses_its_symmetry_in_both_methods():
    st = cluster_start(hexagonal_stack(1), 4.0, 10)
    mode = st.spectrum(1).modes[:, 0]
    z = st.z.copy()
    z[: len(mode)] += 0.05 * mode / np.max(np.abs(mode))
    kicked = st.problem.state(z, st.parameters)
    sym = symmetry_of(kicked)
    assert sym.name != "D6"
    assert _image_mismatch(kicked, _rot(math.pi / 3), np.array(sym.centre)) > 1e-3


# -- located events ------------------------------------------------------------------------------------------
def test_the_d6_stack_breaks_symmetry_at_a_double_crossing():
    """Two eigenvalues of a two-dimensional representation of D6 cross zero together: found by the index, not by a
    determinant's sign (which does not change); checked by the lowest eigenvalues on either side."""
    start = cluster_start(hexagonal_stack(1), 4.0, 8)
    br = continuation(start.problem, start, "volume", ContinuationOptions(targets=(0.974,), watch_contacts=False), direction=-1.0)
    double = [e for e in br.events if e.kind == "bifurcation" and e.crossing == 2]
    assert double, [(e.kind, e.crossing) for e in br.events]
    e = double[0]
    before = [bp for bp in br.points if bp.parameter > e.parameter + 1e-4][-1].state
    after = [bp for bp in br.points if bp.parameter < e.parameter - 1e-4][0].state
    lo_before = before.spectrum(3).eigenvalues
    lo_after = after.spectrum(3).eigenvalues
    assert np.sum(lo_after < 0) - np.sum(lo_before < 0) == 2
    assert np.sign(np.prod(lo_before[:2])) == np.sign(np.prod(lo_after[:2]))  # the determinant's sign is blind to it
    assert symmetry_of(before).name == "D6"


def test_the_direct_start_at_a_volume_is_the_state_the_homotopy_reaches():
    """cluster_start(volume=v) (one fixed-area Newton from the cut circles) against the default route (free areas,
    then a homotopy in the areas, then a continuation in v): the same stable D6 state, energy to 1e-9."""
    arr = hexagonal_stack(1)
    direct = cluster_start(arr, 4.0, 10, volume=0.985)
    path = follow(cluster_start(arr, 4.0, 10), "volume", [0.985], topology="fixed")
    assert path.stop.success, path.stop.message
    other = path.targets[-1].state
    assert direct.index == other.index == 0
    assert symmetry_of(direct).name == "D6"
    assert abs(direct.energy - other.energy) < 1e-9 * abs(other.energy)
    assert abs(direct.parameters.volume - 0.985) < 1e-15


@pytest.mark.parametrize("cluster, omega, route", [("{shape: hexagonal, rings: 1}", 4.0, "direct"),
                                                    ("{shape: chain, cells: 3}", 8.0, "free-area")])
def test_a_cluster_scan_starts_directly_where_that_start_is_stable_and_reaches_the_followed_state(tmp_path, cluster, omega, route):
    """A scan starts at its first volume from one fixed-area Newton where that state is stable (the 7-cell stack at
    v = 0.985), and through the free-area state where Newton from the cut circles fails (a 3-cell chain at omega = 8,
    v = 0.55, checked here with cluster_start itself).  Either way its first state is the one the free-area start
    followed in v reaches (the reference, computed here), and the report says which route was taken."""
    import virtlab
    from virtlab.clusters import START_ROUTES
    from virtlab.errors import SolverError
    from virtlab.report import write_report

    v = 0.985 if route == "direct" else 0.55
    spec = tmp_path / "scan.yaml"
    spec.write_text(f"name: s\nprotocol: cluster_scan\ncluster: {cluster}\nomega: {omega}\nreduced_volume: [{v}]\n"
                    "nodes_per_piece: 9\noutput: {figures: false}\n")
    result = virtlab.run(virtlab.load_protocol(spec))
    assert result.values["start"] == {omega: route}
    arr = result.arrangement
    if route == "free-area":
        with pytest.raises(SolverError):
            cluster_start(arr, omega, 8, volume=v)
    reference = _at_volume(arr, omega, v, 9)
    first = result.tables["states"].iloc[0]
    assert first["index"] == 0 and first["reduced_volume"] == pytest.approx(v, abs=1e-14)
    assert first["energy"] == pytest.approx(reference.energy, rel=1e-9)
    write_report(result, tmp_path / "report")
    assert START_ROUTES[route] in (tmp_path / "report" / "README.md").read_text()


def test_the_sparse_count_of_the_index_agrees_with_the_dense_inertia_and_the_eigenvalues():
    """Large clusters count their index from ``H + rho J^T J`` (no dense factorisation); on the D6 stack either
    side of its double crossing it must give the dense KKT inertia's count and the constrained eigenvalues' one."""
    start = cluster_start(hexagonal_stack(1), 4.0, 8)
    br = continuation(start.problem, start, "volume", ContinuationOptions(targets=(0.970,), watch_contacts=False), direction=-1.0)
    seen = set()
    for bp in list(br.points[:: max(1, len(br.points) // 8)]) + [br.points[-1]]:
        st = bp.state
        lowest = st.spectrum(8).eigenvalues
        if np.min(np.abs(lowest)) < 1e-6:
            continue  # at the crossing itself no count is decided
        sparse = augmented_index(st.evaluation.matrix(), st.problem.m)
        assert sparse == st.index == int(np.sum(lowest < 0)) < 8
        seen.add(sparse)
    assert 0 in seen and len(seen) >= 3, seen


def test_a_contact_that_vanishes_is_located_and_its_length_extrapolates_to_zero():
    """The 7-cell stack at omega = 4: going down in v a contact with the centre shrinks to zero.  The last states the
    path met on the old graph have that contact short, shrinking towards the located event: a straight line through
    the last two meets zero at the event, to the square of their distance from it."""
    start = cluster_start(hexagonal_stack(1), 4.0, 6)  # 6 nodes a piece: the same events as 8 (0.9329 and 0.9327), 4x faster
    path = follow(start, "volume", [0.93], topology="free")
    gone = [t for t in path.transitions if t.kind == "contact_vanishes"]
    assert gone, [t.kind for t in path.transitions]
    e = gone[0]
    assert 0 in e.cells  # a contact with the centre cell
    pair = tuple(sorted(e.cells))
    same = [bp for bp in path.points if bp.state.problem is e.before.problem and bp.parameter > e.parameter]
    assert len(same) >= 2
    (p1, s1), (p2, s2) = ((bp.parameter, bp.state) for bp in same[-2:])
    k = next(i for i, c in enumerate(topology_of(s1.problem.cluster).contacts) if tuple(sorted(c.cells)) == pair)
    l1, l2 = s1.contact_lengths[k], s2.contact_lengths[k]
    assert 0 < l2 < l1 < 0.2
    zero = p2 - l2 * (p2 - p1) / (l2 - l1)
    assert zero == pytest.approx(e.parameter, abs=5 * (p1 - e.parameter) ** 2 / max(p1 - p2, 1e-12) + 1e-9)
    # The energy released, old graph against new at the same load: the shape is continuous at the event, so only the
    # adhesion of the contact length left at the located event (omega * l) and O(dp^2) remain.  Comparing the event's
    # energy with the new state's at the load past it, as before, adds the load's work dE/dv dv (about 1e-4 here).
    kv = next(i for i, c in enumerate(topology_of(e.before.problem.cluster).contacts) if tuple(sorted(c.cells)) == pair)
    left = e.before.contact_lengths[kv]
    work = abs(e.before.force("volume") * (e.parameter_after - e.parameter))
    assert left < 1e-4 and work > 2 * 4.0 * left  # so the old comparison cannot pass the bound below
    assert abs(e.released) <= 4.0 * left + 1e-9


def test_the_scan_locates_the_least_energy_in_v_at_the_free_area_state(tmp_path):
    """dE/dv = -pi sum dp_c vanishes where every cell's pressure difference does: for a doublet that is its free-area
    state (cluster_start without a volume: dp = 0, computed here as the reference).  A scan across it locates the
    minimum between two targets 0.01 apart (v by linear interpolation of dE/dv: O(h^2); E by the cubic Hermite
    interpolant: O(h^4)), on one contact graph."""
    import virtlab

    free = cluster_start(cell_chain(2), 4.0, 8)
    assert np.max(np.abs(free.pressure_differences)) < 1e-12
    v0 = free.parameters.volume
    volumes = [round(v0 + k * 0.01, 4) + 0.003 for k in (2, 1, 0, -1, -2)]  # the minimum falls between two of them
    spec = tmp_path / "scan.yaml"
    spec.write_text(f"name: s\nprotocol: cluster_scan\ncluster: {{shape: chain, cells: 2}}\nomega: 4\nreduced_volume: {volumes}\n"
                    "nodes_per_piece: 9\noutput: {figures: false}\n")
    result = virtlab.run(virtlab.load_protocol(spec))
    minima = result.values["energy_minima[4]"]
    assert len(minima) == 1
    v, energy, same_graph = minima[0]
    assert same_graph
    assert v == pytest.approx(v0, abs=2e-4)
    assert energy == pytest.approx(free.energy, abs=1e-6)
    assert result.values["energy_minimum_volume[4]"] == v
