"""6-DoF reference: fuel >= 3-DoF and within 2 % of it, re-simulation through dynamics.Plant."""

import dataclasses

import numpy as np
import pytest

from marsbrake.dynamics import tilt_rad
from marsbrake.tuning.ipopt_3dof import solve_3dof
from marsbrake.tuning.ipopt_6dof import solve_6dof
from marsbrake.tuning.problem import load_problem
from marsbrake.tuning.resimulate import drive_command, resimulate

EXPECTED = {
    # the 6-DoF problem has every 3-DoF constraint and more: fuel >= 3-DoF optimum
    "fuel_6dof_ge_3dof": True,
    # within 2 % of the 3-DoF fuel on paper-worst (measured: +0.34 %, 51.43 kg against
    # 51.26 kg at 40 nodes)
    "fuel_6dof_over_3dof_max": 0.02,
    # the named constraint: the TCD drive's rate limit, 60 deg/s x 100 N/deg = 6 kN/s of thrust
    # rate; the 3-DoF problem with that thrust-rate limit lies between the two (51.30 kg)
    "tcd_thrust_rate_N_s": 6000.0,
    # the drives at their true rate limit (the old transcription held them to ~6 deg/s)
    "drive_rate_max_deg_s": 60.0,
    # replay through Plant.step matches touchdown within 1 m, 0.2 m/s (measured 6 mm)
    "resim_position_m": 1.0,
    "resim_velocity_m_s": 0.2,
    "touchdown_tilt_deg": 7.0,   # paper sec. 3 touchdown limit
}


@pytest.fixture(scope="module")
def six():
    pr = load_problem("paper-worst")
    r3 = solve_3dof(pr, 40)
    return pr, r3, solve_6dof(pr, 40, reference_3dof=r3)


def test_6dof_fuel_ge_3dof(six):
    pr, r3, r6 = six
    assert r6.ok, r6.status
    assert r6.fuel_kg >= r3.fuel_kg
    assert r6.fuel_kg <= (1 + EXPECTED["fuel_6dof_over_3dof_max"]) * r3.fuel_kg
    assert np.degrees(tilt_rad(r6.states[-1, 6:10])) <= EXPECTED["touchdown_tilt_deg"] + 1e-4


def test_6dof_gap_named_by_the_drive_rate(six):
    pr, r3, r6 = six
    eng = pr.vehicle.params.engine
    rate = eng.drive_rate_max_rad_s * eng.tcd_slope_N_per_rad
    assert abs(rate - EXPECTED["tcd_thrust_rate_N_s"]) < 1e-6
    sc = dataclasses.replace(pr.scenario, thrust_rate_max_N_s=rate)
    r3r = solve_3dof(dataclasses.replace(pr, scenario=sc), 40)
    assert r3r.ok
    assert r3.fuel_kg < r3r.fuel_kg <= r6.fuel_kg
    rates = np.degrees(np.abs(r6.controls[:, 0:3]))
    assert rates.max() <= EXPECTED["drive_rate_max_deg_s"] + 1e-6
    assert rates[:, 0].max() >= 0.9 * EXPECTED["drive_rate_max_deg_s"]  # the limit binds


def test_6dof_resimulation(six):
    pr, _, r6 = six
    rep = resimulate(pr, r6)
    assert rep.position_error_m <= EXPECTED["resim_position_m"]
    assert rep.velocity_error_m_s <= EXPECTED["resim_velocity_m_s"]


@pytest.mark.parametrize("move", [0.001, 0.01, 0.0299, -0.02])
def test_drive_command_reaches_the_move(move):
    """Integrate the clipped first-order drive (closed form per phase) under the command."""
    lag, rate, h = 0.05, 1.0, 0.03
    cmd = drive_command(0.0, move, h, lag, rate)
    a, t, dt = 0.0, 0.0, 1e-6
    while t < h - 1e-12:  # explicit Euler at 1 us: the reference integration
        a += dt * min(max((cmd - a) / lag, -rate), rate)
        t += dt
    assert abs(a - move) < 1e-5
