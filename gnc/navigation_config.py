"""Navigation settings: what the onboard navigation knows of its sensors and site, and its filter.

Every value lives in ``gnc/data/navigation.toml`` (package data), each line with its source or
labelled an assumption; :meth:`NavigationConfig.default` loads that file through the one TOML
loader (:mod:`marsbrake.tomlio`: unknown keys rejected, units in the key names, degrees in the
file). No field has a code default: a file that leaves a value out is refused.

``filter`` selects the correction of the strapdown solution by the DVDM beams:

* ``"scalar"``: the paper's navigation (section 3.2): the three-beam DVDM solution pulls ``h``
  and each velocity component in with a scalar Kalman gain (table ``[scalar]``);
* ``"eskf"``: an error-state Kalman filter over height, velocity, attitude error and
  accelerometer bias, one scalar update per beam measurement (table ``[eskf]``; docs/navigation.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from marsbrake import tomlio
from marsbrake.tomlio import ConfigError, nonnegative, positive

DEFAULT_NAVIGATION = Path(__file__).parent / "data" / "navigation.toml"
FILTERS = ("scalar", "eskf")
"""Values of ``NavigationConfig.filter``, in the order of their integer code (``C_FILTER``)."""


@dataclass(frozen=True)
class ScalarFilterConfig:
    """The paper's scalar filters: one Kalman gain per channel on the three-beam solution."""

    height_process_noise_m2_s: float = positive()
    """[m^2/s] growth of the height variance between corrections."""
    velocity_process_noise_m2_s3: float = positive()
    """[m^2/s^3] growth of the velocity variance per axis between corrections."""


@dataclass(frozen=True)
class EskfConfig:
    """Error-state Kalman filter: process noise, initial uncertainty, innovation gate."""

    attitude_sigma0_rad: float = positive()
    """[rad] 1-sigma initial attitude error per axis (landing frame)."""
    accel_bias_sigma0_m_s2: float = nonnegative()
    """[m/s^2] 1-sigma initial accelerometer bias per body axis (0: bias not estimated)."""
    velocity_process_noise_m2_s3: float = positive()
    """[m^2/s^3] accelerometer white noise (velocity random walk squared), per axis."""
    attitude_process_noise_rad2_s: float = positive()
    """[rad^2/s] gyro white noise (angle random walk squared) plus the bias it stands for."""
    accel_bias_process_noise_m2_s5: float = nonnegative()
    """[m^2/s^5] random walk of the accelerometer bias (a scale-factor error varies with thrust)."""
    height_process_noise_m2_s: float = nonnegative()
    """[m^2/s] growth of the height variance besides the velocity error (terrain relief)."""
    covariance_period_s: float = positive()
    """[s] period of the covariance propagation (the strapdown runs every cycle)."""
    innovation_gate_sigma: float = positive()
    """[-] a beam measurement whose innovation exceeds this many predicted sigmas is rejected."""


@dataclass(frozen=True)
class NavigationConfig:
    """Navigation constants (onboard knowledge of the sensors and the site) and its filter."""

    filter: str
    """``"scalar"`` (the paper) or ``"eskf"`` (error-state Kalman filter)."""
    gravity_m_s2: float = positive(range=(0.1, 30.0))
    """[m/s^2] Mars gravity, along -Z_l; plausible 0.1 - 30."""
    dvdm_beam_cant_rad: float = positive()
    """[rad] DVDM beam angle from -X_b (same as the truth model)."""
    dvdm_beam_azimuths_rad: tuple[float, float, float]
    """[rad] DVDM beam azimuths in the Y_b-Z_b plane, from +Y_b towards +Z_b."""
    dvdm_poll_period_s: float = positive(range=(1.0e-3, 10.0))
    """[s] DVDM poll period (one beam per poll); 1 ms - 10 s."""
    dvdm_max_age_polls: int = positive()
    """[-] a stored beam older than this many poll periods is dropped."""
    dvdm_cutoff_height_m: float = positive(range=(0.1, 1.0e3))
    """[m] DVDM use ends below this navigation height (paper: 5-15 m); 0.1 m - 1 km."""
    dvdm_range_noise_m: float = positive()
    """[m] assumed 1-sigma range noise, constant part."""
    dvdm_range_noise_fraction: float = nonnegative()
    """[-] assumed 1-sigma range noise, part proportional to the range."""
    dvdm_velocity_noise_m_s: float = positive()
    """[m/s] assumed 1-sigma Doppler velocity noise."""
    dvdm_correlation_factor: float = positive()
    """[-] variance inflation of a three-beam solution (consecutive solutions share two beams):
    the scalar filters' h and v, and the ground-gradient filter of both settings."""
    height_sigma0_m: float = positive()
    """[m] 1-sigma height uncertainty at start."""
    velocity_sigma0_m_s: float = positive()
    """[m/s] 1-sigma velocity uncertainty per axis at start."""
    gradient_sigma0: float = positive()
    """[-] 1-sigma uncertainty of each ground-gradient component (dz/dx, dz/dy) at start."""
    gradient_process_noise_1_s: float = nonnegative()
    """[1/s] growth of the gradient variance between corrections (terrain is not a plane)."""
    max_slope_rad: float = positive()
    """[rad] a DVDM ground plane steeper than this is rejected."""
    imu_hold_max_s: float = positive(range=(1.0e-3, 10.0))
    """[s] longest run of non-finite IMU samples the strapdown flies on the last good one; a
    longer run loses the IMU (the case fails with cause ``imu-lost``); 1 ms - 10 s."""
    scalar: ScalarFilterConfig
    """The paper's scalar filters (used when ``filter = "scalar"``)."""
    eskf: EskfConfig
    """The error-state Kalman filter (used when ``filter = "eskf"``)."""

    def __post_init__(self) -> None:
        if self.filter not in FILTERS:
            raise ConfigError("filter", f"must be one of {', '.join(FILTERS)}, got "
                                        f"{self.filter!r}")
        if self.max_slope_rad >= math.pi / 2:
            raise ConfigError("max_slope_deg", "must be < 90 deg")

    @property
    def filter_code(self) -> int:
        """[-] integer code of ``filter`` for the flight software (0 scalar, 1 eskf)."""
        return FILTERS.index(self.filter)

    @classmethod
    def default(cls) -> NavigationConfig:
        """Return the shipped configuration (``gnc/data/navigation.toml``)."""
        return _default()

    @classmethod
    def load(cls, path) -> NavigationConfig:
        """Read a configuration from TOML (unknown or missing keys rejected)."""
        return tomlio.load(cls, path)

    @property
    def beam_directions_B(self) -> np.ndarray:
        """[-] (3, 3) unit beam directions in body axes, one per row."""
        s, c = math.sin(self.dvdm_beam_cant_rad), math.cos(self.dvdm_beam_cant_rad)
        return np.array([[-c, s * math.cos(a), s * math.sin(a)]
                         for a in self.dvdm_beam_azimuths_rad])


_CACHE: list[NavigationConfig] = []


def _default() -> NavigationConfig:
    """Return the shipped file, read once (a frozen object: safe to share)."""
    if not _CACHE:
        _CACHE.append(tomlio.load(NavigationConfig, DEFAULT_NAVIGATION))
    return _CACHE[0]
