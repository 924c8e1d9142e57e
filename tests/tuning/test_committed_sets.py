"""Every committed gain set flies holdout cases against the requirements file (issue 24).

The default run flies each set in ``results/gains/`` on 1,000 clean holdout cases and 300 per
fault class (the slice of that set and the code: nobody chose them), judged against the shipped
requirements' limits. These sizes cannot *show* the requirements (4,605 clean cases can); what
they can do is reject a set whose failure rate is far above them: a class fails this test when
its failures would occur with probability below ``ALPHA`` if the set met its requirement
exactly (binomial tail, a second computation beside scipy's). Behind ``slow``: the full
verification, ``marsbrake verify FILE`` with its defaults, must say "verified".
"""

from __future__ import annotations

import math

import pytest
from scipy import stats

from marsbrake.gnc.gains import gains_dir, load_gains
from marsbrake.sim.campaign import CampaignConfig, run_campaign
from marsbrake.sim.campaign.requirements import CLEAN, judge_class, load_requirements
from marsbrake.sim.campaign.run import campaign_backend
from marsbrake.sim.campaign.seeds import HOLDOUT
from marsbrake.studies.cli import main
from marsbrake.tuning.verification import gains_holdout_slice

EXPECTED = {
    "n_clean": 1000, "n_fault": 300,
    # the requirements file: clean 0.9995, each fault class 0.99 (sim/data/requirements.toml)
    "p_clean": 0.9995, "p_fault": 0.99,
    # largest failure counts that a set meeting its requirement shows with probability >= ALPHA:
    # P(X >= 5 | 1000, 5e-4) = 1.7e-4 < 1e-3 <= P(X >= 4) = 1.8e-3; P(X >= 11 | 300, 0.01) =
    # 2.6e-4 < 1e-3 <= P(X >= 10) = 1.0e-3
    "k_max_clean": 4, "k_max_fault": 10,
}
ALPHA = 1e-3
GAIN_FILES = sorted(gains_dir().glob("*.toml"))


def binomial_tail(k: int, n: int, p: float) -> float:
    """P(X >= k) for X ~ Binomial(n, p), summed term by term (independent of scipy)."""
    return 1.0 - sum(math.comb(n, j) * p**j * (1.0 - p) ** (n - j) for j in range(k))


def k_max(n: int, probability: float) -> int:
    """Largest failure count not rejected at ALPHA for a set that meets ``probability``."""
    k = 0
    while binomial_tail(k + 1, n, 1.0 - probability) >= ALPHA:
        k += 1
    return k


def test_the_rejection_counts_are_the_binomial_tails():
    assert k_max(EXPECTED["n_clean"], EXPECTED["p_clean"]) == EXPECTED["k_max_clean"]
    assert k_max(EXPECTED["n_fault"], EXPECTED["p_fault"]) == EXPECTED["k_max_fault"]
    assert binomial_tail(5, 1000, 5e-4) == pytest.approx(stats.binom.sf(4, 1000, 5e-4),
                                                         rel=1e-6)
    req = load_requirements()
    assert req.classes[CLEAN].probability == EXPECTED["p_clean"]
    assert {r.probability for n, r in req.classes.items() if n != CLEAN} == {EXPECTED["p_fault"]}


@pytest.mark.parametrize("path", GAIN_FILES, ids=lambda p: p.stem)
def test_every_committed_set_flies_its_holdout_within_the_requirements(path):
    gains, req = load_gains(path), load_requirements()
    vslice = gains_holdout_slice(gains)
    lines = []
    with campaign_backend() as backend:
        for name in req.classes:
            n = EXPECTED["n_clean"] if name == CLEAN else EXPECTED["n_fault"]
            config = CampaignConfig(n=n, seed=vslice, stream=HOLDOUT, gains=gains,
                                    faults=() if name == CLEAN else (name,), limits=req.limits)
            result = run_campaign(config, progress=False, backend=backend)
            verdict = judge_class(req, name, result.outcomes)
            lines.append((name, verdict.n_failed, k_max(n, req.classes[name].probability),
                          result.statistics.failures))
    too_many = [line for line in lines if line[1] > line[2]]
    assert not too_many, f"{path.stem} on holdout slice {vslice}: (class, failed, allowed, " \
                         f"causes) {too_many}"


@pytest.mark.slow
@pytest.mark.parametrize("path", GAIN_FILES, ids=lambda p: p.stem)
def test_every_committed_set_is_verified_with_the_defaults(path, capsys):
    code = main(["verify", str(path), "--no-progress"])
    out = capsys.readouterr().out
    assert code == 0, out
    assert f"{path.stem}: verified" in out
