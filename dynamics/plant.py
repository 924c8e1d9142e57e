"""The numeric plant: the 6-DoF model of :mod:`dynamics.rigid_body` made numeric and batched.

Two backends compute the same thing:

* ``"casadi"``: the symbolic function itself, mapped over the cases (the reference);
* ``"numba"`` (default): a compiled twin of the same equations, written out by hand. A single
  landing of ~8000 steps must fly in well under a second and a 10,000-case campaign in minutes;
  CasADi's virtual machine mapped over 10,000 cases takes tens of ms a step, the twin a few.
  ``tests/dynamics/test_plant.py`` proves the twin equal to the symbolic model to 1e-9 on random
  states, inputs and dispersions.

Arrays are batched on the first axis: ``x`` (n, 24), ``u`` (n, 13), ``p`` (n, 55); n = 1 is a
single landing. Integration is RK4 with ``u`` and ``p`` held over the step (zero-order hold, as
the onboard computer issues its commands once per control cycle).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numba
import numpy as np

from . import layout as L
from . import plant_mass
from .frames import Q_LB_UPRIGHT, dcm_from_quat
from .params import VehicleParams
from .plant_aero import _CDA, _NC_AERO, aero_loads
from .plant_loads import (
    _ATTACH,
    _FEET,
    _LEG_K,
    _M_C,
    _free_over,
    _legs,
    _near_ground,
    _riser,
    contact_loads,
    rotation_LB,
)
from .plant_mass import _G_TANKS, _M_DRY, _NC_MASS, mass_properties
from .rigid_body import rigid_body_6dof, rk4_step_function

# constant vector of the compiled twin
_G, _VE, _VE_LTE, _PMIN, _TCD_SLOPE, _TCD_MIN, _TCD_MAX, _TCC_MAX = range(8)
_TCC_SHIFT, _DRIVE_LAG, _RATE_MAX, _THRUST_LAG, _IXX, _IYY, _IZZ, _R_CH, _F_LTE = range(8, 17)
_LTE_POS, _LTE_DIR = 17, 41
_NC = _NC_MASS
assert _IXX == plant_mass._IXX and _M_DRY == _NC_AERO  # one layout of the constants


def pack_constants(vehicle: VehicleParams) -> np.ndarray:
    """Return the flat constant vector the compiled twin reads (SI)."""
    e, lte = vehicle.engine, vehicle.lte
    c = np.zeros(_NC)
    c[:_LTE_POS] = [
        vehicle.mars.gravity_m_s2, vehicle.exhaust_velocity_m_s, vehicle.lte_exhaust_velocity_m_s,
        e.thrust_min_N, e.tcd_slope_N_per_rad, e.tcd_angle_min_rad, e.tcd_angle_max_rad,
        e.tcc_angle_max_rad, e.tcc_shift_N_per_rad, e.drive_lag_s, e.drive_rate_max_rad_s,
        e.thrust_lag_s, *vehicle.inertia_B_kg_m2, e.chamber_radius_m, lte.thrust_N,
    ]
    c[_LTE_POS:_LTE_DIR] = np.ravel(lte.positions_B_m)
    c[_LTE_DIR:_M_C] = np.ravel(lte.directions_B)
    ch, legs = vehicle.parachute, vehicle.legs
    c[_M_C:_ATTACH] = (ch.canopy_mass_kg, ch.riser_length_m, ch.riser_stiffness_N_per_m,
                       ch.riser_damping_N_s_per_m)
    c[_ATTACH:_LEG_K] = ch.attachment_B_m
    feet = np.asarray(legs.foot_positions_B_m, dtype=float)
    c[_LEG_K:_FEET] = (legs.stiffness_N_per_m, legs.damping_N_s_per_m, legs.friction_coefficient,
                       legs.friction_speed_m_s, np.linalg.norm(feet, axis=1).max())
    c[_FEET:_CDA] = np.ravel(feet)
    aero, mars = vehicle.aerodynamics, vehicle.mars
    c[_CDA:_NC_AERO] = (aero.drag_area_m2, aero.centre_of_pressure_x_m,
                        mars.surface_density_kg_m3, mars.density_scale_height_m)
    m = vehicle.mass
    c[_M_DRY:_G_TANKS] = (m.dry_mass_kg, m.propellant_mass_kg, vehicle.tanks.centre_x_m)
    c[_G_TANKS:_NC] = vehicle.tanks.second_moments_B_m2
    return c


@numba.njit(cache=True, error_model="numpy", inline="always")
def _clip(v, lo, hi):
    return min(max(v, lo), hi)


@numba.njit(cache=True, error_model="numpy")
def _rhs(x, u, p, c, xdot, aux):
    """State derivative of one case; ``aux`` receives f_B[3], chamber thrust[4], torque_B[3].

    The external loads: the riser, the legs and the lander's aerodynamics
    (:func:`dynamics.plant_aero.aero_loads`, when ``p[AERO_ON]`` is not zero). In free flight
    the derivative is :func:`_rhs_aero`'s or, in vacuum, :func:`_rhs_free`'s, whose inlined
    copies stay free of the load code (the vacuum flight costs what it did before the world).
    """
    riser = u[12] != 0.0
    legs = p[30] != 0.0 and _near_ground(x, p, c)
    if not (riser or legs):  # free flight: the aerodynamic load alone, or no load at all
        if p[32] != 0.0:
            _rhs_aero(x, u, p, c, xdot, aux)
        else:
            _rhs_free(x, u, p, c, xdot, aux)
        return
    r00, r01, r02, r10, r11, r12, r20, r21, r22, cmx, cmy, cmz, ixx, iyy, izz = _rhs_loaded(
        x, u, p, c, xdot, aux, riser, legs)
    if p[32] != 0.0:
        _add_aero(x, p, c, xdot, aux, r00, r01, r02, r10, r11, r12, r20, r21, r22, cmx, cmy,
                  cmz, ixx, iyy, izz)


@numba.njit(cache=True, error_model="numpy")
def _rhs_but_aero(x, u, p, c, xdot, aux):
    """Compute :func:`_rhs` without the aerodynamic load.

    With :func:`_add_aero` after it, :func:`_rhs` number for number: the flight loop adds the
    load under two gusts to one evaluation of the rest.
    """
    riser = u[12] != 0.0
    legs = p[30] != 0.0 and _near_ground(x, p, c)
    if not (riser or legs):
        _rhs_free(x, u, p, c, xdot, aux)
    else:
        _rhs_loaded(x, u, p, c, xdot, aux, riser, legs)


@numba.njit(cache=True, error_model="numpy", inline="always")
def _rhs_loaded(x, u, p, c, xdot, aux, riser, legs):
    """:func:`_rhs` under the riser or on the legs, before the aerodynamic load.

    Returns :func:`_rhs_core`'s rotation and mass properties.
    """
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = rotation_LB(x)
    rfx = rfy = rfz = rtx = rty = rtz = 0.0
    if riser:
        rfx, rfy, rfz, rtx, rty, rtz, _ = _riser(x, u, p, c, r00, r01, r02, r10, r11, r12, r20,
                                                 r21, r22)
    lfx = lfy = lfz = ltx = lty = ltz = 0.0
    if legs:  # (xdot is not written by _legs)
        lfx, lfy, lfz, ltx, lty, ltz = _legs(x, p, c, r00, r01, r02, r10, r11, r12, r20, r21,
                                             r22, xdot, False)
    return _rhs_core(x, u, p, c, xdot, aux, rfx + lfx, rfy + lfy, rfz + lfz, rtx + ltx,
                     rty + lty, rtz + ltz, rfx, rfy, rfz)


@numba.njit(cache=True, error_model="numpy", inline="always")
def _rhs_free(x, u, p, c, xdot, aux):
    """:func:`_rhs` with the riser detached, every foot off the ground and no aerodynamics."""
    _rhs_core(x, u, p, c, xdot, aux, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@numba.njit(cache=True, error_model="numpy", inline="always")
def _rhs_aero(x, u, p, c, xdot, aux):
    """:func:`_rhs` with the riser detached and every foot off the ground: the aerodynamics."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22, cmx, cmy, cmz, ixx, iyy, izz = _rhs_core(
        x, u, p, c, xdot, aux, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    _add_aero(x, p, c, xdot, aux, r00, r01, r02, r10, r11, r12, r20, r21, r22, cmx, cmy, cmz,
              ixx, iyy, izz)


@numba.njit(cache=True, error_model="numpy", inline="always")
def _add_aero(x, p, c, xdot, aux, r00, r01, r02, r10, r11, r12, r20, r21, r22, cmx, cmy, cmz,
              ixx, iyy, izz):
    """Add the aerodynamic load's accelerations to ``xdot`` and its specific force to ``aux``.

    As :func:`dynamics.rigid_body.rigid_body_6dof`: ``F_L / m`` to the acceleration in L,
    ``M_B / J`` to the body rates' derivative, ``R^T F_L / m`` to the accelerometers' force.
    The rotation ``r*`` (R_LB) and the mass properties at ``x`` are the caller's
    (:func:`_rhs_core` returns them; the flight loop adds the load under two gusts at one
    state), not evaluated again.
    """
    fx, fy, fz, tx, ty, tz = aero_loads(x, p, c, r00, r01, r02, r10, r11, r12, r20, r21, r22,
                                        cmx, cmy, cmz)
    inv_m = 1.0 / x[13]
    xdot[3] += fx * inv_m
    xdot[4] += fy * inv_m
    xdot[5] += fz * inv_m
    xdot[10] += tx / ixx
    xdot[11] += ty / iyy
    xdot[12] += tz / izz
    aux[0] += (r00 * fx + r10 * fy + r20 * fz) * inv_m
    aux[1] += (r01 * fx + r11 * fy + r21 * fz) * inv_m
    aux[2] += (r02 * fx + r12 * fy + r22 * fz) * inv_m


@numba.njit(cache=True, error_model="numpy", inline="always")
def _rhs_core(x, u, p, c, xdot, aux, elx, ely, elz, etx, ety, etz, rfx, rfy, rfz):
    """Compute :func:`_rhs` given the external loads.

    ``el``: force on the lander in L, ``et``: its torque in B, ``rf``: the riser's part of
    ``el`` (whose reaction acts on the canopy). Returns the rotation R_LB (9, row-major) and
    the mass properties (:func:`dynamics.plant_mass.mass_properties`) it used, for the loads
    added after it.
    """
    thrust = x[17]
    shift = _clip(thrust / (0.5 * c[_PMIN]), 0.0, 1.0) * c[_TCC_SHIFT]
    d13 = -shift * x[15]
    d24 = shift * x[16]
    base = thrust / 4.0
    p1 = (base + d13 / 2) * p[5]
    p2 = (base + d24 / 2) * p[6]
    p3 = (base - d13 / 2) * p[7]
    p4 = (base - d24 / 2) * p[8]
    # the centre of mass and the inertia about it: the case's, or moving with the propellant
    cmx, cmy, cmz, ixx, iyy, izz = mass_properties(x, p, c)
    r = c[_R_CH]
    # chambers at (0, +r, 0), (0, 0, +r), (0, -r, 0), (0, 0, -r), force (P_c, 0, 0):
    # torque (arm x F) = (0, arm_z P_c, -arm_y P_c)
    fx = p1 + p2 + p3 + p4
    fy = 0.0
    fz = 0.0
    tx = 0.0
    ty = (-cmz) * p1 + (r - cmz) * p2 + (-cmz) * p3 + (-r - cmz) * p4
    tz = -(r - cmy) * p1 - (-cmy) * p2 - (-r - cmy) * p3 - (-cmy) * p4
    lte_flow = 0.0
    for j in range(8):
        if u[4 + j] == 0.0:  # an engine off adds signed zeros only: skipped, bit for bit
            continue
        fj = c[_F_LTE] * p[9 + j] * u[4 + j]
        dx, dy, dz = c[_LTE_DIR + 3 * j], c[_LTE_DIR + 3 * j + 1], c[_LTE_DIR + 3 * j + 2]
        ax = c[_LTE_POS + 3 * j] - cmx
        ay = c[_LTE_POS + 3 * j + 1] - cmy
        az = c[_LTE_POS + 3 * j + 2] - cmz
        gx, gy, gz = fj * dx, fj * dy, fj * dz
        fx += gx
        fy += gy
        fz += gz
        tx += ay * gz - az * gy
        ty += az * gx - ax * gz
        tz += ax * gy - ay * gx
        lte_flow += fj
    m = x[13]
    q0, q1, q2, q3 = x[6], x[7], x[8], x[9]
    wx, wy, wz = x[10], x[11], x[12]
    # R_LB, the same unnormalised formula as frames.dcm_from_quat
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = rotation_LB(x)
    ebx = r00 * elx + r10 * ely + r20 * elz
    eby = r01 * elx + r11 * ely + r21 * elz
    ebz = r02 * elx + r12 * ely + r22 * elz
    fbx, fby, fbz = (fx + ebx) / m, (fy + eby) / m, (fz + ebz) / m
    ax_l = r00 * fbx + r01 * fby + r02 * fbz
    ay_l = r10 * fbx + r11 * fby + r12 * fbz
    az_l = r20 * fbx + r21 * fby + r22 * fbz
    xdot[0] = x[3]
    xdot[1] = x[4]
    xdot[2] = x[5]
    xdot[3] = ax_l
    xdot[4] = ay_l
    xdot[5] = az_l - c[_G]
    xdot[6] = (-q1 * wx - q2 * wy - q3 * wz) / 2
    xdot[7] = (q0 * wx + q2 * wz - q3 * wy) / 2
    xdot[8] = (q0 * wy - q1 * wz + q3 * wx) / 2
    xdot[9] = (q0 * wz + q1 * wy - q2 * wx) / 2
    xdot[10] = (tx + etx - (wy * izz * wz - wz * iyy * wy)) / ixx
    xdot[11] = (ty + ety - (wz * ixx * wx - wx * izz * wz)) / iyy
    xdot[12] = (tz + etz - (wx * iyy * wy - wy * ixx * wx)) / izz
    xdot[13] = -((p1 + p2 + p3 + p4) / (c[_VE] * p[4]) + lte_flow / c[_VE_LTE])
    _drive_rates(x, u, p, c, xdot)
    # canopy: riser pull (the reaction of the lander's), quadratic drag against the wind, gravity
    vrx, vry, vrz = x[21] - p[25], x[22] - p[26], x[23] - p[27]
    drag = 0.0 if p[24] == 0.0 else p[24] * math.sqrt(vrx * vrx + vry * vry + vrz * vrz + 1e-18)
    m_c = c[_M_C]
    xdot[18], xdot[19], xdot[20] = x[21], x[22], x[23]
    xdot[21] = (-rfx - drag * vrx) / m_c
    xdot[22] = (-rfy - drag * vry) / m_c
    xdot[23] = (-rfz - drag * vrz) / m_c - c[_G]
    aux[0], aux[1], aux[2] = fbx, fby, fbz
    aux[3], aux[4], aux[5], aux[6] = p1, p2, p3, p4
    aux[7], aux[8], aux[9] = tx, ty, tz
    return r00, r01, r02, r10, r11, r12, r20, r21, r22, cmx, cmy, cmz, ixx, iyy, izz


@numba.njit(cache=True, error_model="numpy")
def lte_mass_flow_kg_s(u, p, c):
    """[kg/s] the stabilisation engines' propellant flow under input ``u``.

    The LTE term of :func:`_rhs_core`'s mass rate, summed in its order (constant over a cycle,
    since an LTE has no lag, so ``dt`` times it is what RK4 takes from the mass over the cycle).
    """
    lte_thrust = 0.0
    for j in range(8):
        lte_thrust += c[_F_LTE] * p[9 + j] * u[4 + j]
    return lte_thrust / c[_VE_LTE]


@numba.njit(cache=True, error_model="numpy", inline="always")
def _drive_rates(x, u, p, c, xdot):
    """Write the entries of :func:`_rhs` that ``u[0:4]`` enters into ``xdot[14:18]``.

    The drives' and the thrust's rates: the inputs TCD, TCC1, TCC2 and engine on enter nothing
    else.
    """
    rate = c[_RATE_MAX]
    cmd = _clip(u[0], c[_TCD_MIN], c[_TCD_MAX])
    xdot[14] = _clip((cmd - x[14]) / (c[_DRIVE_LAG] * p[20]), -rate, rate)
    cmd = _clip(u[1], -c[_TCC_MAX], c[_TCC_MAX])
    xdot[15] = _clip((cmd - x[15]) / (c[_DRIVE_LAG] * p[21]), -rate, rate)
    cmd = _clip(u[2], -c[_TCC_MAX], c[_TCC_MAX])
    xdot[16] = _clip((cmd - x[16]) / (c[_DRIVE_LAG] * p[22]), -rate, rate)
    thrust_cmd = u[3] * p[3] * (c[_PMIN] + c[_TCD_SLOPE] * (x[14] - c[_TCD_MIN]))
    xdot[17] = (thrust_cmd - x[17]) / (c[_THRUST_LAG] * p[23])


@numba.njit(cache=True, error_model="numpy")
def _derivative_batch(x, u, p, c, xdot, aux):
    for i in range(x.shape[0]):
        _rhs(x[i], u[i], p[i], c, xdot[i], aux[i])


@numba.njit(cache=True, error_model="numpy")
def _loads_batch(x, u, p, c, out):
    for i in range(x.shape[0]):
        contact_loads(x[i], u[i], p[i], c, out[i])


@numba.njit(cache=True, error_model="numpy")
def _rk4_batch(x, u, p, c, dt, substeps, out):
    nx = x.shape[1]
    k1 = np.empty(nx)
    k2 = np.empty(nx)
    k3 = np.empty(nx)
    k4 = np.empty(nx)
    z = np.empty(nx)
    aux = np.empty(10)
    for i in range(x.shape[0]):
        out[i] = x[i]
        _rk4_inplace(out[i], u[i], p[i], c, dt, substeps, False, k1, k2, k3, k4, z, aux)


@numba.njit(cache=True, error_model="numpy")
def _rk4_inplace(xi, u, p, c, dt, substeps, k1_given, k1, k2, k3, k4, z, aux):
    """Advance one case ``xi`` in place by ``dt`` in ``substeps`` RK4 steps (scratch given).

    ``k1_given``: ``k1`` already holds :func:`_rhs` at ``xi`` under ``u``, the first stage of
    the first step (the closed loop's last right-hand side: ``sim.flight_kernel``). The closed
    loop's compiled twin calls it with its own scratch arrays.
    """
    nx = xi.shape[0]
    h = dt / substeps
    for step in range(substeps):
        given = k1_given and step == 0
        if _free_over(xi, u, p, c, h):  # then _rhs is _rhs_free or _rhs_aero, number for number
            if p[32] != 0.0:
                _rk4_aero(xi, u, p, c, h, given, k1, k2, k3, k4, z, aux)
            else:
                _rk4_free(xi, u, p, c, h, given, k1, k2, k3, k4, z, aux)
            continue
        if not given:
            _rhs(xi, u, p, c, k1, aux)
        for k in range(nx):
            z[k] = xi[k] + h / 2 * k1[k]
        _rhs(z, u, p, c, k2, aux)
        for k in range(nx):
            z[k] = xi[k] + h / 2 * k2[k]
        _rhs(z, u, p, c, k3, aux)
        for k in range(nx):
            z[k] = xi[k] + h * k3[k]
        _rhs(z, u, p, c, k4, aux)
        for k in range(nx):
            xi[k] = xi[k] + h / 6 * (k1[k] + 2 * k2[k] + 2 * k3[k] + k4[k])


@numba.njit(cache=True, error_model="numpy")
def _rk4_free(xi, u, p, c, h, k1_given, k1, k2, k3, k4, z, aux):
    """One RK4 step of ``h`` in place with :func:`_rhs_free` (no load terms).

    ``k1_given``: as :func:`_rk4_inplace`.
    """
    nx = xi.shape[0]
    if not k1_given:
        _rhs_free(xi, u, p, c, k1, aux)
    for k in range(nx):
        z[k] = xi[k] + h / 2 * k1[k]
    _rhs_free(z, u, p, c, k2, aux)
    for k in range(nx):
        z[k] = xi[k] + h / 2 * k2[k]
    _rhs_free(z, u, p, c, k3, aux)
    for k in range(nx):
        z[k] = xi[k] + h * k3[k]
    _rhs_free(z, u, p, c, k4, aux)
    for k in range(nx):
        xi[k] = xi[k] + h / 6 * (k1[k] + 2 * k2[k] + 2 * k3[k] + k4[k])


@numba.njit(cache=True, error_model="numpy")
def _rk4_aero(xi, u, p, c, h, k1_given, k1, k2, k3, k4, z, aux):
    """One RK4 step of ``h`` in place with :func:`_rhs_aero` (free flight in air).

    ``k1_given``: as :func:`_rk4_inplace`.
    """
    nx = xi.shape[0]
    if not k1_given:
        _rhs_aero(xi, u, p, c, k1, aux)
    for k in range(nx):
        z[k] = xi[k] + h / 2 * k1[k]
    _rhs_aero(z, u, p, c, k2, aux)
    for k in range(nx):
        z[k] = xi[k] + h / 2 * k2[k]
    _rhs_aero(z, u, p, c, k3, aux)
    for k in range(nx):
        z[k] = xi[k] + h * k3[k]
    _rhs_aero(z, u, p, c, k4, aux)
    for k in range(nx):
        xi[k] = xi[k] + h / 6 * (k1[k] + 2 * k2[k] + 2 * k3[k] + k4[k])


@dataclass(frozen=True)
class PlantOutputs:
    """Derivative and actuator outputs of a batch of cases (first axis: case)."""

    xdot: np.ndarray
    """(n, 24) state derivative."""
    f_B: np.ndarray
    """[m/s^2] (n, 3) specific force in body axes (what the accelerometers measure)."""
    chamber_thrust_N: np.ndarray
    """[N] (n, 4) thrust of chambers 1..4."""
    torque_B_Nm: np.ndarray
    """[N m] (n, 3) actuator torque about the centre of mass, body axes."""
    riser_tension_N: np.ndarray
    """[N] (n,) parachute riser tension (0 when detached or slack)."""
    foot_normal_N: np.ndarray
    """[N] (n, 4) normal ground force on feet 1..4 (0 off the ground)."""


class Plant:
    """Batched numeric 6-DoF plant.

    Parameters
    ----------
    vehicle
        The lander.
    backend
        ``"numba"`` (compiled twin, default) or ``"casadi"`` (the symbolic function, mapped).
    """

    def __init__(self, vehicle: VehicleParams, backend: str = "numba"):
        if backend not in ("numba", "casadi"):
            raise ValueError(f"backend: must be 'numba' or 'casadi', got {backend!r}")
        self.vehicle = vehicle
        self.backend = backend
        self.constants = pack_constants(vehicle)
        self.function = rigid_body_6dof(vehicle)
        self._rk4: dict[int, ca.Function] = {}

    @staticmethod
    def _batch(x, u, p):
        if type(x) is np.ndarray and type(u) is np.ndarray and type(p) is np.ndarray:
            x2 = x.reshape(1, -1) if x.ndim == 1 else x
            if (u.shape == (x2.shape[0], L.NU) and p.shape == (x2.shape[0], L.NP)
                    and x2.dtype == u.dtype == p.dtype == np.float64 and x2.flags.c_contiguous
                    and u.flags.c_contiguous and p.flags.c_contiguous):
                return x2, u, p  # already a batch: the closed loop's per-cycle call
        x = np.atleast_2d(np.asarray(x, dtype=float))
        u = np.broadcast_to(np.atleast_2d(np.asarray(u, dtype=float)), (x.shape[0], L.NU))
        p = np.broadcast_to(np.atleast_2d(np.asarray(p, dtype=float)), (x.shape[0], L.NP))
        return x, np.ascontiguousarray(u), np.ascontiguousarray(p)

    def outputs(self, x, u, p=L.NOMINAL_P) -> PlantOutputs:
        """Evaluate the model on a batch: derivative, specific force, chamber thrusts, torque."""
        x, u, p = self._batch(x, u, p)
        n = x.shape[0]
        if self.backend == "casadi":
            res = self.function.map(n)(x.T, u.T, p.T)
            xdot, f_B, ch, tq, ten, nf = (np.asarray(r).T for r in res)
            return PlantOutputs(xdot, f_B, ch, tq, ten[:, 0], nf)
        xdot = np.empty((n, L.NX))
        aux = np.empty((n, 10))
        loads = np.empty((n, 5))
        x = np.ascontiguousarray(x)
        _derivative_batch(x, u, p, self.constants, xdot, aux)
        _loads_batch(x, u, p, self.constants, loads)
        return PlantOutputs(xdot, aux[:, 0:3], aux[:, 3:7], aux[:, 7:10], loads[:, 0],
                            loads[:, 1:5])

    def step(self, x, u, p=L.NOMINAL_P, dt: float = 0.005, substeps: int = 1) -> np.ndarray:
        """Advance a batch by ``dt`` seconds with ``substeps`` RK4 steps; returns (n, 24)."""
        x, u, p = self._batch(x, u, p)
        n = x.shape[0]
        if self.backend == "casadi":
            if substeps not in self._rk4:
                self._rk4[substeps] = rk4_step_function(self.function, substeps)
            return np.asarray(self._rk4[substeps].map(n)(x.T, u.T, p.T, dt)).T
        out = np.empty((n, L.NX))
        _rk4_batch(np.ascontiguousarray(x), u, p, self.constants, float(dt), int(substeps), out)
        return out


def initial_state(
    vehicle: VehicleParams,
    r_L_m=(0.0, 0.0, 1000.0),
    v_L_m_s=(0.0, 0.0, -40.0),
    q_LB=None,
    w_B_rad_s=(0.0, 0.0, 0.0),
    mass_kg: float | None = None,
    thrust_N: float = 0.0,
) -> np.ndarray:
    """Return a state; drives at the thrust's TCD angle, TCC at zero, upright default.

    The canopy hangs above the riser attachment (:func:`hang_canopy`), whether or not the riser
    is attached (its input decides).
    """
    x = np.zeros(L.NX)
    x[L.R_L] = r_L_m
    x[L.V_L] = v_L_m_s
    x[L.Q_LB] = Q_LB_UPRIGHT if q_LB is None else q_LB
    x[L.W_B] = w_B_rad_s
    x[L.MASS] = vehicle.mass.wet_mass_kg if mass_kg is None else mass_kg
    x[L.TCD] = vehicle.engine.tcd_angle_for_thrust(max(thrust_N, vehicle.engine.thrust_min_N))
    x[L.THRUST] = thrust_N
    return hang_canopy(vehicle, x)


def hang_canopy(vehicle: VehicleParams, x, tension_N: float | None = None,
                cm_offset_B_m=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Return ``x`` with the canopy straight above the riser attachment, at the lander's velocity.

    Parameters
    ----------
    vehicle
        The lander.
    x
        [-] state; its canopy entries are replaced (a copy is returned).
    tension_N
        [N] riser tension that sets the stretch; default the lander's weight ``m g`` (a steady
        descent with the engine off).
    cm_offset_B_m
        [m] the case's centre-of-mass offset (``p[CM_OFFSET_B]``).
    """
    x = np.array(x, dtype=float)
    ch = vehicle.parachute
    if tension_N is None:
        tension_N = x[L.MASS] * vehicle.mars.gravity_m_s2
    r = np.array(dcm_from_quat(x[L.Q_LB]))
    arm = np.asarray(ch.attachment_B_m) - np.asarray(cm_offset_B_m, dtype=float)
    length = ch.riser_length_m + max(tension_N, 0.0) / ch.riser_stiffness_N_per_m
    x[L.R_CANOPY_L] = x[L.R_L] + r @ arm + np.array([0.0, 0.0, length])
    x[L.V_CANOPY_L] = x[L.V_L] + r @ np.cross(x[L.W_B], arm)
    return x
