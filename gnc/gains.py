"""GainSet: every tunable number of the onboard software, in one frozen dataclass.

docs/design.md, "One gain set": tuning writes exactly the TOML files this loads, nothing else
carries gains. SI inside; the files give angles in degrees (``*_deg*`` keys, converted by
:mod:`tomlio`). ``results/gains/paper.toml`` holds the defaults derived from the paper, with the
source of each value. The tunable fields carry their tuning bounds, scale and group as field
metadata (:func:`tunable`; the search space of ``marsbrake tune``, docs/tuning.md).

Sign conventions (all gains positive): the vertical-speed deviation is the *descent-speed excess*
``dV = -Vr_nav - V_pr`` [m/s], so that descending too fast opens the TCD (more thrust); the TCC
angles are positive for a positive torque about their body axis (TCC1 about Z_b, TCC2 about Y_b).
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path

from marsbrake import tomlio
from marsbrake.tomlio import ConfigError, bounded, nonnegative, positive

_DEG = 3.141592653589793 / 180.0
TUNING_GROUPS = ("vertical", "horizontal", "attitude", "lte")
"""Named groups of tunable fields (``all`` is every tunable field; docs/tuning.md)."""


def tunable(declared, lo: float, hi: float, group: str | None, log: bool = False):
    """Add tuning bounds to a declared field (``positive(...)``, ``bounded(...)``, ...).

    Parameters
    ----------
    declared
        The field as :mod:`marsbrake.tomlio` declares it (its rule and plausibility range are
        kept as they are).
    lo, hi
        Tuning bounds, SI (the field's own units), within the plausibility range.
    group
        One of :data:`TUNING_GROUPS`, or None (tunable by dotted name and ``all`` only).
    log
        Search the field on a log scale (a gain that matters by ratio, not by difference).
    """
    if group is not None and group not in TUNING_GROUPS:
        raise ValueError(f"unknown tuning group {group!r}")
    meta = {**declared.metadata, "tune": (float(lo), float(hi)), "log": bool(log),
            "group": group}
    return dataclasses.field(default=declared.default, metadata=meta)


@dataclass(frozen=True)
class VerticalGains:
    """UPR, the "height - vertical speed" channel (paper sec. 3.2.1, 3.2.3, 3.2.4)."""

    gravity_m_s2: float = positive(range=(0.1, 30.0))
    """[m/s^2] g_m, the onboard constant; plausible 0.1 - 30."""
    a_pr_m_s2: float = tunable(positive(range=(0.1, 100.0)), 5.5, 10.0, "vertical")
    """[m/s^2] A_pr, programmed apparent acceleration of intense braking; 0.1 - 100."""
    h_k_m: float = tunable(nonnegative(range=(0.0, 1.0e4)), 5.0, 15.0, "vertical")
    """[m] height at which intense braking ends; 0 - 10 km (tuned within the paper's 5-15 m, where
    DVDM use ends, sec. 3.2: a full search free down to 4 m ended there and tilted past 7 deg at
    contact on fresh cases)."""
    t_max_s: float = tunable(positive(range=(0.0, 600.0)), 3.0, 20.0, "vertical")
    """[s] duration of the first part of the withdrawal manoeuvre, from loop closure; <= 600."""
    t_max_drift_s: float = tunable(positive(range=(0.0, 600.0)), 1.0, 20.0, "vertical")
    """[s] t_max of the engine-start forecast when the drift averaged under the parachute
    exceeds Vn_min: no withdrawal is flown, the constant-rate descent only has to leave time to
    null the drift (a gain scheduled on the drift; the paper's law is ``t_max_s`` for all)."""
    drift_null_factor: float = tunable(nonnegative(range=(0.0, 10.0)), 0.0, 3.0, "vertical")
    """[-] above Vn_min, t_max is at least this factor times the constant-rate time the drift
    needs, ``gnc.guidance.drift_null_time_s``: what intense braking at F_max cannot null, nulled
    at g_m tan F_max (the paper's law is 0: no such floor)."""
    it_lead_s: float = tunable(nonnegative(range=(0.0, 10.0)), 0.0, 2.0, "vertical")
    """[s] intense braking starts this much earlier than the forecast ``dt_it < 0``: the TCD
    drive needs about 1 s at 60 deg/s to reach the braking thrust, height the programme eq. (3)
    does not hold in reserve (the paper's law is 0: no lead)."""
    ip9_speed_rate_m_s2: float = tunable(nonnegative(range=(0.0, 30.0)), 0.0, 3.0, "vertical")
    """[m/s^2] in ip = 9 the programmed descent speed grows at this rate from the speed at loop
    closure, ``V_pr = |Vr_9| + rate (t - t_9)``, until the intense-braking forecast: the
    fuel-optimal descent falls at least thrust before it brakes at most, the constant-rate descent
    holds the weight for the whole of ip = 9 (the paper's law is 0: constant speed). The reserve
    of the engine-start forecast stays the constant-rate one, so ip = 9 then lasts less than
    t_max; 0 - 30 (at more than what the least thrust allows, g_m - T_min / m, the TCD rests at its
    minimum)."""
    warmup_s: float = positive()
    """[s] ip = 7: engine warm-up under the parachute, "Start" to casing separation."""
    open_loop_s: float = positive()
    """[s] ip = 8: descent after separation before the loops close."""
    del_warmup_rad: float = nonnegative()
    """[rad] TCD angle Del1 for the warm-up (ip = 3..8)."""
    forecast_cycles: int = positive()
    """[-] consecutive cycles with dt_tr < 0 needed for "Start"."""
    v_cpc_m_s: float = tunable(positive(), 1.0, 2.8, "vertical")
    """[m/s] V_cpc, the final-segment (contact) descent speed."""
    dv0_m_s: float = tunable(nonnegative(), 0.0, 4.0, "vertical")
    """[m/s] Delta V0 of the final segment, Delta V = Delta V0 exp(-t / T)."""
    dv_time_constant_s: float = tunable(positive(), 0.2, 1.5, "vertical")
    """[s] T of the final segment."""
    dv0_catch_up: float = tunable(nonnegative(range=(0.0, 1.0)), 0.0, 1.0, "vertical")
    """[-] share of the speed excess at the ip = 11 transition that the final segment's programme
    starts from: ``Delta V_0' = Delta V0 + k max(0, |Vr| - V_cpc - Delta V0)``. A descent that lags
    the programme of intense braking enters ip = 11 faster than ``V_cpc + Delta V0``, and a
    programme that starts below the speed brakes it at the full TCD, which the 60 deg/s drive
    cannot take back before the ground (the paper's law is 0)."""
    ip11_drift_slowdown_s_per_m: float = tunable(nonnegative(range=(0.0, 100.0)), 0.0, 2.0,
                                                 "vertical")
    """[s/m] the final segment's programmed speed is divided by ``1 + k max(0, V_h - V_h,free)``
    (``V_h`` the navigated horizontal speed): a drift left at ip = 11 gets the time to be nulled
    before contact, where the tilt that nulls it would otherwise still stand (the paper's law is
    0: eq. (5) whatever the drift)."""
    ip11_drift_free_m_s: float = tunable(nonnegative(range=(0.0, 100.0)), 0.5, 4.0, "vertical")
    """[m/s] V_h,free: horizontal speed below which the final segment does not slow down."""
    ip11_funnel_s: float = tunable(nonnegative(range=(0.0, 100.0)), 0.0, 3.0, "vertical")
    """[s] tau_f of the final segment's contact funnel: the programmed speed is at most
    ``V_cpc + max(0, h - h_f) / tau_f``, so it reaches V_cpc at the contact height whatever time
    eq. (5) has had to decay: a catch-up or a slowdown starts the final segment faster or lower,
    and the time-based programme then meets the ground before it has come down (the paper's law
    is 0: no funnel)."""
    ip11_funnel_floor_m: float = tunable(nonnegative(range=(0.0, 100.0)), 0.0, 3.0, "vertical")
    """[m] h_f: the navigated height at which the funnel reaches V_cpc, the height of first
    contact (only with a funnel)."""
    trim_share_max: float = tunable(nonnegative(range=(0.0, 1.0)), 0.0, 1.0, "vertical")
    """[-] share of the TCC range that the standing trim may take in intense braking: the trim
    ``S int(Er) dt + DelK_0`` of ip = 9, where the thrust holds the weight, grows with the thrust
    (a weak chamber's or an offset centre of mass's torque does, the TCC's shift per degree does
    not), so intense braking at A uses ``A / g_m`` times it. Where that exceeds this share, A is
    lowered to ``share * TCC_max * g_m / trim``, but not below ``a_pr_min_m_s2``, and held from
    ip = 9 -> 10 on: the drive keeps range to turn the lander (the paper's law is 0: A_pr
    whatever the trim)."""
    a_pr_min_m_s2: float = tunable(positive(range=(0.1, 100.0)), 5.5, 10.0, "vertical")
    """[m/s^2] the least acceleration of intense braking the trim may set (only with a trim
    share; at most A_pr)."""

    def __post_init__(self) -> None:
        if self.a_pr_m_s2 <= self.gravity_m_s2:
            raise ConfigError("vertical.a_pr_m_s2", "must be > vertical.gravity_m_s2 (braking)")
        if self.a_pr_min_m_s2 <= self.gravity_m_s2:
            raise ConfigError("vertical.a_pr_min_m_s2",
                              "must be > vertical.gravity_m_s2 (braking)")

    @property
    def dt_tr_s(self) -> float:
        """[s] dt_tr, "Start" to loop closure (ip = 7 plus ip = 8)."""
        return self.warmup_s + self.open_loop_s


@dataclass(frozen=True)
class DriveLimits:
    """What the onboard software knows of the drive ranges (for saturation and anti-windup)."""

    tcd_min_rad: float = nonnegative()
    """[rad] lowest TCD command."""
    tcd_max_rad: float = positive()
    """[rad] highest TCD command."""
    tcc_max_rad: float = positive()
    """[rad] TCC command limit, +-."""


@dataclass(frozen=True)
class SegmentGains:
    """Settings of one control segment ip = 9, 10 or 11 (UPR forms them per segment)."""

    s_vr_rad_per_m_s: float = tunable(nonnegative(range=(0.0, 100.0)), 0.03, 1.0, "vertical",
                                     log=True)
    """[rad/(m/s)] S_vr, TCD angle per m/s of descent-speed excess; <= 100 rad/(m/s)."""
    s_int_rad_per_m: float = tunable(nonnegative(range=(0.0, 100.0)), 0.005, 0.5, "vertical",
                                    log=True)
    """[rad/m] S_int, TCD angle per metre of integrated excess; <= 100 rad/m."""
    del_ip_rad: float = tunable(nonnegative(range=(0.0, 3.0 * 3.141592653589793)), 0.0,
                                 120.0 * _DEG, None)
    """[rad] Del_ip, TCD angle of the segment's nominal thrust; 0 - 540 deg."""
    # The TCC law per tilt axis (paper sec. 3.2.4, Del_PRT(2) and Del_PRT(3)): body Y_b is
    # turned by TCC2 (chambers 2 <-> 4), Z_b by TCC1 (chambers 1 <-> 3); each field pair is
    # (Y_b, Z_b), consecutive so that the law indexes them by axis.
    sn_y: float = tunable(nonnegative(range=(0.0, 1.0e3)), 0.5, 30.0, "attitude", log=True)
    """[rad/rad] Sn about Y_b, TCC2 angle per radian of attitude error; <= 1000."""
    sn_z: float = tunable(nonnegative(range=(0.0, 1.0e3)), 0.5, 30.0, "attitude", log=True)
    """[rad/rad] Sn about Z_b, TCC1 angle per radian of attitude error; <= 1000."""
    t_y_s: float = tunable(nonnegative(range=(0.0, 100.0)), 0.2, 5.0, "attitude", log=True)
    """[s] T about Y_b, rate-damping time of the TCC law; <= 100 s."""
    t_z_s: float = tunable(nonnegative(range=(0.0, 100.0)), 0.2, 5.0, "attitude", log=True)
    """[s] T about Z_b; <= 100 s."""
    s_y_per_s: float = tunable(nonnegative(range=(0.0, 1.0e3)), 0.1, 15.0, "attitude",
                                 log=True)
    """[1/s] S about Y_b, TCC angle per radian-second of integrated attitude error; <= 1000."""
    s_z_per_s: float = tunable(nonnegative(range=(0.0, 1.0e3)), 0.1, 15.0, "attitude",
                                 log=True)
    """[1/s] S about Z_b; <= 1000."""
    delk24_0_rad: float = bounded(-0.8, 0.8)
    """[rad] DelK24_0, constant TCC2 angle added to the law (a known thrust-axis offset);
    within +-45 deg."""
    delk13_0_rad: float = bounded(-0.8, 0.8)
    """[rad] DelK13_0, constant TCC1 angle added to the law; within +-45 deg."""


@dataclass(frozen=True)
class HorizontalGains:
    """C_3 horizontal-speed and orientation program (paper sec. 3.2.2)."""

    kvn_rad_per_m_s: float = tunable(nonnegative(), 0.3 * _DEG, 10.0 * _DEG, "horizontal",
                                    log=True)
    """[rad/(m/s)] kvn = S_vx = S_vy, tilt per m/s of horizontal-speed error."""
    kvn_int_rad_per_m: float = tunable(nonnegative(), 0.005 * _DEG, 1.0 * _DEG, "horizontal",
                                      log=True)
    """[rad/m] integral of the horizontal-speed error (thrust-eccentricity compensation; not in
    the paper's law). Reset to zero when intense braking begins (ip = 10): what it gathered
    during the deflection manoeuvre would otherwise act as a position loop."""
    vn_pr_m_s: float = nonnegative()
    """[m/s] Vn_pr during the deflection manoeuvre (paper: 15)."""
    vn_min_m_s: float = nonnegative()
    """[m/s] Vn_min: above it the programmed speed is 0 from the start (paper: 8)."""
    vn_zero_lead_s: float = nonnegative()
    """[s] Vn_pr = 0 this long before the forecast transition to intense braking (paper: 1.5)."""
    drift_attitude_error_rad: float = nonnegative(range=(0.0, 0.5))
    """[rad] attitude error the withdrawal direction allows for when the navigation does not
    estimate its own (the scalar filters; the error-state filter gives its 3-sigma): the drift
    averaged under the parachute sets the direction only above ``|Vr|`` times this (paper: 2 deg
    of navigation attitude error); below it the direction is X_l."""
    f_max_rad: float = tunable(positive(), 5.0 * _DEG, 25.0 * _DEG, "horizontal")
    """[rad] F_max, limit of the required deviation from the vertical (paper: 15 deg)."""
    f_max_withdrawal_rad: float = tunable(positive(), 5.0 * _DEG, 30.0 * _DEG, "horizontal")
    """[rad] the limit while the withdrawal's speed programme is on (ip = 9, t < t_max): its
    sideways acceleration is ``g_m tan F`` at the thrust that holds the weight, where a weak
    chamber's torque is the least of the flight; F_max then holds again for the drift nulled in
    intense braking at two or more times that thrust (the paper's law is F_max: its analysis of
    the manoeuvre takes 20 deg, sec. 3.2.2, its law one limit of 15 deg)."""
    tilt_rate_max_rad_s: float = positive()
    """[rad/s] W_max, rate limit of the programmed tilt (paper Fig. 10: 10 deg/s)."""
    trim_thrust_exponent: float = tunable(nonnegative(range=(0.0, 1.0)), 0.0, 1.0, "attitude")
    """[-] p: the TCC trim ``S int(Er) dt + DelK_0`` is scheduled on the thrust as ``n^p``, n the
    specific force over g_m (1 where the thrust holds the weight), the integral taking ``Er / n^p``:
    a weak chamber's or an offset centre of mass's torque is proportional to the thrust, and at
    p = 1 the trim follows a change of thrust at once instead of at the integral's pace, which
    after the TCD's fall in the final segment leaves the trim of intense braking standing
    (the paper's law is 0: the trim an angle, whatever the thrust)."""


@dataclass(frozen=True)
class LteGains:
    """C_2: stabilisation-engine flags from a PD law with a dead zone (paper sec. 3.2.4)."""

    dead_zone_rad: float = tunable(positive(), 0.5 * _DEG, 8.0 * _DEG, "lte", log=True)
    """[rad] dead zone of the pitch/yaw PD signal (paper: 3 deg)."""
    roll_dead_zone_rad: float = tunable(positive(), 0.2 * _DEG, 5.0 * _DEG, "lte", log=True)
    """[rad] dead zone of the roll PD signal (roll is always held by the LTEs)."""
    t_s: float = tunable(nonnegative(), 0.1, 5.0, "lte", log=True)
    """[s] derivative time of the PD signal Er - T W."""


@dataclass(frozen=True)
class DampingGains:
    """C_1: rate damping before the loops close (paper Fig. 12)."""

    w_high_rad_s: float = positive()
    """[rad/s] zone 1/2 threshold (paper: 2 deg/s)."""
    w_low_rad_s: float = positive()
    """[rad/s] zone 3/4 threshold (paper: 0.5 deg/s)."""
    dt_max_s: float = positive()
    """[s] dt_dmt_max, firing duration in zones 1/2."""
    dt_min_s: float = positive()
    """[s] dt_dmt_min, firing duration in zones 3/4."""

    def __post_init__(self) -> None:
        if self.w_low_rad_s >= self.w_high_rad_s:
            raise ConfigError("damping.w_low_deg_s", "must be < damping.w_high_deg_s")


@dataclass(frozen=True)
class Cyclogram:
    """UPR ip = 1..5: the rigid time cyclogram, times from parachute deployment (sec. 3.2.4).

    ip 1 -> 2 "AS separation", 2 -> 3 landing-gear deployment (the TCD goes to the warm-up
    angle), 3 -> 4 "Damping" (C_1 on), 4 -> 5 DVDM to measurement mode; ip 5 -> 6 when the
    navigation has its first DVDM solution (relative navigation).
    """

    screen_separation_s: float = positive()
    """[s] aerodynamic-screen (AS) separation."""
    gear_deploy_s: float = positive()
    """[s] landing-gear deployment."""
    damping_s: float = positive()
    """[s] C_1 damping starts (paper: 5 s after the AS separation)."""
    dvdm_on_s: float = positive()
    """[s] DVDM switched to measurement mode."""

    def __post_init__(self) -> None:
        times = (self.screen_separation_s, self.gear_deploy_s, self.damping_s, self.dvdm_on_s)
        if any(b < a for a, b in zip(times, times[1:])):
            raise ConfigError("cyclogram", "times must not decrease from ip = 1 to ip = 5")

    @property
    def times_s(self) -> tuple[float, float, float, float]:
        """[s] start of ip = 2, 3, 4, 5 after parachute deployment."""
        return (self.screen_separation_s, self.gear_deploy_s, self.damping_s, self.dvdm_on_s)


@dataclass(frozen=True)
class GainSet:
    """Every tunable number of the onboard software."""

    name: str
    vertical: VerticalGains
    drives: DriveLimits
    segment9: SegmentGains
    segment10: SegmentGains
    segment11: SegmentGains
    horizontal: HorizontalGains
    lte: LteGains
    damping: DampingGains
    cyclogram: Cyclogram

    def segment(self, ip: int) -> SegmentGains:
        """Return the settings of segment ``ip`` (9, 10 or 11)."""
        return {9: self.segment9, 10: self.segment10, 11: self.segment11}[ip]

    def with_values(self, **changes: float) -> GainSet:
        """Return a copy with dotted fields changed (``segment10.s_vr_rad_per_m_s=0.2``)."""
        out = self
        for dotted, value in changes.items():
            table, field = dotted.split(".")
            out = replace(out, **{table: replace(getattr(out, table), **{field: value})})
        return out

    def save(self, path: str | Path, header: str = "") -> None:
        """Write the gain set to TOML atomically (the file :func:`load_gains` reads)."""
        tomlio.dump(self, path, header)


def gains_dir() -> Path:
    """Return the folder of the committed gain sets (``results/gains/``, package data)."""
    return Path(str(resources.files("marsbrake.gains")))


PAPER_GAINS = "paper.toml"


def installed_gains() -> dict[str, Path]:
    """Return the installed gain sets (``results/gains/*.toml``) by name, the paper set first."""
    paths = sorted(gains_dir().glob("*.toml"), key=lambda p: (p.name != PAPER_GAINS, p.name))
    return {p.stem: p for p in paths}


def is_gains_name(value: str | Path) -> bool:
    """Return True for a bare set name: a string without a path separator and not ``*.toml``."""
    if not isinstance(value, str) or not value or value.endswith(".toml"):
        return False
    return not any(sep and sep in value for sep in ("/", os.sep, os.altsep))


def gains_path(value: str | Path) -> Path:
    """Return the file of a gain set given by installed name (``"tuned"``) or by path.

    Raises
    ------
    ConfigError
        A bare name that is no installed set (key ``gains``; the installed names listed).
    """
    if not is_gains_name(value):
        return Path(value)
    sets = installed_gains()
    if value not in sets:
        raise ConfigError("gains", f"no installed gain set {value!r} (installed: "
                          f"{', '.join(sets) or 'none'}; a file needs a '/' or '.toml')")
    return sets[value]


def load_gains(path: str | Path | None = None) -> GainSet:
    """Load a gain set: an installed one by name (``"paper"``, ``"tuned"``) or a TOML file.

    Parameters
    ----------
    path
        A bare name (no path separator, no ``.toml``) is ``results/gains/NAME.toml``; anything
        else is a file path; None is the paper set.
    """
    return tomlio.load(GainSet, gains_dir() / PAPER_GAINS if path is None else gains_path(path))
