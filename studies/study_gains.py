"""Study ``gains``: every committed gain set side by side, with its verified statistics.

Every field of every set in ``results/gains/`` (file keys and units: degrees as in the files),
the paper set first, then each set's verification as ``marsbrake verify FILE --faults all``
gives it (:func:`marsbrake.tuning.export.verify`): the same cases for every set, clean and each
fault class alone. Full: 2,000 cases a campaign, seed 7 (the ``verify`` default); quick: 30.
Writes ``tables/gains.md|.csv`` and ``data/gains.json``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from marsbrake import tomlio
from marsbrake.sim.campaign.faults import FAULT_NAMES
from marsbrake.sim.campaign.run import campaign_backend
from marsbrake.studies.cmd_verify import N_DEFAULT, SEED_DEFAULT
from marsbrake.studies.study_kit import StudyOutputs, fmt, gain_sets
from marsbrake.tuning.export import CLEAN, verify

NAME = "gains"
N_QUICK = 30
STATS = (("landed", lambda s: f"{s['n_success']}/{s['n_cases']}"),
         ("90 % lower bound", lambda s: s["lower_bound_90"]),
         ("fuel mean [kg]", lambda s: s["fuel_mean_kg"]),
         ("fuel p99 [kg]", lambda s: s["fuel_p99_kg"]),
         ("p99.73 vertical [m/s]", lambda s: s["p99_73"]["vertical_speed_m_s"]),
         ("p99.73 horizontal [m/s]", lambda s: s["p99_73"]["horizontal_speed_m_s"]),
         ("p99.73 tilt [deg]", lambda s: s["p99_73"]["tilt_deg"]),
         ("holds (every case, bound >= 0.9973)", lambda s: s["holds"]))


def gain_fields(gains) -> dict[str, Any]:
    """Return ``{table.key: value}`` of a gain set as its file writes it (degrees, file keys)."""
    table = tomlio.loads_table(tomlio.dumps(gains))
    out: dict[str, Any] = {}
    for section, values in table.items():
        if isinstance(values, dict):
            out.update({f"{section}.{k}": v for k, v in values.items()})
        else:
            out[section] = values
    return out


def run(out_dir: Path, quick: bool, workers: int) -> int:
    """Tabulate every field of every set; verify each on the same cases; write table + JSON."""
    out = StudyOutputs(out_dir, NAME)
    n = N_QUICK if quick else N_DEFAULT
    sets = gain_sets()
    fields = {stem: gain_fields(g) for stem, g in sets}
    keys = list(dict.fromkeys(k for f in fields.values() for k in f))
    rows: list[list[Any]] = [[k, *[fields[s].get(k, "") for s, _ in sets]] for k in keys]
    verified: dict[str, dict[str, dict]] = {}
    with campaign_backend(workers) as backend:  # one pool for every set and class
        for stem, gains in sets:
            out.progress(f"verifying {stem}: {n} cases clean and per fault class, seed "
                         f"{SEED_DEFAULT}")
            with out.cell(stem):
                ver = verify(gains, n, SEED_DEFAULT, FAULT_NAMES, progress=False,
                             backend=backend)
                verified[stem] = {c.name: c.summary() for c in ver.classes}
    for cls in (CLEAN, *FAULT_NAMES):
        for label, get in STATS:
            cells = []
            for stem, _ in sets:
                s = verified.get(stem, {}).get(cls)
                cells.append(get(s) if s else f"failed: {out.failures.get(stem, '')}")
            rows.append([f"verified {cls}: {label}", *[fmt(c) for c in cells]])
    out.table(NAME, ["gain field", *[s for s, _ in sets]], rows,
              title="The committed gain sets side by side, with their verified statistics",
              notes=[f"`marsbrake study gains{' --quick' if quick else ''}`: every field of "
                     "every `results/gains/*.toml` as its file writes it (angles in degrees), "
                     f"then `marsbrake verify FILE --faults all --n {n} --seed {SEED_DEFAULT}`"
                     " for each set: the same cases for every set, clean and each fault "
                     "class alone."])
    out.data(NAME, {"n": n, "seed": SEED_DEFAULT, "fields": fields, "verified": verified,
                    "failed_cells": out.failures})
    return out.finish()
