"""The compiled closed loop: :func:`sim.closed_loop.fly` flown by one numba kernel.

Same plant kernel (:func:`dynamics.plant._rk4_batch`, :func:`dynamics.plant._rhs`), compiled
twins of the sensor truth models (:mod:`dynamics.sensor_kernels`) and of the onboard software
(:mod:`gnc.kernels`), the same pre-drawn noise (:class:`sim.closed_loop.SensorNoise`): the same
landing, bit for bit where the libm calls agree (``tests/sim/test_fast_loop.py``). No telemetry
or trajectory is kept: a campaign case needs the touchdown only; its replay goes through the
readable reference. Everything is packed from plain arrays by :func:`pack_case`.
"""

from __future__ import annotations

import hashlib
import importlib
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numba
import numpy as np

from marsbrake.dynamics import Plant, VehicleParams, layout
from marsbrake.dynamics.plant import _rhs, _rk4_inplace
from marsbrake.dynamics.sensor_kernels import (
    I_RATE_LIM,
    dvdm_measure,
    foot_heights,
    height,
    imu_measure,
    pack_dvdm,
    pack_feet,
    pack_imu,
)
from marsbrake.dynamics.sensors import Dvdm, Imu, SensorParams, TouchSensors
from marsbrake.dynamics.terrain import Terrain
from marsbrake.gnc.gains import GainSet
from marsbrake.gnc.kernels.control import K_SIZE as _K_SIZE
from marsbrake.gnc.kernels.control import U_MODE_T, new_upr
from marsbrake.gnc.kernels.gains_array import LAYOUT_ID, pack_gains
from marsbrake.gnc.kernels.navigation import N_H, N_V, pack_navigation
from marsbrake.gnc.kernels.onboard import (
    M_ENGINE_ON,
    M_LTE,
    M_SEPARATE,
    M_SIZE,
    M_STOP,
    M_TCC1,
    M_TCC2,
    M_TCD,
    O_SIZE,
    onboard_cycle,
)
from marsbrake.gnc.navigation import Navigation, NavigationConfig

from .closed_loop import (
    CONTROL_CYCLE_S,
    PLANT_SUBSTEPS,
    NonFiniteStateError,
    SensorNoise,
    TouchdownReport,
    _nav_init,
    initial_truth,
    make_report,
    max_cycles,
    poll_period_cycles,
)
from .faults import FaultDraw
from .scenario import Scenario

# case scalars
P_DT, P_G, P_DRY_MASS, P_N_CYCLES, P_POLL, P_SEPARATED, P_BODY_RATE = 0, 1, 2, 3, 4, 5, 6
P_SAT_T0, P_SAT_T1, P_SAT_LIMIT, P_LOST_ABOVE, P_LOST_BEAM, P_LOST_BEAM_T = 9, 10, 11, 12, 13, 14
P_GX, P_GY, P_NORMAL, P_TRIGGER = 15, 16, 17, 20
P_SIZE = 21
# results
R_STATUS, R_CAUSE, R_T, R_T_SEP, R_MAX_TILT, R_MAX_DP, R_SEPARATED = 0, 1, 2, 3, 4, 5, 6
R_X = 7
R_X_SEP = R_X + layout.NX
R_MODE_T = R_X_SEP + layout.NX
R_NAV = R_MODE_T + 12
R_SIZE = R_NAV + 4
CAUSES = ("", "fuel-exhausted", "timeout")
STATUS_OK, STATUS_NONFINITE, STATUS_STALE, STATUS_MORE_NOISE = 0, 1, 2, 3
NOISE_CYCLES = 4500
"""[-] cycles of noise drawn before a compiled flight (45 s; extended on demand)."""


@dataclass(frozen=True)
class FastResult:
    """A landing flown by the compiled loop: the report and the navigation at touchdown."""

    report: TouchdownReport
    x: np.ndarray
    """(18,) last true state."""
    nav_h_m: float
    """[m] navigation height at the last cycle (the TMI's last ``h_nav``)."""
    nav_v_L_m_s: np.ndarray
    """[m/s] (3,) navigation velocity at the last cycle."""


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
    gains: np.ndarray
    nav_constants: np.ndarray
    nav_state: np.ndarray
    nav_beams: np.ndarray
    upr: np.ndarray
    noise: SensorNoise


def pack_case(scenario: Scenario, gains: GainSet, vehicle: VehicleParams, sensors: SensorParams,
              nav_config: NavigationConfig, p: np.ndarray, faults: FaultDraw,
              rng: np.random.Generator, plant: Plant, mass_kg: float | None = None,
              imu_scale_B: tuple | None = None) -> PackedCase:
    """Pack one landing's inputs, exactly as :func:`sim.closed_loop.fly` builds them."""
    terrain = Terrain(scenario.ground_slope_rad, scenario.ground_slope_azimuth_rad)
    dt = CONTROL_CYCLE_S
    x0 = initial_truth(scenario, vehicle, mass_kg)
    dry = x0[layout.MASS] - vehicle.mass.propellant_mass_kg
    q_nav, r_nav, v_nav, h_nav = _nav_init(scenario, x0, terrain)
    nav = Navigation(nav_config, q_nav, r_nav, v_nav, t0_s=0.0, h0_m=h_nav)
    nc, ns, beams = pack_navigation(nav)
    imu = Imu(sensors.imu, None, *(imu_scale_B or (None, None)))
    noise = SensorNoise(rng, scenario, sensors, NOISE_CYCLES)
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
        pack_imu(imu), pack_dvdm(Dvdm(sensors.dvdm, None)), pack_feet(TouchSensors(sensors.touch)),
        _windows(faults.dvdm_outages), _windows(faults.touch_chatter), pack_gains(gains), nc, ns,
        beams, new_upr(scenario.start_mode), noise)


def _windows(w) -> np.ndarray:
    """(n, 3) float array of fault windows ``(index, t_start_s, t_end_s)``."""
    return np.array(w, dtype=float).reshape(-1, 3)


def fly_packed(k: PackedCase) -> np.ndarray:
    """Fly a packed case; returns the (R_SIZE,) result array (layout ``R_*``).

    A landing longer than the noise drawn so far is flown again with twice as much.
    """
    out = np.zeros(R_SIZE)
    while True:
        _fly(k.x0, k.p, k.constants, k.case, k.imu, k.dvdm, k.feet, k.outages, k.chatter,
             k.gains, k.nav_constants, k.nav_state.copy(), k.nav_beams.copy(), k.upr.copy(),
             k.noise.imu, k.noise.dvdm, out)
        if out[R_STATUS] != STATUS_MORE_NOISE:
            return out
        k.noise.reserve(2 * k.noise.n_cycles)


def fly_fast(scenario: Scenario, gains: GainSet, vehicle: VehicleParams, sensors: SensorParams,
             nav_config: NavigationConfig | None = None, *, p: np.ndarray | None = None,
             faults: FaultDraw | None = None, rng: np.random.Generator | None = None,
             plant: Plant | None = None, mass_kg: float | None = None,
             imu_scale_B: tuple | None = None) -> FastResult:
    """Fly one landing through the compiled loop (arguments as :func:`sim.closed_loop.fly`).

    Raises
    ------
    NonFiniteStateError
        The state became non-finite (the reference's message).
    """
    wall0 = time.perf_counter()
    if p is None:
        p = layout.NOMINAL_P.copy()
        p[layout.CM_OFFSET_B] = scenario.cm_offset_B_m
    k = pack_case(scenario, gains, vehicle, sensors, nav_config or NavigationConfig.default(), p,
                  faults or FaultDraw.none(), rng if rng is not None else np.random.default_rng(0),
                  plant or Plant(vehicle), mass_kg, imu_scale_B)
    r = fly_packed(k)
    x = r[R_X:R_X + layout.NX].copy()
    if r[R_STATUS] == STATUS_STALE:
        raise RuntimeError("sim.fast_loop: kernel compiled for another gain layout; clear the "
                           "numba cache (__pycache__/*.nbi, *.nbc)")
    if r[R_STATUS] == STATUS_NONFINITE:
        bad = [layout.STATE_NAMES[i] for i in np.flatnonzero(~np.isfinite(x))]
        raise NonFiniteStateError(f"non-finite state at t = {r[R_T]:.3f} s: {', '.join(bad)}")
    separated = r[R_SEPARATED] != 0.0
    x_sep = r[R_X_SEP:R_X_SEP + layout.NX].copy() if separated else None
    t_sep = r[R_T_SEP] if separated else math.nan
    modes = {ip: float(r[R_MODE_T + ip]) for ip in range(12)
             if not math.isnan(r[R_MODE_T + ip])}
    report = make_report(scenario, x, x_sep, float(r[R_T]), float(t_sep), modes,
                         float(r[R_MAX_TILT]), float(r[R_MAX_DP]), CAUSES[int(r[R_CAUSE])],
                         time.perf_counter() - wall0, float(k.x0[layout.MASS]))
    nav_v = r[R_NAV + 1:R_NAV + 4].copy()
    return FastResult(report, x, float(r[R_NAV]), nav_v)


@numba.njit(cache=True, error_model="numpy")
def _parachute_f(x, g, f):
    """:func:`sim.closed_loop._parachute_specific_force`: R^T (0, 0, g), body axes."""
    q0, q1, q2, q3 = x[6], x[7], x[8], x[9]
    f[0] = 2 * (q1 * q3 - q0 * q2) * g
    f[1] = 2 * (q2 * q3 + q0 * q1) * g
    f[2] = (q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3) * g


@numba.njit(cache=True, error_model="numpy")
def _in(t0, t, t1):
    return t0 <= t < t1


@numba.njit(cache=True, error_model="numpy")
def _fly(x0, p, c, cs, ip, vp, feet, outages, chatter, g, nc, ns, beams, us, imu_noise,
         dvdm_noise, out):
    """Fly :func:`sim.closed_loop.fly`'s closed loop, statement for statement, into ``out``."""
    if g[0] != LAYOUT_ID:
        out[R_STATUS] = STATUS_STALE
        return
    dt, grav, dry_mass = cs[P_DT], cs[P_G], cs[P_DRY_MASS]
    n_cycles, poll_cycles = int(cs[P_N_CYCLES]), int(cs[P_POLL])
    gx, gy, normal = cs[P_GX], cs[P_GY], cs[P_NORMAL:P_NORMAL + 3]
    nx = x0.shape[0]
    xb = np.empty((1, nx))
    xb[0] = x0
    xn = np.empty((1, nx))
    u = np.zeros((1, layout.NU))
    xdot, aux = np.empty(nx), np.empty(10)
    k1, k2, k3, k4, z, aux_rk = (np.empty(nx), np.empty(nx), np.empty(nx), np.empty(nx),
                                 np.empty(nx), np.empty(10))
    x_sep = np.empty(nx)
    o, ks, timers, cmd = np.zeros(O_SIZE), np.zeros(_K_SIZE), np.zeros(8), np.zeros(M_SIZE)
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
    for cycle in range(n_cycles):
        if cycle + 1 >= imu_noise.shape[0] or n_polls >= dvdm_noise.shape[0]:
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
        for j in range(chatter.shape[0]):
            if _in(chatter[j, 1], t_rel, chatter[j, 2]):
                touch[2 * int(chatter[j, 0])] = 1.0
        onboard_cycle(o, ns, beams, nc, us, ks, timers, g, dth, dv, poll, s_beam, s_range,
                      s_vel, s_valid, touch, dt, cmd)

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
        if separated:
            cos_t = min(1.0, max(-1.0, 2 * (x[7] * x[9] - x[6] * x[8])))
            max_tilt = max(max_tilt, math.degrees(math.acos(cos_t)))
            max_dp = max(max_dp, abs(aux[3] - aux[5]), abs(aux[4] - aux[6]))
        if near and foot_heights(x, feet, gx, gy, heights) <= 0.0:
            done = True
            break
    if not done and cause == 0:
        cause = 2
    out[R_STATUS], out[R_CAUSE], out[R_T], out[R_T_SEP] = STATUS_OK, cause, t, t_sep
    out[R_MAX_TILT], out[R_MAX_DP] = max_tilt, max_dp
    out[R_SEPARATED] = 1.0 if separated else 0.0
    out[R_X:R_X + nx] = xb[0]
    out[R_X_SEP:R_X_SEP + nx] = x_sep
    out[R_MODE_T:R_MODE_T + 12] = us[U_MODE_T:U_MODE_T + 12]
    out[R_NAV], out[R_NAV + 1], out[R_NAV + 2], out[R_NAV + 3] = (
        ns[N_H], ns[N_V], ns[N_V + 1], ns[N_V + 2])


def _guard_cache() -> None:
    """Flush the numba caches of every kernel when any kernel source changed.

    numba's cache checks a function's own file only: ``_fly`` compiled with an older
    ``gnc/kernels/control.py`` would load from the cache and fly the old control law. The
    sources of the whole kernel tree (and the gain layout and Table 1 they freeze) are hashed
    into a stamp beside the cache; on a mismatch every kernel's cache is emptied.
    """
    if not hasattr(_fly, "_cache"):  # NUMBA_DISABLE_JIT: nothing compiled, nothing cached
        return
    names = ("dynamics.plant", "dynamics.sensor_kernels", "gnc.gains", "gnc.lte_table",
             "gnc.kernels.gains_array", "gnc.kernels.navigation", "gnc.kernels.control",
             "gnc.kernels.onboard")
    modules = (*(importlib.import_module(f"marsbrake.{n}") for n in names),
               sys.modules[__name__])
    digest = hashlib.sha256(b"".join(Path(m.__file__).read_bytes() for m in modules)).hexdigest()
    stamp = Path(_fly._cache._cache_path) / "fast_loop.kernel-sources.sha256"
    try:
        if stamp.read_text() == digest:
            return
    except OSError:
        pass
    for m in modules:
        for obj in vars(m).values():
            if isinstance(obj, numba.core.registry.CPUDispatcher) and obj.__module__ == m.__name__:
                obj._cache.flush()
    try:
        stamp.write_text(digest)
    except OSError:  # a read-only tree: the caches stay flushed, numba recompiles
        pass


_guard_cache()

