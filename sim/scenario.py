"""Scenarios of one landing: the state under the parachute (ip = 6) or at separation (ip = 8).

Built-in scenarios are TOML files in ``sim/data/scenarios/`` (``nominal``, ``paper-worst``,
``paper-withdrawal``); ``--scenario`` takes a name or a path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from marsbrake import tomlio
from marsbrake.tomlio import ConfigError, bounded, nonnegative, positive

SCENARIO_DIR = Path(__file__).parent / "data" / "scenarios"
Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Scenario:
    """Initial conditions and environment of one landing (SI; the file gives degrees)."""

    name: str
    height_m: float = positive(range=(1.0, 2.0e4))
    """[m] start height above the ground; plausible 1 m - 20 km."""
    vertical_speed_m_s: float = positive(range=(0.1, 500.0))
    """[m/s] descent speed at start (down positive; the paper's Vr0 = -33 is 33 here);
    plausible 0.1 - 500 m/s."""
    horizontal_speed_m_s: float = nonnegative(range=(0.0, 300.0))
    """[m/s] horizontal speed (drift) at start; plausible 0 - 300 m/s."""
    start_mode: int = 6
    """1: at parachute deployment (the cyclogram ip = 1..5 first); 6: under the parachute, the
    engine-start forecast sets the separation height; 8: at separation, from the state below."""
    horizontal_azimuth_rad: float = bounded(-2 * math.pi, 2 * math.pi, 0.0)
    """[rad] direction of the drift, from X_l towards Y_l; within +-360 deg."""
    body_rate_B_rad_s: Vec3 = bounded(-math.radians(180.0), math.radians(180.0), (0.0, 0.0, 0.0))
    """[rad/s] body rates at casing separation; each within +-180 deg/s."""
    tilt_rad: float = nonnegative(0.0)
    """[rad] tilt of X_b from the vertical at start."""
    tilt_azimuth_rad: float = bounded(-2 * math.pi, 2 * math.pi, 0.0)
    """[rad] direction of that tilt; within +-360 deg."""
    cm_offset_B_m: Vec3 = bounded(-0.5, 0.5, (0.0, 0.0, 0.0))
    """[m] centre-of-mass offset from the thrust axis (paper's worst case: 0.01 m); each
    component within +-0.5 m."""
    nav_attitude_error_rad: Vec3 = bounded(-math.radians(45.0), math.radians(45.0),
                                           (0.0, 0.0, 0.0))
    """[rad] initial navigation attitude error, rotation vector in body axes (paper: 2 deg);
    each component within +-45 deg."""
    ground_slope_rad: float = nonnegative(0.0)
    """[rad] ground slope (paper: up to 15 deg)."""
    ground_slope_azimuth_rad: float = bounded(-2 * math.pi, 2 * math.pi, 0.0)
    """[rad] direction of steepest ascent; within +-360 deg."""
    withdrawal_min_m: float = nonnegative(80.0, range=(0.0, 1.0e4))
    """[m] required distance from the separation point (0: not judged); at most 10 km."""
    time_limit_s: float = positive(150.0, range=(1.0, 3600.0))
    """[s] the flight is a timeout after this long; 1 s - 1 h."""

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
