"""Continuous gusts on the lander: the Dryden model's low-altitude form, stepped per cycle.

docs/design.md, "The world". The gust is the air's velocity on the mean wind
(:mod:`dynamics.plant_aero`), a stationary random field that the lander flies through at its
airspeed ``V`` (Taylor's frozen turbulence), in the axes of the low-altitude model: two
horizontal components and the vertical one, in L.

Intensities and scale lengths (MIL-F-8785C, MIL-HDBK-1797, low altitude, ``h`` in feet,
``W20`` the mean wind at 20 ft):

* ``L_w = h``, ``L_u = L_v = h / (0.177 + 0.000823 h)^1.2``;
* ``sigma_w = 0.1 W20``, ``sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4``.

The model's band is 10-1000 ft; below 10 ft the 10-ft values are held, above 1000 ft the
1000-ft ones (the specification blends into its medium-altitude form between 1000 and 2000 ft;
that blend is left out: an assumption). ``W20`` is the case's log-law mean wind at 6.1 m: the
gusts' intensity is dispersed with the case's wind. Each component is the first-order Markov
process of the Dryden longitudinal spectrum ``Phi(Omega) = sigma^2 2L/pi / (1 + (L Omega)^2)``,
stepped exactly over a cycle of ``dt``: ``g' = a g + sigma sqrt(1 - a^2) n`` with
``a = exp(-V dt / L)`` and ``n`` a standard normal, so that its variance stays ``sigma^2`` and
its correlation over a distance ``d`` flown is ``exp(-d / L)``. The lateral and vertical
components take the same first-order form, not the Dryden second-order one (an assumption: the
variance and the scale length are the model's, the spectrum's roll-off above ``V / L`` is one
order lower). Mars's turbulence is taken in the Earth model's form with the case's own wind; no
Mars-specific gust data are used (an assumption).
"""

from __future__ import annotations

import math

import numba

FT_M = 0.3048
"""[m] one foot."""
W20_HEIGHT_M = 20.0 * FT_M
"""[m] the height of the model's reference wind ``W20``."""
H_MIN_FT, H_MAX_FT = 10.0, 1000.0
"""[ft] the low-altitude model's band; outside it the values at its ends are held."""
AIRSPEED_MIN_M_S = 1.0
"""[m/s] the least airspeed the field is flown through at (a hovering lander still sees it
change)."""


@numba.njit(cache=True, error_model="numpy")
def dryden_low_altitude(h_m, w20_m_s):
    """Return ``(sigma_horizontal, sigma_vertical, L_horizontal, L_vertical)`` [m/s, m].

    The low-altitude intensities and scale lengths at height ``h_m`` above the ground for the
    mean wind ``w20_m_s`` at 20 ft (MIL-HDBK-1797), the height held within 10-1000 ft.
    """
    return _dryden_of_ft(min(max(h_m / FT_M, H_MIN_FT), H_MAX_FT), w20_m_s)


@numba.njit(cache=True, error_model="numpy", inline="always")
def _dryden_of_ft(h_ft, w20_m_s):
    base = 0.177 + 0.000823 * h_ft
    sigma_w = 0.1 * abs(w20_m_s)
    return sigma_w / base ** 0.4, sigma_w, h_ft / base ** 1.2 * FT_M, h_ft * FT_M


@numba.njit(cache=True, error_model="numpy")
def dryden_memo(h_m, w20_m_s, memo):
    """:func:`dryden_low_altitude`, kept in ``memo`` (5,) for the band's ends.

    Outside the band (above 1000 ft: the flight's first part) the values are those of the last
    call with the same held height ``memo[0]``, whose four values ``memo[1:5]`` are reused, not
    recomputed (two powers a cycle). ``memo`` starts as NaNs, for one ``w20_m_s``.
    """
    h_ft = min(max(h_m / FT_M, H_MIN_FT), H_MAX_FT)
    if h_ft != memo[0]:
        memo[0] = h_ft
        memo[1], memo[2], memo[3], memo[4] = _dryden_of_ft(h_ft, w20_m_s)
    return memo[1], memo[2], memo[3], memo[4]


@numba.njit(cache=True, error_model="numpy")
def gust_step(g, n, sigma_h, sigma_v, length_h_m, length_v_m, airspeed_m_s, dt):
    """Advance the gust ``g`` (3,) in L [m/s] in place over ``dt`` with the standard normals ``n``.

    The exact discretisation of each component's first-order Markov process at airspeed
    ``airspeed_m_s`` (at least :data:`AIRSPEED_MIN_M_S`).
    """
    v = max(airspeed_m_s, AIRSPEED_MIN_M_S)
    a_h = math.exp(-v * dt / length_h_m)
    a_v = math.exp(-v * dt / length_v_m)
    b_h = sigma_h * math.sqrt(1.0 - a_h * a_h)
    b_v = sigma_v * math.sqrt(1.0 - a_v * a_v)
    g[0] = a_h * g[0] + b_h * n[0]
    g[1] = a_h * g[1] + b_h * n[1]
    g[2] = a_v * g[2] + b_v * n[2]
