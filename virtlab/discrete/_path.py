"""The minimum-energy path between two stable states of one contact graph, and the saddle on it.

Two minima ``a`` and ``b`` of the same problem (same cells, contacts and loads) are joined by a string of
images on the constraint manifold ``g(x) = 0`` (the string method of E, Ren and Vanden-Eijnden, J. Chem. Phys.
126, 164103 (2007)), in the L2 metric ``G`` of the pieces (:func:`._stability.metric`, so the path does not
depend on the resolution):

* each inner image takes a downhill step: saddle-free Newton on the constraint manifold (the reduced Hessian's
  eigenvalues replaced by ``max(|mu|, floor)``, as in :func:`._descent.descend`), at most ``max_step`` in any
  unknown;
* the string is then redistributed to equal arclength (linear interpolation, each image projected back onto
  ``g = 0``), which undoes the motion along the path: what remains is the motion across it.  The force across
  the path (the natural gradient with its part along the upwind tangent removed) is reported as ``residual``;
  its floor is set by the tangent's discretisation error;
* every few sweeps the highest image is polished by Newton on the KKT system to a stationary state; it is taken
  as the saddle only if its index, counted in full, is 1 *and* descents from it along plus and minus its
  unstable mode reach ``a`` and ``b`` (one each).  Otherwise the highest image climbs from then on (below)
  and Newton is tried again.  The string only has to bring an image into Newton's basin of the saddle: the
  barrier is the Newton-converged saddle's energy (to the solver's tolerance), not an image's.

A sparse system (a large cluster) gets each image's steps from the KKT factorisation and the eigenpairs
below the floor by Lanczos (:func:`._descent.steps_at`), so the string has no size limit.

The barrier from ``a`` is ``E(saddle) - E(a)``.  A path on which cells would overlap, or a piece would vanish,
leaves the contact graph: it is refused (the barrier between minima of different graphs is not computed).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError, SolverError
from ._descent import _energy, _multipliers, descend, steps_at
from ._problem import State
from ._stability import metric, project_onto_constraints
from ._threads import one_thread
from ._topology import topology_of


@dataclass(frozen=True)
class EnergyPath:
    """A minimum-energy path from ``images[0]`` to ``images[-1]`` and the saddle on it."""

    images: tuple[State, ...]  # on the constraints; stationary only at the two ends
    arclength: np.ndarray  # in the metric G, from 0 at the first end
    energies: np.ndarray
    saddle: State  # stationary, index 1 (counted in full); it is one of the images
    iterations: int  # sweeps of the string
    residual: float  # largest force across the path (G-norm) at the last sweep: how near the images are to the true path

    @property
    def barrier(self) -> float:
        """The energy the first end must be given to cross to the second: ``E(saddle) - E(first)``."""
        return float(self.saddle.energy - self.images[0].energy)

    @property
    def barrier_back(self) -> float:
        return float(self.saddle.energy - self.images[-1].energy)

    @property
    def highest_image(self) -> float:
        return float(np.max(self.energies))


def _same_problem(a: State, b: State) -> None:
    pa, pb = a.problem, b.problem
    if pa is not pb and (pa.n_x != pb.n_x or pa.m != pb.m or pa.n_q != pb.n_q
                         or topology_of(pa.cluster).describe() != topology_of(pb.cluster).describe()):
        raise InputError("states", "the two states belong to different problems (contact graphs): a path between them "
                         "changes the graph, which this path does not do")
    if a.parameters.as_dict() != b.parameters.as_dict():
        raise InputError("states", "the two states are at different loads: a path joins states at one load")


def _norm(d: np.ndarray, w: np.ndarray) -> float:
    return float(np.sqrt(d @ (w * d)))


def _distance(x: np.ndarray, y: np.ndarray, w: np.ndarray) -> float:
    return _norm(x - y, w)


@one_thread
def minimum_energy_path(a: State, b: State, *, images: int = 13, max_iter: int = 200, floor: float = 0.1,
                        max_step: float = 0.01, newton_every: int = 10, settle: float = 1e-3, gap=None) -> EnergyPath:
    """The minimum-energy path between the stable states ``a`` and ``b`` of one problem, and its saddle.

    ``images``: points of the string, the two ends included; ``max_step``: the largest change of an unknown per sweep;
    ``newton_every``: sweeps between attempts at the saddle from the highest image; once it is found, the string
    settles on either side of it until its force across changes by less than ``settle`` (relative) per sweep.  ``gap``: a function of a state, the least distance between cells
    that may touch (e.g. :func:`least_gap`); an image at which it is negative stops the search.  Raises
    :class:`SolverError` when no saddle of index 1 joining the two is found within ``max_iter`` sweeps (the last
    string's highest image in ``err.state``, the reason in the message); :class:`IntermediateMinimum` when the string
    dips into a third stable state between them (in ``err.state``: the two are not nearest neighbours).
    """
    _same_problem(a, b)
    if isinstance(images, bool) or not isinstance(images, int) or images < 3:
        raise InputError("images", f"got {images!r}; the string needs at least 3 images (the two ends and one between)")
    if a.index != 0 or b.index != 0:
        raise SolverError(f"a minimum-energy path joins two minima; the ends have index {a.index} and {b.index}", state=a if a.index else b)
    pr, params = a.problem, a.parameters
    n = pr.n_x + pr.n_q
    xa, xb = a.z[:n].copy(), b.z[:n].copy()
    w = metric(a)
    if _distance(xa, xb, w) < 1e-8:
        raise InputError("states", "the two states are the same state: there is no path between them")

    def state_at(x: np.ndarray) -> State:
        lam = _multipliers(a, x)
        z = np.concatenate([x, lam])
        return State(pr, z, pr.parameters_from(z, params))

    def check(x: np.ndarray, overlap: bool = True) -> None:
        if np.min(x[pr.system.EL]) <= 1e-6:
            raise SolverError("the path shortens a piece to zero: it leaves the contact graph", state=state_at(x))
        if overlap and gap is not None:
            st = state_at(x)
            if gap(st) < 0:
                raise SolverError("cells overlap along the path: it leaves the contact graph", state=st)

    def redistribute(xs: list[np.ndarray]) -> list[np.ndarray]:
        seg = np.array([_distance(xs[i + 1], xs[i], w) for i in range(len(xs) - 1)])
        s = np.concatenate([[0.0], np.cumsum(seg)])
        targets = np.linspace(0.0, s[-1], len(xs))
        out = [xs[0]]
        for t in targets[1:-1]:
            j = min(int(np.searchsorted(s, t, side="right")) - 1, len(xs) - 2)
            f = (t - s[j]) / seg[j] if seg[j] > 0 else 0.0
            out.append(project_onto_constraints(a, (1.0 - f) * xs[j] + f * xs[j + 1], max_step=0.05))
        out.append(xs[-1])
        return out

    def sweep(xs: list[np.ndarray], pinned: int | None, climbing: bool) -> tuple[list[np.ndarray], float]:
        """One step of every inner image but ``pinned`` (which climbs if ``climbing``), then the redistribution
        (on either side of ``pinned``, which stays where it is); returns the images and the force across."""
        energies = [_energy(a, x) for x in xs]
        residual = 0.0
        moved = list(xs)
        for i in range(1, len(xs) - 1):
            x = xs[i]
            check(x, overlap=False)  # the gap (costly) is checked whenever Newton is tried, and on the final string
            st = steps_at(a, x, floor)
            up = xs[i + 1] if energies[i + 1] >= energies[i - 1] else xs[i - 1]
            tau = (up - x) if i != pinned else (xs[i + 1] - xs[i - 1])
            tau = tau / max(_norm(tau, w), 1e-300)
            residual = max(residual, _norm(st.natural - tau * (tau @ (w * st.natural)), w))
            if i == pinned:
                if not climbing:
                    continue
                if st.negatives == 1:
                    step = st.newton  # Newton towards the saddle: uphill along its one unstable direction
                else:  # downhill across the path, uphill along it (the climbing image's force, preconditioned)
                    step = st.saddle_free - 2.0 * tau * (tau @ (w * st.saddle_free))
            else:
                # the whole step, its part along the path too: the redistribution below undoes the motion along the
                # path (removing that part before the step instead makes the string unstable)
                step = st.saddle_free
            big = float(np.max(np.abs(step)))
            alpha = min(1.0, max_step / big) if big > 0 else 1.0
            moved[i] = project_onto_constraints(a, x + alpha * step, max_step=0.05)
        if pinned is None:
            return redistribute(moved), residual
        left, right = moved[: pinned + 1], moved[pinned:]
        return (redistribute(left) if len(left) >= 3 else left) + (redistribute(right) if len(right) >= 3 else right)[1:], residual

    def highest(xs: list[np.ndarray]) -> int:
        return 1 + int(np.argmax([_energy(a, x) for x in xs[1:-1]]))

    xs = redistribute([xa + t * (xb - xa) for t in np.linspace(0.0, 1.0, images)])
    residual = np.inf
    climbing = False
    saddle, failure = None, "no sweep was made"
    it = 0
    while it < max_iter and saddle is None:  # the string, until Newton from its highest image finds the saddle
        it += 1
        xs, residual = sweep(xs, highest(xs) if climbing else None, climbing)
        if it % newton_every == 0 or it == max_iter:
            for x in xs[1:-1]:
                check(x)
            _passes_another_minimum(xs, a, b, w, state_at)
            top = highest(xs)
            saddle, failure = _saddle_from(state_at(xs[top]), a, b, w)
            if saddle is None:
                climbing = True  # the highest image was not near enough: it climbs from now on
    if saddle is None:
        raise SolverError(f"no saddle of index 1 joining the two minima was found after {it} sweeps of the string "
                          f"(force across the path {residual:.3g}): {failure}", state=state_at(xs[highest(xs)]))
    # the saddle replaces the highest image and stays; the two halves of the string settle on either side of it
    xs[top] = saddle.z[:n]
    previous = np.inf
    while it < max_iter and abs(previous - residual) > settle * residual:
        it += 1
        previous = residual
        xs, residual = sweep(xs, top, False)
    for x in xs:
        check(x)
    energies = np.array([_energy(a, x) for x in xs])
    path_states = tuple([a] + [saddle if i == top else state_at(x) for i, x in enumerate(xs[1:-1], start=1)] + [b])
    arclength = np.concatenate([[0.0], np.cumsum([_distance(xs[i + 1], xs[i], w) for i in range(len(xs) - 1)])])
    return EnergyPath(path_states, arclength, energies, saddle, it, float(residual))


class IntermediateMinimum(SolverError):
    """The path between two minima passes a third one: there is no single saddle between them (join each to it)."""

    def __init__(self, state: State, image: int):
        self.image = image
        super().__init__(f"the path passes another stable state (E = {state.energy:.10g}, near image {image}): the two "
                         "minima are not nearest neighbours; join each of them to that state instead", state=state)


def _passes_another_minimum(xs: list[np.ndarray], a: State, b: State, w: np.ndarray, state_at) -> None:
    """Raise :class:`IntermediateMinimum` if the string dips between two higher parts of it into a third minimum."""
    energies = np.array([_energy(a, x) for x in xs])
    depth = 1e-6 * max(1.0, float(np.max(energies) - np.min(energies)))
    n = len(w)
    scale = _distance(a.z[:n], b.z[:n], w)
    for i in range(2, len(xs) - 2):
        if not (energies[i] < energies[i - 1] and energies[i] < energies[i + 1]):
            continue
        if min(np.max(energies[:i]), np.max(energies[i + 1:])) - energies[i] < depth:
            continue
        try:
            m = descend(state_at(xs[i]))
        except SolverError:
            continue
        if min(_distance(m.z[:n], a.z[:n], w), _distance(m.z[:n], b.z[:n], w)) > 1e-4 * scale:
            raise IntermediateMinimum(m, i)


def _saddle_from(image: State, a: State, b: State, w: np.ndarray) -> tuple[State | None, str]:
    """Newton on the KKT system from the string's highest image: the saddle if it is stationary, of index 1, and
    descents from it along plus and minus its unstable mode reach ``a`` and ``b`` (one each); else why not."""
    pr = a.problem
    try:
        saddle = pr.solve(image.z, a.parameters, tol=1e-10, max_iter=30)
    except SolverError as err:
        return None, f"Newton from the highest image did not converge ({err})"
    if saddle.index != 1:
        return None, f"Newton from the highest image reached a state of index {saddle.index}, not 1"
    n = len(w)
    mode = saddle.spectrum(1).modes[:, 0]
    mode = mode / max(float(np.max(np.abs(mode))), 1e-300)
    reached = []
    for sign in (1.0, -1.0):
        try:
            reached.append(descend(saddle, sign * mode, 0.02).z[:n])
        except SolverError as err:
            return None, f"a descent from the saddle found did not reach a minimum ({err})"
    scale = _distance(a.z[:n], b.z[:n], w)

    def near(x, st):
        return _distance(x, st.z[:n], w) < 1e-4 * scale

    if (near(reached[0], a) and near(reached[1], b)) or (near(reached[0], b) and near(reached[1], a)):
        return saddle, ""
    return None, "the saddle Newton reached from the highest image does not join the two minima (its descents reach other states)"
