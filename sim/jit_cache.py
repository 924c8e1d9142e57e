"""Keep numba's on-disk cache of the flight loop true to the sources it was compiled from.

numba's cache checks a function's own file only: :func:`sim.flight._fly` compiled with an older
``gnc/control.py`` would load from the cache and fly the old control law, and a constant that
``fly_arrays`` freezes at compile time (``dynamics/layout.py``) would fly its old value. The
sources of every module the compiled loop imports (:data:`sim.code_digest.KERNEL_ROOTS`, followed
through its imports: the flight software, the sensor models, the plant, the layout, the loop
itself) are hashed into a stamp beside the cache; on a mismatch every kernel's cache is emptied.
"""

from __future__ import annotations

import importlib
import sys
from pathlib import Path
from types import ModuleType

import numba

from .code_digest import KERNEL_ROOTS, module_closure, source_digest

STAMP = "flight.kernel-sources.sha256"


def flight_modules() -> list[ModuleType]:
    """Every module whose source the compiled flight loop depends on."""
    return [importlib.import_module(name) for name, _ in module_closure(KERNEL_ROOTS)]


def guard(entry: numba.core.registry.CPUDispatcher) -> None:
    """Flush the caches of every flight kernel when any flight source changed since ``entry``'s."""
    if not hasattr(entry, "_cache"):  # NUMBA_DISABLE_JIT: nothing compiled, nothing cached
        return
    digest = source_digest(KERNEL_ROOTS)
    stamp = Path(entry._cache._cache_path) / STAMP
    try:
        if stamp.read_text() == digest:
            return
    except OSError:
        pass
    for m in flight_modules():
        for obj in vars(m).values():
            if isinstance(obj, numba.core.registry.CPUDispatcher) and obj.__module__ == m.__name__:
                obj._cache.flush()
    try:
        stamp.write_text(digest)
    except OSError:  # a read-only tree: the caches stay flushed, numba recompiles
        print("marsbrake: numba cache not writable; the flight loop compiles on every run",
              file=sys.stderr)
