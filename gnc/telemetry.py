"""TMI: the telemetry array, one row per control cycle."""

from __future__ import annotations

import io
import math
import os

import numpy as np

from marsbrake.tomlio import atomic_write_text

COLUMNS = (
    "t_s", "ip", "h_nav_m", "Vr_nav_m_s", "Vx_nav_m_s", "Vy_nav_m_s",
    "q0_nav", "q1_nav", "q2_nav", "q3_nav", "Wx_nav_rad_s", "Wy_nav_rad_s", "Wz_nav_rad_s",
    "dvdm_active", "V_pr_m_s", "dV_m_s", "dt_tr_s", "dt_it_s", "Vnx_pr_m_s", "Vny_pr_m_s",
    "tilt_pr_x_rad", "tilt_pr_y_rad", "Er_x_rad", "Er_y_rad", "Er_z_rad",
    "tcd_cmd_rad", "tcc1_cmd_rad", "tcc2_cmd_rad", "engine_on", "separate", "stop", "lte_bits",
)


class Telemetry:
    """Rows of the TMI array, appended once per cycle."""

    def __init__(self) -> None:
        self._rows: list[tuple] = []

    def record(self, t_s, g, nav, att, cmd) -> None:
        """Append one cycle: UPR output ``g``, NavState, C_3 output (or None), Commands."""
        nan = math.nan
        if att is None:
            program = (nan, nan, nan, nan, nan, nan, nan)
        else:
            program = (*att.vn_pr_m_s, *att.tilt_pr_rad, *att.er_B_rad)
        bits = sum(1 << j for j, on in enumerate(cmd.lte) if on)
        q, w = nav.Q_nav, nav.W_nav
        self._rows.append((
            t_s, g.ip, nav.h_nav, nav.Vr_nav, nav.Vx_nav, nav.Vy_nav, q[0], q[1], q[2], q[3],
            w[0], w[1], w[2], float(nav.dvdm_active), g.v_pr_m_s, g.dv_m_s, g.dt_tr_s, g.dt_it_s,
            *program, cmd.tcd_cmd_rad, cmd.tcc1_cmd_rad, cmd.tcc2_cmd_rad, float(cmd.engine_on),
            float(cmd.separate), float(cmd.stop), bits,
        ))

    def __len__(self) -> int:
        return len(self._rows)

    def array(self) -> np.ndarray:
        """(n_cycles, len(COLUMNS)) float array."""
        return np.array(self._rows, dtype=float).reshape(-1, len(COLUMNS))

    def column(self, name: str) -> np.ndarray:
        """One column by name."""
        return self.array()[:, COLUMNS.index(name)]

    def write_csv(self, path: str | os.PathLike) -> None:
        """Write the array as CSV with a header row, atomically."""
        buf = io.StringIO()
        np.savetxt(buf, self.array(), delimiter=",", header=",".join(COLUMNS), comments="",
                   fmt="%.9g")
        atomic_write_text(path, buf.getvalue())
