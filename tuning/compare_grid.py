"""The separation states of ``marsbrake compare``: grids read from TOML by the one loader.

A grid has two parts, each optional. ``parachute``: every vertical speed with every drift, the
lander under the parachute (start mode 6) so that the gain set's engine-start forecast sets the
separation height, started as a campaign case is (:func:`sim.campaign.case.start_height_m`).
``fixed_height``: at separation (start mode 8) at each height, every vertical speed with every
drift. The drift is along +X_l. The built-in grids (``quick``, ``full``) are package data,
``tuning/data/compare_grids.toml``; a grid file holds the keys of one grid at its top level.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from marsbrake import tomlio
from marsbrake.gnc.gains import GainSet
from marsbrake.sim.campaign.case import start_height_m
from marsbrake.sim.scenario import Scenario
from marsbrake.tomlio import ConfigError, bounded

GRIDS_FILE = Path(__file__).parent / "data" / "compare_grids.toml"
BUILTIN_GRIDS = ("quick", "full")
MAX_STATES = 400
"""Largest grid: each state is a flight and an optimum (~2 s) per gain set."""
WITHDRAWAL_MIN_M = 80.0
"""[m] the withdrawal every state is judged against (the campaign's limit, paper: 80 m)."""


@dataclass(frozen=True)
class ParachuteGrid:
    """States under the parachute: ``vertical_m_s`` x ``drift_m_s`` (both or neither)."""

    vertical_m_s: tuple[float, ...] = bounded(1.0, 150.0, ())
    """[m/s] descent speeds (down positive), 1-150 m/s."""
    drift_m_s: tuple[float, ...] = bounded(0.0, 100.0, ())
    """[m/s] horizontal speeds (the wind drift), 0-100 m/s."""


@dataclass(frozen=True)
class HeightGrid:
    """States at separation: ``height_m`` x ``vertical_m_s`` x ``drift_m_s`` (all or none)."""

    height_m: tuple[float, ...] = bounded(10.0, 20000.0, ())
    """[m] separation heights, 10 m - 20 km."""
    vertical_m_s: tuple[float, ...] = bounded(0.0, 150.0, ())
    """[m/s] descent speeds at separation (down positive), 0-150 m/s."""
    drift_m_s: tuple[float, ...] = bounded(0.0, 100.0, ())
    """[m/s] horizontal speeds at separation, 0-100 m/s."""


@dataclass(frozen=True)
class CompareGrid:
    """A grid of separation states (see the module)."""

    name: str
    parachute: ParachuteGrid = field(default_factory=ParachuteGrid)
    fixed_height: HeightGrid = field(default_factory=HeightGrid)

    def __post_init__(self) -> None:
        p, h = self.parachute, self.fixed_height
        if bool(p.vertical_m_s) != bool(p.drift_m_s):
            raise ConfigError("parachute", "give both vertical_m_s and drift_m_s, or neither")
        if len({bool(h.height_m), bool(h.vertical_m_s), bool(h.drift_m_s)}) > 1:
            raise ConfigError("fixed_height", "give height_m, vertical_m_s and drift_m_s, "
                              "or none of them")
        n = len(self.states())
        if n == 0:
            raise ConfigError("parachute", "the grid has no state (give parachute or "
                              "fixed_height speeds)")
        if n > MAX_STATES:
            raise ConfigError("parachute", f"at most {MAX_STATES} states, got {n}")

    def states(self) -> list[GridState]:
        """Return the states, the parachute part first, vertical speed slowest."""
        p, h = self.parachute, self.fixed_height
        out = [GridState("parachute", vr, vn) for vr in p.vertical_m_s for vn in p.drift_m_s]
        out += [GridState("fixed-height", vr, vn, hm) for hm in h.height_m
                for vr in h.vertical_m_s for vn in h.drift_m_s]
        return out


@dataclass(frozen=True)
class GridState:
    """One separation state of a grid (the nominal values; the flight's true ones differ)."""

    grid: str
    """``"parachute"`` or ``"fixed-height"``."""
    vertical_m_s: float
    """[m/s] descent speed (down positive): under the parachute, or at separation."""
    drift_m_s: float
    """[m/s] horizontal speed, along +X_l."""
    height_m: float | None = None
    """[m] separation height (fixed-height states; None: set by the forecast)."""

    @property
    def label(self) -> str:
        """Short text naming the state."""
        h = "" if self.height_m is None else f" at {self.height_m:g} m"
        return f"{self.vertical_m_s:g} m/s down, {self.drift_m_s:g} m/s drift{h}"

    def scenario(self, gains: GainSet, withdrawal_min_m: float = WITHDRAWAL_MIN_M) -> Scenario:
        """Return the scenario of this state for ``gains`` (its forecast sets the start height).

        The reference aims at the gain set's contact speed V_cpc, the heuristic's touchdown.
        """
        vr, vn = self.vertical_m_s, self.drift_m_s
        if self.height_m is None:
            mode, h = 6, start_height_m(gains, vr, vn)
        else:
            mode, h = 8, self.height_m
        return Scenario(
            name=f"compare {self.label}", start_mode=mode, r0_m=(0.0, 0.0, h),
            v0_m_s=(vn, 0.0, -vr), withdrawal_min_m=withdrawal_min_m,
            touchdown_vertical_speed_m_s=gains.vertical.v_cpc_m_s,
            description=f"marsbrake compare, {self.grid} grid")


def load_grid(name_or_path: str | Path) -> CompareGrid:
    """Return a built-in grid (``quick``, ``full``) or the grid of a TOML file.

    Raises
    ------
    tomlio.ConfigError
        Unknown, missing or out-of-range key (named), an empty or oversized grid.
    """
    if str(name_or_path) in BUILTIN_GRIDS:
        table = tomlio.read_table(GRIDS_FILE)[str(name_or_path)]
        return tomlio.from_dict(CompareGrid, table, f"{name_or_path}.")
    return tomlio.load(CompareGrid, name_or_path)

