"""The paper's 2 deg attitude-error cases with the ESKF: the error is estimated, the landings hold.

The acceptance figures: with the paper gains, ``paper-worst`` and ``paper-withdrawal`` land within
every limit, with a maximum tilt after loop closure <= 25 deg and a navigation velocity error at
contact <= 0.2 m/s. The scalar filters, beside, show what the issue measured: a 2 deg error that
stays (a fixed rotation of the whole solution), 0.4-0.6 m/s of velocity error at contact, and the
withdrawal's navigated drift (0.33, 0.67) m/s against the true (1, 0).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from marsbrake.gnc.navigation import NavigationConfig
from marsbrake.gnc.telemetry import T_SEPARATE, T_VX, T_VY
from marsbrake.sim.flight import fly
from marsbrake.sim.navigation_error import navigation_error_at_contact
from marsbrake.sim.scenario import load_scenario

ESKF = NavigationConfig.default()
SCALAR = dataclasses.replace(ESKF, filter="scalar")
EXPECTED = {
    # acceptance figures
    "velocity_error_at_contact_m_s": 0.2,
    "max_tilt_deg": 25.0,
    # measured (seed 0 of the default noise; docs/navigation.md, seeds 0-2): ESKF attitude error
    # at contact 0.08-0.15 deg of the initial 2 deg; the scalar filters keep 2.02-2.03 deg
    "eskf_attitude_error_at_contact_deg": 0.3,
    "scalar_attitude_error_at_contact_deg": (1.9, 2.1),
    "scalar_velocity_error_at_contact_m_s": 0.4,  # 0.44 m/s in paper-worst
    # paper-withdrawal, navigated horizontal velocity before separation, true (1, 0)
    # measured (0.33, 0.67) with the scalar filters (now (0.43-0.52, 0.58-0.60) with the swinging
    # canopy); ESKF (0.94-0.98, -0.02-0.07), seeds 0-2
    "withdrawal_true_drift_m_s": (1.0, 0.0),
    "eskf_drift_error_m_s": 0.25,
    "scalar_drift_error_m_s": 0.6,
}


def _fly(name: str, nav: NavigationConfig):
    scenario = load_scenario(name)
    landing = fly(scenario, nav_config=nav, rng=np.random.default_rng(0))
    return landing, navigation_error_at_contact(landing, scenario)


def _drift_before_separation(landing) -> np.ndarray:
    tm = landing.telemetry.array()
    k = int(np.argmax(tm[:, T_SEPARATE] > 0)) - 1
    return np.array([tm[k, T_VX], tm[k, T_VY]])


@pytest.mark.parametrize("name", ["paper-worst", "paper-withdrawal"])
def test_eskf_lands_the_paper_cases_within_every_limit(name):
    landing, err = _fly(name, ESKF)
    r = landing.report
    print(f"{name} ESKF: nav error at contact {err}; horizontal {r.horizontal_speed_m_s:.2f} "
          f"m/s, max tilt {r.max_tilt_deg:.1f} deg, withdrawal {r.withdrawal_m:.0f} m")
    assert r.success, r.cause
    assert r.max_tilt_deg <= EXPECTED["max_tilt_deg"]
    assert err.velocity_m_s <= EXPECTED["velocity_error_at_contact_m_s"]
    assert err.attitude_deg < EXPECTED["eskf_attitude_error_at_contact_deg"]


@pytest.mark.parametrize("name", ["paper-worst", "paper-withdrawal"])
def test_scalar_filters_keep_the_attitude_error(name):
    _, err = _fly(name, SCALAR)
    lo, hi = EXPECTED["scalar_attitude_error_at_contact_deg"]
    assert lo < err.attitude_deg < hi
    assert err.velocity_m_s > EXPECTED["scalar_velocity_error_at_contact_m_s"]


def test_withdrawal_drift_is_navigated_along_the_true_drift():
    truth = np.array(EXPECTED["withdrawal_true_drift_m_s"])
    eskf = _drift_before_separation(_fly("paper-withdrawal", ESKF)[0])
    scalar = _drift_before_separation(_fly("paper-withdrawal", SCALAR)[0])
    print(f"navigated drift before separation: ESKF {eskf}, scalar {scalar}, true {truth}")
    assert np.linalg.norm(eskf - truth) < EXPECTED["eskf_drift_error_m_s"]
    assert np.linalg.norm(scalar - truth) > EXPECTED["scalar_drift_error_m_s"]
