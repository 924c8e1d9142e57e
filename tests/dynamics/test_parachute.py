"""The parachute phase as dynamics: canopy on a riser, against closed forms and conservation."""

import dataclasses
import math

import numpy as np
import pytest

from marsbrake.dynamics import Plant, initial_state, layout, load_vehicle, tilt_rad, tilted_attitude
from marsbrake.dynamics.frames import dcm_from_quat

# Expected values and where they come from.
EXPECTED = {
    # Double pendulum (massless riser of stretched length l from a fixed pivot to the attachment
    # A, rigid body with its CoM at d below A and inertia I about its CoM), small oscillations:
    # det(K - w^2 M) = 0 with M = [[m l^2, m l d], [m l d, m d^2 + I]], K = diag(m g l, m g d)
    # (Lagrange's equations linearised about the hanging equilibrium; e.g. Goldstein, Classical
    # Mechanics, ch. 6). A canopy of 1e7 kg descending steadily is a pivot moving at constant
    # velocity, i.e. an inertial fixed pivot.
    "pendulum_period_rel_tol": 5e-4,
    "pivot_mass_kg": 1.0e7,
    # steady descent of lander + canopy (total mass M) under k |v| v: v = sqrt(M g / k), and the
    # riser carries the lander's weight m g
    "descent_speed_m_s": 35.0,
    "descent_rel_tol": 1e-5,
    # no drag, no damping: total energy (kinetic, gravity, riser spring) conserved
    "energy_rel_tol": 1e-7,
    # docs/design.md / paper Part 2: about 7 deg/s of body rates at separation; the swing they
    # give should be a few degrees (reference lander, 40 m/s descent)
    "separation_rate_deg_s": 7.0,
    "swing_tilt_deg": (1.0, 5.0),
}


@pytest.fixture(scope="module")
def vehicle():
    return load_vehicle()


def fly(plant, x, u, p, t_s, dt, record=None):
    x = np.atleast_2d(x).copy()
    out = []
    for _ in range(int(round(t_s / dt))):
        x = plant.step(x, u, p, dt)
        if record is not None:
            out.append(record(x[0]))
    return x[0], np.array(out)


def attached():
    u = np.zeros(layout.NU)
    u[layout.RISER_ATTACHED] = 1.0
    return u


def descent_p(vehicle, speed_m_s, lander_mass_kg):
    """No ground; canopy drag for a steady descent at ``speed_m_s``: k = M g / v^2."""
    p = layout.NOMINAL_P.copy()
    total = vehicle.parachute.canopy_mass_kg + lander_mass_kg
    p[layout.PARACHUTE_DRAG_KG_PER_M] = total * vehicle.mars.gravity_m_s2 / speed_m_s**2
    return p


def pendulum_modes(vehicle):
    """Closed-form angular frequencies and mode shapes (riser angle, body angle)."""
    m, g = vehicle.mass.wet_mass_kg, vehicle.mars.gravity_m_s2
    ch = vehicle.parachute
    d, inertia = ch.attachment_B_m[0], vehicle.mass.inertia_zz_kg_m2
    length = ch.riser_length_m + m * g / ch.riser_stiffness_N_per_m  # stretched by the weight
    mm = np.array([[m * length**2, m * length * d], [m * length * d, m * d * d + inertia]])
    kk = np.diag([m * g * length, m * g * d])
    w2, shapes = np.linalg.eig(np.linalg.solve(mm, kk))
    return np.sqrt(w2), shapes, length, d


def signed_swing_rad(x):
    """[rad] angle of X_b from Z_l in the X_l-Z_l plane, positive towards -X_l."""
    xb = np.array(dcm_from_quat(x[layout.Q_LB]))[:, 0]
    return math.atan2(-xb[0], xb[2])


@pytest.mark.parametrize("mode", [0, 1])
def test_small_swing_period_matches_double_pendulum(vehicle, mode):
    veh = dataclasses.replace(vehicle, parachute=dataclasses.replace(
        vehicle.parachute, canopy_mass_kg=EXPECTED["pivot_mass_kg"], riser_damping_N_s_per_m=0.0))
    plant = Plant(veh)
    omega, shapes, length, d = pendulum_modes(veh)
    th1, th2 = shapes[:, mode] / np.abs(shapes[:, mode]).max() * math.radians(0.5)
    speed = 40.0
    pivot = np.array([0.0, 0.0, 3000.0])
    a = pivot + length * np.array([math.sin(th1), 0.0, -math.cos(th1)])
    cm = a + d * np.array([math.sin(th2), 0.0, -math.cos(th2)])
    x = initial_state(veh, r_L_m=cm, v_L_m_s=(0, 0, -speed), q_LB=tilted_attitude(th2, math.pi))
    x[layout.R_CANOPY_L], x[layout.V_CANOPY_L] = pivot, (0.0, 0.0, -speed)
    period = 2 * math.pi / omega[mode]
    dt = 0.005
    p = descent_p(veh, speed, veh.mass.wet_mass_kg)
    _, angle = fly(plant, x, attached(), p, 4 * period, dt, signed_swing_rad)
    t = dt * np.arange(1, len(angle) + 1)
    i = np.where(np.diff(np.sign(angle)) != 0)[0]
    crossings = t[i] - angle[i] * dt / (angle[i + 1] - angle[i])
    assert len(crossings) >= 6
    measured = 2 * np.mean(np.diff(crossings))
    assert measured == pytest.approx(period, rel=EXPECTED["pendulum_period_rel_tol"])
    assert np.abs(angle).max() == pytest.approx(abs(th2), rel=0.02)  # a pure mode: no beating


def test_closed_form_periods_bracket_the_simple_pendulum(vehicle):
    """Independent limits: the slow mode is close to a simple pendulum of length l + d, the fast
    one is the body swinging about A, stiffened by the riser's coupling."""
    omega, _, length, d = pendulum_modes(vehicle)
    g = vehicle.mars.gravity_m_s2
    slow, fast = sorted(omega)
    assert slow == pytest.approx(math.sqrt(g / (length + d)), rel=0.02)
    m, inertia = vehicle.mass.wet_mass_kg, vehicle.mass.inertia_zz_kg_m2
    assert fast > math.sqrt(m * g * d / (inertia + m * d * d))


def test_steady_descent_speed(vehicle):
    plant = Plant(vehicle)
    v_ss = EXPECTED["descent_speed_m_s"]
    m = vehicle.mass.wet_mass_kg
    p = descent_p(vehicle, v_ss, m)
    x = initial_state(vehicle, r_L_m=(0, 0, 4000.0), v_L_m_s=(0, 0, -60.0))
    x, _ = fly(plant, x, attached(), p, 80.0, 0.005)
    tol = EXPECTED["descent_rel_tol"]
    assert -x[5] == pytest.approx(v_ss, rel=tol)
    assert -x[layout.V_CANOPY_L][2] == pytest.approx(v_ss, rel=tol)
    tension = plant.outputs(x, attached(), p).riser_tension_N[0]
    assert tension == pytest.approx(m * vehicle.mars.gravity_m_s2, rel=tol)
    # the accelerometer feels the riser: 1 g of Mars along +X_b in the steady descent
    f_b = plant.outputs(x, attached(), p).f_B[0]
    assert f_b[0] == pytest.approx(vehicle.mars.gravity_m_s2, rel=tol)


def test_wind_drifts_the_pair_at_the_wind_speed(vehicle):
    plant = Plant(vehicle)
    p = descent_p(vehicle, 40.0, vehicle.mass.wet_mass_kg)
    p[layout.WIND_L] = (3.0, -1.0, 0.0)
    x = initial_state(vehicle, r_L_m=(0, 0, 4000.0), v_L_m_s=(0, 0, -40.0))
    x, _ = fly(plant, x, attached(), p, 80.0, 0.005)
    assert x[layout.V_L][:2] == pytest.approx([3.0, -1.0], abs=0.02)
    assert x[layout.V_CANOPY_L][:2] == pytest.approx([3.0, -1.0], abs=0.02)


def test_energy_conserved_without_drag_and_damping(vehicle):
    """The pair orbits its common centre in free fall (riser taut throughout), the lander
    spinning; kinetic + gravity + spring energy stays constant. With the riser's damping it
    does not: the test can fail."""
    def run(damping):
        veh = dataclasses.replace(vehicle, parachute=dataclasses.replace(
            vehicle.parachute, riser_damping_N_s_per_m=damping))
        plant = Plant(veh)
        ch, m, g = veh.parachute, veh.mass.wet_mass_kg, veh.mars.gravity_m_s2
        inertia = veh.inertia_B_kg_m2

        def energy(x):
            r = np.array(dcm_from_quat(x[layout.Q_LB]))
            s = np.linalg.norm(x[layout.R_CANOPY_L] - x[layout.R_L] - r @ ch.attachment_B_m)
            v, vc, w = x[layout.V_L], x[layout.V_CANOPY_L], x[layout.W_B]
            return (0.5 * m * v @ v + 0.5 * ch.canopy_mass_kg * vc @ vc
                    + 0.5 * np.sum(inertia * w * w) + g * (m * x[2] + ch.canopy_mass_kg * x[20])
                    + 0.5 * ch.riser_stiffness_N_per_m * max(0.0, s - ch.riser_length_m) ** 2)

        x = initial_state(veh, r_L_m=(0, 0, 3000.0), v_L_m_s=(0, 0, -40.0),
                          w_B_rad_s=(0.05, 0.1, -0.12))
        x[layout.V_CANOPY_L] += (10.0, 0.0, 0.05)  # orbit, and a bounce of the riser
        x[20] -= m * g / ch.riser_stiffness_N_per_m - 0.002  # 2 mm of stretch
        _, e = fly(plant, x, attached(), layout.NOMINAL_P, 20.0, 0.002, energy)
        orbit = 0.5 * ch.canopy_mass_kg * 10.0**2
        return (e - energy(x)) / orbit

    drift = run(0.0)
    assert np.abs(drift).max() < EXPECTED["energy_rel_tol"]
    assert run(vehicle.parachute.riser_damping_N_s_per_m)[-1] < -1e-5  # the bounce's 0.06 J


def test_separation_rates_give_a_swing_of_a_few_degrees(vehicle):
    """7 deg/s of body rate under the reference canopy: the lander swings a few degrees, and the
    canopy's drag damps the swing."""
    plant = Plant(vehicle)
    p = descent_p(vehicle, 40.0, vehicle.mass.wet_mass_kg)
    rate = math.radians(EXPECTED["separation_rate_deg_s"])
    x = initial_state(vehicle, r_L_m=(0, 0, 3000.0), v_L_m_s=(0, 0, -40.0),
                      w_B_rad_s=(0.0, 0.0, rate))
    _, rec = fly(plant, x, attached(), p, 30.0, 0.005,
                 lambda x: (tilt_rad(x[layout.Q_LB]), np.linalg.norm(x[layout.W_B])))
    lo, hi = EXPECTED["swing_tilt_deg"]
    first = math.degrees(rec[:1000, 0].max())
    assert lo < first < hi
    assert rec[-1000:, 1].max() < 0.75 * rate  # damped, not a numerical growth


def test_detached_canopy_flies_on_its_own(vehicle):
    """After separation the canopy is a free point mass with drag: it settles at sqrt(m_c g / k)
    while the lander falls away."""
    plant = Plant(vehicle)
    p = descent_p(vehicle, 40.0, vehicle.mass.wet_mass_kg)
    x = initial_state(vehicle, r_L_m=(0, 0, 3000.0), v_L_m_s=(0, 0, -40.0))
    x, _ = fly(plant, x, np.zeros(layout.NU), p, 20.0, 0.005)
    k, m_c = p[layout.PARACHUTE_DRAG_KG_PER_M], vehicle.parachute.canopy_mass_kg
    assert -x[layout.V_CANOPY_L][2] == pytest.approx(
        math.sqrt(m_c * vehicle.mars.gravity_m_s2 / k), rel=1e-6)
    assert x[5] == pytest.approx(-40.0 - vehicle.mars.gravity_m_s2 * 20.0, rel=1e-12)
