"""marsbrake: the workbench for the active-braking phase of a Mars soft landing.

The public API, for scripts and notebooks (``import marsbrake as mb``)::

    vehicle = mb.load_vehicle()                  # the reference lander
    scenario = mb.load_scenario("paper-worst")   # a built-in scenario or a TOML file
    gains = mb.load_gains()                      # the paper's gain set
    landing = mb.fly(scenario, gains, vehicle)   # one closed-loop landing
    print(landing.report.success, landing.report.horizontal_speed_m_s)
    landing.plot()
    ver = mb.verify("tuned", n=5000, faults="none")  # marsbrake verify, as a function
    ver.to_frame()                               # a row per class (pip install 'marsbrake[frames]')

``mb.compare``, ``mb.verify``, ``mb.tune`` and ``mb.study`` are the commands themselves
(``marsbrake.studies.api``): keyword arguments for the options, the CLI's checks (bad input is a
``ValueError`` naming the option), a result object with ``.to_frame()`` and ``.plot(ax=None)``.

The subpackages (``marsbrake.dynamics``, ``marsbrake.gnc``, ``marsbrake.sim``,
``marsbrake.tuning``, ``marsbrake.studies``) are the layers of ``docs/design.md``. The names
below are imported on first use, so that ``import marsbrake.gnc`` (the flight software) loads
neither CasADi nor the simulator.
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.8.0"
"""The package version; it moves whenever the flight software changes (``pyproject.toml`` reads
it from here)."""
FLIGHT_SOURCE_SHA256 = "421207ae28b86d489e0a9537fccc2bc4719b3e2ac44d64e04ac1787f57afa3e6"
"""The source digest of the code a campaign flies at this version
(:func:`marsbrake.sim.code_digest.source_digest`): ``tests/test_code_digest.py`` fails when the
sources moved and the version did not. Record a new one with ``python -m
marsbrake.sim.code_digest``."""

_API = {
    "load_vehicle": "marsbrake.dynamics",
    "load_sensors": "marsbrake.dynamics.sensors",
    "load_gains": "marsbrake.gnc.gains",
    "GainSet": "marsbrake.gnc.gains",
    "load_scenario": "marsbrake.sim.scenario",
    "Scenario": "marsbrake.sim.scenario",
    "fly": "marsbrake.sim.flight",
    "Landing": "marsbrake.sim.flight",
    "run_campaign": "marsbrake.sim.campaign",
    "CampaignConfig": "marsbrake.sim.campaign",
    "optimal": "marsbrake.tuning.reference",
    # the commands as functions (studies/api.py): the CLI's own parser and execute(), a result
    # object with .to_frame() (pandas, the [frames] extra) and .plot(ax=None) instead of a code
    "compare": "marsbrake.studies.api",
    "verify": "marsbrake.studies.api",
    "tune": "marsbrake.studies.api",
    "study": "marsbrake.studies.api",
}

__all__ = sorted(_API)


def __getattr__(name: str) -> Any:
    """Import a public name on first use (PEP 562)."""
    try:
        module = _API[name]
    except KeyError:
        raise AttributeError(f"module 'marsbrake' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
