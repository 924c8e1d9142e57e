"""UPR: guidance of the "height - vertical speed" channel and the mode flags ip (paper 3.2.4).

The printed formulas are partly garbled; each is re-derived here from the braking relation
``h = V^2 / (2 (A - g))`` (a constant net deceleration ``A - g`` stops a descent at speed V in
that height):

* engine-start forecast: ``h_tr = h_k + (t_max + dt_tr) |Vr| + 0.5 Vr^2 / (A_pr - g_m)`` and
  ``dt_tr = (h - h_tr) / |Vr|``; "Start" (ip 6 -> 7) when dt_tr < 0 on ``forecast_cycles`` cycles;
  t_max is ``t_max_drift_s`` when the drift exceeds Vn_min (no withdrawal: a scheduled gain, the
  paper's law when it equals ``t_max_s``), or ``drift_null_factor`` times the constant-rate time
  the drift needs (:func:`drift_null_time_s`) if that is longer (the paper's law: factor 0);
  the t_max of "Start" is kept (``U_T_MAX``): a withdrawal is flown only if it left t_max_s;
* intense-braking forecast: ``h_it = h_k + 0.5 Vr^2 / (A - g_m)`` (the print has "h_k 0.5 +"),
  ``dt_it = (h - h_it) / |Vr| - it_lead``; ip 9 -> 10 when dt_it < 0 (the paper's law: no lead);
  A is A_pr, or less where the standing TCC trim of ip = 9 would take more than ``trim_share_max``
  of the TCC range at A (the paper's law: A_pr whatever the trim), held from ip 9 -> 10 on;
* ip = 9: ``V_pr = |Vr_9| + ip9_speed_rate (t - t_9)`` from the speed at loop closure (the
  paper's law: rate 0, a constant-rate descent);
* eq. (3), the programmed speed of intense braking: ``V_pr = sqrt(2 (h_nav - h_k)(A - g_m))``
  (the print drops the 2 and the square root's argument);
* final segment, eq. (5): ip 10 -> 11 when ``V_pr <= V_pr1 = V_cpc + dV0``; then
  ``V_pr = (V_cpc + dV0' exp(-t / T)) / (1 + k_w max(0, V_h - V_h,free))``, t from the
  transition, ``dV0' = dV0 + k_c max(0, |Vr| - V_cpc - dV0)`` at it, and at most the contact
  funnel ``V_cpc + max(0, h_nav - h_f) / tau_f`` (the paper's law: the catch-up k_c, the drift
  slowdown k_w and the funnel tau_f are 0);
* TCD law, eq. (4): ``Del(1) = Del_ip + S_vr dV + S_int int(dV) dt`` with ``dV = -Vr_nav - V_pr``
  the descent-speed excess (V_pr a magnitude, Vr up-positive), settings per segment ip = 9, 10, 11.

ip = 1..5 follow the rigid time cyclogram from parachute deployment (``GainSet.cyclogram``);
ip 5 -> 6 when the navigation has its first DVDM solution; ip = 7 (warm-up) and 8 (1 s after
separation) have given durations.

Flight software, written once (:mod:`gnc.jit`): the UPR state is one float array (layout
``U_*``, :func:`new_upr`), the gains the packed array of :mod:`gnc.gains_array`.
"""

from __future__ import annotations

import math

import numpy as np

from .gains_array import (
    D_TCC_MAX,
    D_TCD_MAX,
    D_TCD_MIN,
    H_F_MAX,
    H_VN_MIN,
    S_DEL,
    S_INT,
    S_VR,
    SEG9,
    SEG_N,
    V_A_PR,
    V_A_PR_MIN,
    V_CPC,
    V_DEL_WARMUP,
    V_DRIFT_NULL,
    V_DV0,
    V_DV0_CATCH,
    V_DV_T,
    V_FORECAST,
    V_G,
    V_H_K,
    V_IP9_RATE,
    V_IP11_FLOOR,
    V_IP11_FREE,
    V_IP11_FUNNEL,
    V_IP11_SLOW,
    V_IT_LEAD,
    V_OPEN_LOOP,
    V_T_MAX,
    V_T_MAX_DRIFT,
    V_TRIM_SHARE,
    V_WARMUP,
    Y_TIMES,
)
from .jit import flight_function

# UPR state: mode, forecast count, V_pr at loop closure, speed-excess integral, mode start times;
# then what the TMI shows of this cycle: V_pr, dV, dt_tr, dt_it
U_IP, U_COUNT, U_V_PR9, U_INTEGRAL, U_MODE_T = 0, 1, 2, 3, 4
U_V_PR, U_DV, U_DT_TR, U_DT_IT = 16, 17, 18, 19
U_T_MAX = 20
U_DV0_11 = 21
U_A_IT = 22
U_SIZE = 23
"""``s[U_MODE_T + ip]`` [s] is the start of mode ip (NaN: not entered); ``s[U_T_MAX]`` [s] the
t_max of the forecast at "Start" (NaN: started past ip = 6, no forecast flown); ``s[U_DV0_11]``
[m/s] the final segment's Delta V0', set at the ip 10 -> 11 transition; ``s[U_A_IT]``
[m/s^2] the acceleration of intense braking, set in ip = 9
(:func:`intense_braking_acceleration`)."""


def new_upr(ip0: int, t0_s: float = 0.0) -> np.ndarray:
    """UPR state at start: mode 1 (parachute deployment), 6 (under the parachute) or 8."""
    if ip0 not in (1, 6, 8):
        raise ValueError(f"ip0: must be 1 (parachute deployment), 6 (under the parachute) or "
                         f"8 (separated), got {ip0}")
    s = np.zeros(U_SIZE)
    s[U_MODE_T:U_MODE_T + 12] = np.nan
    s[U_IP], s[U_V_PR9], s[U_MODE_T + ip0] = ip0, np.nan, t0_s
    s[U_V_PR], s[U_DT_TR], s[U_DT_IT], s[U_T_MAX], s[U_A_IT] = (np.nan,) * 5
    return s


@flight_function
def drift_null_time_s(g, vr_m_s, drift_m_s):
    """[s] constant-rate descent the drift needs: what intense braking cannot null, at g_m tan F.

    Intense braking from ``|Vr|`` lasts ``|Vr| / (A_pr - g_m)`` and, tilted by F_max, nulls
    ``A_pr tan F_max`` times that of the drift; the rest is nulled before it, where the thrust
    holds the weight, at ``g_m tan F_max``.
    """
    tan_f = math.tan(g[H_F_MAX])
    nulled_braking = g[V_A_PR] * tan_f * abs(vr_m_s) / (g[V_A_PR] - g[V_G])
    return max(drift_m_s - nulled_braking, 0.0) / (g[V_G] * tan_f)


@flight_function
def forecast_t_max_s(g, vr_m_s, drift_m_s):
    """[s] t_max of the engine-start forecast.

    ``drift_m_s`` [m/s] the horizontal speed: above Vn_min no withdrawal is flown and t_max is
    ``t_max_drift_s``, or ``drift_null_factor`` times :func:`drift_null_time_s` if longer.
    """
    if drift_m_s > g[H_VN_MIN]:
        return max(g[V_T_MAX_DRIFT],
                   g[V_DRIFT_NULL] * drift_null_time_s(g, max(abs(vr_m_s), 1e-3), drift_m_s))
    return g[V_T_MAX]


@flight_function
def engine_start_height(g, vr_m_s, drift_m_s):
    """[m] h_tr: the engine-start forecast height for the vertical speed ``vr_m_s``.

    ``drift_m_s`` [m/s] the horizontal speed (:func:`forecast_t_max_s`).
    """
    speed = max(abs(vr_m_s), 1e-3)
    t_max = forecast_t_max_s(g, vr_m_s, drift_m_s)
    return (g[V_H_K] + (t_max + (g[V_WARMUP] + g[V_OPEN_LOOP])) * speed
            + 0.5 * vr_m_s * vr_m_s / (g[V_A_PR] - g[V_G]))


@flight_function
def intense_braking_acceleration(g, trim_rad):
    """[m/s^2] A of intense braking: A_pr, lowered where the TCC trim would outgrow its share.

    ``trim_rad`` [rad] the larger standing TCC trim of the two tilt axes in ip = 9, where the
    thrust holds the weight: at A it becomes ``A / g_m`` times that (``trim_share_max``).
    """
    a = g[V_A_PR]
    if g[V_TRIM_SHARE] > 0.0 and trim_rad > 0.0:
        a_trim = g[V_TRIM_SHARE] * g[D_TCC_MAX] * g[V_G] / trim_rad
        a = min(a, max(a_trim, g[V_A_PR_MIN]))
    return a


@flight_function
def intense_braking_forecast(g, a_m_s2, h_m, vr_m_s):
    """[s] dt_it = (h - h_it) / |Vr| - it_lead, the time left before intense braking at A."""
    speed = max(abs(vr_m_s), 1e-3)
    h_it = g[V_H_K] + 0.5 * vr_m_s * vr_m_s / (a_m_s2 - g[V_G])
    return (h_m - h_it) / speed - g[V_IT_LEAD]


@flight_function(inline="always")
def upr_cycle(s, g, t_s, h_m, vr_m_s, drift_m_s, dt_s, dvdm_fix, horizontal_m_s, trim_rad):
    """Advance the mode logic by one cycle and form the TCD command [rad] (eq. 4).

    ``h_m``, ``vr_m_s``: navigation height and vertical speed (up positive); ``drift_m_s``: the
    horizontal speed for the engine-start forecast; ``dvdm_fix``: the navigation has had a DVDM
    solution (ip 5 -> 6); ``horizontal_m_s``: the navigation's horizontal speed (ip = 11);
    ``trim_rad``: C_3's standing TCC trim (:func:`intense_braking_acceleration`, ip = 9).
    """
    ip = int(s[U_IP])
    s[U_DT_TR] = s[U_DT_IT] = math.nan
    if ip <= 4:
        if t_s - s[U_MODE_T + 1] >= g[Y_TIMES + ip - 1] - 1e-9:
            ip = ip + 1
            s[U_MODE_T + ip] = t_s
    elif ip == 5:
        if dvdm_fix:
            ip = 6
            s[U_MODE_T + 6] = t_s
    elif ip == 6:
        dt_tr = (h_m - engine_start_height(g, vr_m_s, drift_m_s)) / max(abs(vr_m_s), 1e-3)
        s[U_DT_TR] = dt_tr
        s[U_COUNT] = s[U_COUNT] + 1 if dt_tr < 0 else 0.0
        if s[U_COUNT] >= g[V_FORECAST]:
            ip = 7
            s[U_MODE_T + 7] = t_s
            s[U_T_MAX] = forecast_t_max_s(g, vr_m_s, drift_m_s)
    elif ip == 7 and t_s - s[U_MODE_T + 7] >= g[V_WARMUP] - 1e-9:
        ip = 8
        s[U_MODE_T + 8] = t_s
    elif ip == 8 and t_s - s[U_MODE_T + 8] >= g[V_OPEN_LOOP] - 1e-9:
        ip = 9
        s[U_MODE_T + 9] = t_s
        s[U_V_PR9] = abs(vr_m_s)
    if ip == 9:
        s[U_A_IT] = intense_braking_acceleration(g, trim_rad)
        s[U_DT_IT] = intense_braking_forecast(g, s[U_A_IT], h_m, vr_m_s)
        if s[U_DT_IT] < 0:
            ip = 10
            s[U_MODE_T + 10] = t_s
    s[U_IP] = ip
    if ip < 9:  # the TCD goes to the warm-up angle at ip = 3
        s[U_V_PR], s[U_DV] = math.nan, 0.0
        return g[V_DEL_WARMUP] if ip >= 3 else g[D_TCD_MIN]
    v_pr = 0.0
    if ip == 10:
        v_pr = math.sqrt(2.0 * max(h_m - g[V_H_K], 0.0) * (s[U_A_IT] - g[V_G]))
        if v_pr <= g[V_CPC] + g[V_DV0]:
            ip = 11
            s[U_IP] = 11
            s[U_MODE_T + 11] = t_s
            excess = max(abs(vr_m_s) - g[V_CPC] - g[V_DV0], 0.0)
            s[U_DV0_11] = g[V_DV0] + g[V_DV0_CATCH] * excess
    if ip == 9:
        v_pr = s[U_V_PR9] + g[V_IP9_RATE] * (t_s - s[U_MODE_T + 9])
    elif ip == 11:
        v_pr = g[V_CPC] + s[U_DV0_11] * math.exp(-(t_s - s[U_MODE_T + 11]) / g[V_DV_T])
        v_pr /= 1.0 + g[V_IP11_SLOW] * max(horizontal_m_s - g[V_IP11_FREE], 0.0)
        if g[V_IP11_FUNNEL] > 0.0:
            v_pr = min(v_pr, g[V_CPC] + max(h_m - g[V_IP11_FLOOR], 0.0) / g[V_IP11_FUNNEL])
    seg = SEG9 + (ip - 9) * SEG_N
    dv = -vr_m_s - v_pr
    s[U_V_PR], s[U_DV] = v_pr, dv
    cmd = g[seg + S_DEL] + g[seg + S_VR] * dv + g[seg + S_INT] * s[U_INTEGRAL]
    # anti-windup: integrate only while the command is inside the TCD range or moving back
    saturated = (cmd >= g[D_TCD_MAX] and dv > 0) or (cmd <= g[D_TCD_MIN] and dv < 0)
    if not saturated:
        s[U_INTEGRAL] += dv * dt_s
    return min(max(cmd, g[D_TCD_MIN]), g[D_TCD_MAX])
