"""Sensor geometry: the IMU's lever arm and misalignment, each DVDM beam from its antenna.

docs/design.md, "The world". Expected values, closed forms worked by hand:

* a point at the arm a of a body turning at w reads besides the centre of mass's force
  dw/dt x a + w x (w x a): w = (0, 0, 2) rad/s, a = (0.5, 0.3, 0.1) m: w x (w x a) =
  -|w|^2 (a_x, a_y, 0) = (-2.0, -1.2, 0) m/s^2; with dw/dt = (0, 0, 3) rad/s^2 also
  dw/dt x a = (-0.9, 1.5, 0) m/s^2;
* an IMU whose axes are turned by delta about Z_b reads a body vector (1, 0, 0) as
  (cos delta, -sin delta, 0);
* an upright lander (X_b up) 100 m over flat ground: beam 0 (20 deg from -X_b) from the centre
  of mass ranges 100 / cos 20 deg = 106.4178 m, from an antenna 1 m down the axis
  99 / cos 20 deg = 105.3536 m; spinning at 1 rad/s about X_b, the antenna at (-1, 0.4, 0) m
  moves at w x a = (0, 0, 0.4) m/s, which beam 1 (azimuth 120 deg) sees as
  0.4 sin 20 deg sin 120 deg = 0.118479 m/s of Doppler;
* with every position zero, the switch on flies the default world to the bit.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from marsbrake.dynamics import layout
from marsbrake.dynamics.frames import Q_LB_UPRIGHT
from marsbrake.dynamics.sensors import (
    DEFAULT_SENSORS,
    I_MIS,
    dvdm_measure,
    lever_arm_force,
    load_sensors,
    pack_dvdm,
    pack_imu,
)
from marsbrake.sim.flight import fly
from marsbrake.sim.flight_parts import to_imu_axes
from marsbrake.sim.scenario import load_scenario
from marsbrake.sim.world import VACUUM, World
from marsbrake.tomlio import ConfigError

SENSORS = load_sensors()
COS20 = math.cos(math.radians(20.0))


def _state(height_m=100.0, w_B=(0.0, 0.0, 0.0)):
    x = np.zeros(layout.NX)
    x[2], x[6:10], x[10:13] = height_m, Q_LB_UPRIGHT, w_B
    return x


@pytest.mark.parametrize("w_dot, expected", [((0.0, 0.0, 0.0), (-2.0, -1.2, 0.0)),
                                             ((0.0, 0.0, 3.0), (-2.9, 0.3, 0.0))])
def test_the_lever_arm_adds_its_tangential_and_centripetal_terms(w_dot, expected):
    f, xdot = np.zeros(3), np.zeros(layout.NX)
    xdot[10:13] = w_dot
    lever_arm_force.py_func(f, xdot, _state(w_B=(0.0, 0.0, 2.0)), 0.5, 0.3, 0.1)
    assert f == pytest.approx(expected, abs=1e-12)


def test_a_misaligned_imu_reads_the_body_vector_turned():
    delta = math.radians(0.5)
    imu = dataclasses.replace(SENSORS.imu, misalignment_B_rad=(0.0, 0.0, delta))
    ip = pack_imu(imu, geometry=True)
    v = np.array([1.0, 0.0, 0.0])
    to_imu_axes.py_func(ip, v)
    assert v == pytest.approx((math.cos(delta), -math.sin(delta), 0.0), abs=1e-15)
    assert np.array_equal(pack_imu(imu)[I_MIS:I_MIS + 9], np.eye(3).ravel())  # switch off


def test_each_beam_ranges_and_dopplers_from_its_antenna():
    vp = pack_dvdm(SENSORS.dvdm, geometry=True)
    normal, no_noise = np.array([0.0, 0.0, 1.0]), np.zeros(2)
    _, at_cm, _ = dvdm_measure.py_func(vp, 0, _state(), normal, no_noise, 0.0, 0.0, 0.0)
    _, at_antenna, _ = dvdm_measure.py_func(vp, 0, _state(), normal, no_noise, -1.0, 0.4, 0.0)
    assert at_cm == pytest.approx(100.0 / COS20, rel=1e-12)
    assert at_antenna == pytest.approx(99.0 / COS20, rel=1e-12)
    _, _, doppler = dvdm_measure.py_func(vp, 1, _state(w_B=(1.0, 0.0, 0.0)), normal, no_noise,
                                         -1.0, 0.4, 0.0)
    assert doppler == pytest.approx(0.4 * math.sin(math.radians(20)) * math.sin(
        math.radians(120)), rel=1e-9)


def test_the_switch_with_every_position_zero_flies_the_default_world_to_the_bit():
    centred = dataclasses.replace(
        SENSORS, imu=dataclasses.replace(SENSORS.imu, position_B_m=(0.0, 0.0, 0.0),
                                         misalignment_B_rad=(0.0, 0.0, 0.0)),
        dvdm=dataclasses.replace(SENSORS.dvdm, antenna_positions_B_m=((0.0, 0.0, 0.0),) * 3))
    # the positions are from the nominal centre of mass: the case's offset would be an arm
    worst = dataclasses.replace(load_scenario("paper-worst"), cm_offset_B_m=(0.0, 0.0, 0.0),
                                world=VACUUM)
    on = fly(dataclasses.replace(worst, world=World.only("sensor_geometry")), sensors=centred)
    off = fly(worst, sensors=centred)
    assert np.array_equal(on.x, off.x)
    assert np.array_equal(on.telemetry.array(), off.telemetry.array(), equal_nan=True)
    mounted = fly(dataclasses.replace(worst, world=World.only("sensor_geometry")))
    assert mounted.report.fuel_kg != off.report.fuel_kg  # the file's mounting moves the landing


@pytest.mark.parametrize("old, new, key", [
    ("position_B_m = [0.4, 0.15, 0.0]", "position_B_m = [3.0, 0.15, 0.0]",
     "imu.position_B_m[0]"),
    ("misalignment_B_deg = [0.02, -0.03, 0.02]", "misalignment_B_deg = [2.0, 0.0, 0.0]",
     "imu.misalignment_B_deg[0]"),
    ("[-1.0, 0.4, 0.0],", "[-2.6, 0.4, 0.0],", "dvdm.antenna_positions_B_m"),
])
def test_a_sensor_outside_the_envelope_is_a_config_error(tmp_path, old, new, key):
    text = DEFAULT_SENSORS.read_text()
    assert old in text
    path = tmp_path / "sensors.toml"
    path.write_text(text.replace(old, new))
    with pytest.raises(ConfigError) as err:
        load_sensors(path)
    assert err.value.key == key
