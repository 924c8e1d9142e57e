"""The flight loop itself: one numba-compilable function over plain arrays, written once.

:func:`fly_arrays` flies one landing cycle by cycle: the sensor truth models
(:mod:`dynamics.sensors`) read the true state, the onboard software
(:func:`gnc.onboard.onboard_cycle`) turns their data into commands, and the plant
(:mod:`dynamics.plant`: one RK4 step per 10 ms cycle in free flight, two of 5 ms while the riser
or a leg can load the lander) moves the true state. The
right-hand side that the IMU's increments take at the end of a cycle is the first stage of the
next cycle's first RK4 step (all but the drives' and thrust's rates, which the new commands
enter; anew when an LTE or the riser steps).

* Under the parachute (ip < 8) the riser is attached (``u[RISER_ATTACHED] = 1``): the lander
  swings below the canopy, whose drag holds the descent; the accelerometers read what the riser
  pulls. The separation command detaches it; the canopy then falls on its own.
* Latency (``cs[P_SENSOR_DELAY]``, ``cs[P_ACTUATOR_DELAY]``, whole cycles; zero unless the
  world has it): what the sensors give at cycle ``i`` reaches the software at cycle
  ``i + sensor delay``, and the commands it computes at cycle ``i`` act from cycle
  ``i + actuator delay``; before the first arrives, the software sees the first sample (with no
  DVDM poll) and the actuators get the first command, as from a computer that ran before the
  flight began. Both are rings of rows; the TMI records the software's own commands, the plant
  flies the ones that arrived.
* Gusts (``cs[P_GUSTS]``, :mod:`dynamics.gusts`): the air's velocity on the mean wind, held
  over a cycle in the plant's ``p[GUST_L]`` (of a copy of ``p``), drawn at the start from its
  stationary law (``gust_noise[0]``) and stepped at the start of each later cycle from the state
  there (``gust_noise[cycle]``); the right-hand side is then taken anew, as for an input that
  steps.
* Sensor geometry (``cs[P_GEOMETRY]``): the IMU's accelerometers read the specific force at
  the unit (``dynamics.sensors.lever_arm_force`` of its arm from the case's centre of mass) and
  both its increments come in its own axes (``ip[I_MIS]``); each DVDM beam starts at its antenna
  (``vp[V_ANT_B]``, less the case's centre of mass). The software is not told: it takes
  the increments as the body's at the centre of mass, and the beams as from there.
* Mass properties (``p[MASS_PROPERTIES_ON]``, :mod:`dynamics.mass_properties`): the centre of
  mass moves with the propellant left, so the sensors' arms are taken from it at each state
  (``arm_from_cm``), and the touch sensors' feet too (``feet_from_cm``: where the plant's legs
  are).
* Rough terrain (``tp[T_ON]``, :mod:`dynamics.rough_terrain`): each DVDM beam ranges to its
  first hit on the swells and rocks (``dvdm_measure_rough``); below 20 m each cycle sets every
  foot's tangent plane of the ground under it in the plant's ``p[FOOT_GROUND]`` (of the copy of
  ``p``; the case's plane above 20 m) from the state at the cycle's start, and the right-hand
  side is taken anew; the touch sensors and the contact read the feet's heights above that
  ground (``feet_ground``).
* The legs meet the ground (``p[GROUND_CONTACT] = 1``). The first cycle at which a foot reaches
  the ground is the *contact*: its state is the one judged against the touchdown limits. The
  flight goes on through the touch sensors, the engine "Stop", the thrust tail-off and the legs
  until the lander is at rest (speed and rate below ``P_REST_*`` for ``P_REST_HOLD_S``) or has
  tipped over (tilt beyond 90 deg), at most ``P_AFTER_S`` after contact.

Layouts: case scalars ``P_*``, results ``R_*``. :mod:`sim.flight` packs the arrays from the
objects of a scenario and unpacks the results.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from marsbrake.dynamics import layout
from marsbrake.dynamics.gusts import W20_HEIGHT_M, dryden_low_altitude
from marsbrake.dynamics.plant import (
    _add_aero,
    _drive_rates,
    _rhs,
    _rhs_but_aero,
    _rk4_inplace,
    lte_mass_flow_kg_s,
)
from marsbrake.dynamics.plant_aero import wind_fraction
from marsbrake.dynamics.plant_loads import _legs_over, _near_ground, rotation_LB
from marsbrake.dynamics.plant_mass import arm_from_cm, feet_from_cm, mass_properties
from marsbrake.dynamics.rough_terrain import T_ON
from marsbrake.dynamics.sensors import (
    I_POS,
    I_RATE_LIM,
    V_ANT_B,
    dvdm_measure,
    dvdm_measure_rough,
    foot_heights,
    height,
    imu_measure,
    lever_arm_force,
)
from marsbrake.dynamics.terrain_queries import feet_ground
from marsbrake.gnc.gains_array import LAYOUT_ID
from marsbrake.gnc.guidance import U_IP, U_MODE_T
from marsbrake.gnc.navigation import N_H, N_IMU_LOST, N_V
from marsbrake.gnc.onboard import (
    M_ENGINE_ON,
    M_LTE,
    M_SEPARATE,
    M_SIZE,
    M_STOP,
    M_TCC1,
    M_TCC2,
    M_TCD,
    onboard_cycle,
    telemetry_row,
)

from .flight_parts import (
    delayed_row,
    feet_now,
    in_window,
    ring_row,
    step_gust,
    tilt_deg,
    to_imu_axes,
)

PLANT_SUBSTEPS = 2
"""[-] RK4 steps of the plant per control cycle while a foot is within reach of the ground: the
legs' springs, dampers and friction are the stiff terms. In free flight the case scalar
``P_FREE_SUBSTEPS`` (``sim.flight.FREE_FLIGHT_SUBSTEPS``) steps instead, and under the riser
(no foot near) ``P_RISER_SUBSTEPS`` (``sim.flight.RISER_SUBSTEPS``): the fastest free dynamics,
the drives' and the thrust's first-order lags, and the riser's axial mode with the canopy
(45 rad/s) need no more (``benchmarks/step_size.py``)."""
# case scalars
P_DT, P_G, P_DRY_MASS, P_N_CYCLES, P_POLL, P_SEPARATED = 0, 1, 2, 3, 4, 5
P_SAT_T0, P_SAT_T1, P_SAT_LIMIT, P_LOST_ABOVE, P_LOST_BEAM, P_LOST_BEAM_T = 6, 7, 8, 9, 10, 11
P_GX, P_GY, P_NORMAL, P_TRIGGER = 12, 13, 14, 17
P_AFTER_S, P_REST_SPEED, P_REST_RATE, P_REST_HOLD_S = 18, 19, 20, 21
P_FREE_SUBSTEPS, P_RISER_SUBSTEPS, P_SENSOR_DELAY, P_ACTUATOR_DELAY, P_GUSTS = 22, 23, 24, 25, 26
P_GEOMETRY = 27
P_SIZE = 28
# results: status and cause, times [s of flight], maxima, counts; mode start times and true
# masses; the navigation's h and v_L at the end; the true state at the end, at separation and at
# contact
R_STATUS, R_CAUSE, R_T, R_T_SEP, R_MAX_TILT, R_MAX_DP, R_SEPARATED, R_N = 0, 1, 2, 3, 4, 5, 6, 7
R_T_CONTACT, R_T_STOP, R_RESTED = 8, 9, 10
R_MODE_T, R_MODE_MASS, R_NAV = 11, 23, 35
R_X = R_NAV + 4
R_X_SEP = R_X + layout.NX
R_X_CONTACT = R_X_SEP + layout.NX
R_X_CONTACT_ROW = R_X_CONTACT + layout.NX
"""The true state at the start of the contact cycle: the time of the contact TMI row."""
R_LTE_FUEL_CONTACT = R_X_CONTACT_ROW + layout.NX
"""[kg] the stabilisation engines' propellant from separation to contact (the braking engine's is
the rest of the mass lost over that time)."""
R_SIZE = R_LTE_FUEL_CONTACT + 1
CAUSES = ("", "fuel-exhausted", "timeout", "imu-lost")
STATUS_OK, STATUS_NONFINITE, STATUS_STALE, STATUS_MORE_NOISE = 0, 1, 2, 3
N_TRUTH = layout.NX + 4
"""Columns of a recorded truth row: the state, then the four chamber thrusts [N]."""
# a row of what the sensors give the software: IMU increments, the DVDM poll, the touch sensors
S_DTH, S_DV, S_POLL, S_BEAM, S_RANGE, S_VEL, S_VALID, S_TOUCH = 0, 3, 6, 7, 8, 9, 10, 11
S_SIZE = 19


@numba.njit(cache=True, error_model="numpy")
def fly_arrays(x0, p, c, cs, ip, vp, feet, tp, outages, chatter, o, ns, beams, nc, us, ks,
               timers, g, imu_noise, dvdm_noise, gust_noise, out, tm, tm_contact, rec_tm,
               rec_truth):
    """Fly one landing into ``out`` (layout ``R_*``); the last and the contact TMI rows.

    ``x0`` initial state, ``p`` (1, NP) plant parameters, ``c`` plant constants, ``cs`` case
    scalars (``P_*``), ``ip``/``vp``/``feet`` IMU, DVDM and feet parameters, ``tp`` the rough
    terrain (``dynamics.rough_terrain.pack_terrain``; ``tp[T_ON] = 0``: none), ``outages`` fault
    windows (beam, t from separation) and ``chatter`` bands (leg, true height), then the
    onboard state (:class:`gnc.onboard.OnboardState`), the noise rows (IMU, DVDM, gusts: no
    rows without them), and the recording arrays
    (``rec_tm`` (n, T_SIZE), ``rec_truth`` (n, N_TRUTH); zero rows: no recording).
    """
    if g[0] != LAYOUT_ID:
        out[R_STATUS] = STATUS_STALE
        return
    record = rec_tm.shape[0] > 0
    dt, dry_mass = cs[P_DT], cs[P_DRY_MASS]
    n_cycles, poll_cycles = int(cs[P_N_CYCLES]), int(cs[P_POLL])
    free_substeps, riser_substeps = int(cs[P_FREE_SUBSTEPS]), int(cs[P_RISER_SUBSTEPS])
    gx, gy, normal = cs[P_GX], cs[P_GY], cs[P_NORMAL:P_NORMAL + 3]
    nx = x0.shape[0]
    xb = np.empty((1, nx))
    xb[0] = x0
    xn = np.empty((1, nx))
    u = np.zeros((1, layout.NU))
    pw = p.copy()  # the plant's parameters: the gust is set in them, cycle by cycle
    ur, pr = u[0], pw[0]  # the rows the plant reads (views: their entries are set below)
    gusts = cs[P_GUSTS] != 0.0
    rough = tp[T_ON] != 0.0
    foot_ground = pr[layout.FOOT_GROUND]  # a view: the feet's planes the plant reads
    planes = np.empty(12)  # the feet's planes at the end of the last cycle's step
    planes_ahead = False  # they (and ``heights``) are this cycle's: no second look-up
    clear_m = cs[P_TRIGGER] + 1.0  # a foot this far over the terrain's top: nothing to look up
    gust, w20, dryden = np.zeros(3), 0.0, np.full(5, math.nan)
    if gusts:  # the mean wind at 20 ft sets the intensities
        w20 = (wind_fraction(W20_HEIGHT_M, pr[layout.WIND_LAYER_M], pr[layout.ROUGHNESS_M])
               * math.hypot(pr[35], pr[36]))  # p[LANDER_WIND_L]
        sh, sv, _, _ = dryden_low_altitude(height(x0, cs[P_GX], cs[P_GY]), w20)
        gust[0], gust[1], gust[2] = (sh * gust_noise[0, 0], sh * gust_noise[0, 1],
                                     sv * gust_noise[0, 2])
        pr[39], pr[40], pr[41] = gust[0], gust[1], gust[2]  # p[GUST_L]
    xdot, aux = np.empty(nx), np.zeros(10)
    xdot_next, aux_next = np.empty(nx), np.zeros(10)  # at the end of a cycle, under the next gust
    k1, k2, k3, k4, z, aux_rk = (np.empty(nx), np.empty(nx), np.empty(nx), np.empty(nx),
                                 np.empty(nx), np.empty(10))
    x_sep, x_contact = np.full(nx, math.nan), np.full(nx, math.nan)
    x_contact_row = np.full(nx, math.nan)
    u_prev = np.zeros(layout.NU)
    cmd = np.zeros(M_SIZE)
    dth, dv, dth_true, dv_true = np.empty(3), np.empty(3), np.zeros(3), np.empty(3)
    f_b, f_end, touch, heights = np.empty(3), np.empty(3), np.zeros(8), np.empty(4)
    geometry = cs[P_GEOMETRY] != 0.0
    imu_x, imu_y, imu_z = ip[I_POS], ip[I_POS + 1], ip[I_POS + 2]  # from the reference point
    # with the mass properties on, the feet (the touch sensors') are from the moving centre of
    # mass, as the plant's legs are; else from the reference point, as before the effect
    moving_cm = pr[layout.MASS_PROPERTIES_ON] != 0.0
    feet_cm = feet.copy()
    sensor_delay, actuator_delay = int(cs[P_SENSOR_DELAY]), int(cs[P_ACTUATOR_DELAY])
    sensed = np.zeros((sensor_delay + 1, S_SIZE))  # rings: row i % (delay + 1) is cycle i's
    commanded = np.zeros((actuator_delay + 1, M_SIZE))
    separated = cs[P_SEPARATED] != 0.0
    t_sep = 0.0 if separated else math.nan
    if separated:
        x_sep[:] = xb[0]
    u[0, layout.RISER_ATTACHED] = 0.0 if separated else 1.0
    u_prev[:] = u[0]
    _rhs(xb[0], ur, pr, c, xdot, aux)
    f_b[:] = aux[0:3]
    if geometry:  # the IMU's arm from the case's centre of mass [m]
        arm_x, arm_y, arm_z = arm_from_cm(imu_x, imu_y, imu_z, xb[0], pr, c)
        lever_arm_force(f_b, xdot, xb[0], arm_x, arm_y, arm_z)
    for i in range(3):
        dv_true[i] = f_b[i] * dt
        dth_true[i] = xb[0, 10 + i] * dt
    if geometry:
        to_imu_axes(ip, dth_true)
        to_imu_axes(ip, dv_true)
    imu_measure(ip, dth_true, dv_true, dt, ip[I_RATE_LIM], imu_noise[0], dth, dv)
    dvdm_lost = False
    max_tilt = max_dp = 0.0
    beam, n_polls, cause, t = 0, 0, 0, 0.0
    t_contact = t_stop = math.nan
    rest_s, rested, done = 0.0, False, False
    n_flown, last_ip = 0, -1.0
    lte_fuel_contact = 0.0
    mode_mass = out[R_MODE_MASS:R_MODE_MASS + 12]
    mode_mass[:] = math.nan
    for cycle in range(n_cycles):
        if (cycle + 1 >= imu_noise.shape[0] or n_polls >= dvdm_noise.shape[0]
                or (gusts and cycle + 1 >= gust_noise.shape[0])
                or (record and cycle >= rec_tm.shape[0])):
            out[R_STATUS] = STATUS_MORE_NOISE
            return
        x = xb[0]
        t_rel = t - t_sep if separated else -math.inf
        saturated = in_window(cs[P_SAT_T0], t_rel, cs[P_SAT_T1])
        rate_lim = cs[P_SAT_LIMIT] if saturated else ip[I_RATE_LIM]
        poll = cycle % poll_cycles == 0
        s_beam, s_range, s_vel, s_valid = 0, math.nan, math.nan, False
        if poll:
            ant_x = ant_y = ant_z = 0.0  # the beam's antenna from the case's centre of mass
            if geometry:
                a0 = V_ANT_B + 3 * beam
                ant_x, ant_y, ant_z = arm_from_cm(vp[a0], vp[a0 + 1], vp[a0 + 2], x, pr, c)
            if rough:
                lock, s_range, s_vel = dvdm_measure_rough(vp, beam, x, normal, gx, gy,
                                                          dvdm_noise[n_polls], ant_x, ant_y,
                                                          ant_z, tp)
            else:
                lock, s_range, s_vel = dvdm_measure(vp, beam, x, normal, dvdm_noise[n_polls],
                                                    ant_x, ant_y, ant_z)
            n_polls += 1
            dvdm_lost = dvdm_lost or height(x, gx, gy) <= cs[P_LOST_ABOVE]
            blocked = dvdm_lost or (beam == cs[P_LOST_BEAM] and t_rel >= cs[P_LOST_BEAM_T])
            for j in range(outages.shape[0]):
                if outages[j, 0] == beam and in_window(outages[j, 1], t_rel, outages[j, 2]):
                    blocked = True
            s_beam, s_valid = beam, lock and not blocked
            beam = (beam + 1) % 3
        h_true = height(x, gx, gy)
        near = h_true < 20.0
        moved = False
        if rough:  # the ground under each foot for this cycle; the case's plane far above
            if near and not planes_ahead:
                feet_ground(x, pr, feet_from_cm(feet, feet_cm, x, pr, c), tp, heights,
                            planes, clear_m)
            elif not near:
                planes[:] = 0.0
            for i in range(12):
                moved = moved or foot_ground[i] != planes[i]
            # the planes enter the right-hand side only where a foot can reach one
            # (_near_ground): xdot, made under the last ones, stands when no foot can reach
            # either the last or the new
            bore = moved and _near_ground(x, pr, c)
            foot_ground[:] = planes
            moved = moved and (bore or _near_ground(x, pr, c))
        planes_ahead = False
        if near:
            if not rough:
                foot_heights(x, feet_now(feet, feet_cm, x, pr, c, moving_cm), gx, gy, heights)
            for i in range(4):
                touch[2 * i] = touch[2 * i + 1] = 1.0 if heights[i] <= cs[P_TRIGGER] else 0.0
        else:
            touch[:] = 0.0
        for j in range(chatter.shape[0]):  # a spurious "contact" of one sensor, in height bands
            if in_window(chatter[j, 1], h_true, chatter[j, 2]):
                touch[2 * int(chatter[j, 0])] = 1.0
        if sensor_delay == 0:
            onboard_cycle(o, ns, beams, nc, us, ks, timers, g, dth, dv, poll, s_beam, s_range,
                          s_vel, s_valid, touch, dt, cmd)
        else:
            row = ring_row(sensed, cycle)
            row[S_DTH:S_DTH + 3], row[S_DV:S_DV + 3], row[S_TOUCH:S_TOUCH + 8] = dth, dv, touch
            row[S_POLL], row[S_BEAM], row[S_RANGE], row[S_VEL], row[S_VALID] = (
                1.0 if poll else 0.0, s_beam, s_range, s_vel, 1.0 if s_valid else 0.0)
            row = delayed_row(sensed, cycle)
            if cycle < sensor_delay:  # nothing has arrived yet but the first sample
                row = row.copy()
                row[S_POLL] = 0.0
            onboard_cycle(o, ns, beams, nc, us, ks, timers, g, row[S_DTH:S_DTH + 3],
                          row[S_DV:S_DV + 3], row[S_POLL] != 0.0, int(row[S_BEAM]),
                          row[S_RANGE], row[S_VEL], row[S_VALID] != 0.0,
                          row[S_TOUCH:S_TOUCH + 8], dt, cmd)
        if actuator_delay == 0:
            act = cmd
        else:
            ring_row(commanded, cycle)[:] = cmd
            act = delayed_row(commanded, cycle)
        if ns[N_IMU_LOST] != 0.0 and cause == 0:  # held past the navigation's limit
            cause = 3
        if us[U_IP] != last_ip:  # the true mass at the start of each mode entered
            last_ip = us[U_IP]
            for m in range(12):
                if math.isnan(mode_mass[m]) and not math.isnan(us[U_MODE_T + m]):
                    mode_mass[m] = x[13]

        if act[M_SEPARATE] != 0.0 and not separated:
            separated, t_sep = True, t
            x_sep[:] = x
            u[0, layout.RISER_ATTACHED] = 0.0
        if act[M_STOP] != 0.0 and math.isnan(t_stop):
            t_stop = t
        propellant_left = x[13] > dry_mass
        if not propellant_left and cause == 0:
            cause = 1
        u[0, 0], u[0, 1], u[0, 2] = act[M_TCD], act[M_TCC1], act[M_TCC2]
        on = act[M_ENGINE_ON] != 0.0 and act[M_STOP] == 0.0 and propellant_left
        u[0, 3] = 1.0 if on else 0.0
        for j in range(8):
            u[0, 4 + j] = act[M_LTE + j] if propellant_left else 0.0
        if separated and math.isnan(t_contact):
            lte_fuel_contact += lte_mass_flow_kg_s(ur, pr, c) * dt
        jumped = False  # an input that steps the force (an LTE, the riser): the IMU's trapezoid
        for j in range(4, layout.NU):  # starts from the force under the new input
            jumped = jumped or u[0, j] != u_prev[j]
            u_prev[j] = u[0, j]
        jumped = jumped or moved  # the feet's planes moved with them
        if jumped:
            _rhs(x, ur, pr, c, xdot, aux)
            f_b[:] = aux[0:3]
            if geometry:
                arm_x, arm_y, arm_z = arm_from_cm(imu_x, imu_y, imu_z, x, pr, c)
                lever_arm_force(f_b, xdot, x, arm_x, arm_y, arm_z)
        # xdot is the right-hand side at x: under this cycle's input if it jumped, else under
        # the last cycle's, which differs from this one's in the drives' and thrust's rates alone
        k1[:] = xdot
        _drive_rates(x, ur, pr, c, k1)

        y = xn[0]
        y[:] = x
        if _legs_over(y, pr, c, dt):
            substeps = free_substeps if ur[layout.RISER_ATTACHED] == 0.0 else riser_substeps
        else:
            substeps = PLANT_SUBSTEPS
        _rk4_inplace(y, ur, pr, c, dt, substeps, True, k1, k2, k3, k4, z, aux_rk)
        finite = True
        for i in range(nx):
            if not math.isfinite(y[i]):
                finite = False
        if not finite:
            telemetry_row(o, ns, nc, us, ks, cmd, tm)
            out[R_STATUS], out[R_T] = STATUS_NONFINITE, t + dt
            out[R_X:R_X + nx] = y
            return
        if gusts:  # the right-hand side at y under this cycle's gust and under the next's
            _rhs_but_aero(y, ur, pr, c, xdot, aux)  # (the next cycle's first stage), from one
            xdot_next[:] = xdot  # evaluation of everything but the aerodynamic load
            aux_next[:] = aux
            r00, r01, r02, r10, r11, r12, r20, r21, r22 = rotation_LB(y)  # (the gust moves
            cmx, cmy, cmz, ixx, iyy, izz = mass_properties(y, pr, c)  # neither)
            _add_aero(y, pr, c, xdot, aux, r00, r01, r02, r10, r11, r12, r20, r21, r22, cmx, cmy,
                      cmz, ixx, iyy, izz)
            step_gust(gust, gust_noise[cycle + 1], y, pr, gx, gy, w20, dryden, dt)
            _add_aero(y, pr, c, xdot_next, aux_next, r00, r01, r02, r10, r11, r12, r20, r21, r22,
                      cmx, cmy, cmz, ixx, iyy, izz)
        else:
            _rhs(y, ur, pr, c, xdot, aux)
        f_end[:] = aux[0:3]
        if geometry:
            arm_x, arm_y, arm_z = arm_from_cm(imu_x, imu_y, imu_z, y, pr, c)
            lever_arm_force(f_end, xdot, y, arm_x, arm_y, arm_z)
        for i in range(3):
            dth_true[i] = 0.5 * (x[10 + i] + y[10 + i]) * dt
            dv_true[i] = 0.5 * (f_b[i] + f_end[i]) * dt
        if geometry:
            to_imu_axes(ip, dth_true)
            to_imu_axes(ip, dv_true)
        imu_measure(ip, dth_true, dv_true, dt, rate_lim, imu_noise[cycle + 1], dth, dv)
        f_b[:] = f_end
        if gusts:  # the next cycle starts under its own gust
            xdot[:] = xdot_next
            f_b[:] = aux_next[0:3]
            if geometry:
                lever_arm_force(f_b, xdot, y, arm_x, arm_y, arm_z)
        xb, xn = xn, xb
        t = t + dt
        x = xb[0]
        n_flown = cycle + 1
        contact = not math.isnan(t_contact)
        if separated and not contact:
            max_tilt = max(max_tilt, tilt_deg(x))
            max_dp = max(max_dp, abs(aux[3] - aux[5]), abs(aux[4] - aux[6]))
        if record:
            telemetry_row(o, ns, nc, us, ks, cmd, rec_tm[cycle])
            rec_truth[cycle, :nx] = x
            rec_truth[cycle, nx:] = aux[3:7]
        if not contact:
            planes_ahead = near and rough
            if near and (feet_ground(x, pr, feet_from_cm(feet, feet_cm, x, pr, c), tp,
                                     heights, planes, clear_m) if rough
                         else foot_heights(x, feet_now(feet, feet_cm, x, pr, c, moving_cm), gx,
                                           gy, heights)) <= 0.0:
                t_contact = t
                x_contact[:] = x
                x_contact_row[:] = xn[0]  # before the step, as the navigation of the row
                telemetry_row(o, ns, nc, us, ks, cmd, tm_contact)
        else:  # on the legs: until at rest, tipped over, or out of time
            speed = math.sqrt(x[3] * x[3] + x[4] * x[4] + x[5] * x[5])
            rate = math.sqrt(x[10] * x[10] + x[11] * x[11] + x[12] * x[12])
            still = speed < cs[P_REST_SPEED] and rate < cs[P_REST_RATE] and not on
            rest_s = rest_s + dt if still else 0.0
            rested = rest_s >= cs[P_REST_HOLD_S] - 1e-9
            if rested or tilt_deg(x) > 90.0 or t - t_contact >= cs[P_AFTER_S] - 1e-9:
                done = True
                break
    if not done and cause == 0 and math.isnan(t_contact):  # never reached the ground
        cause = 2
    telemetry_row(o, ns, nc, us, ks, cmd, tm)
    out[R_STATUS], out[R_CAUSE], out[R_T], out[R_T_SEP] = STATUS_OK, cause, t, t_sep
    out[R_MAX_TILT], out[R_MAX_DP] = max_tilt, max_dp
    out[R_SEPARATED], out[R_N] = (1.0 if separated else 0.0), n_flown
    out[R_T_CONTACT], out[R_T_STOP], out[R_RESTED] = t_contact, t_stop, 1.0 if rested else 0.0
    out[R_X:R_X + nx] = xb[0]
    out[R_X_SEP:R_X_SEP + nx] = x_sep
    out[R_X_CONTACT:R_X_CONTACT + nx] = x_contact
    out[R_X_CONTACT_ROW:R_X_CONTACT_ROW + nx] = x_contact_row
    out[R_LTE_FUEL_CONTACT] = lte_fuel_contact
    out[R_MODE_T:R_MODE_T + 12] = us[U_MODE_T:U_MODE_T + 12]
    out[R_NAV], out[R_NAV + 1], out[R_NAV + 2], out[R_NAV + 3] = (
        ns[N_H], ns[N_V], ns[N_V + 1], ns[N_V + 2])
