"""The navigation error of a flown landing: what the onboard estimate got wrong, against the truth.

At the first foot contact the error of the navigation's height, velocity and attitude is the
figure the touchdown depends on; campaigns report it per case, next to the touchdown values. The
error is the estimate minus the truth: the TMI row of the contact cycle (``h_nav``, ``V*_nav``,
``Q_nav``, :mod:`gnc.telemetry`; ``Landing.contact_telemetry``) against the true state there
(``Landing.x_contact``). The attitude error is the angle of the rotation between the true and the
navigation quaternions (either sign of a quaternion is the same attitude).

Timing: a TMI row is written after its cycle's onboard step, before the plant step; the flight
loop keeps the true state at that time for the contact row (``Landing.x_contact_row``), so the
figure is exact with or without recording.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from marsbrake.dynamics import layout
from marsbrake.dynamics.terrain import Terrain
from marsbrake.gnc.telemetry import T_H, T_Q, T_VR, T_VX, T_VY

from .flight import Landing
from .scenario import Scenario


class NavigationError(NamedTuple):
    """Magnitudes of the navigation error at one instant."""

    velocity_m_s: float
    """[m/s] norm of the velocity error (3 axes of L)."""
    height_m: float
    """[m] absolute height error above the ground."""
    attitude_deg: float
    """[deg] angle of the rotation from the true to the navigation attitude."""

    def as_dict(self) -> dict[str, float]:
        """JSON-ready ``{"velocity_m_s", "height_m", "attitude_deg"}``."""
        return self._asdict()


def attitude_error_deg(q_true, q_nav) -> float:
    """[deg] rotation angle between two attitude quaternions (scalar first, either sign)."""
    q_true, q_nav = np.asarray(q_true, dtype=float), np.asarray(q_nav, dtype=float)
    c = abs(float(np.dot(q_true, q_nav))) / float(np.linalg.norm(q_true) * np.linalg.norm(q_nav))
    return math.degrees(2.0 * math.acos(min(1.0, c)))


def navigation_error(tm_row: np.ndarray, x: np.ndarray, terrain: Terrain) -> NavigationError:
    """Navigation error of one TMI row ``tm_row`` against the true state ``x`` (18,) there."""
    v_nav = np.array([tm_row[T_VX], tm_row[T_VY], tm_row[T_VR]])
    v_err = float(np.linalg.norm(v_nav - x[layout.V_L]))
    h_err = abs(float(tm_row[T_H]) - float(terrain.height_m(x[layout.R_L])))
    return NavigationError(v_err, h_err, attitude_error_deg(x[layout.Q_LB],
                                                            tm_row[T_Q:T_Q + 4]))


def navigation_error_at_contact(landing: Landing, scenario: Scenario) -> NavigationError:
    """Navigation error at the first foot contact: the contact TMI row against the truth then.

    NaN in every field for a flight that never reached the ground.
    """
    terrain = Terrain(scenario.ground_slope_rad, scenario.ground_slope_azimuth_rad)
    return navigation_error(np.asarray(landing.contact_telemetry),
                            np.asarray(landing.x_contact_row), terrain)
