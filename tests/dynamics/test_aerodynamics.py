"""The lander's aerodynamics, atmosphere and mean wind against their closed forms.

docs/design.md, "The world": the drag ``D = 1/2 rho |v_rel| v_rel Cd A`` through the centre of
pressure, ``rho(z) = rho_0 exp(-z / H)``, the logarithmic surface-layer wind
``w(h) = w_ref ln(h / z0) / ln(h_top / z0)``. The numba plant equals the CasADi model with every
term on in ``tests/dynamics/test_plant.py``.
"""

import math

import numpy as np
import pytest

from marsbrake.dynamics import initial_state, layout

EXPECTED = {
    # reference lander (dynamics/data/reference_lander.toml [aerodynamics], [mars])
    "drag_area_m2": 4.91 * 1.0,
    "centre_of_pressure_x_m": 0.2,
    "surface_density_kg_m3": 0.020,   # NASA NSSDCA Mars Fact Sheet
    "scale_height_m": 11100.0,        # the same
    "g_m_s2": 3.711,
    # terminal velocity under drag and gravity alone, v_t = sqrt(2 m g / (rho Cd A)), and the
    # fall from u0 below it: u(t) = v_t tanh(g t / v_t + artanh(u0 / v_t)); from above it
    # u(t) = v_t coth(g t / v_t + arcoth(u0 / v_t)) (e.g. Halliday & Resnick, quadratic drag)
    "terminal_rel_tol": 1e-9,
    "long_fall_time_constants": 12.0,  # tanh(12) = 1 - 7.6e-11: v_t reached
    # the issue's figure: "At 65 m/s its drag is of the order of 200 N, about 4 % of its weight"
    "drag_at_65_m_s_N": (150.0, 260.0),
    "closed_form_rel_tol": 1e-12,
}


def aero_p(**values):
    """Nominal parameters with the aerodynamics on and the given entries."""
    p = layout.NOMINAL_P.copy()
    p[layout.AERO_ON] = 1.0
    for name, value in values.items():
        p[getattr(layout, name)] = value
    return p


def drag_L(plant, vehicle, x, p):
    """[N] the aerodynamic force in L: m (a_L + g) with the engine off, riser detached."""
    xdot = plant.outputs(x, np.zeros(layout.NU), p).xdot[0]
    return x[layout.MASS] * (xdot[layout.V_L] + np.array([0.0, 0.0, vehicle.mars.gravity_m_s2]))


def test_vehicle_file_values(vehicle):
    assert vehicle.aerodynamics.drag_area_m2 == pytest.approx(EXPECTED["drag_area_m2"])
    assert vehicle.aerodynamics.centre_of_pressure_x_m == EXPECTED["centre_of_pressure_x_m"]
    assert vehicle.mars.surface_density_kg_m3 == EXPECTED["surface_density_kg_m3"]
    assert vehicle.mars.density_scale_height_m == EXPECTED["scale_height_m"]


@pytest.mark.parametrize("v_L", [(0.0, 0.0, -65.0), (12.0, -5.0, -40.0), (25.0, 0.0, 0.0)])
@pytest.mark.parametrize("height_m", [0.0, 800.0, 1500.0])
def test_drag_is_half_rho_v_squared_cd_a(vehicle, plant, v_L, height_m):
    x = initial_state(vehicle, r_L_m=(3.0, -2.0, height_m), v_L_m_s=v_L)
    f = drag_L(plant, vehicle, x, aero_p())
    rho = EXPECTED["surface_density_kg_m3"] * math.exp(-height_m / EXPECTED["scale_height_m"])
    v = np.asarray(v_L)
    expected = -0.5 * rho * np.linalg.norm(v) * v * EXPECTED["drag_area_m2"]
    assert np.allclose(f, expected, rtol=EXPECTED["closed_form_rel_tol"], atol=1e-12)


def test_drag_of_the_issue_at_65_m_s(vehicle, plant):
    x = initial_state(vehicle, r_L_m=(0.0, 0.0, 0.0), v_L_m_s=(0.0, 0.0, -65.0))
    lo, hi = EXPECTED["drag_at_65_m_s_N"]
    assert lo < drag_L(plant, vehicle, x, aero_p())[2] < hi


def test_off_is_exactly_vacuum(vehicle, plant):
    x = initial_state(vehicle, r_L_m=(0.0, 0.0, 500.0), v_L_m_s=(10.0, 3.0, -60.0))
    p_off = aero_p(AERO_ON=0.0, LANDER_WIND_L=(8.0, 2.0))
    a = plant.outputs(x, np.zeros(layout.NU), p_off)
    b = plant.outputs(x, np.zeros(layout.NU), layout.NOMINAL_P)
    assert np.array_equal(a.xdot, b.xdot) and np.array_equal(a.f_B, b.f_B)


@pytest.mark.parametrize("height_m", [0.0, 2000.0, 11100.0])
def test_density_profile_is_the_exponential(vehicle, plant, height_m):
    """rho(z) = rho_0 k_rho exp(-z / (H k_H)), with a case's factors k_rho = 1.1, k_H = 0.9."""
    v = 50.0
    x = initial_state(vehicle, r_L_m=(0.0, 0.0, height_m), v_L_m_s=(0.0, 0.0, -v))
    f = drag_L(plant, vehicle, x, aero_p(DENSITY_SCALE=1.1, SCALE_HEIGHT_SCALE=0.9))
    rho = f[2] / (0.5 * v * v * EXPECTED["drag_area_m2"])
    expected = (EXPECTED["surface_density_kg_m3"] * 1.1
                * math.exp(-height_m / (EXPECTED["scale_height_m"] * 0.9)))
    assert rho == pytest.approx(expected, rel=EXPECTED["closed_form_rel_tol"])


def log_wind(w_ref, h, top, z0):
    return np.asarray(w_ref) * math.log(min(max(h, z0), top) / z0) / math.log(top / z0)


@pytest.mark.parametrize("h_m", [0.005, 2.0, 10.0, 150.0, 1000.0])
def test_wind_profile_at_heights(vehicle, plant, h_m):
    """A lander at rest in the wind: the drag is 1/2 rho |w| w Cd A along the wind w(h) of the
    log law; zero below z0, the reference wind at and above the layer's top (300 m)."""
    w_ref, top, z0 = (9.0, -4.0), 300.0, 0.01
    p = aero_p(LANDER_WIND_L=w_ref, WIND_LAYER_M=top, ROUGHNESS_M=z0)
    x = initial_state(vehicle, r_L_m=(0.0, 0.0, h_m), v_L_m_s=(0.0, 0.0, 0.0))
    f = drag_L(plant, vehicle, x, p)
    w = np.append(log_wind(w_ref, h_m, top, z0), 0.0)
    rho = EXPECTED["surface_density_kg_m3"] * math.exp(-h_m / EXPECTED["scale_height_m"])
    expected = 0.5 * rho * np.linalg.norm(w) * w * EXPECTED["drag_area_m2"]
    assert np.allclose(f, expected, rtol=EXPECTED["closed_form_rel_tol"], atol=1e-12)
    if 0.01 < h_m < 300.0:  # the shear: less wind than aloft
        assert 0.0 < np.linalg.norm(w) < np.linalg.norm(w_ref)


def test_wind_height_is_above_the_sloped_ground(vehicle, plant):
    """On ground z = 0.1 x the wind at (100, 0, 20) is that of 10 m above flat ground."""
    p = aero_p(LANDER_WIND_L=(6.0, 0.0), GROUND_GRADIENT=(0.1, 0.0))
    flat = aero_p(LANDER_WIND_L=(6.0, 0.0))
    x = initial_state(vehicle, r_L_m=(100.0, 0.0, 20.0), v_L_m_s=(0.0, 0.0, 0.0))
    w = log_wind((6.0, 0.0), 10.0, 300.0, 0.01)
    f = drag_L(plant, vehicle, x, p)
    assert f[0] == pytest.approx(0.5 * EXPECTED["surface_density_kg_m3"]
                                 * math.exp(-20.0 / EXPECTED["scale_height_m"])
                                 * w[0] ** 2 * EXPECTED["drag_area_m2"], rel=1e-12)
    assert not np.allclose(f, drag_L(plant, vehicle, x, flat))


def test_cross_flow_moment_is_the_centre_of_pressure_arm(vehicle, plant):
    """Upright, a horizontal relative flow: the drag D at 0.2 m above the centre of mass gives
    a moment 0.2 D about the horizontal body axis across the flow."""
    x = initial_state(vehicle, r_L_m=(0.0, 0.0, 700.0), v_L_m_s=(20.0, 0.0, 0.0))
    p = aero_p()
    out = plant.outputs(x, np.zeros(layout.NU), p)
    d = np.linalg.norm(drag_L(plant, vehicle, x, p))
    moment = out.xdot[0, layout.W_B] * vehicle.inertia_B_kg_m2
    assert np.linalg.norm(moment) == pytest.approx(EXPECTED["centre_of_pressure_x_m"] * d,
                                                   rel=1e-12)
    assert moment[0] == pytest.approx(0.0, abs=1e-12)  # no roll: the arm is X_b


def fall(plant, vehicle, u0, t_s, dt_max=0.05):
    """Fall engine off from downward speed u0 in air of constant density (H -> infinity)."""
    x = np.atleast_2d(initial_state(vehicle, r_L_m=(0.0, 0.0, 1000.0), v_L_m_s=(0.0, 0.0, -u0)))
    p = aero_p(SCALE_HEIGHT_SCALE=1e12)  # H = 1.1e16 m: rho constant to 3e-11 over the fall
    u = np.zeros(layout.NU)
    n = math.ceil(t_s / dt_max)
    dt = t_s / n
    for _ in range(n):
        x = plant.step(x, u, p, dt)
    return -x[0, layout.V_L][2]


def test_terminal_velocity_is_reached(vehicle, plant):
    m, g = vehicle.mass.wet_mass_kg, EXPECTED["g_m_s2"]
    v_t = math.sqrt(2 * m * g / (EXPECTED["surface_density_kg_m3"] * EXPECTED["drag_area_m2"]))
    tau = v_t / g
    t = EXPECTED["long_fall_time_constants"] * tau
    tol = EXPECTED["terminal_rel_tol"]
    assert fall(plant, vehicle, 0.0, t) == pytest.approx(v_t, rel=tol)
    assert fall(plant, vehicle, 1.5 * v_t, t) == pytest.approx(v_t, rel=tol)
    # and the way there: the closed forms at one time constant, from below and from above
    u_below = v_t * math.tanh(1.0 + math.atanh(0.2))
    assert fall(plant, vehicle, 0.2 * v_t, tau) == pytest.approx(u_below, rel=tol)
    u_above = v_t / math.tanh(1.0 + 0.5 * math.log((1.5 + 1) / (1.5 - 1)))
    assert fall(plant, vehicle, 1.5 * v_t, tau) == pytest.approx(u_above, rel=tol)
