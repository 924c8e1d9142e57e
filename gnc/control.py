"""Control blocks C_1 (damping), C_2 (LTE flags) and C_3 (orientation - horizontal speed).

Body axes: X_b the thrust axis (roll), Y_b, Z_b the tilt axes. With the chamber layout of the
reference lander (1, 3 on +-Y_b; 2, 4 on +-Z_b) the TCC1 drive (the paper's Del_PRT(2), chambers
1 <-> 3) turns the lander about Z_b and TCC2 (Del_PRT(3), chambers 2 <-> 4) about Y_b; the paper's
own axis letters differ, the laws are the same.

C_3 (loops closed, ip >= 9): ``F_pr = kvn (Vn_pr - Vn_nav) + kvn_int int(Vn_pr - Vn_nav) dt`` is
the tilt vector of the thrust axis towards the wanted acceleration (the paper's
``F_y = -S_vy (V_x - Vnx_pr)``, ``F_x = S_vx (V_y - Vny_pr)``), limited to F_max and rate-limited
to W_max. ``Vn_pr`` is ``vn_pr`` along the drift while ``t < t_max`` after loop closure (off when
the drift exceeds ``Vn_min``, and ``vn_zero_lead_s`` before intense braking); the speed integral
is not in the paper's law and starts afresh at ip = 10 (measured: see ``results/gains/paper.toml``).
The error
quaternion ``Pe = conj(Q_nav) * Q_pr`` gives ``Er_i = 2 Pe(0) Pe(i)``; the TCC command is
``Sn (Er - T (W_nav - W_pr)) + S int(Er) dt + DelK_0`` per tilt axis (the paper's Del_PRT(2),
Del_PRT(3), with Sn, T, S and DelK per axis and segment), ``W_pr`` the programmed body rate from
the change of ``Q_pr`` over the cycle. The trim ``S int(Er) dt + DelK_0`` may be scheduled on the
thrust, ``n^p (S int(Er / n^p) dt + DelK_0)`` with n the IMU's specific force over g_m: the
torques it holds (a weak chamber, an offset centre of mass) grow with the thrust (the paper's law:
p = 0).

C_2: the LTE flags ix, iy, iz are the signs of the PD signal ``Er - T (W - W_pr)`` about X_b,
Y_b, Z_b where it leaves its dead zone (roll has its own, tighter, zone: the LTEs alone hold it);
Table 1 (:mod:`gnc.lte_table`) gives the engines.

C_1 (before loop closure, from the "Damping" flag): the zones act on the roll rate W_x: above
``w_high`` the four engines whose torques oppose it fire for ``dt_max``, between ``w_low`` and
``w_high`` two of them fire for ``dt_min``. (The paper lists engines 1, 3, 5, 7 for a positive
rate: with its sign convention those oppose the rate; with this lander's geometry the opposing set
for a positive rate is 2, 4, 6, 8.) An engine stays on until its duration has run out unless
commanded again.

Flight software, written once (:mod:`gnc.jit`): the C_3 state is one float array (layout
``K_*``), the C_1 timers another (8,); commands go to the command array of :mod:`gnc.onboard`
(``cmd[1:3]`` TCC1, TCC2; ``cmd[4:12]`` the LTE levels).
"""
from __future__ import annotations

import math

from .gains_array import (
    C1_DT_MAX,
    C1_DT_MIN,
    C1_W_HIGH,
    C1_W_LOW,
    D_TCC_MAX,
    H_F_MAX,
    H_F_MAX_W,
    H_KVN,
    H_KVN_INT,
    H_TRIM_EXP,
    H_VN_LEAD,
    H_VN_MIN,
    H_VN_PR,
    H_W_MAX,
    L_DEAD,
    L_ROLL_DEAD,
    L_T,
    S_DELK,
    S_S,
    S_SN,
    S_T,
    SEG9,
    SEG_N,
    V_G,
    V_T_MAX,
)
from .jit import flight_function
from .lte_table import LTE_TABLE
from .quaternion import qmul, tilt_program

# C_3 state: started, withdrawal direction (2), speed program off, integrals of the speed and
# attitude errors (2 + 2), programmed tilt (2), previous Q_pr stored, previous Q_pr (4); then what
# the TMI shows of this cycle: Vn_pr (2), Er (3); the mode of the previous cycle; the integral of
# the navigated horizontal velocity before loop closure (2) and its duration; the specific force
# over g_m, filtered (the thrust ratio n of the trim's schedule; 0: not yet measured)
K_STARTED, K_DIR, K_OFF, K_INT_VN, K_INT_ER, K_TILT, K_HAS_PREV, K_Q_PREV = 0, 1, 3, 4, 6, 8, 10, 11
K_VN_PR, K_ER, K_IP_PREV, K_DRIFT, K_DRIFT_T = 15, 17, 20, 21, 23
K_THRUST = 24
K_SIZE = 25
THRUST_FILTER_S = 0.1
"""[s] time constant of the specific-force filter of the trim's schedule: the drives' lag."""


@flight_function
def c3_observe_drift(k, vx_m_s, vy_m_s, dt_s):
    """Add one cycle of navigated horizontal velocity to the drift average (before closure).

    Under the parachute the lander swings: its velocity at any one cycle carries the swing, the
    mean over the descent is the drift the casing and parachute share.
    """
    k[K_DRIFT] += vx_m_s * dt_s
    k[K_DRIFT + 1] += vy_m_s * dt_s
    k[K_DRIFT_T] += dt_s


@flight_function
def drift_mean(k, vx_m_s, vy_m_s):
    """[m/s] the drift (x, y): the mean of :func:`c3_observe_drift` so far, else ``(vx, vy)``."""
    if k[K_DRIFT_T] > 0.0:
        return k[K_DRIFT] / k[K_DRIFT_T], k[K_DRIFT + 1] / k[K_DRIFT_T]
    return vx_m_s, vy_m_s


@flight_function
def drift_speed(k, vx_m_s, vy_m_s):
    """[m/s] the magnitude of :func:`drift_mean`."""
    ax, ay = drift_mean(k, vx_m_s, vy_m_s)
    return math.sqrt(ax * ax + ay * ay)


@flight_function
def c3_start(k, g, vx_m_s, vy_m_s, vr_m_s, attitude_error_rad, forecast_t_max_s):
    """Loop closure: fix the withdrawal direction and whether the speed program is on.

    Withdraw along the drift (the parachute and casing drift with the lander), averaged over the
    DVDM-corrected cycles before closure (:func:`c3_observe_drift`; the velocity at closure when
    there were none). An attitude error ``d`` rotates the navigated velocity: its horizontal part
    is wrong by up to ``|Vr| d``, so a smaller drift has no direction to trust and the
    withdrawal goes along X_l. ``attitude_error_rad`` is that ``d``: the error-state filter's own
    3-sigma, or the gain ``drift_attitude_error_rad`` for the scalar filters, which do not
    estimate it. The speed program is off when the speed at closure exceeds Vn_min (the paper's
    law), or when the engine-start forecast planned no withdrawal: its t_max at "Start"
    (``forecast_t_max_s``, NaN when no forecast was flown) is shorter than t_max_s. A drift near
    Vn_min can be above it under the parachute and below it at closure; a withdrawal flown then
    meets intense braking within seconds (the paper's law, one t_max, never plans short).
    """
    ax, ay = drift_mean(k, vx_m_s, vy_m_s)
    drift = math.sqrt(ax * ax + ay * ay)
    if drift > abs(vr_m_s) * attitude_error_rad:
        k[K_DIR], k[K_DIR + 1] = ax / drift, ay / drift
    else:
        k[K_DIR], k[K_DIR + 1] = 1.0, 0.0
    speed = math.sqrt(vx_m_s * vx_m_s + vy_m_s * vy_m_s)
    k[K_OFF] = 1.0 if speed > g[H_VN_MIN] or forecast_t_max_s < g[V_T_MAX] else 0.0
    k[K_STARTED] = 1.0


@flight_function(inline="always")
def c3_cycle(k, g, ip, t_since_closure_s, dt_it_s, vx, vy, q_nav, w_nav, dt_s,
             specific_force_m_s2, cmd):
    """One cycle of C_3 and C_2: TCC1, TCC2 into ``cmd[1:3]``, the LTE levels into ``cmd[4:12]``.

    ``specific_force_m_s2`` [m/s^2] the IMU's specific force of the cycle (the trim's schedule).
    """
    on = (k[K_OFF] == 0.0 and ip == 9 and t_since_closure_s < g[V_T_MAX]
          and not dt_it_s < g[H_VN_LEAD])
    if on:
        vnx, vny = g[H_VN_PR] * k[K_DIR], g[H_VN_PR] * k[K_DIR + 1]
    else:
        vnx, vny = 0.0, 0.0
    k[K_VN_PR], k[K_VN_PR + 1] = vnx, vny
    if ip >= 10 and k[K_IP_PREV] < 10:  # intense braking: the speed integral starts afresh
        k[K_INT_VN] = k[K_INT_VN + 1] = 0.0
    k[K_IP_PREV] = ip
    ex, ey = vnx - vx, vny - vy
    fx = g[H_KVN] * ex + g[H_KVN_INT] * k[K_INT_VN]
    fy = g[H_KVN] * ey + g[H_KVN_INT] * k[K_INT_VN + 1]
    fi = math.sqrt(fx * fx + fy * fy)
    f_max = g[H_F_MAX_W] if on else g[H_F_MAX]
    if fi > f_max:
        fx, fy = fx * f_max / fi, fy * f_max / fi
    else:  # anti-windup: integrate only while the tilt is not limited
        k[K_INT_VN] += ex * dt_s
        k[K_INT_VN + 1] += ey * dt_s
    dx, dy = fx - k[K_TILT], fy - k[K_TILT + 1]
    step = math.sqrt(dx * dx + dy * dy)
    limit = g[H_W_MAX] * dt_s
    if step > limit:
        dx, dy = dx * limit / step, dy * limit / step
    k[K_TILT], k[K_TILT + 1] = k[K_TILT] + dx, k[K_TILT + 1] + dy

    p0, p1, p2, p3 = tilt_program(k[K_TILT], k[K_TILT + 1])
    e0, e1, e2, e3 = qmul(q_nav[0], -q_nav[1], -q_nav[2], -q_nav[3], p0, p1, p2, p3)
    if e0 < 0:
        e0, e1, e2, e3 = -e0, -e1, -e2, -e3
    er = (2 * e0 * e1, 2 * e0 * e2, 2 * e0 * e3)
    k[K_ER], k[K_ER + 1], k[K_ER + 2] = er
    if k[K_HAS_PREV] == 0.0:
        w_pr = (0.0, 0.0, 0.0)
    else:
        d = qmul(k[K_Q_PREV], -k[K_Q_PREV + 1], -k[K_Q_PREV + 2], -k[K_Q_PREV + 3],
                  p0, p1, p2, p3)
        w_pr = (2 * d[1] / dt_s, 2 * d[2] / dt_s, 2 * d[3] / dt_s)
    k[K_HAS_PREV] = 1.0
    k[K_Q_PREV], k[K_Q_PREV + 1], k[K_Q_PREV + 2], k[K_Q_PREV + 3] = p0, p1, p2, p3

    n = specific_force_m_s2 / g[V_G]
    if k[K_THRUST] == 0.0:
        k[K_THRUST] = n
    else:
        k[K_THRUST] += (n - k[K_THRUST]) * min(dt_s / THRUST_FILTER_S, 1.0)
    schedule = max(k[K_THRUST], 0.1) ** g[H_TRIM_EXP]  # n^p; 1.0 for the paper's p = 0
    seg = SEG9 + (ip - 9) * SEG_N
    tcc_max = g[D_TCC_MAX]
    for j in range(2):  # Y_b -> TCC2 (cmd[2]), Z_b -> TCC1 (cmd[1])
        axis = j + 1
        c = g[seg + S_SN + j] * (er[axis] - g[seg + S_T + j] * (w_nav[axis] - w_pr[axis]))
        c += schedule * (g[seg + S_S + j] * k[K_INT_ER + j] + g[seg + S_DELK + j])
        if abs(c) < tcc_max or c * er[axis] < 0:
            k[K_INT_ER + j] += er[axis] * dt_s / schedule
        cmd[2 - j] = min(max(c, -tcc_max), tcc_max)
    lte_levels(g, er, w_nav, w_pr, cmd)


@flight_function
def c3_trim_rad(k, g):
    """[rad] the larger |S int(Er) dt + DelK_0| of the two tilt axes with ip = 9's settings.

    The integral part of the TCC command where the thrust holds the weight (n = 1 of its
    schedule): the torque the drive holds against, standing.
    """
    trim = 0.0
    for j in range(2):
        trim = max(trim, abs(g[SEG9 + S_S + j] * k[K_INT_ER + j] + g[SEG9 + S_DELK + j]))
    return trim


@flight_function(inline="always")
def _flag(s, zone):
    return 0 if abs(s) <= zone else (1 if s > 0 else -1)


@flight_function
def lte_levels(g, er, w, w_pr, cmd):
    """C_2: the LTE levels of Table 1 for the PD signal ``Er - T (W - W_pr)`` into ``cmd[4:12]``."""
    f0 = _flag(er[0] - g[L_T] * (w[0] - w_pr[0]), g[L_ROLL_DEAD])
    f1 = _flag(er[1] - g[L_T] * (w[1] - w_pr[1]), g[L_DEAD])
    f2 = _flag(er[2] - g[L_T] * (w[2] - w_pr[2]), g[L_DEAD])
    row = LTE_TABLE[f0 + 1, f1 + 1, f2 + 1]
    for j in range(8):
        cmd[4 + j] = row[j]


@flight_function(inline="always")
def c1_cycle(timers, g, w_roll_rad_s, dt_s, cmd):
    """C_1 rate damping on the roll rate; LTE levels into ``cmd[4:12]``."""
    n, first, duration = 0, 0, 0.0
    if w_roll_rad_s > g[C1_W_HIGH]:
        n, first, duration = 4, 1, g[C1_DT_MAX]  # engines 2, 4, 6, 8
    elif w_roll_rad_s < -g[C1_W_HIGH]:
        n, first, duration = 4, 0, g[C1_DT_MAX]  # engines 1, 3, 5, 7
    elif w_roll_rad_s > g[C1_W_LOW]:
        n, first, duration = 2, 3, g[C1_DT_MIN]  # engines 4, 8
    elif w_roll_rad_s < -g[C1_W_LOW]:
        n, first, duration = 2, 2, g[C1_DT_MIN]  # engines 3, 7
    step = 2 if n == 4 else 4
    for i in range(n):
        j = first + step * i
        timers[j] = max(timers[j], duration)
    for j in range(8):
        cmd[4 + j] = 1.0 if timers[j] > 1e-12 else 0.0
        timers[j] = max(timers[j] - dt_s, 0.0)
