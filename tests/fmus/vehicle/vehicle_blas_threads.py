"""Test support: run BLAS single-threaded inside a block (the FE models here are a few hundred DOFs).

On a loaded 2-core machine OpenBLAS's worker threads made the eigen-solves and products of the
flexible bogie 10-25x slower (0.13 s -> 3.2 s per model build); one thread is never slower at these
sizes. Finds every OpenBLAS already loaded in this process (numpy's and scipy's) through
/proc/self/maps and calls its set_num_threads; restores the previous count afterwards. A no-op where
that is not possible.
"""
from __future__ import annotations

import contextlib
import ctypes


def _openblas_controls():
    controls = []
    try:
        paths = {line.split()[-1] for line in open("/proc/self/maps") if "openblas" in line.lower() and "/" in line}
    except OSError:
        return controls
    for path in sorted(paths):
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for prefix in ("scipy_openblas", "openblas"):
            for suffix in ("64_", "_64_", ""):
                try:
                    setter = getattr(lib, f"{prefix}_set_num_threads{suffix}")
                    getter = getattr(lib, f"{prefix}_get_num_threads{suffix}")
                except AttributeError:
                    continue
                getter.restype = ctypes.c_int
                controls.append((setter, getter))
                break
            else:
                continue
            break
    return controls


@contextlib.contextmanager
def single_blas_thread():
    controls = _openblas_controls()
    previous = [getter() for _, getter in controls]
    try:
        for setter, _ in controls:
            setter(1)
        yield
    finally:
        for (setter, _), n in zip(controls, previous):
            setter(n)
