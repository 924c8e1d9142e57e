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

from marsbrake.dynamics import VehicleParams, layout
from marsbrake.gnc.gains import GainSet, load_gains
from marsbrake.sim.campaign.case import case_inputs
from marsbrake.sim.campaign.config import CampaignConfig
from marsbrake.sim.flight import fly
from marsbrake.sim.report import TouchdownReport
from marsbrake.sim.scenario import Scenario
from marsbrake.tomlio import ConfigError

from .problem import DescentProblem, DescentVehicle


def scenario_from_state(sc: Scenario, r_m, v_m_s, mass_kg: float, withdrawal_judged: bool,
                        contact_height_m: float = 0.0) -> Scenario:
    """Return ``sc`` restarted at separation (start mode 8) from a separation state.

    Parameters
    ----------
    sc
        The scenario the landing flew (its touchdown velocity and withdrawal rule are kept).
    r_m, v_m_s, mass_kg
        [m], [m/s], [kg] the true position, velocity (up positive) and mass at separation.
    withdrawal_judged
        The loop judged the withdrawal (the paper requires the manoeuvre): the reference keeps
        the constraint, along the scenario's azimuth or its initial drift.
    contact_height_m
        [m] height of the centre of mass above the ground when the feet touch: the reference
        lands its point mass there (its ground is lowered by this much). 0: at the ground.
    """
    x, y, z = (float(c) for c in r_m)
    return dataclasses.replace(
        sc, start_mode=8, r0_m=(x, y, z - contact_height_m),
        v0_m_s=tuple(float(c) for c in v_m_s), mass_kg=float(mass_kg),
        body_rate_B_rad_s=(0.0, 0.0, 0.0),
        description=f"{sc.name} from the flight loop's separation state",
        withdrawal_min_m=sc.withdrawal_min_m if withdrawal_judged else 0.0,
        withdrawal_azimuth_rad=(sc.withdrawal_azimuth_rad if sc.withdrawal_azimuth_rad is not None
                                else sc.horizontal_azimuth_rad) if withdrawal_judged else None)


def scenario_at_separation(sc: Scenario, r: TouchdownReport, contact_height_m: float = 0.0
                           ) -> Scenario:
    """Return ``sc`` restarted at separation from the flown landing's report ``r``.

    See :func:`scenario_from_state`.

    Raises
    ------
    ConfigError
        The flight never separated.
    """
    if not math.isfinite(r.separation_mass_kg):
        raise ConfigError("start_mode", f"scenario {sc.name!r} never reaches the separation "
                          f"command ({r.cause or 'no separation'})")
    return scenario_from_state(sc, r.separation_r_L_m, r.separation_v_L_m_s,
                               r.separation_mass_kg, r.withdrawal_judged, contact_height_m)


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


def case_vehicle(vehicle: VehicleParams, fly_kwargs: dict | None) -> DescentVehicle:
    """Return the descent vehicle of a campaign case: its thrust and Isp scales and mass.

    ``fly_kwargs`` are the case's arguments of :func:`sim.flight.fly`
    (:func:`sim.campaign.case.case_inputs`); None: the nominal vehicle.
    """
    dv = DescentVehicle.from_params(vehicle)
    if fly_kwargs is None:
        return dv
    p, m0 = fly_kwargs["p"], fly_kwargs["mass_kg"]
    ts, isp = float(p[layout.THRUST_SCALE]), float(p[layout.ISP_SCALE])
    return dataclasses.replace(
        dv, wet_mass_kg=m0, dry_mass_kg=m0 - (dv.wet_mass_kg - dv.dry_mass_kg),
        thrust_min_N=dv.thrust_min_N * ts, thrust_max_N=dv.thrust_max_N * ts,
        exhaust_velocity_m_s=dv.exhaust_velocity_m_s * isp)


def campaign_case_problem(config: CampaignConfig, case_id: int) -> DescentProblem:
    """Return the problem from the separation of case ``case_id`` of a campaign, flown again.

    The case flies as in its campaign (its dispersions, faults and noise); the reference flies
    its vehicle (:func:`case_vehicle`).

    Raises
    ------
    ConfigError
        The case never separated.
    """
    sc, kwargs, _ = case_inputs(config, case_id)
    r = fly(sc, **kwargs, record=False).report
    return DescentProblem(case_vehicle(config.vehicle, kwargs), scenario_at_separation(sc, r))
