"""Case functions for the campaign tests: the self-test model, slowed, raising or killing.

Module-level functions (used through ``functools.partial``) so that spawned workers can
unpickle them; the workers inherit ``sys.path`` from the test process, which holds this folder.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

from marsbrake.sim.campaign.selftest import selftest_case


def slow_case(config, case_id, delay_s=0.05):
    """The self-test case, after a pause (to kill a campaign half-way)."""
    time.sleep(delay_s)
    return selftest_case(config, case_id)


def raising_case(config, case_id, raise_ids=()):
    """Raise ValueError for the case ids in ``raise_ids``."""
    if case_id in raise_ids:
        raise ValueError(f"case {case_id} raised on purpose")
    return selftest_case(config, case_id)


def dying_case(config, case_id, die_id, marker=None):
    """Kill the worker process at ``die_id``: once if ``marker`` is a path, else every time."""
    if case_id == die_id:
        if marker is None:
            os._exit(1)
        if not Path(marker).exists():
            Path(marker).write_text("died once\n")
            os._exit(1)
    return selftest_case(config, case_id)
