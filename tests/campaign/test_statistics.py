"""Statistics of a campaign: Clopper-Pearson bound, percentiles, failures, digest."""

import dataclasses
import math

import numpy as np
import pytest
from scipy import stats
from scipy.optimize import brentq

from marsbrake.sim.campaign.statistics import (
    clopper_pearson_lower,
    failures_by_cause,
    outcome_sha256,
    percentiles,
    rows_sha256,
    summarize,
    worst_cases,
)
from marsbrake.sim.outcome import CaseOutcome, TouchdownLimits, judge, make_outcome

EXPECTED = {
    # 852 cases without a failure give 0.9973 at 90 % (one-sided); = 0.1 ** (1 / 852)
    "cp_852_852": 0.9973,
    # k = n - 1 = 99 of 100: root of P(X >= 99 | p) = 100 p^99 - 99 p^100 = 0.1 (bisection, by
    # hand: scipy.optimize.brentq to 1e-15), independent of the beta quantile
    "cp_99_100": 0.961660502504613,
    # numpy linear interpolation over 1..100: rank p/100 * 99, value rank + 1
    "p50_1_100": 50.5, "p99_1_100": 99.01, "p9973_1_100": 99.7327,
}


def test_clopper_pearson_852_of_852():
    lb = clopper_pearson_lower(852, 852, 0.9)
    assert round(lb, 4) == EXPECTED["cp_852_852"]
    assert lb == pytest.approx(0.1 ** (1 / 852), abs=1e-12)


def test_clopper_pearson_k_n_minus_1_closed_form_and_binomtest():
    lb = clopper_pearson_lower(99, 100, 0.9)
    assert lb == pytest.approx(EXPECTED["cp_99_100"], abs=1e-12)
    root = brentq(lambda p: 100 * p**99 - 99 * p**100 - 0.1, 0.5, 1.0, xtol=1e-15)
    assert lb == pytest.approx(root, abs=1e-12)
    ci = stats.binomtest(99, 100, alternative="greater").proportion_ci(0.9, method="exact")
    assert lb == pytest.approx(ci.low, abs=1e-9)


def test_clopper_pearson_edges():
    assert clopper_pearson_lower(0, 10) == 0.0
    # the bound is below the point estimate and rises with the confidence falling
    assert clopper_pearson_lower(90, 100, 0.9) < 0.9 < clopper_pearson_lower(90, 100, 0.1) + 0.1
    with pytest.raises(ValueError):
        clopper_pearson_lower(11, 10)


def _outcomes(n=100):
    return [make_outcome(i, TouchdownLimits(), vertical_speed_m_s=float(i + 1),
                         horizontal_speed_m_s=0.5, tilt_deg=1.0, fuel_kg=50.0, fuel_fraction=0.03,
                         withdrawal_m=100.0 - i, max_tilt_deg=10.0,
                         max_chamber_thrust_difference_N=100.0, mode_times_s={9: 0.0, 10: 5.0})
            for i in range(n)]


def test_percentiles_known_values():
    p = percentiles(_outcomes())["vertical_speed_m_s"]
    assert list(p) == ["50", "99", "99.73"]
    assert p["50"] == pytest.approx(EXPECTED["p50_1_100"])
    assert p["99"] == pytest.approx(EXPECTED["p99_1_100"])
    assert p["99.73"] == pytest.approx(EXPECTED["p9973_1_100"])


def test_failures_and_worst_cases_and_summary():
    outs = _outcomes()
    # vertical speeds 1..100 m/s: cases 3..99 broke the 3 m/s limit
    assert failures_by_cause(outs) == {"hard-landing": 97}
    outs.append(CaseOutcome.failed(100, "exception: ValueError: boom\nsecond line"))
    assert outs[-1].cause == "exception: ValueError: boom second line"
    assert failures_by_cause(outs) == {"exception": 1, "hard-landing": 97}
    worst = worst_cases(outs, k=2)
    vs = [w for w in worst if w["quantity"] == "vertical_speed_m_s"]
    assert [w["case_id"] for w in vs] == [99, 98]
    wd = [w for w in worst if w["quantity"] == "withdrawal_m"]
    assert [w["case_id"] for w in wd] == [99, 98]  # the smallest withdrawal is the worst
    s = summarize(outs)
    assert (s.n_cases, s.n_success) == (101, 3)
    assert s.success_lower_bound_90 == pytest.approx(clopper_pearson_lower(3, 101))
    d = s.to_dict()
    # the failed case has no touchdown (NaN): the percentiles are over the 100 others
    assert d["percentiles"]["vertical_speed_m_s"]["50"] == pytest.approx(EXPECTED["p50_1_100"])


def test_digest_ignores_order_and_wall_time_but_not_values():
    outs = _outcomes(10)
    ref = outcome_sha256(outs)
    shuffled = [dataclasses.replace(o, wall_time_s=1.0 + o.case_id) for o in reversed(outs)]
    assert outcome_sha256(shuffled) == ref
    nudged = list(outs)
    nudged[4] = dataclasses.replace(outs[4], tilt_deg=outs[4].tilt_deg + 1e-12)
    assert outcome_sha256(nudged) == ref  # a platform's last bits, below the 1e-5 grid
    assert rows_sha256(nudged) != rows_sha256(outs)  # the bit-exact digest sees them
    nudged[4] = dataclasses.replace(outs[4], tilt_deg=outs[4].tilt_deg + 1e-4)
    assert outcome_sha256(nudged) != ref
    # a report-only quantity (the navigation's error at contact) is not an outcome it judges
    other = dataclasses.replace(outs[4], nav_velocity_error_m_s=0.123)
    assert outcome_sha256([*outs[:4], other, *outs[5:]]) == ref


def test_judge_limits_and_causes():
    lim = TouchdownLimits()
    unjudged = dataclasses.replace(lim, check_withdrawal=False)
    ok = judge(unjudged, 2.9, 1.9, 6.9, 0.069, 10.0)
    assert ok.cause == "" and not ok.pass_withdrawal  # reported, not judged
    assert judge(lim, 3.1, 1.0, 1.0, 0.05, 100.0).cause == "hard-landing"
    assert judge(lim, 2.0, 2.1, 1.0, 0.05, 100.0).cause == "horizontal-speed"
    assert judge(lim, 2.0, 1.0, 7.5, 0.05, 100.0).cause == "tip-over"
    assert judge(lim, 2.0, 1.0, 1.0, 0.08, 100.0).cause == "fuel-budget"
    assert judge(lim, 2.0, 1.0, 1.0, 0.05, 79.0).cause == "withdrawal"
    assert judge(lim, math.nan, 1.0, 1.0, 0.05, 100.0).cause == "non-finite"


def test_row_round_trip_is_exact():
    o = dataclasses.replace(_outcomes(3)[2], tilt_deg=np.pi / 3, faults="lte-stuck=3",
                            wall_time_s=0.25)
    back = CaseOutcome.from_row(o.to_row())
    assert back.to_row() == o.to_row()  # NaN != NaN: compare the exact text
    assert math.isnan(back.wall_time_s)
    assert back.tilt_deg == np.pi / 3 and math.isnan(back.t_ip6_s) and back.t_ip10_s == 5.0
