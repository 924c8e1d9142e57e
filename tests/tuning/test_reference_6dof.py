"""6-DoF reference: fuel >= 3-DoF, re-simulation through dynamics.Plant."""

import numpy as np
import pytest
from marsbrake.dynamics import tilt_rad
from marsbrake.tuning.ipopt_3dof import solve_3dof
from marsbrake.tuning.ipopt_6dof import solve_6dof
from marsbrake.tuning.problem import load_problem
from marsbrake.tuning.resimulate import resimulate

EXPECTED = {
    # issue 4: the 6-DoF problem has every 3-DoF constraint and more: fuel >= 3-DoF optimum
    "fuel_6dof_ge_3dof": True,
    # issue 4: replay through Plant.step matches touchdown within 1 m, 0.2 m/s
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
    assert np.degrees(tilt_rad(r6.states[-1, 6:10])) <= EXPECTED["touchdown_tilt_deg"] + 1e-4


def test_6dof_resimulation(six):
    pr, _, r6 = six
    rep = resimulate(pr, r6)
    assert rep.position_error_m <= EXPECTED["resim_position_m"]
    assert rep.velocity_error_m_s <= EXPECTED["resim_velocity_m_s"]
