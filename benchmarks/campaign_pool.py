"""Wall time of a verification's campaigns: a fresh process pool each, or one shared pool.

``marsbrake verify --faults all`` and the studies fly one campaign per gain set and fault class
(9 a set). Each campaign on a fresh spawn pool pays its workers' start-up; one
:func:`marsbrake.sim.campaign.run.campaign_backend` pays it once. Prints the median wall time of
both over ``--repeat`` runs, their ratio, and checks that both fly the same cases (digests).

Run: .venv/bin/python benchmarks/campaign_pool.py [--campaigns 9] [--n 20] [--workers 2]
"""

from __future__ import annotations

import argparse
import statistics
import time

from marsbrake.sim.campaign import CampaignConfig, campaign_backend, run_campaign
from marsbrake.sim.campaign.case import fly_case
from marsbrake.sim.campaign.faults import FAULT_NAMES


def configs(n_campaigns: int, n: int) -> list[CampaignConfig]:
    """The clean campaign, then one per fault class (cycled), all of ``n`` cases, seed 7."""
    classes = [(), *[(f,) for f in FAULT_NAMES]]
    return [CampaignConfig(n=n, seed=7, faults=classes[i % len(classes)])
            for i in range(n_campaigns)]


def fresh_pools(cfgs: list[CampaignConfig], workers: int) -> tuple[float, list[str]]:
    t0 = time.perf_counter()
    digests = [run_campaign(c, fly_case, workers=workers, progress=False)
               .statistics.outcome_sha256 for c in cfgs]
    return time.perf_counter() - t0, digests


def one_pool(cfgs: list[CampaignConfig], workers: int) -> tuple[float, list[str]]:
    t0 = time.perf_counter()
    with campaign_backend(workers) as backend:
        digests = [run_campaign(c, fly_case, progress=False, backend=backend)
                   .statistics.outcome_sha256 for c in cfgs]
    return time.perf_counter() - t0, digests


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--campaigns", type=int, default=9)
    ap.add_argument("--n", type=int, default=20)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    cfgs = configs(a.campaigns, a.n)
    fresh, shared = [], []
    for _ in range(a.repeat):  # interleaved: the shared machine's noise falls on both
        t, d_fresh = fresh_pools(cfgs, a.workers)
        fresh.append(t)
        t, d_shared = one_pool(cfgs, a.workers)
        shared.append(t)
        assert d_fresh == d_shared, "the shared pool flew other cases"
    f, s = statistics.median(fresh), statistics.median(shared)
    print(f"{a.campaigns} campaigns x {a.n} cases, {a.workers} workers, median of {a.repeat}")
    print(f"  a fresh pool each: {f:6.2f} s")
    print(f"  one shared pool:   {s:6.2f} s")
    print(f"  ratio fresh/shared: {f / s:.2f}")


if __name__ == "__main__":
    main()
