"""Sensor truth models: the IMU (CLIU), the DVDM Doppler velocity and range meter, touch sensors.

Each model turns the true state of the plant into what the onboard computer receives, with the
errors of the real device. Defaults are in ``dynamics/data/sensors.toml`` (assumptions, each with
its source noted there); :func:`load_sensors` reads them.

* :class:`Imu`: gyro angle and accelerometer velocity increments over a step, with bias, scale
  factor, white noise (angle / velocity random walk) and per-axis saturation of the measured
  rate and specific force. The simulator computes the true increments from the plant (trapezoid
  of ``w_B`` and ``f_B`` over the step) and may override the rate limit (Schiaparelli fault).
* :class:`Dvdm`: one beam per poll: slant range along the beam to the ground and Doppler
  velocity (projection of the ground-relative ``v_L`` on the beam). Loss of lock (NaN, invalid)
  when the beam meets the ground too obliquely, is out of range or misses the ground.
* :class:`TouchSensors`: two duplicated sensors on each of the four landing supports.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from marsbrake import tomlio
from marsbrake.tomlio import ConfigError, bounded, nonnegative, positive

from . import layout as L
from .frames import dcm_from_quat, rotate
from .terrain import Terrain

DEFAULT_SENSORS = Path(__file__).parent / "data" / "sensors.toml"

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class ImuParams:
    """Strapdown IMU errors, body axes (file: degrees for the gyro, SI for the accelerometer)."""

    gyro_bias_B_rad_s: Vec3 = bounded(-0.1745329251994330, 0.1745329251994330)
    """[rad/s] constant gyro bias per body axis; each within +-10 deg/s."""
    gyro_noise_density_rad_s: float = nonnegative(range=(0.0, 0.1))
    """[rad/s/sqrt(Hz)] = [rad/sqrt(s)] gyro angle random walk; <= 0.1."""
    gyro_scale_factor: float = nonnegative(range=(0.0, 0.1))
    """[-] gyro scale-factor error (measured = (1 + e) * true); <= 0.1."""
    gyro_rate_limit_rad_s: float = positive(range=(0.01, 100.0))
    """[rad/s] per-axis measuring range; larger rates read as the limit (saturation);
    0.01 - 100 rad/s."""
    accel_bias_B_m_s2: Vec3 = bounded(-10.0, 10.0, (0.0, 0.0, 0.0))
    """[m/s^2] constant accelerometer bias per body axis; each within +-10."""
    accel_noise_density_m_s2: float = nonnegative(0.0, range=(0.0, 1.0))
    """[m/s^2/sqrt(Hz)] = [m/s/sqrt(s)] velocity random walk; <= 1."""
    accel_scale_factor: float = nonnegative(0.0, range=(0.0, 0.1))
    """[-] accelerometer scale-factor error; <= 0.1."""
    accel_limit_m_s2: float = positive(400.0, range=(1.0, 1.0e4))
    """[m/s^2] per-axis accelerometer range; 1 - 1e4."""


@dataclass(frozen=True)
class ImuSample:
    """One IMU output over a step ``dt``, body axes."""

    dtheta_B: np.ndarray
    """[rad] (3,) gyro angle increment."""
    dv_B: np.ndarray
    """[m/s] (3,) accelerometer velocity increment (specific force integrated over dt)."""
    saturated: bool
    """True when any axis hit its measuring range during the step."""


class Imu:
    """IMU truth model.

    Parameters
    ----------
    params
        Error parameters.
    rng
        Random generator of this case (one child of the campaign's SeedSequence); None when
        every :meth:`measure` call is given its ``noise``.
    gyro_scale_B, accel_scale_B
        (3,) per-axis scale factors, measured / true; default ``1 + params.*_scale_factor``.
    """

    def __init__(self, params: ImuParams, rng: np.random.Generator | None = None,
                 gyro_scale_B=None,
                 accel_scale_B=None):
        self.params = params
        self.rng = rng
        # per-axis measured/true factors (a dispersed IMU); default the file's common factor
        self._kw = [1.0 + params.gyro_scale_factor] * 3 if gyro_scale_B is None else [
            float(c) for c in gyro_scale_B]
        self._kf = [1.0 + params.accel_scale_factor] * 3 if accel_scale_B is None else [
            float(c) for c in accel_scale_B]
        self._gyro_bias = [float(c) for c in params.gyro_bias_B_rad_s]
        self._accel_bias = [float(c) for c in params.accel_bias_B_m_s2]

    def measure(
        self,
        dtheta_true_B,
        dv_true_B,
        dt: float,
        rate_limit_rad_s: float | None = None,
        noise=None,
    ) -> ImuSample:
        """Return the measured increments of one step.

        Parameters
        ----------
        dtheta_true_B
            [rad] (3,) true angle increment (integral of ``w_B`` over the step).
        dv_true_B
            [m/s] (3,) true velocity increment (integral of the specific force ``f_B``).
        dt
            [s] step length, > 0.
        rate_limit_rad_s
            [rad/s] overrides the gyro range for this step (fault hook: a low value makes the
            gyro saturate, as Schiaparelli's IMU did in 2016). ``None``: the nominal range.
        noise
            (6,) standard normal draws of this step (gyro x, y, z, accelerometer x, y, z); the
            closed loop passes rows of an array drawn up front, so that its compiled twin uses
            the same numbers. ``None``: six draws from the model's generator.

        Returns
        -------
        ImuSample
            Measured increments and the saturation flag.
        """
        p = self.params
        rate_lim = p.gyro_rate_limit_rad_s if rate_limit_rad_s is None else rate_limit_rad_s
        # floats, not 3-element arrays: this runs every control cycle of every landing
        f_lim = p.accel_limit_m_s2
        w = [float(c) / dt for c in dtheta_true_B]
        f = [float(c) / dt for c in dv_true_B]
        saturated = any(abs(c) > rate_lim for c in w) or any(abs(c) > f_lim for c in f)
        if noise is None:
            noise = self.rng.standard_normal(6)
        noise = (np.asarray(noise, dtype=float) / math.sqrt(dt)).tolist()
        kw, kf = self._kw, self._kf
        gb, ab = self._gyro_bias, self._accel_bias
        nw, nf = p.gyro_noise_density_rad_s, p.accel_noise_density_m_s2
        dtheta, dv = [], []
        for i in range(3):
            wi = kw[i] * min(max(w[i], -rate_lim), rate_lim) + gb[i] + nw * noise[i]
            fi = kf[i] * min(max(f[i], -f_lim), f_lim) + ab[i] + nf * noise[3 + i]
            # the device's output register saturates too
            dtheta.append(min(max(wi, -rate_lim), rate_lim) * dt)
            dv.append(min(max(fi, -f_lim), f_lim) * dt)
        return ImuSample(np.array(dtheta), np.array(dv), saturated)


@dataclass(frozen=True)
class DvdmParams:
    """Doppler velocity and range meter: three beams polled one at a time."""

    beam_cant_rad: float = positive(range=(0.0, 1.3962634015954636))
    """[rad] angle of each beam from -X_b; below 80 deg."""
    beam_azimuths_rad: Vec3 = (0.0, 2.0943951023931953, 4.1887902047863905)
    """[rad] beam azimuths in the Y_b-Z_b plane, from +Y_b towards +Z_b."""
    poll_period_s: float = positive(0.1)
    """[s] time between polls; each poll measures one beam, cycling 0, 1, 2."""
    range_noise_m: float = nonnegative(0.5)
    """[m] constant part of the 1-sigma range noise."""
    range_noise_fraction: float = nonnegative(0.002)
    """[-] part of the 1-sigma range noise proportional to the range."""
    velocity_noise_m_s: float = nonnegative(0.05)
    """[m/s] 1-sigma Doppler velocity noise."""
    range_max_m: float = positive(2500.0, range=(1.0, 1.0e5))
    """[m] longest range with lock; 1 m - 100 km."""
    incidence_max_rad: float = positive(0.7853981633974483, range=(0.0, 1.5707963267948966))
    """[rad] largest angle between a beam and the ground normal with lock; below 90 deg."""

    def __post_init__(self) -> None:
        if self.poll_period_s > 0.2 or self.poll_period_s < 0.05:
            raise ConfigError("dvdm.poll_period_s", "must be within [0.05, 0.2] s (paper)")

    @property
    def beam_directions_B(self) -> np.ndarray:
        """[-] (3, 3) unit beam directions in body axes, one beam per row."""
        return beam_directions_B(self.beam_cant_rad, self.beam_azimuths_rad)


def beam_directions_B(cant_rad: float, azimuths_rad) -> np.ndarray:
    """[-] (n, 3) unit beams canted ``cant_rad`` from -X_b at the given azimuths (from +Y_b)."""
    az = np.asarray(azimuths_rad, dtype=float)
    s, c = math.sin(cant_rad), math.cos(cant_rad)
    return np.stack([np.full_like(az, -c), s * np.cos(az), s * np.sin(az)], axis=-1)


@dataclass(frozen=True)
class DvdmSample:
    """One beam's measurement; NaN values and ``valid`` False when the beam has no lock."""

    beam: int
    """[-] beam index 0, 1, 2."""
    range_m: float
    """[m] slant range along the beam to the ground."""
    velocity_m_s: float
    """[m/s] projection of the ground-relative velocity on the beam (closing positive)."""
    valid: bool
    """Lock flag."""

    @classmethod
    def invalid(cls, beam: int) -> DvdmSample:
        """Return a sample without lock (also the fault hook for beam outages)."""
        return cls(int(beam), math.nan, math.nan, False)


class Dvdm:
    """DVDM truth model.

    Parameters
    ----------
    params
        Beam geometry and errors.
    rng
        Random generator of this case.
    """

    def __init__(self, params: DvdmParams, rng: np.random.Generator | None = None):
        self.params = params
        self.rng = rng
        self.directions_B = params.beam_directions_B
        self._d_B = [tuple(float(c) for c in row) for row in self.directions_B]
        self._cos_incidence_min = math.cos(params.incidence_max_rad)

    def beam_L(self, beam: int, x_state) -> np.ndarray:
        """[-] (3,) direction of ``beam`` in L at the state ``x_state``."""
        return np.array(rotate(np.asarray(x_state, dtype=float)[L.Q_LB], self._d_B[beam]))

    def measure(self, beam: int, x_state, terrain: Terrain, noise=None) -> DvdmSample:
        """Measure one beam.

        Parameters
        ----------
        beam
            [-] beam index 0, 1, 2.
        x_state
            (18,) true plant state.
        terrain
            The ground.
        noise
            (2,) standard normal draws (range, velocity) of this poll, from an array drawn up
            front by the closed loop; ``None``: two draws from the model's generator when the
            beam has lock.

        Returns
        -------
        DvdmSample
            Range and velocity with noise, or an invalid sample (loss of lock: incidence on the
            ground beyond ``incidence_max_rad``, range beyond ``range_max_m``, or no ground).
        """
        # scalar products written out, in a fixed order (BLAS may sum in another order): the
        # compiled twin (dynamics/sensor_kernels.py) repeats them bit for bit
        p = self.params
        x = [float(c) for c in np.asarray(x_state, dtype=float)]
        dx, dy, dz = rotate(x[6:10], self._d_B[beam])
        nx, ny, nz = (float(c) for c in terrain.normal_L)
        closing = -(dx * nx + dy * ny + dz * nz)
        if closing < self._cos_incidence_min:
            return DvdmSample.invalid(beam)
        above = x[0] * nx + x[1] * ny + x[2] * nz
        rho = above / closing if above >= 0.0 else math.inf
        if not (rho <= p.range_max_m):
            return DvdmSample.invalid(beam)
        if noise is None:
            noise = self.rng.standard_normal(2)
        n0, n1 = float(noise[0]), float(noise[1])
        range_m = rho + (p.range_noise_m + p.range_noise_fraction * rho) * n0
        velocity_m_s = (dx * x[3] + dy * x[4] + dz * x[5]) + p.velocity_noise_m_s * n1
        return DvdmSample(int(beam), range_m, velocity_m_s, True)


@dataclass(frozen=True)
class TouchSensorParams:
    """Landing supports and their duplicated touch sensors."""

    foot_positions_B_m: tuple[Vec3, Vec3, Vec3, Vec3]
    """[m] (4, 3) foot positions from the centre of mass, body axes."""
    sensors_per_support: int = positive(2)
    """[-] duplicated sensors on each support (paper: each sensor is duplicated)."""
    trigger_height_m: float = nonnegative(0.0)
    """[m] a sensor reads True when its foot is at or below this height above the ground."""


class TouchSensors:
    """Touch-sensor truth model (the sim injects chatter by flipping readings)."""

    def __init__(self, params: TouchSensorParams):
        self.params = params
        self.feet_B = np.asarray(params.foot_positions_B_m, dtype=float)
        self._feet = [tuple(float(c) for c in row) for row in self.feet_B]

    def foot_heights_m(self, x_state, terrain: Terrain) -> np.ndarray:
        """[m] (4,) vertical height of each foot above the ground."""
        x = [float(c) for c in np.asarray(x_state, dtype=float)]
        r = dcm_from_quat(x[6:10])
        gx, gy = terrain.gradient_L
        out = np.empty(len(self._feet))
        for i, (a, b, c) in enumerate(self._feet):  # written out: see Dvdm.measure
            px = x[0] + (r[0][0] * a + r[0][1] * b + r[0][2] * c)
            py = x[1] + (r[1][0] * a + r[1][1] * b + r[1][2] * c)
            pz = x[2] + (r[2][0] * a + r[2][1] * b + r[2][2] * c)
            out[i] = pz - gx * px - gy * py
        return out

    def lowest_foot_height_m(self, x_state, terrain: Terrain) -> float:
        """[m] height of the lowest foot above the ground (contact when <= 0)."""
        return float(np.min(self.foot_heights_m(x_state, terrain)))

    def state(self, x_state, terrain: Terrain) -> np.ndarray:
        """Return the (4, n) bool readings: support i, sensor j, True on contact."""
        touch = self.foot_heights_m(x_state, terrain) <= self.params.trigger_height_m
        return np.repeat(touch[:, None], self.params.sensors_per_support, axis=1)


@dataclass(frozen=True)
class SensorParams:
    """All sensor truth parameters of a lander."""

    imu: ImuParams
    dvdm: DvdmParams
    touch: TouchSensorParams


def load_sensors(path: str | Path | None = None) -> SensorParams:
    """Read sensor parameters from TOML (default ``dynamics/data/sensors.toml``)."""
    return tomlio.load(SensorParams, DEFAULT_SENSORS if path is None else path)
