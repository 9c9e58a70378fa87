"""Speed of the analytic cell against a plain scipy.integrate.quad implementation, in the same run.

Each benchmark relaxes a 200-point curve from 10 % compression to failure.  The baseline is
timed in the same test with the same clock, so the asserted figure is a ratio, not a time.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from virtlab import analytic

from .quad_baseline import curve as quad_curve
from ._timing import best_of

OMEGA = 4.0
NEIGHBOURS = {"chain": 2, "square": 4, "hexagonal": 6}


def _spacings(lattice: str) -> np.ndarray:
    r0 = analytic.equilibrium(lattice, OMEGA).spacing[0]
    r_fail = analytic.failure(lattice, OMEGA).spacing[0]
    r_start = max(0.9 * r0, analytic.compressed_limit(lattice) + 0.5 * (r0 - analytic.compressed_limit(lattice)))
    return np.linspace(r_start, r_fail * (1 - 1e-9), 200)



@pytest.mark.parametrize("lattice", list(NEIGHBOURS))
def test_analytic_curve_is_50x_faster_than_quad_at_1e10(benchmark, lattice):
    spacings = _spacings(lattice)
    benchmark.group = f"200-point curve, {lattice}"
    ours = benchmark(analytic.states_at_spacing, lattice, OMEGA, spacings)
    ref = quad_curve(NEIGHBOURS[lattice], OMEGA, spacings)
    for key in ("energy", "contact_length", "height"):
        scale = np.maximum(np.abs(ref[key]), 1.0)
        assert np.max(np.abs(getattr(ours, key) - ref[key]) / scale) <= 1e-10, key

    t_ours = best_of(lambda: analytic.states_at_spacing(lattice, OMEGA, spacings), repeats=5)
    t_quad = best_of(lambda: quad_curve(NEIGHBOURS[lattice], OMEGA, spacings), repeats=1)
    ratio = t_quad / t_ours
    benchmark.extra_info.update({"quad_seconds": t_quad, "virtlab_seconds": t_ours, "speedup": ratio})
    print(f"\n{lattice}: virtlab {t_ours * 1e3:.2f} ms, quad {t_quad * 1e3:.0f} ms, speed-up {ratio:.0f}x")
    assert ratio >= 50
