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


def make_report(scenario: Scenario, x: np.ndarray, x_sep: np.ndarray | None, t: float,
                t_sep: float, mode_times_s: dict[int, float], max_tilt: float, max_dp: float,
                cause: str, wall: float, m0: float) -> TouchdownReport:
    """Judge a flown landing.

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
