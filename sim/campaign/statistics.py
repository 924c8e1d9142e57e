"""Campaign statistics: success rate with its Clopper-Pearson bound, percentiles, worst cases.

Everything here is a pure function of the case outcomes, so it can be recomputed from a run
directory's ``cases.csv`` alone.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import stats

from ..outcome import MODE_TIMES, TOUCHDOWN_QUANTITIES, CaseOutcome

PERCENTILES = (50.0, 99.0, 99.73)
# for each touchdown quantity, whether a larger value is worse
_LARGER_IS_WORSE = {"vertical_speed_m_s": True, "horizontal_speed_m_s": True, "tilt_deg": True,
                    "fuel_kg": True, "withdrawal_m": False}


def clopper_pearson_lower(k: int, n: int, confidence: float = 0.9) -> float:
    """Exact one-sided Clopper-Pearson lower bound of a success probability.

    The largest ``p`` with ``P(X >= k | n, p) <= 1 - confidence``, i.e. the
    ``(1 - confidence)`` quantile of Beta(k, n - k + 1); 0 when ``k == 0``.
    With ``k == n`` it is ``(1 - confidence) ** (1 / n)``: 852/852 at 90 % gives 0.9973.
    """
    if not 0 <= k <= n or n <= 0:
        raise ValueError(f"need 0 <= k <= n and n > 0, got k={k}, n={n}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be within (0, 1), got {confidence}")
    if k == 0:
        return 0.0
    return float(stats.beta.ppf(1.0 - confidence, k, n - k + 1))


def percentiles(outcomes: Sequence[CaseOutcome],
                quantities: Sequence[str] = TOUCHDOWN_QUANTITIES,
                q: Sequence[float] = PERCENTILES) -> dict[str, dict[str, float]]:
    """Percentiles of each quantity over the cases with a finite value (failed ones included).

    Keys are the percentile as written (``"50"``, ``"99"``, ``"99.73"``); NaN when no case has a
    finite value. NumPy's default (linear) interpolation.
    """
    out: dict[str, dict[str, float]] = {}
    for name in quantities:
        values = np.array([getattr(o, name) for o in outcomes], dtype=float)
        values = values[np.isfinite(values)]
        out[name] = {f"{p:g}": float(np.percentile(values, p)) if values.size else math.nan
                     for p in q}
    return out


def failures_by_cause(outcomes: Iterable[CaseOutcome]) -> dict[str, int]:
    """Count the failed cases by cause category, sorted by name."""
    counts = Counter(o.cause_category for o in outcomes if not o.success)
    return dict(sorted(counts.items()))


def worst_cases(outcomes: Sequence[CaseOutcome], k: int = 3,
                quantities: Sequence[str] = TOUCHDOWN_QUANTITIES) -> list[dict]:
    """Return the ``k`` worst cases of each touchdown quantity (ties: lower case id first).

    Returns
    -------
    list of dict
        ``{"quantity", "rank", "case_id", "value", "cause"}``; re-fly one with
        ``marsbrake simulate --replay RUN_DIR CASE_ID``.
    """
    rows = []
    for name in quantities:
        sign = -1.0 if _LARGER_IS_WORSE[name] else 1.0
        finite = [o for o in outcomes if math.isfinite(getattr(o, name))]
        finite.sort(key=lambda o: (sign * getattr(o, name), o.case_id))
        for rank, o in enumerate(finite[:k], start=1):
            rows.append({"quantity": name, "rank": rank, "case_id": o.case_id,
                         "value": getattr(o, name), "cause": o.cause})
    return rows


DIGEST_RESOLUTION = {
    "vertical_speed_m_s": 1e-5, "horizontal_speed_m_s": 1e-5, "tilt_deg": 1e-5,
    "fuel_kg": 1e-5, "withdrawal_m": 1e-5, "max_tilt_deg": 1e-5, "separation_height_m": 1e-5,
    **{name: 1e-5 for name in MODE_TIMES},
}
"""Judged quantities of the outcome digest and the grid each is rounded to (SI, degrees).

Coarse enough that the last bits a platform's libm or BLAS kernel gives (about 1e-13 here) do
not reach the digest, fine enough that any change a loop makes does; quantities a landing
reports but is not judged on (the navigation's error, the time on the legs) are left out."""
DIGEST_DISCRETE = ("case_id", "success", "cause", "pass_vertical_speed", "pass_horizontal_speed",
                   "pass_tilt", "pass_fuel", "pass_withdrawal", "withdrawal_judged", "faults")


def outcome_sha256(outcomes: Iterable[CaseOutcome]) -> str:
    """Digest of what the cases gave: a function of the judged outcomes alone.

    Sorted by case id: the discrete outcome (:data:`DIGEST_DISCRETE`: success, cause, limit
    flags, faults) and the judged quantities rounded to :data:`DIGEST_RESOLUTION`. Wall time is
    excluded: the digest is the same for any number of workers, any back end and any machine
    that flies the same loop (:func:`rows_sha256` is the bit-exact one of this machine).
    """
    rows = []
    for o in sorted(outcomes, key=lambda o: o.case_id):
        row: list[object] = [getattr(o, name) for name in DIGEST_DISCRETE]
        for name, grid in DIGEST_RESOLUTION.items():
            value = getattr(o, name)
            row.append("nan" if math.isnan(value) else round(value / grid))
        rows.append(row)
    return hashlib.sha256(json.dumps(rows).encode()).hexdigest()


def rows_sha256(outcomes: Iterable[CaseOutcome]) -> str:
    """Bit-exact digest of every field of every case (``cases.csv`` rows, sorted by case id).

    What an exact change of the loop (a faster kernel) must keep on one machine; floats are
    written with ``repr``, so one ulp anywhere moves it.
    """
    rows = [list(o.to_row().values()) for o in sorted(outcomes, key=lambda o: o.case_id)]
    return hashlib.sha256(json.dumps(rows).encode()).hexdigest()


@dataclass(frozen=True)
class CampaignStatistics:
    """What a campaign's JSON reports (without timing; the runner adds it)."""

    n_cases: int
    n_success: int
    success_rate: float
    success_lower_bound_90: float
    percentiles: dict[str, dict[str, float]]
    failures: dict[str, int]
    worst_cases: list[dict]
    outcome_sha256: str
    rows_sha256: str

    def to_dict(self) -> dict:
        """Return a JSON-ready dict (NaN as null)."""
        return json_safe(dict(self.__dict__))


def summarize(outcomes: Sequence[CaseOutcome], worst_k: int = 3) -> CampaignStatistics:
    """Compute every statistic of a campaign from its outcomes."""
    n = len(outcomes)
    k = sum(o.success for o in outcomes)
    return CampaignStatistics(
        n_cases=n, n_success=k, success_rate=k / n if n else math.nan,
        success_lower_bound_90=clopper_pearson_lower(k, n, 0.9) if n else math.nan,
        percentiles=percentiles(outcomes), failures=failures_by_cause(outcomes),
        worst_cases=worst_cases(outcomes, worst_k), outcome_sha256=outcome_sha256(outcomes),
        rows_sha256=rows_sha256(outcomes),
    )


def json_safe(value: Any) -> Any:
    """Return ``value`` with every non-finite float (nested in dicts, lists) as None (JSON null)."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    return value
