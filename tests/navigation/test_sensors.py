"""Sensor truth models and the terrain plane: closed-form checks."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from marsbrake import tomlio
from marsbrake.dynamics import layout as L
from marsbrake.dynamics import load_vehicle
from marsbrake.dynamics.frames import Q_LB_UPRIGHT, tilted_attitude
from marsbrake.dynamics.plant import initial_state
from marsbrake.dynamics.sensors import (
    Dvdm,
    DvdmSample,
    Imu,
    ImuParams,
    SensorParams,
    TouchSensors,
    load_sensors,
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
def test_dvdm_upright_closed_form():
    dvdm = Dvdm(QUIET_DVDM, np.random.default_rng(0))
    for beam in range(3):
        s = dvdm.measure(beam, _state(), Terrain())
        assert s.valid and s.beam == beam
        assert s.range_m == pytest.approx(EXPECTED["range_upright_m"], rel=1e-12)
        assert s.velocity_m_s == pytest.approx(EXPECTED["doppler_vertical_m_s"], rel=1e-12)


def test_dvdm_beam_geometry():
    d = PARAMS.dvdm.beam_directions_B
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-15)
    np.testing.assert_allclose(-d[:, 0], math.cos(math.radians(20.0)), atol=1e-15)
    # 120 deg apart around X_b
    for i in range(3):
        a, b = d[i, 1:], d[(i + 1) % 3, 1:]
        cos_ab = a @ b / (np.linalg.norm(a) * np.linalg.norm(b))
        assert cos_ab == pytest.approx(-0.5, abs=1e-12)


def test_dvdm_loss_of_lock():
    dvdm = Dvdm(QUIET_DVDM, np.random.default_rng(0))
    ok = tilted_attitude(math.radians(EXPECTED["lock_tilt_ok_deg"]), math.pi)
    lost = tilted_attitude(math.radians(EXPECTED["lock_tilt_lost_deg"]), math.pi)
    d_L = dvdm.beam_L(0, _state(q_LB=lost))
    assert math.degrees(math.acos(-d_L[2])) == pytest.approx(46.0, abs=1e-9)
    assert dvdm.measure(0, _state(q_LB=ok), Terrain()).valid
    s = dvdm.measure(0, _state(q_LB=lost), Terrain())
    assert not s.valid and math.isnan(s.range_m) and math.isnan(s.velocity_m_s)
    # beams 1 and 2 sit at less than 45 deg in that attitude: still locked
    assert dvdm.measure(1, _state(q_LB=lost), Terrain()).valid
    # out of range, and upside down (no ground along the beam)
    assert not dvdm.measure(1, _state(r_L=(0, 0, 3000.0)), Terrain()).valid
    assert not dvdm.measure(1, _state(q_LB=tilted_attitude(math.pi, 0.0)), Terrain()).valid
    # on a 10 deg slope the incidence is measured from the ground normal: beam 0 at 20 + 16 deg
    # from the vertical meets ground falling away along +X_l at 46 deg, rising along it at 26 deg
    q = tilted_attitude(math.radians(16.0), math.pi)
    assert not dvdm.measure(0, _state(q_LB=q), Terrain(math.radians(10.0), math.pi)).valid
    assert dvdm.measure(0, _state(q_LB=q), Terrain(math.radians(10.0), 0.0)).valid
    s = DvdmSample.invalid(2)
    assert s.beam == 2 and not s.valid and math.isnan(s.range_m)


def test_dvdm_noise_statistics():
    dvdm = Dvdm(PARAMS.dvdm, np.random.default_rng(1))
    x = _state(r_L=(0.0, 0.0, 1000.0))
    s = [dvdm.measure(0, x, Terrain()) for _ in range(4000)]
    rng_err = np.array([v.range_m for v in s]) - 1000.0 / math.cos(math.radians(20.0))
    vel_err = np.array([v.velocity_m_s for v in s]) - EXPECTED["doppler_vertical_m_s"]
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
    imu = Imu(p, np.random.default_rng(0))
    dt = 0.01
    s = imu.measure([0.001, 0.0, -0.002], [0.05, 0.0, 0.0], dt)
    np.testing.assert_allclose(s.dtheta_B, [(0.1 * 1.001 + 1e-3) * dt, -2e-3 * dt,
                                            -0.2 * 1.001 * dt], rtol=1e-12)
    np.testing.assert_allclose(s.dv_B, [(5.0 * 1.002 + 0.01) * dt, 0.0, -0.02 * dt], rtol=1e-12)
    assert not s.saturated


def test_imu_rate_saturation_clamps():
    imu = Imu(_imu_params(gyro_rate_limit_rad_s=1.0), np.random.default_rng(0))
    dt = 0.01
    s = imu.measure([0.02, -0.03, 0.005], [0.0, 0.0, 0.0], dt)
    np.testing.assert_allclose(s.dtheta_B, [0.01, -0.01, 0.005], rtol=1e-12)
    assert s.saturated
    # the fault hook: a low limit for this step only (Schiaparelli 2016)
    s = imu.measure([0.002, 0.0, 0.0], [0.0, 0.0, 0.0], dt, rate_limit_rad_s=0.05)
    np.testing.assert_allclose(s.dtheta_B, [0.0005, 0.0, 0.0], rtol=1e-12)
    assert s.saturated
    assert not imu.measure([0.002, 0.0, 0.0], [0.0, 0.0, 0.0], dt).saturated


def test_imu_noise_density():
    p = PARAMS.imu
    imu = Imu(p, np.random.default_rng(2))
    dt = 0.01
    out = np.array([imu.measure(np.zeros(3), np.zeros(3), dt).dtheta_B for _ in range(4000)])
    # angle random walk: per-step angle sigma = N sqrt(dt)
    sigma = p.gyro_noise_density_rad_s * math.sqrt(dt)
    assert np.std(out[:, 0]) == pytest.approx(sigma, rel=0.05)
    np.testing.assert_allclose(out.mean(0), np.array(p.gyro_bias_B_rad_s) * dt,
                               atol=4 * sigma / math.sqrt(4000))


# ---- touch sensors ------------------------------------------------------------------------
def test_touch_sensors_closed_form():
    touch = TouchSensors(PARAMS.touch)
    flat = Terrain()
    on_ground = _state(r_L=(0.0, 0.0, 1.2))
    assert touch.state(on_ground, flat).shape == (4, 2)
    assert touch.state(on_ground, flat).all()
    assert not touch.state(_state(r_L=(0.0, 0.0, 1.3)), flat).any()
    t = math.radians(EXPECTED["foot_tilt_deg"])
    x = _state(r_L=(0.0, 0.0, 5.0), q_LB=tilted_attitude(t, 0.0))
    expected = 5.0 - 1.2 * math.cos(t) - 1.5 * math.sin(t)
    assert touch.lowest_foot_height_m(x, flat) == pytest.approx(expected, abs=1e-12)
    x[L.R_L.start + 2] = 1.2 * math.cos(t) + 1.5 * math.sin(t)
    s = touch.state(x, flat)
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
