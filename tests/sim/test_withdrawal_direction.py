"""The withdrawal direction: the drift averaged before loop closure, trusted above |Vr| * d.

Expected values and their sources:

* closed form of :func:`gnc.control.c3_start`: a mean drift (3, 4) m/s over the cycles before
  closure gives the direction (0.6, 0.8) whatever the velocity at closure; a mean drift of 1 m/s
  at Vr = -40 m/s is below 40 m/s * 2 deg = 40 * 0.0349 = 1.40 m/s: the direction is X_l;
* the paper's 2 deg navigation attitude error (sec. 3.3; ``drift_attitude_error_deg`` of
  ``results/gains/paper.toml``);
* measured, 200 dispersed cases at seed 2026 (``CampaignConfig(n=200, seed=2026)``, the ESKF,
  whose own 3-sigma sets the threshold): 0 withdrawals under 80 m where judged; for drifts above
  1.1 |Vr| 2 deg the direction is within 3.15 deg of the true drift, median 0.38 deg (the
  velocity at closure alone: median 0.7, max 4.2 deg). The test allows 5 deg. With the fixed
  2 deg threshold also for the ESKF, 2 of 2000 cases at seeds 7 and 11 went along X_l against a
  1.7-2 m/s drift and withdrew 69-75 m; with the filter's 3-sigma, 2000/2000 at seeds 2026, 7, 11;
* with the paper's scalar filters, ``paper-withdrawal`` navigates its 1 m/s drift as 0.7-0.8
  m/s some 50 deg off (tests/navigation/test_paper_cases.py), below the 1.2 m/s threshold of its
  ~34 m/s descent: it withdraws along X_l instead of 50 deg off the drift.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from marsbrake.gnc.control import K_DIR, K_DRIFT, K_DRIFT_T, K_OFF, K_SIZE, c3_start
from marsbrake.gnc.gains import load_gains
from marsbrake.gnc.gains_array import pack_gains
from marsbrake.gnc.navigation import NavigationConfig
from marsbrake.gnc.telemetry import T_IP, T_VN_PR
from marsbrake.sim.campaign.case import fly_case_result
from marsbrake.sim.campaign.config import CampaignConfig
from marsbrake.sim.flight import fly
from marsbrake.sim.scenario import load_scenario

G = pack_gains(load_gains())
DIRECTION_ERROR_MAX_DEG = 5.0


def _closure(drift_sum, drift_t, v_closure, vr):
    k = np.zeros(K_SIZE)
    k[K_DRIFT], k[K_DRIFT + 1], k[K_DRIFT_T] = *drift_sum, drift_t
    c3_start(k, G, *v_closure, vr, math.radians(2.0), math.nan)
    return k


def test_direction_is_the_mean_drift_not_the_velocity_at_closure():
    k = _closure((6.0, 8.0), 2.0, (-5.0, 0.0), -40.0)
    assert np.allclose(k[K_DIR:K_DIR + 2], (0.6, 0.8))
    assert k[K_OFF] == 0.0  # 5 m/s at closure < Vn_min = 8: the speed program is on


def test_a_drift_below_the_attitude_error_has_no_direction():
    threshold = 40.0 * math.radians(2.0)
    assert 1.0 < threshold < 1.5
    k = _closure((0.0, 2.0), 2.0, (0.0, 1.0), -40.0)  # 1 m/s along +Y_l
    assert np.allclose(k[K_DIR:K_DIR + 2], (1.0, 0.0))
    k = _closure((0.0, 3.0), 2.0, (0.0, 1.5), -40.0)  # 1.5 m/s: trusted
    assert np.allclose(k[K_DIR:K_DIR + 2], (0.0, 1.0))


def test_without_samples_the_velocity_at_closure_is_used():
    k = _closure((0.0, 0.0), 0.0, (0.0, -3.0), -40.0)
    assert np.allclose(k[K_DIR:K_DIR + 2], (0.0, -1.0))


def _withdrawal_direction(landing) -> np.ndarray:
    tm = landing.telemetry.array()
    vn = tm[np.nonzero(tm[:, T_IP] >= 9)[0][0] + 1, T_VN_PR:T_VN_PR + 2]
    return vn / np.linalg.norm(vn)


def test_scalar_filters_withdraw_along_x_l_in_paper_withdrawal():
    scalar = dataclasses.replace(NavigationConfig.default(), filter="scalar")
    landing = fly(load_scenario("paper-withdrawal"), nav_config=scalar,
                  rng=np.random.default_rng(0))
    assert np.allclose(_withdrawal_direction(landing), (1.0, 0.0))
    assert landing.report.withdrawal_m >= 80.0


def test_campaign_withdraws_along_the_true_drift():
    config = CampaignConfig(n=200, seed=2026)
    errors, judged = [], 0
    for case_id in range(config.n):
        landing, _, scenario = fly_case_result(config, case_id)
        r = landing.report
        if not r.withdrawal_judged:
            continue
        judged += 1
        assert r.withdrawal_m >= 80.0, case_id
        drift = np.array(scenario.v0_m_s[:2])
        direction = _withdrawal_direction(landing)
        if np.linalg.norm(drift) > abs(scenario.v0_m_s[2]) * math.radians(2.0) * 1.1:
            cos = direction @ drift / np.linalg.norm(drift)
            errors.append(math.degrees(math.acos(min(1.0, cos))))
    print(f"{judged} judged; direction error median {np.median(errors):.2f}, "
          f"max {max(errors):.2f} deg over {len(errors)} cases")
    assert judged > 40 and len(errors) > 30
    assert max(errors) < DIRECTION_ERROR_MAX_DEG
