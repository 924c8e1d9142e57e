"""The compiled closed loop (sim.fast_loop) flies the landing the reference loop flies.

Issue 5: the campaign flies ``sim.fast_loop``; a replay (``marsbrake simulate --replay``) and the
plots fly ``sim.closed_loop.fly``. They must be the same landing: same random numbers (drawn up
front by ``SensorNoise``), same operations in the same order. The kernels are written so that
the results are identical to the bit; the test allows 1e-9 relative (the issue's bound).
"""

import dataclasses
import math

import numpy as np
import pytest
from marsbrake.dynamics import load_vehicle
from marsbrake.dynamics.sensors import load_sensors
from marsbrake.gnc.gains import load_gains
from marsbrake.gnc.kernels.gains_array import FIELDS, index, pack_gains
from marsbrake.sim.campaign import CampaignConfig
from marsbrake.sim.campaign.case import case_inputs, fly_case, reference_case
from marsbrake.sim.campaign.faults import FAULT_NAMES
from marsbrake.sim.closed_loop import NonFiniteStateError, fly
from marsbrake.sim.fast_loop import NOISE_CYCLES, fly_fast
from marsbrake.sim.scenario import load_scenario

RTOL = 1e-9  # issue 5: touchdown values, mode times, max tilt, chamber difference, fuel
# (config, case ids): dispersed cases with every fault class, and without faults
CASES = ([(CampaignConfig(n=100, seed=11, faults=("all",)), i) for i in range(8)]
         + [(CampaignConfig(n=100, seed=5), i) for i in range(6)])
COMPARED = ("vertical_speed_m_s", "horizontal_speed_m_s", "tilt_deg", "fuel_kg", "fuel_fraction",
            "withdrawal_m", "max_tilt_deg", "max_chamber_thrust_difference_N",
            "separation_height_m", "flight_time_s")


def _world():
    return load_gains(), load_vehicle(), load_sensors()


def _close(a: float, b: float) -> float:
    """Relative difference; 0 for two NaNs (e.g. no withdrawal judged)."""
    if math.isnan(a) and math.isnan(b):
        return 0.0
    return abs(a - b) / max(abs(a), 1e-300) if a != b else 0.0


def _assert_same_landing(ref, fast) -> float:
    a, b = ref.report, fast.report
    assert (a.success, a.cause) == (b.success, b.cause)
    assert a.mode_times_s.keys() == b.mode_times_s.keys()
    diffs = [_close(getattr(a, k), getattr(b, k)) for k in COMPARED]
    diffs += [_close(a.mode_times_s[ip], b.mode_times_s[ip]) for ip in a.mode_times_s]
    diffs += [_close(u, v) for u, v in zip(ref.x[-1], fast.x)]
    tmi = ref.telemetry.array()[-1]  # the navigation at the last cycle
    diffs += [_close(u, v) for u, v in zip(tmi[[2, 4, 5, 3]], [fast.nav_h_m, *fast.nav_v_L_m_s])]
    assert max(diffs) <= RTOL, max(diffs)
    return max(diffs)


def test_every_fault_class_is_flown():
    assert CASES[0][0].faults == FAULT_NAMES


@pytest.mark.parametrize(("config", "case_id"), CASES,
                         ids=[f"{'faults' if c.faults else 'clean'}-{i}" for c, i in CASES])
def test_dispersed_case_is_the_same_landing(config, case_id):
    scenario, kwargs, _ = case_inputs(config, case_id)
    ref = fly(scenario, **kwargs)
    scenario, kwargs, _ = case_inputs(config, case_id)  # fresh generators
    fast = fly_fast(scenario, **kwargs)
    _assert_same_landing(ref, fast)


@pytest.mark.parametrize("name", ["paper-worst", "paper-withdrawal",
                                  "paper-worst-from-deployment"])
def test_paper_scenarios_are_the_same_landing(name):
    scenario = load_scenario(name)
    gains, vehicle, sensors = _world()
    ref = fly(scenario, gains, vehicle, sensors, rng=np.random.default_rng(3))
    fast = fly_fast(scenario, gains, vehicle, sensors, rng=np.random.default_rng(3))
    _assert_same_landing(ref, fast)
    # started at separation (ip = 8, body rates on) too
    sep = dataclasses.replace(scenario, start_mode=8, height_m=ref.report.separation_height_m)
    ref = fly(sep, gains, vehicle, sensors, rng=np.random.default_rng(4))
    fast = fly_fast(sep, gains, vehicle, sensors, rng=np.random.default_rng(4))
    assert 8 in fast.report.mode_times_s and 7 not in fast.report.mode_times_s
    _assert_same_landing(ref, fast)


def test_campaign_outcome_equals_the_reference_outcome():
    config = CampaignConfig(n=100, seed=11, faults=("all",))
    for case_id in (0, 1):
        assert fly_case(config, case_id).to_row() == reference_case(config, case_id).to_row()


def test_non_finite_state_raises_on_both_paths():
    scenario = load_scenario("nominal")
    _, vehicle, sensors = _world()
    gains = load_gains().with_values(**{"segment9.del_ip_rad": math.nan})
    args = (scenario, gains, vehicle, sensors)
    with pytest.raises(NonFiniteStateError) as ref:
        fly(*args)
    with pytest.raises(NonFiniteStateError) as fast:
        fly_fast(*args)
    assert str(ref.value) == str(fast.value)


def test_gain_packing_follows_the_dataclass():
    gains = load_gains()
    packed = pack_gains(gains)
    assert len(packed) == len(FIELDS) + 1
    n_leaves = sum(len(dataclasses.fields(getattr(gains, f.name)))
                   for f in dataclasses.fields(gains) if f.name != "name")
    assert len(FIELDS) == n_leaves
    for name in FIELDS:
        table, field = name.split(".")
        assert packed[index(name)] == getattr(getattr(gains, table), field)


@pytest.mark.parametrize("change", ["timeout", "fuel-exhausted", "long-flight"])
def test_flight_causes_and_long_flights_are_the_same(change):
    gains, vehicle, sensors = _world()
    scenario = load_scenario("nominal")
    if change == "timeout":
        scenario = dataclasses.replace(scenario, time_limit_s=20.0)
    elif change == "fuel-exhausted":
        vehicle = dataclasses.replace(vehicle, mass=dataclasses.replace(
            vehicle.mass, propellant_mass_kg=40.0))
    else:  # longer than the noise the compiled loop draws first: it draws more and re-flies
        scenario = dataclasses.replace(scenario, height_m=2400.0, vertical_speed_m_s=40.0)
    ref = fly(scenario, gains, vehicle, sensors, rng=np.random.default_rng(9))
    fast = fly_fast(scenario, gains, vehicle, sensors, rng=np.random.default_rng(9))
    if change == "long-flight":
        assert len(ref.telemetry) > NOISE_CYCLES
    else:
        assert ref.report.cause == change
    _assert_same_landing(ref, fast)
