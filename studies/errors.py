"""Errors the command line reports in one line, with their exit codes.

Kept apart from ``studies.cli`` so that the classes are the same objects whether the CLI runs as
the ``marsbrake`` console script or as ``python -m marsbrake.studies.cli`` (then ``cli`` is
``__main__``).
"""

EXIT_BAD_INPUT = 2
EXIT_NO_SOLUTION = 3
EXIT_INTERRUPTED = 4


class UsageError(ValueError):
    """A user mistake the CLI reports in one line with exit code 2."""


class Interrupted(RuntimeError):
    """Work stopped by its environment (a lost cluster); exit code 4, the run resumable."""
