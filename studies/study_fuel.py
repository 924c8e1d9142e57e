"""Study: the heuristic's fuel against the optimum from the same separation, every gain set.

``run(out_dir, quick, workers)`` runs ``marsbrake compare`` over the built-in grid (``quick`` or
``full``) for every committed gain set (``results/gains/*.toml``) and writes

* ``out_dir/tables/fuel_ratio.md`` and ``.csv``: one row per state and gain set (the numbers of
  the JSON row), then the median, min and max ratio per set;
* ``out_dir/data/fuel_compare.json``: the ``compare --json`` document;
* ``out_dir/figures/fuel_ratio.png`` (heat map) and ``fuel_phases.png`` (fuel by phase).

An incomplete result (an optimum missing) is written to ``*.partial.*`` beside those files and
the exit code is 3 (:func:`studies.cmd_compare.write_outputs`).
"""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Any

from marsbrake import tomlio
from marsbrake.studies.cmd_compare import load_gain_sets, partial_path, write_outputs
from marsbrake.studies.errors import EXIT_NO_SOLUTION
from marsbrake.tuning.compare import MODES, CompareResult, run_compare
from marsbrake.tuning.compare_grid import load_grid

COLUMNS = ("gains", "grid", "grid_vertical_m_s", "grid_drift_m_s", "grid_height_m", "vr0_m_s",
           "vn0_m_s", "h0_m", "heuristic_braking_fuel_to_contact_kg",
           "heuristic_lte_fuel_to_contact_kg",
           "heuristic_fuel_to_rest_kg", "warmup_fuel_kg", "optimal_fuel_kg", "bound_fuel_kg",
           "ratio", "ratio_to_rest", "heuristic_time_s", "optimal_time_s", "gravity_loss_kg",
           *(f"fuel_ip{ip}_kg" for ip in MODES), "heuristic_landed", "status", "reason")
SUMMARY_COLUMNS = ("gains", "n", "n_solved", "median_ratio", "median_ratio_to_rest", "min_ratio",
                   "max_ratio", "median_ratio_by_grid")


def _flat(row: dict[str, Any]) -> dict[str, Any]:
    modes = row.get("fuel_by_mode_kg") or {}
    out = {k: row.get(k) for k in COLUMNS}
    out.update({f"fuel_ip{ip}_kg": modes.get(str(ip)) for ip in MODES})
    return out


def _cell(x: Any) -> str:
    if x is None:
        return ""
    if isinstance(x, dict):
        return ", ".join(f"{k} {_cell(v)}" for k, v in x.items())
    if isinstance(x, float):
        return f"{x:.4g}" if abs(x) < 10 else f"{x:.2f}"
    return str(x)


def table_csv(res: CompareResult) -> str:
    """Return the rows and the per-set summary as CSV (full precision)."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=COLUMNS, lineterminator="\n")
    w.writeheader()
    for r in res.rows:
        w.writerow({k: ("" if v is None else v) for k, v in _flat(r).items()})
    for name, s in res.summary.items():
        w.writerow({"gains": name, "grid": "median over the states",
                    "ratio": "" if s["median_ratio"] is None else s["median_ratio"]})
        for grid, median in s["median_ratio_by_grid"].items():
            w.writerow({"gains": name, "grid": f"median over the {grid} states", "ratio": median})
    return buf.getvalue()


def table_md(res: CompareResult) -> str:
    """Return the rows and the per-set summary as Markdown tables."""
    lines = [f"# Heuristic against optimum from the same separation (grid {res.grid})", "",
             "`ratio`: the heuristic's braking-engine fuel from separation to the first foot "
             "contact over the optimum's (which burns that engine alone and ends at contact); "
             "`ratio_to_rest`: its fuel to rest on the legs (Stop, tail-off and the stabilisation "
             "engines included) over the same optimum.", "",
             "| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    lines += ["| " + " | ".join(_cell(v) for v in _flat(r).values()) + " |" for r in res.rows]
    lines += ["", "| " + " | ".join(SUMMARY_COLUMNS) + " |", "|" + "---|" * len(SUMMARY_COLUMNS)]
    lines += ["| " + " | ".join(_cell(name if k == "gains" else s[k]) for k in SUMMARY_COLUMNS)
              + " |" for name, s in res.summary.items()]
    return "\n".join(lines) + "\n"


def run(out_dir: Path, quick: bool, workers: int) -> int:
    """Run the study into ``out_dir``; return 0, or 3 when an optimum is missing."""
    out_dir = Path(out_dir)
    grid = load_grid("quick" if quick else "full")
    res = run_compare(grid, load_gain_sets(None), workers=workers)
    tables = out_dir / "tables"
    for name, text in (("fuel_ratio.md", table_md(res)), ("fuel_ratio.csv", table_csv(res))):
        path = tables / name
        tomlio.atomic_write_text(path if res.complete else partial_path(path), text)
    write_outputs(res, out_dir / "data" / "fuel_compare.json", None)
    figures = out_dir / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    from marsbrake.tuning.compare_plots import plot_phases, plot_ratio_map

    title = f"grid {res.grid}: braking fuel to contact, heuristic / optimum from its separation"
    for name, plot in (("fuel_ratio.png", plot_ratio_map), ("fuel_phases.png", plot_phases)):
        path = figures / name
        plot(res.rows, path if res.complete else partial_path(path), title)
    return 0 if res.complete else EXIT_NO_SOLUTION
