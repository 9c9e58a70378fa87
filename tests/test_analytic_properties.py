"""Physical properties of the analytic unit cell, for random adhesion and random admissible loads.

Consistency properties of the production code only (no reference values), plus the closed
forms of the equilibrium derived by hand (paper after Eq. 31 and Eq. 37; K and mu from the
expansion in chi = 1/C documented in ``reference.equilibrium_moduli_closed_form``).
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from virtlab import analytic

LATTICES = ("chain", "square", "hexagonal")
N = {"chain": 2, "square": 4, "hexagonal": 6}

SETTINGS = settings(max_examples=40, deadline=None, derandomize=True)

lattices = st.sampled_from(LATTICES)
omegas = st.floats(1.01, 60.0, allow_nan=False)
# a load in (-1, 1]: -1 is the compressed limit (excluded), 0 the equilibrium, 1 the failure point
loads = st.floats(-0.999, 1.0, allow_nan=False)


def admissible(lattice, omega):
    """(R_min, R0, R_m) of the production cell."""
    r0 = float(analytic.equilibrium(lattice, omega).spacing[0])
    r_m = float(analytic.failure(lattice, omega).spacing[0])
    return analytic.compressed_limit(lattice), r0, r_m


def spacing_of(load, lattice, omega):
    r_min, r0, r_m = admissible(lattice, omega)
    load = np.asarray(load, dtype=float)
    return np.where(load >= 0, r0 + load * (r_m - r0), r0 + load * (r0 - r_min))


def energy_scale(omega):
    return 2 * math.pi * math.sqrt(omega) + math.pi * omega


@SETTINGS
@given(lattices, omegas, st.lists(loads, min_size=1, max_size=8))
def test_energy_is_minimal_at_the_equilibrium_spacing(lattice, omega, load):
    E0 = float(analytic.equilibrium(lattice, omega).energy[0])
    E = analytic.states_at_spacing(lattice, omega, spacing_of(load, lattice, omega)).energy
    assert np.all(E >= E0 - 1e-13 * energy_scale(omega))


@SETTINGS
@given(lattices, omegas, st.lists(loads, min_size=1, max_size=8))
def test_force_has_the_sign_of_the_extension(lattice, omega, load):
    """Tension (F > 0) for R > R0, compression (F < 0) for R < R0: the equilibrium is stable."""
    r0 = admissible(lattice, omega)[1]
    R = spacing_of(load, lattice, omega)
    keep = np.abs(R - r0) > 1e-9 * r0
    F = analytic.states_at_spacing(lattice, omega, R).force
    assert np.all(np.sign(F[keep]) == np.sign(R[keep] - r0))


@SETTINGS
@given(lattices, omegas, st.lists(loads, min_size=2, max_size=12, unique=True))
def test_contact_length_decreases_monotonically_with_spacing(lattice, omega, load):
    R = np.unique(spacing_of(load, lattice, omega))
    R = R[np.concatenate([[True], np.diff(R) > 1e-8 * R[1:]])]
    B = analytic.states_at_spacing(lattice, omega, R).contact_length
    assert np.all(np.diff(B) < 0)
    # B >= 0 up to rounding (states_at_spacing at exactly R_m gives B ~ -4e-16; failure() clamps to 0)
    assert np.all(B >= -1e-14)


def _centred(f, x, h):
    """Fourth-order centred difference of f at x."""
    return (f(x - 2 * h) - 8 * f(x - h) + 8 * f(x + h) - f(x + 2 * h)) / (12 * h)


@SETTINGS
@given(lattices, omegas, st.floats(-0.95, 0.95))
def test_force_is_the_derivative_of_the_energy(lattice, omega, load):
    """F(R) = dE/dR (Eq. 35) against a centred finite difference of the production E(R)."""
    r_min, r0, r_m = admissible(lattice, omega)
    R = float(spacing_of(load, lattice, omega))
    # small h: a stiff cell (K ~ 4e3 at omega = 26, square) is strongly nonlinear over 1e-3 R0
    h = min(1e-5 * r0, (R - r_min) / 8, (r_m - R) / 8)
    if h < 1e-7 * r0:  # too close to an end of the range for a difference quotient
        return
    energy = lambda r: float(analytic.states_at_spacing(lattice, omega, r).energy[0])  # noqa: E731
    st_ = analytic.states_at_spacing(lattice, omega, R)
    F = float(st_.force[0])
    fd = _centred(energy, R, h)
    assert abs(fd - F) <= 1e-6 * (abs(F) + N[lattice] * omega)


@SETTINGS
@given(lattices, omegas, st.floats(-0.95, 0.95))
def test_stiffness_and_height_slope_are_derivatives(lattice, omega, load):
    """stiffness = dF/dR and height_slope = dH/dR, against centred differences."""
    r_min, r0, r_m = admissible(lattice, omega)
    R = float(spacing_of(load, lattice, omega))
    h = min(1e-5 * r0, (R - r_min) / 8, (r_m - R) / 8)
    if h < 1e-7 * r0:
        return
    at = lambda r: analytic.states_at_spacing(lattice, omega, r)  # noqa: E731
    st_ = at(R)
    K, slope = float(st_.stiffness[0]), float(st_.height_slope[0])
    dF = _centred(lambda r: float(at(r).force[0]), R, h)
    dH = _centred(lambda r: float(at(r).height[0]), R, h)
    assert abs(dF - K) <= 1e-5 * (abs(K) + N[lattice] * omega)
    assert abs(dH - slope) <= 1e-5 * (abs(slope) + 1)


@SETTINGS
@given(lattices, omegas, st.lists(loads, min_size=1, max_size=8))
def test_states_at_spacing_reach_the_prescribed_spacing(lattice, omega, load):
    R = spacing_of(load, lattice, omega)
    got = analytic.states_at_spacing(lattice, omega, R)
    np.testing.assert_allclose(got.spacing, R, rtol=1e-13, atol=1e-14)
    # and the same cell is found by its shape parameter
    again = analytic.states(lattice, omega, got.shape_parameter)
    np.testing.assert_allclose(again.energy, got.energy, rtol=1e-13, atol=1e-13 * energy_scale(omega))


@SETTINGS
@given(lattices, omegas)
def test_equilibrium_matches_hand_closed_forms(lattice, omega):
    """Circular arcs of radius r0 = 1/sqrt(w): E0 = 2 pi sqrt(w) - pi w, R0 (Eq. 37), H0, B0;
    K = n w^1.5 sin^2(phi0)/(2 I2) and mu (expansion in chi = 1/C)."""
    eq = analytic.equilibrium(lattice, omega)
    n = N[lattice]
    phi0 = math.pi / n
    s, c0 = math.sin(phi0), (0.0 if n == 2 else math.cos(phi0))
    r0 = 1 / math.sqrt(omega)
    assert eq.shape_parameter[0] == 1.0
    assert math.isclose(eq.energy[0], 2 * math.pi * math.sqrt(omega) - math.pi * omega,
                        rel_tol=1e-12, abs_tol=1e-12 * energy_scale(omega))
    assert math.isclose(eq.spacing[0], 2 * r0 + 2 * (1 - r0) * phi0 * c0 / s, rel_tol=1e-13)
    assert math.isclose(eq.height[0], 2 * r0 + 2 * (1 - r0) * phi0 / s, rel_tol=1e-13)
    assert math.isclose(eq.contact_length[0], 2 * phi0 * (1 - r0), rel_tol=1e-11, abs_tol=1e-14)
    assert math.isclose(eq.free_arc_length[0], phi0 * r0, rel_tol=1e-13)
    assert math.isclose(eq.contact_point_x[0], r0 * s, rel_tol=1e-13)
    assert math.isclose(eq.contact_point_y[0], r0 * (1 - c0), rel_tol=1e-13)
    assert abs(eq.force[0]) <= 1e-13 * omega
    I2 = phi0 / 2 - 1.5 * s * c0 + c0 * c0 * phi0
    K = n * omega**1.5 * s * s / (2 * I2)
    mu = ((s - c0 * phi0) - c0 * (phi0 / 2 - s * c0 / 2) - s * (s * s / 2 - c0 + c0 * c0)) / I2
    assert math.isclose(eq.stiffness[0], K, rel_tol=1e-11)
    assert math.isclose(-eq.height_slope[0], mu, rel_tol=1e-11)
    assert math.isclose(eq.line_tension[0], omega / 2, rel_tol=1e-13)


@SETTINGS
@given(lattices, omegas)
def test_failure_is_where_the_contact_vanishes_under_tension(lattice, omega):
    fl = analytic.failure(lattice, omega)
    r_min, r0, r_m = admissible(lattice, omega)
    assert fl.contact_length[0] == 0.0 and fl.force[0] > 0 and r_m > r0 > r_min
    just_before = analytic.states_at_spacing(lattice, omega, r_m - 1e-9 * (r_m - r0))
    assert 0 < just_before.contact_length[0] < 1e-6
    assert abs(just_before.force[0] - fl.force[0]) <= 1e-6 * fl.force[0]
