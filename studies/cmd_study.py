"""Run a study (or all of them): the paper's figures, campaigns, faults, sensitivity, gains, tuning.

Each study is a module ``studies/study_<name>.py`` exposing ``run(out_dir, quick, workers) ->
int`` (0 done, 1 a check failed, 3 a cell had no solution) that writes ``OUT/tables/NAME*.md|
.csv``, ``OUT/figures/NAME*.png`` and ``OUT/data/NAME*.json`` (``docs/design.md``, Studies;
``results/README.md`` lists every file). ``study all`` runs every study, goes on past a failing
one, prints one line per study with its wall time, and returns the worst exit code. The name,
``--out`` and ``--workers`` are checked before any work (exit 2, one line).
"""

from __future__ import annotations

import argparse
import importlib
import sys
import time
from pathlib import Path

from marsbrake.sim.campaign.executors import default_workers
from marsbrake.studies import checks
from marsbrake.studies.cmd_montecarlo import WORKERS_MAX
from marsbrake.studies.errors import UsageError

# study name -> module exposing run(out_dir: Path, quick: bool, workers: int) -> int
STUDIES = {
    "paper": "marsbrake.studies.study_paper",
    "montecarlo": "marsbrake.studies.study_montecarlo",
    "faults": "marsbrake.studies.study_faults",
    "sensitivity": "marsbrake.studies.study_sensitivity",
    "gains": "marsbrake.studies.study_gains",
    "tuning": "marsbrake.studies.study_tuning",
    "fuel": "marsbrake.studies.study_fuel",
}
ALL = "all"
DEFAULT_OUT = Path("results")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the options of ``marsbrake study``."""
    parser.add_argument("name", metavar="NAME",
                        help="study: " + ", ".join(STUDIES) + f", or {ALL}")
    parser.add_argument("--quick", action="store_true",
                        help="the small form (seconds to a minute): a few cases a campaign")
    parser.add_argument("--out", metavar="DIR", default=str(DEFAULT_OUT),
                        help="output root: DIR/tables, DIR/figures, DIR/data (default: results, "
                             "in the current directory)")
    parser.add_argument("--workers", type=int, metavar="K",
                        help="local worker processes of the campaigns (default: the usable cores)")


def load_study(name: str):
    """Return the module of a study, or None when it is not installed (on this branch)."""
    try:
        return importlib.import_module(STUDIES[name])
    except ModuleNotFoundError as exc:
        if exc.name != STUDIES[name]:
            raise  # a missing dependency of an existing study is a real error
        return None


def _check(args: argparse.Namespace) -> tuple[list[str], Path, int]:
    if args.name != ALL and args.name not in STUDIES:
        raise UsageError(f"unknown study {args.name!r} (known: {', '.join(STUDIES)}, {ALL})")
    if args.workers is not None and not 1 <= args.workers <= WORKERS_MAX:
        raise UsageError(f"--workers must be within [1, {WORKERS_MAX}], got {args.workers}")
    out = checks.output_dir("--out", args.out)
    if args.name != ALL and load_study(args.name) is None:
        raise UsageError(f"study {args.name!r}: its module {STUDIES[args.name]} is not "
                         "installed in this version")
    names = list(STUDIES) if args.name == ALL else [args.name]
    return names, out, args.workers or default_workers()


def run(args: argparse.Namespace) -> int:
    """Run the study (or every study) and return its (the worst) exit code."""
    names, out, workers = _check(args)
    worst, lines = 0, []
    for name in names:
        module = load_study(name)
        if module is None:
            lines.append(f"{name}: skipped (module {STUDIES[name]} not installed)")
            print(f"study {name}: skipped, module {STUDIES[name]} is not installed",
                  file=sys.stderr)
            continue
        t0 = time.perf_counter()
        try:
            code = int(module.run(out, args.quick, workers))
        except KeyboardInterrupt:
            raise
        except Exception as exc:  # noqa: BLE001 - study all goes on past a failing study
            if len(names) == 1:
                raise
            print(f"study {name}: crashed: {type(exc).__name__}: {exc}", file=sys.stderr)
            code = 1
        wall = time.perf_counter() - t0
        worst = max(worst, code)
        verdict = {0: "done", 1: "a check failed", 3: "a cell had no solution"}.get(code,
                                                                                     "failed")
        lines.append(f"{name}: {verdict} (exit {code}) in {wall:.1f} s")
    for line in lines:
        print(line)
    return worst
