"""DVDM geometry: height, ground slope and velocity from three beams (landing frame L).

Each beam gives a ground point (its slant range along its direction) and a Doppler equation
``d_i . v_L = V_i``: the velocity is the 3x3 solve, the height the vertical distance to the plane
through the three ground points (slopes are handled). :func:`three_beams` forms that solution
from the stored beams of the navigation state (carried over to now, step 4 of
:mod:`gnc.navigation`), :func:`ground_gradient` filters the plane's slope; both filter settings
use them (the scalar filters for ``h`` and ``v`` too, the ESKF as plausibility check).
"""

from __future__ import annotations

import math

import numpy as np

from .jit import flight_function
from .navigation_layout import (
    B_ACC,
    B_D,
    B_R,
    B_RHO,
    B_VALID,
    B_VEL,
    C_CORRELATION,
    C_GPN,
    C_MAX_AGE,
    C_MAX_SLOPE,
    C_RANGE_FRACTION,
    C_RANGE_NOISE,
    N_ACC,
    N_CUTOFF,
    N_GRAD,
    N_PG,
    N_R,
    N_T,
    N_TFIX,
)


@flight_function
def solve(rows, rhs, pts, max_slope_rad, inv, v, normal):
    """Solve three beams: velocity into ``v``, ground normal into ``normal``; returns h [m].

    ``rows`` (3, 3) beam directions in L, ``rhs`` (3,) Doppler velocities, ``pts`` (3, 3) ground
    points relative to the lander. NaN (rejected): a degenerate beam geometry, a ground steeper
    than ``max_slope_rad``, a non-positive height or a non-finite velocity.
    """
    if not inverse3(rows, inv):
        return math.nan
    for i in range(3):
        v[i] = inv[i, 0] * rhs[0] + inv[i, 1] * rhs[1] + inv[i, 2] * rhs[2]
    u0, u1, u2 = pts[1, 0] - pts[0, 0], pts[1, 1] - pts[0, 1], pts[1, 2] - pts[0, 2]
    w0, w1, w2 = pts[2, 0] - pts[0, 0], pts[2, 1] - pts[0, 1], pts[2, 2] - pts[0, 2]
    nx, ny, nz = u1 * w2 - u2 * w1, u2 * w0 - u0 * w2, u0 * w1 - u1 * w0
    norm = math.sqrt(nx * nx + ny * ny + nz * nz)
    if nz < 0.0:
        nx, ny, nz = -nx, -ny, -nz
    if not (norm > 0.0 and nz >= math.cos(max_slope_rad) * norm):
        return math.nan
    h = -(nx * pts[0, 0] + ny * pts[0, 1] + nz * pts[0, 2]) / nz
    if not (h > 0.0 and math.isfinite(v[0] + v[1] + v[2])):
        return math.nan
    normal[0], normal[1], normal[2] = nx, ny, nz
    return h


@flight_function
def inverse3(a, inv):
    """Inverse of the 3x3 ``a`` into ``inv`` (cofactors); False when ``|det| <= 1e-6``."""
    a00, a01, a02 = a[0, 0], a[0, 1], a[0, 2]
    a10, a11, a12 = a[1, 0], a[1, 1], a[1, 2]
    a20, a21, a22 = a[2, 0], a[2, 1], a[2, 2]
    c00 = a11 * a22 - a12 * a21
    c01 = a12 * a20 - a10 * a22
    c02 = a10 * a21 - a11 * a20
    det = a00 * c00 + a01 * c01 + a02 * c02
    if not abs(det) > 1e-6:
        return False
    k = 1.0 / det
    inv[0, 0] = c00 * k
    inv[0, 1] = (a02 * a21 - a01 * a22) * k
    inv[0, 2] = (a01 * a12 - a02 * a11) * k
    inv[1, 0] = c01 * k
    inv[1, 1] = (a00 * a22 - a02 * a20) * k
    inv[1, 2] = (a02 * a10 - a00 * a12) * k
    inv[2, 0] = c02 * k
    inv[2, 1] = (a01 * a20 - a00 * a21) * k
    inv[2, 2] = (a00 * a11 - a01 * a10) * k
    return True


@flight_function
def three_beams(s, beams, c, pts, inv, v, normal):
    """Three-beam solution (steps 4, 5): ``(h_meas, r_h)``, h NaN when rejected.

    Fills ``pts`` (ground points relative to the lander now), ``inv`` (inverse beam matrix),
    ``v`` (velocity) and ``normal`` (ground normal); ``r_h`` [m^2] is the solution's height
    variance (range noise at the mean range, projected, inflated by the correlation factor).
    """
    rows = np.empty((3, 3))
    rhs = np.empty(3)
    rho_sum = 0.0
    for i in range(3):
        b = beams[i]
        d0, d1, d2 = b[B_D], b[B_D + 1], b[B_D + 2]
        rows[i, 0], rows[i, 1], rows[i, 2] = d0, d1, d2
        rhs[i] = (b[B_VEL] + d0 * (s[N_ACC] - b[B_ACC]) + d1 * (s[N_ACC + 1] - b[B_ACC + 1])
                  + d2 * (s[N_ACC + 2] - b[B_ACC + 2]))
        rho = b[B_RHO]
        pts[i, 0] = rho * d0 - (s[N_R] - b[B_R])
        pts[i, 1] = rho * d1 - (s[N_R + 1] - b[B_R + 1])
        pts[i, 2] = rho * d2 - (s[N_R + 2] - b[B_R + 2])
        rho_sum += rho
    h_meas = solve(rows, rhs, pts, c[C_MAX_SLOPE], inv, v, normal)
    if math.isnan(h_meas):
        return h_meas, math.nan
    rho_mean = rho_sum / 3.0
    sig_r = c[C_RANGE_NOISE] + c[C_RANGE_FRACTION] * rho_mean
    cos_v = min(1.0, max(0.1, h_meas / rho_mean))
    return h_meas, c[C_CORRELATION] * sig_r * sig_r * cos_v * cos_v / 3.0


@flight_function
def ground_gradient(s, c, pts, normal, r_h):
    """Pull the ground gradient towards the three-beam plane (its own scalar Kalman filter)."""
    nx, ny, nz = normal[0], normal[1], normal[2]
    dt_fix = min(s[N_T] - s[N_TFIX], c[C_MAX_AGE])
    cx = (pts[0, 0] + pts[1, 0] + pts[2, 0]) / 3.0
    cy = (pts[0, 1] + pts[1, 1] + pts[2, 1]) / 3.0
    spread = 0.0
    for i in range(3):
        spread += (pts[i, 0] - cx) * (pts[i, 0] - cx) + (pts[i, 1] - cy) * (pts[i, 1] - cy)
    s[N_PG] += c[C_GPN] * dt_fix
    r_g = 2.0 * r_h * 3.0 / max(spread, 1e-6)
    k_g = s[N_PG] / (s[N_PG] + r_g)
    s[N_GRAD] += k_g * (-nx / nz - s[N_GRAD])
    s[N_GRAD + 1] += k_g * (-ny / nz - s[N_GRAD + 1])
    s[N_PG] *= 1.0 - k_g


@flight_function
def end_dvdm(s, beams):
    """DVDM use ends (latched): the stored beams are dropped."""
    s[N_CUTOFF] = 1.0
    for i in range(3):
        beams[i, B_VALID] = 0.0
