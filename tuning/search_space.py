"""The gain search space, read from the tuning bounds the :class:`GainSet` fields declare.

Each tunable field of :mod:`marsbrake.gnc.gains` carries ``tune = (lo, hi)`` (SI), ``log`` and
``group`` metadata (:func:`marsbrake.gnc.gains.tunable`). A search picks fields by group name
(:data:`marsbrake.gnc.gains.TUNING_GROUPS`, or ``all``) or by dotted name
(``segment10.s_vr_rad_per_m_s``), and moves in the unit cube: coordinate ``u`` in [0, 1] maps to
``lo + u (hi - lo)``, or on a log scale to ``lo (hi / lo) ** u``. Every other gain stays at the
base set's value (docs/tuning.md).
"""

from __future__ import annotations

import dataclasses
import math
import typing
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from marsbrake.gnc.gains import TUNING_GROUPS, GainSet
from marsbrake.tomlio import ConfigError, file_key

ALL = "all"


@dataclass(frozen=True)
class Dimension:
    """One tunable gain: its dotted name, tuning bounds (SI), scale and group."""

    name: str
    lo: float
    hi: float
    log: bool
    group: str | None

    @property
    def file_name(self) -> str:
        """Dotted key as the gain file spells it (degrees where the key says)."""
        table, field = self.name.split(".")
        return f"{table}.{file_key(field)}"

    def from_unit(self, u: float) -> float:
        """[SI] the value at unit coordinate ``u`` (clipped to [0, 1])."""
        u = min(max(float(u), 0.0), 1.0)
        if self.log:
            value = math.exp(math.log(self.lo) + u * (math.log(self.hi) - math.log(self.lo)))
        else:
            value = self.lo + u * (self.hi - self.lo)
        return min(max(value, self.lo), self.hi)

    def to_unit(self, value: float) -> float:
        """Return the unit coordinate of ``value`` (SI); outside [0, 1] when out of bounds."""
        if self.log:
            return (math.log(value) - math.log(self.lo)) / (math.log(self.hi) - math.log(self.lo))
        return (value - self.lo) / (self.hi - self.lo)

    def contains(self, value: float) -> bool:
        """Return True when ``value`` (SI) is finite and within the tuning bounds."""
        return math.isfinite(value) and self.lo <= value <= self.hi


def tunable_dimensions() -> tuple[Dimension, ...]:
    """Every field of :class:`GainSet` that declares tuning bounds, in the packing order."""
    hints = typing.get_type_hints(GainSet)
    out = []
    for table in dataclasses.fields(GainSet):
        if not dataclasses.is_dataclass(hints[table.name]):
            continue
        for f in dataclasses.fields(hints[table.name]):
            if "tune" in f.metadata:
                lo, hi = f.metadata["tune"]
                out.append(Dimension(f"{table.name}.{f.name}", lo, hi,
                                     bool(f.metadata.get("log")), f.metadata.get("group")))
    return tuple(out)


def select(params: str | Iterable[str] | None) -> tuple[Dimension, ...]:
    """Return the dimensions named by groups and dotted names (``"vertical,horizontal"``).

    Raises
    ------
    ConfigError
        Naming ``--params`` and the unknown or untunable name.
    """
    if params is None:
        params = ALL
    tokens = [t.strip() for t in (params.split(",") if isinstance(params, str) else params)]
    tokens = [t for t in tokens if t]
    if not tokens:
        raise ConfigError("--params", "names no group or gain")
    dims = tunable_dimensions()
    by_name = {d.name: d for d in dims} | {d.file_name: d for d in dims}
    chosen: set[str] = set()
    for t in tokens:
        if t == ALL:
            chosen |= {d.name for d in dims}
        elif t in TUNING_GROUPS:
            chosen |= {d.name for d in dims if d.group == t}
        elif t in by_name:
            chosen.add(by_name[t].name)
        else:
            raise ConfigError("--params", f"unknown group or tunable gain {t!r} (groups: "
                              f"{', '.join(TUNING_GROUPS + (ALL,))}; or a dotted name such as "
                              f"{dims[0].name})")
    return tuple(d for d in dims if d.name in chosen)


@dataclass(frozen=True)
class SearchSpace:
    """The chosen dimensions around a base gain set (every other gain stays as it is)."""

    base: GainSet
    dims: tuple[Dimension, ...]

    @property
    def names(self) -> tuple[str, ...]:
        """Dotted field names, in coordinate order."""
        return tuple(d.name for d in self.dims)

    @property
    def size(self) -> int:
        """Number of coordinates."""
        return len(self.dims)

    def values(self, gains: GainSet) -> np.ndarray:
        """[SI] the chosen gains of ``gains``, in coordinate order."""
        out = []
        for d in self.dims:
            table, field = d.name.split(".")
            out.append(float(getattr(getattr(gains, table), field)))
        return np.array(out)

    def to_unit(self, gains: GainSet) -> np.ndarray:
        """Return the unit coordinates of ``gains`` (outside [0, 1] for a set out of bounds)."""
        return np.array([d.to_unit(v) for d, v in zip(self.dims, self.values(gains))])

    def from_unit(self, u: Sequence[float], name: str | None = None) -> GainSet:
        """Return the base set with the chosen gains at unit coordinates ``u`` (clipped)."""
        u = np.asarray(u, dtype=float)
        if u.shape != (self.size,):
            raise ValueError(f"need {self.size} coordinates, got shape {u.shape}")
        gains = self.base.with_values(**{d.name: d.from_unit(x) for d, x in zip(self.dims, u)})
        return dataclasses.replace(gains, name=name) if name is not None else gains

    def check_values(self, values: dict[str, float]) -> None:
        """Check recorded values of the chosen gains (a history row) against the bounds.

        Raises
        ------
        ConfigError
            Naming the dotted key: missing, non-finite or outside its tuning bounds.
        """
        for d in self.dims:
            if d.name not in values:
                raise ConfigError(d.name, "missing key")
            v = values[d.name]
            if not math.isfinite(v):
                raise ConfigError(d.name, f"must be finite, got {v}")
            if not d.contains(v):
                raise ConfigError(d.name, f"must be within its tuning bounds [{d.lo:g}, "
                                  f"{d.hi:g}] (SI), got {v:g}")

    def bounds_table(self) -> list[dict[str, typing.Any]]:
        """Rows ``{"name", "lo", "hi", "log", "base"}`` (SI) of the chosen dimensions."""
        return [{"name": d.name, "lo": d.lo, "hi": d.hi, "log": d.log, "base": float(v)}
                for d, v in zip(self.dims, self.values(self.base))]


def search_space(base: GainSet, params: str | Iterable[str] | None = ALL) -> SearchSpace:
    """Return the search space of ``params`` around ``base``.

    Raises
    ------
    ConfigError
        An unknown name (``--params``), or a base gain outside its tuning bounds (named).
    """
    space = SearchSpace(base, select(params))
    for d, v in zip(space.dims, space.values(base)):
        if not d.contains(v):
            raise ConfigError(d.file_name, f"the base value {v:g} (SI) lies outside its tuning "
                              f"bounds [{d.lo:g}, {d.hi:g}]")
    return space
