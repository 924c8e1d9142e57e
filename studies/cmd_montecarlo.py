"""Run a Monte Carlo landing campaign (dispersions, faults) and report its statistics."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from marsbrake.sim.campaign import (
    DEFAULT_CASE_FUNCTION,
    SELFTEST_CASE_FUNCTION,
    CampaignConfig,
    CampaignResult,
    load_config,
    resolve_case_function,
    run_campaign,
)
from marsbrake.sim.dispersions import load_dispersions
from marsbrake.sim.faults import parse_faults
from marsbrake.studies.errors import UsageError

from marsbrake.tomlio import atomic_write_text

DEFAULT_RESULTS = Path("runs") / "montecarlo"
# options that define a campaign: a resumed campaign takes them from its run directory
_CONFIG_OPTIONS = ("gains", "dispersions", "faults", "n", "seed", "selftest", "chunk_size")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the options of ``marsbrake montecarlo``."""
    parser.add_argument("--gains", metavar="FILE", help="gain set TOML (default: the flight one)")
    parser.add_argument("--dispersions", metavar="FILE",
                        help="dispersion TOML (default: sim/data/dispersions.toml)")
    parser.add_argument("--faults", metavar="LIST",
                        help="comma-separated faults, or 'all' (default: none)")
    parser.add_argument("--n", type=int, metavar="N", help="number of cases (default 1000)")
    parser.add_argument("--seed", type=int, metavar="S", help="campaign seed (default 0)")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, metavar="K",
                       help="local worker processes (default: the usable cores)")
    where.add_argument("--scheduler", metavar="ADDR",
                       help="address tcp://HOST:PORT of a running Dask scheduler")
    parser.add_argument("--out", metavar="RUN_DIR",
                        help="run directory (default: runs/montecarlo/seed<S>-n<N>)")
    parser.add_argument("--resume", metavar="RUN_DIR",
                        help="finish an interrupted campaign from its run directory")
    parser.add_argument("--json", metavar="OUT", help="write the statistics as JSON")
    parser.add_argument("--plot", metavar="OUT.png",
                        help="draw the touchdown scatter and histograms")
    parser.add_argument("--selftest", action="store_true", default=None,
                        help="fly the planar self-test model instead of the closed loop")
    parser.add_argument("--chunk-size", type=int, metavar="C", dest="chunk_size",
                        help="cases per task (default 16; does not change the results)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def build_config(args: argparse.Namespace) -> CampaignConfig:
    """Validate the options into a campaign config (faults and dispersions checked now).

    Raises
    ------
    tomlio.ConfigError
        Bad dispersion file or unknown fault.
    UsageError
        Bad numbers.
    """
    faults = parse_faults(args.faults)
    disp = str(Path(args.dispersions).resolve()) if args.dispersions else None
    load_dispersions(disp)  # report a bad file before anything runs
    gains = str(Path(args.gains).resolve()) if args.gains else None
    if gains is not None and not Path(gains).is_file():
        raise UsageError(f"--gains {args.gains}: file not found")
    n = 1000 if args.n is None else args.n
    seed = 0 if args.seed is None else args.seed
    if n <= 0 or seed < 0:
        raise UsageError("--n must be > 0 and --seed >= 0")
    return CampaignConfig(
        n=n, seed=seed, faults=faults, gains_path=gains, dispersions_path=disp,
        case_function=SELFTEST_CASE_FUNCTION if args.selftest else DEFAULT_CASE_FUNCTION,
        chunk_size=args.chunk_size or 16,
    )


def _case_function(spec: str):
    try:
        return resolve_case_function(spec)
    except (ImportError, AttributeError) as exc:
        raise UsageError(f"case function {spec} is not available ({exc}); "
                         "try --selftest") from None


def report(result: CampaignResult) -> str:
    """Return a short text summary of a campaign."""
    s = result.statistics
    lines = [f"{s.n_cases} cases, {s.n_success} landed within the limits: success rate "
             f"{s.success_rate:.4f}, 90 % lower bound {s.success_lower_bound_90:.4f}",
             f"wall time {result.wall_time_s:.1f} s ({result.n_run} run now, "
             f"{result.n_resumed} resumed, {result.n_worker_failures} chunks lost to workers)"]
    if s.failures:
        lines.append("failures: " + ", ".join(f"{k} {v}" for k, v in s.failures.items()))
    lines.append(f"{'quantity':<22} {'p50':>10} {'p99':>10} {'p99.73':>10}")
    for name, p in s.percentiles.items():
        lines.append(f"{name:<22} {p['50']:>10.4g} {p['99']:>10.4g} {p['99.73']:>10.4g}")
    lines.append("worst: " + ", ".join(f"{w['quantity']} case {w['case_id']}"
                                       for w in s.worst_cases if w["rank"] == 1))
    lines.append(f"outcome sha256 {s.outcome_sha256}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Run or resume the campaign; write the run directory, the JSON and the plot."""
    if args.workers is not None and args.workers < 1:
        raise UsageError("--workers must be >= 1")
    if args.resume:
        given = [f"--{o.replace('_', '-')}" for o in _CONFIG_OPTIONS
                 if getattr(args, o) is not None]
        if given or args.out:
            raise UsageError(f"--resume takes the campaign from RUN_DIR; drop "
                             f"{', '.join(given + (['--out'] if args.out else []))}")
        run_dir, config = Path(args.resume), load_config(args.resume)
    else:
        config = build_config(args)
        run_dir = Path(args.out) if args.out else DEFAULT_RESULTS / f"seed{config.seed}-n{config.n}"
        if (run_dir / "summary.json").exists():
            raise UsageError(f"{run_dir} already holds a campaign: --resume {run_dir}, "
                             "or choose another --out")
    case_fn = _case_function(config.case_function)
    result = run_campaign(config, case_fn, workers=args.workers, scheduler=args.scheduler,
                          run_dir=run_dir, resume=bool(args.resume),
                          progress=not args.no_progress)
    print(report(result))
    print(f"run directory {run_dir}")
    if args.json:
        atomic_write_text(args.json, json.dumps(result.to_json(), indent=2) + "\n")
    if args.plot:
        from marsbrake.sim.campaign_plots import plot_campaign  # matplotlib only when asked

        plot_campaign(result.outcomes, config.limits, args.plot)
    sys.stdout.flush()
    return 0
