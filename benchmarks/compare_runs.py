"""The same campaign flown by two revisions of the code: how far a change not exact moves it.

A change to the flight software that is not exact to the bit (the IMU's force read under the next
cycle's gust, a step size) is judged on dispersed cases of the search stream, never the holdout:
the same campaign (``marsbrake montecarlo --n N --seed S --out DIR``) is flown by the code before
and after the change, and each touchdown quantity's change, case by case, is given as a fraction
of its limit (the withdrawal in m): p99 / largest over the cases; then the outcomes that flip and
the causes that differ. Issue 25's bound for such a change: the touchdown quantities move by less
than 1 % of their limits and no outcome flips.

Run: .venv/bin/python benchmarks/compare_runs.py BEFORE_DIR AFTER_DIR [--label TEXT]
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

import numpy as np

from marsbrake.sim.outcome import TouchdownLimits

QUANTITIES = (
    # (cases.csv column, limit of TouchdownLimits; None: in m)
    ("vertical_speed_m_s", "vertical_speed_max_m_s"),
    ("horizontal_speed_m_s", "horizontal_speed_max_m_s"),
    ("tilt_deg", "tilt_max_deg"),
    ("fuel_fraction", "fuel_fraction_max"),
    ("withdrawal_m", None),
)
HEADER = ("| run | cases | vertical | horizontal | tilt | fuel fraction | withdrawal [m] | landed "
          "before / after | flips | causes differ |\n|---|---|---|---|---|---|---|---|---|---|")


class UsageError(Exception):
    """A bad argument: one line, exit 2."""


def read_cases(run_dir: Path) -> tuple[dict, dict]:
    """Return the run's rows by case id and its summary (``summary.json``)."""
    cases, summary = run_dir / "cases.csv", run_dir / "summary.json"
    for f in (cases, summary):
        if not f.is_file():
            raise UsageError(f"{f}: no such file (a montecarlo --out directory)")
    with cases.open(newline="") as fh:
        reader = csv.reader(fh)
        header = next(reader)
        # the outcome's columns come first; a dispersion of the same name (the initial state's
        # vertical speed...) comes later and is not read
        first = {name: header.index(name) for name in header}
        rows = {int(r[first["case_id"]]): {name: r[j] for name, j in first.items()}
                for r in reader}
    return rows, json.loads(summary.read_text())


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        return float("nan")


def _landed(text: str) -> bool:
    """A ``success`` cell of cases.csv (written 1/0)."""
    return text.strip().lower() in ("1", "true")


def compare(before: dict, after: dict, limits: TouchdownLimits) -> dict:
    """p99 and largest change of each quantity (over its limit); flips and differing causes."""
    ids = sorted(before)
    out: dict = {}
    for column, limit_name in QUANTITIES:
        a = np.array([_number(after[i][column]) for i in ids])
        b = np.array([_number(before[i][column]) for i in ids])
        both = np.isfinite(a) & np.isfinite(b)
        d = np.abs(a[both] - b[both]) / (getattr(limits, limit_name) if limit_name else 1.0)
        out[column] = (float(np.percentile(d, 99)), float(np.max(d))) if d.size else (0.0, 0.0)
    out["flips"] = [(i, before[i]["cause"] or "landed", after[i]["cause"] or "landed")
                    for i in ids if _landed(before[i]["success"]) != _landed(after[i]["success"])]
    out["causes_differ"] = sum(before[i]["cause"] != after[i]["cause"] for i in ids)
    out["landed"] = tuple(sum(_landed(r[i]["success"]) for i in ids) for r in (before, after))
    return out


def row(label: str, n: int, c: dict) -> str:
    """One table row of :func:`compare`'s result."""
    cells = " | ".join(f"{c[q][0]:.1e} / {c[q][1]:.1e}" for q, _ in QUANTITIES)
    return (f"| {label} | {n} | {cells} | {c['landed'][0]} / {c['landed'][1]} | "
            f"{len(c['flips'])} | {c['causes_differ']} |")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("before", type=Path, help="run directory of the code before the change")
    ap.add_argument("after", type=Path, help="run directory of the same campaign after it")
    ap.add_argument("--label", default="", help="the table row's label (default: the gains)")
    a = ap.parse_args(argv)
    try:
        before, s_before = read_cases(a.before)
        after, s_after = read_cases(a.after)
        if sorted(before) != sorted(after):
            raise UsageError("the two runs do not fly the same case ids")
        if s_before["config"] != s_after["config"]:
            raise UsageError("the two runs' summary.json configurations differ: not the same "
                             "campaign")
    except UsageError as err:
        print(f"compare_runs: error: {err}", file=sys.stderr)
        return 2
    c = compare(before, after, TouchdownLimits(**s_after["config"]["limits"]))
    print(HEADER)
    print(row(a.label or f"seed {s_after['seed']}", len(before), c))
    for case_id, was, now in c["flips"]:
        print(f"flip: case {case_id}: {was} -> {now}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
