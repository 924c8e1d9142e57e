"""Campaign statistics the studies tabulate (pure functions of the outcomes; no plotting)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from marsbrake.sim.campaign.statistics import clopper_pearson_lower, failures_by_cause
from marsbrake.sim.outcome import CaseOutcome

# quantity -> (column label, larger is worse); the withdrawal's bad tail is the small one
TAIL_QUANTITIES = {
    "vertical_speed_m_s": ("vertical [m/s]", True),
    "horizontal_speed_m_s": ("horizontal [m/s]", True),
    "tilt_deg": ("tilt [deg]", True),
    "max_tilt_deg": ("max tilt [deg]", True),
    "fuel_kg": ("fuel [kg]", True),
    "withdrawal_m": ("withdrawal (judged) [m]", False),
    "separation_height_m": ("separation height [m]", False),
}
TAIL_PERCENT = 99.73


def tail(outcomes: Sequence[CaseOutcome], name: str, larger_is_worse: bool) -> float:
    """p99.73 (or p0.27 when smaller is worse) over the finite values; NaN when none.

    The withdrawal counts only where it was judged (the paper requires the manoeuvre there).
    """
    v = np.array([getattr(o, name) for o in outcomes
                  if name != "withdrawal_m" or o.withdrawal_judged], dtype=float)
    v = v[np.isfinite(v)]
    if not v.size:
        return math.nan
    return float(np.percentile(v, TAIL_PERCENT if larger_is_worse else 100.0 - TAIL_PERCENT))


def campaign_row(outcomes: Sequence[CaseOutcome]) -> dict[str, Any]:
    """Success, its Clopper-Pearson 90 % lower bound, fuel mean/p99, tails, failure causes."""
    n = len(outcomes)
    k = sum(o.success for o in outcomes)
    fuel = np.array([o.fuel_kg for o in outcomes], dtype=float)
    fuel = fuel[np.isfinite(fuel)]
    row: dict[str, Any] = {
        "n_cases": n, "n_success": k, "success_rate": k / n if n else math.nan,
        "lower_bound_90": clopper_pearson_lower(k, n, 0.9) if n else math.nan,
        "fuel_mean_kg": float(fuel.mean()) if fuel.size else math.nan,
        "fuel_p99_kg": float(np.percentile(fuel, 99)) if fuel.size else math.nan,
    }
    for name, (_, worse) in TAIL_QUANTITIES.items():
        row[f"tail_{name}"] = tail(outcomes, name, worse)
    heights = [o.separation_height_m for o in outcomes if math.isfinite(o.separation_height_m)]
    row["separation_height_min_m"] = min(heights) if heights else math.nan
    row["failures"] = failures_by_cause(outcomes)
    return row


def failures_text(failures: dict[str, int]) -> str:
    """``cause k, cause k`` (``none`` when empty)."""
    return ", ".join(f"{c} {k}" for c, k in failures.items()) or "none"


STAT_HEADERS = ["landed", "90 % lower bound", "fuel mean [kg]", "fuel p99 [kg]",
                *[f"{'p0.27' if not w else 'p99.73'} {label}"
                  for label, w in TAIL_QUANTITIES.values()], "least separation height [m]",
                "failures by cause"]


def stat_cells(row: dict[str, Any]) -> list[Any]:
    """Return the table cells of :func:`campaign_row` in the order of :data:`STAT_HEADERS`."""
    return [f"{row['n_success']}/{row['n_cases']}", row["lower_bound_90"], row["fuel_mean_kg"],
            row["fuel_p99_kg"], *[row[f"tail_{n}"] for n in TAIL_QUANTITIES],
            row["separation_height_min_m"], failures_text(row["failures"])]
