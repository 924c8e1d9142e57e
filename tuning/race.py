"""Race the promising candidates of a search on growing fresh cases before one is accepted.

A search picks its best candidate on the cases it was scored on, so that candidate's score is
biased (the winner's curse: of many candidates, the one that was luckiest on 600 cases wins).
Successive halving takes that bias away before the export gate: the best
:data:`RACE_CANDIDATES` distinct *feasible* rows of the search's history
(:func:`select_candidates`) fly a first rung of fresh search-stream cases, the best half of them
that stays feasible on that rung flies the next, larger rung, and so on; the best feasible
candidate of the last rung is the winner (docs/tuning.md, "Racing"). Every rung flies new
cases: its seed is :func:`rung_seed` of the search seed and the rung (search stream, never the
holdout: :mod:`marsbrake.sim.campaign.seeds`), with the search's share and mix of faults, and
its feasibility is judged as the search's (:mod:`.objective`: each class's allowance grows with
the rung's cases). When no candidate is feasible on a rung, the race has no winner and nothing
is exported.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from marsbrake.gnc.gains import GainSet
from marsbrake.sim.campaign.config import N_MAX
from marsbrake.sim.campaign.seeds import SEED_MAX
from marsbrake.tomlio import ConfigError

RACE_CANDIDATES = 8
"""Candidates taken from the history into the first rung."""
RUNG_GROWTH = (4, 16)
"""Default rungs: these multiples of the search's cases (600 cases: 2,400 then 9,600)."""
OPTION = "--race"

RungEvaluate = Callable[[Sequence[GainSet], int, int], Sequence[Any]]
"""``evaluate(gain_sets, n, seed) -> scores`` on ``n`` cases of search seed ``seed``; a score
has ``objective``, ``feasible``, ``failures``, ``allowed``, ``fuel_mean_kg``
(:class:`.objective.Evaluation`)."""


def default_sizes(cases: int) -> tuple[int, ...]:
    """Return the rungs a search of ``cases`` cases races on by default.

    :data:`RUNG_GROWTH` times ``cases``, at most :data:`~marsbrake.sim.campaign.config.N_MAX`,
    distinct.
    """
    sizes: list[int] = []
    for k in RUNG_GROWTH:
        n = min(k * cases, N_MAX)
        if not sizes or n > sizes[-1]:
            sizes.append(n)
    return tuple(sizes)


def parse_sizes(text: str, cases: int, option: str = OPTION) -> tuple[int, ...]:
    """Parse ``N1,N2,...``: integers, strictly increasing, from ``cases`` to ``N_MAX``.

    Raises
    ------
    ConfigError
        Naming ``option`` and the rule broken.
    """
    parts = [p.strip() for p in str(text).split(",")]
    try:
        sizes = tuple(int(p) for p in parts)
    except ValueError:
        raise ConfigError(option, f"must be comma-separated case counts, got {text!r}") from None
    check_sizes(sizes, cases, option)
    return sizes


def check_sizes(sizes: Sequence[int], cases: int, option: str = OPTION) -> None:
    """Refuse rungs that are not increasing, below ``cases`` or above ``N_MAX``.

    Raises
    ------
    ConfigError
        Naming ``option`` (or the history's key) and the rule broken.
    """
    if not sizes or not all(isinstance(n, int) and not isinstance(n, bool) for n in sizes):
        raise ConfigError(option, f"must be one or more case counts, got {list(sizes)!r}")
    if any(b <= a for a, b in zip(sizes, sizes[1:])):
        raise ConfigError(option, f"rung sizes must be strictly increasing, got "
                          f"{','.join(map(str, sizes))}")
    if sizes[0] < cases:
        raise ConfigError(option, f"rung sizes must be at least the search's {cases} cases, "
                          f"got {sizes[0]}")
    if sizes[-1] > N_MAX:
        raise ConfigError(option, f"rung sizes must be at most the campaign maximum {N_MAX}, "
                          f"got {sizes[-1]}")


def rung_seed(search_seed: int, rung: int) -> int:
    """Search-stream seed of rung ``rung`` (0, 1, ...) of the race after search ``search_seed``.

    A hash of both, within ``[0, SEED_MAX]`` and never the search seed itself: each rung flies
    cases neither the search nor another rung flew, and a resumed search races on the same ones.
    """
    for salt in range(1000):
        h = hashlib.sha256(f"race\n{search_seed}\n{rung}\n{salt}".encode()).digest()
        seed = int.from_bytes(h[:8], "big") & SEED_MAX
        if seed != search_seed:
            return seed
    raise AssertionError("unreachable: 1000 hashes equal to the search seed")


def select_candidates(rows: Sequence[Mapping[str, float]], dim: int,
                      k: int = RACE_CANDIDATES) -> list[int]:
    """Return the indices of the best ``k`` distinct feasible history rows, best first.

    Rows are :class:`.optimizers.History` rows (``feasible``, ``objective``, ``u0..``);
    candidates are distinct by their unit coordinates; ties keep the earlier row.
    """
    seen: set[tuple[float, ...]] = set()
    out: list[int] = []
    order = sorted(range(len(rows)), key=lambda i: (rows[i]["objective"], i))
    for i in order:
        if rows[i].get("feasible", 0.0) != 1.0:
            continue
        u = tuple(rows[i][f"u{d}"] for d in range(dim))
        if u in seen:
            continue
        seen.add(u)
        out.append(i)
        if len(out) == k:
            break
    return out


@dataclass(frozen=True)
class Entry:
    """One candidate on one rung."""

    index: int
    """Its row in the search's history."""
    objective: float
    fuel_mean_kg: float
    n_failures: int
    failures_allowed: int
    feasible: bool

    def to_json(self) -> dict[str, Any]:
        """JSON-ready figures."""
        return {"index": self.index, "objective_kg": self.objective,
                "fuel_mean_kg": self.fuel_mean_kg, "failures": self.n_failures,
                "failures_allowed": self.failures_allowed, "feasible": self.feasible}


@dataclass(frozen=True)
class Rung:
    """One rung: its cases, every entrant's figures, and who goes on."""

    cases: int
    seed: int
    entries: tuple[Entry, ...]
    """Best first (by objective on this rung)."""
    kept: tuple[int, ...]
    """History indices of the candidates kept, best first."""

    def lines(self, number: int) -> list[str]:
        """Return the printed figures of the rung."""
        out = [f"race rung {number}: {self.cases} cases, search seed {self.seed}, "
               f"{len(self.entries)} candidates, {len(self.kept)} kept"]
        for e in self.entries:
            mark = "kept" if e.index in self.kept else ("dropped" if e.feasible
                                                        else "dropped, infeasible")
            out.append(f"  candidate {e.index}: {e.n_failures} failed (allowed "
                       f"{e.failures_allowed}), objective {e.objective:.3f} kg, fuel mean "
                       f"{e.fuel_mean_kg:.2f} kg: {mark}")
        return out

    def to_json(self) -> dict[str, Any]:
        """JSON-ready figures."""
        return {"cases": self.cases, "seed": self.seed,
                "entries": [e.to_json() for e in self.entries], "kept": list(self.kept)}


@dataclass(frozen=True)
class RaceResult:
    """Every rung of a race and its winner (None: no candidate survived)."""

    candidates: tuple[int, ...]
    rungs: tuple[Rung, ...]

    @property
    def winner(self) -> int | None:
        """History index of the winner: the best kept candidate of the last rung."""
        if not self.candidates or (self.rungs and not self.rungs[-1].kept):
            return None
        return self.rungs[-1].kept[0] if self.rungs else self.candidates[0]

    def lines(self) -> list[str]:
        """Return the printed figures of the race."""
        out = [f"race: {len(self.candidates)} feasible candidates of the search "
               f"({', '.join(map(str, self.candidates)) or 'none'})"]
        for i, r in enumerate(self.rungs, 1):
            out += r.lines(i)
        out.append(f"race winner: candidate {self.winner}" if self.winner is not None else
                   "race: no candidate survived" + (f" rung {len(self.rungs)}"
                                                    if self.rungs else " (none feasible)"))
        return out

    def to_json(self) -> dict[str, Any]:
        """JSON-ready figures (the exported file's header records them)."""
        return {"candidates": list(self.candidates), "winner": self.winner,
                "rungs": [r.to_json() for r in self.rungs]}


def run_race(candidates: Mapping[int, GainSet], sizes: Sequence[int], search_seed: int,
             evaluate: RungEvaluate, keep: float = 0.5,
             progress: Callable[[str], None] | None = None) -> RaceResult:
    """Successive halving of ``candidates`` (history index -> gain set, best first).

    Parameters
    ----------
    candidates
        The entrants of the first rung, in the search's order (best first).
    sizes
        Cases of each rung (:func:`check_sizes`).
    search_seed
        The search's seed; rung ``r`` flies search seed :func:`rung_seed` ``(search_seed, r)``.
    evaluate
        Scores gain sets on ``n`` cases of a search seed (:data:`RungEvaluate`).
    keep
        Share of a rung's entrants that may go on (``ceil(keep k)``, at least one), of those
        feasible on its cases; the last rung's best feasible entrant wins.
    progress
        Called with each rung's printed lines as it ends.

    Returns
    -------
    RaceResult
        Every rung's figures and the winner, or no winner when a rung kept nobody.
    """
    order = list(candidates)
    rungs: list[Rung] = []
    for r, n in enumerate(sizes):
        if not order:
            break
        seed = rung_seed(search_seed, r)
        scores = list(evaluate([candidates[i] for i in order], n, seed))
        ranked = sorted(range(len(order)), key=lambda j: (scores[j].objective, j))
        entries = tuple(Entry(order[j], float(scores[j].objective),
                              float(scores[j].fuel_mean_kg), int(sum(scores[j].failures.values())),
                              int(sum(scores[j].allowed.values())), bool(scores[j].feasible))
                        for j in ranked)
        quota = max(1, math.ceil(keep * len(order)))
        kept = tuple(e.index for e in entries if e.feasible)[:quota]
        rungs.append(Rung(n, seed, entries, kept))
        if progress is not None:
            progress("\n".join(rungs[-1].lines(r + 1)))
        order = list(kept)
    return RaceResult(tuple(candidates), tuple(rungs))
