"""Verify a gain set on fresh campaigns and export it as the file the runtime loop reads.

Verification re-flies a gain set on campaigns it was not tuned on (another seed): the clean
cases and each fault class alone. A campaign *holds* when every case lands within every limit
and the Clopper-Pearson 90 % lower bound of the success rate meets the required confidence
(0.9973 by default: what 852 clean cases out of 852 can show). The exported file is written
atomically (:func:`marsbrake.tomlio.atomic_write_text`), its header recording the search and
the verified statistics; the gain set is first snapped to its file representation (degrees in
the file), so that the file holds exactly the set that was verified (docs/tuning.md).
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Sequence
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from marsbrake import tomlio
from marsbrake.gnc.gains import GainSet
from marsbrake.sim.campaign.case import fly_case
from marsbrake.sim.campaign.config import CampaignConfig
from marsbrake.sim.campaign.faults import FAULT_NAMES
from marsbrake.sim.campaign.run import Backend, CampaignResult, campaign_backend, run_campaign
from marsbrake.sim.campaign.statistics import clopper_pearson_lower, json_safe

CONFIDENCE_DEFAULT = 0.9973
"""Required 90 % lower bound of the success rate (852/852 clean cases reach it)."""
CLEAN = "clean"
_LIMIT_FLAGS = {"vertical-speed": "pass_vertical_speed",
                "horizontal-speed": "pass_horizontal_speed", "tilt": "pass_tilt",
                "fuel": "pass_fuel"}


@dataclass(frozen=True)
class ClassVerdict:
    """One verification campaign (clean, or one fault class) and its verdict."""

    name: str
    result: CampaignResult
    confidence: float

    @property
    def lower_bound(self) -> float:
        """Clopper-Pearson 90 % lower bound of the success rate."""
        s = self.result.statistics
        return clopper_pearson_lower(s.n_success, s.n_cases, 0.9)

    @property
    def failing_limits(self) -> dict[str, int]:
        """Cases that broke each limit (withdrawal where judged; flight failures as causes)."""
        out: dict[str, int] = {}
        for o in self.result.outcomes:
            if o.success:
                continue
            broken = [k for k, f in _LIMIT_FLAGS.items() if not getattr(o, f)]
            if o.withdrawal_judged and not o.pass_withdrawal:
                broken.append("withdrawal")
            for k in broken or [o.cause_category]:
                out[k] = out.get(k, 0) + 1
        return dict(sorted(out.items()))

    @property
    def holds(self) -> bool:
        """Every case within every limit, and the lower bound meets the confidence."""
        s = self.result.statistics
        return s.n_success == s.n_cases and self.lower_bound >= self.confidence

    def problems(self) -> list[str]:
        """Why the campaign does not hold (empty when it holds)."""
        s, out = self.result.statistics, []
        if s.n_success < s.n_cases:
            out.append(f"{self.name}: {s.n_cases - s.n_success} of {s.n_cases} cases failed ("
                       + ", ".join(f"{k} {v}" for k, v in self.failing_limits.items()) + ")")
        if self.lower_bound < self.confidence:
            out.append(f"{self.name}: 90 % lower bound {self.lower_bound:.5f} < required "
                       f"{self.confidence:g}" + (f" ({s.n_cases} cases cannot show more)"
                                                 if s.n_success == s.n_cases else ""))
        return out

    def summary(self) -> dict[str, Any]:
        """JSON-ready statistics: success, lower bound, fuel mean and p99, p99.73 of each."""
        s = self.result.statistics
        fuel = [o.fuel_kg for o in self.result.outcomes if math.isfinite(o.fuel_kg)]
        return {"name": self.name, "n_cases": s.n_cases, "n_success": s.n_success,
                "success_rate": s.success_rate, "lower_bound_90": self.lower_bound,
                "fuel_mean_kg": sum(fuel) / len(fuel) if fuel else None,
                "fuel_p99_kg": s.percentiles["fuel_kg"]["99"],
                "p99_73": {k: v["99.73"] for k, v in s.percentiles.items()},
                "failing_limits": self.failing_limits, "holds": self.holds,
                "seed": self.result.config.seed, "config_hash": self.result.config_hash}


@dataclass(frozen=True)
class Verification:
    """Every verification campaign of one gain set."""

    gains: GainSet
    classes: tuple[ClassVerdict, ...]

    @property
    def holds(self) -> bool:
        """True when every campaign holds."""
        return all(c.holds for c in self.classes)

    def problems(self) -> list[str]:
        """Why it does not hold, one entry per failing campaign and reason."""
        return [p for c in self.classes for p in c.problems()]

    def to_json(self) -> dict[str, Any]:
        """JSON-ready report of every campaign (NaN as null)."""
        return json_safe({"gains": self.gains.name, "holds": self.holds,
                           "problems": self.problems(),
                           "campaigns": [c.summary() for c in self.classes]})


def fault_classes(text: str | None) -> tuple[str, ...]:
    """Parse ``--faults`` of verification: ``all``, ``none`` or names (each flown alone)."""
    from marsbrake.sim.campaign.faults import parse_faults

    return parse_faults(text) if text is not None else FAULT_NAMES


def verify(gains: GainSet, n: int, seed: int, faults: Sequence[str] = (),
           n_faults: int | None = None, confidence: float = CONFIDENCE_DEFAULT,
           base: CampaignConfig | None = None, workers: int | None = None,
           scheduler: str | None = None, progress: bool = True,
           backend: Backend | None = None) -> Verification:
    """Fly ``gains`` on ``n`` clean cases and on ``n_faults`` cases of each fault class.

    ``base`` gives the vehicle, sensors, dispersions and limits (default: the shipped ones);
    ``backend`` an open :func:`~marsbrake.sim.campaign.run.campaign_backend` to fly every class
    on (default: one opened here for all of them, on ``workers`` or ``scheduler``).
    """
    if not 0.0 < confidence < 1.0:
        raise tomlio.ConfigError("--confidence", f"must be within (0, 1), got {confidence}")
    with ExitStack() as stack:
        if backend is None:
            backend = stack.enter_context(campaign_backend(workers, scheduler))
        classes = []
        for name in (CLEAN, *faults):
            kw = dict(n=n if name == CLEAN else (n_faults or n), seed=seed,
                      faults=() if name == CLEAN else (name,), gains=gains)
            config = (dataclasses.replace(base, **kw) if base is not None
                      else CampaignConfig(**kw))
            result = run_campaign(config, fly_case, progress=progress, backend=backend)
            classes.append(ClassVerdict(name, result, confidence))
    return Verification(gains, tuple(classes))


def snap(gains: GainSet) -> GainSet:
    """Return the gain set its own file gives back (degrees in the file, radians inside)."""
    for _ in range(4):
        again = tomlio.from_dict(GainSet, tomlio.loads_table(tomlio.dumps(gains)))
        if again == gains:
            return gains
        gains = again
    return gains


def export_header(gains: GainSet, search: dict[str, Any], verification: Verification,
                  baseline: Verification | None = None) -> str:
    """Return the header of an exported gain file: the search and the verified statistics."""
    lines = [f'marsbrake gain set "{gains.name}", found by a gain search and verified on fresh '
             "campaigns (docs/tuning.md).",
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
                f"{label} {c.name}: {s['n_success']}/{s['n_cases']} within the limits, 90 % "
                f"lower bound {s['lower_bound_90']:.4f}, fuel mean {_f(s['fuel_mean_kg'])} kg "
                f"p99 {_f(s['fuel_p99_kg'])} kg; p99.73 vz {_f(p['vertical_speed_m_s'])} m/s "
                f"vh {_f(p['horizontal_speed_m_s'])} m/s tilt {_f(p['tilt_deg'])} deg "
                f"fuel {_f(p['fuel_kg'])} kg withdrawal {_f(p['withdrawal_m'])} m; seed "
                f"{s['seed']}, campaign {s['config_hash'][:16]}")
    return "\n".join(lines)


def export(gains: GainSet, path: str | Path, header: str) -> GainSet:
    """Write ``gains`` to ``path`` atomically (never half a file); return what was written."""
    gains = snap(gains)
    tomlio.atomic_write_text(path, tomlio.dumps(gains, header))
    return gains


def _f(x: float | None) -> str:
    return "nan" if x is None or not math.isfinite(x) else f"{x:.4g}"
