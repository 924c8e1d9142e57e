"""Fault injection for campaigns: names, parsing, and one concrete draw per case.

Every fault can be selected alone or with others (``all`` selects every one). A case draws its
:class:`FaultDraw` from its own generator; every fault is always drawn and the unselected ones
are then cleared, so that the draw of one fault does not depend on which others are selected.
Times are in seconds from casing separation; touch-sensor chatter is drawn in true height, so
that every gain set meets it at the same place whatever its flight takes (a faster set would
otherwise meet time windows below its DVDM cut-off, where "Stop" is armed). The closed loop maps
a draw onto the sensors and the plant; what the onboard software then does is measured, it must
not crash.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from marsbrake.tomlio import ConfigError

FAULTS: dict[str, str] = {
    "dvdm-outage": "random DVDM beam outages (1-3 windows of 0.2-2 s in the first 20 s)",
    "dvdm-beam-lost": "one DVDM beam lost for good from a random time in the first 15 s",
    "dvdm-lost-above-10m": "every DVDM beam lost for good at a random height of 15-150 m, "
                           "above the software's own 10 m DVDM cut-off: inertial from there",
    "imu-saturation": "IMU rate channels saturated for 1 s after casing separation "
                      "(Schiaparelli, 2016): a saturated channel reads the limit",
    "lte-stuck": "one stabilisation engine (LTE) stuck closed",
    "chamber-weak": "one braking-engine chamber 10 % weak",
    "touch-chatter": "spurious touch-sensor contacts before DVDM use ends (1-3 bands of "
                     "0.5-5 m of true height within 20-600 m)",
}
FAULT_NAMES = tuple(FAULTS)
N_DVDM_BEAMS = 3          # the DVDM of dynamics/sensors.py: the current beam + the two previous
N_LTE = 8
N_CHAMBERS = 4
N_LEGS = 4
IMU_SATURATION_LIMIT_RAD_S = math.radians(5.0)  # below the 7 deg/s of separation: it bites
WEAK_CHAMBER_SCALE = 0.9
DVDM_LOST_HEIGHT_RANGE_M = (15.0, 150.0)  # lost above the 10 m cut-off, or it changes nothing
# chatter bands: above the 20 m where a foot can first touch (sim.flight_kernel) and the 15 m
# highest DVDM cut-off, below the 600 m every campaign case starts above
CHATTER_HEIGHT_RANGE_M = (20.0, 600.0)
CHATTER_BAND_M = (0.5, 5.0)

Window = tuple[int, float, float]  # (index, t_start_s, t_end_s) or (leg, h_low_m, h_high_m)


def parse_faults(text: str | None) -> tuple[str, ...]:
    """Parse ``"a,b"`` (or ``"all"``, ``""``, ``"none"``) into fault names in canonical order.

    Raises
    ------
    ConfigError
        On an unknown name, listing the known ones.
    """
    if text is None:
        return ()
    names = {t.strip() for t in text.split(",") if t.strip()}
    for name in sorted(names - {"all", "none"}):  # every item, "all,bogus" included
        if name not in FAULTS:
            raise ConfigError("faults", f"unknown fault {name!r} (known: "
                              + ", ".join(FAULT_NAMES + ("all", "none")) + ")")
    if "all" in names:
        return FAULT_NAMES
    return tuple(n for n in FAULT_NAMES if n in names)


@dataclass(frozen=True)
class FaultDraw:
    """The faults of one case, concrete; a field's "no fault" value is noted in its line.

    Attributes
    ----------
    names
        Selected fault names, canonical order.
    dvdm_outages
        (beam, t_start_s, t_end_s) windows in which a beam gives no measurement; ``()``.
    dvdm_lost_beam, dvdm_lost_beam_t_s
        Beam lost for good and from when [s]; ``-1`` and NaN.
    dvdm_lost_above_m
        [m] height at which every beam is lost for good (lost while still above the software's
        5-15 m cut-off); NaN.
    imu_saturation_t_s
        (t_start_s, t_end_s) of rate saturation after separation; (NaN, NaN).
    imu_saturation_limit_rad_s
        [rad/s] a saturated rate channel reads ``sign(w) * limit``; inf.
    lte_stuck
        Index 0..7 of the LTE stuck closed; ``-1``.
    weak_chamber, weak_chamber_scale
        Index 0..3 of the weak chamber and its thrust factor; ``-1`` and 1.0.
    touch_chatter
        (leg, h_low_m, h_high_m) bands of true height in which a leg's first touch sensor reads
        "contact"; ``()``.
    """

    names: tuple[str, ...] = ()
    dvdm_outages: tuple[Window, ...] = ()
    dvdm_lost_beam: int = -1
    dvdm_lost_beam_t_s: float = math.nan
    dvdm_lost_above_m: float = math.nan
    imu_saturation_t_s: tuple[float, float] = (math.nan, math.nan)
    imu_saturation_limit_rad_s: float = math.inf
    lte_stuck: int = -1
    weak_chamber: int = -1
    weak_chamber_scale: float = 1.0
    touch_chatter: tuple[Window, ...] = ()

    @classmethod
    def none(cls) -> FaultDraw:
        """Return the draw of a case without faults."""
        return cls()

    def as_record(self) -> str:
        """Return a one-line, comma-free record for the CSV (``""`` without faults)."""
        parts = []
        if self.dvdm_outages:
            parts.append("dvdm-outage=" + " ".join(_window(w) for w in self.dvdm_outages))
        if self.dvdm_lost_beam >= 0:
            parts.append(f"dvdm-beam-lost=b{self.dvdm_lost_beam}@{self.dvdm_lost_beam_t_s:.3f}")
        if math.isfinite(self.dvdm_lost_above_m):
            parts.append(f"dvdm-lost-above-10m={self.dvdm_lost_above_m:g}m")
        if math.isfinite(self.imu_saturation_t_s[0]):
            t0, t1 = self.imu_saturation_t_s
            parts.append(f"imu-saturation={t0:.3f}-{t1:.3f}"
                         f"@{math.degrees(self.imu_saturation_limit_rad_s):g}deg/s")
        if self.lte_stuck >= 0:
            parts.append(f"lte-stuck={self.lte_stuck}")
        if self.weak_chamber >= 0:
            parts.append(f"chamber-weak={self.weak_chamber}x{self.weak_chamber_scale:g}")
        if self.touch_chatter:
            parts.append("touch-chatter=" + " ".join(_window(w) + "m" for w in self.touch_chatter))
        return "; ".join(parts)


def _window(w: Window) -> str:
    return f"{w[0]}@{w[1]:.3f}-{w[2]:.3f}"


def _windows(rng: np.random.Generator, n_max: int, n_index: int, start: tuple[float, float],
             length: tuple[float, float]) -> tuple[Window, ...]:
    """Draw 1..n_max windows, always consuming the same number of random values."""
    count = 1 + int(rng.integers(n_max))
    idx = rng.integers(n_index, size=n_max)
    start = rng.uniform(start[0], start[1], size=n_max)
    dur = rng.uniform(length[0], length[1], size=n_max)
    rows = sorted((int(i), float(s), float(s + d)) for i, s, d in
                  zip(idx[:count], start[:count], dur[:count]))
    return tuple(rows)


def draw_faults(names: tuple[str, ...], rng: np.random.Generator) -> FaultDraw:
    """Draw the concrete faults of one case (deterministic given ``rng``).

    Parameters
    ----------
    names
        Selected faults (from :func:`parse_faults`).
    rng
        The case's fault generator (``sim.campaign.case_generators(...).faults``).

    Returns
    -------
    FaultDraw
        Only the selected faults are set.
    """
    unknown = set(names) - set(FAULTS)
    if unknown:
        raise ConfigError("faults", f"unknown fault {sorted(unknown)[0]!r}")
    # draw all, in a fixed order, then keep the selected ones
    # DVDM windows within the first 20 s after separation: most landings take 20-35 s
    outages = _windows(rng, 3, N_DVDM_BEAMS, (0.0, 20.0), (0.2, 2.0))
    lost_beam, lost_t = int(rng.integers(N_DVDM_BEAMS)), float(rng.uniform(0.0, 15.0))
    lte, chamber = int(rng.integers(N_LTE)), int(rng.integers(N_CHAMBERS))
    chatter = _windows(rng, 3, N_LEGS, (CHATTER_HEIGHT_RANGE_M[0],
                                        CHATTER_HEIGHT_RANGE_M[1] - CHATTER_BAND_M[1]),
                       CHATTER_BAND_M)
    lost_height = float(rng.uniform(*DVDM_LOST_HEIGHT_RANGE_M))  # last: earlier draws unchanged
    on = set(names)
    kw: dict = {"names": tuple(n for n in FAULT_NAMES if n in on)}
    if "dvdm-outage" in on:
        kw["dvdm_outages"] = outages
    if "dvdm-beam-lost" in on:
        kw["dvdm_lost_beam"], kw["dvdm_lost_beam_t_s"] = lost_beam, lost_t
    if "dvdm-lost-above-10m" in on:
        kw["dvdm_lost_above_m"] = lost_height
    if "imu-saturation" in on:
        kw["imu_saturation_t_s"] = (0.0, 1.0)
        kw["imu_saturation_limit_rad_s"] = IMU_SATURATION_LIMIT_RAD_S
    if "lte-stuck" in on:
        kw["lte_stuck"] = lte
    if "chamber-weak" in on:
        kw["weak_chamber"], kw["weak_chamber_scale"] = chamber, WEAK_CHAMBER_SCALE
    if "touch-chatter" in on:
        kw["touch_chatter"] = chatter
    return FaultDraw(**kw)
