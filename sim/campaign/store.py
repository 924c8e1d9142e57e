"""A campaign's run directory: ``cases.csv``, ``timing.csv`` and ``summary.json``.

* ``cases.csv``: one row per case (:data:`sim.outcome.CSV_FIELDS`). During a run, finished chunks
  are appended and fsynced in completion order; at the end the file is rewritten sorted by case
  id, atomically. It holds no wall time, so a resumed campaign gives the same bytes as an
  uninterrupted one.
* ``timing.csv``: ``case_id,wall_time_s`` (not reproducible, kept apart).
* ``summary.json``: versions, the config and its hash, seed, n, done count, cumulative wall
  time, and the statistics when complete; rewritten atomically after each chunk.

A kill can leave half a last line; :func:`read_cases` drops it (that case is run again).
"""

from __future__ import annotations

import csv
import io
import json
import os
import platform
from collections.abc import Callable
from dataclasses import dataclass, replace
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
import scipy

from marsbrake.tomlio import ConfigError, atomic_write_text

from .outcome import CSV_FIELDS, CaseOutcome

CASES = "cases.csv"
TIMING = "timing.csv"
SUMMARY = "summary.json"
TIMING_FIELDS = ("case_id", "wall_time_s")
FORMAT = "marsbrake-montecarlo/1"


def versions() -> dict[str, str]:
    """Versions of Python and the packages that decide the numbers."""
    out = {"python": platform.python_version(), "numpy": np.__version__,
           "scipy": scipy.__version__}
    for dist in ("marsbrake", "numba", "casadi", "distributed"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = "not installed"
    return out


def _parse_csv(text: str, fields: tuple[str, ...], convert: Callable[[dict], Any],
               path: Path) -> tuple[list[Any], int]:
    """Convert the complete rows of ``text``; return (values, length of the good prefix).

    The last line is dropped when it lacks its newline or does not convert (a torn write);
    a bad line before it is an error.
    """
    lines = text.split("\n")[:-1]  # what follows the last newline is half-written
    if not lines:
        return [], 0
    if tuple(next(csv.reader([lines[0]]))) != fields:
        raise ConfigError(str(path), "unexpected header: not a marsbrake campaign file")
    out, length = [], len(lines[0]) + 1
    for i, line in enumerate(lines[1:], start=2):
        try:
            values = next(csv.reader([line]))
            if len(values) != len(fields):
                raise ValueError(f"{len(values)} fields, need {len(fields)}")
            out.append(convert(dict(zip(fields, values))))
        except (ValueError, KeyError, StopIteration) as exc:
            if i == len(lines):
                break
            raise ConfigError(f"{path}:{i}", f"bad row ({exc})") from None
        length += len(line) + 1
    return out, length


def read_cases(run_dir: str | os.PathLike, repair: bool = False) -> dict[int, CaseOutcome]:
    """Read the recorded outcomes (with their wall times), dropping a torn last line.

    Parameters
    ----------
    run_dir
        The campaign directory.
    repair
        Truncate ``cases.csv`` and ``timing.csv`` to their complete rows (before appending).

    Returns
    -------
    dict
        case id -> outcome; a duplicated case id keeps its first row.
    """
    run_dir = Path(run_dir)
    parsed = {}
    for name, fields, convert in (
            (CASES, CSV_FIELDS, CaseOutcome.from_row),
            (TIMING, TIMING_FIELDS, lambda r: (int(r["case_id"]), float(r["wall_time_s"])))):
        path = run_dir / name
        text = path.read_text(encoding="utf-8") if path.exists() else ""
        parsed[name], length = _parse_csv(text, fields, convert, path)
        if repair and length != len(text):
            atomic_write_text(path, text[:length])
    wall = dict(parsed[TIMING])
    out: dict[int, CaseOutcome] = {}
    for o in parsed[CASES]:
        out.setdefault(o.case_id, replace(o, wall_time_s=wall.get(o.case_id, np.nan)))
    return out


@dataclass
class RunStore:
    """Writer of one run directory (the campaign's parent process is its only writer)."""

    run_dir: Path

    def start(self, header: dict[str, Any]) -> None:
        """Create the directory and the CSV headers if missing; write the first summary."""
        self.run_dir.mkdir(parents=True, exist_ok=True)
        for name, fields in ((CASES, CSV_FIELDS), (TIMING, TIMING_FIELDS)):
            path = self.run_dir / name
            if not path.exists() or path.stat().st_size == 0:
                atomic_write_text(path, ",".join(fields) + "\n")
        self.summary = dict(header)
        self.write_summary()

    def append(self, outcomes: list[CaseOutcome]) -> None:
        """Append one finished chunk to the CSVs, flushed and fsynced."""
        for name, rows in ((CASES, [list(o.to_row().values()) for o in outcomes]),
                           (TIMING, [[o.case_id, repr(o.wall_time_s)] for o in outcomes])):
            buf = io.StringIO()
            csv.writer(buf, lineterminator="\n").writerows(rows)
            with (self.run_dir / name).open("a", encoding="utf-8", newline="") as fh:
                fh.write(buf.getvalue())
                fh.flush()
                os.fsync(fh.fileno())

    def write_summary(self, **updates: Any) -> None:
        """Update and atomically rewrite ``summary.json``."""
        self.summary.update(updates)
        atomic_write_text(self.run_dir / SUMMARY, json.dumps(self.summary, indent=2) + "\n")

    def finish(self, outcomes: list[CaseOutcome]) -> None:
        """Rewrite both CSVs sorted by case id, atomically."""
        ordered = sorted(outcomes, key=lambda o: o.case_id)
        for name, fields, rows in (
                (CASES, CSV_FIELDS, [list(o.to_row().values()) for o in ordered]),
                (TIMING, TIMING_FIELDS,
                 [[o.case_id, repr(o.wall_time_s)] for o in ordered])):
            buf = io.StringIO()
            w = csv.writer(buf, lineterminator="\n")
            w.writerow(fields)
            w.writerows(rows)
            atomic_write_text(self.run_dir / name, buf.getvalue())


def read_summary(run_dir: str | os.PathLike) -> dict[str, Any]:
    """Return the parsed ``summary.json`` of a run directory.

    Raises
    ------
    ConfigError
        When the directory holds no campaign summary.
    """
    path = Path(run_dir) / SUMMARY
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(str(path), "not found: not a campaign run directory") from None
    except json.JSONDecodeError as exc:
        raise ConfigError(str(path), f"not valid JSON ({exc})") from None
    if data.get("format") != FORMAT:
        raise ConfigError(str(path), f"format must be {FORMAT!r}")
    return data
