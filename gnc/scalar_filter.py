"""The paper's scalar filters: the DVDM corrections of ``h`` and ``v``, one Kalman gain per channel.

Step 6 of :mod:`gnc.navigation` (``filter = "scalar"``): the inertial ``h`` and ``v_L`` are pulled
towards the three-beam DVDM solution with the gains of a scalar Kalman filter per channel
(a complementary filter with time-varying gains): ``K = P / (P + R)``, ``P`` grows by the process
noise between corrections, ``R`` is the DVDM solution's variance (range noise at that range,
velocity noise through the beam geometry), multiplied by ``dvdm_correlation_factor`` because
consecutive solutions share two of their three beams. Degraded mode: while fewer than three
beams have lock, each new beam corrects alone (height from its ground point and the ground
gradient, velocity by a scalar Kalman update along the beam). These filters cannot see an
attitude error: it rotates the beam directions, hence the whole DVDM solution, with the
inertial one (docs/navigation.md).
"""

from __future__ import annotations

import math

import numpy as np

from .dvdm_geometry import end_dvdm, ground_gradient, three_beams
from .jit import flight_function
from .navigation_layout import (
    B_D,
    B_RHO,
    B_VEL,
    C_CORRELATION,
    C_CUTOFF_H,
    C_RANGE_FRACTION,
    C_RANGE_NOISE,
    C_VEL_NOISE,
    N_FIXES,
    N_GRAD,
    N_H,
    N_PG,
    N_PH,
    N_PV,
    N_REJECTED,
    N_SINGLE,
    N_SINGLES,
    N_T,
    N_TFIX,
    N_V,
)


@flight_function
def single_beam_correct(s, beams, c, beam):
    """Degraded mode: correct ``h`` and ``v`` with the new beam alone; True when applied."""
    b = beams[beam]
    d0, d1, d2 = b[B_D], b[B_D + 1], b[B_D + 2]
    rho, vel = b[B_RHO], b[B_VEL]
    gx, gy = s[N_GRAD], s[N_GRAD + 1]
    h_meas = -rho * (d2 - gx * d0 - gy * d1)
    if not h_meas > 0.0:
        s[N_REJECTED] += 1.0
        return False
    s[N_SINGLE] = 1.0
    sig_r = c[C_RANGE_NOISE] + c[C_RANGE_FRACTION] * rho
    e_h = sig_r * h_meas / rho
    r_h = e_h * e_h + s[N_PG] * rho * rho * (d0 * d0 + d1 * d1)
    k_h = s[N_PH] / (s[N_PH] + r_h)
    s[N_H] += k_h * (h_meas - s[N_H])
    s[N_PH] *= 1.0 - k_h
    innov = vel - (d0 * s[N_V] + d1 * s[N_V + 1] + d2 * s[N_V + 2])
    vn = c[C_VEL_NOISE]
    sv = (d0 * d0 * s[N_PV] + d1 * d1 * s[N_PV + 1] + d2 * d2 * s[N_PV + 2] + vn * vn)
    for i in range(3):
        di = b[B_D + i]
        p = s[N_PV + i]
        k = p * di / sv
        s[N_V + i] += k * innov
        s[N_PV + i] = p - k * di * p
    s[N_TFIX] = s[N_T]
    s[N_SINGLES] += 1.0
    if s[N_H] < c[C_CUTOFF_H]:
        end_dvdm(s, beams)
    return True


@flight_function
def solve_and_correct(s, beams, c):
    """Correct ``h`` and ``v`` towards the three-beam solution; True when applied."""
    pts = np.empty((3, 3))
    inv = np.empty((3, 3))
    v = np.empty(3)
    normal = np.empty(3)
    h_meas, r_h = three_beams(s, beams, c, pts, inv, v, normal)
    if math.isnan(h_meas):
        s[N_REJECTED] += 1.0
        return False
    k_h = s[N_PH] / (s[N_PH] + r_h)
    s[N_H] += k_h * (h_meas - s[N_H])
    s[N_PH] *= 1.0 - k_h
    sig_v2 = c[C_CORRELATION] * (c[C_VEL_NOISE] * c[C_VEL_NOISE])
    for i in range(3):
        r_v = sig_v2 * (inv[i, 0] * inv[i, 0] + inv[i, 1] * inv[i, 1] + inv[i, 2] * inv[i, 2])
        k_v = s[N_PV + i] / (s[N_PV + i] + r_v)
        s[N_V + i] += k_v * (v[i] - s[N_V + i])
        s[N_PV + i] *= 1.0 - k_v
    ground_gradient(s, c, pts, normal, r_h)
    s[N_TFIX] = s[N_T]
    s[N_FIXES] += 1.0
    if s[N_H] < c[C_CUTOFF_H]:
        end_dvdm(s, beams)
    return True
