"""The touchdown report of one landing: what it achieved, judged against the limits.

One report type for a single landing and a campaign case alike (the campaign's row,
:class:`sim.outcome.CaseOutcome`, is made from it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from marsbrake.dynamics import layout
from marsbrake.dynamics.frames import dcm_from_quat
from marsbrake.dynamics.terrain import Terrain

from .outcome import LimitChecks, TouchdownLimits, judge
from .scenario import Scenario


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
    separation_r_L_m: tuple[float, float, float]
    """[m] true position at the separation command (NaN: never separated)."""
    separation_v_L_m_s: tuple[float, float, float]
    """[m/s] true velocity there (up positive)."""
    separation_mass_kg: float
    """[kg] true mass there (the warm-up burn is behind)."""
    separation_t_s: float
    """[s] time of the separation command from the start of the flight."""
    warmup_fuel_kg: float
    """[kg] burnt before separation (the warm-up, ip = 7)."""
    fuel_from_separation_kg: float
    """[kg] burnt from separation to the end of the flight, at rest on the legs (``fuel_kg`` is
    the sum of both): the Stop, the tail-off and the stabilisation engines included."""
    braking_fuel_to_contact_kg: float
    """[kg] burnt by the braking engine from separation to the first foot contact: what the
    fuel-optimal reference burns (NaN: no contact)."""
    lte_fuel_to_contact_kg: float
    """[kg] burnt by the stabilisation engines (LTE) from separation to the first foot contact."""
    fuel_by_mode_kg: dict[int, float]
    """[kg] burnt in each mode ip = 8..11 entered, the first from the separation itself: they add
    up to ``fuel_from_separation_kg``."""
    withdrawal_judged: bool
    """The withdrawal limit was judged: the paper requires the manoeuvre (the drift at loop
    closure was below Vn_min, so the horizontal-speed program flew it) and a limit is set."""
    engine_stop_s: float
    """[s] from the first foot contact to the engine "Stop" (NaN: never stopped)."""
    resting_tilt_deg: float
    """[deg] tilt of X_b from the vertical where the lander came to rest (or the flight ended)."""
    at_rest: bool
    """The lander came to rest within the time allowed on the legs."""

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
            "separation": {
                "r_m": list(self.separation_r_L_m),
                "v_m_s": list(self.separation_v_L_m_s),
                "mass_kg": self.separation_mass_kg,
                "t_s": self.separation_t_s,
            },
            "warmup_fuel_kg": self.warmup_fuel_kg,
            "fuel_from_separation_kg": self.fuel_from_separation_kg,
            "braking_fuel_to_contact_kg": self.braking_fuel_to_contact_kg,
            "lte_fuel_to_contact_kg": self.lte_fuel_to_contact_kg,
            "fuel_by_mode_kg": {str(k): v for k, v in self.fuel_by_mode_kg.items()},
            "withdrawal_judged": self.withdrawal_judged,
            "engine_stop_s": self.engine_stop_s,
            "resting_tilt_deg": self.resting_tilt_deg,
            "at_rest": self.at_rest,
            "wall_time_s": self.wall_time_s,
        }


def _tilt_deg(x: np.ndarray) -> float:
    """[deg] angle of X_b from the vertical Z_l."""
    return math.degrees(math.acos(min(1.0, max(-1.0, 2 * (x[7] * x[9] - x[6] * x[8])))))


def tip_over_angle_deg(feet_B_m: np.ndarray) -> float:
    """[deg] static tip-over angle of the feet ``feet_B_m`` (4, 3), body axes.

    The tilt from the ground normal at which the centre of mass passes over the nearest edge of
    the support polygon (consecutive feet).
    """
    feet = np.asarray(feet_B_m, dtype=float)
    angles = []
    for a, b in zip(feet, np.roll(feet, -1, axis=0)):
        ya, yb = a[1:], b[1:]
        edge = np.hypot(*(yb - ya))
        radial = abs(ya[0] * yb[1] - ya[1] * yb[0]) / edge  # distance of the edge from X_b
        angles.append(math.degrees(math.atan2(radial, -0.5 * (a[0] + b[0]))))
    return min(angles)


_TIP_OVER_DEG: dict[tuple, float] = {}


def _tip_over_of(feet_B_m) -> float:
    """[deg] :func:`tip_over_angle_deg`, computed once per set of feet (keyed by their bits)."""
    feet = np.ascontiguousarray(feet_B_m, dtype=float)
    key = (feet.shape, feet.tobytes())
    angle = _TIP_OVER_DEG.get(key)
    if angle is None:
        if len(_TIP_OVER_DEG) >= 16:
            _TIP_OVER_DEG.clear()
        angle = _TIP_OVER_DEG[key] = tip_over_angle_deg(feet)
    return angle


def make_report(scenario: Scenario, x_contact: np.ndarray, x_final: np.ndarray,
                x_sep: np.ndarray | None, t: float, t_sep: float, t_contact: float,
                t_stop: float, at_rest: bool, mode_times_s: dict[int, float],
                mode_mass_kg: dict[int, float], max_tilt: float, max_dp: float, cause: str,
                wall: float, m0: float, *, withdrawal_program: bool,
                feet_B_m: np.ndarray, lte_fuel_to_contact_kg: float) -> TouchdownReport:
    """Judge a flown landing.

    ``x_contact`` is the true state at the first foot contact (NaN: none) and is what the limits
    judge; ``x_final`` the state at the end (at rest, tipped over or cut off); ``x_sep`` the state
    at separation (None: never separated). ``t``, ``t_sep``, ``t_contact``, ``t_stop`` and
    ``mode_times_s`` [s] times from the start of the flight, ``mode_mass_kg`` [kg] the true mass
    when each mode began, ``cause`` the flight cause or "", ``m0`` [kg] the initial mass,
    ``withdrawal_program`` whether the horizontal-speed program flew the withdrawal,
    ``feet_B_m`` the (4, 3) feet (tip-over), ``lte_fuel_to_contact_kg`` [kg] the stabilisation
    engines' propellant from separation to contact (the braking engine's is the rest of the mass
    lost over that time).
    """
    v = x_contact[layout.V_L]
    tilt = _tilt_deg(x_contact)
    fuel = m0 - x_final[layout.MASS]
    if x_sep is None:
        withdrawal, h_sep = math.nan, math.nan
    else:
        withdrawal = float(np.hypot(*(x_contact[0:2] - x_sep[0:2])))
        h_sep = float(x_sep[2])
    judged = bool(withdrawal_program and scenario.withdrawal_min_m > 0)
    limits = TouchdownLimits(withdrawal_min_m=scenario.withdrawal_min_m, check_withdrawal=judged)
    checks = judge(limits, float(-v[2]), math.hypot(v[0], v[1]), tilt, float(fuel / m0),
                   withdrawal)
    normal = Terrain(scenario.ground_slope_rad, scenario.ground_slope_azimuth_rad).normal_L
    axis_L = np.array(dcm_from_quat(x_final[layout.Q_LB]))[:, 0]
    from_normal_deg = math.degrees(math.acos(min(1.0, max(-1.0, float(axis_L @ normal)))))
    tipped = from_normal_deg > _tip_over_of(feet_B_m)
    cause = cause or ("tipped-over" if tipped and not checks.cause else checks.cause)
    nan3 = (math.nan,) * 3
    m_sep = float(x_sep[layout.MASS]) if x_sep is not None else math.nan
    after = sorted(ip for ip in mode_mass_kg if ip >= 8)
    starts = [mode_mass_kg[ip] for ip in after]
    if after and math.isfinite(m_sep):  # the first mode from the separation itself: with the
        starts[0] = m_sep  # actuator latency it acts cycles after ip = 8 began, under the riser
    ends = starts[1:] + [float(x_final[layout.MASS])]
    by_mode = {ip: start - end for ip, start, end in zip(after, starts, ends)}
    t_sep_s = t_sep if math.isfinite(t_sep) else 0.0
    modes = {ip: tm - t_sep_s for ip, tm in mode_times_s.items()}
    t_end = t_contact if math.isfinite(t_contact) else t
    return TouchdownReport(
        cause == "", cause, float(-v[2]), float(math.hypot(v[0], v[1])), tilt, float(fuel),
        float(fuel / m0), withdrawal, max_tilt, float(max_dp), h_sep, float(t_end - t_sep_s),
        modes, checks, wall,
        tuple(map(float, x_sep[layout.R_L])) if x_sep is not None else nan3,
        tuple(map(float, x_sep[layout.V_L])) if x_sep is not None else nan3,
        m_sep, t_sep, m0 - m_sep, m_sep - float(x_final[layout.MASS]),
        m_sep - float(x_contact[layout.MASS]) - lte_fuel_to_contact_kg, lte_fuel_to_contact_kg,
        by_mode, judged,
        t_stop - t_contact, _tilt_deg(x_final), at_rest)
