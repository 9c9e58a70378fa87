"""The geometric estimates of Eqs. 44-47, checked by building the arc-and-segment cell numerically."""

from __future__ import annotations

import math

import numpy as np
import pytest

from virtlab import estimates


def _polygon(radius, contact, corners):
    """Outline of a cell of ``corners`` circular arcs (radius, angle 2 pi/corners) and straight contacts."""
    pts, heading, pos = [], 0.0, np.zeros(2)
    turn = 2 * math.pi / corners
    for _ in range(corners):
        for t in np.linspace(0, contact, 400, endpoint=False):
            pts.append(pos + t * np.array([math.cos(heading), math.sin(heading)]))
        pos = pos + contact * np.array([math.cos(heading), math.sin(heading)])
        centre = pos + radius * np.array([-math.sin(heading), math.cos(heading)])
        for a in np.linspace(0, turn, 4000, endpoint=False):
            h = heading + a
            pts.append(centre + radius * np.array([math.sin(h), -math.cos(h)]))
        pos = centre + radius * np.array([math.sin(heading + turn), -math.cos(heading + turn)])
        heading += turn
    return np.array(pts)


def _perimeter_area(p):
    closed = np.vstack([p, p[:1]])
    perimeter = np.sum(np.hypot(*np.diff(closed, axis=0).T))
    area = 0.5 * np.sum(closed[:-1, 0] * closed[1:, 1] - closed[1:, 0] * closed[:-1, 1])
    return perimeter, area


@pytest.mark.parametrize("v", [0.6, 0.8, 0.94, 0.99])
def test_stadium_has_perimeter_2pi_area_pi_v_and_the_chain_spacing(v):
    est = estimates.chain_stadium(v, 4.0)
    perimeter, area = _perimeter_area(_polygon(est.radius, est.contact_length, 2))
    assert perimeter == pytest.approx(2 * math.pi, rel=1e-6)
    assert area == pytest.approx(math.pi * v, rel=1e-6)
    assert est.spacing == pytest.approx(2 - 2 * math.sqrt(1 - v), rel=1e-14)  # Eq. 44 as printed


def test_stadium_energy_is_eq_45_and_least_at_eq_46():
    omega = 4.0
    for v in (0.5, 0.8, 0.95):
        e = estimates.chain_stadium(v, omega).energy
        assert e == pytest.approx(math.pi / v + math.pi * (1 / v - omega) * math.sqrt(1 - v), rel=1e-13)
    vs = np.linspace(0.3, 0.99, 20001)
    energies = [estimates.chain_stadium(v, omega).energy for v in vs]
    assert vs[int(np.argmin(energies))] == pytest.approx(estimates.optimal_reduced_volume(omega), abs=1e-4)


@pytest.mark.parametrize("v", [0.85, 0.94, 0.98])
def test_rhombus_cell_has_perimeter_2pi_area_pi_v(v):
    est = estimates.square_rhombus(v, 4.0)
    perimeter, area = _perimeter_area(_polygon(est.radius, est.contact_length, 4))
    assert perimeter == pytest.approx(2 * math.pi, rel=1e-6)
    assert area == pytest.approx(math.pi * v, rel=1e-6)
    assert est.spacing == pytest.approx(est.contact_length + 2 * est.radius, rel=1e-15)


def test_paper_eq_47_as_printed_gives_a_cell_of_the_wrong_area():
    v = 0.94
    printed = 2 - 2 * math.sqrt((1 - v) * (4 - math.pi))
    # the quarter-circle cell of perimeter 2 pi with that spacing: R = 2 - (2 - pi/2)(1 - r)
    radius = 1 - (2 - printed) / (2 - math.pi / 2)
    contact = 0.5 * math.pi * (1 - radius)
    _, area = _perimeter_area(_polygon(radius, contact, 4))
    assert abs(area / math.pi - v) > 0.05  # far from the area it was meant to have
    assert estimates.square_rhombus(v, 4.0).spacing == pytest.approx(2 - math.sqrt((1 - v) * (4 - math.pi)), rel=1e-14)


def test_stadium_area_between_contacts_is_v_max():
    for r in (0.6, 1.1056, 1.8):
        # the stadium between straight contacts a distance R apart: half circles of radius R/2, perimeter 2 pi
        _, area = _perimeter_area(_polygon(r / 2, math.pi * (1 - r / 2), 2))
        assert estimates.chain_max_reduced_volume(r) == pytest.approx(area / math.pi, rel=1e-6)
