"""Export a gain set as the file the runtime loop reads, with the evidence it was exported on.

The file is written atomically (:func:`marsbrake.tomlio.atomic_write_text`), its header
recording the search, the code that verified it (the code digest and, where available, the git
revision), the holdout slice its verification flew, how many candidates were verified before it
passed, and the verified statistics of every class beside the base set's on the same cases; the
gain set is first snapped to its file representation (degrees in the file), so that the file
holds exactly the set that was verified (docs/tuning.md). :func:`recorded_code_digest` reads the
digest back, so that ``marsbrake verify`` tells whether the recorded evidence was made by the
code that runs now.
"""

from __future__ import annotations

import json
import math
import re
import subprocess
from pathlib import Path
from typing import Any

from marsbrake import tomlio
from marsbrake.gnc.gains import GainSet
from marsbrake.sim.campaign.statistics import json_safe
from marsbrake.sim.code_digest import code_digest

from .verification import Verification

CODE_LINE = "code digest "


def snap(gains: GainSet) -> GainSet:
    """Return the gain set its own file gives back (degrees in the file, radians inside)."""
    for _ in range(4):
        again = tomlio.from_dict(GainSet, tomlio.loads_table(tomlio.dumps(gains)))
        if again == gains:
            return gains
        gains = again
    return gains


def git_revision() -> str | None:
    """Return the git revision of the source tree (``-dirty``), None outside a checkout."""
    try:
        out = subprocess.run(["git", "describe", "--always", "--dirty", "--abbrev=12"],
                             cwd=Path(__file__).parent, capture_output=True, text=True,
                             timeout=10, check=True)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None


def export_header(gains: GainSet, search: dict[str, Any], verification: Verification,
                  baseline: Verification | None = None, n_verified: int = 1) -> str:
    """Return the header of an exported gain file: the search, the code and the evidence.

    ``n_verified`` is how many candidates were verified on the holdout before this one passed
    (a multiple-testing count the reader can judge).
    """
    lines = [f'marsbrake gain set "{gains.name}", found by a gain search; its evidence is a '
             "verification on holdout cases (docs/tuning.md).",
             f"{CODE_LINE}{code_digest()}, git revision {git_revision() or 'unknown'}",
             f"verification: {verification.where()}, requirements "
             f"{verification.requirements.source}, {n_verified} candidate(s) verified on the "
             "holdout before this one passed",
             "search:", *json.dumps(json_safe({k: v for k, v in search.items()
                                                 if k != "bounds"}),
                                    sort_keys=True, indent=1).splitlines()]
    if search.get("bounds"):
        lines.append("tuning bounds (SI: name lo hi scale, base value):")
        lines += [f"  {b['name']} {b['lo']!r} {b['hi']!r} {'log' if b['log'] else 'linear'}, "
                  f"base {b['base']!r}" for b in search["bounds"]]
    for label, ver in (("verified", verification),
                       (f"base set {baseline.gains.name if baseline else ''}, same cases",
                        baseline)):
        if ver is None:
            continue
        for c in ver.classes:
            s = c.summary()
            p = s["p99_73"]
            lines.append(
                f"{label} {c.name}: {s['n_success']}/{s['n_cases']} within the limits, "
                f"{100 * s['confidence']:g} % lower bound {s['lower_bound']:.5f} (required "
                f"{s['required_probability']:g}: {'holds' if s['holds'] else 'FAILS'}), fuel "
                f"mean {_f(s['fuel_mean_kg'])} kg p99 {_f(s['fuel_p99_kg'])} kg; p99.73 vz "
                f"{_f(p['vertical_speed_m_s'])} m/s vh {_f(p['horizontal_speed_m_s'])} m/s tilt "
                f"{_f(p['tilt_deg'])} deg fuel {_f(p['fuel_kg'])} kg; least separation height "
                f"{_f(s['separation_height_min_m'])} m; {s['stream']} {s['seed']}, campaign "
                f"{s['config_hash'][:16]}")
    return "\n".join(lines)


def recorded_code_digest(path: str | Path) -> str | None:
    """Return the code digest a gain file's header records, None when it records none."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return None
    m = re.search(rf"^#\s*{CODE_LINE}(\S+?),", text, flags=re.MULTILINE)
    return m.group(1) if m else None


def export(gains: GainSet, path: str | Path, header: str) -> GainSet:
    """Write ``gains`` to ``path`` atomically (never half a file); return what was written."""
    gains = snap(gains)
    tomlio.atomic_write_text(path, tomlio.dumps(gains, header))
    return gains


def _f(x: float | None) -> str:
    return "nan" if x is None or not math.isfinite(x) else f"{x:.4g}"
