"""The committed campaign digests reproduce (issue 24: "every digest in results/ reproduces").

``results/data/montecarlo.json`` records, per gain set, the campaign it flew (stream, slice,
n) and its outcome digest, a function of the judged outcomes alone. Flying that campaign again
with the code of this checkout must give the same digest: a loop whose behaviour changed since
the results were made fails here, and ``marsbrake study all --out results`` makes them again.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from marsbrake.gnc.gains import load_gains
from marsbrake.sim.campaign import CampaignConfig, run_campaign

RESULTS = Path(__file__).resolve().parents[2] / "results" / "data" / "montecarlo.json"
EXPECTED = {"least_cases": 200}


def test_the_committed_montecarlo_digest_reproduces():
    data = json.loads(RESULTS.read_text())
    assert data["n"] >= EXPECTED["least_cases"] and data["stream"] == "holdout"
    entry = data["sets"]["paper"]
    config = CampaignConfig(n=data["n"], seed=entry["seed"], stream=data["stream"],
                            gains=load_gains("paper"))
    result = run_campaign(config, progress=False)
    assert result.statistics.n_success == entry["n_success"]
    assert result.statistics.outcome_sha256 == entry["outcome_sha256"], (
        "the loop's behaviour changed since results/ were made: re-run "
        "`marsbrake study all --out results`")
    assert sum(o.fuel_kg for o in result.outcomes) / data["n"] == pytest.approx(
        entry["fuel_mean_kg"], rel=1e-9)
