"""Onboard navigation: DVDM geometry in closed form, strapdown against the plant, full descent."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from nav_harness import dvdm_sample, f64, imu_sample, nav_view

from marsbrake import tomlio
from marsbrake.dynamics import Plant, initial_state, load_vehicle, tilted_attitude
from marsbrake.dynamics import layout as L
from marsbrake.dynamics.frames import (
    Q_LB_UPRIGHT,
    dcm_from_quat,
    quat_from_axis_angle,
    quat_multiply,
)
from marsbrake.dynamics.sensors import load_sensors, pack_dvdm, pack_imu
from marsbrake.dynamics.terrain import Terrain
from marsbrake.gnc.dvdm_geometry import solve
from marsbrake.gnc.navigation import NavigationConfig, correct_dvdm, new_navigation, propagate

G_M_S2 = 3.711
EXPECTED = {
    # the DVDM solve is exact algebra: three Doppler projections of a known velocity solve back
    # to it, and the plane through three ground points gives the true height on a 10 deg slope
    "solve_tol": 1e-9,
    # carry-over across the polling pause with constant body rate and constant velocity
    # (truth in closed form: q(t) = q0 exp(w t / 2), r(t) = r0 + v t): height and velocity of the
    # three-beam solution equal the truth to the IMU trapezoid error
    "carry_tol_m": 1e-6,
    # strapdown with a perfect IMU (trapezoid increments of the plant's w_B, f_B at 10 ms) over a
    # 40 s torque-driven tumble at ~7 deg/s with thrust on: measured 1.2e-7 rad, 1.2e-5 m/s,
    # 2.4e-4 m (the residual is the coning / sculling error of the trapezoid increments)
    "strapdown_att_rad": 1e-6,
    "strapdown_v_m_s": 1e-4,
    "strapdown_r_m": 2e-3,
    "strapdown_min_rotation_deg": 90.0,
    # 40 s open-loop descent from 800 m at 40 m/s, default noisy sensors and DVDM, initial nav
    # errors ~1 m / 0.1 m/s : with DVDM use, after 2 s of convergence,
    # |h err| < 1 m and |v err| < 0.2 m/s (measured, seeds 1-6, flat and 10 deg slope:
    # <= 0.69 m, <= 0.16 m/s; re-measured with the compiled navigation, the same figures as the
    # retired classes: the 0.134 m/s quoted before was stale, seed 4 gives 0.159 m/s)
    "descent_h_m": 1.0,
    # the same bounds for the ESKF once it has separated the initial velocity error from an
    # attitude error (the DVDM alone cannot tell them apart; the drift a tilt error makes under
    # thrust does, over some seconds): measured, seeds 1-6, both terrains, t > 10 s: <= 0.60 m,
    # <= 0.063 m/s (t > 5 s: 0.21 m/s, seed 1); after the cutoff <= 0.34 m, <= 0.055 m/s
    "descent_settle_s": {"scalar": 2.0, "eskf": 10.0},
    "descent_v_m_s": 0.2,
    # after the cutoff (10 m, paper 5-15 m) inertial only for ~5-6 s; the test flies seed 1:
    # measured 0.21 m, 0.070 m/s flat, 0.13 m, 0.072 m/s on the slope (the "<= 0.48 m,
    # 0.054 m/s" quoted before matched no run, old classes included; seeds 1-6 reach 0.70 m,
    # seed 5 on the slope, and 0.103 m/s, seed 2 on the slope: these two bounds hold for seed 1,
    # not for every seed)
    "after_cutoff_h_m": 0.5,
    # beam 2 lost for good, initial errors 1 m and 0.1 m/s per axis: degraded single-beam mode
    # (measured, seed 3, t > 2 s: 1.05 m, 0.22 m/s; ESKF, each beam as it comes: 1.15 m, 0.22 m/s)
    "one_beam_lost_h_m": 2.0,
    "one_beam_lost_v_m_s": 0.3,
    "after_cutoff_v_m_s": 0.1,
}

VEHICLE = load_vehicle()
PLANT = Plant(VEHICLE)
SENSORS = load_sensors()
CONFIG = NavigationConfig.default()
SCALAR = dataclasses.replace(CONFIG, filter="scalar")
CONFIGS = {"scalar": SCALAR, "eskf": CONFIG}


def _quat_error_rad(q_true, q_nav) -> float:
    return 2.0 * math.acos(min(1.0, abs(float(np.dot(q_true, q_nav)))))


def _beam_L(q, beam: int) -> np.ndarray:
    return np.array(dcm_from_quat(q)) @ CONFIG.beam_directions_B[beam]


# ---- configuration ------------------------------------------------------------------------
def test_config_default_round_trip_and_matches_truth():
    cfg = NavigationConfig.default()
    text = tomlio.dumps(cfg)
    assert tomlio.from_dict(NavigationConfig, __import__("tomllib").loads(text)) == cfg
    np.testing.assert_allclose(cfg.beam_directions_B, SENSORS.dvdm.beam_directions_B, atol=1e-15)
    assert cfg.dvdm_cutoff_height_m == 10.0 and cfg.gravity_m_s2 == G_M_S2
    table = tomlio.to_dict(cfg)
    with pytest.raises(tomlio.ConfigError, match="dvdm_cutoff_height_m: must be > 0"):
        tomlio.from_dict(NavigationConfig, {**table, "dvdm_cutoff_height_m": -1.0})
    with pytest.raises(tomlio.ConfigError, match="filter: must be one of scalar, eskf"):
        tomlio.from_dict(NavigationConfig, {**table, "filter": "kalman"})
    with pytest.raises(tomlio.ConfigError, match="eskf.gate: unknown key"):
        tomlio.from_dict(NavigationConfig, {**table, "eskf": {**table["eskf"], "gate": 3.0}})
    # no code defaults: every key must be in the file
    for key in ("velocity_sigma0_m_s", "scalar", "eskf"):
        with pytest.raises(tomlio.ConfigError, match=f"{key}: missing key"):
            tomlio.from_dict(NavigationConfig, {k: v for k, v in table.items() if k != key})
    assert cfg.filter == "eskf"


# ---- DVDM geometry ------------------------------------------------------------------------
def _solve(d, ranges, velocities, max_slope_rad=math.radians(60.0)):
    """Three simultaneous beams: ``(h, v_L, gradient_L)``; h NaN when rejected.

    60 deg: the slope limit the retired ``solve_beams`` had by default.
    """
    d = f64(d)
    pts = f64(np.asarray(ranges, dtype=float)[:, None] * d)
    inv, v, normal = np.empty((3, 3)), np.full(3, np.nan), np.full(3, np.nan)
    h = solve(d, f64(velocities), pts, max_slope_rad, inv, v, normal)
    return h, v, (-normal[0] / normal[2], -normal[1] / normal[2])


@pytest.mark.parametrize(
    "slope_deg, azimuth_deg, tilt_deg", [(0, 0, 0), (10, 30, 12), (10, 200, 20)]
)
def test_solve_beams_exact_on_slope(slope_deg, azimuth_deg, tilt_deg):
    terrain = Terrain(math.radians(slope_deg), math.radians(azimuth_deg))
    q = tilted_attitude(math.radians(tilt_deg), 1.0)
    r_L = np.array([30.0, -20.0, 400.0])
    v_L = np.array([6.0, -3.0, -35.0])
    d = np.array([_beam_L(q, i) for i in range(3)])
    ranges = [terrain.ray_distance_m(r_L, di) for di in d]
    h, v, gradient = _solve(d, ranges, d @ v_L)
    assert h == pytest.approx(terrain.height_m(r_L), abs=EXPECTED["solve_tol"])
    np.testing.assert_allclose(v, v_L, atol=EXPECTED["solve_tol"])
    np.testing.assert_allclose(gradient, terrain.gradient_L, atol=EXPECTED["solve_tol"])


def test_solve_beams_rejects_upside_down_geometry():
    # Schiaparelli 2016: a wrong attitude turned the radar into a negative altitude
    d = -np.array([_beam_L(Q_LB_UPRIGHT, i) for i in range(3)])
    assert math.isnan(_solve(d, [500.0] * 3, [0.0] * 3)[0])


def _propagate(nav, dtheta_B, dv_B, dt):
    """One strapdown step of the navigation ``nav = (nc, ns, beams)``."""
    nc, ns, beams = nav
    propagate(ns, beams, nc, *(float(a) for a in dtheta_B), *(float(b) for b in dv_B), dt)


def _correct(nav, beam, range_m, velocity_m_s, valid=True):
    """One polled beam into the navigation ``nav``; True when a correction was applied."""
    nc, ns, beams = nav
    return correct_dvdm(ns, beams, nc, int(beam), float(range_m), float(velocity_m_s),
                        bool(valid))


def _view(nav):
    nc, ns, _ = nav
    return nav_view(ns, nc)


def _coast(navs, q, w_B, v_L, dt):
    """Propagate one step of constant body rate and constant velocity (closed-form truth)."""
    dq = quat_from_axis_angle(w_B, np.linalg.norm(w_B) * dt)
    q1 = np.array(quat_multiply(q, dq))
    up = np.array([0.0, 0.0, G_M_S2])
    f0 = np.array(dcm_from_quat(q)).T @ up
    f1 = np.array(dcm_from_quat(q1)).T @ up
    for nav in navs:
        _propagate(nav, np.asarray(w_B) * dt, 0.5 * (f0 + f1) * dt, dt)
    return q1


# the DVDM noise that navigation assumes, vanishing: the gains go to 1 and a correction takes
# the three-beam solution whole, so that the state after it is that solution
TRUSTING = dataclasses.replace(SCALAR, dvdm_range_noise_m=1e-12, dvdm_range_noise_fraction=0.0,
                               dvdm_velocity_noise_m_s=1e-12)


def test_carry_over_across_polling_pause():
    terrain = Terrain(math.radians(10.0), math.radians(60.0))
    w_B = np.array([0.12, 0.03, -0.02])
    v_L = np.array([5.0, -3.0, -40.0])
    r0 = np.array([0.0, 0.0, 300.0])
    q = tilted_attitude(math.radians(10.0), 0.5)
    h0 = terrain.height_m(r0)
    nav = new_navigation(SCALAR, q, r0, v_L, h0_m=h0 + 5.0)  # 5 m initial height error
    # the same flight and samples into a navigation that takes the solution whole: its state
    # after the fix is the three-beam solution itself
    fix = new_navigation(TRUSTING, q, r0, v_L, h0_m=h0 + 5.0)
    vp = pack_dvdm(dataclasses.replace(SENSORS.dvdm, range_noise_m=0.0,
                                       range_noise_fraction=0.0, velocity_noise_m_s=0.0))
    rng = np.random.default_rng(0)
    dt, t = 0.01, 0.0
    for k in range(30):
        q = _coast((nav, fix), q, w_B, v_L, dt)
        t += dt
        if (k + 1) % 10 == 0:
            x = initial_state(VEHICLE, r0 + v_L * t, v_L, q)
            lock, range_m, velocity_m_s = dvdm_sample(vp, k // 10, x, terrain, rng)
            for n in (nav, fix):
                applied = _correct(n, k // 10, range_m, velocity_m_s, lock)
                assert applied == (k == 29)
    sf = _view(fix)
    assert sf.t_fix == pytest.approx(0.3) and sf.fixes == 1
    assert sf.h == pytest.approx(terrain.height_m(r0 + v_L * t), abs=EXPECTED["carry_tol_m"])
    np.testing.assert_allclose(sf.v, v_L, atol=EXPECTED["carry_tol_m"])
    st = _view(nav)
    assert st.t_fix == pytest.approx(0.3) and st.fixes == 1
    assert st.active and not st.cutoff
    # the correction pulled the 5 m initial error in
    assert abs(st.h - terrain.height_m(r0 + v_L * t)) < 4.0


@pytest.mark.parametrize("filt", ["scalar", "eskf"])
def test_invalid_nan_and_stale_samples_are_ignored(filt):
    eskf = filt == "eskf"
    nav = new_navigation(CONFIGS[filt], Q_LB_UPRIGHT, (0, 0, 500.0), (0, 0, -40.0))
    up = np.array(dcm_from_quat(Q_LB_UPRIGHT)).T @ [0.0, 0.0, G_M_S2 * 0.01]
    _propagate(nav, [0.0, 0.0, 0.0], up, 0.01)
    r = 500.0 / math.cos(math.radians(20.0))
    # one beam, the others not yet polled: the scalar filters wait for a three-beam solution (up
    # to the max age), the ESKF takes each beam as it comes
    assert _correct(nav, 0, r, 37.6, True) == eskf
    assert not _correct(nav, 1, math.nan, math.nan, False)
    assert not _correct(nav, 2, r, math.nan, True)      # NaN flagged valid: still skipped
    assert not _correct(nav, 1, math.inf, 37.6, True)
    _propagate(nav, [math.nan, 0.0, 0.0], [0.0, math.nan, 0.0], 0.01)  # bad IMU word: held
    st = _view(nav)
    assert math.isfinite(st.h) and np.all(np.isfinite(st.v))
    assert np.all(np.isfinite(st.q)) and np.all(np.isfinite(st.w))
    assert st.fixes == 0 and st.active == eskf
    # stale: beam 0 older than 5 polls when beams 1, 2 arrive: no three-beam fix; the degraded
    # single-beam mode corrects with each of them instead
    for _ in range(60):
        _propagate(nav, [0.0, 0.0, 0.0], up, 0.01)
    h_true = _view(nav).h - 3.0
    assert _correct(nav, 1, h_true / math.cos(math.radians(20.0)), 0.0)
    assert _correct(nav, 2, h_true / math.cos(math.radians(20.0)), 0.0)
    st = _view(nav)
    assert st.fixes == 0 and st.singles == 2 + eskf and st.active
    assert st.h < h_true + 3.0  # pulled towards the beams' height


# ---- flights through the plant ------------------------------------------------------------
def _fly(nav_factory, x0, thrust_N, lte_level, T_s=40.0, dt=0.01, seed=1, noisy=True,
         terrain=Terrain(), beams_without_lock=()):
    """Fly the plant open loop; feed navigation with IMU (and DVDM) samples; record errors.

    ``beams_without_lock``: fault injection at the interface, those beams never have lock.
    """
    rng = np.random.default_rng(seed)
    ip, vp = pack_imu(SENSORS.imu), pack_dvdm(SENSORS.dvdm)
    x = x0.copy()
    nav = nav_factory(x)
    u = np.zeros(L.NU)
    u[L.TCD_CMD] = VEHICLE.engine.tcd_angle_for_thrust(max(thrust_N, 4000.0))
    u[L.ENGINE_ON] = 1.0 if thrust_N > 0 else 0.0
    poll = round(SENSORS.dvdm.poll_period_s / dt)
    rec = []
    for k in range(round(T_s / dt)):
        t = k * dt
        s, c = math.sin(2 * math.pi * t / 8), math.cos(2 * math.pi * t / 11)
        u[L.LTE] = 0.0
        u[4 + (0 if s > 0 else 4)] = lte_level * abs(s)
        u[4 + (2 if c > 0 else 6)] = lte_level * abs(c)
        f0 = PLANT.outputs(x, u).f_B[0]
        x1 = PLANT.step(x, u, dt=dt)[0]
        f1 = PLANT.outputs(x1, u).f_B[0]
        dth, dv = 0.5 * (x[L.W_B] + x1[L.W_B]) * dt, 0.5 * (f0 + f1) * dt
        x = x1
        if noisy:
            dth, dv = imu_sample(ip, dth, dv, dt, rng)
        _propagate(nav, dth, dv, dt)
        if noisy and (k + 1) % poll == 0:
            beam = (k + 1) // poll % 3
            lock, range_m, velocity_m_s = dvdm_sample(vp, beam, x, terrain, rng)
            _correct(nav, beam, range_m, velocity_m_s, lock and beam not in beams_without_lock)
        st = _view(nav)
        rec.append((st.t, terrain.height_m(x[L.R_L]), st.h - terrain.height_m(x[L.R_L]),
                    *(st.v - x[L.V_L]), _quat_error_rad(x[L.Q_LB], st.q), st.active,
                    st.cutoff, *(st.r - x[L.R_L])))
    return np.array(rec), nav, x


def test_strapdown_follows_tumbling_plant():
    x0 = initial_state(VEHICLE, (0, 0, 1000.0), (10.0, -5.0, -40.0),
                       tilted_attitude(math.radians(20), 0.3), (0.12, 0.08, -0.06),
                       thrust_N=6000.0)
    rec, _, x1 = _fly(lambda x: new_navigation(CONFIG, x[L.Q_LB], x[L.R_L], x[L.V_L]), x0,
                      6000.0, 0.05, noisy=False)
    att, v_err, r_err = rec[:, 6].max(), np.abs(rec[:, 3:6]).max(), np.abs(rec[:, 9:12]).max()
    print(f"strapdown: att {att:.2e} rad, v {v_err:.2e} m/s, r {r_err:.2e} m")
    assert att < EXPECTED["strapdown_att_rad"]
    assert v_err < EXPECTED["strapdown_v_m_s"]
    assert r_err < EXPECTED["strapdown_r_m"]
    # the flight did tumble: the attitude moved far from its start
    turned = math.degrees(_quat_error_rad(x0[L.Q_LB], x1[L.Q_LB]))
    print(f"strapdown: attitude turned {turned:.0f} deg")
    assert turned > EXPECTED["strapdown_min_rotation_deg"]


def _descent(seed=1, terrain=Terrain(), config=CONFIG):
    q0 = tilted_attitude(math.radians(4.0), math.radians(148.0))
    x0 = initial_state(VEHICLE, (0, 0, 800.0), (8.0, -5.0, -40.0), q0, (0.12, 0.0, 0.0),
                       thrust_N=6950.0)
    rng = np.random.default_rng(100 + seed)
    dh, dv = 1.0 * rng.standard_normal(), 0.1 * rng.standard_normal(3)

    def factory(x):
        h0 = terrain.height_m(x[L.R_L]) + dh
        return new_navigation(config, x[L.Q_LB], x[L.R_L], x[L.V_L] + dv, h0_m=h0)

    return _fly(factory, x0, 6950.0, 0.02, seed=seed, terrain=terrain)[:2]


@pytest.mark.parametrize("filt", ["scalar", "eskf"])
@pytest.mark.parametrize("terrain", [Terrain(), Terrain(math.radians(10.0), math.radians(45.0))])
def test_descent_with_dvdm_and_cutoff(terrain, filt):
    rec, nav = _descent(seed=1, terrain=terrain, config=CONFIGS[filt])
    t, h_true, h_err = rec[:, 0], rec[:, 1], rec[:, 2]
    v_err, active, cutoff = np.abs(rec[:, 3:6]).max(1), rec[:, 7] > 0, rec[:, 8] > 0
    m = active & (t > EXPECTED["descent_settle_s"][filt])
    st = _view(nav)
    print(f"descent: DVDM active |h err| max {np.abs(h_err[m]).max():.3f} m, "
          f"|v err| max {v_err[m].max():.3f} m/s; fixes {st.fixes}, rejected {st.rejected}")
    assert active[t > 0.3].mean() > 0.8
    assert np.abs(h_err[m]).max() < EXPECTED["descent_h_m"]
    assert v_err[m].max() < EXPECTED["descent_v_m_s"]
    # cutoff latched once, near 10 m true height, and navigation went on inertially
    k = int(np.argmax(cutoff))
    assert cutoff[k:].all() and not active[k:].any()
    assert 8.0 < h_true[k] < 12.0
    after = slice(k, None)
    print(f"after cutoff at {t[k]:.2f} s: |h err| max {np.abs(h_err[after]).max():.3f} m, "
          f"|v err| max {v_err[after].max():.3f} m/s, final height {h_true[-1]:.1f} m")
    assert np.abs(h_err[after]).max() < EXPECTED["after_cutoff_h_m"]
    assert v_err[after].max() < EXPECTED["after_cutoff_v_m_s"]
    assert not _correct(nav, 0, 5.0, 1.0, True)  # DVDM data ignored after the cutoff


@pytest.mark.parametrize("filt", ["scalar", "eskf"])
def test_descent_with_one_beam_lost_for_good(filt):
    q0 = tilted_attitude(math.radians(4.0), math.radians(148.0))
    x0 = initial_state(VEHICLE, (0, 0, 800.0), (8.0, -5.0, -40.0), q0, (0.12, 0.0, 0.0),
                       thrust_N=6950.0)

    def factory(x):
        return new_navigation(CONFIGS[filt], x[L.Q_LB], x[L.R_L], x[L.V_L] + 0.1,
                              h0_m=x[L.R_L][2] + 1.0)

    rec, nav, _ = _fly(factory, x0, 6950.0, 0.02, seed=3, beams_without_lock=(2,))
    t, h_err, v_err, active = rec[:, 0], rec[:, 2], np.abs(rec[:, 3:6]).max(1), rec[:, 7] > 0
    m = active & (t > 2.0)
    st = _view(nav)
    print(f"beam 2 lost: |h err| max {np.abs(h_err[m]).max():.3f} m, "
          f"|v err| max {v_err[m].max():.3f} m/s, single-beam corrections {st.singles}")
    assert st.fixes == 0 and st.singles > 200 and active[t > 1.0].mean() > 0.8
    assert np.abs(h_err[m]).max() < EXPECTED["one_beam_lost_h_m"]
    assert v_err[m].max() < EXPECTED["one_beam_lost_v_m_s"]


@pytest.mark.parametrize("filt", ["scalar", "eskf"])
def test_hover_every_poll_forms_a_three_beam_solution(filt):
    # hovering at 500 m, upright: after the first two polls (single-beam corrections: no
    # solution for 30 s) every call of correct_dvdm forms a full three-beam solution.
    # (This was test_timing_budget; its per-call timing of the retired Python classes is gone:
    # the speed of the compiled flight software belongs in benchmarks/, not in the tests.)
    nav = new_navigation(CONFIGS[filt], Q_LB_UPRIGHT, (0, 0, 500.0), (0, 0, 0.0))
    dv = np.array(dcm_from_quat(Q_LB_UPRIGHT)).T @ [0.0, 0.0, G_M_S2 * 0.01]
    dth = np.array([1e-6, -2e-6, 5e-7])
    n = 3000
    for _ in range(n):
        _propagate(nav, dth, dv, 0.01)
    r = 500.0 / math.cos(math.radians(20.0))
    applied = [_correct(nav, k % 3, r, 0.0, True) for k in range(n)]
    st = _view(nav)
    assert all(applied) and st.singles == 2 and st.rejected == 0
    assert st.fixes >= n - 2
