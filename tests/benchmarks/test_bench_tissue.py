"""Tissue scale: hexagonal stacks of 7 to 271 cells and square stacks of 9 to 400, cost against the number of cells,
and stacks between plates.

Run on demand: ``python3 -m pytest tests/benchmarks/test_bench_tissue.py --benchmark-enable -s`` (about 8 min
here).  For each cluster: the direct start (one fixed-area Newton from the cut circles, ``cluster_start(volume=)``),
one load step (Newton from the state at v = 0.985 to v = 0.984, the cost of a relaxation along a path) and the
index (counted in full from the sparse augmented Hessian).  Reported: seconds, Newton iterations, KKT rows and
the fitted exponent of time against cells; asserted: every state stable and the step's exponent below 2
(a dense factorisation would be 3).
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from tests.benchmarks._timing import best_of

V0, V1, OMEGA, ORDER = 0.985, 0.984, 4.0, 8


def _measure(arr) -> dict:
    from virtlab.discrete import Parameters, cluster_start

    t = time.perf_counter()
    st = cluster_start(arr, OMEGA, ORDER, volume=V0)
    t_start = time.perf_counter() - t
    pr, params = st.problem, Parameters(adhesion=OMEGA, volume=V1)
    step = best_of(lambda: pr.solve(st.z, params), 2)
    relaxed = pr.solve(st.z, params)
    t = time.perf_counter()
    index = pr.state(relaxed.z, relaxed.parameters).index
    t_index = time.perf_counter() - t
    return {"cells": arr.cells, "rows": len(st.z), "start_s": t_start, "start_iterations": st.iterations, "step_s": step,
            "step_iterations": relaxed.iterations, "index_s": t_index, "index": index, "start_index": st.index}


@pytest.mark.benchmark(group="tissue-scale")
def test_hexagonal_stacks_to_271_cells_relax_in_about_linear_time(benchmark):
    from virtlab.discrete import hexagonal_stack

    rows = [_measure(hexagonal_stack(r)) for r in (1, 2, 3, 4, 6, 9)]
    benchmark.pedantic(lambda: None, rounds=1, iterations=1)
    cells = np.array([r["cells"] for r in rows], float)
    fit = {k: float(np.polyfit(np.log(cells[1:]), np.log([r[k] for r in rows[1:]]), 1)[0]) for k in ("start_s", "step_s", "index_s")}
    benchmark.extra_info.update({"rows": rows, "exponents": fit})
    for r in rows:
        print(r)
    print("exponents", fit)
    assert all(r["index"] == 0 and r["start_index"] == 0 for r in rows)
    assert fit["step_s"] < 2.0, fit  # sparse LU of a 2D mesh: n^1.5 at best (nested dissection); dense: 3


@pytest.mark.benchmark(group="tissue-scale")
def test_square_stacks_to_400_cells(benchmark):
    """k x k square stacks, k = 3 ... 20, the same measurements.  Started at v = 0.985: nearer v = 1 the cut circles
    are close to the equilibrium (at v = 0.95 Newton from them fails from 14 x 14 cells on, stalling at a residual
    of 5e-2; the 10 x 10 stack is the largest that starts there).  The load step's Newton iterations grow with the
    stack (4 at 9 cells, 17 at 196 and 400), so the exponent asserted is that of one iteration."""
    from virtlab.discrete import square_stack

    rows = [_measure(square_stack(k)) for k in (3, 5, 10, 14, 20)]
    benchmark.pedantic(lambda: None, rounds=1, iterations=1)
    for r in rows:
        r["iteration_s"] = r["step_s"] / r["step_iterations"]
    cells = np.array([r["cells"] for r in rows], float)
    keys = ("start_s", "step_s", "iteration_s", "index_s")
    fit = {k: float(np.polyfit(np.log(cells[1:]), np.log([r[k] for r in rows[1:]]), 1)[0]) for k in keys}
    benchmark.extra_info.update({"rows": rows, "exponents": fit})
    for r in rows:
        print(r)
    print("exponents", fit)
    assert all(r["index"] == 0 and r["start_index"] == 0 for r in rows)
    assert fit["iteration_s"] < 2.0, fit  # sparse LU of a 2D mesh: n^1.5 at best; dense: 3


def _compress(arr) -> dict:
    """A stack (an arrangement, e.g. ``hexagonal_stack(9)`` or ``square_stack(20)``; direct start at v = 0.985) between
    adhesive plates (omega_w = 4) closing in from 0.2 % outside it to 1 % strain: the cells touch the plates (located
    contact events) and zip on."""
    from virtlab.discrete import StopReason, extent, follow, plates, with_walls, cluster_start

    st = cluster_start(arr, OMEGA, ORDER, volume=V0)
    t = time.perf_counter()
    (_, _, y0), (_, _, y1) = extent(st, (0.0, 1.0))
    h0 = y1 - y0
    walled = with_walls(st, plates(0.5 * (y0 + y1)), gap=1.002 * h0, wall_adhesion=OMEGA)
    path = follow(walled, "gap", [0.995 * h0, 0.99 * h0], topology="free")
    return {"cells": arr.cells, "seconds": time.perf_counter() - t, "reached": path.stop.reason == StopReason.REACHED,
            "indices": [bp.state.index for bp in path.targets], "events": len(path.transitions)}


@pytest.mark.benchmark(group="tissue-scale")
def test_hexagonal_stacks_between_plates(benchmark):
    """19 and 37 cells compressed to 1 % strain between adhesive plates; every target state stable.  (61, 127 and
    271 cells, ``_compress(hexagonal_stack(rings))`` with rings = 4, 6 and 9, and the 20 x 20 square stack,
    ``_compress(square_stack(20))``, are in the README.)  Each size meets two events, one per
    plate (a row of cells touching a plate together attaches in one event); the time goes into the relaxations
    after them and the continuation's sparse factorisations."""
    from virtlab.discrete import hexagonal_stack

    rows = [_compress(hexagonal_stack(r)) for r in (2, 3)]
    benchmark.pedantic(lambda: None, rounds=1, iterations=1)
    benchmark.extra_info.update({"rows": rows})
    for r in rows:
        print(r)
    assert all(r["reached"] and r["indices"] == [0, 0] for r in rows)


def _descent_steps(k: int) -> dict:
    """One saddle-free descent step on a k x k square stack (kicked off its stable state at v = 0.985, so the
    gradient is not zero; every pair below the floor altered), by the sparse engine (Lanczos on the KKT factorisation)
    and by the dense formula ``-Z U diag(1/max(|mu|, floor)) U^T Z^T grad L`` (QR null space, dense eigh) as
    the baseline.  Reaches inside (``_descent``): the step is not public."""
    import scipy.linalg as sla

    from virtlab.discrete import cluster_start, project_onto_constraints, square_stack
    from virtlab.discrete._descent import _multipliers, _step

    st = cluster_start(square_stack(k), OMEGA, ORDER, volume=V0)
    pr = st.problem
    n = pr.n_x + pr.n_q
    kick = np.random.default_rng(1).standard_normal(n)
    x = project_onto_constraints(st, st.z[:n] + 1e-3 * kick / np.max(np.abs(kick)))
    lam = _multipliers(st, x)
    ev = pr.evaluate(np.concatenate([x, lam]), st.parameters)
    sparse_s = best_of(lambda: _step(st, x, lam, ev, 0.1, False), 2)
    _, step, _ = _step(st, x, lam, ev, 0.1, False)

    def dense():
        jac = ev.constraint_jacobian.toarray()
        q, _ = np.linalg.qr(jac.T, mode="complete")
        z = q[:, jac.shape[0]:]
        g = np.concatenate([pr.system.metric(x), np.ones(pr.n_q)])
        mu, u = sla.eigh(z.T @ (ev.hessian @ z), z.T @ (g[:, None] * z))
        grad = ev.residual[:n]
        return -z @ (u @ ((u.T @ (z.T @ grad)) / np.maximum(np.abs(mu), 0.1))), int(np.sum(mu < 0.1))

    t = time.perf_counter()
    ref, low = dense()
    dense_s = time.perf_counter() - t
    return {"cells": k * k, "unknowns": n, "pairs_below_floor": low, "sparse_s": sparse_s, "dense_s": dense_s,
            "ratio": dense_s / sparse_s, "difference": float(np.max(np.abs(step - ref)) / np.max(np.abs(ref)))}


@pytest.mark.benchmark(group="tissue-scale")
def test_the_sparse_descent_step_against_the_dense_one(benchmark):
    """The descent's saddle-free step (floor 0.1, as the search for other minima) on 5 x 5, 7 x 7 and 9 x 9 stacks: the sparse
    engine against the dense eigenproblem it replaces, in the same run.  The dense cost grows as n^3 and needs n^2
    memory (above 12 000 unknowns, 271 cells, it was refused); the sparse one as the factorisation and the number
    of pairs below the floor."""
    rows = [_descent_steps(k) for k in (5, 7, 9)]
    benchmark.pedantic(lambda: None, rounds=1, iterations=1)
    benchmark.extra_info.update({"rows": rows})
    for r in rows:
        print(r)
    assert all(r["difference"] < 1e-8 for r in rows)
    assert rows[-1]["ratio"] > rows[0]["ratio"]  # the gain grows with the cluster
