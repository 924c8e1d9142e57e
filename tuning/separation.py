"""The separation state of a scenario that starts under the parachute: where the reference starts.

``optimal`` and ``simulate`` read the same scenario files. A scenario under the parachute
(start mode 1 or 6) does not fix the separation: the engine-start forecast of the onboard software
does. The fuel-optimal reference therefore starts where the flight loop separates: its true
position, velocity and mass at the separation command (the warm-up burn behind), flown with the
given gain set (the paper's by default). The withdrawal constraint is kept where the flight loop
judges it (the paper requires the manoeuvre), along the initial drift.
"""

from __future__ import annotations

import dataclasses
import math

from marsbrake.gnc.gains import GainSet, load_gains
from marsbrake.sim.flight import fly
from marsbrake.sim.scenario import Scenario
from marsbrake.tomlio import ConfigError

from .problem import DescentProblem


def separation_scenario(problem: DescentProblem, gains: GainSet | None = None) -> Scenario:
    """Return the scenario at separation (start mode 8) that ``problem``'s scenario flies to.

    Raises
    ------
    ConfigError
        The vehicle is not a rigid-body marsbrake vehicle (the flight loop needs one), or the
        flight never separated.
    """
    sc, vehicle = problem.scenario, problem.vehicle.params
    if vehicle is None:
        raise ConfigError("start_mode", "a start under the parachute needs a marsbrake "
                          "rigid-body vehicle: the flight loop finds the separation")
    r = fly(sc, gains or load_gains(), vehicle, record=False).report
    if not math.isfinite(r.separation_mass_kg):
        raise ConfigError("start_mode", f"scenario {sc.name!r} never reaches the separation "
                          f"command ({r.cause or 'no separation'})")
    judged = r.withdrawal_judged
    return dataclasses.replace(
        sc, start_mode=8, r0_m=r.separation_r_L_m, v0_m_s=r.separation_v_L_m_s,
        mass_kg=r.separation_mass_kg, body_rate_B_rad_s=(0.0, 0.0, 0.0),
        description=f"{sc.name} from the flight loop's separation state",
        withdrawal_min_m=sc.withdrawal_min_m if judged else 0.0,
        withdrawal_azimuth_rad=(sc.withdrawal_azimuth_rad if sc.withdrawal_azimuth_rad is not None
                                else sc.horizontal_azimuth_rad) if judged else None)


def separation_problem(problem: DescentProblem, gains: GainSet | None = None) -> DescentProblem:
    """Return ``problem`` posed from its scenario's separation state (see the module)."""
    return DescentProblem(problem.vehicle, separation_scenario(problem, gains))
