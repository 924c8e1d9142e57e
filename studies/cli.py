"""The ``marsbrake`` command line: one subcommand per job, a module per subcommand.

Exit codes: 0 done, 1 a check failed, 2 bad input (one line naming the key and the rule, no
traceback), 3 no solution (infeasible problem or a solver that did not converge).
"""

from __future__ import annotations

import argparse
import importlib
import sys

from marsbrake.studies.errors import UsageError

from marsbrake.tomlio import ConfigError

# subcommand name -> module in studies/ exposing add_arguments(parser) and run(args) -> int
COMMANDS = {
    "model": "marsbrake.studies.cmd_model",
    "optimal": "marsbrake.studies.cmd_optimal",
    "simulate": "marsbrake.studies.cmd_simulate",
    "montecarlo": "marsbrake.studies.cmd_montecarlo",
}


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser with every subcommand registered."""
    parser = argparse.ArgumentParser(
        prog="marsbrake",
        description="Workbench for the active-braking phase of a Mars soft landing.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, module_name in COMMANDS.items():
        module = importlib.import_module(module_name)
        doc = (module.__doc__ or "").strip().splitlines()[0]
        p = sub.add_parser(name, help=doc, description=doc)
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script; returns the exit code."""
    args = build_parser().parse_args(argv)
    try:
        return int(args._run(args))
    except (ConfigError, UsageError) as exc:
        print(f"marsbrake {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
