"""Fig. 10 of the paper: the deflection manoeuvre, analytically and in the loop."""

import math

import numpy as np
import pytest

from marsbrake.gnc.gains import load_gains
from marsbrake.sim.flight import fly
from marsbrake.sim.scenario import load_scenario

G_M = 3.711
PHI_MAX = math.radians(20.0)
W_MAX = math.radians(10.0)
# paper sec. 3.2.2: V_n = A ln(1/cos phi_max) / W_max; the paper prints 1.33 m/s for A = g_m
# (the closed form gives 1.3226) and 2.65 m/s for A = 2 g_m; L = 127 m for t_man = 12 s.
EXPECTED = {"vn_g_m_s": 1.3226, "vn_2g_m_s": 2.6452, "paper_vn_g_m_s": 1.33,
            "paper_vn_2g_m_s": 2.65, "L_m": 127.0}


def vn_closed_form(a):
    return a * math.log(1.0 / math.cos(PHI_MAX)) / W_MAX


def manoeuvre_distance(dt=1e-4):
    """Integrate the Fig. 10 reading: ramp to +20 deg at W_max, hold, ramp back to 0 at
    t_man = 12 s (A = g_m: dV/dt = g tan phi); then (A = 2 g_m) ramp to -20 deg and hold
    until V_n = 0. Returns the distance [m] (an independent numerical integration)."""
    t_ramp = PHI_MAX / W_MAX
    vn = dist = t = 0.0
    while t < 12.0:
        phi = min(W_MAX * t, PHI_MAX, W_MAX * (12.0 - t))
        vn += G_M * math.tan(phi) * dt
        dist += vn * dt
        t += dt
    t = 0.0
    while vn > 0:
        phi = -min(W_MAX * t, PHI_MAX)
        vn += 2 * G_M * math.tan(phi) * dt
        dist += max(vn, 0.0) * dt
        t += dt
    assert t > t_ramp
    return dist


def test_fig10_closed_forms():
    assert vn_closed_form(G_M) == pytest.approx(EXPECTED["vn_g_m_s"], abs=5e-4)
    assert vn_closed_form(2 * G_M) == pytest.approx(EXPECTED["vn_2g_m_s"], abs=5e-4)
    assert vn_closed_form(G_M) == pytest.approx(EXPECTED["paper_vn_g_m_s"], abs=0.01)
    assert vn_closed_form(2 * G_M) == pytest.approx(EXPECTED["paper_vn_2g_m_s"], abs=0.01)


def test_fig10_deflection_distance():
    assert manoeuvre_distance() == pytest.approx(EXPECTED["L_m"], abs=1.0)


def test_fig10_in_the_loop():
    """The closed loop with F_max = 20 deg (the withdrawal's too) and no perturbation: the
    horizontal speed gained when the tilt first reaches 20 deg is the closed form for A = g_m
    (attitude lag, the thrust's vertical share and the speed program's own ramp make it
    approximate)."""
    gains = load_gains().with_values(**{"horizontal.f_max_rad": PHI_MAX,
                                        "horizontal.f_max_withdrawal_rad": PHI_MAX,
                                        "horizontal.kvn_rad_per_m_s": math.radians(10.0)})
    sc = load_scenario("paper-withdrawal").with_state(drift_m_s=0.0,
                             body_rate_B_rad_s=(0.0, 0.0, 0.0), cm_offset_B_m=(0.0, 0.0, 0.0),
                             nav_attitude_error_rad=(0.0, 0.0, 0.0))
    r = fly(sc, gains)
    t, x = r.t_s, r.x
    tilt = np.arccos(np.clip(2 * (x[:, 7] * x[:, 9] - x[:, 6] * x[:, 8]), -1, 1))
    closed = t >= r.report.mode_times_s[9]
    k = np.flatnonzero(closed & (tilt >= PHI_MAX * 0.999))[0]
    k0 = np.flatnonzero(closed)[0]
    gained = np.hypot(x[k, 3], x[k, 4]) - np.hypot(x[k0, 3], x[k0, 4])
    assert gained == pytest.approx(EXPECTED["vn_g_m_s"], rel=0.35)
    assert r.report.max_tilt_deg <= 27.0  # F_max = 20 deg holds, with the attitude overshoot
