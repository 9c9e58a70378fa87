"""Run the small dense linear algebra of the discrete solver on one BLAS thread.

The KKT matrices are a few hundred rows: a multi-threaded OpenBLAS gains nothing there and,
on a shared machine, loses an order of magnitude to thread contention.  This finds the
OpenBLAS copies loaded by numpy/scipy (as threadpoolctl does) and limits them while the solver
runs; where none is found it does nothing.
"""

from __future__ import annotations

import ctypes
from contextlib import contextmanager
from functools import wraps

_SETTERS = ("scipy_openblas_set_num_threads64_", "scipy_openblas_set_num_threads", "openblas_set_num_threads64_", "openblas_set_num_threads")
_GETTERS = ("scipy_openblas_get_num_threads64_", "scipy_openblas_get_num_threads", "openblas_get_num_threads64_", "openblas_get_num_threads")
_LIBS: list | None = None


def _libraries() -> list:
    global _LIBS
    if _LIBS is None:
        _LIBS = []
        try:
            with open("/proc/self/maps") as fh:
                paths = sorted({line.split()[-1] for line in fh if "openblas" in line.lower() and ".so" in line})
        except OSError:
            paths = []
        for path in paths:
            if not path.startswith("/"):
                continue
            try:
                lib = ctypes.CDLL(path)
            except OSError:
                continue
            setter = next((getattr(lib, n) for n in _SETTERS if hasattr(lib, n)), None)
            getter = next((getattr(lib, n) for n in _GETTERS if hasattr(lib, n)), None)
            if setter is not None and getter is not None:
                getter.restype = ctypes.c_int
                _LIBS.append((setter, getter))
    return _LIBS


def one_thread(method):
    """Decorator: run ``method`` inside :func:`single_blas_thread`."""

    @wraps(method)
    def wrapper(*args, **kwargs):
        with single_blas_thread():
            return method(*args, **kwargs)

    return wrapper


@contextmanager
def single_blas_thread():
    libs = _libraries()
    previous = [getter() for _, getter in libs]
    for setter, _ in libs:
        setter(1)
    try:
        yield
    finally:
        for (setter, _), n in zip(libs, previous):
            setter(n)
