"""Suite-wide collection rules: timing benchmarks run only on request.

``tests/benchmarks`` asserts speed ratios (virtlab against a scipy baseline, a warm start
against a cold one).  Those are measurements, not pass/fail facts of the default suite, and a
busy machine can break them; they run with ``python3 -m pytest tests/benchmarks --benchmark-enable``.
"""

from __future__ import annotations

from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parent / "benchmarks"


def pytest_collection_modifyitems(config, items):
    if config.getoption("benchmark_enable", default=False):
        return
    skip = pytest.mark.skip(reason="timing benchmark: run with --benchmark-enable")
    for item in items:
        if BENCHMARKS in Path(str(item.fspath)).resolve().parents:
            item.add_marker(skip)
