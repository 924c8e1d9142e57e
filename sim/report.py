"""The touchdown report of one landing: what it achieved, judged against the limits.

One report type for a single landing and a campaign case alike (the campaign's row,
:class:`sim.outcome.CaseOutcome`, is made from it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from marsbrake.dynamics import layout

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
    """[kg] burnt from separation to touchdown (``fuel_kg`` is the sum of both)."""
    fuel_by_mode_kg: dict[int, float]
    """[kg] burnt in each mode ip = 8..11 entered after separation."""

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
            "fuel_by_mode_kg": {str(k): v for k, v in self.fuel_by_mode_kg.items()},
            "wall_time_s": self.wall_time_s,
        }


def make_report(scenario: Scenario, x: np.ndarray, x_sep: np.ndarray | None, t: float,
                t_sep: float, mode_times_s: dict[int, float], mode_mass_kg: dict[int, float],
                max_tilt: float, max_dp: float, cause: str, wall: float,
                m0: float) -> TouchdownReport:
    """Judge a flown landing.

    ``x`` is the last true state, ``x_sep`` the state at separation (None: never separated),
    ``t``, ``t_sep`` and ``mode_times_s`` [s] onboard times, ``mode_mass_kg`` [kg] the true
    mass when each mode began, ``cause`` the flight cause or "", ``m0`` [kg] the initial mass.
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
    nan3 = (math.nan,) * 3
    m_sep = float(x_sep[layout.MASS]) if x_sep is not None else math.nan
    after = sorted(ip for ip in mode_mass_kg if ip >= 8)
    ends = [mode_mass_kg[ip] for ip in after[1:]] + [float(x[layout.MASS])]
    by_mode = {ip: mode_mass_kg[ip] - end for ip, end in zip(after, ends)}
    t_sep_s = t_sep if math.isfinite(t_sep) else 0.0
    modes = {ip: tm - t_sep_s for ip, tm in mode_times_s.items()}
    return TouchdownReport(
        cause == "", cause, float(-v[2]), float(math.hypot(v[0], v[1])), tilt, float(fuel),
        float(fuel / m0), withdrawal, max_tilt, float(max_dp), h_sep, float(t - t_sep_s), modes,
        checks, wall,
        tuple(map(float, x_sep[layout.R_L])) if x_sep is not None else nan3,
        tuple(map(float, x_sep[layout.V_L])) if x_sep is not None else nan3,
        m_sep, t_sep, m0 - m_sep, m_sep - float(x[layout.MASS]), by_mode)
