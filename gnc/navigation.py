"""Onboard navigation: strapdown inertial solution corrected by the DVDM beams.

Flight software, written once (:mod:`gnc.jit`): the state is one float array (layout ``N_*``)
plus a (3, ``B_SIZE``) array of stored beams, the constants another (``C_*``), built by
:func:`new_navigation`. Squares are products, never ``** 2`` (libm ``pow`` is not always the
rounded product), so that the compiled and the uncompiled runs agree bit for bit.

Algorithm (the paper's section 3.2 list, in order)
---------------------------------------------------
1. Attitude: every IMU step the gyro angle increment ``dtheta_B`` is turned into the rotation
   quaternion ``exp(dtheta_B / 2)`` and right-multiplied onto ``q_LB``.
2. Trajectory: the accelerometer increment ``dv_B`` is compensated for the rotation during the step
   (``dv_B + dtheta_B x dv_B / 2``, i.e. rotated with the mid-step attitude), rotated into L with
   ``q_LB`` and added to ``v_L`` together with gravity ``(0, 0, -g) dt``; ``r_L`` and the height
   ``h`` follow by the trapezoid rule (``h`` with the estimated ground gradient).
3. DVDM: each poll brings one beam: slant range ``rho_i`` and Doppler velocity ``V_i``. The sample
   is stored with the beam direction in L at its time (from ``Q_nav``), the inertial position and
   the pure inertial velocity increment accumulated until then.
4. Carry-over of the two previous beams across the polling pause: a beam's ground point
   ``rho_i d_i`` is fixed on the ground, so relative to the lander now it is
   ``rho_i d_i - (r_L - r_L,i)`` (motion since the sample); its Doppler equation
   ``d_i . v_L(t_i) = V_i`` becomes ``d_i . v_L = V_i + d_i . (dv_acc - dv_acc,i)`` with the
   inertial velocity change since the sample. Both carry the attitude change exactly, since
   ``d_i`` is the beam direction at its own time.
5. With three valid beams no older than ``dvdm_max_age_polls`` polls: the velocity ``v_L`` is the
   3x3 solve of the three Doppler equations; the ground plane through the three ground points
   gives the height (vertical distance from the lander to the plane: slopes are handled) and the
   ground gradient.
6. Correction: the inertial ``h`` and ``v_L`` are pulled towards the DVDM solution with the gains
   of a scalar Kalman filter per channel (a complementary filter with time-varying gains):
   ``K = P / (P + R)``, ``P`` grows by the process noise between corrections, ``R`` is the DVDM
   solution's variance (range noise at that range, velocity noise through the beam geometry),
   multiplied by ``dvdm_correlation_factor`` because consecutive solutions share two of their
   three beams. Steady gains with the defaults (upright, 0.1 s polls): height 0.011 per poll at
   800 m (time constant ~9 s) and 0.039 at 50 m (~2.6 s); vertical velocity 0.041 (~2.4 s),
   horizontal velocity 0.011 (~9 s; the Doppler geometry of 20 deg beams is 15x noisier there).
   The ground gradient used in the height propagation is filtered the same way.
   Degraded mode: while fewer than three beams have lock (an outage, a beam lost for good), each
   new beam corrects alone: height from its ground point and the ground gradient, velocity by a
   scalar Kalman update along the beam.
7. Below ``dvdm_cutoff_height_m`` (paper: 5-15 m) DVDM use ends (latched); the navigation goes on
   with the inertial data alone.

Output: the paper's array ``h_nav, Vr_nav, Vx_nav, Vy_nav, Q_nav, W_nav`` (``s[N_H]``,
``s[N_V + 2]``, ``s[N_V]``, ``s[N_V + 1]``, ``s[N_Q:N_Q + 4]``, ``s[N_W:N_W + 3]``; the TMI
columns of :mod:`gnc.telemetry`).
Plausibility: non-finite or negative DVDM data, a negative height solution (Schiaparelli 2016), a
degenerate beam geometry and a ground steeper than ``max_slope_rad`` are rejected; a non-finite
IMU increment is replaced by the last good one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from marsbrake import tomlio
from marsbrake.tomlio import ConfigError, nonnegative, positive

from .dvdm_geometry import solve
from .jit import flight_function


@dataclass(frozen=True)
class NavigationConfig:
    """Navigation constants (onboard knowledge of the sensors and the site)."""

    gravity_m_s2: float = positive(3.711, range=(0.1, 30.0))
    """[m/s^2] Mars gravity, along -Z_l; plausible 0.1 - 30."""
    dvdm_beam_cant_rad: float = positive(math.radians(20.0))
    """[rad] DVDM beam angle from -X_b (same as the truth model by default)."""
    dvdm_beam_azimuths_rad: tuple[float, float, float] = (
        0.0, math.radians(120.0), math.radians(240.0))
    """[rad] DVDM beam azimuths in the Y_b-Z_b plane, from +Y_b towards +Z_b."""
    dvdm_poll_period_s: float = positive(0.1, range=(1.0e-3, 10.0))
    """[s] DVDM poll period (one beam per poll); 1 ms - 10 s."""
    dvdm_max_age_polls: int = positive(5)
    """[-] a stored beam older than this many poll periods is dropped."""
    dvdm_cutoff_height_m: float = positive(10.0, range=(0.1, 1.0e3))
    """[m] DVDM use ends below this navigation height (paper: 5-15 m); 0.1 m - 1 km."""
    dvdm_range_noise_m: float = positive(0.5)
    """[m] assumed 1-sigma range noise, constant part."""
    dvdm_range_noise_fraction: float = nonnegative(0.002)
    """[-] assumed 1-sigma range noise, part proportional to the range."""
    dvdm_velocity_noise_m_s: float = positive(0.05)
    """[m/s] assumed 1-sigma Doppler velocity noise."""
    dvdm_correlation_factor: float = positive(6.0)
    """[-] variance inflation of a DVDM solution (consecutive solutions share two beams)."""
    height_sigma0_m: float = positive(2.0)
    """[m] 1-sigma height uncertainty at start (the parachute-phase DVDM solution at casing
    separation); raise it when the initial state is dispersed more."""
    velocity_sigma0_m_s: float = positive(0.2)
    """[m/s] 1-sigma velocity uncertainty per axis at start."""
    height_process_noise_m2_s: float = positive(0.01)
    """[m^2/s] growth of the height variance between corrections."""
    # 1e-2, not a sensor-noise figure: a 2 deg attitude error (the paper's worst case; the DVDM
    # cannot observe it) tilts the 7.4 m/s^2 braking acceleration by 0.26 m/s^2, a bias the
    # filter must track. With 1e-4 the paper-worst case touched down at 1.97 m/s horizontal with
    # 1.4 m/s of it navigation error; with 1e-2 at 1.13 m/s (paper: 1.65).
    velocity_process_noise_m2_s3: float = positive(1.0e-2)
    """[m^2/s^3] growth of the velocity variance per axis between corrections."""
    gradient_sigma0: float = positive(0.1)
    """[-] 1-sigma uncertainty of each ground-gradient component (dz/dx, dz/dy) at start."""
    gradient_process_noise_1_s: float = nonnegative(1.0e-5)
    """[1/s] growth of the gradient variance between corrections (terrain is not a plane)."""
    max_slope_rad: float = positive(math.radians(30.0))
    """[rad] a DVDM ground plane steeper than this is rejected."""

    def __post_init__(self) -> None:
        if self.max_slope_rad >= math.pi / 2:
            raise ConfigError("max_slope_deg", "must be < 90 deg")

    @classmethod
    def default(cls) -> NavigationConfig:
        """Return the default configuration."""
        return cls()

    @classmethod
    def load(cls, path) -> NavigationConfig:
        """Read a configuration from TOML (unknown keys rejected)."""
        return tomlio.load(cls, path)

    @property
    def beam_directions_B(self) -> np.ndarray:
        """[-] (3, 3) unit beam directions in body axes, one per row."""
        s, c = math.sin(self.dvdm_beam_cant_rad), math.cos(self.dvdm_beam_cant_rad)
        return np.array([[-c, s * math.cos(a), s * math.sin(a)]
                         for a in self.dvdm_beam_azimuths_rad])


# state
N_Q, N_R, N_V, N_H, N_W, N_T, N_T0 = 0, 4, 7, 10, 11, 14, 15
N_GRAD, N_ACC, N_LAST, N_PH, N_PV, N_PG = 16, 18, 21, 27, 28, 31
N_TFIX, N_CUTOFF, N_SINGLE, N_FIXES, N_REJECTED, N_SINGLES = 32, 33, 34, 35, 36, 37
N_SIZE = 38
# stored beam: valid flag, time, direction in L, range, velocity, position, velocity increment
B_VALID, B_T, B_D, B_RHO, B_VEL, B_R, B_ACC = 0, 1, 2, 5, 6, 7, 10
B_SIZE = 13
# constants
C_G, C_MAX_AGE, C_CUTOFF_H, C_RANGE_NOISE, C_RANGE_FRACTION, C_VEL_NOISE = 0, 1, 2, 3, 4, 5
C_CORRELATION, C_HPN, C_VPN, C_GPN, C_MAX_SLOPE, C_D_B = 6, 7, 8, 9, 10, 11
C_SIZE = 20


def new_navigation(config: NavigationConfig, q_LB0, r_L0, v_L0, h0_m: float | None = None,
                   t0_s: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return ``(constants, state, beams)`` of a navigation starting from the given estimate.

    Parameters
    ----------
    config
        Navigation constants.
    q_LB0, r_L0, v_L0
        (4,) attitude (normalised here), [m] (3,) position and [m/s] (3,) velocity in L.
    h0_m
        [m] height above the ground; default ``r_L0[2]`` (flat ground through the origin).
    t0_s
        [s] onboard time at start.
    """
    c = np.zeros(C_SIZE)
    c[:C_D_B] = (config.gravity_m_s2, config.dvdm_max_age_polls * config.dvdm_poll_period_s,
                 config.dvdm_cutoff_height_m, config.dvdm_range_noise_m,
                 config.dvdm_range_noise_fraction, config.dvdm_velocity_noise_m_s,
                 config.dvdm_correlation_factor, config.height_process_noise_m2_s,
                 config.velocity_process_noise_m2_s3, config.gradient_process_noise_1_s,
                 config.max_slope_rad)
    c[C_D_B:] = np.ravel(config.beam_directions_B)
    q = [float(v) for v in q_LB0]
    norm = math.sqrt(sum(v * v for v in q))
    s = np.zeros(N_SIZE)
    s[N_Q:N_Q + 4] = [v / norm for v in q]
    s[N_R:N_R + 3] = r_L0
    s[N_V:N_V + 3] = v_L0
    s[N_H] = s[N_R + 2] if h0_m is None else h0_m
    s[N_T] = s[N_T0] = t0_s
    s[N_PH] = config.height_sigma0_m ** 2
    s[N_PV:N_PV + 3] = config.velocity_sigma0_m_s ** 2
    s[N_PG] = config.gradient_sigma0 ** 2
    s[N_TFIX] = -math.inf
    return c, s, np.zeros((3, B_SIZE))


@flight_function
def dvdm_active(s, c):
    """Tell whether DVDM corrections are being applied (a solution within the last max age)."""
    return s[N_CUTOFF] == 0.0 and s[N_T] - s[N_TFIX] <= c[C_MAX_AGE]


@flight_function
def end_dvdm(s, beams):
    """DVDM use ends (latched): the stored beams are dropped."""
    s[N_CUTOFF] = 1.0
    for i in range(3):
        beams[i, B_VALID] = 0.0


@flight_function
def propagate(s, beams, c, ax, ay, az, bx, by, bz, dt):
    """Strapdown step (steps 1, 2, 7): IMU increments ``a`` [rad] and ``b`` [m/s] over ``dt``.

    A non-finite increment is replaced by the last good one.
    """
    if not math.isfinite(ax + ay + az + bx + by + bz):
        ax, ay, az = s[N_LAST] * dt, s[N_LAST + 1] * dt, s[N_LAST + 2] * dt
        bx, by, bz = s[N_LAST + 3] * dt, s[N_LAST + 4] * dt, s[N_LAST + 5] * dt
    else:
        s[N_LAST], s[N_LAST + 1], s[N_LAST + 2] = ax / dt, ay / dt, az / dt
        s[N_LAST + 3], s[N_LAST + 4], s[N_LAST + 5] = bx / dt, by / dt, bz / dt
    q0, q1, q2, q3 = s[N_Q], s[N_Q + 1], s[N_Q + 2], s[N_Q + 3]
    cx = bx + 0.5 * (ay * bz - az * by)
    cy = by + 0.5 * (az * bx - ax * bz)
    cz = bz + 0.5 * (ax * by - ay * bx)
    dvx = ((q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3) * cx + 2 * (q1 * q2 - q0 * q3) * cy
           + 2 * (q1 * q3 + q0 * q2) * cz)
    dvy = (2 * (q1 * q2 + q0 * q3) * cx + (q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3) * cy
           + 2 * (q2 * q3 - q0 * q1) * cz)
    dvz = (2 * (q1 * q3 - q0 * q2) * cx + 2 * (q2 * q3 + q0 * q1) * cy
           + (q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3) * cz) - c[C_G] * dt
    angle = math.sqrt(ax * ax + ay * ay + az * az)
    if angle > 1e-9:
        sa = math.sin(0.5 * angle) / angle
        e0 = math.cos(0.5 * angle)
    else:
        sa = 0.5 - angle * angle / 48.0
        e0 = 1.0 - angle * angle / 8.0
    e1, e2, e3 = sa * ax, sa * ay, sa * az
    n0 = q0 * e0 - q1 * e1 - q2 * e2 - q3 * e3
    n1 = q0 * e1 + q1 * e0 + q2 * e3 - q3 * e2
    n2 = q0 * e2 - q1 * e3 + q2 * e0 + q3 * e1
    n3 = q0 * e3 + q1 * e2 - q2 * e1 + q3 * e0
    k = 1.0 / math.sqrt(n0 * n0 + n1 * n1 + n2 * n2 + n3 * n3)
    s[N_Q], s[N_Q + 1], s[N_Q + 2], s[N_Q + 3] = n0 * k, n1 * k, n2 * k, n3 * k
    mx, my, mz = s[N_V] + 0.5 * dvx, s[N_V + 1] + 0.5 * dvy, s[N_V + 2] + 0.5 * dvz
    s[N_R] += mx * dt
    s[N_R + 1] += my * dt
    s[N_R + 2] += mz * dt
    s[N_H] += (mz - s[N_GRAD] * mx - s[N_GRAD + 1] * my) * dt
    s[N_V] += dvx
    s[N_V + 1] += dvy
    s[N_V + 2] += dvz
    s[N_ACC] += dvx
    s[N_ACC + 1] += dvy
    s[N_ACC + 2] += dvz
    s[N_W], s[N_W + 1], s[N_W + 2] = ax / dt, ay / dt, az / dt
    s[N_T] += dt
    s[N_PH] += c[C_HPN] * dt
    pv = c[C_VPN] * dt
    for i in range(3):
        s[N_PV + i] = s[N_PV + i] + pv
    if s[N_CUTOFF] == 0.0 and s[N_H] < c[C_CUTOFF_H]:
        end_dvdm(s, beams)


@flight_function
def correct_dvdm(s, beams, c, beam, range_m, velocity_m_s, valid):
    """DVDM step (steps 3-6) for one polled beam; True when a correction was applied.

    A beam without lock, or with a non-finite or non-positive range, is dropped from the store.
    """
    if s[N_CUTOFF] != 0.0 or not 0 <= beam <= 2:
        return False
    if not (valid and math.isfinite(range_m) and math.isfinite(velocity_m_s)
            and range_m > 0.0):
        beams[beam, B_VALID] = 0.0
        return False
    q0, q1, q2, q3 = s[N_Q], s[N_Q + 1], s[N_Q + 2], s[N_Q + 3]
    x, y, z = c[C_D_B + 3 * beam], c[C_D_B + 3 * beam + 1], c[C_D_B + 3 * beam + 2]
    b = beams[beam]
    b[B_D] = ((q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3) * x + 2 * (q1 * q2 - q0 * q3) * y
              + 2 * (q1 * q3 + q0 * q2) * z)
    b[B_D + 1] = (2 * (q1 * q2 + q0 * q3) * x + (q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3) * y
                  + 2 * (q2 * q3 - q0 * q1) * z)
    b[B_D + 2] = (2 * (q1 * q3 - q0 * q2) * x + 2 * (q2 * q3 + q0 * q1) * y
                  + (q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3) * z)
    b[B_VALID], b[B_T], b[B_RHO], b[B_VEL] = 1.0, s[N_T], range_m, velocity_m_s
    for i in range(3):
        b[B_R + i] = s[N_R + i]
        b[B_ACC + i] = s[N_ACC + i]
    oldest = s[N_T] - c[C_MAX_AGE] - 1e-9
    missing = False
    for i in range(3):
        if beams[i, B_VALID] != 0.0 and beams[i, B_T] < oldest:
            beams[i, B_VALID] = 0.0
        if beams[i, B_VALID] == 0.0:
            missing = True
    if missing:
        if s[N_T] - max(s[N_TFIX], s[N_T0]) > c[C_MAX_AGE] or s[N_SINGLE] != 0.0:
            return _single_beam_correct(s, beams, c, beam)
        return False
    s[N_SINGLE] = 0.0
    return _solve_and_correct(s, beams, c)


@flight_function
def _single_beam_correct(s, beams, c, beam):
    b = beams[beam]
    d0, d1, d2 = b[B_D], b[B_D + 1], b[B_D + 2]
    rho, vel = b[B_RHO], b[B_VEL]
    gx, gy = s[N_GRAD], s[N_GRAD + 1]
    h_meas = -rho * (d2 - gx * d0 - gy * d1)
    if not h_meas > 0.0:
        s[N_REJECTED] += 1.0
        return False
    s[N_SINGLE] = 1.0
    sig_r = c[C_RANGE_NOISE] + c[C_RANGE_FRACTION] * rho
    e_h = sig_r * h_meas / rho
    r_h = e_h * e_h + s[N_PG] * rho * rho * (d0 * d0 + d1 * d1)
    k_h = s[N_PH] / (s[N_PH] + r_h)
    s[N_H] += k_h * (h_meas - s[N_H])
    s[N_PH] *= 1.0 - k_h
    innov = vel - (d0 * s[N_V] + d1 * s[N_V + 1] + d2 * s[N_V + 2])
    vn = c[C_VEL_NOISE]
    sv = (d0 * d0 * s[N_PV] + d1 * d1 * s[N_PV + 1] + d2 * d2 * s[N_PV + 2] + vn * vn)
    for i in range(3):
        di = b[B_D + i]
        p = s[N_PV + i]
        k = p * di / sv
        s[N_V + i] += k * innov
        s[N_PV + i] = p - k * di * p
    s[N_TFIX] = s[N_T]
    s[N_SINGLES] += 1.0
    if s[N_H] < c[C_CUTOFF_H]:
        end_dvdm(s, beams)
    return True


@flight_function
def _solve_and_correct(s, beams, c):
    rows = np.empty((3, 3))
    rhs = np.empty(3)
    pts = np.empty((3, 3))
    rho_sum = 0.0
    for i in range(3):
        b = beams[i]
        d0, d1, d2 = b[B_D], b[B_D + 1], b[B_D + 2]
        rows[i, 0], rows[i, 1], rows[i, 2] = d0, d1, d2
        rhs[i] = (b[B_VEL] + d0 * (s[N_ACC] - b[B_ACC]) + d1 * (s[N_ACC + 1] - b[B_ACC + 1])
                  + d2 * (s[N_ACC + 2] - b[B_ACC + 2]))
        rho = b[B_RHO]
        pts[i, 0] = rho * d0 - (s[N_R] - b[B_R])
        pts[i, 1] = rho * d1 - (s[N_R + 1] - b[B_R + 1])
        pts[i, 2] = rho * d2 - (s[N_R + 2] - b[B_R + 2])
        rho_sum += rho
    inv = np.empty((3, 3))
    v = np.empty(3)
    normal = np.empty(3)
    h_meas = solve(rows, rhs, pts, c[C_MAX_SLOPE], inv, v, normal)
    if math.isnan(h_meas):
        s[N_REJECTED] += 1.0
        return False
    nx, ny, nz = normal[0], normal[1], normal[2]
    dt_fix = min(s[N_T] - s[N_TFIX], c[C_MAX_AGE])
    rho_mean = rho_sum / 3.0
    sig_r = c[C_RANGE_NOISE] + c[C_RANGE_FRACTION] * rho_mean
    cos_v = min(1.0, max(0.1, h_meas / rho_mean))
    r_h = c[C_CORRELATION] * sig_r * sig_r * cos_v * cos_v / 3.0
    k_h = s[N_PH] / (s[N_PH] + r_h)
    s[N_H] += k_h * (h_meas - s[N_H])
    s[N_PH] *= 1.0 - k_h
    sig_v2 = c[C_CORRELATION] * (c[C_VEL_NOISE] * c[C_VEL_NOISE])
    for i in range(3):
        r_v = sig_v2 * (inv[i, 0] * inv[i, 0] + inv[i, 1] * inv[i, 1] + inv[i, 2] * inv[i, 2])
        k_v = s[N_PV + i] / (s[N_PV + i] + r_v)
        s[N_V + i] += k_v * (v[i] - s[N_V + i])
        s[N_PV + i] *= 1.0 - k_v
    cx = (pts[0, 0] + pts[1, 0] + pts[2, 0]) / 3.0
    cy = (pts[0, 1] + pts[1, 1] + pts[2, 1]) / 3.0
    spread = 0.0
    for i in range(3):
        spread += (pts[i, 0] - cx) * (pts[i, 0] - cx) + (pts[i, 1] - cy) * (pts[i, 1] - cy)
    s[N_PG] += c[C_GPN] * dt_fix
    r_g = 2.0 * r_h * 3.0 / max(spread, 1e-6)
    k_g = s[N_PG] / (s[N_PG] + r_g)
    s[N_GRAD] += k_g * (-nx / nz - s[N_GRAD])
    s[N_GRAD + 1] += k_g * (-ny / nz - s[N_GRAD + 1])
    s[N_PG] *= 1.0 - k_g
    s[N_TFIX] = s[N_T]
    s[N_FIXES] += 1.0
    if s[N_H] < c[C_CUTOFF_H]:
        end_dvdm(s, beams)
    return True
