"""What the beams and the feet meet on a rough terrain (:mod:`dynamics.rough_terrain`).

* :func:`ray_hit`: the first point where a ray (a DVDM beam) meets the ground or a rock, and the
  surface's normal there. The ground ``G`` (plane and swells) is crossed once by a beam within
  its lock (the swells' slope is capped, :data:`dynamics.rough_terrain.SWELL_SLOPE_MAX`), so the
  crossing is the root of ``f(t) = z(t) - G(x(t), y(t))``, found by Newton's method kept inside
  its bracket (bisection when a step leaves it), starting from the plane's closed form. The rocks
  are spheres; only those of the cells under the last stretch of the ray, where it is lower over
  the ground than a rock can rise, are tried (ray-sphere intersection, closed form), and of
  those only the ones whose centre, seen from above, is within the largest radius of the
  stretch have their radius drawn and their ground computed (a projection shortens every
  distance: the others cannot be met; the same numbers as trying them all). Every point
  of the ray before the ground crossing is above the ground, so the first sphere entered before
  it is an exposed rock.
* :func:`feet_ground`: each foot's height above the ground with its rocks (the touch sensors')
  and the tangent plane under it, as the plant's ``p[FOOT_GROUND]`` (the legs meet that plane
  over the control cycle).
"""

from __future__ import annotations

import math

import numba

from .rough_terrain import (
    N_SWELLS,
    T_CELL,
    T_D_MAX,
    T_DENSITY,
    T_RELIEF,
    T_SWELL_SLOPE,
    T_SWELLS,
    cell_count,
    cell_hash,
    ground,
    rock_centre,
    rock_radius,
    surface,
)

NEWTON_ITERATIONS = 40
"""[-] at most this many steps of the bracketed Newton iteration (it converges in a few; each
bisection halves the bracket, 2 A / closing at most, so 40 reach below 1e-12 m)."""


@numba.njit(cache=True, error_model="numpy")
def _ground_crossing(tp, gx, gy, px, py, pz, dx, dy, dz):
    """Return the ``t`` [m] at which the ray ``p + t d`` crosses the ground G (inf: below it).

    ``f(t) = pz + t dz - G`` falls at least at ``cv - slope |d_h| > 0`` (``cv`` the closing rate
    on the plane): one root, within ``(h -+ A) / cv`` of the plane's ``h / cv``.
    """
    h = pz - gx * px - gy * py
    cv = -(dz - gx * dx - gy * dy)
    amp = 0.0
    for j in range(N_SWELLS):
        amp += abs(tp[T_SWELLS + 4 * j])
    if amp == 0.0:  # the plane: closed form
        return h / cv if h >= 0.0 else math.inf
    if pz - ground(tp, gx, gy, px, py)[0] < 0.0:
        return math.inf
    lo, hi = max(0.0, (h - amp) / cv), (h + amp) / cv
    t = min(max(h / cv, lo), hi)
    for _ in range(NEWTON_ITERATIONS):
        g, sx, sy = ground(tp, gx, gy, px + t * dx, py + t * dy)
        f = pz + t * dz - g
        if f > 0.0:
            lo = t
        else:
            hi = t
        slope = dz - sx * dx - sy * dy  # f'(t) < 0
        step = -f / slope
        t_new = t + step
        if not (lo <= t_new <= hi):
            t_new = 0.5 * (lo + hi)
        if abs(t_new - t) <= 1e-12 * (1.0 + t):
            return t_new
        t = t_new
    return t


@numba.njit(cache=True, error_model="numpy")
def ray_hit(tp, gx, gy, px, py, pz, dx, dy, dz):
    """First hit of the unit ray ``p + t d`` on the rough terrain: ``(t [m], nx, ny, nz)``.

    ``(gx, gy)`` the case's plane; the ray must close on it (``dz - gx dx - gy dy < 0``). ``t``
    is inf when the ray starts below the ground; ``n`` is the upward unit normal of what it hits
    (the ground's, or the rock's sphere's).
    """
    t_g = _ground_crossing(tp, gx, gy, px, py, pz, dx, dy, dz)
    if not math.isfinite(t_g):
        return math.inf, 0.0, 0.0, 1.0
    t_best = t_g
    cxb = cyb = czb = rb = 0.0
    hit_rock = False
    if tp[T_DENSITY] > 0.0:
        r_max = 0.5 * tp[T_D_MAX]
        # a rock centred on the ground rises at most r (1 + slope of G) above the ground
        # anywhere over it; the ray is that low only in the last r_max (1 + s) / closing of it
        s_g = abs(gx) + abs(gy) + tp[T_SWELL_SLOPE]
        closing = -(dz - gx * dx - gy * dy) - tp[T_SWELL_SLOPE] * math.sqrt(dx * dx + dy * dy)
        t0 = max(0.0, t_g - r_max * (1.0 + s_g) / closing)
        xa, ya, xb, yb = px + t0 * dx, py + t0 * dy, px + t_g * dx, py + t_g * dy
        cell = tp[T_CELL]
        ix0 = int(math.floor((min(xa, xb) - r_max) / cell))
        ix1 = int(math.floor((max(xa, xb) + r_max) / cell))
        iy0 = int(math.floor((min(ya, yb) - r_max) / cell))
        iy1 = int(math.floor((max(ya, yb) + r_max) / cell))
        sx, sy = xb - xa, yb - ya  # the stretch, seen from above
        s2 = sx * sx + sy * sy
        for ix in range(ix0, ix1 + 1):
            for iy in range(iy0, iy1 + 1):
                hsh = cell_hash(tp, ix, iy)
                for j in range(cell_count(tp, hsh)):
                    cx, cy = rock_centre(tp, hsh, ix, iy, j)
                    # a sphere the ray meets is within its radius of the ray seen from above
                    # (a projection shortens every distance): farther than the largest rock
                    # from the stretch, its radius and its ground are not computed
                    w = 0.0 if s2 == 0.0 else min(max(((cx - xa) * sx + (cy - ya) * sy) / s2,
                                                      0.0), 1.0)
                    ex, ey = xa + w * sx - cx, ya + w * sy - cy
                    if ex * ex + ey * ey > r_max * r_max:
                        continue
                    radius = rock_radius(tp, hsh, j)
                    cz = ground(tp, gx, gy, cx, cy)[0]
                    wx, wy, wz = px - cx, py - cy, pz - cz
                    b = wx * dx + wy * dy + wz * dz
                    disc = b * b - (wx * wx + wy * wy + wz * wz - radius * radius)
                    if disc < 0.0:
                        continue
                    t = -b - math.sqrt(disc)
                    if 0.0 <= t < t_best:
                        t_best, hit_rock = t, True
                        cxb, cyb, czb, rb = cx, cy, cz, radius
    if hit_rock:
        return (t_best, (px + t_best * dx - cxb) / rb, (py + t_best * dy - cyb) / rb,
                (pz + t_best * dz - czb) / rb)
    _, sx, sy = ground(tp, gx, gy, px + t_g * dx, py + t_g * dy)
    inv = 1.0 / math.sqrt(1.0 + sx * sx + sy * sy)
    return t_g, -sx * inv, -sy * inv, inv


@numba.njit(cache=True, error_model="numpy")
def feet_ground(x, p, feet, tp, heights, planes, clear_m):
    """Each foot's height above the rough ground into ``heights`` (4,); returns the lowest.

    ``planes`` (12,) receives each foot's tangent plane as ``p[FOOT_GROUND]`` reads it
    (``dz, dgx, dgy`` on the case's plane ``p[GROUND_GRADIENT]``). ``feet`` (4, 3) the feet from
    the case's centre of mass, body axes, where the plant has them
    (:func:`dynamics.plant_mass.feet_from_cm`). A foot higher than ``clear_m`` over the highest
    the terrain rises (``tp[T_RELIEF]`` above the plane) is not looked up: its height is given
    as that lower bound, above ``clear_m``, and its plane is the case's (zeros), which it cannot
    reach either.
    """
    q0, q1, q2, q3 = x[6], x[7], x[8], x[9]
    r0, r1, r2 = q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3, 2 * (q1 * q2 - q0 * q3), \
        2 * (q1 * q3 + q0 * q2)
    r3, r4, r5 = 2 * (q1 * q2 + q0 * q3), q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3, \
        2 * (q2 * q3 - q0 * q1)
    r6, r7, r8 = 2 * (q1 * q3 - q0 * q2), 2 * (q2 * q3 + q0 * q1), \
        q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3
    gx, gy = p[28], p[29]
    low = math.inf
    for i in range(feet.shape[0]):
        a, b, c = feet[i, 0], feet[i, 1], feet[i, 2]
        fx = x[0] + (r0 * a + r1 * b + r2 * c)
        fy = x[1] + (r3 * a + r4 * b + r5 * c)
        fz = x[2] + (r6 * a + r7 * b + r8 * c)
        clearance = fz - gx * fx - gy * fy - tp[T_RELIEF]
        if clearance > clear_m:
            heights[i] = clearance
            low = min(low, clearance)
            planes[3 * i] = planes[3 * i + 1] = planes[3 * i + 2] = 0.0
            continue
        z, sx, sy = surface(tp, gx, gy, fx, fy)
        heights[i] = fz - z
        low = min(low, heights[i])
        planes[3 * i] = z - sx * fx - sy * fy
        planes[3 * i + 1] = sx - gx
        planes[3 * i + 2] = sy - gy
    return low
