"""Quaternion arithmetic of the onboard software (scalar first, Hamilton), on scalars.

The flight software keeps its own few lines of quaternion algebra rather than importing the
plant's (``dynamics.frames``): it must stay portable and free of the truth models. Squares are
products and norms ``math.sqrt`` of sums (not ``math.hypot``, whose last bit differs between
CPython and libm), so that the compiled and the uncompiled flight software agree bit for bit.
"""

from __future__ import annotations

import math

from .jit import flight_function

Q_UPRIGHT = (0.5, -0.5, -0.5, -0.5)
"""``q_LB`` upright: X_b -> Z_l, Y_b -> X_l, Z_b -> Y_l (the paper's choice of LCS axes)."""


@flight_function(inline="always")
def qmul(a0, a1, a2, a3, b0, b1, b2, b3):
    """Hamilton product ``a * b`` of two quaternions given by their components."""
    return (a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
            a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
            a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
            a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0)


@flight_function
def tilt_program(tilt_x_rad, tilt_y_rad):
    """Program attitude ``Q_pr * Q_upright`` for a thrust-axis tilt vector in L.

    ``(tilt_x_rad, tilt_y_rad)`` is the horizontal displacement of the thrust axis from Z_l (a
    tilt towards +X_l accelerates the lander towards +X_l). The rotation is about
    ``(-ty, tx, 0)/Fi`` by ``Fi = |tilt|``: the paper's
    ``Q_pr = (cos Fi/2, sin Fi/2 ex, sin Fi/2 ey, 0)`` with ``F_x = -tilt_y``, ``F_y = tilt_x``
    (no rotation about the vertical).
    """
    fi = math.sqrt(tilt_x_rad * tilt_x_rad + tilt_y_rad * tilt_y_rad)
    if fi < 1e-12:
        return Q_UPRIGHT
    s = math.sin(fi / 2) / fi
    return qmul(math.cos(fi / 2), -tilt_y_rad * s, tilt_x_rad * s, 0.0, 0.5, -0.5, -0.5, -0.5)
