"""The analytic unit cell (seed paper Sec. III, Eqs. 20-43) against an independent reference.

Every expected value comes from ``tests/reference.py`` (mpmath quadrature of the paper's own
integrals in its parametrisation by C, derivatives by mp.diff) or from a closed form derived by
hand (docstrings of ``reference.equilibrium_closed_form`` and
``reference.equilibrium_moduli_closed_form``).  Nothing printed by the production code is used
as an expected value.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
from mpmath import mp

from virtlab import analytic, measure
from virtlab.errors import SolverError
from virtlab.lattice import get_lattice
from virtlab.scene import Scene
from virtlab.solvers import AnalyticSolver

try:  # tests/ may or may not be a package
    from . import reference as ref
except ImportError:  # pragma: no cover
    import reference as ref

LATTICES = ("chain", "square", "hexagonal")
OMEGAS = (1.001, 4.0, 100.0)  # nearly non-adhesive, E0 = 0 exactly, strongly adhesive
RTOL = 1e-10

# largest relative error seen per quantity (printed at the end of the module with -s)
MAX_ERR: dict[str, float] = {}


@pytest.fixture(scope="module", autouse=True)
def _report_errors():
    yield
    if MAX_ERR:
        print("\nlargest relative errors vs reference:")
        for name in sorted(MAX_ERR):
            print(f"  {name:24s} {MAX_ERR[name]:.2e}")


def check(name, actual, expected, atol=0.0, rtol=RTOL):
    """Assert |actual - expected| <= atol + rtol |expected| and record the relative error."""
    actual = np.atleast_1d(np.asarray(actual, dtype=float))
    expected = np.atleast_1d(np.asarray([float(v) for v in np.atleast_1d(expected)], dtype=float))
    err = np.abs(actual - expected)
    scale = np.maximum(np.abs(expected), atol / rtol if atol else 0.0)
    rel = np.where(scale > 0, err / np.where(scale > 0, scale, 1.0), err)
    MAX_ERR[name] = max(MAX_ERR.get(name, 0.0), float(rel.max()))
    bad = err > atol + rtol * np.abs(expected)
    assert not np.any(bad), (
        f"{name}: production {actual[bad]} vs reference {expected[bad]} "
        f"(abs err {err[bad]}, allowed {atol + rtol * np.abs(expected[bad])})"
    )


def n_of(lattice):
    return ref.NEIGHBOURS[lattice]


@functools.lru_cache(maxsize=None)
def r0(lattice, omega):
    with mp.workdps(ref.DPS):
        return ref.equilibrium_closed_form(lattice, omega)[1]


def scales(lattice, omega):
    """Absolute tolerance floors, for quantities that pass through zero (strain, B, F, E0 at omega = 4)."""
    R0 = float(r0(lattice, omega))
    return {
        "length": 1e-12 * R0,
        "energy": 1e-12 * (2 * math.pi * math.sqrt(omega) + math.pi * omega),
        "force": 1e-12 * n_of(lattice) * omega,
    }


def compare_state(prod, i, st, lattice, omega, tag):
    """Compare entry i of production AnalyticStates with a reference RefState."""
    sc = scales(lattice, omega)
    check(f"{tag}R", prod.spacing[i], st.R, sc["length"])
    check(f"{tag}E", prod.energy[i], st.E, sc["energy"])
    check(f"{tag}F", prod.force[i], st.F, sc["force"])
    check(f"{tag}B", prod.contact_length[i], st.B, sc["length"])
    check(f"{tag}H", prod.height[i], st.H, sc["length"])
    check(f"{tag}s0", prod.free_arc_length[i], st.s0, sc["length"])
    check(f"{tag}x0", prod.contact_point_x[i], st.x0, sc["length"])
    check(f"{tag}y0", prod.contact_point_y[i], st.y0, sc["length"])


# ---------------------------------------------------------------------------------------------
# reference states used by several tests (cached: the mpmath work is done once per module)
# ---------------------------------------------------------------------------------------------


@functools.lru_cache(maxsize=None)
def reference_cases(lattice, omega):
    """(label, RefState) at prescribed spacings covering the whole admissible range."""
    n = n_of(lattice)
    eq = ref.equilibrium(lattice, omega)
    fl = ref.failure(lattice, omega)
    with mp.workdps(ref.DPS):
        R0, Rm = eq.R, fl.R
        Rmin = ref.compressed_limit(lattice)
        k2 = 1 - mp.cos(mp.pi / n)
        targets = {
            "mid tension": R0 + (Rm - R0) / 2,
            "R_m - 1e-6 R0": Rm - mp.mpf("1e-6") * R0,
            "mid compression": R0 - (R0 - Rmin) / 2,
        }
    cases = [(label, ref.state_at_spacing(lattice, omega, mp.nstr(R, 40, strip_zeros=False)))
             for label, R in targets.items()]
    cases += [
        ("failure R_m", fl),
        ("chi = +1e-3", ref.state_at_C(lattice, omega, "1000")),
        ("chi = -1e-3", ref.state_at_C(lattice, omega, "-1000")),
    ]
    with mp.workdps(ref.DPS):
        for q in ("1e4", "1e6"):  # deep compression, C = cos(phi0) - (1 - cos phi0)/(q - 1)
            e = k2 / (mp.mpf(q) - 1)
            cases.append((f"compression q={q}", ref.compression_state(lattice, omega, mp.nstr(e, 40))))
    return cases


# ---------------------------------------------------------------------------------------------
# the reference itself
# ---------------------------------------------------------------------------------------------


def test_reference_is_converged_in_precision():
    """dps 30 and dps 40 agree to 1e-22 in the hardest cases (failure at omega = 100, deep compression)."""
    for lattice in ("hexagonal",):
        a, b = ref.failure(lattice, 100.0, 30), ref.failure(lattice, 100.0, 40)
        for name in ("R", "E", "F", "H", "s0", "x0", "y0"):
            x, y = getattr(a, name), getattr(b, name)
            assert abs(x - y) <= 1e-22 * abs(y), (lattice, name)
        assert abs(a.B) < 1e-25 and abs(b.B) < 1e-35
    a = ref.compression_state("square", 100.0, "1e-6", 30)
    b = ref.compression_state("square", 100.0, "1e-6", 40)
    for name in ("R", "E", "F", "H", "s0", "x0", "y0", "B"):
        x, y = getattr(a, name), getattr(b, name)
        assert abs(x - y) <= 1e-22 * abs(y), name


@pytest.mark.parametrize("lattice", LATTICES)
def test_reference_quadrature_agrees_with_paper_elliptic_forms(lattice):
    """mp.quad of Eq. 23/24/30 equals the paper's FN/SN closed forms (Eqs. 23, 27, 31) in tension."""
    for d in ("1e-6", "0.3", "5"):
        st = ref.tension_state(lattice, 4.0, d)
        with mp.workdps(ref.DPS):
            forms = ref.paper_elliptic_forms(st)
            for name, value in forms.items():
                assert abs(value - getattr(st, name)) <= 1e-24 * (1 + abs(value)), (d, name)


@pytest.mark.parametrize("lattice", LATTICES)
def test_reference_equilibrium_matches_hand_closed_forms(lattice):
    """chi -> 0: circles of radius 1/sqrt(omega); E0, R0 (Eq. 37), H0, B0; K and mu by hand."""
    for omega in OMEGAS:
        eq = ref.equilibrium(lattice, omega)
        with mp.workdps(ref.DPS):
            E0, R0, H0, B0 = ref.equilibrium_closed_form(lattice, omega)
            K, mu = ref.equilibrium_moduli_closed_form(lattice, omega)
            phi0 = mp.pi / n_of(lattice)
            assert abs(eq.E - E0) < 1e-26 * (1 + abs(E0))
            assert abs(eq.R - R0) < 1e-26 and abs(eq.H - H0) < 1e-26 and abs(eq.B - B0) < 1e-26
            assert abs(eq.s0 - phi0 / mp.sqrt(omega)) < 1e-26
            assert abs(eq.F) < 1e-18 * omega
            assert abs(eq.K / K - 1) < 1e-18
            assert abs(-eq.dHdR / mu - 1) < 1e-18


# ---------------------------------------------------------------------------------------------
# production vs reference: states
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("omega", OMEGAS)
@pytest.mark.parametrize("lattice", LATTICES)
def test_states_at_prescribed_spacing_match_reference(lattice, omega):
    """E, F, B, H, s0, x0, y0 at prescribed R, from deep compression to the last point before failure."""
    cases = reference_cases(lattice, omega)
    spacings = np.array([float(st.R) for _, st in cases])
    prod = analytic.states_at_spacing(lattice, omega, spacings)
    for i, (label, st) in enumerate(cases):
        compare_state(prod, i, st, lattice, omega, "")


@pytest.mark.parametrize("omega", OMEGAS)
@pytest.mark.parametrize("lattice", LATTICES)
def test_states_by_shape_parameter_match_reference(lattice, omega):
    """states(q) is the cell with C = (q cos phi0 - 1)/(q - 1) (q = (C - 1)/(C - cos phi0))."""
    q_m = analytic.failure_shape_parameter(lattice, omega)
    qs = (q_m * 1.5, (1 + q_m) / 2, 2.0, 1e5)
    prod = analytic.states(lattice, omega, np.array(qs))
    for i, q in enumerate(qs):
        compare_state(prod, i, ref.state_at_q(lattice, omega, q), lattice, omega, "q: ")


@pytest.mark.parametrize("lattice", LATTICES)
def test_force_is_the_derivative_of_energy_with_respect_to_spacing(lattice):
    """F (production) = dE/dR by mp.diff of the reference E(C), R(C); also K = dF/dR, dH/dR off equilibrium."""
    omega = 4.0
    q_m = analytic.failure_shape_parameter(lattice, omega)
    qs = (q_m * 1.01, 0.5, 1e3)
    prod = analytic.states(lattice, omega, np.array(qs))
    sc = scales(lattice, omega)
    for i, q in enumerate(qs):
        st = ref.state_at_q(lattice, omega, q, second=True)
        check("F = dE/dR", prod.force[i], st.F, sc["force"])
        check("K = d2E/dR2 (any state)", prod.stiffness[i], st.K)
        check("dH/dR (any state)", prod.height_slope[i], st.dHdR, 1e-12)


@pytest.mark.parametrize("lattice", LATTICES)
def test_line_tension_is_minus_the_energy_per_added_perimeter(lattice):
    """gamma = -dE/dL at fixed R, from the scaling E_l(R, w) = E_1(R/l, w l^2)/l (reference)."""
    omega = 4.0
    q_m = analytic.failure_shape_parameter(lattice, omega)
    qs = (q_m * 1.01, 0.5, 1.0, 3.0)
    prod = analytic.states(lattice, omega, np.array(qs))
    for i, q in enumerate(qs):
        gamma = ref.line_tension(ref.state_at_q(lattice, omega, q))
        check("line tension", prod.line_tension[i], gamma, 1e-12 * omega)


# ---------------------------------------------------------------------------------------------
# equilibrium moduli (Eqs. 32-34, 38-39, 42-43)
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("omega", OMEGAS)
@pytest.mark.parametrize("lattice", LATTICES)
def test_equilibrium_matches_reference_and_closed_forms(lattice, omega):
    """q = 1: E0 = 2 pi sqrt(w) - pi w, R0 (Eq. 37), F = 0, K (Eq. 32), dH/dR (Eq. 34)."""
    eq = ref.equilibrium(lattice, omega)
    prod = analytic.equilibrium(lattice, omega)
    assert len(prod) == 1 and prod.shape_parameter[0] == 1.0
    compare_state(prod, 0, eq, lattice, omega, "eq: ")
    E0 = 2 * math.pi * math.sqrt(omega) - math.pi * omega
    phi0 = math.pi / n_of(lattice)
    R0 = 2 / math.sqrt(omega) + 2 * (1 - 1 / math.sqrt(omega)) * phi0 / math.tan(phi0)
    check("eq: E0 closed form", prod.energy[0], E0, scales(lattice, omega)["energy"])
    check("eq: R0 closed form", prod.spacing[0], R0, 1e-15)
    assert abs(prod.force[0]) <= 1e-13 * omega
    check("K", prod.stiffness[0], eq.K)
    check("dH/dR at R0", prod.height_slope[0], eq.dHdR)
    with mp.workdps(ref.DPS):
        K, mu = ref.equilibrium_moduli_closed_form(lattice, omega)
    check("K closed form", prod.stiffness[0], K)
    check("mu closed form", -prod.height_slope[0], mu)


@pytest.mark.parametrize("omega", OMEGAS)
def test_chain_youngs_modulus_and_poisson_ratio(omega):
    """Y = K R0/H0 (Eq. 33); mu = -dH/dR = 2/pi for every omega (Eq. 34; the paper prints 0.6369)."""
    eq = ref.equilibrium("chain", omega)
    summary = _summary("chain", omega)
    check("Y (chain)", summary.youngs_modulus, eq.K * eq.R / eq.H)
    check("mu (chain)", summary.poisson_ratio, -eq.dHdR)
    check("mu = 2/pi (chain)", summary.poisson_ratio, 2 / math.pi)
    assert abs(summary.poisson_ratio - 0.6369) > 2e-4  # the paper's value is off in the 4th digit
    # hand closed forms: K = 4 w^1.5/pi, R0 = 2/sqrt(w), H0 = 2/sqrt(w) + pi (1 - 1/sqrt(w))
    rw = math.sqrt(omega)
    check("Y closed form (chain)", summary.youngs_modulus,
          4 * omega**1.5 / math.pi * (2 / rw) / (2 / rw + math.pi * (1 - 1 / rw)))


@pytest.mark.parametrize("omega", OMEGAS)
@pytest.mark.parametrize("lattice", ("square", "hexagonal"))
def test_bulk_modulus(lattice, omega):
    """K_A = K/4 (square, Eqs. 38-39), sqrt(3) K/6 (hexagonal, Eqs. 42-43)."""
    eq = ref.equilibrium(lattice, omega)
    factor = 0.25 if lattice == "square" else math.sqrt(3) / 6
    check("K_A", _summary(lattice, omega).bulk_modulus, factor * eq.K)
    check("K_A (measure.bulk_modulus)",
          measure.bulk_modulus(get_lattice(lattice), float(analytic.equilibrium(lattice, omega).stiffness[0])),
          factor * eq.K)


# ---------------------------------------------------------------------------------------------
# failure (B = 0): strain, area strain, pull-off force, failure pressure (Figs. 4c-d, 5c-d)
# ---------------------------------------------------------------------------------------------


@functools.lru_cache(maxsize=None)
def _summary(lattice, omega):
    solver, scene = AnalyticSolver(), Scene(lattice, omega)
    return measure.summarize(get_lattice(lattice), omega, solver.reference(scene), solver.failure(scene))


@pytest.mark.parametrize("omega", OMEGAS)
@pytest.mark.parametrize("lattice", LATTICES)
def test_failure_point_matches_reference(lattice, omega):
    """B = 0 (mp.findroot in C): R_m, xi_m, sigma_m, pull-off force, failure pressure (Eqs. 40-41)."""
    fl, eq = ref.failure(lattice, omega), ref.equilibrium(lattice, omega)
    prod = analytic.failure(lattice, omega)
    compare_state(prod, 0, fl, lattice, omega, "failure: ")
    assert prod.contact_length[0] == 0.0
    q_m = analytic.failure_shape_parameter(lattice, omega)
    check("failure q_m", q_m, fl.q, 1e-300)
    with mp.workdps(ref.DPS):
        xi_m = (fl.R - eq.R) / eq.R
        sigma_m = fl.R**2 / eq.R**2 - 1
        factor = {"chain": None, "square": mp.mpf(1) / 2, "hexagonal": mp.sqrt(3) / 3}[lattice]
        p_m = None if factor is None else factor * fl.F / eq.R
    s = _summary(lattice, omega)
    # xi_m ~ 1e-5 at omega = 1.001: an absolute floor 1e-12 on the strain (i.e. 1e-12 R0 on R)
    check("xi_m", s.failure_strain, xi_m, 1e-12)
    check("sigma_m", s.failure_area_strain, sigma_m, 1e-12)
    if lattice == "chain":
        check("pull-off force", s.failure_force, fl.F)
        assert s.failure_pressure is None
    else:
        check("failure pressure", s.failure_pressure, p_m)
        check("failure pressure (measure.pressure)",
              measure.pressure(get_lattice(lattice), prod.force, float(analytic.equilibrium(lattice, omega).spacing[0])),
              p_m)


@pytest.mark.parametrize("lattice", LATTICES)
def test_last_states_before_failure(lattice):
    """Within 1e-12 (relative) of R_m at omega = 100, and exactly at R_m (1e-6: reference_cases)."""
    omega = 100.0
    fl = ref.failure(lattice, omega)
    with mp.workdps(ref.DPS):
        targets = [fl.R * (1 - mp.mpf("1e-12"))]
    sts = [ref.state_at_spacing(lattice, omega, mp.nstr(R, 40)) for R in targets]
    prod = analytic.states_at_spacing(lattice, omega, [float(st.R) for st in sts] + [float(fl.R)])
    for i, st in enumerate(sts + [fl]):
        compare_state(prod, i, st, lattice, omega, "near failure: ")
        assert prod.contact_length[i] >= -1e-14  # rounding residue at R_m (failure() clamps it to 0)


# ---------------------------------------------------------------------------------------------
# outline
# ---------------------------------------------------------------------------------------------


def _perimeter(P):
    return float(np.sum(np.hypot(*np.diff(P, axis=0).T)))


def _area(P):
    x, y = P[:, 0], P[:, 1]
    return 0.5 * float(np.sum(x[:-1] * y[1:] - x[1:] * y[:-1]))


def _menger_curvature(P):
    """Curvature of the circle through each three consecutive points of a closed polyline."""
    P = np.vstack([P, P[1:2]])
    a, b, c = P[:-2], P[1:-1], P[2:]
    ab, bc, ca = b - a, c - b, a - c
    cross = ab[:, 0] * bc[:, 1] - ab[:, 1] * bc[:, 0]
    return 2 * cross / (np.hypot(*ab.T) * np.hypot(*bc.T) * np.hypot(*ca.T))


@pytest.mark.parametrize("omega", OMEGAS)
@pytest.mark.parametrize("lattice", LATTICES)
def test_outline_is_closed_with_perimeter_two_pi_and_reference_area(lattice, omega):
    q_m = analytic.failure_shape_parameter(lattice, omega)
    for q in (q_m, 1.0, 1e4):
        coarse = analytic.outline(lattice, omega, q)
        assert coarse.ndim == 2 and coarse.shape[1] == 2
        np.testing.assert_array_equal(coarse[0], coarse[-1])
        # default sampling (64 points per half arc): chords short of the arcs by < 1e-4
        assert 0 < 1 - _perimeter(coarse) / (2 * math.pi) < 1e-4
        dense = analytic.outline(lattice, omega, q, points_per_arc=4000)
        np.testing.assert_array_equal(dense[0], dense[-1])
        assert abs(_perimeter(dense) / (2 * math.pi) - 1) < 1e-7
        area = float(ref.area(lattice, omega, q))
        assert abs(abs(_area(dense)) / area - 1) < 1e-7, (q, _area(dense), area)


@pytest.mark.parametrize("lattice", LATTICES)
def test_outline_touches_contacts_at_half_spacing_and_arcs_at_half_height(lattice):
    """Support function of the outline: R/2 along the lattice vectors, H/2 between them (Eqs. 28-29)."""
    omega = 4.0
    n = n_of(lattice)
    for q in (0.5, 1.0, 3.0):
        st = ref.state_at_q(lattice, omega, q)
        P = analytic.outline(lattice, omega, q, points_per_arc=400)
        for j in range(n):
            a = 2 * j * math.pi / n
            b = a + math.pi / n
            assert abs(np.max(P @ [math.cos(a), math.sin(a)]) - float(st.R) / 2) < 1e-12
            assert abs(np.max(P @ [math.cos(b), math.sin(b)]) - float(st.H) / 2) < 1e-12


@pytest.mark.parametrize("omega", OMEGAS)
@pytest.mark.parametrize("lattice", LATTICES)
def test_free_arcs_are_circles_at_equilibrium(lattice, omega):
    """At q = 1 every triple of outline points on a free arc has curvature sqrt(omega); only the
    (at most) 3 triples around each of the n straight contacts differ, with smaller curvature."""
    P = analytic.outline(lattice, omega, 1.0)[:-1]
    kappa = np.abs(_menger_curvature(P))
    on_arc = np.abs(kappa / math.sqrt(omega) - 1) < 1e-6
    assert np.count_nonzero(~on_arc) <= 3 * n_of(lattice)
    assert np.count_nonzero(on_arc) >= len(P) - 3 * n_of(lattice)
    assert np.all(kappa[~on_arc] < math.sqrt(omega))


# ---------------------------------------------------------------------------------------------
# limits and errors
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("lattice", LATTICES)
def test_compressed_limit_is_the_polygon_of_contacts(lattice):
    """q -> inf: R -> 2 phi0 cot phi0 (0 chain, pi/2 square, pi/sqrt 3 hexagon), the reference's limit."""
    with mp.workdps(ref.DPS):
        expected = ref.compressed_limit(lattice)
    assert abs(analytic.compressed_limit(lattice) - float(expected)) < 1e-15
    assert abs(AnalyticSolver().compressed_limit(Scene(lattice, 4.0)) - float(expected)) < 1e-15
    with mp.workdps(ref.DPS):  # e = cos(phi0) - C -> 0: R -> R_min (no derivatives needed)
        R = ref._geometry("e", n_of(lattice), 4.0, mp.mpf("1e-12"))[1]
        assert 0 < R - expected < 1e-5


@pytest.mark.parametrize("lattice", LATTICES)
def test_spacings_outside_the_admissible_range_raise_solver_error(lattice):
    omega = 4.0
    fl = ref.failure(lattice, omega)
    r_min = float(ref.compressed_limit(lattice)) if lattice != "chain" else 0.0
    for bad in (float(fl.R) * (1 + 1e-9), float(fl.R) + 1.0, r_min, r_min - 0.1, float("nan")):
        with pytest.raises(SolverError):
            analytic.states_at_spacing(lattice, omega, [float(fl.R) * 0.999, bad])
    with pytest.raises(SolverError):
        AnalyticSolver().relax(Scene(lattice, omega), [float(fl.R) * 1.001])


@pytest.mark.parametrize("omega", (1.0, 0.999, 0.5, 0.0, -2.0, float("nan"), float("inf")))
def test_adhesion_at_most_one_raises_value_error(omega):
    """omega <= 1: circles of radius 1/sqrt(omega) do not fit in the perimeter (after Eq. 37)."""
    for call in (
        lambda: analytic.equilibrium("square", omega),
        lambda: analytic.failure("chain", omega),
        lambda: analytic.failure_shape_parameter("hexagonal", omega),
        lambda: analytic.states("chain", omega, 1.0),
        lambda: analytic.states_at_spacing("chain", omega, 1.9),
        lambda: analytic.outline("square", omega, 1.0),
    ):
        with pytest.raises(ValueError):
            call()
