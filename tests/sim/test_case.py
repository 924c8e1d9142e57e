"""The campaign's real case function: one closed-loop landing per case, reproducible anywhere."""

import dataclasses

import numpy as np
import pytest

from marsbrake.dynamics import layout
from marsbrake.gnc.gains import load_gains
from marsbrake.gnc.gains_array import pack_gains
from marsbrake.gnc.guidance import drift_null_time_s
from marsbrake.sim.campaign import CampaignConfig, run_campaign
from marsbrake.sim.campaign.case import fly_case, plant_parameters, start_height_m
from marsbrake.sim.campaign.faults import FaultDraw

# engine-start forecast of the paper gains at 30 and 65 m/s (paper sec. 3.1: separation at
# ~600 m for the slowest descent, 1000-1500 m for the fastest):
# h_tr = 10 + 14.5 V + V^2 / (2 * 3.711), plus 5 s of parachute descent
# With t_max scheduled on the drift (t_max_drift_s = 4 s above Vn_min = 8 m/s) the forecast at
# 10 m/s of drift is (12 - 4) |Vr| lower; at 8 m/s (not above Vn_min) it is the paper's.
# The drift-nulling floor at 30 m/s down and 25 m/s of drift (paper A_pr = 7.422, g_m = 3.711,
# F_max = 15 deg): intense braking nulls 7.422 tan 15 * 30 / 3.711 = 16.077 m/s, the other
# 8.923 m/s take 8.923 / (3.711 tan 15) = 8.974 s; with factor 1 that floor replaces the 4 s.
TAN15 = 0.2679491924311227
NULL_S = (25.0 - 7.422 * TAN15 * 30.0 / 3.711) / (3.711 * TAN15)
EXPECTED = {"h0_30_m": 10 + 14.5 * 30 + 900 / 7.422 + 150, "h0_65_m": 10 + 14.5 * 65
            + 4225 / 7.422 + 325, "scheduled_drop_30_m": 8.0 * 30,
            "null_s": 8.974, "null_drop_30_m": (12.0 - NULL_S) * 30}


def test_start_height_follows_the_forecast():
    g = load_gains()
    assert start_height_m(g, 30.0) == pytest.approx(EXPECTED["h0_30_m"])
    assert start_height_m(g, 65.0) == pytest.approx(EXPECTED["h0_65_m"])
    assert start_height_m(g, 30.0, 20.0) == start_height_m(g, 30.0)  # the paper: one t_max


def test_t_max_is_scheduled_on_the_drift():
    g = load_gains()
    g = dataclasses.replace(g, vertical=dataclasses.replace(g.vertical, t_max_drift_s=4.0))
    assert start_height_m(g, 30.0, 8.0) == pytest.approx(EXPECTED["h0_30_m"])
    assert start_height_m(g, 30.0, 10.0) == pytest.approx(
        EXPECTED["h0_30_m"] - EXPECTED["scheduled_drop_30_m"])


def test_t_max_has_a_floor_from_the_drift_to_null():
    g = load_gains()
    assert drift_null_time_s(pack_gains(g), -30.0, 25.0) == pytest.approx(EXPECTED["null_s"],
                                                                          abs=5e-4)
    assert drift_null_time_s(pack_gains(g), -30.0, 12.0) == 0.0  # braking nulls it all
    v = dataclasses.replace(g.vertical, t_max_drift_s=4.0, drift_null_factor=1.0)
    g = dataclasses.replace(g, vertical=v)
    assert start_height_m(g, 30.0, 25.0) == pytest.approx(
        EXPECTED["h0_30_m"] - EXPECTED["null_drop_30_m"])
    assert start_height_m(g, 30.0, 10.0) == pytest.approx(  # floor 0 s: the 4 s hold
        EXPECTED["h0_30_m"] - EXPECTED["scheduled_drop_30_m"])


def test_faults_reach_the_plant():
    f = dataclasses.replace(FaultDraw.none(), lte_stuck=3, weak_chamber=1, weak_chamber_scale=0.9)
    d = {"cm_offset_B_m": np.zeros(3), "thrust_scale": 1.0, "isp_scale": 1.0,
         "inertia_scale": np.ones(3), "drive_lag_scale": np.ones(3), "thrust_lag_scale": 1.0,
         "surface_density_scale": 1.1, "scale_height_scale": 0.95, "wind_layer_height_m": 250.0,
         "wind_roughness_m": 0.02}
    p = plant_parameters(d, f)
    assert p[layout.LTE_SCALE][3] == 0.0 and p[layout.LTE_SCALE].sum() == 7.0
    assert p[layout.CHAMBER_SCALE][1] == 0.9
    # the world's dispersions (sim/world.py), used when a scenario switches them on
    assert (p[layout.DENSITY_SCALE], p[layout.SCALE_HEIGHT_SCALE]) == (1.1, 0.95)
    assert (p[layout.WIND_LAYER_M], p[layout.ROUGHNESS_M]) == (250.0, 0.02)
    assert p[layout.AERO_ON] == 0.0


def test_digest_is_the_same_for_one_and_two_workers(tmp_path):
    cfg = CampaignConfig(n=4, seed=7, faults=("imu-saturation", "lte-stuck"), chunk_size=1)
    one = run_campaign(cfg, fly_case, workers=1, progress=False)
    two = run_campaign(cfg, fly_case, workers=2, progress=False)
    assert one.statistics.outcome_sha256 == two.statistics.outcome_sha256
    assert [o.case_id for o in two.outcomes] == [0, 1, 2, 3]
    assert all(o.faults for o in one.outcomes)  # each case records its faults
    assert fly_case(cfg, 2).to_row() == one.outcomes[2].to_row()  # a case re-flies alone


def test_fault_draws_address_the_simulated_hardware():
    """Faults name beams, LTEs and chambers that exist in the models (a fault on a beam that
    does not exist would pass every campaign unnoticed)."""
    from marsbrake.dynamics import load_vehicle
    from marsbrake.dynamics.sensors import load_sensors
    from marsbrake.sim.campaign.faults import N_CHAMBERS, N_DVDM_BEAMS, N_LTE, draw_faults

    assert N_DVDM_BEAMS == len(load_sensors().dvdm.beam_directions_B)
    assert N_LTE == len(load_vehicle().lte.positions_B_m)
    assert N_CHAMBERS == len(load_vehicle().engine.chamber_positions_B_m)
    rng = np.random.default_rng(0)
    beams = {draw_faults(("dvdm-beam-lost",), rng).dvdm_lost_beam for _ in range(200)}
    assert beams == set(range(N_DVDM_BEAMS))
