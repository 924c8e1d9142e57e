"""The separation state of a scenario that starts under the parachute: where the reference starts.

``optimal`` and ``simulate`` read the same scenario files. A scenario under the parachute
(start mode 1 or 6) does not fix the separation: the engine-start forecast of the onboard software
does. The fuel-optimal reference therefore starts where the flight loop separates: its true
position, velocity and mass at the separation command (the warm-up burn behind), flown with the
given gain set (the paper's by default). The withdrawal constraint is kept where the flight loop
judges it (the paper requires the manoeuvre), along the initial drift.

A landing already flown (``marsbrake compare`` flies the heuristic once and poses the optimum
from its report) is passed as ``report``; :func:`scenario_at_separation` takes the separation
state from it without flying again.
"""

from __future__ import annotations

import dataclasses
import math

from marsbrake.gnc.gains import GainSet, load_gains
from marsbrake.sim.flight import fly
from marsbrake.sim.report import TouchdownReport
from marsbrake.sim.scenario import Scenario
from marsbrake.tomlio import ConfigError

from .problem import DescentProblem


def scenario_at_separation(sc: Scenario, r: TouchdownReport, contact_height_m: float = 0.0
                           ) -> Scenario:
    """Return ``sc`` restarted at separation (start mode 8) from the flown landing's report ``r``.

    Parameters
    ----------
    sc
        The scenario the landing flew (its touchdown velocity and withdrawal rule are kept).
    r
        Its touchdown report: the true separation position, velocity and mass.
    contact_height_m
        [m] height of the centre of mass above the ground when the feet touch: the reference
        lands its point mass there (its ground is lowered by this much). 0: at the ground.

    Raises
    ------
    ConfigError
        The flight never separated.
    """
    if not math.isfinite(r.separation_mass_kg):
        raise ConfigError("start_mode", f"scenario {sc.name!r} never reaches the separation "
                          f"command ({r.cause or 'no separation'})")
    judged = r.withdrawal_judged
    x, y, z = r.separation_r_L_m
    return dataclasses.replace(
        sc, start_mode=8, r0_m=(x, y, z - contact_height_m), v0_m_s=r.separation_v_L_m_s,
        mass_kg=r.separation_mass_kg, body_rate_B_rad_s=(0.0, 0.0, 0.0),
        description=f"{sc.name} from the flight loop's separation state",
        withdrawal_min_m=sc.withdrawal_min_m if judged else 0.0,
        withdrawal_azimuth_rad=(sc.withdrawal_azimuth_rad if sc.withdrawal_azimuth_rad is not None
                                else sc.horizontal_azimuth_rad) if judged else None)


def separation_scenario(problem: DescentProblem, gains: GainSet | None = None,
                        report: TouchdownReport | None = None,
                        contact_height_m: float = 0.0) -> Scenario:
    """Return the scenario at separation (start mode 8) that ``problem``'s scenario flies to.

    ``report`` is the landing already flown from ``problem.scenario`` (None: fly it here with
    ``gains``); ``contact_height_m`` as in :func:`scenario_at_separation`.

    Raises
    ------
    ConfigError
        The vehicle is not a rigid-body marsbrake vehicle (the flight loop needs one), or the
        flight never separated.
    """
    sc, vehicle = problem.scenario, problem.vehicle.params
    if report is None:
        if vehicle is None:
            raise ConfigError("start_mode", "a start under the parachute needs a marsbrake "
                              "rigid-body vehicle: the flight loop finds the separation")
        report = fly(sc, gains or load_gains(), vehicle, record=False).report
    return scenario_at_separation(sc, report, contact_height_m)


def separation_problem(problem: DescentProblem, gains: GainSet | None = None,
                       report: TouchdownReport | None = None,
                       contact_height_m: float = 0.0) -> DescentProblem:
    """Return ``problem`` posed from its scenario's separation state (see the module)."""
    return DescentProblem(problem.vehicle,
                          separation_scenario(problem, gains, report, contact_height_m))
