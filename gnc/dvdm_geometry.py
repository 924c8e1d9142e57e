"""DVDM geometry: height, ground slope and velocity from three beams (landing frame L).

Each beam gives a ground point (its slant range along its direction) and a Doppler equation
``d_i . v_L = V_i``: the velocity is the 3x3 solve, the height the vertical distance to the plane
through the three ground points (slopes are handled). Used by :mod:`gnc.navigation`.
"""

from __future__ import annotations

import math

from .jit import flight_function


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
