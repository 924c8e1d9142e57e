"""The outcome of one landing case, the touchdown limits, and the judgement against them.

The limits are defined once, in :class:`TouchdownLimits` (docs/design.md, paper sec. 3). A case's
cause of failure is either a flight cause the simulator reports (:data:`FLIGHT_CAUSES`: the
vehicle did not land properly) or, for a vehicle that landed, the first broken limit in the
order of :data:`LIMIT_CAUSES`. Failed cases are kept and counted, never dropped.

The touchdown check judges the *magnitude* of the contact speed: a vehicle that meets the ground
moving up is not a soft landing. A flight whose vertical speed at "contact" points up never
descended onto the ground (a start that climbs, a run that ends at once): it fails with cause
``"no-descent"``, whatever its other values.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from marsbrake import tomlio

# a landed case broke a limit; first broken one wins, in this order
LIMIT_CAUSES = ("hard-landing", "tip-over", "horizontal-speed", "fuel-budget", "withdrawal")
# the simulator reports these; "exception: <type>: <message>" is set by the campaign runner
FLIGHT_CAUSES = ("fuel-exhausted", "dvdm-induced", "non-finite", "timeout", "exception",
                 "no-descent", "tipped-over", "imu-lost")
CAUSES = LIMIT_CAUSES + FLIGHT_CAUSES
MODE_TIMES = ("t_ip6_s", "t_ip7_s", "t_ip8_s", "t_ip9_s", "t_ip10_s", "t_ip11_s")
TOUCHDOWN_QUANTITIES = (
    "vertical_speed_m_s", "horizontal_speed_m_s", "tilt_deg", "fuel_kg", "withdrawal_m",
)


@dataclass(frozen=True)
class TouchdownLimits:
    """The landing-gear and mission limits at touchdown (docs/design.md table, paper sec. 3).

    The withdrawal is judged where the horizontal-speed program flies it: the drift at loop
    closure below Vn_min (above it the drift itself carries the lander clear) and an engine-start
    forecast that left t_max_s for it (``gnc.control.c3_start``); ``check_withdrawal`` False
    never judges it.
    """

    vertical_speed_max_m_s: float = tomlio.positive(3.0, range=(0.1, 100.0))
    horizontal_speed_max_m_s: float = tomlio.positive(2.0, range=(0.1, 100.0))
    tilt_max_deg: float = tomlio.positive(7.0, range=(0.1, 90.0))
    fuel_fraction_max: float = tomlio.positive(0.07, range=(1e-3, 1.0))
    """[-] propellant burnt over the mass at the start of the flight (paper sec. 3.2.1)."""
    withdrawal_min_m: float = tomlio.nonnegative(80.0, range=(0.0, 1e4))
    check_withdrawal: bool = True


@dataclass(frozen=True)
class LimitChecks:
    """Pass flags of each limit and the first cause of failure (``""`` when all pass)."""

    pass_vertical_speed: bool
    pass_horizontal_speed: bool
    pass_tilt: bool
    pass_fuel: bool
    pass_withdrawal: bool
    cause: str


def judge(limits: TouchdownLimits, vertical_speed_m_s: float, horizontal_speed_m_s: float,
          tilt_deg: float, fuel_fraction: float, withdrawal_m: float) -> LimitChecks:
    """Check touchdown values against ``limits``; a NaN value fails its limit.

    Parameters
    ----------
    limits
        The limits.
    vertical_speed_m_s
        [m/s] vertical contact speed, down positive; its magnitude is judged, and an upward
        value (negative) is the flight cause ``"no-descent"``.
    horizontal_speed_m_s
        [m/s] horizontal contact speed (its magnitude is judged).
    tilt_deg
        [deg] angle of the longitudinal axis from the vertical at contact.
    fuel_fraction
        [-] propellant burnt / the mass at the start of the flight.
    withdrawal_m
        [m] distance from the separation point (reported always, judged only when
        ``limits.check_withdrawal``).

    Returns
    -------
    LimitChecks
        Flags and the first broken limit in :data:`LIMIT_CAUSES` order.
    """
    flags = (
        abs(vertical_speed_m_s) <= limits.vertical_speed_max_m_s,
        abs(tilt_deg) <= limits.tilt_max_deg,
        abs(horizontal_speed_m_s) <= limits.horizontal_speed_max_m_s,
        fuel_fraction <= limits.fuel_fraction_max,
        withdrawal_m >= limits.withdrawal_min_m,
    )
    judged = flags[:4] + ((flags[4],) if limits.check_withdrawal else ())
    cause = next((c for c, ok in zip(LIMIT_CAUSES, judged) if not ok), "")
    finite = all(math.isfinite(v) for v in (vertical_speed_m_s, horizontal_speed_m_s, tilt_deg,
                                            fuel_fraction))
    if not finite:
        cause = "non-finite"
    elif vertical_speed_m_s < 0.0:
        cause = "no-descent"
    return LimitChecks(flags[0], flags[2], flags[1], flags[3], flags[4], cause)


@dataclass(frozen=True)
class CaseOutcome:
    """One case of a campaign: touchdown values, mode times, limit flags, cause.

    Attributes
    ----------
    case_id
        Index of the case (its seed is ``case_seed(seed, case_id)``).
    success
        True when the case landed within every judged limit.
    cause
        ``""`` on success, else one of :data:`CAUSES` (``"exception: ..."`` with its message).
    vertical_speed_m_s, horizontal_speed_m_s, tilt_deg
        Touchdown values: contact speeds [m/s] and axis tilt from the vertical [deg].
    fuel_kg, fuel_fraction
        Propellant burnt from the start of the flight to its end [kg] (warm-up, braking and
        stabilisation engines, the tail-off after "Stop"), and that over the mass at the start
        of the flight (paper sec. 3.2.1: "of the initial mass").
    withdrawal_m
        [m] horizontal distance of the touchdown point from the separation point.
    max_tilt_deg, max_chamber_thrust_difference_N
        Flight maxima: tilt [deg] and |P1 - P3|, |P2 - P4| chamber thrust difference [N].
    t_ip6_s ... t_ip11_s
        [s] from separation, time the mode ip was entered; NaN when not reached.
    pass_vertical_speed ... pass_withdrawal
        Each limit's flag (withdrawal reported even when it is not judged).
    withdrawal_judged
        The withdrawal limit was judged (the paper requires the manoeuvre).
    resting_tilt_deg, engine_stop_s
        [deg] tilt where the lander came to rest; [s] from first contact to the engine "Stop".
    nav_velocity_error_m_s, nav_height_error_m, nav_attitude_error_deg
        The navigation's errors at first contact (velocity norm, height above the ground,
        attitude angle).
    separation_height_m
        [m] true height of the centre of mass above the ground's origin at the separation
        command (NaN: never separated).
    faults
        :meth:`sim.campaign.faults.FaultDraw.as_record` of the case.
    wall_time_s
        [s] wall time of the case; not in ``cases.csv`` nor in the digest (it is not
        reproducible), stored in ``timing.csv``.
    """

    case_id: int
    success: bool
    cause: str
    vertical_speed_m_s: float = math.nan
    horizontal_speed_m_s: float = math.nan
    tilt_deg: float = math.nan
    fuel_kg: float = math.nan
    fuel_fraction: float = math.nan
    withdrawal_m: float = math.nan
    max_tilt_deg: float = math.nan
    max_chamber_thrust_difference_N: float = math.nan
    t_ip6_s: float = math.nan
    t_ip7_s: float = math.nan
    t_ip8_s: float = math.nan
    t_ip9_s: float = math.nan
    t_ip10_s: float = math.nan
    t_ip11_s: float = math.nan
    pass_vertical_speed: bool = False
    pass_horizontal_speed: bool = False
    pass_tilt: bool = False
    pass_fuel: bool = False
    pass_withdrawal: bool = False
    withdrawal_judged: bool = False
    resting_tilt_deg: float = math.nan
    engine_stop_s: float = math.nan
    nav_velocity_error_m_s: float = math.nan
    nav_height_error_m: float = math.nan
    nav_attitude_error_deg: float = math.nan
    separation_height_m: float = math.nan
    faults: str = ""
    wall_time_s: float = math.nan

    @property
    def cause_category(self) -> str:
        """The cause without its detail (``"exception"`` for ``"exception: ValueError: ..."``)."""
        return self.cause.split(":", 1)[0]

    def to_row(self) -> dict[str, str]:
        """Return the CSV row (exact: floats as ``repr``, flags as 0/1), without wall time."""
        row = {}
        for name, kind in _CSV_TYPES.items():
            value = getattr(self, name)
            if kind is bool:
                row[name] = str(int(value))
            elif kind is float:
                row[name] = repr(float(value))  # repr round-trips exactly
            else:
                row[name] = str(value)
        return row

    @classmethod
    def from_row(cls, row: dict[str, str]) -> CaseOutcome:
        """Inverse of :meth:`to_row` (``wall_time_s`` is NaN); raises ValueError on a bad row."""
        kwargs = {}
        for name, kind in _CSV_TYPES.items():
            text = row[name]
            if text is None:
                raise ValueError(f"missing column {name}")
            if kind is bool:
                if text not in ("0", "1"):
                    raise ValueError(f"{name}: {text!r} is not 0 or 1")
                kwargs[name] = text == "1"
            else:
                kwargs[name] = kind(text)
        return cls(**kwargs)

    @classmethod
    def failed(cls, case_id: int, cause: str, faults: str = "") -> CaseOutcome:
        """Return the outcome of a case that produced no touchdown (e.g. it raised)."""
        return cls(case_id=case_id, success=False, cause=_one_line(cause), faults=faults)


def make_outcome(case_id: int, limits: TouchdownLimits, *, vertical_speed_m_s: float,
                 horizontal_speed_m_s: float, tilt_deg: float, fuel_kg: float,
                 fuel_fraction: float, withdrawal_m: float, max_tilt_deg: float,
                 max_chamber_thrust_difference_N: float,
                 mode_times_s: dict[int, float] | None = None, flight_cause: str = "",
                 faults: str = "", withdrawal_judged: bool = False, **extra: float
                 ) -> CaseOutcome:
    """Judge a flight and build its :class:`CaseOutcome`.

    ``flight_cause`` (one of :data:`FLIGHT_CAUSES`, ``""`` if it landed) takes precedence over
    a broken limit; ``mode_times_s`` maps ip to the time [s from separation] it was entered
    (only ip 6..11 are recorded); the withdrawal is judged when ``limits.check_withdrawal`` and
    ``withdrawal_judged``; ``extra`` are the report-only fields (``resting_tilt_deg``, ...).
    """
    if flight_cause and flight_cause.split(":", 1)[0] not in FLIGHT_CAUSES:
        raise ValueError(f"unknown flight cause {flight_cause!r} (known: {FLIGHT_CAUSES})")
    judged = bool(limits.check_withdrawal and withdrawal_judged)
    checks = judge(dataclasses.replace(limits, check_withdrawal=judged), vertical_speed_m_s,
                   horizontal_speed_m_s, tilt_deg, fuel_fraction, withdrawal_m)
    cause = flight_cause or checks.cause
    times = {f"t_ip{ip}_s": float(t) for ip, t in (mode_times_s or {}).items()
             if f"t_ip{ip}_s" in MODE_TIMES}
    return CaseOutcome(
        case_id=case_id, success=cause == "", cause=_one_line(cause),
        vertical_speed_m_s=float(vertical_speed_m_s),
        horizontal_speed_m_s=float(horizontal_speed_m_s), tilt_deg=float(tilt_deg),
        fuel_kg=float(fuel_kg), fuel_fraction=float(fuel_fraction),
        withdrawal_m=float(withdrawal_m), max_tilt_deg=float(max_tilt_deg),
        max_chamber_thrust_difference_N=float(max_chamber_thrust_difference_N),
        pass_vertical_speed=checks.pass_vertical_speed,
        pass_horizontal_speed=checks.pass_horizontal_speed, pass_tilt=checks.pass_tilt,
        pass_fuel=checks.pass_fuel, pass_withdrawal=checks.pass_withdrawal,
        withdrawal_judged=judged, faults=faults, **times, **extra,
    )


def _one_line(text: str, limit: int = 300) -> str:
    """Keep a cause on one CSV line and short."""
    text = " ".join(str(text).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


_HINTS = {"int": int, "bool": bool, "str": str, "float": float}
_CSV_TYPES = {f.name: _HINTS[f.type] for f in dataclasses.fields(CaseOutcome)
              if f.name != "wall_time_s"}
CSV_FIELDS = tuple(_CSV_TYPES)
