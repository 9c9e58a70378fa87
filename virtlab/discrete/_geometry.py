"""Geometry of states: outlines, centroids, contact chords, and overlaps between cells.

No physics here beyond the curve itself: every function reads the positions of a state's pieces.
"""

from __future__ import annotations

import math

import numpy as np


def outline(state, cell: int, points_per_piece: int | None = None) -> np.ndarray:
    """Closed outline (last point = first) of ``cell``, in the frame of the cluster (or the period)."""
    sys, L = state.problem.system, state.lattice
    u = None if points_per_piece is None else np.linspace(0.0, 1.0, points_per_piece)
    pts = []
    for t in state.problem.cluster.cells[cell]:
        seg = sys.positions(state.x, t.piece, t.shift, L, u)
        pts.append(seg[::-1][:-1] if t.reversed else seg[:-1])
    closed = np.vstack(pts)
    return np.vstack([closed, closed[:1]])


def polygon_area(pts: np.ndarray) -> float:
    x, y = pts[:, 0], pts[:, 1]
    return 0.5 * float(np.sum(x[:-1] * y[1:] - x[1:] * y[:-1]))


def centroid(pts: np.ndarray) -> np.ndarray:
    """Area centroid of a closed polygon (last point = first)."""
    x, y = pts[:, 0], pts[:, 1]
    cross = x[:-1] * y[1:] - x[1:] * y[:-1]
    area = 0.5 * cross.sum()
    return np.array([((x[:-1] + x[1:]) * cross).sum(), ((y[:-1] + y[1:]) * cross).sum()]) / (6.0 * area)


def centroids(state, points_per_piece: int = 64) -> np.ndarray:
    return np.array([centroid(outline(state, c, points_per_piece)) for c in range(state.problem.cell_count)])


def contact_chords(state) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per contact piece: its start and end points (in the frame of its forward traversal)."""
    sys, L = state.problem.system, state.lattice
    out = []
    for p in state.problem.contacts:
        pts = sys.positions(state.x, p, (0.0, 0.0), L, np.array([0.0, 1.0]))
        out.append((pts[0], pts[1]))
    return out


def contact_straightness(state, samples: int = 101) -> float:
    """Largest distance of a contact's points from its chord (0 for straight contacts)."""
    sys, L = state.problem.system, state.lattice
    worst = 0.0
    for p in state.problem.contacts:
        pts = sys.positions(state.x, p, (0.0, 0.0), L, np.linspace(0.0, 1.0, samples))
        chord = pts[-1] - pts[0]
        length = float(np.linalg.norm(chord))
        if length < 1e-12:
            continue
        normal = np.array([-chord[1], chord[0]]) / length
        worst = max(worst, float(np.max(np.abs((pts - pts[0]) @ normal))))
    return worst


def contact_tilts(state) -> np.ndarray:
    """Angle of each contact's chord from the vertical (the direction normal to a chain's axis), radians."""
    out = []
    for a, b in contact_chords(state):
        chord = b - a
        out.append(math.atan2(-chord[0], chord[1]) if chord[1] >= 0 else math.atan2(chord[0], -chord[1]))
    return np.array(out)


def winding_numbers(polygon: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Winding number of the closed polygon (last vertex = first) about each point."""
    a = polygon[None, :-1, :] - pts[:, None, :]
    b = polygon[None, 1:, :] - pts[:, None, :]
    cross = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    dot = a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1]
    return np.sum(np.arctan2(cross, dot), axis=1) / (2 * math.pi)


def distance_to_polyline(polygon: np.ndarray, pts: np.ndarray) -> np.ndarray:
    a, b = polygon[:-1], polygon[1:]
    ab = b - a
    t = np.clip(np.einsum("pkd,kd->pk", pts[:, None, :] - a[None], ab) / np.maximum(np.einsum("kd,kd->k", ab, ab), 1e-300), 0.0, 1.0)
    proj = a[None] + t[..., None] * ab[None]
    return np.min(np.linalg.norm(pts[:, None, :] - proj, axis=2), axis=1)


def lattice_vectors(state) -> list[np.ndarray]:
    """The period's lattice vectors ``L b_k`` (b_k the reference vectors of the geometry); one for a chain."""
    geo = state.problem.geometry
    if geo is None:
        return []
    basis = np.array(geo.basis, dtype=float)
    vecs = [state.lattice @ basis[:, k] for k in range(2)]
    shifts = [np.subtract(p.end_shift, p.start_shift) for p in state.problem.cluster.pieces] + \
             [np.asarray(t.shift, float) for c in state.problem.cluster.cells for t in c]
    if all(abs(float(s[1])) < 1e-15 for s in shifts):  # a chain: periodic along x only
        period = max(abs(float(s[0])) for s in shifts)
        return [state.lattice @ np.array([period, 0.0])]
    return vecs


def _images(state, scale: float, images: int) -> list[np.ndarray]:
    vecs = [scale * v for v in lattice_vectors(state)]
    rng = range(-images, images + 1)
    if len(vecs) == 2:
        return [i * vecs[0] + j * vecs[1] for i in rng for j in rng if (i, j) != (0, 0)]
    return [i * vecs[0] for i in rng if i != 0]


def _free_arc_points(state, u: np.ndarray) -> np.ndarray:
    sys, L = state.problem.system, state.lattice
    free = [p for p, piece in enumerate(state.problem.cluster.pieces) if piece.kind == "free"]
    return np.vstack([sys.positions(state.x, p, (0.0, 0.0), L, u) for p in free])


def overlap_depth(state, *, image_scale: float = 1.0, samples: int = 60, images: int = 2) -> float:
    """Largest depth by which a periodic image's free-arc point lies inside cell 0 (0 if none).

    Polygon test on the finely sampled outline: the free arcs of every image (``|i|, |j| <= images``, not the
    cell itself) against the cell's closed outline (winding number), the depth being the distance to it.  Shared
    contacts are one curve and are not tested.  ``image_scale`` places the images on a lattice scaled by that
    factor (a test of the test: a squeezed lattice must overlap).  The model has no non-overlap constraint.
    """
    outline_pts = outline(state, 0, 64)
    arc = _free_arc_points(state, np.linspace(0.02, 0.98, samples))
    depth = 0.0
    for s in _images(state, image_scale, images):
        pts = arc + s
        near = np.linalg.norm(pts - outline_pts.mean(axis=0), axis=1) < 2.5 * max(np.linalg.norm(s), 1e-12)
        pts = pts[near]
        if not len(pts):
            continue
        inside = np.abs(winding_numbers(outline_pts, pts)) > 0.5
        if np.any(inside):
            depth = max(depth, float(np.max(distance_to_polyline(outline_pts, pts[inside]))))
    return depth


def neighbour_gap(state, *, samples: int = 80, images: int = 2) -> float:
    """Signed closest approach of cell 0 to the periodic images it has no contact with (negative: overlap).

    On the square lattice these are the diagonal neighbours (the paper's "two untouched neighbours" of Fig. 15a).
    """
    pr = state.problem
    outline_pts = outline(state, 0, 96)
    arc = _free_arc_points(state, np.linspace(0.0, 1.0, samples))
    touching = []  # offsets of the images that cell 0 shares a contact with
    for p in pr.contacts:
        own = [t for t in pr.cluster.cells[0] if t.piece == p]
        if len(own) == 2:
            forward = next(t for t in own if not t.reversed)
            backward = next(t for t in own if t.reversed)
            touching.append(state.lattice @ (np.asarray(forward.shift, float) - np.asarray(backward.shift, float)))
    gap = np.inf
    for s in _images(state, 1.0, images):
        if any(np.allclose(s, t) or np.allclose(s, -t) for t in touching if np.linalg.norm(t) > 0):
            continue
        pts = arc + s
        d = distance_to_polyline(outline_pts, pts)
        inside = np.abs(winding_numbers(outline_pts, pts)) > 0.5
        gap = min(gap, float(np.min(np.where(inside, -d, d))))
    return gap
