"""The forecasts' schedule: the intense-braking lead, the t_max of "Start" kept for C_3, the
ip = 9 speed programme and the start of the final segment's.

Expected values and their sources (closed forms of ``gnc/guidance.py``, paper sec. 3.2.4, with
the paper set's A_pr = 7.422 and g_m = 3.711 m/s^2, h_k = 10 m, t_max = 12 s, Vn_min = 8 m/s):

* intense-braking forecast at h = 200 m, Vr = -40 m/s: h_it = 10 + 40^2 / (2 * 3.711)
  = 225.5756 m, dt_it = (200 - 225.5756) / 40 = -0.63939 s; a lead of 0.5 s subtracts 0.5 s;
* "Start" keeps the forecast's t_max: 12 s for the paper set whatever the drift; 4 s with
  ``t_max_drift_s = 4`` above Vn_min (10 m/s of drift), 12 s below it (5 m/s);
* C_3's tilt limit: F_max of the withdrawal while its speed programme is on, F_max otherwise.
  At rest sideways with Vn_pr = 15 m/s (kvn 2 deg/(m/s): 30 deg asked), 3 s of cycles at
  W_max = 10 deg/s end at the limit: 15 deg for the paper (one limit), 20 deg with a withdrawal
  limit of 20 deg; in intense braking (ip = 10) at 10 m/s sideways (20 deg asked) 15 deg;
* C_3 at loop closure flies the withdrawal (speed program on) when the speed at closure is below
  Vn_min and the forecast left t_max_s for it: 5 m/s at closure with a kept 4 s is off, with a
  kept 12 s (or none: NaN, no forecast flown) on;
* ip = 9 programme ``V_pr = |Vr_9| + rate (t - t_9)``: loops closed at t_9 = 1 s (open_loop_s)
  at Vr = -30 m/s and h = 800 m (dt_it > 0: no intense braking), 2 s later V_pr = 30 m/s for the
  paper set (rate 0, constant speed) and 30 + 0.8 * 2 = 31.6 m/s with a rate of 0.8 m/s^2; at
  Vr = -30.5 m/s the descent-speed excess dV = 30.5 - V_pr is 0.5 and -1.1 m/s;
* final segment, eq. (5) ``V_pr = V_cpc + Delta V0' exp(-t / T)`` with the paper's V_cpc = 2,
  Delta V0 = 2.5 m/s, T = 0.6 s, entered (ip 10 -> 11 at h = h_k + 0.1 m, where eq. (3) gives
  0.86 m/s <= V_cpc + Delta V0) at Vr = -8 m/s: Delta V0' = 2.5 + k (8 - 4.5), so V_pr at entry
  is 4.5 m/s for the paper (k = 0), 6.25 for k = 0.5 and 8 for k = 1 (the speed itself); one T
  later 2 + 2.5 / e = 2.91970 m/s and 2 + 6 / e = 4.20728 m/s (k = 1);
* the final segment's drift slowdown divides that programme by ``1 + k max(0, V_h - V_h,free)``:
  with k = 0.5 s/m and V_h,free = 1 m/s, at 3 m/s sideways 4.5 / 2 = 2.25 m/s at entry, at
  0.8 m/s (below the free speed) 4.5 m/s; the paper's k = 0 gives 4.5 m/s at any drift;
* the contact funnel caps that programme at ``V_cpc + max(0, h - h_f) / tau_f``: with
  tau_f = 2 s and h_f = 1.2 m, one T after entry (eq. (5): 2.91970 m/s) at h = 9 m the cap is
  2 + 7.8 / 2 = 5.9 m/s (eq. (5) stands), at h = 2 m it is 2 + 0.8 / 2 = 2.4 m/s, at 1 m (below
  h_f) V_cpc = 2 m/s; the paper's tau_f = 0 (no funnel) gives 2.91970 m/s at any height;
* the trim share lowers intense braking's A to ``share TCC_max g_m / trim``, at least A_pr,min:
  with share 0.7, TCC_max = 45 deg, A_pr = 9, A_pr,min = 6.5 m/s^2, a trim of 10 deg keeps 9
  (0.7 * 45 * 3.711 / 10 = 11.690), 15 deg gives 7.7931, 20 deg the floor 6.5 (5.8447); the
  paper's share 0 keeps 9 at any trim. The trim is C_3's larger ``|S int(Er) dt + DelK_0|``: with
  ip = 9's S = 1.5 1/s, DelK_0 = 0 and integrals (0.1, -0.3) rad s it is 0.45 rad. Flown, A holds
  from ip 9 -> 10 on: at 15 deg of trim the switch at h = 100 m, Vr = -40 m/s (h_it = 10 + 1600 /
  (2 (7.7931 - 3.711)) = 205.98 m) gives eq. (3) ``sqrt(2 * 90 * 4.0821)`` = 27.107 m/s, and
  later, with no trim, at h = 50 m ``sqrt(2 * 40 * 4.0821)`` = 18.071 m/s;
* the trim's thrust schedule ``n^p``: upright on the programme (Er = 0, W = 0) with the Y_b
  integral at 0.1 rad s, S = 1.5 1/s (ip = 9) and DelK_0 = 0, the TCC2 command is the trim
  alone, 0.15 rad at p = 0 (the paper's law, whatever the thrust); at a specific force of twice
  g_m (n = 2, the filter's first value) 0.3 rad at p = 1 and 0.15 * sqrt(2) = 0.21213 rad at
  p = 0.5. One 5 ms cycle after a step from n = 1 to 2 the filter (0.1 s) holds 1.05.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from marsbrake.gnc.control import (
    K_INT_ER,
    K_OFF,
    K_SIZE,
    K_THRUST,
    K_TILT,
    c3_cycle,
    c3_start,
    c3_trim_rad,
)
from marsbrake.gnc.gains import load_gains
from marsbrake.gnc.gains_array import pack_gains
from marsbrake.gnc.guidance import (
    U_DV,
    U_IP,
    U_T_MAX,
    U_V_PR,
    engine_start_height,
    intense_braking_acceleration,
    intense_braking_forecast,
    new_upr,
    upr_cycle,
)
from marsbrake.gnc.quaternion import tilt_program

PAPER = load_gains()
EXPECTED = {"dt_it_s": (200.0 - (10.0 + 1600.0 / (2 * 3.711))) / 40.0, "lead_s": 0.5,
            "t_max_paper_s": 12.0, "t_max_drift_s": 4.0}


def _with(**vertical):
    return dataclasses.replace(PAPER, vertical=dataclasses.replace(PAPER.vertical, **vertical))


def test_intense_braking_lead_is_subtracted_from_the_forecast():
    assert EXPECTED["dt_it_s"] == pytest.approx(-0.63939, abs=1e-5)
    a = PAPER.vertical.a_pr_m_s2
    assert intense_braking_forecast(pack_gains(PAPER), a, 200.0, -40.0) == pytest.approx(
        EXPECTED["dt_it_s"], abs=1e-9)
    led = pack_gains(_with(it_lead_s=EXPECTED["lead_s"]))
    assert intense_braking_forecast(led, a, 200.0, -40.0) == pytest.approx(
        EXPECTED["dt_it_s"] - EXPECTED["lead_s"], abs=1e-9)


def _started_t_max(gains, drift_m_s):
    """Fly the UPR from ip = 6 just below the forecast height until "Start"; its kept t_max."""
    g = pack_gains(gains)
    s = new_upr(6)
    h = engine_start_height(g, -40.0, drift_m_s) - 1.0
    assert math.isnan(s[U_T_MAX])
    for k in range(int(gains.vertical.forecast_cycles)):
        upr_cycle(s, g, 0.005 * (k + 1), h, -40.0, drift_m_s, 0.005, True, 0.0, 0.0)
    assert s[U_IP] == 7
    return s[U_T_MAX]


def test_start_keeps_the_forecast_t_max():
    assert _started_t_max(PAPER, 10.0) == EXPECTED["t_max_paper_s"]  # the paper: one t_max
    scheduled = _with(t_max_drift_s=EXPECTED["t_max_drift_s"])
    assert _started_t_max(scheduled, 10.0) == EXPECTED["t_max_drift_s"]
    assert _started_t_max(scheduled, 5.0) == EXPECTED["t_max_paper_s"]


@pytest.mark.parametrize("kept_t_max_s, program_on", [
    (EXPECTED["t_max_drift_s"], False), (EXPECTED["t_max_paper_s"], True), (math.nan, True)])
def test_withdrawal_needs_the_time_the_forecast_left(kept_t_max_s, program_on):
    k = np.zeros(K_SIZE)
    c3_start(k, pack_gains(PAPER), 5.0, 0.0, -40.0, math.radians(2.0), kept_t_max_s)
    assert bool(k[K_OFF] == 0.0) == program_on


@pytest.mark.parametrize("rate_m_s2, v_pr_m_s", [(0.0, 30.0), (0.8, 31.6)])
def test_ip9_programme_grows_at_its_rate(rate_m_s2, v_pr_m_s):
    g = pack_gains(_with(ip9_speed_rate_m_s2=rate_m_s2))
    s = new_upr(8)
    upr_cycle(s, g, 1.0, 800.0, -30.0, 0.0, 0.005, True, 0.0, 0.0)  # open loop over: ip 8 -> 9
    assert s[U_IP] == 9
    upr_cycle(s, g, 3.0, 780.0, -30.5, 0.0, 0.005, True, 0.0, 0.0)
    assert s[U_IP] == 9
    assert s[U_V_PR] == pytest.approx(v_pr_m_s, abs=1e-12)
    assert s[U_DV] == pytest.approx(30.5 - v_pr_m_s, abs=1e-12)


def _final_segment(gains, t_after_s, horizontal_m_s=0.0, h_after_m=9.0):
    """UPR from ip = 8 to ip = 11 at Vr = -8 m/s; V_pr ``t_after_s`` after the transition, at
    the navigated height ``h_after_m``."""
    g = pack_gains(gains)
    s = new_upr(8)
    upr_cycle(s, g, 1.0, 800.0, -30.0, 0.0, 0.005, True, 0.0, 0.0)  # loops closed: ip 9
    upr_cycle(s, g, 2.0, 100.0, -40.0, 0.0, 0.005, True, 0.0, 0.0)  # dt_it < 0: ip 10
    assert s[U_IP] == 10
    upr_cycle(s, g, 3.0, 10.1, -8.0, 0.0, 0.005, True, horizontal_m_s, 0.0)  # eq. (3): ip 11
    assert s[U_IP] == 11
    if t_after_s > 0:
        upr_cycle(s, g, 3.0 + t_after_s, h_after_m, -8.0, 0.0, 0.005, True, 0.0, 0.0)
    return s[U_V_PR]


@pytest.mark.parametrize("catch_up, v_entry_m_s, v_one_t_m_s", [
    (0.0, 4.5, 2.0 + 2.5 / math.e), (0.5, 6.25, None), (1.0, 8.0, 2.0 + 6.0 / math.e)])
def test_final_programme_starts_from_its_share_of_the_speed_excess(catch_up, v_entry_m_s,
                                                                   v_one_t_m_s):
    gains = _with(dv0_catch_up=catch_up)
    assert _final_segment(gains, 0.0) == pytest.approx(v_entry_m_s, abs=1e-12)
    if v_one_t_m_s is not None:
        assert _final_segment(gains, 0.6) == pytest.approx(v_one_t_m_s, abs=1e-12)


@pytest.mark.parametrize("slowdown_s_per_m, horizontal_m_s, v_entry_m_s", [
    (0.0, 3.0, 4.5), (0.5, 3.0, 2.25), (0.5, 0.8, 4.5)])
def test_final_programme_slows_down_while_a_drift_is_left(slowdown_s_per_m, horizontal_m_s,
                                                          v_entry_m_s):
    gains = _with(ip11_drift_slowdown_s_per_m=slowdown_s_per_m, ip11_drift_free_m_s=1.0)
    assert _final_segment(gains, 0.0, horizontal_m_s) == pytest.approx(v_entry_m_s, abs=1e-12)


@pytest.mark.parametrize("funnel_s, h_m, v_pr_m_s", [
    (0.0, 2.0, 2.0 + 2.5 / math.e), (2.0, 9.0, 2.0 + 2.5 / math.e), (2.0, 2.0, 2.4),
    (2.0, 1.0, 2.0)])
def test_final_programme_is_capped_by_the_contact_funnel(funnel_s, h_m, v_pr_m_s):
    gains = _with(ip11_funnel_s=funnel_s, ip11_funnel_floor_m=1.2)
    assert _final_segment(gains, 0.6, h_after_m=h_m) == pytest.approx(v_pr_m_s, abs=1e-12)


@pytest.mark.parametrize("f_withdrawal_deg, ip, vx_m_s, tilt_deg", [
    (15.0, 9, 0.0, 15.0), (20.0, 9, 0.0, 20.0), (20.0, 10, 10.0, 15.0)])
def test_withdrawal_tilts_to_its_own_limit(f_withdrawal_deg, ip, vx_m_s, tilt_deg):
    gains = dataclasses.replace(PAPER, horizontal=dataclasses.replace(
        PAPER.horizontal, f_max_withdrawal_rad=math.radians(f_withdrawal_deg)))
    g = pack_gains(gains)
    k = np.zeros(K_SIZE)
    c3_start(k, g, 5.0, 0.0, -40.0, math.radians(2.0), 12.0)  # withdrawal along +X_l
    assert k[K_OFF] == 0.0
    q, w, cmd = np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3), np.zeros(12)
    for i in range(600):  # 3 s at 5 ms
        c3_cycle(k, g, ip, 1.0 + 0.005 * i, 10.0, vx_m_s, 0.0, q, w, 0.005, 3.711, cmd)
    assert math.degrees(math.hypot(k[K_TILT], k[K_TILT + 1])) == pytest.approx(tilt_deg, abs=1e-9)


@pytest.mark.parametrize("share, trim_deg, a_m_s2", [
    (0.7, 10.0, 9.0), (0.7, 15.0, 0.7 * 45.0 * 3.711 / 15.0), (0.7, 20.0, 6.5), (0.0, 20.0, 9.0)])
def test_trim_share_lowers_intense_braking(share, trim_deg, a_m_s2):
    g = pack_gains(_with(a_pr_m_s2=9.0, a_pr_min_m_s2=6.5, trim_share_max=share))
    assert intense_braking_acceleration(g, math.radians(trim_deg)) == pytest.approx(a_m_s2,
                                                                                    abs=1e-12)


def test_trim_is_the_larger_integral_part_and_holds_through_intense_braking():
    g = pack_gains(_with(a_pr_m_s2=9.0, a_pr_min_m_s2=6.5, trim_share_max=0.7))
    k = np.zeros(K_SIZE)
    k[K_INT_ER], k[K_INT_ER + 1] = 0.1, -0.3
    assert c3_trim_rad(k, g) == pytest.approx(0.45, abs=1e-12)
    s = new_upr(8)
    upr_cycle(s, g, 1.0, 800.0, -30.0, 0.0, 0.005, True, 0.0, math.radians(15.0))  # ip = 9
    upr_cycle(s, g, 2.0, 100.0, -40.0, 0.0, 0.005, True, 0.0, math.radians(15.0))  # ip = 10
    assert s[U_IP] == 10
    assert s[U_V_PR] == pytest.approx(27.107, abs=1e-3)
    upr_cycle(s, g, 3.0, 50.0, -30.0, 0.0, 0.005, True, 0.0, 0.0)
    assert s[U_V_PR] == pytest.approx(18.071, abs=1e-3)


@pytest.mark.parametrize("exponent, n, tcc2_rad", [
    (0.0, 2.0, 0.15), (1.0, 2.0, 0.3), (0.5, 2.0, 0.15 * math.sqrt(2.0)), (1.0, 1.0, 0.15)])
def test_trim_is_scheduled_on_the_thrust(exponent, n, tcc2_rad):
    gains = dataclasses.replace(PAPER, horizontal=dataclasses.replace(
        PAPER.horizontal, trim_thrust_exponent=exponent))
    g = pack_gains(gains)
    k = np.zeros(K_SIZE)
    k[K_INT_ER] = 0.1
    q, w, cmd = np.array(tilt_program(0.0, 0.0)), np.zeros(3), np.zeros(12)  # upright
    c3_cycle(k, g, 9, 1.0, 10.0, 0.0, 0.0, q, w, 0.005, n * 3.711, cmd)
    assert cmd[2] == pytest.approx(tcc2_rad, abs=1e-12)
    assert k[K_INT_ER] == pytest.approx(0.1, abs=1e-15)  # Er = 0: the integral stands
    c3_cycle(k, g, 9, 1.005, 10.0, 0.0, 0.0, q, w, 0.005, 2.0 * n * 3.711, cmd)
    assert k[K_THRUST] == pytest.approx(n * 1.05, abs=1e-12)
