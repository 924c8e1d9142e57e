"""Keep numba's on-disk cache of the flight loop true to the sources it was compiled from.

numba's cache checks a function's own file only: :func:`sim.flight._fly` compiled with an older
``gnc/control.py`` would load from the cache and fly the old control law. The sources of every
module the loop compiles (the flight software, the sensor models, the plant kernel, the loop
itself) are hashed into a stamp beside the cache; on a mismatch every kernel's cache is emptied.
"""

from __future__ import annotations

import hashlib
import importlib
import pkgutil
import sys
from pathlib import Path

import numba

import marsbrake.gnc

FLIGHT_MODULES = ("marsbrake.dynamics.plant", "marsbrake.dynamics.plant_loads",
                  "marsbrake.dynamics.sensors", "marsbrake.sim.flight_kernel")
"""Modules outside :mod:`gnc` whose kernels the flight loop compiles."""


def flight_modules() -> list:
    """Every module whose source the compiled flight loop depends on."""
    names = sorted(f"marsbrake.gnc.{m.name}" for m in pkgutil.iter_modules(marsbrake.gnc.__path__))
    return [importlib.import_module(n) for n in (*names, *FLIGHT_MODULES)]


def guard(entry: numba.core.registry.CPUDispatcher) -> None:
    """Flush the caches of every flight kernel when any flight source changed since ``entry``'s."""
    if not hasattr(entry, "_cache"):  # NUMBA_DISABLE_JIT: nothing compiled, nothing cached
        return
    modules = flight_modules()
    digest = hashlib.sha256(b"".join(Path(m.__file__).read_bytes() for m in modules)).hexdigest()
    stamp = Path(entry._cache._cache_path) / "flight.kernel-sources.sha256"
    try:
        if stamp.read_text() == digest:
            return
    except OSError:
        pass
    for m in modules:
        for obj in vars(m).values():
            if isinstance(obj, numba.core.registry.CPUDispatcher) and obj.__module__ == m.__name__:
                obj._cache.flush()
    try:
        stamp.write_text(digest)
    except OSError:  # a read-only tree: the caches stay flushed, numba recompiles
        print("marsbrake: numba cache not writable; the flight loop compiles on every run",
              file=sys.stderr)
