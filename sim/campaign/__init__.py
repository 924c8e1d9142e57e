"""Monte Carlo campaigns: cases and seeds, dispersions, faults, run, executors, store, statistics.

Modules, each one job (imports point down this list, never up, and never through this package's
``__init__``, so there is no import cycle; ``tests/sim/test_no_import_cycles.py`` checks it):

* :mod:`.dispersions`, :mod:`.faults` -- what a case draws (the flight loop imports
  :class:`.faults.FaultDraw`);
* :mod:`.seeds` -- one ``SeedSequence`` per campaign, one child per case id;
* :mod:`.config` -- :class:`CampaignConfig`: the *objects* a campaign flies (gains, vehicle,
  sensors, dispersions) and its identity, the hash of their canonical text;
* :mod:`.selftest`, :mod:`.case` -- case functions ``fn(config, case_id) -> CaseOutcome``;
* :mod:`.executors` -- local process pool or Dask cluster, with the cluster watchdog;
* :mod:`.store` -- the run directory; :mod:`.statistics`; :mod:`.plots`;
* :mod:`.run` -- :func:`run_campaign`, which takes the case function as an object, and
  :func:`campaign_backend`, one pool (or Dask connection) for several campaigns.

The public names below are imported on first use (PEP 562), so that importing one submodule
(e.g. the flight loop importing :mod:`.faults`) loads nothing else.
"""

from __future__ import annotations

import importlib
from typing import Any

_API = {
    "CampaignConfig": "config", "config_hash": "config", "CASE_MODELS": "config",
    "N_MAX": "config", "case_seed": "seeds", "case_generators": "seeds",
    "CaseGenerators": "seeds", "run_campaign": "run", "campaign_backend": "run",
    "CampaignResult": "run", "CaseReplay": "run", "load_case": "run", "load_config": "run",
    "find_complete_run": "run",
    "run_chunk": "executors", "ClusterLost": "executors",
}

__all__ = sorted(_API)


def __getattr__(name: str) -> Any:
    """Import a public name on first use."""
    try:
        module = _API[name]
    except KeyError:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
