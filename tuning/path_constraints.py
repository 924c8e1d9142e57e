"""Path constraints shared by the IPOPT transcriptions, written smoothly.

Pointing (:func:`add_pointing_constraint`) and the translational constraints on the node states
(:func:`add_translational_constraints`: glide slope, speed limit, touchdown horizontal speed,
withdrawal). ``add(expr, lb, ub)`` appends a constraint to the NLP being built.
"""

from __future__ import annotations

import math

import casadi as ca

from .problem import DescentProblem


def add_pointing_constraint(add, uk, gk, max_tilt_rad: float) -> None:
    """Thrust within ``max_tilt_rad`` of the vertical, smooth at zero thrust.

    ``u_z >= 0`` and ``u_x² + u_y² <= tan²θ u_z²`` for θ < 90°, ``u_z >= 0`` for θ = 90°,
    ``u_z >= Γ cos θ`` for 90° < θ < 180° (``Γ = |u|`` at the optimum), nothing for 180°. ``uk``
    is the scaled thrust, ``gk`` its scaled magnitude variable Γ.
    """
    if max_tilt_rad >= math.pi:
        return
    if max_tilt_rad <= math.pi / 2 + 1e-12:
        add(uk[2], 0.0, ca.inf)
    if max_tilt_rad < math.pi / 2 - 1e-12:
        add(uk[0] ** 2 + uk[1] ** 2 - math.tan(max_tilt_rad) ** 2 * uk[2] ** 2, -ca.inf, 0.0)
    elif max_tilt_rad > math.pi / 2 + 1e-12:
        add(uk[2] - math.cos(max_tilt_rad) * gk, 0.0, ca.inf)


def add_translational_constraints(add, problem: DescentProblem, X, n: int, L: float,
                                  r0=None) -> None:
    """Glide slope, speed limit, touchdown horizontal speed and withdrawal on the node states.

    Shared by the 3-DoF and 6-DoF transcriptions: in both, rows 0:3 of ``X`` are the position
    and rows 3:6 the velocity in the landing frame. ``add(expr, lb, ub)`` appends a constraint;
    ``L`` [m] scales lengths; ``r0`` the initial position (a symbol for re-solves; the
    scenario's when None). The glide-slope cone is written smoothly,
    ``tan²γ (dx² + dy²) <= z²`` with ``z >= 0`` (a bound of the height): the square root of the
    horizontal distance is not differentiable at the apex.
    """
    sc = problem.scenario
    target = ca.DM(sc.target_xy_m) if sc.pinpoint else X[0:2, n]
    r0 = ca.DM(sc.r0_m) if r0 is None else r0
    if sc.glide_slope_rad > 0:
        tg2 = math.tan(sc.glide_slope_rad) ** 2
        for k in range(1, n):
            d2 = ca.sumsqr(X[0:2, k] - target) / L**2
            add(tg2 * d2 - (X[2, k] / L) ** 2, -ca.inf, 0.0)
    if sc.speed_max_m_s > 0:
        for k in range(1, n + 1):
            add(ca.sumsqr(X[3:6, k]) / sc.speed_max_m_s**2, -ca.inf, 1.0)
    vh_max = problem.vf_bounds_m_s[0]
    if vh_max > 0:
        add(ca.sumsqr(X[3:5, n]) / vh_max**2, -ca.inf, 1.0)
    if sc.withdrawal_min_m > 0:
        d = problem.withdrawal_direction
        add((d[0] * (X[0, n] - r0[0]) + d[1] * (X[1, n] - r0[1])) / L,
            sc.withdrawal_min_m / L, ca.inf)
