"""Small pieces of the flight loop (:mod:`sim.flight_kernel`), compiled into it.

The delay rings of the computer's latency, the IMU's mounting, the feet the touch sensors are at,
the gust's step over a cycle, the tilt. Each is inlined where the loop calls it (one source: the
one-loop test flies the loop compiled against uncompiled, these included).
"""

from __future__ import annotations

import math

import numba

from marsbrake.dynamics import layout
from marsbrake.dynamics.gusts import dryden_memo, gust_step
from marsbrake.dynamics.plant_aero import wind_fraction
from marsbrake.dynamics.plant_mass import feet_from_cm
from marsbrake.dynamics.sensors import I_MIS, height


@numba.njit(cache=True, error_model="numpy")
def in_window(t0, t, t1):
    """Return whether ``t`` is within ``[t0, t1)``."""
    return t0 <= t < t1


@numba.njit(cache=True, error_model="numpy", inline="always")
def to_imu_axes(ip, v):
    """Rotate ``v`` (3,) in place from the body axes into the IMU's (``ip[I_MIS]``)."""
    a, b, c = v[0], v[1], v[2]
    for i in range(3):
        v[i] = ip[I_MIS + 3 * i] * a + ip[I_MIS + 3 * i + 1] * b + ip[I_MIS + 3 * i + 2] * c


@numba.njit(cache=True, error_model="numpy", inline="always")
def ring_row(ring, cycle):
    """Return the row of a delay ring (k + 1, m) that cycle ``cycle`` writes."""
    return ring[cycle % ring.shape[0]]


@numba.njit(cache=True, error_model="numpy", inline="always")
def delayed_row(ring, cycle):
    """Return the row of a delay ring (k + 1, m) that cycle ``cycle`` reads.

    The one written k cycles before, or the first row while fewer than k have been written: a
    pure delay of k cycles.
    """
    return ring[max(cycle - (ring.shape[0] - 1), 0) % ring.shape[0]]


@numba.njit(cache=True, error_model="numpy", inline="always")
def feet_now(feet, feet_cm, x, p, c, moving_cm):
    """Return the feet (4, 3) the touch sensors are at.

    From the centre of mass at ``x`` when it moves (``feet_cm`` receives them), else ``feet``,
    from the reference point.
    """
    return feet_from_cm(feet, feet_cm, x, p, c) if moving_cm else feet


@numba.njit(cache=True, error_model="numpy")
def tilt_deg(x):
    """Return the angle [deg] of X_b from the vertical Z_l."""
    return math.degrees(math.acos(min(1.0, max(-1.0, 2 * (x[7] * x[9] - x[6] * x[8])))))


@numba.njit(cache=True, error_model="numpy", inline="always")
def step_gust(gust, noise, x, pr, gx, gy, w20, memo, dt):
    """Advance the gust (3,) over a cycle from the state ``x``; set it in ``pr[GUST_L]``.

    ``noise`` the cycle's three standard normals, ``w20`` the mean wind at 20 ft, ``memo``
    :func:`dynamics.gusts.dryden_memo`'s.
    """
    h = height(x, gx, gy)
    s = wind_fraction(h, pr[layout.WIND_LAYER_M], pr[layout.ROUGHNESS_M])
    ax, ay, az = x[3] - s * pr[35] - gust[0], x[4] - s * pr[36] - gust[1], x[5] - gust[2]
    sh, sv, lh, lv = dryden_memo(h, w20, memo)
    gust_step(gust, noise, sh, sv, lh, lv, math.sqrt(ax * ax + ay * ay + az * az), dt)
    pr[39], pr[40], pr[41] = gust[0], gust[1], gust[2]  # p[GUST_L]
