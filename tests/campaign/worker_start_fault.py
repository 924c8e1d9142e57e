"""A case function whose module refuses to load in a worker process: an injected setup fault.

The test process imports it (it is no worker); a spawned campaign worker that unpickles the
case function imports it too, and the import raises there, as a module would whose import
needs something only the parent has (a path, a licence, a device).
"""

from __future__ import annotations

import multiprocessing

from marsbrake.sim.campaign.selftest import selftest_case

MESSAGE = "injected start-up fault: this module refuses to load in a worker"

if multiprocessing.parent_process() is not None:
    raise RuntimeError(MESSAGE)


def refusing_case(config, case_id):
    """The self-test case (never flown: the workers cannot load this module)."""
    return selftest_case(config, case_id)
