"""Execution of campaign chunks on a ``concurrent.futures`` executor (local pool or Dask).

The loop is the same for both back ends: chunks of case ids are submitted, finished chunks are
handed to a callback in completion order. A chunk lost with its worker (``BrokenProcessPool``,
Dask's ``KilledWorker``...) is split into single cases that run one at a time once the fresh
chunks are done, so that a death is attributable; a case whose worker dies ``MAX_ATTEMPTS``
times is recorded as failed. A case that raises is a failed outcome, never a lost one.

The case ids come as an iterator and are cut into chunks as the workers need them: the to-do
list of a campaign is never built in memory.

A Dask cluster can disappear: its scheduler dies (the client can no longer reach it), or every
worker dies (the scheduler waits for workers forever). A watchdog polls the client; when the
scheduler is unreachable, or no worker is connected, for ``cluster_timeout_s`` (a documented,
user-set bound, :data:`CLUSTER_TIMEOUT_S` by default) :class:`ClusterLost` is raised. The cases
finished so far are already in the run directory, which resumes (locally or on a cluster) to the
same digest. Losing one worker is survived: its tasks are rescheduled.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import itertools
import multiprocessing
import os
import time
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from typing import TYPE_CHECKING

from marsbrake.tomlio import ConfigError

from ..outcome import CaseOutcome

if TYPE_CHECKING:
    from .config import CampaignConfig

CaseFunction = Callable[["CampaignConfig", int], CaseOutcome]
CLUSTER_TIMEOUT_S = 60.0
"""[s] default bound on how long a campaign waits for a lost scheduler or for any worker."""
POLL_S = 0.5
"""[s] watchdog period."""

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


class ClusterLost(RuntimeError):
    """The Dask scheduler or every worker was lost for longer than the cluster timeout."""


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

    def check(self) -> None:
        """Do nothing: a local pool cannot be lost (a broken one is rebuilt)."""

    def close(self) -> None:
        """Shut the pool down."""
        self.executor.shutdown(wait=True, cancel_futures=True)


class DaskBackend:
    """An existing Dask cluster through its concurrent.futures executor."""

    def __init__(self, address: str, cluster_timeout_s: float = CLUSTER_TIMEOUT_S):
        import distributed  # a runtime dependency, imported only when a scheduler is given

        self.address, self.timeout_s = address, float(cluster_timeout_s)
        try:
            self.client = distributed.Client(address, timeout=f"{min(self.timeout_s, 10.0)}s")
        except (OSError, TimeoutError, ValueError, TypeError) as exc:
            raise ConfigError("scheduler", f"cannot connect to {address} "
                              f"({' '.join(str(exc).split()) or type(exc).__name__})") from None
        # pure=False: a resubmitted chunk must be a new task, not the failed one's key
        self.executor = self.client.get_executor(pure=False)
        self.capacity = max(1, sum(self.client.nthreads().values()))
        self._unhealthy_since: float | None = None
        self._asker = cf.ThreadPoolExecutor(1, thread_name_prefix="marsbrake-watchdog")
        self._probe: cf.Future | None = None

    def rebuild(self) -> None:
        """Do nothing: the scheduler reschedules the tasks of dead workers itself."""

    def _healthy(self) -> str:
        """Return ``""`` when the scheduler answers and has a worker, else what is wrong.

        The question is asked from a helper thread and waited for at most ``4 * POLL_S``, so
        that a dead scheduler cannot block the watchdog itself.
        """
        if self.client.status not in ("running", "newly-created"):
            return f"the scheduler {self.address} is unreachable (client {self.client.status})"
        if self._probe is None or self._probe.done():  # one question at a time
            self._probe = self._asker.submit(self.client.run_on_scheduler, _n_workers)
        try:
            workers = self._probe.result(timeout=4 * POLL_S)
        except cf.TimeoutError:
            return f"the scheduler {self.address} does not answer"
        except Exception as exc:  # noqa: BLE001 - any failure to answer is a lost scheduler
            return f"the scheduler {self.address} does not answer ({type(exc).__name__})"
        return "" if workers else f"no worker is connected to {self.address}"

    def unhealthy(self) -> bool:
        """Return True when the scheduler is unreachable or has no worker right now."""
        return bool(self._healthy())

    def check(self) -> None:
        """Raise :class:`ClusterLost` once the cluster was unhealthy for the timeout."""
        problem = self._healthy()
        now = time.monotonic()
        if not problem:
            self._unhealthy_since = None
            return
        if self._unhealthy_since is None:
            self._unhealthy_since = now
        if now - self._unhealthy_since >= self.timeout_s:
            raise ClusterLost(f"{problem} for {self.timeout_s:g} s (--cluster-timeout)")

    def close(self) -> None:
        """Drop the executor and disconnect (the cluster keeps running), without waiting."""
        try:
            self.executor.shutdown(wait=False)
        except Exception:  # noqa: BLE001 - a lost cluster: nothing left to shut down
            pass
        try:
            self.client.close(timeout=2)
        except Exception:  # noqa: BLE001
            pass
        self._asker.shutdown(wait=False, cancel_futures=True)


def _n_workers(dask_scheduler=None) -> list[str]:
    """Run on the scheduler: the addresses of its connected workers."""
    return list(dask_scheduler.workers)


def default_workers() -> int:
    """Return the number of usable cores."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def _chunks(ids: Iterable[int], size: int) -> Iterator[tuple[int, ...]]:
    it = iter(ids)
    while chunk := tuple(itertools.islice(it, size)):
        yield chunk


def run_chunks(backend: LocalBackend | DaskBackend, case_fn: CaseFunction,
               config: CampaignConfig, todo: Iterable[int],
               on_done: Callable[[list[CaseOutcome]], None]) -> int:
    """Run every case id of ``todo``; return the number of chunks lost to dead workers.

    Raises
    ------
    ClusterLost
        A Dask cluster lost its scheduler or every worker for longer than its timeout.
    """
    source = _chunks(todo, config.chunk_size)
    fresh: deque[tuple[int, ...]] = deque()
    exhausted = False

    def more() -> bool:
        """Pull one chunk from the source into ``fresh``; False when none is left."""
        nonlocal exhausted
        if not fresh and not exhausted:
            nxt = next(source, None)
            if nxt is None:
                exhausted = True
            else:
                fresh.append(nxt)
        return bool(fresh)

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

    def submit(chunk: tuple[int, ...]) -> bool:
        """Submit a chunk; False (the chunk put back) when the executor refused it."""
        try:
            in_flight[backend.executor.submit(run_chunk, case_fn, config, chunk)] = chunk
            return True
        except BrokenProcessPool:
            fresh.appendleft(chunk)
            return False
        except Exception:  # noqa: BLE001 - a Dask client that lost its scheduler
            fresh.appendleft(chunk)
            backend.check()
            time.sleep(POLL_S)
            return False

    while more() or suspects or in_flight:
        # fresh chunks fill the workers; a suspect runs only alone, so a death is attributable
        while more() and len(in_flight) < 2 * backend.capacity:
            if not submit(fresh.popleft()):
                break
        if not more() and not in_flight and suspects:
            chunk = suspects.popleft()
            if not submit(chunk):
                suspects.appendleft(fresh.popleft())
        if not in_flight:  # the pool broke before anything was in flight
            backend.rebuild()
            continue
        done, _ = cf.wait(in_flight, timeout=POLL_S, return_when=cf.FIRST_COMPLETED)
        if not done:
            backend.check()  # a lost cluster ends the campaign within its timeout
            continue
        broken = None
        for fut in done:
            chunk = in_flight.pop(fut)
            try:
                on_done(fut.result())
            except BrokenProcessPool as exc:
                broken = exc
                lost(chunk, exc)
            except Exception as exc:  # a dead Dask worker (KilledWorker), a lost connection...
                if isinstance(backend, DaskBackend) and backend.unhealthy():
                    fresh.appendleft(chunk)  # the cluster's fault, not the case's: no attempt
                    backend.check()
                else:
                    lost(chunk, exc)
        if broken is not None:
            # every chunk in the broken pool is lost with it
            for chunk in in_flight.values():
                lost(chunk, broken)
            in_flight.clear()
            backend.rebuild()
    return failures
