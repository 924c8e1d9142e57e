"""The lander's aerodynamic load in the compiled plant (:mod:`dynamics.plant`), written out by hand.

The same terms as :func:`dynamics.rigid_body.aerodynamic_loads` (docs/design.md, "The world"):

* the air: an exponential atmosphere over the landing site, ``rho(z) = rho_0 k_rho
  exp(-z / (H k_H))`` with the vehicle file's ``rho_0`` and ``H`` and the case's factors;
* the mean wind: horizontal, ``wind_L(h) = s(h) w_ref`` with the logarithmic surface-layer
  profile ``s(h) = ln(h_c / z0) / ln(h_top / z0)``, ``h_c = clip(h, z0, h_top)``, of the height
  ``h`` above the ground plane: zero at the roughness length ``z0``, the reference wind ``w_ref``
  at and above the layer's top ``h_top``;
* the gust: the air's velocity ``gust_L`` on the mean wind (``p[GUST_L]``, held over a cycle;
  :mod:`dynamics.gusts`);
* the drag: ``F_L = -on 1/2 rho Cd A |v_rel| v_rel`` against ``v_rel = v_L - wind_L(h) -
  gust_L`` (the centre of mass's velocity; the rotation's ``w x r`` at the centre of pressure is
  left out),
  acting at the centre of pressure on X_b, whose moment about the case's centre of mass is
  ``(x_cp - cm) x F_B`` (the centre of mass of :func:`dynamics.plant_mass.mass_properties`).

It returns plain floats (no allocation in the plant's inner loop) and costs one comparison when
the aerodynamics are off (``p[AERO_ON] == 0``: the nominal model).
"""

from __future__ import annotations

import math

import numba

from .plant_loads import _torque_of

# indices of the aerodynamic constants in the plant's constant vector (``plant.pack_constants``)
_CDA, _X_CP, _RHO0, _SCALE_H = 89, 90, 91, 92
_NC_AERO = 93
"""Length of the constant vector with the aerodynamic constants (the last ones)."""


@numba.njit(cache=True, error_model="numpy", inline="always")
def wind_fraction(h_m, top_m, z0_m):
    """[-] the log-law fraction ``s(h)`` of the reference wind at height ``h_m`` above ground.

    At and above the layer's top it is 1, at and below ``z0`` it is 0: the numbers the formula
    gives there (``x / x``, ``log(1) / x``), without its logarithms.
    """
    if h_m >= top_m:
        return 1.0
    if h_m <= z0_m:
        return 0.0
    return math.log(h_m / z0_m) / math.log(top_m / z0_m)


@numba.njit(cache=True, error_model="numpy", inline="always")
def density_kg_m3(z_m, p, c):
    """[kg/m^3] the case's air density at height ``z_m`` over the landing site."""
    return c[_RHO0] * p[33] * math.exp(-z_m / (c[_SCALE_H] * p[34]))


@numba.njit(cache=True, error_model="numpy", inline="always")
def aero_loads(x, p, c, r00, r01, r02, r10, r11, r12, r20, r21, r22, cmx, cmy, cmz):
    """Aerodynamic load on the lander: (force in L (3), torque in B (3)); zero when off.

    The rotation ``r*`` (R_LB) and the centre of mass ``cm*`` [m] at ``x`` are the caller's:
    the plant's right-hand side has them already (:func:`dynamics.plant_mass.mass_properties`).
    """
    on = p[32]
    if on == 0.0:
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    s = 0.0  # still air: any fraction of no wind is none
    if p[35] != 0.0 or p[36] != 0.0:
        s = wind_fraction(x[2] - p[28] * x[0] - p[29] * x[1], p[37], p[38])
    vrx, vry, vrz = x[3] - s * p[35] - p[39], x[4] - s * p[36] - p[40], x[5] - p[41]
    speed = math.sqrt(vrx * vrx + vry * vry + vrz * vrz + 1e-18)
    k = on * 0.5 * density_kg_m3(x[2], p, c) * c[_CDA] * speed
    fx, fy, fz = -k * vrx, -k * vry, -k * vrz
    tx, ty, tz = _torque_of(c[_X_CP] - cmx, -cmy, -cmz, fx, fy, fz, r00, r01, r02, r10, r11,
                            r12, r20, r21, r22)
    return fx, fy, fz, tx, ty, tz
