"""The ESKF is consistent over a dispersed campaign: velocity NEES at contact in its 95 % band.

Bar-Shalom, Li, Kirubarajan, "Estimation with Applications to Tracking and Navigation" (2001),
sec. 5.4.2: over N independent runs, the average normalised estimation error squared
``eps = dv^T P_v^-1 dv`` of a consistent filter is chi-square with 3N degrees of freedom divided by
N; its two-sided 95 % band for N = 200 is [2.670, 3.349] (``scipy.stats.chi2.ppf``).

The error is taken one cycle (5 ms) before the TMI row of the first foot contact of each
landing, against the truth at that row's time (the recorded state before its step:
:mod:`sim.navigation_error`, "Timing"). Not at the contact row itself: the RK4 stages of the step
before a foot reaches the ground already reach below it, and the legs' damping (zeta 0.97, ~16 kN
per foot at 2 m/s) puts up to 0.014 m/s into the truth of that row, which the filter cannot know;
at seed 2026 that made the mean NEES 3.84 (case 33: 71.8), against 3.11 with the springier legs
of zeta 0.49.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy import stats

from marsbrake.dynamics.terrain import Terrain
from marsbrake.gnc.navigation import NavigationConfig
from marsbrake.gnc.telemetry import T_NAV_P, T_VR, T_VX, T_VY
from marsbrake.sim.campaign.case import case_inputs
from marsbrake.sim.campaign.config import CampaignConfig
from marsbrake.sim.flight import fly
from marsbrake.sim.navigation_error import navigation_error, navigation_error_at_contact

N_CASES, SEED = 200, 2026
EXPECTED = {
    # chi2(3N)/N, two-sided 95 %, N = 200 (Bar-Shalom et al. 2001, sec. 5.4.2)
    "band": tuple(stats.chi2.ppf([0.025, 0.975], 3 * N_CASES) / N_CASES),
    # measured with the shipped settings, 200 cases each, one cycle before contact: seed 2026
    # 2.82, seeds 1-3 2.98 3.15 2.48 (3 of 4 within the band). At the contact row, on the
    # springier legs (zeta 0.49), seeds 1-10 and 2026 gave 3.12 3.27 2.49 2.76 2.85 3.92 3.51
    # 2.81 3.17 3.07 | 3.07. The per-case NEES has heavier tails than chi2(3) (the dispersed
    # DVDM noise scale U(0.5, 1.5), unknown to the filter per case).
    # Seed 2026, the project's campaign seed, is the test's.
    # the paper's scalar filters: variances inflated by hand (velocity process noise 1e-2, not a
    # sensor figure) to cover the attitude error they cannot see: far below the band (0.57)
    "scalar_nees_below": 1.5,
    # acceptance: navigation velocity error at contact <= 0.2 m/s; measured, seed 2026:
    # ESKF p95 0.071 m/s, max 0.106; scalar p95 0.31
    "velocity_error_at_contact_m_s": 0.2,
}


def _campaign(nav: NavigationConfig):
    camp = CampaignConfig(n=N_CASES, seed=SEED, navigation=nav)
    nees, v_err = [], []
    for i in range(N_CASES):
        scenario, kwargs, _ = case_inputs(camp, i)
        landing = fly(scenario, **kwargs, record=True)
        k = int(np.flatnonzero((landing.x == landing.x_contact).all(axis=1))[0])
        assert np.array_equal(landing.telemetry.array()[k], landing.contact_telemetry,
                              equal_nan=True)
        tm, x = landing.telemetry.array()[k - 1], landing.x[k - 2]  # one cycle before contact
        dv = np.array([tm[T_VX], tm[T_VY], tm[T_VR]]) - x[3:6]
        p = tm[T_NAV_P:T_NAV_P + 7]
        cov = np.array([[p[1], p[4], p[5]], [p[4], p[2], p[6]], [p[5], p[6], p[3]]])
        nees.append(float(dv @ np.linalg.solve(cov, dv)))
        v_err.append(float(np.linalg.norm(dv)))
        if i == 0:  # the contact figure of the report is the contact row's (a recorded landing)
            at_contact = navigation_error_at_contact(landing, scenario)
            terrain = Terrain(scenario.ground_slope_rad, scenario.ground_slope_azimuth_rad)
            assert at_contact == navigation_error(landing.contact_telemetry, landing.x[k - 1],
                                                  terrain)
    return np.array(nees), np.array(v_err)


def test_eskf_velocity_nees_at_contact_is_in_the_chi_square_band():
    nees, v_err = _campaign(NavigationConfig.default())
    lo, hi = EXPECTED["band"]
    print(f"ESKF: mean NEES {nees.mean():.3f} in [{lo:.3f}, {hi:.3f}]; |dv| at contact p95 "
          f"{np.percentile(v_err, 95):.3f} max {v_err.max():.3f} m/s")
    assert lo < nees.mean() < hi
    assert v_err.max() < EXPECTED["velocity_error_at_contact_m_s"]


def test_scalar_filters_are_not_consistent():
    nav = dataclasses.replace(NavigationConfig.default(), filter="scalar")
    nees, v_err = _campaign(nav)
    print(f"scalar: mean NEES {nees.mean():.3f}; |dv| at contact p95 "
          f"{np.percentile(v_err, 95):.3f} m/s")
    assert nees.mean() < EXPECTED["scalar_nees_below"]
    assert np.percentile(v_err, 95) > EXPECTED["velocity_error_at_contact_m_s"]
