"""Scenarios of one landing: the state under the parachute (ip = 6) or at separation (ip = 8).

Built-in scenarios are TOML files in ``sim/data/scenarios/`` (``nominal``, ``paper-worst``,
``paper-withdrawal``); ``--scenario`` takes a name or a path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from marsbrake import tomlio
from marsbrake.tomlio import ConfigError, nonnegative, positive

SCENARIO_DIR = Path(__file__).parent / "data" / "scenarios"
Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Scenario:
    """Initial conditions and environment of one landing (SI; the file gives degrees)."""

    name: str
    height_m: float = positive()
    """[m] start height above the ground."""
    vertical_speed_m_s: float = positive()
    """[m/s] descent speed at start (down positive; the paper's Vr0 = -33 is 33 here)."""
    horizontal_speed_m_s: float = nonnegative()
    """[m/s] horizontal speed (drift) at start."""
    start_mode: int = 6
    """1: at parachute deployment (the cyclogram ip = 1..5 first); 6: under the parachute, the
    engine-start forecast sets the separation height; 8: at separation, from the state below."""
    horizontal_azimuth_rad: float = 0.0
    """[rad] direction of the drift, from X_l towards Y_l."""
    body_rate_B_rad_s: Vec3 = (0.0, 0.0, 0.0)
    """[rad/s] body rates at casing separation."""
    tilt_rad: float = nonnegative(0.0)
    """[rad] tilt of X_b from the vertical at start."""
    tilt_azimuth_rad: float = 0.0
    """[rad] direction of that tilt."""
    cm_offset_B_m: Vec3 = (0.0, 0.0, 0.0)
    """[m] centre-of-mass offset from the thrust axis (paper's worst case: 0.01 m)."""
    nav_attitude_error_rad: Vec3 = (0.0, 0.0, 0.0)
    """[rad] initial navigation attitude error, rotation vector in body axes (paper: 2 deg)."""
    ground_slope_rad: float = nonnegative(0.0)
    """[rad] ground slope (paper: up to 15 deg)."""
    ground_slope_azimuth_rad: float = 0.0
    """[rad] direction of steepest ascent."""
    withdrawal_min_m: float = nonnegative(80.0)
    """[m] required distance from the separation point (0: not judged)."""
    time_limit_s: float = positive(150.0)
    """[s] the flight is a timeout after this long."""

    def __post_init__(self) -> None:
        if self.start_mode not in (1, 6, 8):
            raise ConfigError("start_mode", f"must be 1, 6 or 8, got {self.start_mode}")
        if self.tilt_rad >= math.pi / 2:
            raise ConfigError("tilt_deg", "must be < 90")
        if self.ground_slope_rad > math.radians(30.0):
            raise ConfigError("ground_slope_deg", "must be <= 30")


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a built-in scenario by name, or a scenario file by path.

    Raises
    ------
    tomlio.ConfigError
        Unknown name, or a key that breaks a rule (an ascending start, h <= 0, tilt >= 90 deg...).
    """
    path = Path(name_or_path)
    if path.suffix != ".toml":
        builtin = SCENARIO_DIR / f"{name_or_path}.toml"
        if not builtin.exists():
            names = ", ".join(sorted(p.stem for p in SCENARIO_DIR.glob("*.toml")))
            raise ConfigError("scenario", f"unknown scenario {name_or_path!r} (built-in: {names})")
        path = builtin
    return tomlio.load(Scenario, path)
