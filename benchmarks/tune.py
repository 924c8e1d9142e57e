"""Landings per second of a fixed small gain search (``marsbrake tune``) on 2 workers.

The search: CMA-ES over two gains (vertical.a_pr_m_s2, vertical.t_max_s), 48 candidates of 100
search-stream cases each (seed 2043), from the paper set; its verification is cut to a few
holdout cases against a lenient requirements file, since the figure is the search's rate (the
rate ``tune`` prints in its search line: the search's landings over its wall time). Everything is
written to a temporary directory.

Run: .venv/bin/python benchmarks/tune.py [--repeat 3] [--workers 2]
"""

from __future__ import annotations

import argparse
import re
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from marsbrake import tomlio
from marsbrake.sim.campaign.requirements import load_requirements

SEARCH_RATE = re.compile(r"landings flown in [0-9.]+ s, ([0-9.]+) landings/s")
"""The rate in ``tune``'s search line: ``search: 48 candidates ... 4800 landings flown in 40.3 s,
120 landings/s``."""
SEARCH = ["--params", "vertical.a_pr_m_s2,vertical.t_max_s", "--budget", "48", "--cases", "100",
          "--seed", "2043", "--verify-n", "8", "--verify-fault-n", "8", "--no-progress"]


def lenient_requirements(path: Path) -> Path:
    """The shipped requirements with each class at 0.5 on 4 cases (any set passes quickly)."""
    table = load_requirements().table
    table = {**table, "classes": {name: {"probability": 0.5, "confidence": 0.9, "cases": 4}
                                  for name in table["classes"]}}
    tomlio.atomic_write_text(path, tomlio.dumps_table(table))
    return path


def landings_per_s(workers: int) -> float:
    """[1/s] the search's landings over its wall time, as ``tune`` prints it."""
    with tempfile.TemporaryDirectory() as tmp:
        req = lenient_requirements(Path(tmp) / "req.toml")
        proc = subprocess.run(
            [sys.executable, "-m", "marsbrake.studies.cli", "tune", *SEARCH, "--workers",
             str(workers), "--requirements", str(req), "--out", str(Path(tmp) / "t.toml"),
             "--history", str(Path(tmp) / "h.csv")],
            capture_output=True, text=True, cwd=tmp)
        if proc.returncode not in (0, 1):
            raise SystemExit(f"tune failed (exit {proc.returncode}): {proc.stderr.strip()}")
        # the search's own line, printed whether or not its set is exported (the export's JSON
        # line is not: 8 lenient verification cases decide that by luck)
        found = [m for line in proc.stdout.splitlines() if line.startswith("search: ")
                 for m in [SEARCH_RATE.search(line)] if m]
        if not found:
            raise SystemExit(f"tune printed no search line: {proc.stdout.strip()[-300:]}")
        return float(found[-1].group(1))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="runs; the median is printed")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args(argv)
    rates = [landings_per_s(args.workers) for _ in range(args.repeat)]
    print(f"tune: {statistics.median(rates):.0f} landings/s on {args.workers} workers "
          f"(median of {args.repeat}: {', '.join(f'{r:.0f}' for r in rates)})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
