"""Fuel from separation to contact, the braking engine and the stabilisation engines apart.

Expected values and their sources:

* The braking engine's propellant to contact is the integral of its thrust over the exhaust
  velocity, m_dot = P / v_e (Tsiolkovsky's mass rate, paper sec. 2): an independent second
  computation from the recorded chamber thrusts (trapezoid over the 10 ms cycles) agrees with the
  kernel's mass balance to the trapezoid's error, below 1e-6 relative.
* The stabilisation engines have no lag: each on LTE burns F_LTE / v_e,LTE for the whole cycle, so
  the count of engines on in the TMI's ``lte_bits`` column times F_LTE dt / v_e,LTE is their
  propellant to contact, to rounding (1e-9 relative).
* The two independent figures add up to the mass lost from separation to contact (conservation
  of mass, to the trapezoid's 1e-6), and
  the fuel to rest exceeds the braking fuel to contact by the Stop, the tail-off and the LTE: the
  0.09-0.19 kg of LTE fuel that issue 24 measured (fuel to rest less than 1 % above).
* The fuel by mode (ip = 8..11) adds up to the fuel from separation to rest, to rounding: the
  first mode starts at the separation mass, which with the actuator latency of the default world
  is reached one cycle after ip = 8 began (at the warm-up's thrust, about 0.014 kg at 0.6.0).
"""

from __future__ import annotations

import numpy as np
import pytest

from marsbrake.dynamics import load_vehicle
from marsbrake.gnc.telemetry import T_LTE_BITS
from marsbrake.sim.flight import CONTROL_CYCLE_S, fly
from marsbrake.sim.scenario import load_scenario

LTE_FUEL_KG = (0.09, 0.19)
"""[kg] the stabilisation engines' fuel to contact in the paper scenarios (issue 24)."""
REL_TRAPEZOID = 1e-6
REL_ROUNDING = 1e-9


@pytest.fixture(scope="module")
def landing():
    return fly(load_scenario("paper-worst"), record=True)


def _braking_integral_kg(landing) -> float:
    """[kg] the chamber thrusts' integral over v_e, separation to the contact row (trapezoid)."""
    r, t = landing.report, landing.t_s
    flown = (t >= -1e-9) & (t <= r.flight_time_s + 1e-9)
    thrust_N = landing.chamber_thrust_N.sum(axis=1)[flown]
    return np.trapezoid(thrust_N, t[flown]) / load_vehicle().exhaust_velocity_m_s


def _lte_count_kg(landing) -> float:
    """[kg] the LTE on in the TMI after separation to contact, times F_LTE dt / v_e,LTE."""
    r, t, vehicle = landing.report, landing.t_s, load_vehicle()
    after = (t > 0.5 * CONTROL_CYCLE_S) & (t <= r.flight_time_s + 1e-9)  # steps after separation
    bits = landing.telemetry.array()[:, T_LTE_BITS].astype(int)[after]
    engines_on = sum(bin(b).count("1") for b in bits)
    return engines_on * vehicle.lte.thrust_N * CONTROL_CYCLE_S / vehicle.lte_exhaust_velocity_m_s


def test_braking_fuel_is_the_integral_of_the_thrust(landing):
    assert landing.report.braking_fuel_to_contact_kg == pytest.approx(
        _braking_integral_kg(landing), rel=REL_TRAPEZOID)


def test_lte_fuel_is_engines_on_times_their_flow(landing):
    r = landing.report
    assert r.lte_fuel_to_contact_kg == pytest.approx(_lte_count_kg(landing), rel=REL_ROUNDING)
    assert LTE_FUEL_KG[0] <= r.lte_fuel_to_contact_kg <= LTE_FUEL_KG[1]


def test_the_two_make_the_mass_lost_to_contact(landing):
    # the two independent computations (the report splits the mass lost by construction)
    r = landing.report
    lost_kg = r.separation_mass_kg - landing.x_contact[13]
    assert _braking_integral_kg(landing) + _lte_count_kg(landing) == pytest.approx(
        lost_kg, rel=REL_TRAPEZOID)
    tail_kg = r.fuel_from_separation_kg - r.braking_fuel_to_contact_kg
    assert r.lte_fuel_to_contact_kg < tail_kg < 0.01 * r.fuel_from_separation_kg


def test_the_fuel_by_mode_adds_up_to_the_fuel_from_separation(landing):
    r = landing.report
    assert min(r.fuel_by_mode_kg) == 8
    assert sum(r.fuel_by_mode_kg.values()) == pytest.approx(r.fuel_from_separation_kg,
                                                            rel=REL_ROUNDING)
