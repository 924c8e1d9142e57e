"""A one-line note on standard error before the flight loop's first compile.

numba compiles the flight loop (:func:`marsbrake.sim.flight_kernel.fly_arrays`) the first time a
code version flies, about a minute of silence, and then loads it from its on-disk cache
(``sim/jit_cache.py`` empties that cache when any flight source changed). A command calls
:func:`note_first_compile` once its inputs are checked and before its work, so that a user who
waits knows why, and a bad input still ends in one line.

Whether the cache holds the kernel is read from numba's own index of the function: an entry
whose key numba would compute for this machine and this bytecode (``FunctionCache._index_key``;
the guard of ``sim/jit_cache.py`` uses the same private ``_cache``). Where numba's internals
differ from what is read here, the kernel counts as not cached: a note too many, never a silent
minute.
"""

from __future__ import annotations

import sys
from typing import TextIO

NOTE = "marsbrake: compiling the flight software (about a minute, once per code version)..."
"""The line :func:`note_first_compile` prints."""


def flight_kernel_cached() -> bool:
    """Return True when the flight loop will not compile: cached for this machine, or no JIT.

    Imports :mod:`marsbrake.sim.flight` first, whose import runs the cache guard: a cache made by
    other sources is emptied before it is read here.

    Returns
    -------
    bool
        True when numba's cache (``NUMBA_CACHE_DIR`` or the sources' ``__pycache__``) holds a
        compiled ``fly_arrays`` valid for this machine and source, when this process already
        compiled it, or under ``NUMBA_DISABLE_JIT`` (nothing compiles); False otherwise.
    """
    import marsbrake.sim.flight  # noqa: F401  (the import runs the cache guard)
    from marsbrake.sim.flight_kernel import fly_arrays

    cache = getattr(fly_arrays, "_cache", None)
    if cache is None:  # NUMBA_DISABLE_JIT: a plain Python function
        return True
    if fly_arrays.signatures:  # compiled or loaded in this process already
        return True
    try:
        index = cache._cache_file._load_index()
        codegen = fly_arrays.targetctx.codegen()
        return any(cache._index_key(key[0], codegen) == key for key in index)
    except Exception:  # an unreadable index, or numba's internals moved: say it may compile
        return False


def note_first_compile(stream: TextIO | None = None) -> bool:
    """Print :data:`NOTE` on ``stream`` (standard error) when the flight loop will compile.

    Parameters
    ----------
    stream
        Where the note goes; ``sys.stderr`` when None.

    Returns
    -------
    bool
        True when the note was printed.
    """
    if flight_kernel_cached():
        return False
    out = sys.stderr if stream is None else stream
    print(NOTE, file=out, flush=True)
    return True
