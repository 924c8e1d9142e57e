"""Continuous gusts: the Dryden low-altitude model and its exact first-order Markov step.

Expected values (docs/design.md, "The world"; :mod:`dynamics.gusts`):

* MIL-F-8785C / MIL-HDBK-1797, low altitude (h in ft): L_w = h, L_u = h / (0.177 + 0.000823 h)^1.2,
  sigma_w = 0.1 W20, sigma_u = sigma_w / (0.177 + 0.000823 h)^0.4, worked by hand:
  h = 100 ft, W20 = 10 m/s: sigma_u 1.71585 m/s, sigma_w 1.0 m/s, L_u 153.976 m, L_w 30.48 m;
  h = 1000 ft, W20 = 20 m/s: 0.177 + 0.823 = 1, the field isotropic: sigma 2.0 m/s, L 304.8 m;
  below 10 ft the 10-ft values (W20 = 4 m/s: 0.78519 m/s, 0.4 m/s, 23.0548 m, 3.048 m).
* The first-order Markov process g' = a g + sigma sqrt(1 - a^2) n, a = exp(-V dt / L), started
  from its stationary law, keeps the variance sigma^2 and has the correlation exp(-V t / L) over
  a time t: over 2,000 independent chains the variance's standard error is sqrt(2 / 2000) = 3.2 %
  (tolerance 10 %), the correlation's about 1 / sqrt(2000) = 0.022 (tolerance 0.07; a scale
  length off by two gives exp(-1/2) = 0.61 against exp(-1) = 0.37).
"""

from __future__ import annotations

import dataclasses

import numba
import numpy as np
import pytest

from marsbrake.dynamics.gusts import dryden_low_altitude, dryden_memo, gust_step
from marsbrake.dynamics.sensors import load_sensors
from marsbrake.sim.noise import SensorNoise
from marsbrake.sim.scenario import load_scenario
from marsbrake.sim.world import World
from marsbrake.tomlio import ConfigError

FT_M = 0.3048


@pytest.mark.parametrize("h_m, w20, expected", [
    (100 * FT_M, 10.0, (1.7158487, 1.0, 153.97561, 30.48)),
    (1000 * FT_M, 20.0, (2.0, 2.0, 304.8, 304.8)),
    (2000.0, 20.0, (2.0, 2.0, 304.8, 304.8)),       # above the band: the 1000-ft values
    (0.5, 4.0, (0.7851913, 0.4, 23.054801, 3.048)),  # below it: the 10-ft values
])
def test_dryden_low_altitude_intensities_and_scale_lengths(h_m, w20, expected):
    assert dryden_low_altitude(h_m, w20) == pytest.approx(expected, rel=1e-6)


def test_the_flight_loops_kept_dryden_values_are_the_models_to_the_bit():
    """The loop keeps the values at the band's ends (``dryden_memo``): a descent through the band
    and back out of it gives dryden_low_altitude's numbers at every height, and reuses them only
    at the ends (the memo's held height)."""
    memo = np.full(5, np.nan)
    heights = np.concatenate([np.linspace(800.0, 0.2, 997), [0.2, 0.1, 400.0, 500.0]])
    for h in heights:
        assert dryden_memo(h, 7.5, memo) == dryden_low_altitude(h, 7.5)
    assert memo[0] == 1000.0  # the last two heights are above the band


@numba.njit
def _chains(n_chains, n_steps, sigma_h, sigma_v, l_h, l_v, v, dt, seed):
    np.random.seed(seed)
    first = np.empty((n_chains, 3))
    last = np.empty((n_chains, 3))
    g, n = np.empty(3), np.empty(3)
    for i in range(n_chains):
        g[0], g[1] = sigma_h * np.random.randn(), sigma_h * np.random.randn()
        g[2] = sigma_v * np.random.randn()
        first[i] = g
        for _ in range(n_steps):
            n[0], n[1], n[2] = np.random.randn(), np.random.randn(), np.random.randn()
            gust_step(g, n, sigma_h, sigma_v, l_h, l_v, v, dt)
        last[i] = g
    return first, last


def test_the_step_keeps_the_variance_and_decorrelates_over_the_scale_length():
    sigma_h, sigma_v, l_h, l_v, v, dt = 1.7, 1.0, 150.0, 40.0, 40.0, 0.01
    steps = 375  # 3.75 s: 150 m flown, one horizontal scale length, 3.75 vertical ones
    first, last = _chains(2000, steps, sigma_h, sigma_v, l_h, l_v, v, dt, 11)
    assert np.var(last[:, 0:2]) == pytest.approx(sigma_h ** 2, rel=0.10)
    assert np.var(last[:, 2]) == pytest.approx(sigma_v ** 2, rel=0.10)
    rho_h = np.mean([np.corrcoef(first[:, i], last[:, i])[0, 1] for i in (0, 1)])
    rho_v = np.corrcoef(first[:, 2], last[:, 2])[0, 1]
    assert rho_h == pytest.approx(np.exp(-v * steps * dt / l_h), abs=0.07)
    assert rho_v == pytest.approx(np.exp(-v * steps * dt / l_v), abs=0.07)


def test_a_hovering_lander_still_sees_the_field_change():
    g = np.array([1.0, 1.0, 1.0])
    gust_step(g, np.zeros(3), 1.0, 1.0, 100.0, 100.0, 0.0, 0.01)
    assert np.all(g < 1.0)  # at the least airspeed, 1 m/s: a = exp(-1e-4)
    assert g[0] == pytest.approx(np.exp(-1e-4), rel=1e-12)


def test_gusts_leave_the_sensor_noise_as_it_was():
    """The gust rows come from a third child: the IMU and DVDM rows are those without gusts."""
    sensors, sc = load_sensors(), load_scenario("paper-worst")
    windy = dataclasses.replace(sc, world=World.alone("gusts"))
    calm = dataclasses.replace(sc, world=World(gusts=False))
    a = SensorNoise(np.random.default_rng(4), calm, sensors, 500)
    b = SensorNoise(np.random.default_rng(4), windy, sensors, 500)
    assert np.array_equal(a.imu, b.imu) and np.array_equal(a.dvdm, b.dvdm)
    assert a.gust.shape == (0, 3) and b.gust.shape == (501, 3)
    b.reserve(1000)
    assert b.gust.shape == (1001, 3)


def test_gusts_need_the_mean_wind():
    with pytest.raises(ConfigError) as err:
        World(wind=False)
    assert err.value.key == "world.gusts"
