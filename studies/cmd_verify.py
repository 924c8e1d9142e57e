"""Re-fly a gain set on fresh campaigns (clean and fault classes) and check every limit.

Exit 0 when every case of every campaign lands within every limit and the Clopper-Pearson
90 % lower bound of each meets ``--confidence``; 1 with the failing limits named. The gain file
is loaded and checked (unknown or missing key, non-finite value, value outside its declared
range: exit 2 naming the key), and every output path checked, before the first case flies.
"""

from __future__ import annotations

import argparse
import json

from marsbrake.gnc.gains import load_gains
from marsbrake.sim.campaign.config import N_MAX
from marsbrake.studies import checks
from marsbrake.studies.cmd_montecarlo import _SCHEDULER, WORKERS_MAX
from marsbrake.studies.errors import UsageError
from marsbrake.tomlio import atomic_write_text
from marsbrake.tuning.export import CONFIDENCE_DEFAULT, fault_classes, verify

N_DEFAULT, SEED_DEFAULT = 2000, 7


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the options of ``marsbrake verify``."""
    parser.add_argument("file", metavar="FILE", help="gain set TOML to verify")
    parser.add_argument("--n", type=int, metavar="N",
                        help=f"cases per campaign (default {N_DEFAULT})")
    parser.add_argument("--seed", type=int, metavar="S",
                        help=f"campaign seed (default {SEED_DEFAULT})")
    parser.add_argument("--faults", metavar="LIST",
                        help="fault classes flown each alone after the clean campaign: names, "
                             "'all' or 'none' (default none)")
    parser.add_argument("--confidence", type=float, metavar="C",
                        help=f"required 90 %% lower bound of the success rate (default "
                             f"{CONFIDENCE_DEFAULT}: 852/852 clean cases)")
    parser.add_argument("--json", metavar="OUT", help="write the verification as JSON")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, metavar="K", help="local worker processes")
    where.add_argument("--scheduler", metavar="ADDR", help="Dask scheduler tcp://HOST:PORT")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def check_campaign_options(args: argparse.Namespace) -> None:
    """Check --n, --seed, --workers, --scheduler (shared with ``marsbrake tune``)."""
    if args.n is not None and not 1 <= args.n <= N_MAX:
        raise UsageError(f"--n must be within [1, {N_MAX}], got {args.n}")
    if args.seed is not None and not 0 <= args.seed < 2**63:
        raise UsageError(f"--seed must be within [0, 2**63 - 1], got {args.seed}")
    if args.workers is not None and not 1 <= args.workers <= WORKERS_MAX:
        raise UsageError(f"--workers must be within [1, {WORKERS_MAX}], got {args.workers}")
    if args.scheduler is not None and not _SCHEDULER.match(args.scheduler):
        raise UsageError(f"--scheduler {args.scheduler!r}: must be an address like "
                         "tcp://HOST:PORT")


def run(args: argparse.Namespace) -> int:
    """Verify the gain set; print the verdict of each campaign; write the JSON."""
    check_campaign_options(args)
    confidence = CONFIDENCE_DEFAULT if args.confidence is None else args.confidence
    if not 0.0 < confidence < 1.0:
        raise UsageError(f"--confidence must be within (0, 1), got {confidence}")
    checks.output_file("--json", args.json)
    gains = load_gains(checks.input_file("FILE", args.file))
    faults = fault_classes(args.faults) if args.faults is not None else ()
    n = N_DEFAULT if args.n is None else args.n
    seed = SEED_DEFAULT if args.seed is None else args.seed
    ver = verify(gains, n, seed, faults, confidence=confidence, workers=args.workers,
                 scheduler=args.scheduler, progress=not args.no_progress)
    for c in ver.classes:
        s = c.summary()
        print(f"{c.name}: {s['n_success']}/{s['n_cases']} within every limit, 90 % lower "
              f"bound {s['lower_bound_90']:.4f}, fuel mean {s['fuel_mean_kg']:.2f} kg, p99 "
              f"{s['fuel_p99_kg']:.2f} kg -> {'holds' if c.holds else 'FAILS'}")
    if args.json:
        atomic_write_text(args.json, json.dumps(ver.to_json(), indent=2) + "\n")
    for p in ver.problems():
        print(f"fails: {p}")
    print(f"{gains.name}: " + ("verified" if ver.holds else "NOT verified"))
    return 0 if ver.holds else 1
