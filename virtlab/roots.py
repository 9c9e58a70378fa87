"""The root finders of virtlab: a vectorised, bracketed, safeguarded Newton iteration, and a bracketed secant.

Every equation the lab solves in one unknown with a derivative at hand (spacing -> shape parameter, the
failure point, a force-free spacing) goes through :func:`bracketed_newton`; one without (an energy
difference of two computed states, a gap) through :func:`bracketed_secant`.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from .errors import SolverError
from .types import FloatArray


def bracketed_newton(
    residual: Callable[[FloatArray], tuple[FloatArray, FloatArray]],
    lower: FloatArray,
    upper: FloatArray,
    *,
    initial: FloatArray | None = None,
    tol: float = 1e-15,
    max_iter: int = 200,
    what: str = "root",
    residual_tol: float = 0.0,
) -> FloatArray:
    """Solve ``g(u) = 0`` elementwise for ``u`` in ``[lower, upper]``, where ``g`` changes sign.

    ``residual(u)`` returns ``(g, dg/du)``; ``initial`` is an optional first guess inside the bracket.  Newton steps that leave the current bracket are
    replaced by bisection, so the iteration always converges; it stops when the step is below
    ``tol * max(1, |u|)``, or ``|g| <= residual_tol`` (exactly zero by default: for a ``g`` computed with
    rounding noise, such as a force from an iterative solve, give the noise level).

    Raises
    ------
    SolverError
        if the bracket does not enclose a sign change or the iteration does not settle.
    """
    lo = np.array(lower, dtype=float, copy=True)
    hi = np.array(upper, dtype=float, copy=True)
    g_lo, _ = residual(lo)
    g_hi, _ = residual(hi)
    if np.any(np.sign(g_lo) * np.sign(g_hi) > 0):
        raise SolverError(f"{what}: the bracket does not enclose a solution")
    u = np.where(np.abs(g_lo) < np.abs(g_hi), lo, hi) if initial is None else np.clip(initial, np.minimum(lo, hi), np.maximum(lo, hi))
    for _ in range(max_iter):
        g, dg = residual(u)
        same_as_lo = np.sign(g) == np.sign(g_lo)
        lo = np.where(same_as_lo, u, lo)
        hi = np.where(same_as_lo, hi, u)
        with np.errstate(divide="ignore", invalid="ignore"):
            step = -g / dg
        trial = u + step
        inside = np.isfinite(trial) & (trial > np.minimum(lo, hi)) & (trial < np.maximum(lo, hi))
        new = np.where(inside, trial, 0.5 * (lo + hi))
        hit = np.abs(g) <= residual_tol
        done = (np.abs(new - u) <= tol * np.maximum(1.0, np.abs(u))) | hit
        u = np.where(hit, u, new)
        if np.all(done):
            return u
    g, _ = residual(u)
    raise SolverError(f"{what}: no convergence in {max_iter} iterations", residual=float(np.max(np.abs(g))))


def bracketed_secant(f: Callable[[float], float], lower: float, upper: float, f_lower: float, f_upper: float, *,
                     tol: float = 1e-7, max_iter: int = 30, what: str = "root") -> float:
    """Root of a scalar ``f`` in ``[lower, upper]`` with ``f_lower f_upper < 0``, without derivatives.

    The Illinois variant of the false position (superlinear, always bracketed): for functions that are
    expensive and have no derivative at hand, e.g. an energy difference between two computed states.
    """
    lo, hi, f_lo, f_hi = float(lower), float(upper), float(f_lower), float(f_upper)
    if f_lo * f_hi > 0:
        raise SolverError(f"{what}: the bracket does not enclose a sign change")
    side = 0
    x = lo
    for _ in range(max_iter):
        x = hi - f_hi * (hi - lo) / (f_hi - f_lo)
        fx = float(f(x))
        if fx * f_hi > 0:
            hi, f_hi = x, fx
            if side == 1:
                f_lo *= 0.5
            side = 1
        else:
            lo, f_lo = x, fx
            if side == -1:
                f_hi *= 0.5
            side = -1
        if abs(hi - lo) < tol or fx == 0:
            return x
    return x
