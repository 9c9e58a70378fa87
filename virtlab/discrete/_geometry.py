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
