"""How the flight software is compiled: one decorator for every function of the onboard loop.

The onboard software, the sensor truth models and the flight loop are written once, as
numba-compilable Python over float arrays (docs/design.md, "One flight software"). Compiled, they
fly the campaigns; run uncompiled (``NUMBA_DISABLE_JIT=1`` for a whole process, as poliastro
does for its tests, or ``.py_func`` of one function) the same source is the readable reference
that a debugger steps through and that coverage measures.

``error_model="numpy"``: a division by zero gives inf/NaN as in numpy, not an exception, so the
compiled and the uncompiled code take the same branches; no ``fastmath``: the operations run in
the order written, bit for bit the same in both modes.
"""

from __future__ import annotations

import numba


def flight_function(func=None, **options):
    """``numba.njit(cache=True, error_model="numpy", **options)``, usable with or without call."""
    def wrap(f):
        return numba.njit(cache=True, error_model="numpy", **options)(f)
    return wrap(func) if func is not None else wrap
