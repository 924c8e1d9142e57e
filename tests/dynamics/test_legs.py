"""Touchdown to rest: the four legs against the ground, against closed forms."""

import dataclasses
import math
import tomllib

import numpy as np
import pytest

from marsbrake.dynamics import Plant, initial_state, layout, tilt_rad, tilted_attitude
from marsbrake.dynamics.frames import dcm_from_quat
from marsbrake.dynamics.sensors import DEFAULT_SENSORS

# Expected values and where they come from.
EXPECTED = {
    # paper, section 3: slopes up to 15 deg
    "slope_deg": 15.0,
    # at rest the feet carry the weight's normal part: mean deflection m g cos(a) / (4 k)
    "deflection_rel_tol": 1e-9,
    # regularised friction mu N v / sqrt(v^2 + v_eps^2) balancing m g sin(a) (all four feet at the
    # same velocity): a creep v = v_eps tan(a) / sqrt(mu^2 - tan(a)^2), below the friction angle
    "creep_rel_tol": 1e-6,
    # statics of the uphill/downhill pair (derivation in resting_tilt_rad): the resting tilt is the
    # slope plus the lean of the unequal deflections
    "tilt_abs_tol_deg": 0.01,
    # above the friction angle the lander slides at g (sin a - mu cos a)
    "slide_mu": 0.2,
    "slide_rel_tol": 0.01,
    # one bounce of the linear spring-dashpot that only pushes (Schwager & Poeschel, "Coefficient
    # of restitution and linear-dashpot model revisited", Granular Matter 9 (2007) 465): the
    # contact ends where the force vanishes, e = exp(-2 zeta acos(zeta) / sqrt(1 - zeta^2)); the
    # classic exp(-zeta pi / sqrt(1 - zeta^2)) needs a pulling force to return to d = 0
    "restitution_rel_tol": 0.005,
    # tip-over: plastic impact on the leading foot (angular momentum about it conserved), then
    # the kinetic energy against the barrier m g (R - h) of lifting the CoM over that foot
    "tip_tilt_deg": 30.0,
    "tip_vertical_m_s": 2.0,
}
DT = 0.001  # contact steps (the loop's 5 ms RK4 steps give the same rest and tip-over outcomes)


def fly(plant, x, p, t_s, dt=DT, record=None):
    x = np.atleast_2d(x).copy()
    out = []
    u = np.zeros(layout.NU)
    for _ in range(int(round(t_s / dt))):
        x = plant.step(x, u, p, dt)
        if record is not None:
            out.append(record(x[0]))
    return x[0], np.array(out)


def slope_p(alpha_rad, friction_scale=1.0):
    """Ground rising along +X_l at ``alpha_rad``."""
    p = layout.with_ground(layout.NOMINAL_P, (math.tan(alpha_rad), 0.0))
    p[layout.FRICTION_SCALE] = friction_scale
    return p


def placed_on_slope(vehicle, alpha_rad):
    """At rest, X_b along the ground normal, feet on the surface (leg 1 uphill, leg 3 downhill)."""
    n = np.array([-math.sin(alpha_rad), 0.0, math.cos(alpha_rad)])
    x = initial_state(vehicle, r_L_m=n * 1.2, v_L_m_s=(0, 0, 0),
                      q_LB=tilted_attitude(alpha_rad, math.pi))
    return x, n


def depths_m(vehicle, x, n):
    feet = np.asarray(vehicle.legs.foot_positions_B_m)
    r = np.array(dcm_from_quat(x[layout.Q_LB]))
    return -((x[layout.R_L] + feet @ r.T) @ n)


def resting_tilt_rad(vehicle, alpha_rad):
    """Exact statics in the slope plane, an independent computation.

    The body leans downhill from the normal by b. Feet 1 and 3 sit at +-r along Y_b, all at h
    below the CoM along -X_b; friction is tan(a) N on every foot (same creep velocity). Moments
    about the CoM: (N3 - N1) r (cos b + tan(a) sin b) = h sum(N) (sin b + tan(a) cos b), with
    N3 - N1 = k (d3 - d1) = 2 r k sin b and sum(N) = m g cos(a). Solved for b by bisection.
    """
    m, g = vehicle.mass.wet_mass_kg, vehicle.mars.gravity_m_s2
    k = vehicle.legs.stiffness_N_per_m
    foot = vehicle.legs.foot_positions_B_m[0]
    h, r, t = -foot[0], foot[1], math.tan(alpha_rad)

    def residual(b):
        lhs = 2 * r * k * math.sin(b) * r * (math.cos(b) + t * math.sin(b))
        return lhs - h * m * g * math.cos(alpha_rad) * (math.sin(b) + t * math.cos(b))

    lo, hi = 0.0, 0.2
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if residual(mid) < 0 else (lo, mid)
    return alpha_rad + 0.5 * (lo + hi)


def test_leg_geometry_is_the_touch_sensors(vehicle):
    """One geometry: the feet of the contact model are the supports the touch sensors sit on."""
    touch = tomllib.loads(DEFAULT_SENSORS.read_text())["touch"]["foot_positions_B_m"]
    assert np.array_equal(np.asarray(vehicle.legs.foot_positions_B_m), np.asarray(touch))


@pytest.mark.parametrize("slope_deg", [0.0, EXPECTED["slope_deg"]])
def test_at_rest_on_a_slope(vehicle, plant, slope_deg):
    alpha = math.radians(slope_deg)
    x0, n = placed_on_slope(vehicle, alpha)
    p = slope_p(alpha)
    x, _ = fly(plant, x0, p, 10.0)
    m, g, legs = vehicle.mass.wet_mass_kg, vehicle.mars.gravity_m_s2, vehicle.legs
    d = depths_m(vehicle, x, n)
    assert np.all(d > 0)
    assert d.mean() == pytest.approx(m * g * math.cos(alpha) / (4 * legs.stiffness_N_per_m),
                                     rel=EXPECTED["deflection_rel_tol"])
    normals = plant.outputs(x, np.zeros(layout.NU), p).foot_normal_N[0]
    assert normals == pytest.approx(legs.stiffness_N_per_m * d, rel=1e-6)  # no damping left
    # resting tilt: the slope, plus the lean of the unequal uphill/downhill deflections
    assert math.degrees(tilt_rad(x[layout.Q_LB])) == pytest.approx(
        math.degrees(resting_tilt_rad(vehicle, alpha)), abs=EXPECTED["tilt_abs_tol_deg"])
    assert np.linalg.norm(x[layout.W_B]) < 1e-6
    # below the friction angle it does not slide, but for the creep of the regularised law
    mu, t = legs.friction_coefficient, math.tan(alpha)
    assert alpha < math.atan(mu)
    creep = legs.friction_speed_m_s * t / math.sqrt(mu**2 - t**2)
    assert np.linalg.norm(x[layout.V_L]) == pytest.approx(creep, rel=EXPECTED["creep_rel_tol"],
                                                          abs=1e-12)


def test_slides_above_the_friction_angle(vehicle, plant):
    alpha, mu = math.radians(EXPECTED["slope_deg"]), EXPECTED["slide_mu"]
    assert alpha > math.atan(mu)
    x0, _ = placed_on_slope(vehicle, alpha)
    p = slope_p(alpha, mu / vehicle.legs.friction_coefficient)
    x1, _ = fly(plant, x0, p, 1.0)
    x2, _ = fly(plant, x1, p, 1.0)
    accel = np.linalg.norm(x2[layout.V_L]) - np.linalg.norm(x1[layout.V_L])
    g = vehicle.mars.gravity_m_s2
    assert accel == pytest.approx(g * (math.sin(alpha) - mu * math.cos(alpha)),
                                  rel=EXPECTED["slide_rel_tol"])
    assert x2[0] < x1[0] < x0[0]  # downhill is -X_l


def test_coefficient_of_restitution_of_one_bounce(vehicle):
    """Four feet at once, no gravity (so that the bounce is the contact's alone): the lander
    leaves the ground at e times its arrival speed."""
    veh = dataclasses.replace(vehicle, mars=dataclasses.replace(vehicle.mars, gravity_m_s2=0.0))
    plant = Plant(veh)
    legs, m = veh.legs, veh.mass.wet_mass_kg
    zeta = 4 * legs.damping_N_s_per_m / (2 * math.sqrt(4 * legs.stiffness_N_per_m * m))
    x0 = initial_state(veh, r_L_m=(0, 0, 1.2 + 1e-3), v_L_m_s=(0, 0, -1.0))
    x, _ = fly(plant, x0, layout.with_ground(layout.NOMINAL_P), 1.0, dt=0.0005)
    e = math.exp(-2 * zeta * math.acos(zeta) / math.sqrt(1 - zeta**2))
    assert x[5] == pytest.approx(e, rel=EXPECTED["restitution_rel_tol"])
    assert x[5] > math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2)) * 1.2  # not the classic


def test_energy_conserved_on_undamped_frictionless_legs(vehicle):
    veh = dataclasses.replace(vehicle, legs=dataclasses.replace(vehicle.legs, damping_N_s_per_m=0))
    plant = Plant(veh)
    m, g, k = veh.mass.wet_mass_kg, veh.mars.gravity_m_s2, veh.legs.stiffness_N_per_m
    feet, inertia = np.asarray(veh.legs.foot_positions_B_m), veh.inertia_B_kg_m2

    def energy(x):
        r = np.array(dcm_from_quat(x[layout.Q_LB]))
        z = x[2] + feet @ r[2]
        v, w = x[layout.V_L], x[layout.W_B]
        return (0.5 * m * v @ v + 0.5 * np.sum(inertia * w * w) + m * g * x[2]
                + 0.5 * k * np.sum(np.maximum(0.0, -z) ** 2))

    p = slope_p(0.0, friction_scale=0.0)
    x0 = initial_state(veh, r_L_m=(0, 0, 1.5), v_L_m_s=(0.5, 0, -2.0),
                       q_LB=tilted_attitude(math.radians(5.0), 0.3), w_B_rad_s=(0.0, 0.05, 0.1))
    x, e = fly(plant, x0, p, 3.0, record=energy)
    assert plant.outputs(x0, np.zeros(layout.NU), p).foot_normal_N.max() == 0
    assert e.max() - e.min() < 1e-4 * 0.5 * m * (0.5**2 + 2.0**2)


def _tip_case(vehicle, plant, v_h):
    """Tilted towards +X_l, drifting there, lowest foot 1 cm above flat ground."""
    tilt = math.radians(EXPECTED["tip_tilt_deg"])
    q = tilted_attitude(tilt, 0.0)
    feet_l = np.asarray(vehicle.legs.foot_positions_B_m) @ np.array(dcm_from_quat(q)).T
    x0 = initial_state(vehicle, r_L_m=(0, 0, 0.01 - feet_l[:, 2].min()),
                       v_L_m_s=(v_h, 0, -EXPECTED["tip_vertical_m_s"]), q_LB=q)
    x, _ = fly(plant, x0, layout.with_ground(layout.NOMINAL_P), 8.0)
    return math.degrees(tilt_rad(x[layout.Q_LB])), float(np.linalg.norm(x[layout.V_L]))


def tip_speed_m_s(vehicle):
    """Closed form of the critical drift speed (plastic impact on the leading foot, no slip)."""
    m, g = vehicle.mass.wet_mass_kg, vehicle.mars.gravity_m_s2
    tilt = math.radians(EXPECTED["tip_tilt_deg"])
    h, r = -vehicle.legs.foot_positions_B_m[0][0], vehicle.legs.foot_positions_B_m[0][1]
    big_r = math.hypot(h, r)
    # CoM from the leading foot (foot 1, on the +X_l side), in the X_l-Z_l plane
    cx, cz = -(r * math.cos(tilt) - h * math.sin(tilt)), r * math.sin(tilt) + h * math.cos(tilt)
    i_foot = vehicle.mass.inertia_zz_kg_m2 + m * big_r**2
    w_needed = math.sqrt(2 * m * g * (big_r - cz) / i_foot)
    # angular momentum about the foot, forward positive: m (cz v_h - cx v_z), v_z < 0
    vz = -EXPECTED["tip_vertical_m_s"]
    return (w_needed * i_foot / m + cx * vz) / cz


def test_tip_over_with_enough_tilt_and_drift(vehicle, plant):
    v_c = tip_speed_m_s(vehicle)
    assert 1.0 < v_c < 3.0  # 1.94 m/s for 30 deg and 2 m/s down
    tilt, speed = _tip_case(vehicle, plant, 0.5 * v_c)
    assert tilt < 1.0 and speed < 0.01  # comes to rest upright
    tilt, _ = _tip_case(vehicle, plant, 1.5 * v_c)
    assert tilt > 90.0  # on its side or top


def test_landing_at_the_paper_limits_on_the_steepest_slope_comes_to_rest(vehicle, plant):
    """Paper, section 3: 2 m/s down, 1 m/s across, 7 deg of tilt, on a 15 deg slope (downhill)."""
    alpha = math.radians(EXPECTED["slope_deg"])
    p = slope_p(alpha)
    q = tilted_attitude(math.radians(7.0), math.pi)
    feet_l = np.asarray(vehicle.legs.foot_positions_B_m) @ np.array(dcm_from_quat(q)).T
    z0 = max(math.tan(alpha) * fx - fz for fx, fz in zip(feet_l[:, 0], feet_l[:, 2])) + 0.01
    x0 = initial_state(vehicle, r_L_m=(0, 0, z0), v_L_m_s=(-1.0, 0, -2.0), q_LB=q,
                       mass_kg=vehicle.mass.dry_mass_kg)
    x, _ = fly(plant, x0, p, 8.0)
    m = vehicle.mass.dry_mass_kg
    veh = dataclasses.replace(vehicle, mass=dataclasses.replace(vehicle.mass, wet_mass_kg=m,
                                                                propellant_mass_kg=1.0))
    assert math.degrees(tilt_rad(x[layout.Q_LB])) == pytest.approx(
        math.degrees(resting_tilt_rad(veh, alpha)), abs=0.05)
    assert np.linalg.norm(x[layout.W_B]) < 1e-4


def test_nominal_parameters_have_no_ground(vehicle, plant):
    """Flights that end at the first touch run on the nominal model: no ground, today's numbers."""
    x = initial_state(vehicle, r_L_m=(0, 0, 0.5), v_L_m_s=(0, 0, -2.0))
    assert plant.outputs(x, np.zeros(layout.NU), layout.NOMINAL_P).foot_normal_N.max() == 0
    normals = plant.outputs(x, np.zeros(layout.NU), layout.with_ground(layout.NOMINAL_P))
    assert normals.foot_normal_N.min() > 0
