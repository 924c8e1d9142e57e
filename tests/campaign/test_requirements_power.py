"""The verification's sizes and their power: what a campaign of the requirements file can show.

Expected values, each computed a second way here (binomial sums with ``math.comb``, no scipy):

* 2,000 cases of a 0.99-at-90 % class hold with at most 13 failures, and a set failing at
  0.73 % holds there with probability 0.40 (docs/tuning.md, "The re-tune from the paper set,
  chamber-weak first": the figures that raised the size);
* the shipped fault classes take 5,000 cases, the fewest thousands with which a set failing at
  0.6 % holds with probability at least 0.95 (``sim/data/requirements.toml``'s rule): 40
  failures hold, power 0.968;
* the clean class, 0.9995 at 90 % on 10,000 cases, holds with at most 1 failure;
* a set failing at exactly the allowed rate holds with probability at most ``1 - confidence``
  at every size: the Clopper-Pearson bound's guarantee.
"""

from __future__ import annotations

import math

import pytest

from marsbrake.sim.campaign.requirements import (
    CLEAN,
    ClassRequirement,
    failures_allowed,
    load_requirements,
)

EXPECTED = {
    "allowed_2000": 13, "power_2000_at_0.73%": 0.40,
    "fault_cases": 5000, "allowed_5000": 40, "power_5000_at_0.6%": 0.968,
    "clean_cases": 10000, "allowed_clean": 1,
}


def binomial_cdf(k: int, n: int, p: float) -> float:
    """P(X <= k) for X ~ Binomial(n, p), summed term by term (independent of scipy)."""
    return sum(math.comb(n, j) * p**j * (1.0 - p) ** (n - j) for j in range(k + 1))


def allowed_by_sum(n: int, probability: float, confidence: float) -> int:
    """Most failures f whose bound shows ``probability``: P(F <= f | n, 1 - p) <= 1 - c.

    The one-sided Clopper-Pearson bound of n - f successes is at least ``probability``
    exactly when a set at that probability would show f or fewer failures with probability at
    most ``1 - confidence``.
    """
    f = -1
    while binomial_cdf(f + 1, n, 1.0 - probability) <= 1.0 - confidence:
        f += 1
    return f


def test_the_allowed_failures_are_the_binomial_tails():
    assert failures_allowed(2000, 0.99, 0.9) == allowed_by_sum(2000, 0.99, 0.9) \
        == EXPECTED["allowed_2000"]
    assert failures_allowed(5000, 0.99, 0.9) == allowed_by_sum(5000, 0.99, 0.9) \
        == EXPECTED["allowed_5000"]
    assert failures_allowed(10000, 0.9995, 0.9) == allowed_by_sum(10000, 0.9995, 0.9) \
        == EXPECTED["allowed_clean"]
    assert failures_allowed(200, 0.9995, 0.9) == -1  # 200 of 200 cannot show 0.9995


def test_the_power_is_the_binomial_sum():
    req = ClassRequirement(0.99, 0.9, 2000)
    assert req.pass_probability(0.0073) == pytest.approx(EXPECTED["power_2000_at_0.73%"],
                                                         abs=0.005)
    assert req.pass_probability(0.0073) == pytest.approx(binomial_cdf(13, 2000, 0.0073),
                                                         rel=1e-9)


def test_the_shipped_sizes_follow_the_files_rule():
    req = load_requirements()
    assert req.classes[CLEAN].cases == EXPECTED["clean_cases"]
    assert req.classes[CLEAN].failures_allowed == EXPECTED["allowed_clean"]
    for name, cls in req.classes.items():
        if name == CLEAN:
            continue
        assert cls.cases == EXPECTED["fault_cases"], name
        power = binomial_cdf(cls.failures_allowed, cls.cases, 0.006)
        assert power == pytest.approx(EXPECTED["power_5000_at_0.6%"], abs=0.0005)
        assert cls.pass_probability(0.006) == pytest.approx(power, rel=1e-9)
        fewer = ClassRequirement(cls.probability, cls.confidence, cls.cases - 1000)
        assert fewer.pass_probability(0.006) < 0.95 <= power, name  # the fewest thousands


@pytest.mark.parametrize("n", [230, 2000, 5000, 10000])
def test_a_set_at_the_allowed_rate_holds_at_most_one_time_in_ten(n):
    req = ClassRequirement(0.99, 0.9, n)
    assert req.pass_probability(0.01) <= 0.1
