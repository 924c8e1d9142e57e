"""Sensor truth models and the terrain plane: closed-form checks."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from nav_harness import dvdm_sample, f64, imu_sample

from marsbrake import tomlio
from marsbrake.dynamics import layout as L
from marsbrake.dynamics import load_vehicle
from marsbrake.dynamics.frames import Q_LB_UPRIGHT, rotate, tilted_attitude
from marsbrake.dynamics.plant import initial_state
from marsbrake.dynamics.sensors import (
    V_D_B,
    ImuParams,
    SensorParams,
    foot_heights,
    load_sensors,
    pack_dvdm,
    pack_feet,
    pack_imu,
)
from marsbrake.dynamics.terrain import Terrain

# expected values and their source (closed forms of the geometry)
EXPECTED = {
    # upright at height h over flat ground, beam cant c: range = h / cos(c)
    "range_upright_m": 500.0 / math.cos(math.radians(20.0)),
    # Doppler of a vertical descent at 40 m/s on a beam canted c: 40 cos(c) (closing positive)
    "doppler_vertical_m_s": 40.0 * math.cos(math.radians(20.0)),
    # a point 100 m out along the ascent of a 10 deg slope: the ground is 100 tan(10 deg) higher
    "slope_rise_m": 100.0 * math.tan(math.radians(10.0)),
    # tilt t towards azimuth 180 deg: beam 0 (azimuth +Y_b = X_l) meets flat ground at c + t
    "lock_tilt_ok_deg": 24.0,    # 20 + 24 = 44 deg < 45 deg: lock
    "lock_tilt_lost_deg": 26.0,  # 20 + 26 = 46 deg > 45 deg: no lock
    # foot 1 (-1.2 X_b + 1.5 Y_b) after tilt t about Y_l: height z - 1.2 cos t - 1.5 sin t
    "foot_tilt_deg": 10.0,
}

VEHICLE = load_vehicle()
PARAMS = load_sensors()
QUIET_DVDM = dataclasses.replace(
    PARAMS.dvdm, range_noise_m=0.0, range_noise_fraction=0.0, velocity_noise_m_s=0.0
)


def _state(r_L=(0.0, 0.0, 500.0), v_L=(0.0, 0.0, -40.0), q_LB=None):
    return initial_state(VEHICLE, r_L, v_L, Q_LB_UPRIGHT if q_LB is None else q_LB)


# ---- terrain ------------------------------------------------------------------------------
def test_terrain_flat_and_sloped():
    flat = Terrain()
    assert flat.height_m([3.0, -4.0, 12.5]) == 12.5
    np.testing.assert_allclose(flat.normal_L, [0, 0, 1])
    slope = Terrain(math.radians(10.0), math.radians(0.0))
    h = slope.height_m(np.array([[100.0, 0.0, 0.0], [0.0, 50.0, 7.0]]))
    np.testing.assert_allclose(h, [-EXPECTED["slope_rise_m"], 7.0], atol=1e-12)
    n = slope.normal_L
    assert abs(np.linalg.norm(n) - 1.0) < 1e-15
    # the normal is perpendicular to the ascent line (1, 0, tan 10 deg)
    assert abs(n @ [1.0, 0.0, math.tan(math.radians(10.0))]) < 1e-15


def test_terrain_ray_distance():
    slope = Terrain(math.radians(10.0), math.radians(90.0))
    assert slope.ray_distance_m([0.0, 0.0, 100.0], [0.0, 0.0, -1.0]) == pytest.approx(100.0)
    assert math.isinf(slope.ray_distance_m([0.0, 0.0, 100.0], [0.0, 0.0, 1.0]))
    # down a ray towards the ascent the ground comes closer: closed form by the sine rule
    d = np.array([0.0, math.sin(0.3), -math.cos(0.3)])
    t = slope.ray_distance_m([0.0, 0.0, 100.0], d)
    p = np.array([0.0, 0.0, 100.0]) + t * d
    assert abs(slope.height_m(p)) < 1e-9
    with pytest.raises(tomlio.ConfigError):
        Terrain(math.radians(70.0))


# ---- DVDM ---------------------------------------------------------------------------------
def _measure(params, beam, x, terrain, rng=None):
    """``(lock, range_m, velocity_m_s)`` of one beam (noise drawn from ``rng``, or none)."""
    return dvdm_sample(pack_dvdm(params), beam, x, terrain,
                       np.random.default_rng(0) if rng is None else rng)


def test_dvdm_upright_closed_form():
    rng = np.random.default_rng(0)
    for beam in range(3):
        lock, range_m, velocity_m_s = _measure(QUIET_DVDM, beam, _state(), Terrain(), rng)
        assert lock
        assert range_m == pytest.approx(EXPECTED["range_upright_m"], rel=1e-12)
        assert velocity_m_s == pytest.approx(EXPECTED["doppler_vertical_m_s"], rel=1e-12)


def test_dvdm_beam_geometry():
    d = PARAMS.dvdm.beam_directions_B
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-15)
    np.testing.assert_allclose(-d[:, 0], math.cos(math.radians(20.0)), atol=1e-15)
    # 120 deg apart around X_b
    for i in range(3):
        a, b = d[i, 1:], d[(i + 1) % 3, 1:]
        cos_ab = a @ b / (np.linalg.norm(a) * np.linalg.norm(b))
        assert cos_ab == pytest.approx(-0.5, abs=1e-12)
    # the packed parameters carry the same beams, row by row
    np.testing.assert_array_equal(pack_dvdm(PARAMS.dvdm)[V_D_B:V_D_B + 9].reshape(3, 3), d)


def test_dvdm_loss_of_lock():
    ok = tilted_attitude(math.radians(EXPECTED["lock_tilt_ok_deg"]), math.pi)
    lost = tilted_attitude(math.radians(EXPECTED["lock_tilt_lost_deg"]), math.pi)
    d_L = np.array(rotate(_state(q_LB=lost)[L.Q_LB], QUIET_DVDM.beam_directions_B[0]))
    assert math.degrees(math.acos(-d_L[2])) == pytest.approx(46.0, abs=1e-9)
    assert _measure(QUIET_DVDM, 0, _state(q_LB=ok), Terrain())[0]
    lock, range_m, velocity_m_s = _measure(QUIET_DVDM, 0, _state(q_LB=lost), Terrain())
    assert not lock and math.isnan(range_m) and math.isnan(velocity_m_s)
    # beams 1 and 2 sit at less than 45 deg in that attitude: still locked
    assert _measure(QUIET_DVDM, 1, _state(q_LB=lost), Terrain())[0]
    # out of range, and upside down (no ground along the beam): no lock, NaN data
    for x in (_state(r_L=(0, 0, 3000.0)), _state(q_LB=tilted_attitude(math.pi, 0.0))):
        lock, range_m, velocity_m_s = _measure(QUIET_DVDM, 1, x, Terrain())
        assert not lock and math.isnan(range_m) and math.isnan(velocity_m_s)
    # on a 10 deg slope the incidence is measured from the ground normal: beam 0 at 20 + 16 deg
    # from the vertical meets ground falling away along +X_l at 46 deg, rising along it at 26 deg
    q = tilted_attitude(math.radians(16.0), math.pi)
    assert not _measure(QUIET_DVDM, 0, _state(q_LB=q), Terrain(math.radians(10.0), math.pi))[0]
    assert _measure(QUIET_DVDM, 0, _state(q_LB=q), Terrain(math.radians(10.0), 0.0))[0]


def test_dvdm_noise_statistics():
    rng = np.random.default_rng(1)
    x = _state(r_L=(0.0, 0.0, 1000.0))
    s = [_measure(PARAMS.dvdm, 0, x, Terrain(), rng) for _ in range(4000)]
    assert all(lock for lock, _, _ in s)
    rng_err = np.array([v[1] for v in s]) - 1000.0 / math.cos(math.radians(20.0))
    vel_err = np.array([v[2] for v in s]) - EXPECTED["doppler_vertical_m_s"]
    sigma_r = 0.5 + 0.002 * 1000.0 / math.cos(math.radians(20.0))
    assert np.std(rng_err) == pytest.approx(sigma_r, rel=0.05)
    assert np.std(vel_err) == pytest.approx(0.05, rel=0.05)
    assert abs(np.mean(rng_err)) < 4 * sigma_r / math.sqrt(4000)


# ---- IMU ----------------------------------------------------------------------------------
def _imu_params(**changes):
    base = ImuParams(
        gyro_bias_B_rad_s=(0.0, 0.0, 0.0), gyro_noise_density_rad_s=0.0, gyro_scale_factor=0.0,
        gyro_rate_limit_rad_s=math.radians(1000.0),
    )
    return dataclasses.replace(base, **changes)


def test_imu_bias_and_scale_factor():
    p = _imu_params(gyro_bias_B_rad_s=(1e-3, -2e-3, 0.0), gyro_scale_factor=1e-3,
                    accel_bias_B_m_s2=(0.01, 0.0, -0.02), accel_scale_factor=2e-3)
    dt = 0.01
    # the exact closed forms below are the unclipped outputs: no axis saturated
    dtheta, dv = imu_sample(pack_imu(p), [0.001, 0.0, -0.002], [0.05, 0.0, 0.0], dt,
                            np.random.default_rng(0))
    np.testing.assert_allclose(dtheta, [(0.1 * 1.001 + 1e-3) * dt, -2e-3 * dt,
                                        -0.2 * 1.001 * dt], rtol=1e-12)
    np.testing.assert_allclose(dv, [(5.0 * 1.002 + 0.01) * dt, 0.0, -0.02 * dt], rtol=1e-12)
    # per-axis scale factors (a dispersed IMU) replace the common one
    dtheta, dv = imu_sample(pack_imu(p, gyro_scale_B=(1.0, 1.0, 1.01),
                                     accel_scale_B=(0.99, 1.0, 1.0)),
                            [0.001, 0.0, -0.002], [0.05, 0.0, 0.0], dt)
    np.testing.assert_allclose(dtheta, [(0.1 + 1e-3) * dt, -2e-3 * dt, -0.2 * 1.01 * dt],
                               rtol=1e-12)
    np.testing.assert_allclose(dv, [(5.0 * 0.99 + 0.01) * dt, 0.0, -0.02 * dt], rtol=1e-12)


def _saturated(dtheta, rate_lim, dt):
    """Axes whose output reads the gyro range (clipped)."""
    return np.abs(dtheta) == rate_lim * dt


def test_imu_rate_saturation_clamps():
    ip = pack_imu(_imu_params(gyro_rate_limit_rad_s=1.0))
    dt = 0.01
    dtheta, _ = imu_sample(ip, [0.02, -0.03, 0.005], [0.0, 0.0, 0.0], dt)
    np.testing.assert_allclose(dtheta, [0.01, -0.01, 0.005], rtol=1e-12)
    assert list(_saturated(dtheta, 1.0, dt)) == [True, True, False]
    # the fault hook: a low limit for this step only (Schiaparelli 2016)
    dtheta, _ = imu_sample(ip, [0.002, 0.0, 0.0], [0.0, 0.0, 0.0], dt, rate_lim=0.05)
    np.testing.assert_allclose(dtheta, [0.0005, 0.0, 0.0], rtol=1e-12)
    assert _saturated(dtheta, 0.05, dt)[0]
    # the next step at the nominal range reads the true rate again
    dtheta, _ = imu_sample(ip, [0.002, 0.0, 0.0], [0.0, 0.0, 0.0], dt)
    np.testing.assert_allclose(dtheta, [0.002, 0.0, 0.0], rtol=1e-12)
    assert not _saturated(dtheta, 1.0, dt).any()


def test_imu_noise_density():
    p = PARAMS.imu
    ip, rng = pack_imu(p), np.random.default_rng(2)
    dt = 0.01
    out = np.array([imu_sample(ip, np.zeros(3), np.zeros(3), dt, rng)[0] for _ in range(4000)])
    # angle random walk: per-step angle sigma = N sqrt(dt)
    sigma = p.gyro_noise_density_rad_s * math.sqrt(dt)
    assert np.std(out[:, 0]) == pytest.approx(sigma, rel=0.05)
    np.testing.assert_allclose(out.mean(0), np.array(p.gyro_bias_B_rad_s) * dt,
                               atol=4 * sigma / math.sqrt(4000))


# ---- touch sensors ------------------------------------------------------------------------
def _feet(x, terrain):
    """(4,) foot heights and the lowest."""
    out = np.full(4, np.nan)
    gx, gy = terrain.gradient_L
    low = foot_heights(f64(x), pack_feet(PARAMS.touch), gx, gy, out)
    return out, low


def _touch_state(x, terrain):
    """(4, 2) readings: support i, sensor j (duplicated), True on contact."""
    touch = _feet(x, terrain)[0] <= PARAMS.touch.trigger_height_m
    return np.repeat(touch[:, None], PARAMS.touch.sensors_per_support, axis=1)


def test_touch_sensors_closed_form():
    flat = Terrain()
    on_ground = _state(r_L=(0.0, 0.0, 1.2))
    assert _touch_state(on_ground, flat).shape == (4, 2)
    assert _touch_state(on_ground, flat).all()
    assert not _touch_state(_state(r_L=(0.0, 0.0, 1.3)), flat).any()
    t = math.radians(EXPECTED["foot_tilt_deg"])
    x = _state(r_L=(0.0, 0.0, 5.0), q_LB=tilted_attitude(t, 0.0))
    expected = 5.0 - 1.2 * math.cos(t) - 1.5 * math.sin(t)
    heights, low = _feet(x, flat)
    assert low == pytest.approx(expected, abs=1e-12)
    assert heights.min() == low and heights[0] == low
    x[L.R_L.start + 2] = 1.2 * math.cos(t) + 1.5 * math.sin(t)
    s = _touch_state(x, flat)
    assert s[0].all() and not s[1:].any()


def test_load_sensors_defaults_and_rejects_unknown_key(tmp_path):
    p = load_sensors()
    assert p.dvdm.poll_period_s == 0.1
    assert p.imu.gyro_rate_limit_rad_s == pytest.approx(math.radians(1000.0))
    text = tomlio.dumps(p)
    again = tomlio.from_dict(SensorParams, __import__("tomllib").loads(text))
    assert again == p
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("[dvdm]", "[dvdm]\nbeam_count = 3"))
    with pytest.raises(tomlio.ConfigError, match="dvdm.beam_count"):
        load_sensors(bad)
