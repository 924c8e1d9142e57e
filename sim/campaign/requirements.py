"""What "meets the touchdown limits" means for a gain set: the requirements file, and its verdict.

The file (default ``sim/data/requirements.toml``, package data; every line sourced or marked as
an assumption) gives the touchdown limits, an optional least separation height, and per class
(``clean`` and each fault class alone, :data:`.faults.FAULT_NAMES`) the probability of landing
within every limit, the confidence at which a campaign must show it and the size of the
verification campaign. A class holds when the exact one-sided Clopper-Pearson lower bound of its
campaign's success rate at that confidence is at least the probability (docs/design.md,
"Evidence"). A campaign too small to show the requirement even without a failure is refused.
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from scipy import stats

from marsbrake import tomlio
from marsbrake.tomlio import ConfigError

from ..outcome import CaseOutcome, TouchdownLimits
from .faults import FAULT_NAMES
from .statistics import clopper_pearson_lower

CLEAN = "clean"
CLASSES = (CLEAN, *FAULT_NAMES)
CASES_MAX = 1_000_000


def least_cases(probability: float, confidence: float) -> int:
    """Fewest cases whose every success shows ``probability`` at ``confidence``.

    All ``n`` of ``n`` give the bound ``(1 - confidence) ** (1 / n)``
    (:func:`.statistics.clopper_pearson_lower`), at least ``probability`` from
    ``n = ln(1 - confidence) / ln(probability)`` on: 0.9995 at 90 % takes 4,605 cases.
    """
    n = math.ceil(math.log(1.0 - confidence) / math.log(probability) - 1e-9)
    while (1.0 - confidence) ** (1.0 / n) < probability:  # guard the rounding of the logs
        n += 1
    return n


def failures_allowed(n: int, probability: float, confidence: float) -> int:
    """Most failures in ``n`` cases whose Clopper-Pearson bound still shows ``probability``.

    -1 when not even ``n`` of ``n`` shows it. The bound falls as the failures grow, so the
    count is found by bisection on :func:`.statistics.clopper_pearson_lower`.
    """
    if clopper_pearson_lower(n, n, confidence) < probability:
        return -1
    lo, hi = 0, n  # lo failures hold, hi failures do not (n failures: bound 0)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if clopper_pearson_lower(n - mid, n, confidence) >= probability:
            lo = mid
        else:
            hi = mid
    return lo


@dataclass(frozen=True)
class ClassRequirement:
    """The requirement on one class: a probability shown at a confidence on ``cases`` cases."""

    probability: float
    confidence: float
    cases: int

    @property
    def least_cases(self) -> int:
        """Fewest cases that can show the requirement (:func:`least_cases`)."""
        return least_cases(self.probability, self.confidence)

    @property
    def failures_allowed(self) -> int:
        """Most failures in ``cases`` cases that still show the requirement (-1: none can)."""
        return failures_allowed(self.cases, self.probability, self.confidence)

    def pass_probability(self, failure_rate: float) -> float:
        """Probability that a set failing at ``failure_rate`` holds on ``cases`` cases.

        The binomial probability of at most :attr:`failures_allowed` failures: the power of
        the verification. At ``failure_rate = 1 - probability`` it is at most
        ``1 - confidence`` whatever the size (the bound's guarantee).
        """
        return float(stats.binom.cdf(self.failures_allowed, self.cases, failure_rate))

    def text(self) -> str:
        """``>= 0.9995 at 90 %``."""
        return f">= {self.probability:g} at {100 * self.confidence:g} %"


@dataclass(frozen=True)
class Requirements:
    """The requirements a gain set must meet (docs/design.md, "Evidence")."""

    limits: TouchdownLimits
    separation_height_min_m: float
    """[m] least separation height; 0 judges none."""
    classes: dict[str, ClassRequirement]
    source: str
    """Where they were read from (a path, or the package file's name)."""
    table: dict = dataclasses.field(default_factory=dict, compare=False, repr=False)
    """The parsed file they were built from (a tune history stores it)."""

    def passed(self, outcome: CaseOutcome) -> bool:
        """Return whether the case landed within every limit and separated high enough."""
        return outcome.success and not (
            self.separation_height_min_m > 0
            and not outcome.separation_height_m >= self.separation_height_min_m)

    def relaxed_to(self, n_clean: int, n_fault: int) -> Requirements:
        """Return the same requirements at the sizes of a quick look: never evidence.

        Each class takes ``n_clean`` or ``n_fault`` cases, and a probability no larger than
        those cases can show without a failure, ``(1 - confidence) ** (1 / n)``.
        """
        classes = {}
        for name, req in self.classes.items():
            n = n_clean if name == CLEAN else n_fault
            shown = (1.0 - req.confidence) ** (1.0 / n) * (1.0 - 1e-12)
            classes[name] = ClassRequirement(min(req.probability, shown), req.confidence, n)
        return dataclasses.replace(self, classes=classes,
                                   source=f"{self.source} relaxed to {n_clean}/{n_fault} cases")

    def check_cases(self, name: str, n: int, option: str) -> None:
        """Refuse a campaign of ``n`` cases of class ``name`` that can never show it.

        Raises
        ------
        ConfigError
            Naming ``option``, the requirement and the least ``n`` that could show it.
        """
        req = self.classes[name]
        if n < req.least_cases:
            raise ConfigError(option, f"{n} cases of {name} cannot show {req.text()} even "
                              f"without a failure; it takes at least {req.least_cases}")


@dataclass(frozen=True)
class ClassResult:
    """A class's verdict: its cases against its requirement."""

    name: str
    n_cases: int
    n_passed: int
    requirement: ClassRequirement

    @property
    def n_failed(self) -> int:
        """Cases that broke a limit (or failed to fly)."""
        return self.n_cases - self.n_passed

    @property
    def lower_bound(self) -> float:
        """Clopper-Pearson lower bound of the success rate at the requirement's confidence."""
        return clopper_pearson_lower(self.n_passed, self.n_cases, self.requirement.confidence)

    @property
    def holds(self) -> bool:
        """The lower bound meets the required probability."""
        return self.lower_bound >= self.requirement.probability

    def line(self) -> str:
        """One printed line: n, failures, bound, requirement, verdict."""
        c = self.requirement.confidence
        allowed = failures_allowed(self.n_cases, self.requirement.probability, c)
        return (f"{self.name}: {self.n_passed}/{self.n_cases} within every limit, "
                f"{self.n_failed} failed (at most {max(allowed, 0)} hold), "
                f"{100 * c:g} % lower bound {self.lower_bound:.5f}, "
                f"required {self.requirement.text()} -> {'holds' if self.holds else 'FAILS'}")


def judge_class(requirements: Requirements, name: str,
                outcomes: tuple[CaseOutcome, ...] | list[CaseOutcome]) -> ClassResult:
    """Judge the outcomes of one class's campaign against its requirement."""
    passed = sum(requirements.passed(o) for o in outcomes)
    return ClassResult(name, len(outcomes), passed, requirements.classes[name])


def _probability(key: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ConfigError(key, f"must be a number, got {value!r}")
    if not 0.0 < value < 1.0:
        raise ConfigError(key, f"must be within (0, 1), got {value!r}")
    return float(value)


def _class(name: str, table: object) -> ClassRequirement:
    prefix = f"classes.{name}."
    if not isinstance(table, dict):
        raise ConfigError(prefix.rstrip("."), "must be a table")
    keys = ("probability", "confidence", "cases")
    for key in table:
        if key not in keys:
            raise ConfigError(prefix + key, f"unknown key (allowed: {', '.join(keys)})")
    for key in keys:
        if key not in table:
            raise ConfigError(prefix + key, "missing key")
    p = _probability(prefix + "probability", table["probability"])
    c = _probability(prefix + "confidence", table["confidence"])
    n = table["cases"]
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= CASES_MAX:
        raise ConfigError(prefix + "cases", f"must be an integer within [1, {CASES_MAX}], "
                          f"got {n!r}")
    req = ClassRequirement(p, c, n)
    if n < req.least_cases:
        raise ConfigError(prefix + "cases", f"{n} cases cannot show {req.text()}; it takes at "
                          f"least {req.least_cases}")
    return req


def requirements_from_table(data: dict, source: str) -> Requirements:
    """Build :class:`Requirements` from a parsed file, checking every key.

    Raises
    ------
    ConfigError
        An unknown or missing key or class, a probability or confidence outside (0, 1), a
        campaign too small for its requirement, a limit outside its range.
    """
    for key in data:
        if key not in ("limits", "classes"):
            raise ConfigError(key, "unknown key (allowed: classes, limits)")
    for key in ("limits", "classes"):
        if key not in data:
            raise ConfigError(key, "missing table")
    limits_table = data["limits"]
    if not isinstance(limits_table, dict):
        raise ConfigError("limits", "must be a table")
    limits_table = dict(limits_table)
    h_min = limits_table.pop("separation_height_min_m", None)
    if h_min is None:
        raise ConfigError("limits.separation_height_min_m", "missing key (0 judges none)")
    if (isinstance(h_min, bool) or not isinstance(h_min, int | float)
            or not 0.0 <= h_min <= 1e4):
        raise ConfigError("limits.separation_height_min_m",
                          f"must be a number within [0, 10000], got {h_min!r}")
    missing = [f for f in ("vertical_speed_max_m_s", "horizontal_speed_max_m_s", "tilt_max_deg",
                           "fuel_fraction_max", "withdrawal_min_m", "check_withdrawal")
               if f not in limits_table]
    if missing:  # every limit stated in the file, none taken from a default in code
        raise ConfigError(f"limits.{missing[0]}", "missing key")
    limits = tomlio.from_dict(TouchdownLimits, limits_table, "limits.")
    classes_table = data["classes"]
    if not isinstance(classes_table, dict):
        raise ConfigError("classes", "must be a table")
    for name in classes_table:
        if name not in CLASSES:
            raise ConfigError(f"classes.{name}", f"unknown class (allowed: {', '.join(CLASSES)})")
    for name in CLASSES:
        if name not in classes_table:
            raise ConfigError(f"classes.{name}", "missing class")
    classes = {name: _class(name, classes_table[name]) for name in CLASSES}
    return Requirements(limits, float(h_min), classes, source, data)


DEFAULT_FILE = "requirements.toml"


def load_requirements(path: str | os.PathLike | None = None) -> Requirements:
    """Load a requirements file (the shipped ``sim/data/requirements.toml`` when None)."""
    if path is None:
        ref = resources.files("marsbrake.sim") / "data" / DEFAULT_FILE
        return requirements_from_table(tomlio.loads_table(ref.read_text(encoding="utf-8"),
                                                          DEFAULT_FILE), DEFAULT_FILE)
    return requirements_from_table(tomlio.read_table(path), str(Path(path)))
