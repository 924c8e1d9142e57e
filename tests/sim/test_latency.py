"""The onboard computer's latency: a pure delay of whole cycles each way.

docs/design.md, "The world".

Expected values, each a closed form of a pure delay of k cycles of dt = 10 ms:

* the actuators: the separation pyro fires k cycles after the software commands it, within the
  same flight: t_sep = t_command + k dt (the software's TMI row of cycle i is stamped (i + 1) dt,
  the plant's time at that cycle's start is i dt);
* the sensors: the first three-beam DVDM fix reaches the software k cycles later than without
  the delay (the polls are on the same schedule and every beam locks in both flights before any
  command can differ: the engine is off under the parachute and the fix comes first);
* no delay with the switch on flies the default world to the bit (the rings are not used);
* the sensor file's ``[latency]``: whole cycles, 0 to 100 (one second), else a ``ConfigError``
  naming the key, before any flight;
* a pure delay's phase at the throttle loop's crossover: the loop of the contact segment
  (ip = 11, paper set: S_vr = 15 deg/(m/s), S_int = 5 deg/m) through the TCD characteristic
  (K_T = 100 N/deg) at the dry mass (1350 kg, the loop's highest gain) is
  ``L(s) = (K_T / m) (S_vr s + S_int) / s^2`` (the drive and thrust lags apart), whose crossover
  ``|L(j w_c)| = 1`` is the root of ``w^4 - a^2 w^2 - b^2 = 0``, ``a = K_T S_vr / m``,
  ``b = K_T S_int / m``: w_c = 1.1564 rad/s. The delay rings of the flight loop
  (``sim.flight_parts.ring_row`` / ``delayed_row``), driven there with a sampled sinusoid, give
  it back with gain 1 and phase ``-w_c k dt``: the one cycle each way of the sensor file costs
  ``2 w_c dt`` = 1.325 deg of the loop's phase margin.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from marsbrake.dynamics import Plant, layout, load_vehicle
from marsbrake.dynamics.sensors import DEFAULT_SENSORS, LatencyParams, load_sensors
from marsbrake.gnc.gains import load_gains
from marsbrake.gnc.navigation import NavigationConfig
from marsbrake.gnc.telemetry import T_FIXES, T_SEPARATE, T_T
from marsbrake.sim.campaign.faults import FaultDraw
from marsbrake.sim.flight import fly, fly_packed, pack_case
from marsbrake.sim.flight_kernel import R_T_SEP
from marsbrake.sim.flight_parts import delayed_row, ring_row
from marsbrake.sim.scenario import load_scenario
from marsbrake.sim.world import VACUUM, World
from marsbrake.tomlio import ConfigError

DT_S = 0.01
CROSSOVER_RAD_S = 1.1564  # the module docstring's closed form
DELAY_PHASE_AT_CROSSOVER_DEG = 1.325  # 2 w_c dt, one cycle each way
SENSORS = load_sensors()
WORST = load_scenario("paper-worst")


def _flown(sensor_cycles: int, actuator_cycles: int, world: World = World.only("latency")):
    """(result, TMI rows) of paper-worst with the given delays, recorded."""
    vehicle = load_vehicle()
    sensors = dataclasses.replace(SENSORS, latency=LatencyParams(sensor_cycles, actuator_cycles))
    scenario = dataclasses.replace(WORST, world=world)
    p = layout.NOMINAL_P.copy()
    k = pack_case(scenario, load_gains(), vehicle, sensors, NavigationConfig.default(), p,
                  FaultDraw.none(), np.random.default_rng(5), Plant(vehicle))
    out, _, _, rec_tm, _, _ = fly_packed(k, record=True)
    return out, rec_tm


def _first(rows: np.ndarray, column: int) -> int:
    return int(np.flatnonzero(rows[:, column] > 0)[0])


@pytest.mark.parametrize("cycles", [1, 4])
def test_the_separation_fires_k_cycles_after_its_command(cycles):
    out, tm = _flown(0, cycles)
    i = _first(tm, T_SEPARATE)
    assert tm[i, T_T] == pytest.approx((i + 1) * DT_S, abs=1e-9)
    assert out[R_T_SEP] == pytest.approx((i + cycles) * DT_S, abs=1e-9)


def test_the_separation_fires_in_its_command_cycle_without_latency():
    out, tm = _flown(0, 0)
    assert out[R_T_SEP] == pytest.approx(_first(tm, T_SEPARATE) * DT_S, abs=1e-9)


@pytest.mark.parametrize("cycles", [1, 7])
def test_the_first_dvdm_fix_reaches_the_software_k_cycles_later(cycles):
    _, tm0 = _flown(0, 0)
    _, tm = _flown(cycles, 0)
    assert _first(tm, T_FIXES) == _first(tm0, T_FIXES) + cycles


def test_no_delay_with_the_switch_on_is_the_default_world_to_the_bit():
    on, tm_on = _flown(0, 0, World.only("latency"))
    off, tm_off = _flown(0, 0, VACUUM)
    assert np.array_equal(on, off, equal_nan=True)
    assert np.array_equal(tm_on, tm_off, equal_nan=True)


def test_a_delay_changes_the_landing_but_it_still_lands():
    """One cycle each way (the sensor file's default) on paper-worst: another landing, in limits."""
    base = fly(dataclasses.replace(WORST, world=VACUUM), record=False).report
    delayed = fly(dataclasses.replace(WORST, world=World.only("latency")), record=False).report
    assert SENSORS.latency == LatencyParams(1, 1)
    assert delayed.success and base.success
    assert delayed.fuel_kg != base.fuel_kg


@pytest.mark.parametrize("key, value, rule", [
    ("sensor_cycles", -1, ">= 0"),
    ("actuator_cycles", 1.5, "integer"),
    ("sensor_cycles", 101, "100"),
    ("actuator_cycles", "1", "integer"),
])
def test_bad_latency_is_a_config_error_naming_the_key(tmp_path, key, value, rule):
    text = DEFAULT_SENSORS.read_text().replace(f"{key} = 1", f"{key} = {value!r}".replace("'", '"'))
    path = tmp_path / "sensors.toml"
    path.write_text(text)
    with pytest.raises(ConfigError) as err:
        load_sensors(path)
    assert err.value.key == f"latency.{key}"
    assert rule in err.value.rule


def _throttle_crossover_rad_s() -> float:
    """The contact segment's throttle-loop crossover (module docstring) from the shipped files."""
    vehicle, seg = load_vehicle(), load_gains().segment11
    e = vehicle.engine
    k_t = (e.thrust_max_N - e.thrust_min_N) / (e.tcd_angle_max_rad - e.tcd_angle_min_rad)
    m = vehicle.mass.wet_mass_kg - vehicle.mass.propellant_mass_kg
    a, b = k_t * seg.s_vr_rad_per_m_s / m, k_t * seg.s_int_rad_per_m / m
    w2 = 0.5 * (a * a + math.sqrt(a ** 4 + 4 * b * b))
    w = math.sqrt(w2)
    assert abs((a * 1j * w + b) / (1j * w) ** 2) == pytest.approx(1.0, rel=1e-12)
    return w


@pytest.mark.parametrize("k", [1, 4])
def test_the_delay_ring_is_a_pure_phase_lag_at_the_throttle_loops_crossover(k):
    w = _throttle_crossover_rad_s()
    assert w == pytest.approx(CROSSOVER_RAD_S, abs=1e-4)
    n = 4000  # 40 s: 7 periods of the crossover
    ring = np.zeros((k + 1, 1))
    out = np.empty(n)
    for i in range(n):
        ring_row(ring, i)[0] = math.sin(w * i * DT_S)
        out[i] = delayed_row(ring, i)[0]
    assert np.all(out[:k] == 0.0)  # nothing has arrived yet but the first sample (sin 0)
    t = np.arange(k, n) * DT_S  # fit out = A sin(w t + phi) by least squares
    basis = np.column_stack([np.sin(w * t), np.cos(w * t)])
    (c_sin, c_cos), *_ = np.linalg.lstsq(basis, out[k:], rcond=None)
    assert math.hypot(c_sin, c_cos) == pytest.approx(1.0, abs=1e-12)
    assert math.atan2(c_cos, c_sin) == pytest.approx(-w * k * DT_S, abs=1e-12)
    if k == SENSORS.latency.sensor_cycles == SENSORS.latency.actuator_cycles:
        assert math.degrees(2 * w * k * DT_S) == pytest.approx(DELAY_PHASE_AT_CROSSOVER_DEG,
                                                               abs=1e-3)
