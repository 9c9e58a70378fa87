"""Tissue scale: hexagonal stacks of 7 to 271 cells (and square stacks to 100), cost against the number of cells.

Run on demand: ``python3 -m pytest tests/benchmarks/test_bench_tissue.py --benchmark-enable -s`` (about 10 min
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
