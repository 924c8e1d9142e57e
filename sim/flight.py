"""One landing in closed loop: plant + sensors + onboard software, cycle by cycle. Written once.

Under the parachute (ip = 6, 7) the lander descends at the scenario's constant velocity, attitude
held (the parachute carries it; its drag balances the weight, so the accelerometers read +g up);
the engine's warm-up burns real propellant. At the separation command the plant takes over, with
the scenario's body rates. Touchdown is the first cycle at which a landing foot reaches the ground.

The loop (:func:`_fly`) is one numba-compilable function over plain arrays, built by
:func:`pack_case` from the objects of a scenario: the plant kernel (:mod:`dynamics.plant`), the
sensor truth models (:mod:`dynamics.sensors`) and the onboard software
(:func:`gnc.onboard.onboard_cycle`). The single landing, its replay and every campaign case fly
this one function; run with ``NUMBA_DISABLE_JIT=1`` it is the readable, debuggable reference
(``tests/sim/test_one_loop.py`` flies both and compares them cycle by cycle). Recording the
telemetry and the true trajectory is an option of the same loop.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numba
import numpy as np
from marsbrake.dynamics import Plant, VehicleParams, layout, load_vehicle
from marsbrake.dynamics.frames import quat_from_axis_angle, quat_multiply, tilted_attitude
from marsbrake.dynamics.plant import _rhs, _rk4_inplace
from marsbrake.dynamics.sensors import (
    I_RATE_LIM,
    SensorParams,
    dvdm_measure,
    foot_heights,
    height,
    imu_measure,
    load_sensors,
    pack_dvdm,
    pack_feet,
    pack_imu,
)
from marsbrake.dynamics.terrain import Terrain
from marsbrake.gnc.gains import GainSet, load_gains
from marsbrake.gnc.gains_array import LAYOUT_ID
from marsbrake.gnc.guidance import U_IP, U_MODE_T
from marsbrake.gnc.navigation import N_H, N_V, NavigationConfig
from marsbrake.gnc.onboard import (
    M_ENGINE_ON,
    M_LTE,
    M_SEPARATE,
    M_SIZE,
    M_STOP,
    M_TCC1,
    M_TCC2,
    M_TCD,
    OnboardState,
    new_onboard,
    onboard_cycle,
    telemetry_row,
)
from marsbrake.gnc.telemetry import T_SIZE, Telemetry

from .campaign.faults import FaultDraw
from .jit_cache import guard as guard_kernel_cache
from .noise import CONTROL_CYCLE_S, SensorNoise, max_cycles, poll_period_cycles
from .report import NonFiniteStateError, TouchdownReport, make_report
from .scenario import Scenario

PLANT_SUBSTEPS = 2
"""[-] RK4 steps of the plant per control cycle."""
# case scalars
P_DT, P_G, P_DRY_MASS, P_N_CYCLES, P_POLL, P_SEPARATED, P_BODY_RATE = 0, 1, 2, 3, 4, 5, 6
P_SAT_T0, P_SAT_T1, P_SAT_LIMIT, P_LOST_ABOVE, P_LOST_BEAM, P_LOST_BEAM_T = 9, 10, 11, 12, 13, 14
P_GX, P_GY, P_NORMAL, P_TRIGGER = 15, 16, 17, 20
P_SIZE = 21
# results
R_STATUS, R_CAUSE, R_T, R_T_SEP, R_MAX_TILT, R_MAX_DP, R_SEPARATED, R_N = 0, 1, 2, 3, 4, 5, 6, 7
R_MODE_T, R_MODE_MASS, R_NAV = 8, 20, 32  # 12 mode times, 12 mode masses, h and v_L (4)
R_X = R_NAV + 4
R_X_SEP = R_X + layout.NX
R_SIZE = R_X_SEP + layout.NX
CAUSES = ("", "fuel-exhausted", "timeout")
STATUS_OK, STATUS_NONFINITE, STATUS_STALE, STATUS_MORE_NOISE = 0, 1, 2, 3
NOISE_CYCLES = 4500
"""[-] cycles of noise drawn before a flight (45 s; extended on demand)."""
N_TRUTH = layout.NX + 4
"""Columns of a recorded truth row: the state, then the four chamber thrusts [N]."""


@dataclass(frozen=True)
class Landing:
    """A flown landing: the touchdown report, the TMI and (when recorded) the true trajectory."""

    report: TouchdownReport
    telemetry: Telemetry
    """The TMI array, one row per cycle (only the last cycle's row when not recorded)."""
    t_s: np.ndarray
    """[s] time of each truth row, from separation (empty when not recorded)."""
    x: np.ndarray
    """(n, 18) true state after each cycle."""
    chamber_thrust_N: np.ndarray
    """[N] (n, 4) chamber thrusts after each cycle."""
    x_final: np.ndarray
    """(18,) true state at the end of the flight."""
    separation_point_L_m: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))

    def plot(self, ax=None):
        """Draw height and speeds against time onto ``ax`` (a new figure when None)."""
        from .plots import plot_profile
        return plot_profile(self, ax)


@dataclass(frozen=True)
class PackedCase:
    """The plain arrays one landing is flown from (see :func:`fly_packed`)."""

    x0: np.ndarray
    p: np.ndarray
    constants: np.ndarray
    case: np.ndarray
    imu: np.ndarray
    dvdm: np.ndarray
    feet: np.ndarray
    outages: np.ndarray
    chatter: np.ndarray
    onboard: OnboardState
    noise: SensorNoise


def initial_truth(scenario: Scenario, vehicle: VehicleParams,
                  mass_kg: float | None = None) -> np.ndarray:
    """Return the true state at start: above the origin, drifting, engine off."""
    az = scenario.horizontal_azimuth_rad
    v = (scenario.horizontal_speed_m_s * math.cos(az), scenario.horizontal_speed_m_s * math.sin(az),
         -scenario.vertical_speed_m_s)
    x = np.zeros(layout.NX)
    x[layout.R_L] = (0.0, 0.0, scenario.height_m)
    x[layout.V_L] = v
    x[layout.Q_LB] = tilted_attitude(scenario.tilt_rad, scenario.tilt_azimuth_rad)
    x[layout.MASS] = vehicle.mass.wet_mass_kg if mass_kg is None else mass_kg
    x[layout.TCD] = vehicle.engine.tcd_angle_min_rad
    if scenario.start_mode == 8:
        x[layout.W_B] = scenario.body_rate_B_rad_s
    return x


def navigation_start(scenario: Scenario, x0: np.ndarray, terrain: Terrain):
    """``(q_LB, r_L, v_L, h_m)``: the navigation's initial estimate, off by the attitude error."""
    err = np.asarray(scenario.nav_attitude_error_rad)
    angle = float(np.linalg.norm(err))
    q_err = quat_from_axis_angle(err / angle, angle) if angle > 0 else np.array([1.0, 0, 0, 0])
    q_nav = np.array(quat_multiply(x0[layout.Q_LB], q_err))
    return q_nav, x0[layout.R_L].copy(), x0[layout.V_L].copy(), terrain.height_m(x0[layout.R_L])


def pack_case(scenario: Scenario, gains: GainSet, vehicle: VehicleParams, sensors: SensorParams,
              nav_config: NavigationConfig, p: np.ndarray, faults: FaultDraw,
              rng: np.random.Generator, plant: Plant, mass_kg: float | None = None,
              imu_scale_B: tuple | None = None) -> PackedCase:
    """Pack one landing's inputs into the arrays :func:`_fly` reads."""
    terrain = Terrain(scenario.ground_slope_rad, scenario.ground_slope_azimuth_rad)
    dt = CONTROL_CYCLE_S
    x0 = initial_truth(scenario, vehicle, mass_kg)
    dry = x0[layout.MASS] - vehicle.mass.propellant_mass_kg
    onboard = new_onboard(gains, nav_config, *navigation_start(scenario, x0, terrain),
                          ip0=scenario.start_mode)
    c = np.zeros(P_SIZE)
    gx, gy = terrain.gradient_L
    c[:P_BODY_RATE] = (dt, vehicle.mars.gravity_m_s2, dry, max_cycles(scenario),
                       poll_period_cycles(sensors), float(scenario.start_mode == 8))
    c[P_BODY_RATE:P_BODY_RATE + 3] = scenario.body_rate_B_rad_s
    c[P_SAT_T0:P_GX] = (*faults.imu_saturation_t_s, faults.imu_saturation_limit_rad_s,
                        faults.dvdm_lost_above_m, faults.dvdm_lost_beam, faults.dvdm_lost_beam_t_s)
    c[P_GX], c[P_GY] = gx, gy
    c[P_NORMAL:P_NORMAL + 3] = terrain.normal_L
    c[P_TRIGGER] = sensors.touch.trigger_height_m
    return PackedCase(
        x0, np.ascontiguousarray(np.reshape(p, (1, layout.NP)), dtype=float), plant.constants, c,
        pack_imu(sensors.imu, *(imu_scale_B or (None, None))), pack_dvdm(sensors.dvdm),
        pack_feet(sensors.touch), _windows(faults.dvdm_outages), _windows(faults.touch_chatter),
        onboard, SensorNoise(rng, scenario, sensors, NOISE_CYCLES))


def _windows(w) -> np.ndarray:
    """(n, 3) float array of fault windows ``(index, t_start_s, t_end_s)``."""
    return np.array(w, dtype=float).reshape(-1, 3)


def fly_packed(k: PackedCase, record: bool = False):
    """Fly a packed case: ``(result (R_SIZE,), last TMI row, TMI rows, truth rows)``.

    Layout of the result ``R_*``; the recorded rows are empty unless ``record``. A landing longer
    than the noise drawn so far is flown again with twice as much.
    """
    out, tm = np.zeros(R_SIZE), np.zeros(T_SIZE)
    while True:
        n = k.noise.n_cycles if record else 0
        rec_tm, rec_truth = np.empty((n, T_SIZE)), np.empty((n, N_TRUTH))
        s = k.onboard.copy()
        _fly(k.x0, k.p, k.constants, k.case, k.imu, k.dvdm, k.feet, k.outages, k.chatter,
             s.onboard, s.nav, s.nav_beams, s.nav_constants, s.upr, s.c3, s.c1_timers, s.gains,
             k.noise.imu, k.noise.dvdm, out, tm, rec_tm, rec_truth)
        if out[R_STATUS] != STATUS_MORE_NOISE:
            m = int(out[R_N]) if record else 0
            return out, tm, rec_tm[:m], rec_truth[:m]
        k.noise.reserve(2 * k.noise.n_cycles)


def fly(scenario: Scenario, gains: GainSet | None = None, vehicle: VehicleParams | None = None,
        sensors: SensorParams | None = None, nav_config: NavigationConfig | None = None, *,
        p: np.ndarray | None = None, faults: FaultDraw | None = None,
        rng: np.random.Generator | None = None, plant: Plant | None = None,
        mass_kg: float | None = None, imu_scale_B: tuple | None = None,
        record: bool = True) -> Landing:
    """Fly one landing in closed loop and judge its touchdown.

    Parameters
    ----------
    scenario
        Initial conditions and environment.
    gains, vehicle, sensors, nav_config
        Defaults: the paper gains, the reference lander, the default sensors and navigation.
    p
        (24,) plant dispersion parameters (default nominal, with the scenario's CoM offset).
    faults
        Injected faults (:class:`sim.campaign.faults.FaultDraw`; an LTE stuck closed or a weak chamber
        must also be in ``p``, see :func:`sim.campaign.case.plant_parameters`).
    rng
        Random generator of the sensor noise (default: seeded 0, reproducible); its draws are
        made up front (:class:`sim.noise.SensorNoise`).
    plant
        A plant to reuse (saves its construction in batches).
    mass_kg
        [kg] separation mass (default the vehicle's); the propellant load stays the vehicle's.
    imu_scale_B
        ``(gyro (3,), accel (3,))`` per-axis scale factors, measured / true (default the sensor
        file's common factor).
    record
        Keep the TMI and the true trajectory of every cycle (a campaign case needs neither).

    Raises
    ------
    NonFiniteStateError
        The state became non-finite: never a silent NaN report.
    """
    wall0 = time.perf_counter()
    vehicle = vehicle or load_vehicle()
    if p is None:
        p = layout.NOMINAL_P.copy()
        p[layout.CM_OFFSET_B] = scenario.cm_offset_B_m
    k = pack_case(scenario, gains or load_gains(), vehicle, sensors or load_sensors(),
                  nav_config or NavigationConfig.default(), p, faults or FaultDraw.none(),
                  rng if rng is not None else np.random.default_rng(0), plant or Plant(vehicle),
                  mass_kg, imu_scale_B)
    r, tm, rec_tm, rec_truth = fly_packed(k, record)
    x = r[R_X:R_X + layout.NX].copy()
    if r[R_STATUS] == STATUS_STALE:
        raise RuntimeError("sim.flight: kernel compiled for another gain layout; clear the "
                           "numba cache (__pycache__/*.nbi, *.nbc)")
    if r[R_STATUS] == STATUS_NONFINITE:
        bad = [layout.STATE_NAMES[i] for i in np.flatnonzero(~np.isfinite(x))]
        raise NonFiniteStateError(f"non-finite state at t = {r[R_T]:.3f} s: {', '.join(bad)}")
    separated = r[R_SEPARATED] != 0.0
    x_sep = r[R_X_SEP:R_X_SEP + layout.NX].copy() if separated else None
    t_sep = float(r[R_T_SEP]) if separated else math.nan
    modes = {ip: float(r[R_MODE_T + ip]) for ip in range(12)
             if not math.isnan(r[R_MODE_T + ip])}
    mode_mass = {ip: float(r[R_MODE_MASS + ip]) for ip in modes}
    report = make_report(scenario, x, x_sep, float(r[R_T]), t_sep, modes, mode_mass,
                         float(r[R_MAX_TILT]), float(r[R_MAX_DP]), CAUSES[int(r[R_CAUSE])],
                         time.perf_counter() - wall0, float(k.x0[layout.MASS]))
    t_rows = (np.arange(1, len(rec_truth) + 1) * CONTROL_CYCLE_S
              - (t_sep if separated else 0.0))
    return Landing(report, Telemetry(rec_tm if record else tm), t_rows,
                   rec_truth[:, :layout.NX].copy(), rec_truth[:, layout.NX:].copy(), x,
                   x_sep[layout.R_L] if x_sep is not None else np.full(3, np.nan))


@numba.njit(cache=True, error_model="numpy")
def _parachute_f(x, g, f):
    """[m/s^2] specific force under the parachute: its drag balances gravity, +g up, body axes."""
    q0, q1, q2, q3 = x[6], x[7], x[8], x[9]
    f[0] = 2 * (q1 * q3 - q0 * q2) * g
    f[1] = 2 * (q2 * q3 + q0 * q1) * g
    f[2] = (q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3) * g


@numba.njit(cache=True, error_model="numpy")
def _in(t0, t, t1):
    return t0 <= t < t1


@numba.njit(cache=True, error_model="numpy")
def _fly(x0, p, c, cs, ip, vp, feet, outages, chatter, o, ns, beams, nc, us, ks, timers, g,
         imu_noise, dvdm_noise, out, tm, rec_tm, rec_truth):
    """Fly one landing into ``out`` (layout ``R_*``); the last TMI row into ``tm``.

    ``x0`` initial state, ``p`` (1, NP) plant parameters, ``c`` plant constants, ``cs`` case
    scalars (``P_*``), ``ip``/``vp``/``feet`` IMU, DVDM and feet parameters, ``outages`` and
    ``chatter`` fault windows, then the onboard state (:class:`gnc.onboard.OnboardState`), the
    noise rows, and the recording arrays (``rec_tm`` (n, T_SIZE), ``rec_truth`` (n, N_TRUTH);
    zero rows: no recording).
    """
    if g[0] != LAYOUT_ID:
        out[R_STATUS] = STATUS_STALE
        return
    record = rec_tm.shape[0] > 0
    dt, grav, dry_mass = cs[P_DT], cs[P_G], cs[P_DRY_MASS]
    n_cycles, poll_cycles = int(cs[P_N_CYCLES]), int(cs[P_POLL])
    gx, gy, normal = cs[P_GX], cs[P_GY], cs[P_NORMAL:P_NORMAL + 3]
    nx = x0.shape[0]
    xb = np.empty((1, nx))
    xb[0] = x0
    xn = np.empty((1, nx))
    u = np.zeros((1, layout.NU))
    xdot, aux = np.empty(nx), np.zeros(10)
    k1, k2, k3, k4, z, aux_rk = (np.empty(nx), np.empty(nx), np.empty(nx), np.empty(nx),
                                 np.empty(nx), np.empty(10))
    x_sep = np.empty(nx)
    cmd = np.zeros(M_SIZE)
    dth, dv, dth_true, dv_true = np.empty(3), np.empty(3), np.zeros(3), np.empty(3)
    f_b, f_next, touch, heights = np.empty(3), np.empty(3), np.zeros(8), np.empty(4)
    separated = cs[P_SEPARATED] != 0.0
    t_sep = 0.0 if separated else math.nan
    if separated:
        x_sep[:] = xb[0]
        _rhs(xb[0], u[0], p[0], c, xdot, aux)
        f_b[:] = aux[0:3]
    else:
        _parachute_f(xb[0], grav, f_b)
    for i in range(3):
        dv_true[i] = f_b[i] * dt
    imu_measure(ip, dth_true, dv_true, dt, ip[I_RATE_LIM], imu_noise[0], dth, dv)
    dvdm_lost = False
    max_tilt = max_dp = 0.0
    beam, n_polls, cause, t = 0, 0, 0, 0.0
    done = False
    n_flown, last_ip = 0, -1.0
    mode_mass = out[R_MODE_MASS:R_MODE_MASS + 12]
    mode_mass[:] = math.nan
    for cycle in range(n_cycles):
        if (cycle + 1 >= imu_noise.shape[0] or n_polls >= dvdm_noise.shape[0]
                or (record and cycle >= rec_tm.shape[0])):
            out[R_STATUS] = STATUS_MORE_NOISE
            return
        x = xb[0]
        t_rel = t - t_sep if separated else -math.inf
        rate_lim = cs[P_SAT_LIMIT] if _in(cs[P_SAT_T0], t_rel, cs[P_SAT_T1]) else ip[I_RATE_LIM]
        poll = cycle % poll_cycles == 0
        s_beam, s_range, s_vel, s_valid = 0, math.nan, math.nan, False
        if poll:
            lock, s_range, s_vel = dvdm_measure(vp, beam, x, normal, dvdm_noise[n_polls])
            n_polls += 1
            dvdm_lost = dvdm_lost or height(x, gx, gy) <= cs[P_LOST_ABOVE]
            blocked = dvdm_lost or (beam == cs[P_LOST_BEAM] and t_rel >= cs[P_LOST_BEAM_T])
            for j in range(outages.shape[0]):
                if outages[j, 0] == beam and _in(outages[j, 1], t_rel, outages[j, 2]):
                    blocked = True
            s_beam, s_valid = beam, lock and not blocked
            beam = (beam + 1) % 3
        near = height(x, gx, gy) < 20.0
        if near:
            foot_heights(x, feet, gx, gy, heights)
            for i in range(4):
                touch[2 * i] = touch[2 * i + 1] = 1.0 if heights[i] <= cs[P_TRIGGER] else 0.0
        else:
            touch[:] = 0.0
        for j in range(chatter.shape[0]):  # a spurious "contact" of one sensor
            if _in(chatter[j, 1], t_rel, chatter[j, 2]):
                touch[2 * int(chatter[j, 0])] = 1.0
        onboard_cycle(o, ns, beams, nc, us, ks, timers, g, dth, dv, poll, s_beam, s_range,
                      s_vel, s_valid, touch, dt, cmd)
        if us[U_IP] != last_ip:  # the true mass at the start of each mode entered
            last_ip = us[U_IP]
            for m in range(12):
                if math.isnan(mode_mass[m]) and not math.isnan(us[U_MODE_T + m]):
                    mode_mass[m] = x[13]

        if cmd[M_SEPARATE] != 0.0 and not separated:
            separated, t_sep = True, t
            x_sep[:] = x
            x[10], x[11], x[12] = cs[P_BODY_RATE], cs[P_BODY_RATE + 1], cs[P_BODY_RATE + 2]
        propellant_left = x[13] > dry_mass
        if not propellant_left and cause == 0:
            cause = 1
        u[0, 0], u[0, 1], u[0, 2] = cmd[M_TCD], cmd[M_TCC1], cmd[M_TCC2]
        on = cmd[M_ENGINE_ON] != 0.0 and cmd[M_STOP] == 0.0 and propellant_left
        u[0, 3] = 1.0 if on else 0.0
        for j in range(8):
            u[0, 4 + j] = cmd[M_LTE + j] if propellant_left else 0.0

        y = xn[0]
        y[:] = x
        _rk4_inplace(y, u[0], p[0], c, dt, PLANT_SUBSTEPS, k1, k2, k3, k4, z, aux_rk)
        if not separated:  # under the parachute: kinematic descent, attitude held
            for i in range(3):
                y[i] = x[i] + x[3 + i] * dt
                y[3 + i] = x[3 + i]
                y[10 + i] = 0.0
            for i in range(4):
                y[6 + i] = x[6 + i]
        finite = True
        for i in range(nx):
            if not math.isfinite(y[i]):
                finite = False
        if not finite:
            telemetry_row(o, ns, nc, us, ks, cmd, tm)
            out[R_STATUS], out[R_T] = STATUS_NONFINITE, t + dt
            out[R_X:R_X + nx] = y
            return
        _rhs(y, u[0], p[0], c, xdot, aux)
        if separated:
            f_next[:] = aux[0:3]
        else:
            _parachute_f(y, grav, f_next)
        for i in range(3):
            dth_true[i] = 0.5 * (x[10 + i] + y[10 + i]) * dt
            dv_true[i] = 0.5 * (f_b[i] + f_next[i]) * dt
        imu_measure(ip, dth_true, dv_true, dt, rate_lim, imu_noise[cycle + 1], dth, dv)
        f_b[:] = f_next
        xb, xn = xn, xb
        t = t + dt
        x = xb[0]
        n_flown = cycle + 1
        if separated:
            cos_t = min(1.0, max(-1.0, 2 * (x[7] * x[9] - x[6] * x[8])))
            max_tilt = max(max_tilt, math.degrees(math.acos(cos_t)))
            max_dp = max(max_dp, abs(aux[3] - aux[5]), abs(aux[4] - aux[6]))
        if record:
            telemetry_row(o, ns, nc, us, ks, cmd, rec_tm[cycle])
            rec_truth[cycle, :nx] = x
            rec_truth[cycle, nx:] = aux[3:7]
        if near and foot_heights(x, feet, gx, gy, heights) <= 0.0:
            done = True
            break
    if not done and cause == 0:
        cause = 2
    telemetry_row(o, ns, nc, us, ks, cmd, tm)
    out[R_STATUS], out[R_CAUSE], out[R_T], out[R_T_SEP] = STATUS_OK, cause, t, t_sep
    out[R_MAX_TILT], out[R_MAX_DP] = max_tilt, max_dp
    out[R_SEPARATED], out[R_N] = (1.0 if separated else 0.0), n_flown
    out[R_X:R_X + nx] = xb[0]
    out[R_X_SEP:R_X_SEP + nx] = x_sep
    out[R_MODE_T:R_MODE_T + 12] = us[U_MODE_T:U_MODE_T + 12]
    out[R_NAV], out[R_NAV + 1], out[R_NAV + 2], out[R_NAV + 3] = (
        ns[N_H], ns[N_V], ns[N_V + 1], ns[N_V + 2])


guard_kernel_cache(_fly)
