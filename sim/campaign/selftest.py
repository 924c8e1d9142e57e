"""A small, honest case function for the campaign machinery: ``marsbrake montecarlo --selftest``.

It is not the paper's loop (that is :func:`.case.fly_case`): a planar point mass
(height, horizontal distance) flies from engine start to touchdown under a square-root
braking profile ``v_ref(h) = -sqrt(2 A (h - h_f) + v_f^2)`` and a proportional horizontal-speed
law, through a complementary navigation filter fed by a noisy DVDM and an IMU with bias and scale
factor. It consumes the campaign's dispersions, faults and noise generator, so campaign
results depend on all three, and runs a case in a few tens of milliseconds.

Mode times it reports: ip 9 intense braking (from engine start, t = 0), ip 10 final segment
(h < h_f), ip 11 end of DVDM use (touch sensors armed). Below the DVDM cut-off the navigation
coasts on the IMU. A stuck LTE has no effect on this planar model; the others do.
"""

from __future__ import annotations

import math

from ..outcome import CaseOutcome, make_outcome
from .config import CampaignConfig
from .faults import FaultDraw, draw_faults

DT_S = 0.02
T_MAX_S = 120.0
BRAKE_FRACTION = 0.75    # the profile plans braking at 75 % of the nominal maximum thrust
H_FINAL_M = 10.0         # final segment: constant descent at V_FINAL_M_S below this height
V_FINAL_M_S = 2.0
DVDM_CUTOFF_M = 5.0      # end of DVDM use, touch sensors armed
TILT_MAX_RAD = math.radians(25.0)  # kept for the DVDM (paper sec. 3.2)
TILT_LAG_S = 0.3         # attitude response to a tilt command, times the drive-lag factor
RANGE_SIGMA_M, VEL_SIGMA_M_S = 0.5, 0.1


def _active(windows: tuple, x: float) -> bool:
    return any(w[1] <= x < w[2] for w in windows)


def selftest_case(config: CampaignConfig, case_id: int) -> CaseOutcome:
    """Fly one case of ``config`` with the planar self-test model (see the module docstring)."""
    vehicle = config.vehicle
    gens = config.generators(case_id)
    d = config.dispersions.sample(gens.dispersions)
    f = draw_faults(config.faults, gens.faults) if config.faults else FaultDraw.none()
    noise = gens.noise.standard_normal((int(T_MAX_S / DT_S) + 1, 4))
    g = vehicle.mars.gravity_m_s2
    m0 = vehicle.mass.wet_mass_kg * d["mass_scale"]
    m_dry = m0 - vehicle.mass.propellant_mass_kg
    chamber = (3.0 + f.weak_chamber_scale) / 4.0 if f.weak_chamber >= 0 else 1.0
    t_max = vehicle.engine.thrust_max_N * d["thrust_scale"] * chamber
    t_min = vehicle.engine.thrust_min_N * d["thrust_scale"] * chamber
    ve = vehicle.exhaust_velocity_m_s * d["isp_scale"]
    r_chamber = vehicle.engine.chamber_radius_m
    cm_offset = math.hypot(*d["cm_offset_B_m"])
    sf, bias = d["accel_scale_factor"][0], d["accel_bias_B_m_s2"][0]
    tau = TILT_LAG_S * d["drive_lag_scale"][0]
    # the engine-start forecast: nominal vehicle, braking at BRAKE_FRACTION of full thrust
    a_brake = BRAKE_FRACTION * vehicle.engine.thrust_max_N / vehicle.mass.wet_mass_kg - g
    vz, vx = -d["vertical_speed_m_s"], d["horizontal_speed_m_s"]
    h = (vz * vz - V_FINAL_M_S**2) / (2.0 * a_brake) + H_FINAL_M
    x, m, tilt, t = 0.0, m0, 0.0, 0.0
    h_nav, vz_nav, vx_nav = h, vz, vx
    att_err = math.hypot(*d["nav_attitude_error_rad"])
    w0 = math.hypot(*d["body_rate_B_rad_s"])
    modes = {9: 0.0}
    max_tilt = max_dp = 0.0
    engine_on, cause = True, ""
    for k in range(noise.shape[0]):
        if h <= 0.0:
            break
        t = k * DT_S
        # IMU saturation: the true rate beyond the limit is not integrated (Schiaparelli)
        if f.imu_saturation_t_s[0] <= t < f.imu_saturation_t_s[1]:
            att_err += max(0.0, w0 - f.imu_saturation_limit_rad_s) * DT_S
        # guidance: square-root profile, then the final segment; horizontal speed to zero
        above = max(h_nav - H_FINAL_M, 0.0)
        vz_ref = -math.sqrt(2.0 * a_brake * above + V_FINAL_M_S**2)
        az_cmd = g + 1.5 * (vz_ref - vz_nav)
        ax_cmd = -0.5 * vx_nav
        tilt_cap = TILT_MAX_RAD if h_nav > H_FINAL_M else math.radians(3.0)
        tilt_cmd = max(-tilt_cap, min(tilt_cap, math.atan2(ax_cmd, max(az_cmd, 0.1))))
        thrust = min(max(m * math.hypot(az_cmd, ax_cmd), t_min), t_max)
        # touch sensors are armed at the DVDM cut-off; chatter (in height bands) then stops it
        if 11 in modes and _active(f.touch_chatter, h):
            engine_on = False
        if m <= m_dry:
            engine_on, cause = False, cause or "fuel-exhausted"
        thrust = thrust if engine_on else 0.0
        # plant: tilt lag, point mass, mass flow
        tilt += (tilt_cmd - tilt) * DT_S / tau
        axis = tilt + att_err  # the navigation error tilts the real axis
        az = thrust * math.cos(axis) / m - g
        ax = thrust * math.sin(axis) / m
        vz += az * DT_S
        vx += ax * DT_S
        h += vz * DT_S
        x += vx * DT_S
        m -= thrust / ve * DT_S
        max_tilt = max(max_tilt, abs(axis))
        max_dp = max(max_dp, thrust * cm_offset / r_chamber + (1.0 - chamber) * thrust)
        # navigation: IMU propagation, DVDM correction while it is used and available
        vz_nav += (az * sf + bias) * DT_S
        vx_nav += (ax * sf + bias) * DT_S
        h_nav += vz_nav * DT_S
        if h_nav < H_FINAL_M:
            modes.setdefault(10, t)
        if h_nav < DVDM_CUTOFF_M:
            modes.setdefault(11, t)
        lost = h < f.dvdm_lost_above_m or _active(f.dvdm_outages, t)
        if 11 not in modes and not lost:
            degraded = 2.0 if f.dvdm_lost_beam >= 0 and t >= f.dvdm_lost_beam_t_s else 1.0
            s_r = RANGE_SIGMA_M * d["dvdm_range_noise_scale"] * degraded
            s_v = VEL_SIGMA_M_S * d["dvdm_velocity_noise_scale"] * degraded
            h_nav += 0.2 * (h + s_r * noise[k, 0] - h_nav)
            vz_nav += 0.2 * (vz + s_v * noise[k, 1] - vz_nav)
            vx_nav += 0.2 * (vx + s_v * noise[k, 2] - vx_nav)
        if not all(map(math.isfinite, (h, vz, vx, m))):
            cause = "non-finite"
            break
    else:
        cause = cause or "timeout"
    fuel = m0 - m
    return make_outcome(
        case_id, config.limits, vertical_speed_m_s=-vz, horizontal_speed_m_s=abs(vx),
        tilt_deg=math.degrees(abs(tilt + att_err)), fuel_kg=fuel, fuel_fraction=fuel / m0,
        withdrawal_m=abs(x), max_tilt_deg=math.degrees(max_tilt),
        max_chamber_thrust_difference_N=max_dp, mode_times_s=modes,
        flight_cause=cause, faults=f.as_record(),
    )
