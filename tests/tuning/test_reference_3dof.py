"""IPOPT 3-DoF vs the convex bound, Tsiolkovsky, the 1-D closed form, re-simulation."""

import dataclasses
import math

import numpy as np
import pytest

from marsbrake.tuning.convex import solve_convex
from marsbrake.tuning.ipopt_3dof import solve_3dof
from marsbrake.tuning.problem import DescentVehicle, Scenario, make_problem
from marsbrake.tuning.resimulate import resimulate

EXPECTED = {
    # IPOPT 3-DoF and the convex bound agree within 0.5 % of fuel
    "agreement_fuel_rel": 0.005,
    # re-simulated touchdown within 1 m and 0.2 m/s of the optimiser's
    "resim_position_m": 1.0,
    "resim_velocity_m_s": 0.2,
    # Acikmese & Ploen 2007 / Blackmore et al. 2010: 400 kg of propellant available; our convex
    # bound and IPOPT (glide slope 4 deg, no pointing limit) both need 398.1 kg at tf = 77.6 s,
    # i.e. the published case is (just) feasible, as the papers show it
    "acikmese_fuel_kg": (398.1, 0.5),
    "acikmese_tf_s": (77.6, 1.0),
    "acikmese_propellant_kg": 400.0,
    # docs/design.md: fuel <= 7 % of the separation mass; the optimum must be well below it
    "paper_fuel_fraction_max": 0.07,
    # Tsiolkovsky: fuel = m0 (1 - exp(-dv / ve)) for the integrated dv = int |T|/m dt
    "tsiolkovsky_rel": 1e-3,
}


@pytest.mark.parametrize("name", ["paper-worst", "acikmese2007", "paper-withdrawal"])
def test_ipopt_agrees_with_convex(solved, name):
    pr, conv, ref = solved(name)
    assert conv.ok and ref.ok, (conv.status, ref.status)
    rel = abs(ref.fuel_kg - conv.fuel_kg) / conv.fuel_kg
    assert rel <= EXPECTED["agreement_fuel_rel"]
    assert abs(ref.tf_s - conv.tf_s) < 0.05 * conv.tf_s


def test_published_case(solved):
    pr, conv, ref = solved("acikmese2007")
    fuel, tol = EXPECTED["acikmese_fuel_kg"]
    assert abs(ref.fuel_kg - fuel) < tol
    tf, tol = EXPECTED["acikmese_tf_s"]
    assert abs(ref.tf_s - tf) < tol
    assert ref.fuel_kg <= EXPECTED["acikmese_propellant_kg"]
    # pinpoint and glide slope hold (the cone is imposed squared, tan^2 d^2 <= z^2: IPOPT's
    # tolerance on it is a fraction of a millimetre at 200 m height)
    r = ref.states[:, :3]
    assert np.allclose(r[-1], 0.0, atol=1e-6)
    assert np.all(r[:-1, 2] >= math.tan(math.radians(4.0)) * np.hypot(r[:-1, 0], r[:-1, 1]) - 1e-3)


@pytest.mark.parametrize("name", ["paper-worst", "acikmese2007"])
def test_tsiolkovsky(solved, name):
    pr, _, ref = solved(name)
    dt = ref.tf_s / ref.nodes
    m = ref.states[:, 6]
    # thrust held, mass varies: integrate |T|/m with the mean of the interval's end masses
    dv = np.sum(np.linalg.norm(ref.controls, axis=1) * dt * (1 / m[:-1] + 1 / m[1:]) / 2)
    expect = pr.m0_kg * (1 - math.exp(-dv / pr.vehicle.exhaust_velocity_m_s))
    assert abs(ref.fuel_kg - expect) / expect < EXPECTED["tsiolkovsky_rel"]


def test_paper_constraints(solved):
    pr, _, ref = solved("paper-worst")
    assert ref.fuel_kg / pr.m0_kg < EXPECTED["paper_fuel_fraction_max"]
    T = ref.controls
    mag = np.linalg.norm(T, axis=1)
    assert mag.min() >= 4000 - 1e-3 and mag.max() <= 16000 + 1e-3
    tilt = np.degrees(np.arccos(T[:, 2] / mag))
    assert tilt.max() <= 25.0 + 1e-4
    x = ref.states
    assert abs(x[-1, 2]) < 1e-9 and abs(x[-1, 5] + 2.0) < 1e-9 and np.allclose(x[-1, 3:5], 0)
    assert x[:, 2].min() >= -1e-9


def test_withdrawal(solved):
    pr, conv, ref = solved("paper-withdrawal")
    assert ref.states[-1, 0] - ref.states[0, 0] >= 80.0 - 1e-6
    assert conv.r_L_m[-1, 0] - conv.r_L_m[0, 0] >= 80.0 - 1e-6


@pytest.mark.parametrize("name", ["paper-worst", "acikmese2007"])
def test_resimulation(solved, name):
    pr, _, ref = solved(name)
    rep = resimulate(pr, ref)
    assert rep.position_error_m <= EXPECTED["resim_position_m"]
    assert rep.velocity_error_m_s <= EXPECTED["resim_velocity_m_s"]


def test_vertical_closed_form():
    """1-D braking height h = V^2 / (2 (A - g)) (paper sec. 3.2.1, constant acceleration A):
    a landing from 3 % above it is feasible, from 5 % below it is not (exhaust velocity high so
    that the mass, hence A, stays constant within 0.1 %; 1 kg of propellant keeps
    the tf search, hence the time step, short)."""
    veh = DescentVehicle("1-D", 1000.0, 999.0, 2000.0, 10000.0, 1e5, 3.711)
    v0, a = 30.0, 10.0
    h = v0**2 / (2 * (a - 3.711))
    sc = Scenario("1d", (0.0, 0.0, 1.03 * h), (0.0, 0.0, -v0), touchdown_vertical_speed_m_s=0.0)
    conv = solve_convex(make_problem(sc, veh), 100)
    assert conv.ok
    assert conv.tf_s >= v0 / (a - 3.711)
    low = dataclasses.replace(sc, r0_m=(0.0, 0.0, 0.95 * h))
    sol = solve_convex(make_problem(low, veh), 60)
    assert sol.status == "infeasible" and "altitude" in sol.reason


def test_guess_analytic_converges(solved):
    pr, conv, ref = solved("paper-worst")
    cold = solve_3dof(pr, 100, guess="analytic")
    assert cold.ok and abs(cold.fuel_kg - ref.fuel_kg) < 1e-3 * ref.fuel_kg
