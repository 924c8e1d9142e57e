"""One landing in closed loop: plant + sensors + onboard software, cycle by cycle.

Under the parachute (ip = 6, 7) the lander descends at the scenario's constant velocity, attitude
held (the parachute carries it; its drag balances the weight, so the accelerometers read +g up);
the engine's warm-up burns real propellant. At the separation command the plant takes over, with
the scenario's body rates. Touchdown is the first cycle at which a landing foot reaches the ground.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from marsbrake.dynamics import Plant, VehicleParams, layout, load_vehicle
from marsbrake.dynamics.frames import dcm_from_quat, quat_from_axis_angle, quat_multiply, tilted_attitude
from marsbrake.dynamics.sensors import Dvdm, Imu, SensorParams, TouchSensors, load_sensors
from marsbrake.dynamics.terrain import Terrain
from marsbrake.gnc.gains import GainSet, load_gains
from marsbrake.gnc.navigation import NavigationConfig
from marsbrake.gnc.onboard import OnboardSoftware
from marsbrake.gnc.telemetry import Telemetry

from .faults import FaultDraw
from .outcome import LimitChecks, TouchdownLimits, judge
from .scenario import Scenario

CONTROL_CYCLE_S = 0.01
"""[s] onboard control cycle (paper: 5-10 ms); the plant takes two RK4 steps of 5 ms in it."""
PLANT_SUBSTEPS = 2


class NonFiniteStateError(RuntimeError):
    """The simulated state became non-finite: names the time and the state components."""


@dataclass(frozen=True)
class TouchdownReport:
    """What a landing achieved (magnitudes, SI, angles in degrees for reading)."""

    success: bool
    cause: str
    """"" on success, else the first broken limit or the flight cause (``fuel-exhausted``,
    ``timeout``)."""
    vertical_speed_m_s: float
    horizontal_speed_m_s: float
    tilt_deg: float
    fuel_kg: float
    fuel_fraction: float
    withdrawal_m: float
    max_tilt_deg: float
    max_chamber_thrust_difference_N: float
    separation_height_m: float
    flight_time_s: float
    """[s] separation to touchdown."""
    mode_times_s: dict[int, float]
    """[s] from separation, when each mode ip began."""
    checks: LimitChecks
    wall_time_s: float

    def as_dict(self) -> dict:
        """JSON-ready dictionary of the report (the ``marsbrake simulate --json`` schema)."""
        return {
            "success": self.success,
            "cause": self.cause,
            "touchdown": {
                "vertical_speed_m_s": self.vertical_speed_m_s,
                "horizontal_speed_m_s": self.horizontal_speed_m_s,
                "tilt_deg": self.tilt_deg,
            },
            "fuel_kg": self.fuel_kg,
            "fuel_fraction": self.fuel_fraction,
            "withdrawal_m": self.withdrawal_m,
            "max_tilt_deg": self.max_tilt_deg,
            "max_chamber_thrust_difference_N": self.max_chamber_thrust_difference_N,
            "separation_height_m": self.separation_height_m,
            "flight_time_s": self.flight_time_s,
            "mode_times_s": {str(k): v for k, v in self.mode_times_s.items()},
            "limits": {
                "vertical_speed": self.checks.pass_vertical_speed,
                "horizontal_speed": self.checks.pass_horizontal_speed,
                "tilt": self.checks.pass_tilt,
                "fuel": self.checks.pass_fuel,
                "withdrawal": self.checks.pass_withdrawal,
            },
            "wall_time_s": self.wall_time_s,
        }


@dataclass(frozen=True)
class LandingResult:
    """A flown landing: its report, the TMI array and the true trajectory (one row per cycle)."""

    report: TouchdownReport
    telemetry: Telemetry
    t_s: np.ndarray
    """[s] time of each truth row, from separation."""
    x: np.ndarray
    """(n, 18) true state."""
    chamber_thrust_N: np.ndarray
    """[N] (n, 4) chamber thrusts."""
    separation_point_L_m: np.ndarray = field(default_factory=lambda: np.zeros(3))


def _parachute_specific_force(x: np.ndarray, gravity_m_s2: float) -> np.ndarray:
    """[m/s^2] specific force under the parachute: its drag balances gravity, +g up, body axes."""
    r = np.array(dcm_from_quat(x[layout.Q_LB]))
    return r.T @ np.array([0.0, 0.0, gravity_m_s2])


def _nav_init(scenario: Scenario, x0: np.ndarray, terrain: Terrain):
    err = np.asarray(scenario.nav_attitude_error_rad)
    angle = float(np.linalg.norm(err))
    q_err = quat_from_axis_angle(err / angle, angle) if angle > 0 else np.array([1.0, 0, 0, 0])
    q_nav = np.array(quat_multiply(x0[layout.Q_LB], q_err))
    return q_nav, x0[layout.R_L].copy(), x0[layout.V_L].copy(), terrain.height_m(x0[layout.R_L])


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


def poll_period_cycles(sensors: SensorParams) -> int:
    """[-] control cycles between two DVDM polls."""
    return max(1, round(sensors.dvdm.poll_period_s / CONTROL_CYCLE_S))


def max_cycles(scenario: Scenario) -> int:
    """[-] control cycles of a landing that reaches the scenario's time limit."""
    return int(scenario.time_limit_s / CONTROL_CYCLE_S) + 1


class SensorNoise:
    """A landing's sensor noise, drawn ahead of use: the same numbers for both flight paths.

    The IMU and the DVDM draw from two independent children of the case's noise generator
    (:meth:`numpy.random.Generator.spawn`), each row after row, so that drawing more rows later
    only appends: the first rows do not depend on how many are drawn (the compiled loop draws
    for a typical landing and extends on demand; the reference loop draws for the time limit).

    Parameters
    ----------
    rng
        The case's noise generator (fresh: its children are spawned here).
    scenario, sensors
        The landing (time limit) and its sensors (DVDM poll period).
    n_cycles
        Cycles to draw for now (default: up to the time limit).
    """

    def __init__(self, rng: np.random.Generator, scenario: Scenario, sensors: SensorParams,
                 n_cycles: int | None = None):
        self._imu_rng, self._dvdm_rng = rng.spawn(2)
        self.poll_cycles = poll_period_cycles(sensors)
        self.max_cycles = max_cycles(scenario)
        self.imu = np.empty((0, 6))
        """(n + 1, 6) standard normals: row 0 for the first IMU sample, row ``k + 1`` for the
        sample taken at the end of cycle ``k``."""
        self.dvdm = np.empty((0, 2))
        """(number of polls, 2) standard normals (range, velocity), one row per DVDM poll,
        whether the beam has lock or not."""
        self.reserve(self.max_cycles if n_cycles is None else n_cycles)

    def reserve(self, n_cycles: int) -> None:
        """Have the rows of the first ``n_cycles`` cycles (at most the time limit) drawn."""
        n = max(1, min(n_cycles, self.max_cycles))
        more = n + 1 - len(self.imu)
        if more > 0:
            self.imu = np.concatenate([self.imu, self._imu_rng.standard_normal((more, 6))])
        more = (n - 1) // self.poll_cycles + 1 - len(self.dvdm)
        if more > 0:
            self.dvdm = np.concatenate([self.dvdm, self._dvdm_rng.standard_normal((more, 2))])

    @property
    def n_cycles(self) -> int:
        """Cycles covered by the rows drawn so far."""
        return min(len(self.imu) - 1, len(self.dvdm) * self.poll_cycles)


def fly(scenario: Scenario, gains: GainSet | None = None, vehicle: VehicleParams | None = None,
        sensors: SensorParams | None = None, nav_config: NavigationConfig | None = None, *,
        p: np.ndarray | None = None, faults: FaultDraw | None = None,
        rng: np.random.Generator | None = None, plant: Plant | None = None,
        mass_kg: float | None = None, imu_scale_B: tuple | None = None,
        record: bool = True) -> LandingResult:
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
        Injected faults (:class:`sim.faults.FaultDraw`; an LTE stuck closed or a weak chamber
        must also be in ``p``, see :func:`sim.case.plant_parameters`).
    rng
        Random generator of the sensor noise (default: seeded 0, reproducible); its draws are
        made up front (:class:`SensorNoise`).
    plant
        A plant to reuse (saves its construction in batches).
    mass_kg
        [kg] separation mass (default the vehicle's); the propellant load stays the vehicle's.
    imu_scale_B
        ``(gyro (3,), accel (3,))`` per-axis scale factors, measured / true (default the sensor
        file's common factor).
    record
        Keep the truth trajectory (the TMI array is always kept).

    Raises
    ------
    NonFiniteStateError
        The state became non-finite: never a silent NaN report.
    """
    wall0 = time.perf_counter()
    gains = gains or load_gains()
    vehicle = vehicle or load_vehicle()
    sensors = sensors or load_sensors()
    nav_config = nav_config or NavigationConfig.default()
    faults = faults or FaultDraw.none()
    rng = rng if rng is not None else np.random.default_rng(0)
    plant = plant or Plant(vehicle)
    if p is None:
        p = layout.NOMINAL_P.copy()
        p[layout.CM_OFFSET_B] = scenario.cm_offset_B_m
    p = np.ascontiguousarray(np.atleast_2d(p))
    terrain = Terrain(scenario.ground_slope_rad, scenario.ground_slope_azimuth_rad)
    imu = Imu(sensors.imu, None, *(imu_scale_B or (None, None)))
    dvdm = Dvdm(sensors.dvdm, None)
    touch = TouchSensors(sensors.touch)
    poll_cycles = poll_period_cycles(sensors)
    noise = SensorNoise(rng, scenario, sensors)
    imu_noise, dvdm_noise = noise.imu, noise.dvdm
    n_polls = 0
    g = vehicle.mars.gravity_m_s2
    dt = CONTROL_CYCLE_S

    x = initial_truth(scenario, vehicle, mass_kg)
    x0_mass = x[layout.MASS]
    dry_mass = x0_mass - vehicle.mass.propellant_mass_kg
    dvdm_lost = False
    obc = OnboardSoftware(gains, nav_config, _nav_init(scenario, x, terrain), t0_s=0.0,
                          ip0=scenario.start_mode, dt_s=dt)
    u = np.zeros((1, layout.NU))
    separated = scenario.start_mode == 8
    t_sep = 0.0 if separated else math.nan
    x_sep = x.copy() if separated else None
    rows_t, rows_x, rows_ch = [], [], []
    max_tilt = max_dp = 0.0
    beam = 0
    cause = ""
    t = 0.0
    f_B = _parachute_specific_force(x, g) if not separated else plant.outputs(x, u, p).f_B[0]
    sample = imu.measure(np.zeros(3), f_B * dt, dt, noise=imu_noise[0])
    for cycle in range(max_cycles(scenario)):
        t_rel = t - t_sep if separated else -math.inf
        # --- sensors -> onboard software -> commands
        w = x[layout.W_B]
        t0_sat, t1_sat = faults.imu_saturation_t_s
        sat = faults.imu_saturation_limit_rad_s if t0_sat <= t_rel < t1_sat else None
        dvdm_sample = None
        if cycle % poll_cycles == 0:
            s = dvdm.measure(beam, x, terrain, noise=dvdm_noise[n_polls])
            n_polls += 1
            dvdm_lost = dvdm_lost or terrain.height_m(x[layout.R_L]) <= faults.dvdm_lost_above_m
            blocked = (dvdm_lost
                       or (beam == faults.dvdm_lost_beam and t_rel >= faults.dvdm_lost_beam_t_s)
                       or any(b == beam and t0 <= t_rel < t1 for b, t0, t1 in faults.dvdm_outages))
            dvdm_sample = (s.beam, s.range_m, s.velocity_m_s, s.valid and not blocked)
            beam = (beam + 1) % 3
        near = terrain.height_m(x[layout.R_L]) < 20.0
        touch_state = touch.state(x, terrain) if near else np.zeros((4, 2), dtype=bool)
        for leg, t0, t1 in faults.touch_chatter:  # a spurious "contact" of one sensor
            if t0 <= t_rel < t1:
                touch_state = touch_state.copy()
                touch_state[leg, 0] = True
        cmd = obc.cycle(sample.dtheta_B, sample.dv_B, dvdm_sample, touch_state)

        if cmd.separate and not separated:
            separated, t_sep, x_sep = True, t, x.copy()
            x[layout.W_B] = scenario.body_rate_B_rad_s
        propellant_left = x[layout.MASS] > dry_mass
        if not propellant_left and not cause:
            cause = "fuel-exhausted"
        u[0, layout.TCD_CMD] = cmd.tcd_cmd_rad
        u[0, layout.TCC1_CMD] = cmd.tcc1_cmd_rad
        u[0, layout.TCC2_CMD] = cmd.tcc2_cmd_rad
        u[0, layout.ENGINE_ON] = float(cmd.engine_on and not cmd.stop and propellant_left)
        u[0, layout.LTE] = cmd.lte if propellant_left else 0.0

        # --- plant over one cycle
        x_prev = x
        x_next = plant.step(x, u, p, dt, PLANT_SUBSTEPS)[0]
        if not separated:  # under the parachute: kinematic descent, attitude held
            x_next[layout.R_L] = x_prev[layout.R_L] + x_prev[layout.V_L] * dt
            x_next[layout.V_L] = x_prev[layout.V_L]
            x_next[layout.Q_LB] = x_prev[layout.Q_LB]
            x_next[layout.W_B] = 0.0
        if not np.all(np.isfinite(x_next)):
            bad = [layout.STATE_NAMES[i] for i in np.flatnonzero(~np.isfinite(x_next))]
            raise NonFiniteStateError(f"non-finite state at t = {t + dt:.3f} s: {', '.join(bad)}")
        out = plant.outputs(x_next, u, p)
        if separated:
            f_next = out.f_B[0]
        else:
            f_next = _parachute_specific_force(x_next, g)
        true_dtheta = 0.5 * (w + x_next[layout.W_B]) * dt
        sample = imu.measure(true_dtheta, 0.5 * (f_B + f_next) * dt, dt, sat,
                             noise=imu_noise[cycle + 1])
        f_B, x, t = f_next, x_next, t + dt

        ch = out.chamber_thrust_N[0]
        if separated:
            tilt = math.degrees(math.acos(min(1.0, max(-1.0, 2 * (x[7] * x[9] - x[6] * x[8])))))
            max_tilt = max(max_tilt, tilt)
            max_dp = max(max_dp, abs(ch[0] - ch[2]), abs(ch[1] - ch[3]))
        if record:
            rows_t.append(t)
            rows_x.append(x)
            rows_ch.append(ch)
        if near and touch.lowest_foot_height_m(x, terrain) <= 0.0:
            break
    else:
        cause = cause or "timeout"

    report = make_report(scenario, x, x_sep, t, t_sep, obc.upr.mode_times_s, max_tilt, max_dp,
                         cause, time.perf_counter() - wall0, float(x0_mass))
    t_arr = np.asarray(rows_t) - (t_sep if math.isfinite(t_sep) else 0.0)
    sep_point = x_sep[layout.R_L] if x_sep is not None else np.full(3, np.nan)
    return LandingResult(report, obc.telemetry, t_arr, np.asarray(rows_x).reshape(-1, layout.NX),
                         np.asarray(rows_ch).reshape(-1, 4), sep_point)


def make_report(scenario: Scenario, x: np.ndarray, x_sep: np.ndarray | None, t: float,
                t_sep: float, mode_times_s: dict[int, float], max_tilt: float, max_dp: float,
                cause: str, wall: float, m0: float) -> TouchdownReport:
    """Judge a flown landing (shared by :func:`fly` and its compiled twin).

    ``x`` is the last true state, ``x_sep`` the state at separation (None: never separated),
    ``t``, ``t_sep`` and ``mode_times_s`` [s] onboard times, ``cause`` the flight cause or "".
    """
    v = x[layout.V_L]
    tilt = math.degrees(math.acos(min(1.0, max(-1.0, 2 * (x[7] * x[9] - x[6] * x[8])))))
    fuel = m0 - x[layout.MASS]
    if x_sep is None:
        withdrawal, h_sep = math.nan, math.nan
    else:
        withdrawal = float(np.hypot(*(x[0:2] - x_sep[0:2])))
        h_sep = float(x_sep[2])
    limits = TouchdownLimits(withdrawal_min_m=scenario.withdrawal_min_m,
                             check_withdrawal=scenario.withdrawal_min_m > 0)
    checks = judge(limits, float(-v[2]), math.hypot(v[0], v[1]), tilt, float(fuel / m0),
                   withdrawal)
    cause = cause or checks.cause
    t_sep = t_sep if math.isfinite(t_sep) else 0.0
    modes = {ip: tm - t_sep for ip, tm in mode_times_s.items()}
    return TouchdownReport(cause == "", cause, float(-v[2]), float(math.hypot(v[0], v[1])), tilt,
                           float(fuel), float(fuel / m0), withdrawal, max_tilt, float(max_dp),
                           h_sep, float(t - t_sep), modes, checks, wall)
