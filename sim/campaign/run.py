"""Monte Carlo campaigns: config, per-case seeds, and a runner over processes or a Dask cluster.

Reproducibility: one ``SeedSequence(seed)`` per campaign; case ``i`` uses its child
``SeedSequence(seed, spawn_key=(i,))`` (what ``SeedSequence(seed).spawn(n)[i]`` gives), so a
case's result depends on neither the chunking, the number of workers, nor the back end.

Execution: chunks of case ids go to a ``concurrent.futures`` executor, either a local
``ProcessPoolExecutor`` (spawn, BLAS threads 1) or ``distributed.Client(addr).get_executor()``;
the loop is the same. A chunk whose worker dies is run again, split into single cases run one
at a time, so that a case that kills its worker every time is found and recorded as failed.
A case that raises is recorded as failed with cause ``"exception: ..."``. Nothing is dropped.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib
import os
import pickle
import sys
import time
from collections.abc import Callable
from contextlib import ExitStack
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from marsbrake.tomlio import ConfigError, from_dict

from .campaign_exec import (
    DaskBackend,
    LocalBackend,
    default_workers,
    run_chunk,
    run_chunks,
    single_thread_env,
)
from .campaign_store import FORMAT, RunStore, read_cases, read_summary, versions
from .dispersions import Dispersions, load_dispersions
from .faults import parse_faults
from .outcome import CaseOutcome, TouchdownLimits
from .statistics import CampaignStatistics, summarize

CaseFunction = Callable[["CampaignConfig", int], CaseOutcome]
DEFAULT_CASE_FUNCTION = "marsbrake.sim.case:fly_case"
SELFTEST_CASE_FUNCTION = "marsbrake.sim.campaign_selftest:selftest_case"


@dataclass(frozen=True)
class CampaignConfig:
    """Everything that decides a campaign's results (paths absolute or as given)."""

    n: int
    seed: int
    faults: tuple[str, ...] = ()
    gains_path: str | None = None
    dispersions_path: str | None = None
    vehicle_path: str | None = None
    case_function: str = DEFAULT_CASE_FUNCTION
    chunk_size: int = 16
    limits: TouchdownLimits = field(default_factory=TouchdownLimits)

    def __post_init__(self) -> None:
        if self.n <= 0:
            raise ConfigError("n", f"must be > 0, got {self.n}")
        if self.seed < 0:
            raise ConfigError("seed", f"must be >= 0, got {self.seed}")
        if self.chunk_size <= 0:
            raise ConfigError("chunk_size", f"must be > 0, got {self.chunk_size}")
        object.__setattr__(self, "faults", parse_faults(",".join(self.faults)))

    def dispersions(self) -> Dispersions:
        """Return the campaign's dispersions (loaded once per process)."""
        return _cached_dispersions(self.dispersions_path)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (``from_dict`` inverts it)."""
        data = dataclasses.asdict(self)
        data["faults"] = list(self.faults)
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> CampaignConfig:
        """Rebuild a config stored by :meth:`to_dict`."""
        data = dict(data)
        data["faults"] = tuple(data.get("faults", ()))
        data["limits"] = from_dict(TouchdownLimits, data.get("limits", {}), prefix="limits.")
        return cls(**data)


@lru_cache(maxsize=8)
def _cached_dispersions(path: str | None) -> Dispersions:
    return load_dispersions(path)


def _file_sha256(path: str | None) -> str | None:
    if path is None:
        return None
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except FileNotFoundError:
        raise ConfigError(str(path), "file not found") from None


def config_hash(config: CampaignConfig) -> str:
    """SHA-256 of what decides the results: the config (not the chunk size) and file contents.

    Raises
    ------
    ConfigError
        When the dispersion file is invalid or a file is missing.
    """
    data = config.to_dict()
    data.pop("chunk_size")
    data["dispersions_sha256"] = load_dispersions(config.dispersions_path).config_hash
    data["gains_sha256"] = _file_sha256(config.gains_path)
    data["vehicle_sha256"] = _file_sha256(config.vehicle_path)
    text = repr(sorted(data.items()))
    return hashlib.sha256(text.encode()).hexdigest()


def case_seed(seed: int, case_id: int) -> np.random.SeedSequence:
    """Seed sequence of one case: the ``case_id``-th child of ``SeedSequence(seed)``."""
    return np.random.SeedSequence(seed, spawn_key=(case_id,))


@dataclass(frozen=True)
class CaseGenerators:
    """Independent generators of one case, so that enabling faults changes no dispersion."""

    dispersions: np.random.Generator
    faults: np.random.Generator
    noise: np.random.Generator


def case_generators(seed: int, case_id: int) -> CaseGenerators:
    """Return the dispersion, fault and sensor-noise generators of a case."""
    d, f, n = case_seed(seed, case_id).spawn(3)
    return CaseGenerators(np.random.default_rng(d), np.random.default_rng(f),
                          np.random.default_rng(n))


def resolve_case_function(spec: str) -> CaseFunction:
    """Import ``"module:function"``; an ImportError or AttributeError propagates."""
    module, _, name = spec.partition(":")
    return getattr(importlib.import_module(module), name)

@dataclass(frozen=True)
class CampaignResult:
    """A finished campaign."""

    config: CampaignConfig
    config_hash: str
    outcomes: tuple[CaseOutcome, ...]
    statistics: CampaignStatistics
    wall_time_s: float
    n_run: int
    n_resumed: int
    n_worker_failures: int
    run_dir: Path | None = None

    def to_json(self) -> dict[str, Any]:
        """Return the JSON report (statistics, timing, seed, config hash, versions)."""
        data = self.statistics.to_dict()
        data.update(wall_time_s=self.wall_time_s,
                    cases_per_s=self.statistics.n_cases / self.wall_time_s
                    if self.wall_time_s > 0 else None,
                    n_run=self.n_run, n_resumed=self.n_resumed,
                    n_worker_failures=self.n_worker_failures, seed=self.config.seed,
                    config_hash=self.config_hash, config=self.config.to_dict(),
                    versions=versions(), run_dir=str(self.run_dir) if self.run_dir else None)
        return data

def _recorded(config: CampaignConfig, chash: str, run_dir: Path | None,
              resume: bool) -> tuple[dict[int, CaseOutcome], float]:
    """Check the run directory; return the recorded outcomes and wall time (resume only)."""
    if resume and run_dir is None:
        raise ConfigError("resume", "needs a run directory")
    if run_dir is None:
        return {}, 0.0
    if not resume:
        if (run_dir / "summary.json").exists():
            raise ConfigError(str(run_dir), "already holds a campaign; resume it or choose "
                              "another directory")
        return {}, 0.0
    summary = read_summary(run_dir)
    if summary["config_hash"] != chash:
        raise ConfigError(str(run_dir), "config or its files changed since the run started "
                          "(config hash differs); cannot resume")
    done = {c: o for c, o in read_cases(run_dir, repair=True).items() if c < config.n}
    return done, float(summary.get("wall_time_s", 0.0))


def run_campaign(config: CampaignConfig, case_fn: CaseFunction, workers: int | None = None,
                 scheduler: str | None = None, run_dir: str | os.PathLike | None = None,
                 resume: bool = False, progress: bool = True) -> CampaignResult:
    """Run (or finish) a campaign.

    Parameters
    ----------
    config
        The campaign; with ``resume`` it must hash to the stored one.
    case_fn
        Picklable ``case_fn(config, case_id) -> CaseOutcome`` (a module-level function or a
        ``functools.partial`` of one); it derives its randomness from
        :func:`case_generators` ``(config.seed, case_id)``.
    workers
        Local worker processes (default: the usable cores); ignored with ``scheduler``.
    scheduler
        Address ``tcp://HOST:PORT`` of a running Dask scheduler.
    run_dir
        Directory streaming ``cases.csv`` / ``summary.json``; None keeps everything in memory.
    resume
        Keep the cases recorded in ``run_dir`` and run only the missing ones.
    progress
        Show a tqdm bar on stderr (only when it is a terminal).

    Returns
    -------
    CampaignResult
        All ``config.n`` outcomes sorted by case id, and their statistics.

    Raises
    ------
    ConfigError
        Bad dispersions or faults, an unreachable scheduler, or a run directory that does not
        match (resume of another campaign, or a new campaign over an existing one).
    """
    chash = config_hash(config)
    run_dir = Path(run_dir) if run_dir is not None else None
    done, wall_before = _recorded(config, chash, run_dir, resume)
    todo = [cid for cid in range(config.n) if cid not in done]
    n_resumed, failures, store = len(done), 0, None
    if scheduler is None:
        pickle.dumps(case_fn)  # fail here, clearly, rather than in every worker
    t0 = time.perf_counter()
    with ExitStack() as stack:
        backend = None
        if todo:  # connect first: nothing is written for a campaign that cannot start
            stack.enter_context(single_thread_env())
            backend = (DaskBackend(scheduler) if scheduler is not None
                       else LocalBackend(min(workers or default_workers(), len(todo))))
            stack.callback(backend.close)
        if run_dir is not None:
            store = RunStore(run_dir)
            store.start({"format": FORMAT, "versions": versions(), "config": config.to_dict(),
                         "config_hash": chash, "seed": config.seed, "n_cases": config.n,
                         "n_done": len(done), "complete": False, "wall_time_s": wall_before})
        bar = stack.enter_context(tqdm(total=config.n, initial=len(done), unit="case",
                                       file=sys.stderr, dynamic_ncols=True,
                                       disable=not (progress and sys.stderr.isatty())))

        def on_done(outcomes: list[CaseOutcome]) -> None:
            for o in outcomes:
                done[o.case_id] = o
            if store is not None:
                store.append(outcomes)
                store.write_summary(n_done=len(done),
                                    wall_time_s=wall_before + time.perf_counter() - t0)
            bar.update(len(outcomes))

        if backend is not None:
            failures = run_chunks(backend, case_fn, config, todo, on_done)
    outcomes = tuple(done[c] for c in sorted(done))
    stats = summarize(outcomes)
    wall = wall_before + time.perf_counter() - t0
    if store is not None:
        store.finish(list(outcomes))
        store.write_summary(n_done=len(outcomes), complete=True, wall_time_s=wall,
                            statistics=stats.to_dict())
    return CampaignResult(config, chash, outcomes, stats, wall, len(todo), n_resumed, failures,
                          run_dir)


@dataclass(frozen=True)
class CaseReplay:
    """What ``marsbrake simulate --replay RUN_DIR CASE_ID`` needs to fly one case again."""

    config: CampaignConfig
    case_id: int
    recorded: CaseOutcome | None

    def fly(self, case_fn: CaseFunction | None = None) -> CaseOutcome:
        """Fly the case again (with the campaign's own case function by default)."""
        fn = case_fn or resolve_case_function(self.config.case_function)
        return fn(self.config, self.case_id)


def load_config(run_dir: str | os.PathLike) -> CampaignConfig:
    """Return the config stored in a run directory."""
    return CampaignConfig.from_dict(read_summary(run_dir)["config"])


def load_case(run_dir: str | os.PathLike, case_id: int) -> CaseReplay:
    """Return the config, the case id and the recorded outcome of one case of a run.

    Raises
    ------
    ConfigError
        When ``run_dir`` is no campaign or ``case_id`` is outside it.
    """
    config = load_config(run_dir)
    if not 0 <= case_id < config.n:
        raise ConfigError("case_id", f"must be within [0, {config.n - 1}], got {case_id}")
    recorded = read_cases(run_dir).get(case_id)
    return CaseReplay(config, case_id, recorded)


__all__ = [
    "CampaignConfig", "CampaignResult", "CaseGenerators", "CaseReplay", "case_generators",
    "case_seed", "config_hash", "load_case", "load_config", "resolve_case_function",
    "run_campaign", "run_chunk",
]
