"""Independent high-precision reference for the analytic unit cell (seed paper Sec. II.B, III).

Written from the paper's own equations with mpmath, in the paper's parametrisation by the
integral constant ``C`` of the free arc (kappa = 1, perimeter 2 pi, phi0 = pi/n):

* free arc, first integral (Eq. 21)         ``phidot^2 = 2 lambda (C - cos phi)``
* contact condition (Eqs. 19, 25)           ``lambda = omega / (2 (C - cos phi0))``
  so that ``phidot^2 = omega g(phi)`` with ``g = (C - cos phi)/(C - cos phi0)``, ``g(phi0) = 1``
* arc integrals (Eq. 23, length Eq. 24)      ``s0, x0, y0 = int_0^phi0 (1, cos phi, sin phi) dphi / phidot``
* contact length (Eq. 24, L = 2 pi)          ``B = 2 (phi0 - s0)``
* spacing, height (Eqs. 28, 29)              ``R = 2 x0 / sin phi0 + B cot phi0``,
                                             ``H = 2 x0 cot phi0 + B / sin phi0 + 2 y0``
* energy per cell (Eq. 30)                   ``E = (2 pi / phi0) (int_0^phi0 phidot/2 dphi - omega B / 4)``

Everything is a direct ``mpmath.quad`` over ``phi``; no elliptic or Carlson forms are used
(they appear only in :func:`paper_elliptic_forms`, as a check of the paper's Eqs. 23 and 27).
The quadrature interval is split geometrically where the integrand varies on a small scale
(near ``phi = 0`` close to failure, near ``phi = phi0`` in deep compression), which keeps
20+ correct digits at ``mp.dps = 30`` (checked against ``dps = 40`` in the tests).

To avoid cancellation, ``C`` is carried by one of three equivalent offsets (exact rewritings
of ``g``, not a re-parametrisation of the physics):

* tension,     ``C = 1 + d``   (d > 0):  ``g = (d + 2 sin^2(phi/2)) / (d + 2 sin^2(phi0/2))``
* compression, ``C = cos phi0 - e`` (e > 0): ``g = (e + cos phi - cos phi0) / e``
* equilibrium neighbourhood, ``chi = 1/C`` (Eq. 31): ``g = (1 - chi cos phi) / (1 - chi cos phi0)``

Derivatives (force Eq. 35, stiffness Eq. 32, Poisson ratio Eq. 34) are taken numerically with
``mpmath.diff`` of the quadrature results with respect to that offset (the ratio ``dE/dR`` is
parametrisation-independent); at the equilibrium, ``chi -> 0`` (C infinite), they are taken in
``chi`` at ``chi = 0``, where E, R, H are analytic.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import mpmath
from mpmath import mp

DPS = 30
NEIGHBOURS = {"chain": 2, "square": 4, "hexagonal": 6}


def _n(lattice) -> int:
    return NEIGHBOURS[lattice] if isinstance(lattice, str) else int(lattice)


def _phi0(n: int):
    return mp.pi / n


# ---------------------------------------------------------------------------------------------
# g(phi) = phidot^2 / omega on a free arc, for each way of carrying C; and quadrature splits
# ---------------------------------------------------------------------------------------------


def _ratio(kind: str, n: int, p):
    """Return (g, points) with g(phi) = (C - cos phi)/(C - cos phi0) and a quadrature split."""
    phi0 = _phi0(n)
    if kind == "d":  # tension C = 1 + d
        den = p + 2 * mp.sin(phi0 / 2) ** 2

        def g(phi):
            return (p + 2 * mp.sin(phi / 2) ** 2) / den

        # the integrand ~ 1/sqrt(d + phi^2/2): a scale sqrt(d) near phi = 0
        points = [mp.zero]
        a = mp.sqrt(p)
        while a < phi0 / 4:
            points.append(a)
            a *= 8
        points.append(phi0)
        return g, points
    if kind == "e":  # compression C = cos phi0 - e

        def g(phi):
            return (p + 2 * mp.sin((phi0 + phi) / 2) * mp.sin((phi0 - phi) / 2)) / p

        # phidot^2 rises from omega at phi0 over a scale e / sin(phi0)
        b = p / mp.sin(phi0)
        points = [phi0]
        while b < phi0 / 4:
            points.append(phi0 - b)
            b *= 8
        points.append(mp.zero)
        return g, points[::-1]
    if kind == "chi":  # chi = 1/C

        def g(phi):
            return (1 - p * mp.cos(phi)) / (1 - p * mp.cos(phi0))

        return g, [mp.zero, phi0 / 2, phi0]
    raise ValueError(kind)


def _C(kind: str, n: int, p):
    if kind == "d":
        return 1 + p
    if kind == "e":
        return mp.cos(_phi0(n)) - p
    return mp.inf if p == 0 else 1 / p


_INTEGRAL_CACHE: dict = {}


def _integrals(kind: str, n: int, omega, p):
    """(s0, x0, y0, J) with J = int_0^phi0 phidot/2 dphi, at the current precision (cached)."""
    key = (kind, n, mp.mpf(omega)._mpf_, mp.prec, mp.mpf(p)._mpf_)
    hit = _INTEGRAL_CACHE.get(key)
    if hit is not None:
        return hit
    omega = mp.mpf(omega)
    g, points = _ratio(kind, n, mp.mpf(p))
    rw = mp.sqrt(omega)

    memo = {}  # the four quadratures visit the same nodes: evaluate phidot, cos, sin once

    def at(phi):
        key = phi._mpf_
        hit = memo.get(key)
        if hit is None:
            rate = rw * mp.sqrt(g(phi))
            hit = memo[key] = (rate, mp.cos(phi), mp.sin(phi))
        return hit

    s0 = mp.quad(lambda phi: 1 / at(phi)[0], points)
    x0 = mp.quad(lambda phi: at(phi)[1] / at(phi)[0], points)
    y0 = mp.quad(lambda phi: at(phi)[2] / at(phi)[0], points)
    J = mp.quad(lambda phi: at(phi)[0] / 2, points)
    out = (s0, x0, y0, J)
    if len(_INTEGRAL_CACHE) > 20000:
        _INTEGRAL_CACHE.clear()
    _INTEGRAL_CACHE[key] = out
    return out


def _geometry(kind: str, n: int, omega, p):
    """(B, R, H, E, s0, x0, y0) from Eqs. 23-30."""
    s0, x0, y0, J = _integrals(kind, n, omega, p)
    phi0 = _phi0(n)
    B = 2 * (phi0 - s0)
    R = 2 * x0 / mp.sin(phi0) + B * mp.cot(phi0)
    H = 2 * x0 * mp.cot(phi0) + B / mp.sin(phi0) + 2 * y0
    E = (2 * mp.pi / phi0) * (J - mp.mpf(omega) * B / 4)
    return B, R, H, E, s0, x0, y0


# ---------------------------------------------------------------------------------------------
# A state and its derivatives
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RefState:
    """One relaxed unit cell; all fields mpf at the reference precision."""

    lattice_n: int
    omega: object
    kind: str  # "d", "e" or "chi"
    param: object  # the offset d, e or chi
    C: object
    s0: object
    x0: object
    y0: object
    B: object
    R: object
    H: object
    E: object
    F: object  # dE/dR
    K: object  # d^2E/dR^2
    dHdR: object
    lam: object  # lambda of Eq. 25
    q: object  # (C - 1)/(C - cos phi0), the production code's label of the same state

    def as_floats(self) -> dict:
        return {k: float(v) for k, v in self.__dict__.items() if isinstance(v, mpmath.mpf)}


DIFF_DPS = 20  # base precision of mp.diff (it works internally at (n+1) times that, plus guard)


def _derivatives(kind, n, omega, p, second: bool):
    """(E', R', H', E'', R'') by mpmath.diff, with respect to u = log(offset) for the tension
    and compression offsets (an O(1) variable for mp.diff's absolute step) and to chi itself
    at the equilibrium.  Only parametrisation-invariant combinations are used downstream.

    mp.diff evaluates the quadratures at (n + 1) x (DIFF_DPS + guard) digits, so the derivatives
    are good to ~DIFF_DPS digits; E'' and R'' are only computed if ``second``."""
    if kind == "chi":  # (t keeps the caller's precision: mp.diff steps around it exactly)
        t, to_p = mp.mpf(p), (lambda t: t)
    else:
        t, to_p = mp.log(p), mp.exp
    with mp.workdps(DIFF_DPS):

        def fE(t):
            return _geometry(kind, n, omega, to_p(t))[3]

        def fR(t):
            return _geometry(kind, n, omega, to_p(t))[1]

        def fH(t):
            return _geometry(kind, n, omega, to_p(t))[2]

        E1 = mp.diff(fE, t, 1)
        R1 = mp.diff(fR, t, 1)
        H1 = mp.diff(fH, t, 1)
        if second:
            E2 = mp.diff(fE, t, 2)
            R2 = mp.diff(fR, t, 2)
        else:
            E2 = R2 = mp.nan
    return E1, R1, H1, E2, R2


def _make_state(kind: str, n: int, omega, p, second: bool = False) -> RefState:
    """All fields of a state; K (d^2E/dR^2) only if ``second`` (it costs 3 evaluations at
    ~80 digits), else NaN."""
    p = mp.mpf(p)
    B, R, H, E, s0, x0, y0 = _geometry(kind, n, omega, p)
    phi0 = _phi0(n)
    om = mp.mpf(omega)
    E1, R1, H1, E2, R2 = _derivatives(kind, n, omega, p, second)
    K = (E2 * R1 - E1 * R2) / R1**3 if second else mp.nan
    if kind == "chi":
        lam = om * p / (2 * (1 - p * mp.cos(phi0)))
        q = (1 - p) / (1 - p * mp.cos(phi0))
    else:
        C = _C(kind, n, p)
        lam = om / (2 * (C - mp.cos(phi0)))
        q = (C - 1) / (C - mp.cos(phi0))
    return RefState(
        lattice_n=n, omega=om, kind=kind, param=p, C=_C(kind, n, p),
        s0=s0, x0=x0, y0=y0, B=B, R=R, H=H, E=E,
        F=E1 / R1, K=K, dHdR=H1 / R1, lam=lam, q=q,
    )


def _dispatch_C(n: int, C):
    C = mp.mpf(C)
    if C > 1:
        return "d", C - 1
    if C < mp.cos(_phi0(n)):
        return "e", mp.cos(_phi0(n)) - C
    raise ValueError(f"no free arc for cos(phi0) <= C <= 1 (C = {C})")


@functools.lru_cache(maxsize=None)
def state_at_C(lattice, omega, C: str, dps: int = DPS, second: bool = False) -> RefState:
    """State with integral constant C (given as a string, so that no digits are lost)."""
    with mp.workdps(dps):
        n = _n(lattice)
        kind, p = _dispatch_C(n, C)
        return _make_state(kind, n, omega, p, second)


@functools.lru_cache(maxsize=None)
def tension_state(lattice, omega, d: str, dps: int = DPS, second: bool = False) -> RefState:
    """State with C = 1 + d (d > 0, string)."""
    with mp.workdps(dps):
        return _make_state("d", _n(lattice), omega, mp.mpf(d), second)


@functools.lru_cache(maxsize=None)
def compression_state(lattice, omega, e: str, dps: int = DPS, second: bool = False) -> RefState:
    """State with C = cos(phi0) - e (e > 0, string)."""
    with mp.workdps(dps):
        return _make_state("e", _n(lattice), omega, mp.mpf(e), second)


@functools.lru_cache(maxsize=None)
def state_at_q(lattice, omega, q: float, dps: int = DPS, second: bool = False) -> RefState:
    """State labelled by the production code's q = (C - 1)/(C - cos phi0), i.e.
    C = (q cos phi0 - 1)/(q - 1); exact offsets d = (1 - cos phi0) q/(1 - q), e = (1 - cos phi0)/(q - 1)."""
    with mp.workdps(dps):
        n = _n(lattice)
        q = mp.mpf(q)
        k2 = 1 - mp.cos(_phi0(n))
        if q == 1:
            return _make_state("chi", n, omega, 0, second)
        if q < 1:
            return _make_state("d", n, omega, k2 * q / (1 - q), second)
        return _make_state("e", n, omega, k2 / (q - 1), second)


@functools.lru_cache(maxsize=None)
def equilibrium(lattice, omega, dps: int = DPS) -> RefState:
    """chi = 1/C = 0: circular free arcs; K (Eq. 32) and dH/dR (Eq. 34) by mp.diff in chi at 0."""
    with mp.workdps(dps):
        return _make_state("chi", _n(lattice), omega, 0, second=True)


# ---------------------------------------------------------------------------------------------
# Failure (B = 0) and prescribed spacing
# ---------------------------------------------------------------------------------------------


def _solve_bracketed(f, lo, hi):
    """Root of f in [lo, hi] (f changes sign) by mpmath.findroot: Anderson-Bjorck at 15 digits
    (cheap quadratures), then secant polishing at the working precision (3-4 evaluations)."""
    with mp.workdps(15):
        u1 = mp.findroot(f, (mp.mpf(lo), mp.mpf(hi)), solver="anderson", maxsteps=100)
    return mp.findroot(f, (u1, u1 + mp.mpf("1e-9")), solver="secant", tol=mp.eps * 64, maxsteps=50)


@functools.lru_cache(maxsize=None)
def failure(lattice, omega, dps: int = DPS) -> RefState:
    """Tension state with B = 0 (Eq. 27 set to zero), found in u = log(C - 1)."""
    with mp.workdps(dps):
        n = _n(lattice)

        def B_of(u):
            return _geometry("d", n, omega, mp.exp(u))[0]

        # B decreases monotonically from B0 > 0 (u -> inf) to -inf (u -> -inf): bracket in steps of 4
        lo = hi = mp.mpf(0)
        with mp.workdps(15):  # bracketing needs only the sign
            if B_of(lo) > 0:
                while B_of(lo) > 0:
                    hi, lo = lo, lo - 4
                    if lo < -400:
                        raise RuntimeError("no failure point found")
            else:
                while B_of(hi) <= 0:
                    lo, hi = hi, hi + 4
        u = _solve_bracketed(B_of, lo, hi)
        return _make_state("d", n, omega, mp.exp(u))


@functools.lru_cache(maxsize=None)
def state_at_spacing(lattice, omega, R_target: str, dps: int = DPS) -> RefState:
    """Solve R(C) = R_target (string) with mp.findroot; tension branch if R > R0, else compression."""
    with mp.workdps(dps):
        n = _n(lattice)
        Rt = mp.mpf(R_target)
        R0 = equilibrium_closed_form(n, omega)[1]
        if Rt > R0:
            kind = "d"  # R grows as d = C - 1 decreases
            fl = failure(lattice, omega, dps)
            if Rt > fl.R:
                raise ValueError("beyond failure")
            lo = mp.log(fl.param) - mp.mpf("0.01")  # just past failure (B < 0, R > R_m): resid > 0
        elif Rt < R0:
            kind = "e"  # R grows with e = cos(phi0) - C towards R0
            lo = mp.mpf(0)
        else:
            return equilibrium(lattice, omega, dps)

        def resid(u):
            return _geometry(kind, n, omega, mp.exp(u))[1] - Rt

        if kind == "d" and resid(lo) == 0:
            return fl
        with mp.workdps(15):  # bracketing (signs only; a sign error within 1e-15 of the root is harmless)
            if kind == "d":
                # resid(lo) >= 0; walk up until resid < 0
                hi = lo + 2
                while resid(hi) >= 0:
                    lo, hi = hi, hi + 4
            else:
                # resid -> R_min - Rt < 0 as e -> 0, -> R0 - Rt > 0 as e -> inf
                lo, hi = mp.mpf(0), mp.mpf(0)
                while resid(lo) >= 0:
                    lo -= 4
                while resid(hi) <= 0:
                    hi += 4
        u = _solve_bracketed(resid, lo, hi)
        return _make_state(kind, n, omega, mp.exp(u))


# ---------------------------------------------------------------------------------------------
# Closed forms, derived by hand from the equations above
# ---------------------------------------------------------------------------------------------


def equilibrium_closed_form(lattice, omega):
    """(E0, R0, H0, B0) for circular arcs of radius r0 = 1/sqrt(omega) (paper after Eq. 31, Eq. 37).

    s0 = phi0 r0, x0 = r0 sin phi0, y0 = r0 (1 - cos phi0), J = phi0 sqrt(omega)/2 give
    E0 = 2 pi sqrt(omega) - pi omega, B0 = 2 phi0 (1 - r0),
    R0 = 2 r0 + 2 (1 - r0) phi0 cot phi0, H0 = 2 r0 + 2 (1 - r0) phi0 / sin phi0.
    """
    n = _n(lattice)
    om = mp.mpf(omega)
    phi0 = _phi0(n)
    r0 = 1 / mp.sqrt(om)
    E0 = 2 * mp.pi * mp.sqrt(om) - mp.pi * om
    R0 = 2 * r0 + 2 * (1 - r0) * phi0 * mp.cot(phi0)
    H0 = 2 * r0 + 2 * (1 - r0) * phi0 / mp.sin(phi0)
    B0 = 2 * phi0 * (1 - r0)
    return E0, R0, H0, B0


def equilibrium_moduli_closed_form(lattice, omega):
    """(K, mu) at the equilibrium from a hand expansion of the integrals in chi = 1/C.

    With a = cos(phi), c0 = cos(phi0), s = sin(phi0), g = (1 - chi a)/(1 - chi c0) gives
    g^(-1/2) = 1 + chi (a - c0)/2 + O(chi^2) and, to second order, the chi^2 coefficient of
    E = 2n (J - omega (phi0 - s0)/2) is (n sqrt(omega)/4) I2 (the O(chi) term cancels: Eq. 31),
    with I2 = int_0^phi0 (a - c0)^2 = phi0/2 - 3 s c0/2 + c0^2 phi0.  Then
    R' = I2/(sqrt(omega) s) and
    H' = [c0 int a (a - c0) - int (a - c0)]/(sqrt(omega) s) + int sin(phi) (a - c0)/sqrt(omega), so

        K = E''/R'^2 = n omega^(3/2) s^2 / (2 I2)            (Eq. 32; chain: 4 omega^(3/2)/pi)
        mu = -H'/R' = [(s - c0 phi0) - c0 (phi0/2 - s c0/2) - s (s^2/2 - c0 + c0^2)] / I2
                                                             (Eq. 34; chain: 2/pi)
    """
    n = _n(lattice)
    om = mp.mpf(omega)
    phi0 = _phi0(n)
    s, c0 = mp.sin(phi0), mp.cos(phi0)
    if n == 2:
        c0 = mp.zero
    I2 = phi0 / 2 - 3 * s * c0 / 2 + c0**2 * phi0
    K = n * om**1.5 * s**2 / (2 * I2)
    mu = ((s - c0 * phi0) - c0 * (phi0 / 2 - s * c0 / 2) - s * (s**2 / 2 - c0 + c0**2)) / I2
    return K, mu


def compressed_limit(lattice):
    """q -> inf (e -> 0): s0 -> 0, so B = 2 phi0 and x0 -> 0: R_min = 2 phi0 cot phi0 (Eq. 28)."""
    phi0 = _phi0(_n(lattice))
    return 2 * phi0 * mp.cot(phi0)


def paper_elliptic_forms(st: RefState):
    """The paper's own closed forms of Eqs. 23 (y0, x0) and 27 (B) with FN, SN = mpmath
    ellipf, ellipe of parameter m = 2/(1 - C) at amplitude phi0/2 (tension branch, C > 1)."""
    n = st.lattice_n
    phi0 = _phi0(n)
    C, lam, om = st.C, st.lam, st.omega
    m = 2 / (1 - C)
    FN = mp.ellipf(phi0 / 2, m)
    SN = mp.ellipe(phi0 / 2, m)
    x0 = mp.sqrt(2 / (lam * (C - 1))) * (C * FN - (C - 1) * SN)
    y0 = mp.sqrt(2 / lam) * (mp.sqrt(C - mp.cos(phi0)) - mp.sqrt(C - 1))
    B = 2 * phi0 - 4 * mp.sqrt((C - mp.cos(phi0)) / (om * (C - 1))) * FN
    E = (2 * mp.pi / phi0) * mp.sqrt(om * (C - 1) / (C - mp.cos(phi0))) * SN - mp.pi * om \
        + (2 * mp.pi / phi0) * mp.sqrt(om * (C - mp.cos(phi0)) / (C - 1)) * FN
    return {"x0": x0, "y0": y0, "B": B, "E": E}


# ---------------------------------------------------------------------------------------------
# Enclosed area of the cell
# ---------------------------------------------------------------------------------------------


@functools.lru_cache(maxsize=None)
def area(lattice, omega, q: float, dps: int = DPS):
    """Area enclosed by the cell, by Green's theorem over the 2n basic units of Fig. 3.

    With the arc midpoint at the origin and the cell centre at (0, H/2), a basic unit (half
    free arc + half contact) bounds with the two radii a wedge of area
    ``x0 y0 / 2 + H x0 / 4 - int_0^phi0 y(phi) cos(phi)/phidot dphi + B R / 8``
    (integration by parts of x dy; the half contact is the triangle B/2 x R/2 / 2), where
    ``y(phi) = int_0^phi sin/phidot = 2 (1 - cos phi)/(phidot(phi) + phidot(0))`` from Eq. 21.
    """
    st = state_at_q(lattice, omega, q, dps)
    with mp.workdps(dps):
        n = st.lattice_n
        g, points = _ratio(st.kind, n, st.param)
        rw = mp.sqrt(st.omega)
        rate0 = rw * mp.sqrt(g(mp.zero))

        def integrand(phi):
            rate = rw * mp.sqrt(g(phi))
            return 2 * (1 - mp.cos(phi)) / (rate + rate0) * mp.cos(phi) / rate

        I = mp.quad(integrand, points)
        wedge = st.x0 * st.y0 / 2 + st.H * st.x0 / 4 - I + st.B * st.R / 8
        return 2 * n * wedge


# ---------------------------------------------------------------------------------------------
# Line tension from the scaling of the energy with the perimeter
# ---------------------------------------------------------------------------------------------


@functools.lru_cache(maxsize=None)
def line_tension(st: RefState, dps: int = DPS):
    """gamma = -dE/dL at fixed spacing (multiplier of the length constraint, Omega = E + gamma L).

    A cell of perimeter 2 pi l is l times a cell of perimeter 2 pi at adhesion omega l^2
    (bending ~ 1/l, adhesion ~ l), so E_l(R; omega) = E_1(R/l; omega l^2)/l and
    gamma = -(1/2pi) dE_l/dl at l = 1 = (E + R F - 2 omega dE/domega|_R) / (2 pi),
    with dE/domega|_R = E_omega - F R_omega (partials at fixed C), by mp.diff in omega.
    """
    with mp.workdps(dps):
        kind, n, p, om = st.kind, st.lattice_n, st.param, st.omega
        with mp.workdps(DIFF_DPS):
            E_w = mp.diff(lambda w: _geometry(kind, n, w, p)[3], om)
            R_w = mp.diff(lambda w: _geometry(kind, n, w, p)[1], om)
        dE_dw_at_R = E_w - st.F * R_w
        return (st.E + st.R * st.F - 2 * om * dE_dw_at_R) / (2 * mp.pi)
