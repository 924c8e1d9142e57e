"""TMI: the telemetry array, one row per control cycle, as the onboard software writes it.

:func:`gnc.onboard.onboard_cycle` fills one row (layout ``T_*`` = :data:`COLUMNS`) every cycle;
the flight loop keeps the rows when it records. :class:`Telemetry` only names and writes them.
"""

from __future__ import annotations

import io
import os

import numpy as np

from marsbrake.tomlio import atomic_write_text

COLUMNS = (
    "t_s", "ip", "h_nav_m", "Vr_nav_m_s", "Vx_nav_m_s", "Vy_nav_m_s",
    "q0_nav", "q1_nav", "q2_nav", "q3_nav", "Wx_nav_rad_s", "Wy_nav_rad_s", "Wz_nav_rad_s",
    "dvdm_active", "V_pr_m_s", "dV_m_s", "dt_tr_s", "dt_it_s", "Vnx_pr_m_s", "Vny_pr_m_s",
    "tilt_pr_x_rad", "tilt_pr_y_rad", "Er_x_rad", "Er_y_rad", "Er_z_rad",
    "tcd_cmd_rad", "tcc1_cmd_rad", "tcc2_cmd_rad", "engine_on", "separate", "stop", "lte_bits",
    "dvdm_fixes", "dvdm_rejected", "dvdm_single",
    # the navigation filter's uncertainty (gnc.navigation.covariance_telemetry), appended
    "P_h_m2", "P_vx_m2_s2", "P_vy_m2_s2", "P_vz_m2_s2", "P_vxy_m2_s2", "P_vxz_m2_s2",
    "P_vyz_m2_s2", "P_att_x_rad2", "P_att_y_rad2", "P_att_z_rad2",
    "ba_x_nav_m_s2", "ba_y_nav_m_s2", "ba_z_nav_m_s2", "dvdm_gated",
    # non-finite IMU samples the strapdown has flown on the last good one, appended
    "imu_held",
)
(T_T, T_IP, T_H, T_VR, T_VX, T_VY, T_Q, T_W, T_DVDM, T_V_PR, T_DV, T_DT_TR, T_DT_IT, T_VN_PR,
 T_TILT_PR, T_ER, T_TCD, T_TCC1, T_TCC2, T_ENGINE_ON, T_SEPARATE, T_STOP, T_LTE_BITS, T_FIXES,
 T_REJECTED, T_SINGLE) = (0, 1, 2, 3, 4, 5, 6, 10, 13, 14, 15, 16, 17, 18, 20, 22, 25, 26, 27, 28,
                          29, 30, 31, 32, 33, 34)
T_NAV_P, T_NAV_P_SIZE, T_GATED, T_IMU_HELD = 35, 13, 48, 49
"""Filter columns: ``P_h``, velocity covariance (xx, yy, zz, xy, xz, yz), attitude variances,
bias estimate (``T_NAV_P`` on, ``T_NAV_P_SIZE`` of them), then the gated beam measurements."""
T_SIZE = len(COLUMNS)
assert COLUMNS[T_SINGLE] == "dvdm_single" and COLUMNS[T_ER] == "Er_x_rad"
assert COLUMNS[T_NAV_P] == "P_h_m2" and COLUMNS[T_GATED] == "dvdm_gated"
assert COLUMNS[T_IMU_HELD] == "imu_held" == COLUMNS[-1]


class Telemetry:
    """The TMI rows of one flight (``(n_cycles, T_SIZE)``; NaN where a block was not running)."""

    def __init__(self, rows: np.ndarray):
        self._rows = np.asarray(rows, dtype=float).reshape(-1, T_SIZE)

    def __len__(self) -> int:
        return len(self._rows)

    def array(self) -> np.ndarray:
        """(n_cycles, len(COLUMNS)) float array."""
        return self._rows

    def column(self, name: str) -> np.ndarray:
        """One column by name."""
        return self._rows[:, COLUMNS.index(name)]

    def write_csv(self, path: str | os.PathLike) -> None:
        """Write the array as CSV with a header row, atomically."""
        buf = io.StringIO()
        np.savetxt(buf, self._rows, delimiter=",", header=",".join(COLUMNS), comments="",
                   fmt="%.9g")
        atomic_write_text(path, buf.getvalue())
