"""The exact unit cell of a periodic lattice with straight contacts and no area constraint.

Seed paper Sec. III (Eqs. 20-43), re-parametrised by ``q`` (see ``_integrals``): each cell is
``2n`` copies of the basic unit of Fig. 3, a half free arc ``S1`` (an elastica from its midpoint,
tangent angle 0, to the contact point, tangent angle ``phi0 = pi/n``) and a half contact ``S3``
(straight, length ``B/2``).  All lengths in units of the cell perimeter / 2 pi, energies in kappa.

Closed forms derived here from the paper's equations (``docs/analytic_cell.md``):

* contact length    ``B = 2 (phi0 - s0)``                           (Eq. 24 with the length constraint)
* spacing           ``R = 2 x0 / sin phi0 + B cot phi0``            (Eq. 28)
* height            ``H = 2 x0 cot phi0 + B / sin phi0 + 2 y0``     (Eq. 29)
* energy            ``E = 2n [sqrt(w) k J - w (phi0 - s0)/2]``, ``J = q I0 + (1-q) I2``  (Eq. 30)
* force             ``F = dE/dR = (n w / 2) (1 - q) cot(phi0/2)``  (exact; ``= n lambda sin phi0``)
* tangent stiffness ``dF/dR = n w^{3/2} cos^2(phi0/2) / (4 k^3 M)``
* line tension      ``gamma = w q / 2 + lambda``, ``lambda = w (1 - q) / (4 k^2)``  (Eqs. 16, 25)

with ``w = omega`` and ``k = sin(phi0/2)``.  ``dE/dq = n k sqrt(w) (q - 1) M`` and
``dR/dq = -4 k^3 M / (sqrt(w) sin phi0)`` are the exact derivatives behind F and dF/dR.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import SolverError
from ..lattice import Lattice, get_lattice
from ..roots import bracketed_newton
from ..types import FloatArray
from . import _integrals as ig


@dataclass(frozen=True)
class AnalyticStates:
    """Relaxed analytic unit cells, one entry per shape parameter (arrays of equal length).

    Attributes
    ----------
    shape_parameter : q, squared ratio of midpoint to contact curvature (1 at equilibrium)
    spacing : R, centre-to-centre distance of neighbours (Eq. 28)
    energy : E per cell (Eq. 30)
    force : F = dE/dR per cell (Eq. 35), positive in tension
    stiffness : dF/dR = d^2E/dR^2 (Eq. 32 at q = 1)
    contact_length : B (Eq. 27)
    height : H (Eq. 29)
    height_slope : dH/dR (minus the Poisson ratio of Eq. 34 at q = 1, chain)
    free_arc_length : s0, arc length of a half free arc
    contact_point_x, contact_point_y : x0, y0 of the contact point from the arc midpoint (Eq. 23)
    line_tension : gamma, multiplier of the length constraint in Eq. 2 (Omega = E + gamma L + dp A)
    """

    lattice: Lattice
    adhesion: float
    shape_parameter: FloatArray
    spacing: FloatArray
    energy: FloatArray
    force: FloatArray
    stiffness: FloatArray
    contact_length: FloatArray
    height: FloatArray
    height_slope: FloatArray
    free_arc_length: FloatArray
    contact_point_x: FloatArray
    contact_point_y: FloatArray
    line_tension: FloatArray

    def __len__(self) -> int:
        return len(self.spacing)

    def __getitem__(self, index) -> "AnalyticStates":
        fields = {
            name: (np.atleast_1d(getattr(self, name)[index]) if name not in ("lattice", "adhesion") else getattr(self, name))
            for name in self.__dataclass_fields__
        }
        return AnalyticStates(**fields)


@dataclass(frozen=True)
class _Geometry:
    """Trigonometry of a lattice, with exact zeros (cos(pi/2) is 0, not 6e-17)."""

    n: int
    phi0: float
    sin0: float
    cos0: float
    k: float  # sin(phi0/2)
    c: float  # cos(phi0/2)

    @classmethod
    def of(cls, lattice: Lattice) -> "_Geometry":
        n = lattice.neighbours
        phi0 = math.pi / n
        cos0 = 0.0 if n == 2 else math.cos(phi0)
        return cls(n, phi0, math.sin(phi0), cos0, math.sin(phi0 / 2), math.cos(phi0 / 2))


def check_adhesion(adhesion: float) -> None:
    """No adhesive equilibrium exists for omega <= 1: r0 = 1/sqrt(omega) must be < 1 (after Eq. 37)."""
    if not (math.isfinite(adhesion) and adhesion > 1.0):
        raise ValueError(
            f"adhesion omega = {adhesion!r}: an adhesive equilibrium needs omega > 1 "
            "(the free arcs of radius 1/sqrt(omega) must be shorter than the perimeter)"
        )


def states(lattice: Lattice | str, adhesion: float, shape_parameter) -> AnalyticStates:
    """Evaluate the exact unit cell at the given shape parameters ``q > 0`` (vectorised)."""
    lattice = get_lattice(lattice)
    check_adhesion(adhesion)
    g = _Geometry.of(lattice)
    q = np.atleast_1d(np.asarray(shape_parameter, dtype=float))
    if np.any(~(q > 0)) or np.any(~np.isfinite(q)):
        raise ValueError("shape parameter q must be finite and > 0")
    root_w = math.sqrt(adhesion)
    k = g.k
    i0 = ig.first_kind(q, k)
    i2 = ig.second_moment(q, k)
    di0 = ig.first_kind_derivative(q, k)
    m = ig.stiffness_integral(q, k)
    root_q = np.sqrt(q)

    s0, x0, contact, spacing, d_spacing = _spacing(g, root_w, q, i0, i2, m)
    y0 = 4.0 * k * k / (root_w * (1.0 + root_q))
    cot0 = g.cos0 / g.sin0
    height = 2.0 * x0 * cot0 + contact / g.sin0 + 2.0 * y0
    bending = q * i0 + (1.0 - q) * i2
    energy = 2.0 * g.n * k * root_w * bending - g.n * adhesion * (g.phi0 - s0)
    force = 0.5 * g.n * adhesion * (1.0 - q) * g.c / k
    stiffness = 0.5 * g.n * adhesion * g.c / k / (-d_spacing)

    di2 = di0 + 0.5 * m
    d_x0 = 2.0 * k * (di0 - 2.0 * k * k * di2) / root_w
    d_s0 = 2.0 * k * di0 / root_w
    d_y0 = -2.0 * k * k / (root_w * root_q * (1.0 + root_q) ** 2)
    d_height = 2.0 * d_x0 * cot0 - 2.0 * d_s0 / g.sin0 + 2.0 * d_y0
    lam = adhesion * (1.0 - q) / (4.0 * k * k)
    return AnalyticStates(
        lattice=lattice,
        adhesion=float(adhesion),
        shape_parameter=q,
        spacing=spacing,
        energy=energy,
        force=force,
        stiffness=stiffness,
        contact_length=contact,
        height=height,
        height_slope=d_height / d_spacing,
        free_arc_length=s0,
        contact_point_x=x0,
        contact_point_y=y0,
        line_tension=0.5 * adhesion * q + lam,
    )


def _spacing(g: _Geometry, root_w: float, q, i0, i2, m):
    """s0, x0, B, R (Eqs. 23, 26-28) and the exact dR/dq = -4 k^3 M / (sqrt(w) sin phi0)."""
    k = g.k
    s0 = 2.0 * k * i0 / root_w
    x0 = 2.0 * k * (i0 - 2.0 * k * k * i2) / root_w
    contact = 2.0 * (g.phi0 - s0)
    spacing = 2.0 * x0 / g.sin0 + contact * (g.cos0 / g.sin0)
    d_spacing = -4.0 * k**3 * m / (root_w * g.sin0)
    return s0, x0, contact, spacing, d_spacing


def equilibrium(lattice: Lattice | str, adhesion: float) -> AnalyticStates:
    """The force-free state, q = 1: circular free arcs of radius 1/sqrt(omega) (Eqs. 36-37)."""
    return states(lattice, adhesion, 1.0)


def failure_shape_parameter(lattice: Lattice | str, adhesion: float) -> float:
    """q at which the contact length B vanishes in tension (the paper's chi_m, after Eq. 36).

    Solves ``s0(q) = phi0``, i.e. ``I0(q) = phi0 sqrt(omega) / (2k)``, in ``u = log q``
    (q ~ 1e-10 at omega = 100 for the chain).
    """
    lattice = get_lattice(lattice)
    check_adhesion(adhesion)
    g = _Geometry.of(lattice)
    target = g.phi0 * math.sqrt(adhesion) / (2.0 * g.k)

    def residual(u):
        q = np.exp(u)
        return ig.first_kind(q, g.k) - target, q * ig.first_kind_derivative(q, g.k)

    # I0 ~ log(4/sqrt q) as q -> 0: a lower bracket that is certainly past failure.
    lower = -2.0 * target - 10.0
    u = bracketed_newton(residual, np.array([lower]), np.array([0.0]), what="failure point")
    return float(np.exp(u[0]))


def failure(lattice: Lattice | str, adhesion: float) -> AnalyticStates:
    """The last state in tension, B = 0 (pull-off, Fig. 4c-d; failure pressure, Fig. 5c-d)."""
    q_m = failure_shape_parameter(lattice, adhesion)
    out = states(lattice, adhesion, q_m)
    # B is zero by construction; remove the rounding residue so that B >= 0 holds exactly.
    return AnalyticStates(**{**out.__dict__, "contact_length": np.zeros(1)})


def compressed_limit(lattice: Lattice | str) -> float:
    """Spacing approached as q -> infinity: no free arc left, the cell is the 2n-gon of contacts.

    ``R_min = B cot phi0`` with ``B = 2 phi0``: 0 for the chain (a collapsed double line),
    pi/2 for the square, pi/sqrt(3) for the hexagon.
    """
    g = _Geometry.of(get_lattice(lattice))
    return 2.0 * g.phi0 * g.cos0 / g.sin0


def states_at_spacing(lattice: Lattice | str, adhesion: float, spacing) -> AnalyticStates:
    """Relaxed cells at prescribed spacings R (vectorised inversion of R(q), exact to rounding).

    Raises
    ------
    SolverError
        if a spacing is outside ``(compressed_limit, failure spacing]``.
    """
    lattice = get_lattice(lattice)
    r_target = np.atleast_1d(np.asarray(spacing, dtype=float))
    q_m = failure_shape_parameter(lattice, adhesion)
    r_fail = float(states(lattice, adhesion, q_m).spacing[0])
    r_min = compressed_limit(lattice)
    bad = ~((r_target > r_min) & (r_target <= r_fail * (1 + 1e-14)))
    if np.any(bad):
        worst = float(r_target[bad][0])
        raise SolverError(
            f"spacing R = {worst!r} is outside the admissible range ({r_min:.12g}, {r_fail:.12g}] "
            f"of the {lattice.name} lattice at omega = {adhesion:g} "
            "(below: no free arc is left; above: the contacts have failed)"
        )
    r_target = np.minimum(r_target, r_fail)
    g = _Geometry.of(lattice)
    root_w = math.sqrt(adhesion)

    def spacing_of(u):
        q = np.exp(u)
        _, _, _, r, dr_dq = _spacing(g, root_w, q, ig.first_kind(q, g.k), ig.second_moment(q, g.k), ig.stiffness_integral(q, g.k))
        return r, q * dr_dq

    # R(u) decreases monotonically in u = log q: tabulate it once, start Newton from the table.
    u_fail = math.log(q_m)
    u_top = 4.0
    while spacing_of(np.array([u_top]))[0][0] >= r_target.min() and u_top < 700.0:
        u_top *= 2.0
    grid = np.linspace(u_fail, u_top, 65)
    r_grid = spacing_of(grid)[0]
    guess = np.interp(-r_target, -r_grid, grid)

    def residual(u):
        r, slope = spacing_of(u)
        return r - r_target, slope

    u = bracketed_newton(residual, np.full_like(r_target, u_fail), np.full_like(r_target, u_top),
                         initial=guess, tol=1e-15, what="spacing -> shape")
    u = np.where(r_target >= r_fail, u_fail, u)  # the failure point itself: B = 0 exactly
    out = states(lattice, adhesion, np.exp(u))
    contact = np.where(r_target >= r_fail, 0.0, np.maximum(out.contact_length, 0.0))
    return AnalyticStates(**{**out.__dict__, "contact_length": contact})


def outline(lattice: Lattice | str, adhesion: float, shape_parameter: float, points_per_arc: int = 64) -> FloatArray:
    """Closed counter-clockwise cell outline, shape (N, 2), centred on the cell, contacts normal to the lattice vectors.

    Built from the basic unit of Fig. 3 by the cell's 2n-fold symmetry: the free arc
    centred at angle ``phi0 + 2 j phi0``, contacts with normals at angles ``2 j phi0``.
    """
    lattice = get_lattice(lattice)
    g = _Geometry.of(lattice)
    st = states(lattice, adhesion, shape_parameter)
    q = float(st.shape_parameter[0])
    root_w = math.sqrt(adhesion)
    # denser near the arc midpoint, where a nearly failed arc is almost flat
    angle = g.phi0 * np.sin(0.5 * np.pi * np.linspace(0.0, 1.0, points_per_arc)) ** 2
    _, xa, ya = ig.partial_arc(q, g.k, angle)
    xa, ya = xa / root_w, ya / root_w
    half_b = 0.5 * float(st.contact_length[0])
    depth = 0.5 * float(st.height[0])  # distance from cell centre to arc midpoint
    contact_end = np.array([xa[-1] + half_b * g.cos0, -ya[-1] - half_b * g.sin0])
    right = np.column_stack([xa, -ya])
    sector = np.vstack([contact_end * [-1, 1], right[::-1] * [-1, 1], right[1:], contact_end])
    sector = sector + [0.0, depth]
    pieces = []
    for j in range(g.n):
        turn = (g.phi0 - 0.5 * math.pi) - 2.0 * j * g.phi0
        rot = np.array([[math.cos(turn), -math.sin(turn)], [math.sin(turn), math.cos(turn)]])
        pieces.append((sector @ rot.T)[:-1])
    closed = np.vstack(pieces)[::-1]  # counter-clockwise: positive enclosed area
    return np.vstack([closed, closed[:1]])
