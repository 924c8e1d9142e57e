"""A small Monte Carlo campaign of the paper gains and its statistics.

``python examples/campaign.py``: 50 dispersed clean cases (search stream, seed 2026) on one
worker process, in memory (no run directory). The first run compiles the flight software
(about a minute).
"""

import marsbrake as mb
from marsbrake.studies.compile_note import note_first_compile

note_first_compile()
config = mb.CampaignConfig(n=50, seed=2026, gains=mb.load_gains("paper"))
result = mb.run_campaign(config, workers=1, progress=False)
s = result.statistics

print(f"campaign of {s.n_cases} cases, seed {config.seed}, gains {config.gains.name}")
print(f"landed within every limit {s.n_success}/{s.n_cases} "
      f"(90 % lower bound {s.success_lower_bound_90:.4f})")
print(f"failures {s.failures or 'none'}")
for name, p in s.percentiles.items():
    print(f"  {name:<22} " + "  ".join(f"p{q} {v:8.3f}" for q, v in p.items()))
print(f"outcome sha256 {s.outcome_sha256[:16]}, {result.wall_time_s:.1f} s")
