"""The paper's cases flown closed-loop with the paper gains, beside the paper's figures."""

import dataclasses

import numpy as np
import pytest

from marsbrake.dynamics import layout
from marsbrake.gnc.navigation import NavigationConfig
from marsbrake.gnc.telemetry import COLUMNS
from marsbrake.sim.flight import fly
from marsbrake.sim.report import NonFiniteStateError
from marsbrake.sim.scenario import load_scenario

# Paper, sec. 3.3 (Figs. 13-17) and the touchdown limits of sec. 3 / docs/design.md.
PAPER = {
    "horizontal_speed_at_contact_m_s": 1.65,   # Fig. 13-16 case: "V_n = 1.65 m/s"
    "tilt_while_braking_deg": 10.0,            # "angles of deviation ... of the order of 10 deg"
    "chamber_difference_max_N": 500.0,         # "a difference ... up to 500 N may be required"
    "static_tcc_deg": 10.0,                    # "static deviation of the TCC angle ... ~10 deg"
    "withdrawal_m": 87.0,                      # Fig. 17
    "ideal_withdrawal_m": 127.0,               # Fig. 10: the programme alone, from no drift
}
LIMITS = {"vertical_m_s": 3.0, "horizontal_m_s": 2.0, "tilt_deg": 7.0, "withdrawal_m": 80.0,
          "fuel_fraction": 0.07, "dvdm_tilt_deg": 25.0}
# engine-start forecast (guidance.py): h_tr = h_k + (t_max + dt_tr)|Vr| + Vr^2 / (2 (A_pr - g))
H_TR_33_M = 10.0 + (12.0 + 2.5) * 33.0 + 0.5 * 33.0**2 / (7.422 - 3.711)
# the paper's figures are those of the paper's navigation: its scalar filters (the shipped ESKF
# lands these cases with 0.4-0.5 m/s horizontal: tests/navigation/test_paper_cases.py)
PAPER_NAV = dataclasses.replace(NavigationConfig.default(), filter="scalar")


@pytest.fixture(scope="module")
def worst():
    return fly(load_scenario("paper-worst"), nav_config=PAPER_NAV)


def withdrawal_scenario():
    return load_scenario("paper-withdrawal")


@pytest.fixture(scope="module")
def withdrawal():
    return fly(withdrawal_scenario(), nav_config=PAPER_NAV)


def test_paper_worst_lands_within_every_limit(worst):
    r = worst.report
    assert r.success, r.cause
    assert r.vertical_speed_m_s <= LIMITS["vertical_m_s"]
    assert r.horizontal_speed_m_s <= LIMITS["horizontal_m_s"]
    assert r.tilt_deg <= LIMITS["tilt_deg"]
    assert r.withdrawal_m >= LIMITS["withdrawal_m"]
    assert r.fuel_fraction <= LIMITS["fuel_fraction"]
    # our figures beside the paper's
    assert r.horizontal_speed_m_s == pytest.approx(PAPER["horizontal_speed_at_contact_m_s"],
                                                   abs=0.6)
    assert r.max_tilt_deg <= LIMITS["dvdm_tilt_deg"]  # the DVDM keeps its lock
    assert 0.6 * PAPER["chamber_difference_max_N"] <= r.max_chamber_thrust_difference_N
    assert r.max_chamber_thrust_difference_N <= 541.0  # the TCC limit: 45 deg x 12 N/deg


def test_paper_worst_static_tcc_angle_and_braking_tilt(worst):
    t, x = worst.t_s, worst.x
    steady = (t > 6.0) & (t < 11.0)  # ip = 9 after the separation transient
    tcc = np.degrees(np.hypot(x[steady, layout.TCC1], x[steady, layout.TCC2]))
    assert np.median(tcc) == pytest.approx(PAPER["static_tcc_deg"], abs=5.0)
    tilt = np.degrees(np.arccos(np.clip(2 * (x[:, 7] * x[:, 9] - x[:, 6] * x[:, 8]), -1, 1)))
    braking = (t > 6.0) & (t < worst.report.mode_times_s[10])
    assert np.median(tilt[braking]) == pytest.approx(PAPER["tilt_while_braking_deg"], abs=7.0)


def test_engine_start_forecast_sets_the_separation_height(worst):
    """'Start' at h_tr (within the nav error); separation 1.5 s of warm-up later."""
    a = worst.telemetry.array()
    ip = a[:, COLUMNS.index("ip")]
    h_start = a[np.argmax(ip >= 7), COLUMNS.index("h_nav_m")]
    assert h_start == pytest.approx(H_TR_33_M, rel=0.03)
    assert worst.report.separation_height_m == pytest.approx(H_TR_33_M - 1.5 * 33.0, rel=0.04)
    modes = worst.report.mode_times_s
    assert modes[9] - modes[8] == pytest.approx(1.0, abs=0.011)  # ip = 8 lasts 1 s
    assert sorted(modes) == [6, 7, 8, 9, 10, 11]


def test_paper_withdrawal_withdraws_80_m(withdrawal):
    r = withdrawal.report
    assert r.success, r.cause
    assert r.withdrawal_m >= LIMITS["withdrawal_m"]
    assert r.withdrawal_judged  # 1 m/s of drift < Vn_min = 8 m/s: the manoeuvre is required
    # between the paper's flown 87 m and the programme's ideal plus the initial drift carried
    # for the whole flight (a bound: the drift is braked away once the program ends)
    drift_m_s = withdrawal_scenario().horizontal_speed_m_s
    assert PAPER["withdrawal_m"] <= r.withdrawal_m
    assert r.withdrawal_m <= PAPER["ideal_withdrawal_m"] + drift_m_s * r.flight_time_s


def test_no_landing_possible_is_reported_not_raised():
    """65 m/s at 100 m: the run completes and reports the crash."""
    sc = load_scenario("nominal").with_state(height_m=100.0, descent_speed_m_s=65.0,
                                             start_mode=8)
    r = fly(sc).report
    assert not r.success
    assert r.cause == "hard-landing" and not r.checks.pass_vertical_speed
    assert r.vertical_speed_m_s > 30.0


def test_non_finite_state_stops_with_time_and_state_named():
    p = layout.NOMINAL_P.copy()
    p[layout.INERTIA_SCALE] = (0.0, 1.0, 1.0)  # zero roll inertia: the rates blow up
    sc = load_scenario("paper-worst").with_state(height_m=600.0, start_mode=8)
    with pytest.raises(NonFiniteStateError, match=r"t = \d+\.\d+ s: .*wx_B_rad_s"):
        fly(sc, p=p)


# results/gains/paper.toml [cyclogram]: ip 2..5 start 10, 13, 15, 18 s after parachute deployment
CYCLOGRAM_S = {2: 10.0, 3: 13.0, 4: 15.0, 5: 18.0}


def test_cyclogram_from_parachute_deployment():
    """ip = 1..5 by the rigid time cyclogram; ip = 6 at the first DVDM solution; C_1 (LTEs) only
    from the "Damping" flag (ip = 4); the TCD at the warm-up angle from ip = 3."""
    r = fly(load_scenario("paper-worst-from-deployment"))
    modes = r.report.mode_times_s
    assert sorted(modes) == list(range(1, 12))
    for ip, t in CYCLOGRAM_S.items():
        assert modes[ip] - modes[1] == pytest.approx(t, abs=0.011)
    assert 0.0 < modes[6] - modes[5] <= 0.5  # three polls of 0.1 s give the first solution
    a = r.telemetry.array()
    ip = a[:, COLUMNS.index("ip")]
    assert not a[ip < 4, COLUMNS.index("lte_bits")].any()
    assert r.report.success, r.report.cause
