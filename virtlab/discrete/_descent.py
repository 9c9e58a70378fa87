"""Descent to a stable state at fixed parameters: projected saddle-free Newton on the constraint manifold.

Newton on the KKT system converges to whatever stationary point is near, saddles included.  To reach the
*stable* state that an unstable one decays into (what a real sample does), this walks downhill in energy
on ``g(x) = 0`` instead:

* multipliers by least squares, ``lambda = argmin |grad E + J^T lambda|``;
* the reduced Hessian of the Lagrangian on the null space ``Z`` of ``J`` in the L2 metric ``G``
  (:func:`._stability.metric`; here a preconditioner of the step, not a reported number, so ``G`` itself rather
  than the spectrum's quotient by rigid motions), each eigenvalue ``mu`` replaced by ``max(|mu|, floor)`` (saddle-free Newton:
  negative directions are descended, not ascended).  The floor sets how fast a weakly unstable state is left:
  along an eigenvalue ``mu < 0`` the displacement grows by ``1 + |mu|/floor`` per step.  At 0.01 a kick from the
  3 x 3 stack just past its D4 pitchfork (``mu = -0.007``) needs 5 such steps, against 37 at 0.1; the step cap
  ``max_step`` bounds the steps along the nearly flat directions;
* a step ``dx = -Z U diag(1/|mu|) U^T Z^T grad L``, projected back onto the constraints, with backtracking
  on the energy.

A sparse system (a large cluster) takes the same step without the dense null space: the eigenpairs with
``mu < floor`` (every unstable one and the soft ones; :func:`._stability.lowest_modes`, Lanczos on the KKT
factorisation) are the only ones the floor changes, so the step is Newton's on the rest of the gradient (one
solve with that factorisation) plus ``-v (v^T grad L) / max(|mu|, floor)`` along each of them.  In exact
arithmetic it is the dense step, and no size limit applies.

Where the reduced Hessian is positive definite (index 0 from the KKT inertia, a sparse factorisation) the step
is Newton's, ``dx = -Z (Z^T H Z)^-1 Z^T grad L``, solved with that factorisation: no dense projection and no
eigenproblem (it is a descent direction there, and the backtracking keeps the energy falling).  Saddle-free
steps are taken only while the state is unstable.  Once the reduced gradient is small, Newton on the full KKT system
polishes the minimum; the result is returned only if its index (counted in full) is 0.  Free lattice
parameters of the problem are unknowns of the descent too (e.g. the spacing, for the least energy over R).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from ..errors import SolverError
from ._linalg import INERTIA_DENSE_LIMIT, factorize
from ._newton import initial_multipliers
from ._problem import State
from ._stability import lowest_modes, metric, null_space, project_onto_constraints
from ._threads import one_thread


PIECE_FLOOR = 1e-6  # a piece shorter than this during a descent has vanished (the state belongs to another contact graph)


class Touching(SolverError):
    """A descent that brings two free arcs into contact (the guard's gap would become negative)."""

    def __init__(self, state: State):
        super().__init__("the descent brings two cells into contact", state=state)


class VanishingPiece(SolverError):
    """A descent that shortens a piece to zero: the stable state it heads for has another contact graph."""

    def __init__(self, piece: int, state: State):
        self.piece = piece
        super().__init__(f"the descent shortens piece {piece} to zero length", state=state)


def _reduced(state_like: State, x: np.ndarray, lam: np.ndarray, ev=None):
    """``(grad L, Z, mu, u)``: the eigenpairs of the reduced Hessian at ``(x, lam)`` (``ev`` its evaluation, if made)."""
    pr, params = state_like.problem, state_like.parameters
    if ev is None:
        ev = pr.evaluate(np.concatenate([x, lam]), params)
    grad = ev.residual[: len(x)]
    jac = ev.constraint_jacobian
    jac = jac.toarray() if sp.issparse(jac) else np.asarray(jac)
    hess = ev.hessian
    z = null_space(jac)
    st = State(pr, np.concatenate([x, lam]), params)
    hr = z.T @ hess @ z
    gr = z.T @ (metric(st)[:, None] * z)
    try:
        mu, u = sla.eigh(0.5 * (hr + hr.T), 0.5 * (gr + gr.T))
    except np.linalg.LinAlgError:
        raise SolverError("the descent reached a degenerate state (a piece length near zero)") from None
    return grad, z, mu, u


def _factor_and_index(ev, m: int):
    """The KKT factorisation at an evaluation and the index from it (None where either is not to be had)."""
    try:
        factor = factorize(ev.matrix())
    except SolverError:
        return None, None
    try:
        return factor, factor.constrained_index(m)
    except SolverError:
        return factor, None


def _sparse_saddle_free(factor, ev, g: np.ndarray, grad: np.ndarray, index: int | None, floor: float) -> tuple[np.ndarray, int]:
    """``(step, index)``: the saddle-free step ``-sum_i v_i (v_i^T grad) / max(|mu_i|, floor)`` of a sparse system: Newton's
    solve on the gradient less its part along the pairs below ``floor`` (metric ``g``), those pairs' part by their
    eigenvalues.  Where the inertia does not decide the index (an eigenvalue near zero), the pairs below ``floor``
    come from the pencil shifted by ``floor``, ``H - floor G``, whose index (far from any eigenvalue) says how many."""
    n = len(grad)
    if index is None:
        shift = np.concatenate([g, np.zeros(factor.size - n)])
        shifted = factorize(ev.matrix() - floor * sp.diags(shift))
        below = shifted.constrained_index(factor.size - n)
        mu, v = lowest_modes(shifted, n, lambda w: g * w, below, count=below)
        mu = mu + floor
    else:
        mu, v = lowest_modes(factor, n, lambda w: g * w, index, below=floor)
    c = v.T @ grad
    rest = factor.solve(np.concatenate([-(grad - g * (v @ c)), np.zeros(factor.size - n)]))[:n]
    rest -= v @ (v.T @ (g * rest))  # the low pairs' part of the solve is rounding only
    return rest - v @ (c / np.maximum(np.abs(mu), floor)), int(np.count_nonzero(mu < 0))


def _sparse_route(factor, index: int | None, size: int) -> bool:
    """Whether the step comes from the sparse factorisation and Lanczos: a sparse KKT matrix that factorised, whose
    index is known or which is too large for the dense fallback (its undecided index then comes from the shifted pencil)."""
    return factor is not None and factor.sparse and (index is not None or size > INERTIA_DENSE_LIMIT)


def _dense_allowed(state_like: State, x: np.ndarray, lam: np.ndarray, ev) -> None:
    """A sparse system falls back on the dense eigenproblem only where its KKT matrix did not factorise (singular:
    at a bifurcation) or its index is not decided (a rank-deficient Jacobian), and only if it is small enough for
    dense algebra (:data:`._linalg.INERTIA_DENSE_LIMIT` rows; the dense inertia decides the index up to that size,
    so there an undecided index means a degenerate Jacobian)."""
    if sp.issparse(ev.constraint_jacobian) and state_like.problem.size > INERTIA_DENSE_LIMIT:
        raise SolverError(f"the KKT matrix is singular here (a bifurcation, or degenerate constraints) and the system has "
                          f"{state_like.problem.size} rows, too many for the dense eigenproblem: no descent step",
                          state=State(state_like.problem, np.concatenate([x, lam]), state_like.parameters))


def _step(state_like: State, x: np.ndarray, lam: np.ndarray, ev, floor: float, newton: bool):
    """``(grad L, step, stable)`` at ``(x, lam)`` (``ev`` the evaluation there): Newton's on the tangent space where the
    reduced Hessian is positive definite (index 0 from the KKT inertia) and ``newton``, else the saddle-free step
    (dense, or by the low eigenpairs for a sparse system)."""
    pr = state_like.problem
    n = len(x)
    grad = ev.residual[:n]
    factor, index = _factor_and_index(ev, pr.m)
    if newton and index == 0:
        try:
            return grad, factor.solve(np.concatenate([-grad, np.zeros(pr.m)]))[:n], True
        except SolverError:
            pass
    if _sparse_route(factor, index, pr.size):
        g = metric(State(pr, np.concatenate([x, lam]), state_like.parameters))
        try:
            step, negatives = _sparse_saddle_free(factor, ev, g, grad, index, floor)
        except SolverError as err:
            raise SolverError(f"no descent step: {err}", state=State(pr, np.concatenate([x, lam]), state_like.parameters)) from None
        return grad, step, negatives == 0
    _dense_allowed(state_like, x, lam, ev)
    grad, z, mu, u = _reduced(state_like, x, lam, ev)
    coef = (u.T @ (z.T @ grad)) / np.maximum(np.abs(mu), floor)
    return grad, -z @ (u @ coef), bool(np.min(mu) > 0)


@dataclass(frozen=True)
class Steps:
    """The steps on the constraint manifold at one point (the string method's images): all tangent to ``g = 0``."""

    grad: np.ndarray  # of the Lagrangian, least-squares multipliers
    natural: np.ndarray  # steepest descent in the metric G: -Z (Z^T G Z)^-1 Z^T grad
    saddle_free: np.ndarray  # -Z U diag(1/max(|mu|, floor)) U^T Z^T grad
    newton: np.ndarray  # -Z (Z^T H Z)^-1 Z^T grad
    negatives: int  # the index at this point


def steps_at(state_like: State, x: np.ndarray, floor: float) -> Steps:
    """:class:`Steps` at ``x`` (dense eigenpairs for a small system; for a sparse one the KKT factorisation, the
    pairs below ``floor`` by Lanczos and one factorisation of ``[[G, J^T], [J, 0]]`` for the natural gradient)."""
    pr = state_like.problem
    lam = _multipliers(state_like, x)
    ev = pr.evaluate(np.concatenate([x, lam]), state_like.parameters)
    n = len(x)
    grad = ev.residual[:n]
    factor, index = _factor_and_index(ev, pr.m) if sp.issparse(ev.constraint_jacobian) else (None, None)
    if _sparse_route(factor, index, pr.size):
        g = metric(State(pr, np.concatenate([x, lam]), state_like.parameters))
        jac = sp.csr_matrix(ev.constraint_jacobian)
        natural = factorize(sp.bmat([[sp.diags(g), jac.T], [jac, None]], format="csc")).solve(
            np.concatenate([-grad, np.zeros(pr.m)]))[:n]
        newton = factor.solve(np.concatenate([-grad, np.zeros(pr.m)]))[:n]
        saddle_free, negatives = _sparse_saddle_free(factor, ev, g, grad, index, floor)
        return Steps(grad, natural, saddle_free, newton, negatives)
    _dense_allowed(state_like, x, lam, ev)
    grad, z, mu, u = _reduced(state_like, x, lam, ev)
    rg = u.T @ (z.T @ grad)  # the reduced gradient in the G-orthonormal eigenbasis
    return Steps(grad, -z @ (u @ rg), -z @ (u @ (rg / np.maximum(np.abs(mu), floor))), -z @ (u @ (rg / mu)), int(np.sum(mu < 0)))


def _multipliers(state_like: State, x: np.ndarray) -> np.ndarray:
    """The least-squares multipliers at ``x`` (sparse normal equations for a large cluster, as Newton's start)."""
    return initial_multipliers(state_like.problem, x, state_like.parameters)


def _energy(state_like: State, x: np.ndarray) -> float:
    pr = state_like.problem
    return pr.evaluate(np.concatenate([x, np.zeros(pr.m)]), state_like.parameters).energy


@one_thread
def descend(state: State, direction: np.ndarray | None = None, eps: float = 0.0, *, floor: float = 0.01, max_step: float = 0.1,
            max_iter: int = 300, polish_at: float = 1e-5, tol: float = 1e-11, gap=None, touch: float = 1e-8,
            newton: bool = True) -> State:
    """The stable state reached downhill from ``state`` (optionally kicked by ``eps * direction`` first).

    ``direction`` is over the curve unknowns and the free lattice parameters.  Raises SolverError when no
    stable state is reached (the last state is in ``err.state``); :class:`VanishingPiece` when a piece is
    shortened to zero.  ``gap``: a function of a state, the least distance between cells that may touch; a
    step that would make it negative is shortened, and when the cells come within ``touch`` of each other
    :class:`Touching` is raised with the state there (the caller attaches them and descends on).  ``newton=False``
    keeps every step saddle-free (no Newton steps where the reduced Hessian is positive definite): slower, and it
    travels further from a large kick, which the search for other minima wants (with ``floor=0.1`` it reaches the
    neighbouring copy of the 7-cell stack's D1 state at v = 0.97 from a kick of 0.6, where Newton steps return
    to the kicked state's own minimum).
    """
    pr = state.problem
    n = pr.n_x + pr.n_q
    x = state.z[:n].copy()
    if direction is not None and eps:
        kick = eps * np.asarray(direction, dtype=float)
        ell = pr.system.EL
        while np.any(x[ell] + kick[ell] <= 0.5 * x[ell]):  # a kick never more than halves a piece
            kick *= 0.5
        x = x + kick
    x = project_onto_constraints(state, x, max_step=0.05)
    energy = _energy(state, x)
    stalled = 0
    last = None
    polished_at = -10
    ell_idx = pr.system.EL
    for it in range(max_iter):
        lam = _multipliers(state, x)
        shortest = int(np.argmin(x[ell_idx]))
        if x[ell_idx][shortest] < PIECE_FLOOR:
            raise VanishingPiece(shortest, State(pr, np.concatenate([x, lam]), pr.parameters_from(np.concatenate([x, lam]), state.parameters)))
        ev = pr.evaluate(np.concatenate([x, lam]), state.parameters)
        grad, dy, stable = _step(state, x, lam, ev, floor, newton)
        last = State(pr, np.concatenate([x, lam]), pr.parameters_from(np.concatenate([x, lam]), state.parameters))
        gnorm = float(np.max(np.abs(grad)))
        if stable and (gnorm < polish_at or (gnorm < 1e-2 and stalled >= 3)) and it - polished_at >= 5:
            polished_at = it
            polished = _polish(last, tol)
            if polished is not None:
                return polished
        big = float(np.max(np.abs(dy)))
        alpha = min(1.0, max_step / big) if big > 0 else 1.0
        while True:
            try:
                x_new = project_onto_constraints(state, x + alpha * dy, max_step=0.05)
                e_new = _energy(state, x_new)
                if e_new <= energy + 1e-14 * max(1.0, abs(energy)):
                    if gap is None or gap(State(pr, np.concatenate([x_new, lam]), state.parameters)) >= 0:
                        break
                    # downhill, but two cells would overlap: the state where they just touch ends the descent
                    raise Touching(_touching(state, x, dy, alpha, lam, gap, touch))
            except (Touching, VanishingPiece):
                raise
            except SolverError:
                pass
            alpha *= 0.5
            if alpha < 1e-9:
                polished = _polish(last, tol)
                if polished is not None:
                    return polished
                raise SolverError(f"descent stalled at E = {energy:.10g} without reaching a stable state", state=last)
        stalled = stalled + 1 if energy - e_new < 1e-12 * max(1.0, abs(energy)) else 0
        x, energy = x_new, e_new
        if stalled >= 30:
            break
    polished = _polish(last, tol) if last is not None else None
    if polished is not None:
        return polished
    raise SolverError(f"descent did not reach a stable state (E = {energy:.10g})", state=last)


def _touching(state: State, x: np.ndarray, dy: np.ndarray, alpha: float, lam: np.ndarray, gap, touch: float) -> State:
    """Bisection on the step length for the point where ``gap`` reaches zero (to ``touch``)."""
    pr = state.problem
    lo, hi = 0.0, alpha
    best = State(pr, np.concatenate([x, lam]), state.parameters)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        xm = project_onto_constraints(state, x + mid * dy, max_step=0.05)
        st = State(pr, np.concatenate([xm, lam]), state.parameters)
        g = gap(st)
        if g >= 0:
            lo, best = mid, st
            if g <= touch:
                break
        else:
            hi = mid
        if hi - lo < 1e-14:
            break
    return best


def _polish(state: State, tol: float) -> State | None:
    """Newton on the KKT system from a near-minimum; the result only if it is stable."""
    try:
        out = state.problem.solve(state.z, state.parameters, tol=tol, max_iter=12)
    except SolverError:
        return None
    return out if out.index == 0 else None
