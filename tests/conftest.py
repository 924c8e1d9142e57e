"""Session set-up shared by every test module.

Importing :mod:`marsbrake.sim.flight` runs the numba cache guard (``sim/jit_cache.py``) before
any test calls a flight kernel directly: a kernel compiled before a gain was added would load
from the cache with the old layout of the packed gains.
"""

import marsbrake.sim.flight  # noqa: F401  (the import is the point: it guards the cache)
