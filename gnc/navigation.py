"""Onboard navigation: strapdown inertial solution corrected by the DVDM beams.

Flight software: imports ``math``, ``numpy`` and ``tomlio`` only. Scalar work is done on Python
floats (numpy on 3-vectors costs microseconds per call; this runs every 10 ms control cycle),
squares as products, never ``** 2`` (libm ``pow`` is not always the rounded product): the compiled
twin in :mod:`gnc.kernels` repeats these operations in the same order, bit for bit.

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

Output: the paper's array ``h_nav, Vr_nav, Vx_nav, Vy_nav, Q_nav, W_nav`` (:class:`NavState`).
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

from .dvdm_geometry import solve_fix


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


@dataclass(frozen=True)
class NavState:
    """The navigation array of the paper, landing frame L (Z_l up)."""

    h_nav: float
    """[m] height above the ground."""
    Vr_nav: float
    """[m/s] vertical speed, up positive."""
    Vx_nav: float
    """[m/s] horizontal speed along X_l."""
    Vy_nav: float
    """[m/s] horizontal speed along Y_l."""
    Q_nav: np.ndarray
    """[-] (4,) ``q_LB`` estimate, scalar first."""
    W_nav: np.ndarray
    """[rad/s] (3,) body-rate estimate ``w_B``."""
    t_s: float
    """[s] time of the estimate."""
    dvdm_active: bool
    """True while DVDM corrections are being applied (a solution within the last max age)."""
    dvdm_cutoff: bool
    """True once DVDM use has ended below the cutoff height (latched)."""


class Navigation:
    """Strapdown navigation with DVDM corrections.

    Parameters
    ----------
    config
        Constants.
    q_LB0
        (4,) initial attitude.
    r_L0
        [m] (3,) initial position in L.
    v_L0
        [m/s] (3,) initial velocity in L.
    t0_s
        [s] initial time.
    h0_m
        [m] initial height above the ground; default ``r_L0[2]`` (flat ground through the origin).
    """

    def __init__(self, config: NavigationConfig, q_LB0, r_L0, v_L0, t0_s: float = 0.0,
                 h0_m: float | None = None):
        self.config = config
        q = [float(c) for c in q_LB0]
        n = math.sqrt(sum(c * c for c in q))
        self._q = [c / n for c in q]
        self._r = [float(c) for c in r_L0]
        self._v = [float(c) for c in v_L0]
        self._h = self._r[2] if h0_m is None else float(h0_m)
        self._w = [0.0, 0.0, 0.0]
        self._t = self._t0 = float(t0_s)
        self._grad = [0.0, 0.0]
        self._dv_acc = [0.0, 0.0, 0.0]
        self._last = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        self._p_h = config.height_sigma0_m ** 2
        self._p_v = [config.velocity_sigma0_m_s ** 2] * 3
        self._p_g = config.gradient_sigma0 ** 2
        self._beams: list[tuple | None] = [None, None, None]
        self._d_B = [tuple(float(c) for c in row) for row in config.beam_directions_B]
        self._max_age_s = config.dvdm_max_age_polls * config.dvdm_poll_period_s
        self._t_fix = -math.inf
        self._cutoff = False
        self.n_fixes = 0
        """[-] number of DVDM solutions applied."""
        self.n_rejected = 0
        """[-] number of DVDM solutions rejected by the plausibility checks."""
        self.n_single = 0
        """[-] number of single-beam corrections (degraded mode, a beam without lock)."""
        self._single = False
        self.last_fix: tuple | None = None
        """(t_s, h_m, v_L) of the last accepted three-beam DVDM solution (telemetry)."""

    # ---- strapdown -------------------------------------------------------------------------
    def propagate(self, dtheta_B, dv_B, dt: float) -> None:
        """Advance the inertial solution by one IMU step.

        Parameters
        ----------
        dtheta_B
            [rad] (3,) gyro angle increment over the step.
        dv_B
            [m/s] (3,) accelerometer velocity increment over the step.
        dt
            [s] step length.
        """
        ax, ay, az = float(dtheta_B[0]), float(dtheta_B[1]), float(dtheta_B[2])
        bx, by, bz = float(dv_B[0]), float(dv_B[1]), float(dv_B[2])
        if not math.isfinite(ax + ay + az + bx + by + bz):
            (ax, ay, az), (bx, by, bz) = ((c * dt for c in self._last[0]),
                                          (c * dt for c in self._last[1]))
        else:
            self._last = ((ax / dt, ay / dt, az / dt), (bx / dt, by / dt, bz / dt))
        q0, q1, q2, q3 = self._q
        # rotation compensation: dv rotated with the mid-step attitude
        cx = bx + 0.5 * (ay * bz - az * by)
        cy = by + 0.5 * (az * bx - ax * bz)
        cz = bz + 0.5 * (ax * by - ay * bx)
        dvx = ((q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3) * cx + 2 * (q1 * q2 - q0 * q3) * cy
               + 2 * (q1 * q3 + q0 * q2) * cz)
        dvy = (2 * (q1 * q2 + q0 * q3) * cx + (q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3) * cy
               + 2 * (q2 * q3 - q0 * q1) * cz)
        dvz = (2 * (q1 * q3 - q0 * q2) * cx + 2 * (q2 * q3 + q0 * q1) * cy
               + (q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3) * cz) - self.config.gravity_m_s2 * dt
        # attitude: q <- q * exp(dtheta / 2)
        angle = math.sqrt(ax * ax + ay * ay + az * az)
        if angle > 1e-9:
            s = math.sin(0.5 * angle) / angle
            e0 = math.cos(0.5 * angle)
        else:
            s = 0.5 - angle * angle / 48.0
            e0 = 1.0 - angle * angle / 8.0
        e1, e2, e3 = s * ax, s * ay, s * az
        n0 = q0 * e0 - q1 * e1 - q2 * e2 - q3 * e3
        n1 = q0 * e1 + q1 * e0 + q2 * e3 - q3 * e2
        n2 = q0 * e2 - q1 * e3 + q2 * e0 + q3 * e1
        n3 = q0 * e3 + q1 * e2 - q2 * e1 + q3 * e0
        k = 1.0 / math.sqrt(n0 * n0 + n1 * n1 + n2 * n2 + n3 * n3)
        self._q = [n0 * k, n1 * k, n2 * k, n3 * k]
        # trajectory
        v = self._v
        r = self._r
        mx, my, mz = v[0] + 0.5 * dvx, v[1] + 0.5 * dvy, v[2] + 0.5 * dvz
        r[0] += mx * dt
        r[1] += my * dt
        r[2] += mz * dt
        self._h += (mz - self._grad[0] * mx - self._grad[1] * my) * dt
        v[0] += dvx
        v[1] += dvy
        v[2] += dvz
        acc = self._dv_acc
        acc[0] += dvx
        acc[1] += dvy
        acc[2] += dvz
        self._w = [ax / dt, ay / dt, az / dt]
        self._t += dt
        self._p_h += self.config.height_process_noise_m2_s * dt
        pv = self.config.velocity_process_noise_m2_s3 * dt
        self._p_v = [p + pv for p in self._p_v]
        if not self._cutoff and self._h < self.config.dvdm_cutoff_height_m:
            self._end_dvdm()

    def _end_dvdm(self) -> None:
        self._cutoff = True
        self._beams = [None, None, None]

    # ---- DVDM ------------------------------------------------------------------------------
    def correct_dvdm(self, beam: int, range_m: float, velocity_m_s: float,
                     valid: bool = True) -> bool:
        """Take one DVDM beam sample (measured now) and correct the inertial solution.

        Parameters
        ----------
        beam
            [-] beam index 0, 1, 2.
        range_m
            [m] slant range along the beam.
        velocity_m_s
            [m/s] Doppler velocity: projection of the ground-relative velocity on the beam.
        valid
            Lock flag of the sample; an invalid or non-finite sample drops that beam.

        Returns
        -------
        bool
            True when a three-beam solution was formed and applied.
        """
        if self._cutoff or not 0 <= beam <= 2:
            return False
        if not (valid and math.isfinite(range_m) and math.isfinite(velocity_m_s)
                and range_m > 0.0):
            self._beams[beam] = None
            return False
        q0, q1, q2, q3 = self._q
        x, y, z = self._d_B[beam]
        d = ((q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3) * x + 2 * (q1 * q2 - q0 * q3) * y
             + 2 * (q1 * q3 + q0 * q2) * z,
             2 * (q1 * q2 + q0 * q3) * x + (q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3) * y
             + 2 * (q2 * q3 - q0 * q1) * z,
             2 * (q1 * q3 - q0 * q2) * x + 2 * (q2 * q3 + q0 * q1) * y
             + (q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3) * z)
        self._beams[beam] = (self._t, d, float(range_m), float(velocity_m_s),
                             tuple(self._r), tuple(self._dv_acc))
        oldest = self._t - self._max_age_s - 1e-9
        for i, b in enumerate(self._beams):
            if b is not None and b[0] < oldest:
                self._beams[i] = None
        if any(b is None for b in self._beams):
            if self._t - max(self._t_fix, self._t0) > self._max_age_s or self._single:
                return self._single_beam_correct(beam)
            return False
        self._single = False
        return self._solve_and_correct()

    def _single_beam_correct(self, beam: int) -> bool:
        """Degraded mode (fewer than three beams with lock): one beam at a time.

        Height from the beam's ground point and the estimated ground gradient; velocity by a scalar
        update along the beam. Each sample is used once, so no correlation inflation.
        """
        cfg = self.config
        _, d, rho, vel, _, _ = self._beams[beam]
        gx, gy = self._grad
        h_meas = -rho * (d[2] - gx * d[0] - gy * d[1])
        if not h_meas > 0.0:
            self.n_rejected += 1
            return False
        self._single = True
        sig_r = cfg.dvdm_range_noise_m + cfg.dvdm_range_noise_fraction * rho
        e_h = sig_r * h_meas / rho
        r_h = e_h * e_h + self._p_g * rho * rho * (d[0] * d[0] + d[1] * d[1])
        k_h = self._p_h / (self._p_h + r_h)
        self._h += k_h * (h_meas - self._h)
        self._p_h *= 1.0 - k_h
        v, p = self._v, self._p_v
        innov = vel - (d[0] * v[0] + d[1] * v[1] + d[2] * v[2])
        s = (d[0] * d[0] * p[0] + d[1] * d[1] * p[1] + d[2] * d[2] * p[2]
             + cfg.dvdm_velocity_noise_m_s * cfg.dvdm_velocity_noise_m_s)
        for i in range(3):
            k = p[i] * d[i] / s
            v[i] += k * innov
            p[i] -= k * d[i] * p[i]
        self._t_fix = self._t
        self.n_single += 1
        if self._h < cfg.dvdm_cutoff_height_m:
            self._end_dvdm()
        return True

    def _solve_and_correct(self) -> bool:
        cfg = self.config
        r, acc = self._r, self._dv_acc
        rows, rhs, pts, rho_sum = [], [], [], 0.0
        for _, d, rho, vel, r_i, acc_i in self._beams:
            rows.append(d)
            rhs.append(vel + d[0] * (acc[0] - acc_i[0]) + d[1] * (acc[1] - acc_i[1])
                       + d[2] * (acc[2] - acc_i[2]))
            pts.append((rho * d[0] - (r[0] - r_i[0]), rho * d[1] - (r[1] - r_i[1]),
                        rho * d[2] - (r[2] - r_i[2])))
            rho_sum += rho
        fix = solve_fix(rows, rhs, pts, cfg.max_slope_rad)
        if fix is None:
            self.n_rejected += 1
            return False
        v_meas, h_meas, (nx, ny, nz), inv = fix
        self.last_fix = (self._t, h_meas, tuple(v_meas))
        g1, g2, g3 = pts
        # gains: scalar Kalman filter per channel
        dt_fix = min(self._t - self._t_fix, self._max_age_s)
        rho_mean = rho_sum / 3.0
        sig_r = cfg.dvdm_range_noise_m + cfg.dvdm_range_noise_fraction * rho_mean
        cos_v = min(1.0, max(0.1, h_meas / rho_mean))
        r_h = cfg.dvdm_correlation_factor * sig_r * sig_r * cos_v * cos_v / 3.0
        k_h = self._p_h / (self._p_h + r_h)
        self._h += k_h * (h_meas - self._h)
        self._p_h *= 1.0 - k_h
        sig_v2 = cfg.dvdm_correlation_factor * (cfg.dvdm_velocity_noise_m_s
                                                 * cfg.dvdm_velocity_noise_m_s)
        for i in range(3):
            r_v = sig_v2 * (inv[i][0] * inv[i][0] + inv[i][1] * inv[i][1] + inv[i][2] * inv[i][2])
            k_v = self._p_v[i] / (self._p_v[i] + r_v)
            self._v[i] += k_v * (v_meas[i] - self._v[i])
            self._p_v[i] *= 1.0 - k_v
        # ground gradient: least-squares slope variance 2 sigma_z^2 / sum |g_i - g_mean|^2
        cx, cy = (g1[0] + g2[0] + g3[0]) / 3.0, (g1[1] + g2[1] + g3[1]) / 3.0
        spread = 0.0
        for g in pts:
            spread += (g[0] - cx) * (g[0] - cx) + (g[1] - cy) * (g[1] - cy)
        self._p_g += cfg.gradient_process_noise_1_s * dt_fix
        r_g = 2.0 * r_h * 3.0 / max(spread, 1e-6)
        k_g = self._p_g / (self._p_g + r_g)
        self._grad[0] += k_g * (-nx / nz - self._grad[0])
        self._grad[1] += k_g * (-ny / nz - self._grad[1])
        self._p_g *= 1.0 - k_g
        self._t_fix = self._t
        self.n_fixes += 1
        if self._h < cfg.dvdm_cutoff_height_m:
            self._end_dvdm()
        return True

    # ---- output ----------------------------------------------------------------------------
    @property
    def dvdm_active(self) -> bool:
        """True while DVDM corrections are being applied."""
        return not self._cutoff and self._t - self._t_fix <= self._max_age_s

    @property
    def dvdm_cutoff(self) -> bool:
        """True once DVDM use has ended (latched)."""
        return self._cutoff

    @property
    def r_L_m(self) -> np.ndarray:
        """[m] (3,) inertial position estimate in L (not corrected by the DVDM)."""
        return np.array(self._r)

    @property
    def ground_gradient_L(self) -> tuple[float, float]:
        """[-] estimated (dz/dx, dz/dy) of the ground."""
        return self._grad[0], self._grad[1]

    def state(self) -> NavState:
        """Return the navigation array at the current time."""
        v = self._v
        return NavState(self._h, v[2], v[0], v[1], np.array(self._q), np.array(self._w),
                        self._t, self.dvdm_active, self._cutoff)
