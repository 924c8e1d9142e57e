"""Execution of campaign chunks on a ``concurrent.futures`` executor (local pool or Dask).

The loop is the same for both back ends: chunks of case ids are submitted, finished chunks are
handed to a callback in completion order. A chunk lost with its worker (``BrokenProcessPool``,
Dask's ``KilledWorker``...) is split into single cases that run one at a time once the fresh
chunks are done, so that a death is attributable; a case whose worker dies ``MAX_ATTEMPTS``
times is recorded as failed. A case that raises is a failed outcome, never a lost one.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import multiprocessing
import os
import time
from collections import deque
from collections.abc import Callable, Iterator
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from typing import TYPE_CHECKING

from marsbrake.tomlio import ConfigError

from .outcome import CaseOutcome

if TYPE_CHECKING:
    from .campaign import CampaignConfig, CaseFunction

MAX_ATTEMPTS = 3  # a single case whose worker dies this many times is recorded as failed
_BLAS_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
              "NUMEXPR_NUM_THREADS", "NUMBA_NUM_THREADS")


def run_chunk(case_fn: CaseFunction, config: CampaignConfig,
              case_ids: tuple[int, ...]) -> list[CaseOutcome]:
    """Fly the cases of one chunk (in a worker); a case that raises becomes a failed outcome."""
    out = []
    for cid in case_ids:
        t0 = time.perf_counter()
        try:
            outcome = case_fn(config, cid)
            if not isinstance(outcome, CaseOutcome) or outcome.case_id != cid:
                raise TypeError(f"case function returned {outcome!r:.80}, not the CaseOutcome "
                                f"of case {cid}")
        except Exception as exc:  # recorded, never dropped
            outcome = CaseOutcome.failed(cid, f"exception: {type(exc).__name__}: {exc}")
        out.append(dataclasses.replace(outcome, wall_time_s=time.perf_counter() - t0))
    return out


def _init_worker() -> None:
    """Pool initializer: one BLAS thread (also set in the spawn environment, before imports)."""
    for var in _BLAS_VARS:
        os.environ[var] = "1"


@contextmanager
def single_thread_env() -> Iterator[None]:
    """Set the BLAS thread variables while workers are spawned, so that they inherit them."""
    saved = {v: os.environ.get(v) for v in _BLAS_VARS}
    os.environ.update({v: "1" for v in _BLAS_VARS})
    try:
        yield
    finally:
        for var, value in saved.items():
            if value is None:
                os.environ.pop(var, None)
            else:
                os.environ[var] = value


class LocalBackend:
    """A spawn process pool, rebuilt when a worker dies."""

    def __init__(self, workers: int):
        self.capacity = workers
        self.executor = self._new()

    def _new(self) -> cf.Executor:
        return cf.ProcessPoolExecutor(self.capacity, multiprocessing.get_context("spawn"),
                                      initializer=_init_worker)

    def rebuild(self) -> None:
        """Replace a broken pool by a new one."""
        self.executor.shutdown(wait=False, cancel_futures=True)
        self.executor = self._new()

    def close(self) -> None:
        """Shut the pool down."""
        self.executor.shutdown(wait=True, cancel_futures=True)


class DaskBackend:
    """An existing Dask cluster through its concurrent.futures executor."""

    def __init__(self, address: str):
        import distributed  # a runtime dependency, imported only when a scheduler is given

        try:
            self.client = distributed.Client(address, timeout="10s")
        except OSError as exc:
            raise ConfigError("scheduler", f"cannot connect to {address} ({exc})") from None
        # pure=False: a resubmitted chunk must be a new task, not the failed one's key
        self.executor = self.client.get_executor(pure=False)
        self.capacity = max(1, sum(self.client.nthreads().values()))

    def rebuild(self) -> None:
        """Do nothing: the scheduler reschedules the tasks of dead workers itself."""

    def close(self) -> None:
        """Drop the executor and disconnect (the cluster keeps running)."""
        self.executor.shutdown(wait=False)
        self.client.close()


def default_workers() -> int:
    """Return the number of usable cores."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def run_chunks(backend: LocalBackend | DaskBackend, case_fn: CaseFunction,
                config: CampaignConfig, todo: list[int],
                on_done: Callable[[list[CaseOutcome]], None]) -> int:
    """Run every case id of ``todo``; return the number of chunks lost to dead workers."""
    size = config.chunk_size
    fresh = deque(tuple(todo[i:i + size]) for i in range(0, len(todo), size))
    suspects: deque[tuple[int, ...]] = deque()  # single cases of lost chunks, run alone
    attempts: dict[tuple[int, ...], int] = {}
    in_flight: dict[cf.Future, tuple[int, ...]] = {}
    failures = 0

    def lost(chunk: tuple[int, ...], exc: BaseException) -> None:
        nonlocal failures
        failures += 1
        for cid in chunk:
            key = (cid,)
            attempts[key] = attempts.get(key, 0) + 1
            if attempts[key] >= MAX_ATTEMPTS:
                on_done([CaseOutcome.failed(cid, f"exception: worker died {attempts[key]} "
                                                 f"times ({type(exc).__name__}: {exc})")])
            else:
                suspects.append(key)

    while fresh or suspects or in_flight:
        # fresh chunks fill the workers; a suspect runs only alone, so a death is attributable
        while fresh and len(in_flight) < 2 * backend.capacity:
            chunk = fresh.popleft()
            try:
                in_flight[backend.executor.submit(run_chunk, case_fn, config, chunk)] = chunk
            except BrokenProcessPool:
                fresh.appendleft(chunk)
                break
        if not fresh and not in_flight and suspects:
            chunk = suspects.popleft()
            in_flight[backend.executor.submit(run_chunk, case_fn, config, chunk)] = chunk
        if not in_flight:  # the pool broke before anything was in flight
            backend.rebuild()
            continue
        done, _ = cf.wait(in_flight, return_when=cf.FIRST_COMPLETED)
        broken = None
        for fut in done:
            chunk = in_flight.pop(fut)
            try:
                on_done(fut.result())
            except BrokenProcessPool as exc:
                broken = exc
                lost(chunk, exc)
            except Exception as exc:  # a dead Dask worker (KilledWorker), a lost connection...
                lost(chunk, exc)
        if broken is not None:
            # every chunk in the broken pool is lost with it
            for chunk in in_flight.values():
                lost(chunk, broken)
            in_flight.clear()
            backend.rebuild()
    return failures
