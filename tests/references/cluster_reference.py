"""Independent shooting reference for finite 2D cell clusters (doublet, wall, plates, chain of 3).

Self-contained (numpy, mpmath only; scipy is used in the tests, not here).  Nothing is taken from
the ``virtlab`` package: every boundary-value problem below is derived from the physics of the
model (seed paper Sec. II) and solved by shooting.  See NOTES.md for the derivations.

Model (dimensionless, kappa = 1, every perimeter 2 pi)
-----------------------------------------------------
* bending energy 1/2 \\oint k^2 ds per membrane; a contact of length B between two cells is one
  curve carrying both membranes (bending stiffness 2) and adds -omega B to the energy
  (-omega B / 2 per cell); a rigid flat wall adds -omega_w per unit length of contact;
* optional fixed area pi v per cell; Lagrangian Omega = E + gamma L + dp A, so that
  gamma = -dE*/dL0 and dp = -dE*/dA0 (A counter-clockwise positive).

Curve pieces and their ODEs
---------------------------
Every piece (free arc: stiffness K = 1; contact: K = 2) is integrated in arc length s with the state
``(x, y, cos th, sin th, th, k, Nx, Ny, e, a)``::

    x' = cos th, y' = sin th, th' = k,   K k' = Nx sin th - Ny cos th  (= -N.n),
    N' = -P n,   n = (-sin th, cos th),   e' = K k^2 / 2,   a' = (x y' - y x') / 2,

N is the internal force (exerted on the part before s by the part after s), P the net pressure
multiplier of the piece in its direction of integration (dp of the cell traversed counter-clockwise,
-dp for a reversed traversal, dp_i - dp_j on a contact between i and j), and the first integral
(the Hamiltonian H = 0 of paper Eq. EqH, one per piece because every piece length is free)
fixes the tangential force ``N.t = Gamma + W - K k^2 / 2`` (Gamma: sum of the line tensions of the
membranes in the piece; W = -omega on a contact).  These are paper Eqs. Eq01, Eq02, EqH in force
form; eliminating N gives the general shape equation k'' + k^3/2 - gamma k - dp = 0 (Eq. EqG).

Junction conditions where a contact (i|j) splits into the free arcs of i and j (derived in NOTES.md):
positions and the tangent line continuous; sum of the outgoing forces N = 0; moment balance
2 k_c = k_i + k_j (outgoing); H = 0 on each piece.  In each cell's own counter-clockwise
orientation the last two give: **the curvature of each membrane jumps by +sqrt(omega)** from the
contact to the free arc (generalised OB1/OB3 with kappa_contact = 2 kappa); for a straight
contact this is paper Eq. W1, k = sqrt(omega).  On a rigid wall the jump is sqrt(2 omega_w).

Numerics: fixed-step Taylor series integration (order 24, 24 steps per piece, all quantities are
smooth functions of the shooting unknowns), Newton with a batched forward-difference Jacobian,
deterministic continuation.  Any case can be re-solved in mpmath (``mp_dps=...``): Taylor order 40,
48 steps, chord-Newton on the mp residual; the tests compare the two.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import mpmath
import numpy as np

__all__ = [
    "DoubletResult", "WallResult", "PlateResult", "ChainResult", "PulledResult",
    "doublet", "doublet_junction_check", "wall_cell", "plate_cell", "chain3",
    "pulled_doublet", "pulled_doublet_detachment", "pulled_doublet_peak_force", "plate_max_v", "SETTINGS",
]

# ----------------------------------------------------------------------------------------------
# numerical settings (tests may change them temporarily and call ``clear_caches``)
# ----------------------------------------------------------------------------------------------
SETTINGS = {"order": 24, "nsteps": 24, "mp_order": 40, "mp_nsteps": 48, "nsample": 8}

_X, _Y, _C, _S, _TH, _K, _NX, _NY, _E, _A = range(10)
_LI = np.array([_K, _K, _NX, _NY, _K, _X, _Y])
_RI = np.array([_S, _C, _S, _C, _K, _S, _C])


class _FloatCtx:
    """float64 arithmetic."""
    mp = False
    pi = math.pi

    def zeros(self, shape):
        return np.zeros(shape)

    def const(self, x):
        return float(x)

    def sqrt(self, x):
        return np.sqrt(x)

    def cos(self, x):
        return np.cos(x)

    def sin(self, x):
        return np.sin(x)

    def arr(self, x):
        return np.asarray(x, dtype=float)


class _MpCtx:
    """mpmath arithmetic on numpy object arrays (working precision mp.dps set by the caller)."""
    mp = True

    def __init__(self):
        self.pi = mpmath.mp.pi
        self._cos = np.vectorize(mpmath.cos, otypes=[object])
        self._sin = np.vectorize(mpmath.sin, otypes=[object])
        self._sqrt = np.vectorize(mpmath.sqrt, otypes=[object])

    def zeros(self, shape):
        z = np.empty(shape, dtype=object)
        z[...] = mpmath.mpf(0)
        return z

    def const(self, x):
        return mpmath.mpf(x) if not isinstance(x, mpmath.mpf) else x

    def sqrt(self, x):
        return self._sqrt(x) if isinstance(x, np.ndarray) else mpmath.sqrt(x)

    def cos(self, x):
        return self._cos(x) if isinstance(x, np.ndarray) else mpmath.cos(x)

    def sin(self, x):
        return self._sin(x) if isinstance(x, np.ndarray) else mpmath.sin(x)

    def arr(self, x):
        a = np.empty(np.shape(x), dtype=object)
        a[...] = x
        return np.vectorize(mpmath.mpf, otypes=[object])(a)


_FLOAT = _FloatCtx()


# ----------------------------------------------------------------------------------------------
# Taylor integrator for one piece, batched over the columns (shooting variants)
# ----------------------------------------------------------------------------------------------
def _piece(ctx, u0, L, Kb, P, sample=False):
    """Integrate one curve piece of length L (array over the batch) from state u0 (10 x m).

    Returns the end state (10 x m) and, if ``sample``, an array (npts, 10) of states along the
    first batch column (for outlines).  Fixed steps of length L/nsteps, Taylor order ``order``.
    """
    order = SETTINGS["mp_order"] if ctx.mp else SETTINGS["order"]
    nsteps = SETTINGS["mp_nsteps"] if ctx.mp else SETTINGS["nsteps"]
    m = u0.shape[1]
    hs = L / nsteps
    Pm = P
    u = u0
    with np.errstate(all="ignore"):
        return _piece_loop(ctx, u, L, Kb, P, sample, order, nsteps, hs, Pm, m)


def _piece_loop(ctx, u, L, Kb, P, sample, order, nsteps, hs, Pm, m):
    samples = []
    taus = np.linspace(0.0, 1.0, SETTINGS["nsample"], endpoint=False)
    inv = [ctx.const(1) / ctx.const(n + 1) for n in range(order)]
    halfK = ctx.const(Kb) / 2
    invK = ctx.const(1) / ctx.const(Kb)
    half = ctx.const(1) / 2
    for _ in range(nsteps):
        cf = ctx.zeros((order + 1, 10, m))
        cf[0] = u
        f = ctx.zeros((10, m))
        for n in range(order):
            cv = (cf[: n + 1, _LI] * cf[n::-1, _RI]).sum(axis=0)
            f[_X] = cf[n, _C]
            f[_Y] = cf[n, _S]
            f[_C] = -cv[0]
            f[_S] = cv[1]
            f[_TH] = cf[n, _K]
            f[_K] = (cv[2] - cv[3]) * invK
            f[_NX] = Pm * cf[n, _S]
            f[_NY] = -Pm * cf[n, _C]
            f[_E] = halfK * cv[4]
            f[_A] = half * (cv[5] - cv[6])
            cf[n + 1] = (hs * inv[n]) * f
        if sample:
            c0 = np.array(cf[:, :, 0], dtype=float)
            for t in taus:
                samples.append(np.polyval(c0[::-1], t))
        u = cf.sum(axis=0)
    if sample:
        samples.append(np.array(u[:, 0], dtype=float))
        return u, np.array(samples)
    return u


def _state(ctx, m, x=0, y=0, th=0, k=0, nx=0, ny=0):
    """Initial state array (10 x m) from per-column values."""
    u = ctx.zeros((10, m))
    u[_X] = x
    u[_Y] = y
    th = th * np.ones(m, dtype=object if ctx.mp else float) if np.ndim(th) == 0 else th
    u[_C] = ctx.cos(th)
    u[_S] = ctx.sin(th)
    u[_TH] = th
    u[_K] = k
    u[_NX] = nx
    u[_NY] = ny
    return u


def _tdot(u, nx, ny):
    """Tangential component of (nx, ny) for the tangent of state u."""
    return nx * u[_C] + ny * u[_S]


def _ndot(u, nx, ny):
    """Normal component of (nx, ny) along the left normal n = (-sin, cos) of state u."""
    return -nx * u[_S] + ny * u[_C]


# ----------------------------------------------------------------------------------------------
# Newton / continuation
# ----------------------------------------------------------------------------------------------
class ShootingError(RuntimeError):
    pass


def _newton(fun, z0, tol=1e-13, maxit=40, ctx=_FLOAT):
    """Damped Newton on the residual fun(Z) (Z: nunk x m batch), forward-difference Jacobian."""
    z = np.array(z0, dtype=float)
    n = len(z)
    last = None
    for it in range(maxit):
        h = 1e-7 * np.maximum(1.0, np.abs(z))
        Z = np.tile(z[:, None], (1, n + 1))
        Z[np.arange(n), np.arange(1, n + 1)] += h
        F = fun(ctx.arr(Z), ctx)[0]
        F = np.array(F, dtype=float)
        r0 = F[:, 0]
        if not np.all(np.isfinite(F)):
            raise ShootingError("non-finite residual")
        J = (F[:, 1:] - r0[:, None]) / h
        nrm = np.max(np.abs(r0))
        if J.shape[0] == J.shape[1]:
            dz = np.linalg.solve(J, -r0)
        else:
            dz = np.linalg.lstsq(J, -r0, rcond=None)[0]
        # backtracking on the residual norm
        lam = 1.0
        while lam > 1e-3:
            zt = z + lam * dz
            rt = np.array(fun(ctx.arr(zt[:, None]), ctx)[0], dtype=float)[:, 0]
            if np.all(np.isfinite(rt)) and (np.max(np.abs(rt)) < max(nrm, 1e-15) * (1 - 0.1 * lam)
                                            or nrm < 1e-10):
                break
            lam *= 0.5
        z = z + lam * dz
        step = np.max(np.abs(lam * dz) / np.maximum(1.0, np.abs(z)))
        if (step < tol and nrm < 1e-9) or (nrm < 1e-12 and step < 1e-8):
            return z, J
        last = step
    raise ShootingError(f"Newton did not converge (last step {last:.3g}, residual {nrm:.3g})")


def _refine_mp(fun, z, J, dps):
    """Chord-Newton refinement of a float solution on the mpmath residual at precision dps."""
    with mpmath.workdps(dps):
        ctx = _MpCtx()
        zm = ctx.arr(z)
        Jinv = np.linalg.pinv(J) if J.shape[0] != J.shape[1] else np.linalg.inv(J)
        Jm = ctx.arr(Jinv)
        for _ in range(12):
            r = fun(zm[:, None], ctx)[0][:, 0]
            dz = -Jm.dot(r)
            zm = zm + dz
            if max(abs(d) for d in dz) < mpmath.mpf(10) ** (-(dps - 5)):
                break
        out = fun(zm[:, None], ctx)
        return zm, out


def _continuation(fun_of, z0, path, p0=None, tol=1e-13):
    """Follow solutions of fun_of(p) along the parameter list ``path`` starting from the solution
    z0 at p0 (secant predictor, step halving on failure).  Returns the last solution, Jacobian."""
    hist = [] if p0 is None else [(p0, np.array(z0, float))]
    z = np.array(z0, float)
    J = None
    todo = list(path)
    while todo:
        p = todo[0]
        guess = z
        if len(hist) >= 2:
            (pa, za), (pb, zb) = hist[-2], hist[-1]
            guess = zb + (zb - za) * (p - pb) / (pb - pa)
        try:
            zn, J = _newton(fun_of(p), guess, tol=tol)
        except (ShootingError, np.linalg.LinAlgError, FloatingPointError):
            if not hist:
                raise
            mid = 0.5 * (p + hist[-1][0])
            if abs(mid - hist[-1][0]) < 1e-7:
                raise
            todo.insert(0, mid)
            continue
        todo.pop(0)
        hist.append((p, zn))
        z = zn
    return z, J


def _arclength(fun_of, z0, p0, p1, ds=0.02, dsmax=3.0, maxsteps=2000):
    """Pseudo-arclength continuation of solutions z(p) of fun_of(p) from (z0, p0) until p reaches
    p1 (handles steep z(p), e.g. dp(v) near the maximal area); then a final Newton at p = p1.
    Deterministic (fixed initial step, step doubled/halved on success/failure)."""
    n = len(z0)

    def G(Y):
        return np.array(fun_of(Y[n])(Y[:n, None], _FLOAT)[0], dtype=float)[:, 0]

    def jac(Y):
        h = 1e-7 * np.maximum(1.0, np.abs(Y))
        Z = np.tile(Y[:n, None], (1, n + 1))
        Z[np.arange(n), np.arange(1, n + 1)] += h[:n]
        F = np.array(fun_of(Y[n])(Z, _FLOAT)[0], dtype=float)
        Jm = np.empty((n, n + 1))
        Jm[:, :n] = (F[:, 1:] - F[:, :1]) / h[:n]
        Jm[:, n] = (G(np.append(Y[:n], Y[n] + h[n])) - F[:, 0]) / h[n]
        return Jm, F[:, 0]

    Y = np.append(np.array(z0, float), p0)
    sgn = 1.0 if p1 > p0 else -1.0
    Jm, _ = jac(Y)
    t = np.linalg.svd(Jm)[2][-1]
    t *= sgn * np.sign(t[n]) if t[n] != 0 else 1.0
    for _ in range(maxsteps):
        ok = False
        Yp = Y + ds * t
        Yc = Yp.copy()
        Jm, r = jac(Yc)
        A = np.vstack([Jm, t])
        for _it in range(15):
            rhs = -np.append(r, t.dot(Yc - Yp))
            try:
                dY = np.linalg.solve(A, rhs)
            except np.linalg.LinAlgError:
                break
            Yc = Yc + dY
            if not np.all(np.isfinite(Yc)):
                break
            if np.max(np.abs(dY)) < 1e-10 * max(1.0, np.max(np.abs(Yc))):
                ok = True
                break
            r = G(Yc)
            if not np.all(np.isfinite(r)):
                break
        if not ok:
            ds /= 2
            if ds < 1e-8:
                raise ShootingError("arclength continuation failed")
            continue
        tn = np.linalg.svd(Jm)[2][-1]          # tangent from the predictor's Jacobian
        if tn.dot(t) < 0:
            tn = -tn
        if (Yc[n] - p1) * (Y[n] - p1) <= 0:     # crossed the target: final Newton at p1
            w = (p1 - Y[n]) / (Yc[n] - Y[n])
            return _newton(fun_of(p1), (1 - w) * Y[:n] + w * Yc[:n])
        Y, t = Yc, tn
        ds = min(ds * 1.5, dsmax)
    raise ShootingError("arclength continuation: too many steps")


def _linpath(a, b, step):
    n = max(1, int(math.ceil(abs(b - a) / step)))
    return [a + (b - a) * (i + 1) / n for i in range(n)]


def _ro(a):
    """read-only float array"""
    a = np.array(a, dtype=float)
    a.flags.writeable = False
    return a


def _mirror(pts, sx=1.0, sy=1.0, reverse=True):
    q = pts.copy()
    q[:, 0] *= sx
    q[:, 1] *= sy
    return q[::-1] if reverse else q


# ----------------------------------------------------------------------------------------------
# 1 / 5. Doublet on a straight contact (and the same cell pulled at its pole)
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class DoubletResult:
    """Two identical cells adhering along one straight contact (D2 symmetric).

    cells: 0 = left (x < 0), 1 = right (x > 0); contact on the y axis from -B/2 to B/2.
    """
    omega: float
    v: float | None          # None: free area (dp = 0)
    energy: float            # total energy of the doublet
    energy_cell: tuple       # per cell
    B: float                 # contact length
    gamma: tuple             # line tension per cell (= -dE*/dL0 of that cell)
    dp: tuple                # pressure multiplier per cell (= -dE*/dA0)
    area: tuple              # area per cell
    k_detach: tuple          # curvature of each free arc where it leaves the contact (CCW)
    k_contact: float         # curvature of the contact (0: straight)
    k_pole: float            # curvature at the far pole
    length: float            # pole-to-pole distance
    contact_force: float     # tangential force carried by the contact piece (both membranes)
    residual: float          # max |shooting residual|
    outline: tuple = field(repr=False, default=())   # CCW (n,2) arrays, one per cell
    shooting: tuple = field(repr=False, default=())  # converged shooting unknowns


@dataclass(frozen=True)
class PulledResult:
    """Doublet whose poles are held at x = +-d/2 by point forces F along x (F > 0: pulling)."""
    omega: float
    v: float | None
    d: float
    energy: float
    energy_cell: tuple
    B: float
    force: float             # F = dE*/dd from the pole shear (jump of the internal force)
    gamma: tuple
    dp: tuple
    area: tuple
    k_detach: tuple
    k_pole: float
    residual: float
    outline: tuple = field(repr=False, default=())
    shooting: tuple = field(repr=False, default=())  # converged shooting unknowns


def _doublet_res(omega, v=None, d=None, detach=False):
    """Residual of the half free arc of the right cell, integrated from its pole.

    unknowns z = [k0, T0, s1, dp, F]: pole curvature, pole tangential force, half free-arc length,
    pressure multiplier, pole point force (pulled case).  Pole at the local origin, tangent +y.
    In the detachment variant s1 = pi (B = 0) is fixed and z = [k0, T0, dp, F].
    """
    def fun(Z, ctx, sample=False):
        pi = ctx.pi
        m = Z.shape[1]
        if detach:
            k0, T0, dp, F = Z
            s1 = ctx.arr(np.ones(m)) * pi if ctx.mp else pi * np.ones(m)
        else:
            k0, T0, s1, dp, F = Z
        # pole: N = (-F/2, T0)  (shear = point load / 2), tangent (0, 1)
        u0 = _state(ctx, m, th=pi / 2, k=k0, nx=-F / 2, ny=T0)
        out = _piece(ctx, u0, s1, 1, dp, sample)
        u, smp = out if sample else (out, None)
        xJ, yJ = u[_X], u[_Y]
        ahalf = u[_A] - xJ * yJ / 2
        r = [u[_TH] - 3 * pi / 2,
             u[_K] - ctx.sqrt(ctx.const(omega)),
             yJ - (pi - s1)]
        r.append(dp if v is None else 2 * ahalf - pi * ctx.const(v))
        if d is None:
            r.append(F)
        elif not detach:
            r.append(-xJ - ctx.const(d) / 2)
        res = np.array(r) if not ctx.mp else np.array(r, dtype=object)
        info = dict(u=u, s1=s1, k0=k0, T0=T0, dp=dp, F=F, ahalf=ahalf, samples=smp)
        return res, info
    return fun


def _doublet_pack(omega, v, z, fun, mp_dps, J, kind="doublet", d=None, detach=False):
    if mp_dps:
        zz, (res, info) = _refine_mp(fun, z, J, mp_dps)
        vals = {k: float(np.asarray(info[k]).ravel()[0]) if k != "u" else None
                for k in ("s1", "k0", "T0", "dp", "F", "ahalf")}
        u = np.array(info["u"][:, 0], dtype=float)
        resid = float(max(abs(x) for x in res[:, 0]))
        # keep full-precision energy and B as floats (the comparison is done in float64)
        with mpmath.workdps(mp_dps):
            e_mp = info["u"][_E, 0]
            s1_mp = info["s1"][0]
            Bm = 2 * (mpmath.mp.pi - s1_mp)
            ecell = 2 * e_mp - omega_mp(omega) * Bm / 2
            vals["ecell"] = float(ecell)
            vals["B"] = float(Bm)
        _, info_f = fun(np.array(z, float)[:, None], _FLOAT, sample=True)
    else:
        res, info = fun(np.array(z, float)[:, None], _FLOAT, sample=True)
        info_f = info
        u = info["u"][:, 0]
        vals = {k: float(np.asarray(info[k]).ravel()[0]) for k in ("s1", "k0", "T0", "dp", "F", "ahalf")}
        resid = float(np.max(np.abs(res)))
        vals["B"] = 2 * (math.pi - vals["s1"])
        vals["ecell"] = 2 * u[_E] - omega * vals["B"] / 2
    B = vals["B"]
    smp = info_f["samples"]
    xJ = u[_X]
    # outline of the right cell in the frame with the contact on the y axis
    upper = smp[:, :2] - np.array([xJ, 0.0])
    lower = _mirror(upper, sy=-1.0)                      # from J' (bottom) to the pole
    yl = np.linspace(upper[-1, 1], -upper[-1, 1], 33)[1:-1]
    contact = np.column_stack([np.zeros_like(yl), yl])
    right = np.vstack([lower[:-1], upper, contact])
    left = _mirror(right, sx=-1.0)
    gamma = vals["T0"] + vals["k0"] ** 2 / 2
    area = 2 * vals["ahalf"]
    ec = vals["ecell"]
    # tangential force in the contact: N_c = -(N_f0 + N_f1)(outgoing) at the top junction
    kJ = u[_K]
    Tf = gamma - kJ ** 2 / 2
    common = dict(omega=float(omega), v=None if v is None else float(v), energy=2 * ec,
                  energy_cell=(ec, ec), B=B, gamma=(gamma, gamma), dp=(vals["dp"], vals["dp"]),
                  area=(area, area), k_detach=(float(kJ), float(kJ)), k_pole=vals["k0"],
                  residual=resid, outline=(_ro(left), _ro(right)),
                  shooting=tuple(float(x) for x in z))
    if kind == "doublet":
        return DoubletResult(k_contact=0.0, length=float(-2 * xJ), contact_force=float(2 * Tf),
                             **common)
    return PulledResult(d=float(-2 * xJ) if detach else float(d), force=vals["F"], **common)


def omega_mp(omega):
    return mpmath.mpf(omega)


@functools.lru_cache(maxsize=None)
def _doublet_free_z(omega):
    """Free-area doublet: continuation in sqrt(omega) from the unit circle (omega = 1, B = 0)."""
    if omega < 1:
        raise ValueError("cell-cell adhesion needs omega > 1 (onset omega = 1)")
    z0 = np.array([1.0, 0.0, math.pi, 0.0, 0.0])
    path = [p ** 2 for p in _linpath(1.0, math.sqrt(omega), 0.12)]
    path[-1] = omega
    z, J = _continuation(lambda w: _doublet_res(w), z0, path, p0=1.0)
    return z, J


@functools.lru_cache(maxsize=None)
def _doublet_z(omega, v):
    if v is None:
        return _doublet_free_z(omega)
    if not 0 < v < 1:
        raise ValueError("0 < v < 1 required for a doublet with fixed area")
    z, _ = _doublet_free_z(omega)
    res, info = _doublet_res(omega)(z[:, None], _FLOAT)
    va = float(2 * info["ahalf"][0] / math.pi)
    path = _linpath(va, v, 0.02)
    path[-1] = v
    return _continuation(lambda vv: _doublet_res(omega, v=vv), z, path, p0=va)


@functools.lru_cache(maxsize=None)
def doublet(omega, v=None, mp_dps=None):
    """Doublet of two identical cells, adhesion omega > 1; v=None: free area (dp = 0), else area pi v.

    Returns DoubletResult.  mp_dps: re-solve in mpmath at that precision (slow; for checks).
    """
    omega = float(omega)
    v = None if v is None else float(v)
    z, J = _doublet_z(omega, v)
    return _doublet_pack(omega, v, z, _doublet_res(omega, v), mp_dps, J)


@functools.lru_cache(maxsize=None)
def pulled_doublet(omega, v, d, mp_dps=None):
    """Doublet whose two poles (far ends on the axis) are held at x = +-d/2 by point forces.

    Load: equal and opposite point forces F along the axis, applied at the pole of each cell
    (F > 0 pulls apart), area pi v fixed (v=None: dp = 0).  F = dE*/dd.  Continuation in d from
    the free doublet (F = 0).
    """
    omega = float(omega)
    v = None if v is None else float(v)
    d = float(d)
    z, _ = _doublet_z(omega, v)
    d0 = doublet(omega, v).length
    path = _linpath(d0, d, 0.1)
    path[-1] = d
    z, J = _continuation(lambda dd: _doublet_res(omega, v, d=dd), z, path, p0=d0)
    res = _doublet_pack(omega, v, z, _doublet_res(omega, v, d=d), mp_dps, J, kind="pulled", d=d)
    if res.B < 0:
        raise ShootingError("beyond detachment (B < 0)")
    return res


@functools.lru_cache(maxsize=None)
def _pulled_march(omega, v, step=0.1):
    """March the pulled doublet in d from the free state (secant predictor) until B < 0.
    Returns the list of (d, z) (the last entry has B < 0)."""
    z, _ = _doublet_z(omega, v)
    d = doublet(omega, v).length
    hist = [(d, z)]
    dd = step
    while len(hist) < 400:
        dn = d + dd
        guess = z if len(hist) < 2 else z + (z - hist[-2][1]) * (dn - d) / (d - hist[-2][0])
        try:
            zn, _ = _newton(_doublet_res(omega, v, d=dn), guess)
        except ShootingError:
            dd /= 2
            if dd < 1e-5:
                raise
            continue
        hist.append((dn, zn))
        d, z = dn, zn
        if zn[2] > math.pi:          # B = 2 (pi - s1) < 0
            return tuple(hist)
        dd = min(step, dd * 2)
    raise ShootingError("no detachment found")


@functools.lru_cache(maxsize=None)
def pulled_doublet_detachment(omega, v, mp_dps=None):
    """The pulled doublet at detachment (B -> 0+), reached by increasing d from the free doublet
    (displacement control).  Returns the PulledResult with d = detachment distance, force = F there."""
    omega = float(omega)
    v = None if v is None else float(v)
    hist = _pulled_march(omega, v)
    (da, za), (db, zb) = hist[-2], hist[-1]
    Ba, Bb = 2 * (math.pi - za[2]), 2 * (math.pi - zb[2])
    w = Ba / (Ba - Bb)
    g = (1 - w) * za + w * zb
    fun = _doublet_res(omega, v, d=0.0, detach=True)
    zdet, J = _newton(fun, np.array([g[0], g[1], g[3], g[4]]))
    return _doublet_pack(omega, v, zdet, fun, mp_dps, J, kind="pulled", detach=True)


@functools.lru_cache(maxsize=None)
def pulled_doublet_peak_force(omega, v):
    """Maximum of F(d) on the way from the free doublet to detachment (the pull-off force under
    force control).  Golden-section search on F(d) bracketed by the march; returns PulledResult."""
    omega = float(omega)
    v = None if v is None else float(v)
    hist = _pulled_march(omega, v)[:-1]
    Fs = [z[4] for _, z in hist]
    i = int(np.argmax(Fs))
    if i == 0:
        return pulled_doublet(omega, v, hist[i][0])
    if i == len(hist) - 1:
        return pulled_doublet_detachment(omega, v)
    a, b = hist[i - 1][0], hist[i + 1][0]

    def F(d):
        zz, _ = _newton(_doublet_res(omega, v, d=d), hist[i][1])
        return zz[4]
    gr = (math.sqrt(5) - 1) / 2
    c, e = b - gr * (b - a), a + gr * (b - a)
    Fc, Fe = F(c), F(e)
    while b - a > 1e-7:
        if Fc > Fe:
            b, e, Fe = e, c, Fc
            c = b - gr * (b - a)
            Fc = F(c)
        else:
            a, c, Fc = c, e, Fe
            e = a + gr * (b - a)
            Fe = F(e)
    dstar = 0.5 * (a + b)
    zz, J = _newton(_doublet_res(omega, v, d=dstar), hist[i][1])
    det = pulled_doublet_detachment(omega, v)
    if det.force >= zz[4]:
        return det
    return _doublet_pack(omega, v, zz, _doublet_res(omega, v, d=dstar), None, J, kind="pulled",
                         d=dstar)


# ----------------------------------------------------------------------------------------------
# 2. Cell on an adhesive wall
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class WallResult:
    """One cell adhering to the rigid flat wall y = 0 (cell in y > 0), mirror symmetric in x."""
    omega_w: float
    v: float | None
    energy: float
    B: float
    gamma: float
    dp: float
    area: float
    k_detach: float          # = sqrt(2 omega_w)
    k_apex: float
    height: float            # apex height above the wall
    residual: float
    outline: tuple = field(repr=False, default=())
    shooting: tuple = field(repr=False, default=())  # converged shooting unknowns


def _wall_res(omega_w, v=None):
    """Half free arc from the apex (top, on the y axis, tangent -x) to the left contact edge.

    unknowns z = [ka, Ta, s1, dp]; contact edge at theta = 2 pi with curvature sqrt(2 omega_w),
    x offset -B/2 = -(pi - s1)."""
    def fun(Z, ctx, sample=False):
        pi = ctx.pi
        m = Z.shape[1]
        ka, Ta, s1, dp = Z
        u0 = _state(ctx, m, th=pi, k=ka, nx=-Ta, ny=0 * Ta)
        out = _piece(ctx, u0, s1, 1, dp, sample)
        u, smp = out if sample else (out, None)
        xJ, yJ = u[_X], u[_Y]
        ahalf = u[_A] + xJ * yJ / 2
        r = [u[_TH] - 2 * pi, u[_K] - ctx.sqrt(2 * ctx.const(omega_w)), xJ + (pi - s1),
             dp if v is None else 2 * ahalf - pi * ctx.const(v)]
        res = np.array(r, dtype=object if ctx.mp else float)
        return res, dict(u=u, s1=s1, ka=ka, Ta=Ta, dp=dp, ahalf=ahalf, samples=smp)
    return fun


@functools.lru_cache(maxsize=None)
def _wall_z(omega_w, v):
    if omega_w < 0.5:
        raise ValueError("wall adhesion needs omega_w > 1/2 (onset omega_w = 1/2)")
    # free area: continuation in sqrt(2 omega_w) from the unit circle touching the wall
    z0 = np.array([1.0, 0.0, math.pi, 0.0])
    path = [p ** 2 / 2 for p in _linpath(1.0, math.sqrt(2 * omega_w), 0.12)]
    path[-1] = omega_w
    z, J = _continuation(lambda w: _wall_res(w), z0, path, p0=0.5)
    if v is None:
        return z, J
    _, info = _wall_res(omega_w)(z[:, None], _FLOAT)
    va = float(2 * info["ahalf"][0] / math.pi)
    path = _linpath(va, v, 0.02)
    path[-1] = v
    return _continuation(lambda vv: _wall_res(omega_w, vv), z, path, p0=va)


@functools.lru_cache(maxsize=None)
def wall_cell(omega_w, v=None, mp_dps=None):
    """Cell on a rigid adhesive wall (adhesion omega_w > 1/2); v=None: dp = 0, else area pi v."""
    omega_w = float(omega_w)
    v = None if v is None else float(v)
    z, J = _wall_z(omega_w, v)
    fun = _wall_res(omega_w, v)
    res, info = fun(z[:, None], _FLOAT, sample=True)
    u = info["u"][:, 0]
    s1, ka, Ta, dp = z[2], z[0], z[1], z[3]
    B = 2 * (math.pi - s1)
    E = 2 * u[_E] - omega_w * B
    ahalf = float(info["ahalf"][0])
    resid = float(np.max(np.abs(res)))
    if mp_dps:
        _, (rm, im) = _refine_mp(fun, z, J, mp_dps)
        with mpmath.workdps(mp_dps):
            Bm = 2 * (mpmath.mp.pi - im["s1"][0])
            E = float(2 * im["u"][_E, 0] - mpmath.mpf(omega_w) * Bm)
            B = float(Bm)
            ka, Ta, dp = float(im["ka"][0]), float(im["Ta"][0]), float(im["dp"][0])
            ahalf = float(im["ahalf"][0])
            resid = float(max(abs(x) for x in rm[:, 0]))
    smp = info["samples"][:, :2]
    xJ, yJ = u[_X], u[_Y]
    left_half = smp - np.array([0.0, yJ])           # apex -> left edge, wall at y = 0
    right_half = _mirror(left_half, sx=-1.0)         # right edge -> apex
    xs = np.linspace(left_half[-1, 0], -left_half[-1, 0], 33)[1:-1]
    wall = np.column_stack([xs, np.zeros_like(xs)])
    outline = np.vstack([wall, right_half, left_half[1:]])
    gamma = Ta + ka ** 2 / 2
    return WallResult(omega_w=omega_w, v=v, energy=float(E), B=float(B), gamma=float(gamma),
                      dp=float(dp), area=2 * ahalf, k_detach=float(u[_K]), k_apex=float(ka),
                      height=float(-yJ), residual=resid,
                      outline=(_ro(outline),), shooting=tuple(float(x) for x in z))


# ----------------------------------------------------------------------------------------------
# 3. Cell of fixed area between two parallel plates y = +-h/2
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PlateResult:
    """Cell squeezed between the plates y = +-h/2 (D2 symmetric), area pi v, plate adhesion omega_w."""
    h: float
    v: float | None
    omega_w: float
    energy: float
    B: float                 # contact length on EACH plate
    gamma: float
    dp: float
    force: float             # F = -dE*/dh (> 0: the cell pushes the plates apart), force balance
    area: float
    k_detach: float          # = sqrt(2 omega_w)
    k_equator: float
    width: float             # equatorial width
    residual: float
    outline: tuple = field(repr=False, default=())
    shooting: tuple = field(repr=False, default=())  # converged shooting unknowns


def _plate_res(h, omega_w, v=None, dp_fixed=0.0):
    """Quarter free arc from the right equator point (tangent +y) to the top-right contact edge.

    unknowns z = [kE, TE, sq, dp]; at the edge theta = pi, k = sqrt(2 omega_w), y = h/2;
    contact half-length b = pi/2 - sq; area 4 A_quarter = pi v (or dp = dp_fixed)."""
    def fun(Z, ctx, sample=False):
        pi = ctx.pi
        m = Z.shape[1]
        kE, TE, sq, dp = Z
        u0 = _state(ctx, m, th=pi / 2, k=kE, nx=0 * TE, ny=TE)
        out = _piece(ctx, u0, sq, 1, dp, sample)
        u, smp = out if sample else (out, None)
        xJ, yJ = u[_X], u[_Y]
        b = pi / 2 - sq
        aq = u[_A] + yJ * (2 * b - xJ) / 2
        r = [u[_TH] - pi, u[_K] - ctx.sqrt(2 * ctx.const(omega_w)), yJ - ctx.const(h) / 2,
             dp - ctx.const(dp_fixed) if v is None else 4 * aq - pi * ctx.const(v)]
        res = np.array(r, dtype=object if ctx.mp else float)
        return res, dict(u=u, b=b, aq=aq, samples=smp, X=b - xJ)
    return fun


def _plate_stadium(omega_w):
    r = 1.0 / math.sqrt(2 * omega_w)
    return np.array([1 / r, 0.0, math.pi * r / 2, 0.0]), 2 * r


def plate_max_v(h):
    """Largest reduced area of a perimeter-2pi cell between plates at gap h < 2 (the stadium with
    semicircular caps of diameter h): v_max = h - h^2/4 (1 for h >= 2)."""
    return 1.0 if h >= 2 else h - h * h / 4


@functools.lru_cache(maxsize=None)
def _plate_z(h, v, omega_w):
    """Path: dp = 0 stadium at omega_w0 = max(omega_w, 1) (exact at h = sqrt(2/omega_w0)) ->
    continuation in h at dp = 0 -> pseudo-arclength continuation in v at fixed h ->
    continuation in omega_w at fixed (h, v)."""
    if v is not None and v >= plate_max_v(h):
        raise ValueError(f"infeasible: v = {v} exceeds the maximal v = h - h^2/4 = {plate_max_v(h):.6g}"
                         f" of a perimeter-2pi cell between plates at gap h = {h}")
    w0 = max(omega_w, 1.0)
    z, h0 = _plate_stadium(w0)
    z, J = _continuation(lambda hh: _plate_res(hh, w0), z, _linpath(h0, h, 0.05), p0=h0)
    if v is not None:
        _, info = _plate_res(h, w0)(z[:, None], _FLOAT)
        va = float(4 * info["aq"][0] / math.pi)
        z, J = _arclength(lambda vv: _plate_res(h, w0, vv), z, va, v)
    if w0 != omega_w:
        z, J = _continuation(lambda w: _plate_res(h, w, v), z, _linpath(w0, omega_w, 0.1), p0=w0)
    if math.pi / 2 - z[2] < 0:
        raise ShootingError("no contact with the plates on this branch (B < 0)")
    return z, J


@functools.lru_cache(maxsize=None)
def plate_cell(h, v, omega_w=0.0, mp_dps=None):
    """Cell of area pi v between plates at y = +-h/2 with plate adhesion omega_w (0: non-adhesive,
    the free arcs leave the plates tangentially with zero curvature).  v=None: dp = 0."""
    h, omega_w = float(h), float(omega_w)
    v = None if v is None else float(v)
    z, J = _plate_z(h, v, omega_w)
    fun = _plate_res(h, omega_w, v)
    res, info = fun(z[:, None], _FLOAT, sample=True)
    u = info["u"][:, 0]
    kE, TE, sq, dp = z
    b = math.pi / 2 - sq
    E = 4 * u[_E] - omega_w * 4 * b
    aq = float(info["aq"][0])
    X = float(info["X"][0])
    resid = float(np.max(np.abs(res)))
    if mp_dps:
        zm, (rm, im) = _refine_mp(fun, z, J, mp_dps)
        with mpmath.workdps(mp_dps):
            bm = mpmath.mp.pi / 2 - zm[2]
            E = float(4 * im["u"][_E, 0] - mpmath.mpf(omega_w) * 4 * bm)
            kE, TE, sq, dp = (float(x) for x in zm)
            b = float(bm)
            aq = float(im["aq"][0])
            X = float(im["X"][0])
            resid = float(max(abs(x) for x in rm[:, 0]))
    # vertical balance of the upper half (cut at the equator points): F = -2 (TE + dp X)
    F = -2 * (TE + dp * X)
    smp = info["samples"][:, :2]
    q = smp + np.array([X, 0.0])               # equator (X, 0) -> edge (b, h/2)
    xs = np.linspace(q[-1, 0], -q[-1, 0], 17)[1:-1]
    top = np.column_stack([xs, np.full_like(xs, q[-1, 1])])
    ql = _mirror(q, sx=-1.0)                   # (-b, h/2) -> (-X, 0)
    upper = np.vstack([q, top, ql])
    lower = _mirror(upper, sx=-1.0, sy=-1.0, reverse=False)
    outline = np.vstack([upper, lower[1:-1]])
    return PlateResult(h=h, v=v, omega_w=omega_w, energy=float(E), B=float(2 * b),
                       gamma=float(TE + kE ** 2 / 2), dp=float(dp), force=float(F), area=4 * aq,
                       k_detach=float(u[_K]), k_equator=float(kE), width=2 * X, residual=resid,
                       outline=(_ro(outline),), shooting=tuple(float(x) for x in z))


# ----------------------------------------------------------------------------------------------
# 4. Straight chain of three cells; two-cell variant without assuming a straight contact
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ChainResult:
    """Straight chain of three identical cells 0-1-2 along x (D2: mirrors in x and y).

    The contacts (1|2) and its mirror image (0|1) are curves solved for, not assumed straight.
    Per-cell tuples are ordered (cell 0, cell 1, cell 2); cells 0 and 2 are mirror images.
    """
    omega: float
    v: float | None
    energy: float
    energy_cell: tuple
    B: float                 # length of each contact
    gamma: tuple
    dp: tuple
    area: tuple
    k_detach: tuple          # free-arc curvature at the contact edge, own CCW orientation, per cell
    k_contact_edge: float    # contact curvature at its edge, in the middle cell's orientation
    k_contact_mid: float     # contact curvature at its midpoint (middle cell's orientation)
    contact_deviation: float  # max distance of the contact from its chord (> 0: bulges into cell 2)
    contact_force: float     # tangential force in the contact at its midpoint
    length: float            # pole-to-pole length of the chain
    residual: float
    outline: tuple = field(repr=False, default=())
    shooting: tuple = field(repr=False, default=())  # converged shooting unknowns


def _junction_res(omega, v=None, two_cells=False):
    """Residual for the right contact and the two free arcs leaving its upper edge J.

    unknowns z = [kM, g1, g2, b, q, dp1, dp2]:
      kM  contact curvature at its midpoint M (on the x axis; cell-1 orientation, tangent +y),
      g1, g2  line tensions of cell 1 (middle, or left in the two-cell variant) and cell 2 (right end),
      b   half contact length, q = k'(J) of cell 1's free arc, dp1, dp2 pressure multipliers.
    Pieces: contact M->J (K = 2, P = dp1 - dp2, N.t = g1 + g2 - omega - kM^2 at M, no shear);
    cell 1's free arc from J (cell-1 CCW, k = k_cJ + sqrt(omega), N.t = g1 - k^2/2, N.n = -q);
    cell 2's free arc from J to its pole, integrated reversed (P = -dp2, k = k_cJ - sqrt(omega),
    N = N_c - N_1 from the force balance at J).
    End conditions: cell 2 pole: theta = -pi/2, no shear, y = 0.  Middle cell top (chain):
    theta = pi, no shear.  Two-cell variant: cell 1 ends at its left pole, theta = 3 pi / 2, y = 0
    (its shear condition is implied by the horizontal force balance and only checked).
    """
    def fun(Z, ctx, sample=False):
        pi = ctx.pi
        m = Z.shape[1]
        kM, g1, g2, b, q, dp1, dp2 = Z
        so = ctx.sqrt(ctx.const(omega))
        TM = g1 + g2 - omega - kM * kM
        uc0 = _state(ctx, m, th=pi / 2, k=kM, nx=0 * kM, ny=TM)
        outc = _piece(ctx, uc0, b, 2, dp1 - dp2, sample)
        uc, smpc = outc if sample else (outc, None)
        th = uc[_TH]
        k1 = uc[_K] + so
        k2 = uc[_K] - so
        c, s = uc[_C], uc[_S]
        T1 = g1 - k1 * k1 / 2
        n1x = T1 * c - (-q) * s          # N1 = T1 t + (-q) n,  n = (-s, c)
        n1y = T1 * s + (-q) * c
        n2x = uc[_NX] - n1x
        n2y = uc[_NY] - n1y
        u1 = _state(ctx, m, x=uc[_X], y=uc[_Y], th=th, k=k1, nx=n1x, ny=n1y)
        u2 = _state(ctx, m, x=uc[_X], y=uc[_Y], th=th, k=k2, nx=n2x, ny=n2y)
        L1 = (pi - b) if two_cells else (pi / 2 - b)
        out1 = _piece(ctx, u1, L1, 1, dp1, sample)
        out2 = _piece(ctx, u2, pi - b, 1, -dp2, sample)
        e1, smp1 = out1 if sample else (out1, None)
        e2, smp2 = out2 if sample else (out2, None)
        # tension consistency of cell 2's arc (H = 0): holds by OB1, reported as a check
        h2 = _tdot(u2, n2x, n2y) - (g2 - k2 * k2 / 2)
        if two_cells:
            a1 = 2 * (uc[_A] + e1[_A])                  # cell 1 area (origin M on the axis)
            r = [e1[_TH] - 3 * pi / 2, e1[_Y]]
            shear1 = _ndot(e1, e1[_NX], e1[_NY])
        else:
            xT, yT = e1[_X], e1[_Y]
            a1 = 4 * (uc[_A] + e1[_A] - xT * yT / 2)
            r = [e1[_TH] - pi, _ndot(e1, e1[_NX], e1[_NY])]
            shear1 = r[1]
        a2 = -2 * (uc[_A] + e2[_A])
        r += [e2[_TH] + pi / 2, _ndot(e2, e2[_NX], e2[_NY]), e2[_Y]]
        if v is None:
            r += [dp1, dp2]
        else:
            r += [a1 - pi * ctx.const(v[0]), a2 - pi * ctx.const(v[1])]
        res = np.array(r, dtype=object if ctx.mp else float)
        return res, dict(uc=uc, e1=e1, e2=e2, a1=a1, a2=a2, TM=TM, h2=h2, shear1=shear1,
                         smpc=smpc, smp1=smp1, smp2=smp2, k1=k1, k2=k2)
    return fun


@functools.lru_cache(maxsize=None)
def _chain_z(omega, v):
    if v is None:
        # straight-contact guess: bead-like middle cell (semicircular free arcs of radius
        # 1/sqrt(omega)), doublet-like end cells; continuation in sqrt(omega) if Newton fails
        def guess(w):
            d = doublet(w)
            return np.array([0.0, w / 2, d.gamma[0],
                             0.5 * (math.pi * (1 - 1 / math.sqrt(w)) / 2 + d.B / 2), 0.0, 0.0, 0.0])
        try:
            return _newton(_junction_res(omega), guess(omega))
        except (ShootingError, np.linalg.LinAlgError):
            pass
        w0 = 1.21
        z, J = _newton(_junction_res(w0), guess(w0))
        path = [p ** 2 for p in _linpath(1.1, math.sqrt(omega), 0.1)]
        path[-1] = omega
        return _continuation(lambda w: _junction_res(w), z, path, p0=w0)
    z, _ = _chain_z(omega, None)
    v = v[0]
    _, info = _junction_res(omega)(z[:, None], _FLOAT)
    va = (float(info["a1"][0]) / math.pi, float(info["a2"][0]) / math.pi)
    # continuation in t: target areas (1 - t) * va + t * v
    return _continuation(lambda t: _junction_res(omega, ((1 - t) * va[0] + t * v,
                                                         (1 - t) * va[1] + t * v)),
                         z, _linpath(0.0, 1.0, 0.1), p0=0.0)


def _junction_pack(omega, v, z, J, fun, mp_dps, two_cells):
    res, info = fun(z[:, None], _FLOAT, sample=True)
    uc, e1, e2 = info["uc"][:, 0], info["e1"][:, 0], info["e2"][:, 0]
    kM, g1, g2, b, q, dp1, dp2 = z
    ec, ef1, ef2 = uc[_E], e1[_E], e2[_E]
    # residual: shooting residual, plus the implied conditions (tension of cell 2's arc, and in the
    # two-cell variant the dropped shear condition at the left pole)
    resid = float(max(np.max(np.abs(res)), abs(info["h2"][0]),
                      abs(info["shear1"][0]) if two_cells else 0.0))
    a1, a2 = float(info["a1"][0]), float(info["a2"][0])
    if mp_dps:
        zm, (rm, im) = _refine_mp(fun, z, J, mp_dps)
        with mpmath.workdps(mp_dps):
            ec, ef1, ef2 = (im[k][_E, 0] for k in ("uc", "e1", "e2"))
            bm = zm[3]
            if two_cells:
                E1 = float(2 * ef1 + ec - omega_mp(omega) * bm)
            else:
                E1 = float(4 * ef1 + 2 * ec - 2 * omega_mp(omega) * bm)
            E2 = float(2 * ef2 + ec - omega_mp(omega) * bm)
            kM, g1, g2, b, q, dp1, dp2 = (float(x) for x in zm)
            resid = float(max(abs(x) for x in rm[:, 0]))
            a1, a2 = float(im["a1"][0]), float(im["a2"][0])
    else:
        if two_cells:
            E1 = 2 * ef1 + ec - omega * b
        else:
            E1 = 4 * ef1 + 2 * ec - 2 * omega * b
        E2 = 2 * ef2 + ec - omega * b
    E1, E2 = float(E1), float(E2)
    smpc, smp1, smp2 = info["smpc"][:, :2], info["smp1"][:, :2], info["smp2"][:, :2]
    xJ = uc[_X]
    # deviation of the contact from its chord (the chord is the vertical line x = xJ)
    dv = smpc[:, 0] - xJ
    dev = float(dv[np.argmax(np.abs(dv))])          # > 0: midpoint right of the chord (into cell 2)
    shift = 0.0 if two_cells else -e1[_X]            # chain: middle cell top on the y axis
    P = np.array([shift, 0.0])
    contact_up = smpc + P                             # M -> J
    contact = np.vstack([_mirror(contact_up, sy=-1.0)[:-1], contact_up])   # J' -> M -> J
    f1 = smp1 + P                                     # J -> top (chain) / left pole (two cells)
    f2 = smp2 + P                                     # J -> right pole (reversed orientation)
    up2 = f2[::-1]                                    # right end cell, CCW upper half: pole -> J
    low2 = _mirror(up2, sy=-1.0)                      # J' -> pole
    cell2 = np.vstack([low2[:-1], up2, contact[::-1][1:-1]])
    kcJ = float(uc[_K])
    so = math.sqrt(omega)
    common = dict(omega=float(omega), B=float(2 * b), residual=resid,
                  shooting=tuple(float(x) for x in z))
    if two_cells:
        up1 = f1                                      # left cell, CCW upper half: J -> left pole
        low1 = _mirror(up1, sy=-1.0)                  # left pole -> J'
        cell1 = np.vstack([contact[:-1], up1, low1[1:]])
        return DoubletResult(v=None if v is None else float(v[0]), energy=E1 + E2,
                             energy_cell=(E1, E2), gamma=(float(g1), float(g2)),
                             dp=(float(dp1), float(dp2)), area=(a1, a2),
                             k_detach=(kcJ + so, -kcJ + so),
                             k_contact=float(max(abs(kM), abs(kcJ))), k_pole=float("nan"),
                             length=float(e2[_X] - e1[_X]), contact_force=float(info["TM"][0]),
                             outline=(_ro(cell1), _ro(cell2)), **common)
    q1 = np.vstack([contact_up[:-1], f1])             # M -> J -> top (x = 0)
    quarter_left = _mirror(q1, sx=-1.0)               # top -> J(left) -> M(left)
    upper = np.vstack([q1, quarter_left[1:]])
    lower = _mirror(upper, sy=-1.0)
    cell1 = np.vstack([lower[:-1], upper])
    cell0 = _mirror(cell2, sx=-1.0)
    return ChainResult(v=None if v is None else float(v[0]), energy=E1 + 2 * E2,
                       energy_cell=(E2, E1, E2), gamma=(float(g2), float(g1), float(g2)),
                       dp=(float(dp2), float(dp1), float(dp2)), area=(a2, a1, a2),
                       k_detach=(-kcJ + so, kcJ + so, -kcJ + so),
                       k_contact_edge=kcJ, k_contact_mid=float(kM), contact_deviation=dev,
                       contact_force=float(info["TM"][0]), length=float(2 * (e2[_X] + shift)),
                       outline=(_ro(cell0), _ro(cell1), _ro(cell2)), **common)


@functools.lru_cache(maxsize=None)
def chain3(omega, v=None, mp_dps=None):
    """Straight D2-symmetric chain of three identical cells, adhesion omega; v=None: dp = 0."""
    omega = float(omega)
    vv = None if v is None else (float(v), float(v))
    z, J = _chain_z(omega, vv)
    return _junction_pack(omega, vv, z, J, _junction_res(omega, vv), mp_dps, two_cells=False)


@functools.lru_cache(maxsize=None)
def doublet_junction_check(omega, v=None, mp_dps=None):
    """The doublet re-solved with the general three-piece junction (contact curvature, the two
    cells' tensions and pressures all free; only the y-mirror is imposed).  Must reproduce
    ``doublet`` with a straight contact; returns a DoubletResult (k_contact = max |contact
    curvature| found, k_pole = NaN)."""
    omega = float(omega)
    vv = None if v is None else (float(v), float(v))
    d = doublet(omega, None if v is None else float(v))
    # k'(J) of the left cell's free arc = -(k' at the end of the right cell's arc) = N.n there
    _, inf = _doublet_res(omega, None if v is None else float(v))(
        np.array(d.shooting)[:, None], _FLOAT)
    uJ = inf["u"]
    q0 = float(_ndot(uJ, uJ[_NX], uJ[_NY])[0])
    # start off the symmetric solution (contact curvature, shear, tensions and B perturbed)
    z0 = np.array([1e-4, d.gamma[0] + 1e-4, d.gamma[1] - 1e-4, d.B / 2 * (1 + 1e-4), q0 + 1e-4,
                   d.dp[0] + 1e-4, d.dp[1] - 1e-4])
    fun = _junction_res(omega, vv, two_cells=True)
    z, J = _newton(fun, z0)
    return _junction_pack(omega, vv, z, J, fun, mp_dps, two_cells=True)


def clear_caches():
    """Clear all lru caches (after changing SETTINGS)."""
    for f in (_doublet_free_z, _doublet_z, doublet, pulled_doublet, pulled_doublet_detachment,
              _pulled_march, pulled_doublet_peak_force,
              _wall_z, wall_cell, _plate_z, plate_cell, _chain_z, chain3, doublet_junction_check):
        f.cache_clear()
