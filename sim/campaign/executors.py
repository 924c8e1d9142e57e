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

The local workers are spawned processes that do not run the caller's main module: a script
without an ``if __name__ == "__main__":`` guard, or one read from standard input, would be run
again (or fail to be found) in every worker, and the pool would hang or every case fail. Only
when the case function (or an argument of its ``functools.partial``) is defined in ``__main__``
do the workers import it, in their initializer; a script that then starts a campaign again (no
guard) is refused there. Before the first chunk every worker is probed: a worker that cannot
start, or cannot load the case function, raises :class:`WorkerError` in the caller with the
worker's own error, never a landing failure and never a hang.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import io
import itertools
import multiprocessing
import multiprocessing.context
import multiprocessing.process
import multiprocessing.spawn
import os
import pickle
import sys
import threading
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
START_TIMEOUT_S = 300.0
"""[s] bound on the start of a pool's workers (spawn, imports, loading the case function)."""
_BLAS_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
              "NUMEXPR_NUM_THREADS", "NUMBA_NUM_THREADS")


def run_chunk(case_fn: CaseFunction, config: CampaignConfig,
              case_ids: tuple[int, ...]) -> list[CaseOutcome]:
    """Fly the cases of one chunk (in a worker); a case that raises becomes a failed outcome."""
    _raise_start_error()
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


class WorkerError(RuntimeError):
    """A campaign worker could not start or load the case function (the worker's error)."""


class _MainRerun(RuntimeError):
    """A worker importing the caller's main module was asked to start a campaign."""


_MAIN_KEYS = ("init_main_from_name", "init_main_from_path")
_launching = threading.local()  # set while this thread starts one of our workers
_start_error: str | None = None  # in a worker: why its initializer failed
_importing_main = ""  # in a worker: the caller's main module its initializer is running


def _init_worker(main: tuple[str, str] | None = None) -> None:
    """Pool initializer: one BLAS thread; import the main module when the case function needs it.

    An error is kept and raised by every task of the worker (:func:`_raise_start_error`), so
    that the caller gets it as the result of a task, not as a worker that died without a word.
    """
    global _start_error, _importing_main
    for var in _BLAS_VARS:
        os.environ[var] = "1"
    if main is None or sys.modules["__main__"].__name__ == "__mp_main__":
        return
    me = multiprocessing.process.current_process()
    _importing_main, me._inheriting = main[1], True  # as during spawn's own bootstrap
    try:
        multiprocessing.spawn.prepare(dict([main]))
    except _MainRerun as exc:
        _start_error = str(exc)
    except (Exception, SystemExit) as exc:  # noqa: BLE001 - reported by every task
        _start_error = (f"importing the main module {main[1]} (the case function is defined "
                        f"there) raised {type(exc).__name__}: {' '.join(str(exc).split())}")
    finally:
        _importing_main = ""
        del me._inheriting


def _raise_start_error() -> None:
    """Raise :class:`WorkerError` in a worker whose initializer failed."""
    if _start_error is not None:
        raise WorkerError(f"a campaign worker could not start: {_start_error}")


def _worker_ready(case_blob: bytes) -> int:
    """Probe task: check the worker's start and load the case function; return its pid."""
    _raise_start_error()
    try:
        pickle.loads(case_blob)
    except Exception as exc:  # noqa: BLE001 - any failure to load is the worker's setup
        raise WorkerError(f"a campaign worker could not load the case function: "
                          f"{type(exc).__name__}: {' '.join(str(exc).split())}") from None
    return os.getpid()


def _preparation_data(name: str) -> dict:
    """``multiprocessing.spawn.get_preparation_data`` without the main module for our workers."""
    data = _stdlib_preparation_data(name)
    if getattr(_launching, "active", False):
        for key in _MAIN_KEYS:
            data.pop(key, None)
    return data


# installed once per process (a reload does not wrap the wrapper); others get the same data
_stdlib_preparation_data = getattr(multiprocessing.spawn.get_preparation_data, "__wrapped__",
                                   multiprocessing.spawn.get_preparation_data)
_preparation_data.__wrapped__ = _stdlib_preparation_data
multiprocessing.spawn.get_preparation_data = _preparation_data


class _WorkerProcess(multiprocessing.context.SpawnProcess):
    """A spawned process whose start does not run the parent's ``__main__``."""

    @staticmethod
    def _Popen(process_obj):  # noqa: N802 - multiprocessing's hook
        _launching.active = True
        try:
            return multiprocessing.context.SpawnProcess._Popen(process_obj)
        finally:
            _launching.active = False


class _WorkerContext(multiprocessing.context.SpawnContext):
    """The spawn context with :class:`_WorkerProcess`."""

    Process = _WorkerProcess


class _MainFinder(pickle.Pickler):
    """A pickler that notes whether anything it pickles is defined in ``__main__``."""

    found = ""

    def reducer_override(self, obj):  # noqa: D102 - pickle's hook
        try:
            if getattr(obj, "__module__", None) == "__main__" and not self.found:
                self.found = getattr(obj, "__qualname__", type(obj).__qualname__)
        except Exception:  # noqa: BLE001, S110 - an odd __getattr__ is not ours to judge
            pass
        return NotImplemented


def main_module_for(case_fn: CaseFunction) -> tuple[str, str] | None:
    """Return how the workers import the main module for ``case_fn``, or None (not needed).

    Raises
    ------
    ConfigError
        The case function needs ``__main__`` (it, or something it holds, is defined there)
        and the main module is no file the workers can import (standard input, ``-c``, an
        interactive session or a notebook).
    """
    finder = _MainFinder(io.BytesIO())
    finder.dump(case_fn)
    if not finder.found:
        return None
    main = sys.modules["__main__"]
    name = getattr(getattr(main, "__spec__", None), "name", None)
    if name is not None:
        return ("init_main_from_name", name)
    path = getattr(main, "__file__", None)
    if path is not None:
        orig = multiprocessing.process.ORIGINAL_DIR
        path = os.path.normpath(os.path.join(orig, path) if orig is not None else path)
        if os.path.isfile(path):
            return ("init_main_from_path", path)
    raise ConfigError("case_fn", f"{finder.found} is defined in the main module, which worker "
                      "processes cannot import (standard input, -c or an interactive session): "
                      "define it in a module file and import it from there")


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
    """A spawn process pool, rebuilt when a worker dies; its workers skip ``__main__``.

    Raises
    ------
    RuntimeError
        Made in a worker that is importing the caller's main module (a script without an
        ``if __name__ == "__main__":`` guard): the worker reports it as its start-up error.
    """

    def __init__(self, workers: int):
        if _importing_main:
            raise _MainRerun(
                f"the workers import the main module {_importing_main}, since the case "
                "function is defined there, and it starts a campaign again: put the script's "
                "statements under 'if __name__ == \"__main__\":'")
        self.capacity = workers
        self._main: tuple[str, str] | None = None
        self._case_blob: bytes | None = None  # the case function the workers were probed with
        self.executor = self._new()

    def _new(self) -> cf.Executor:
        return cf.ProcessPoolExecutor(self.capacity, _WorkerContext(),
                                      initializer=_init_worker, initargs=(self._main,))

    def start(self, case_fn: CaseFunction) -> None:
        """Make the workers ready to fly ``case_fn``: import ``__main__`` if it needs it, probe.

        Raises
        ------
        WorkerError
            A worker could not start or load the case function (the worker's error).
        ConfigError
            The case function lives in a main module the workers cannot import.
        """
        main = main_module_for(case_fn)
        if main is not None and main != self._main:
            self._main, self._case_blob = main, None
            self.executor.shutdown(wait=False, cancel_futures=True)
            self.executor = self._new()
        blob = pickle.dumps(case_fn)
        if blob != self._case_blob:
            self._probe(blob)

    def _probe(self, blob: bytes) -> None:
        """Run one probe per worker; raise :class:`WorkerError` at the first that fails."""
        self._case_blob = None
        try:
            futures = [self.executor.submit(_worker_ready, blob) for _ in range(self.capacity)]
            done, pending = cf.wait(futures, START_TIMEOUT_S, cf.FIRST_EXCEPTION)
            for fut in done:
                fut.result()
        except BrokenProcessPool:
            problem = ("a campaign worker exited while starting (its own error, if any, is on "
                       "standard error)")
        except WorkerError as exc:
            problem = str(exc)
        except Exception as exc:  # noqa: BLE001 - whatever stops a probe stops the campaign
            problem = f"a campaign worker could not start: {type(exc).__name__}: {exc}"
        else:
            if not pending:
                self._case_blob = blob
                return
            problem = f"the campaign workers did not start within {START_TIMEOUT_S:g} s"
        self._abandon()
        raise WorkerError(" ".join(problem.split()))

    def _abandon(self) -> None:
        """Stop a pool whose workers failed to start, without waiting for the others' start."""
        # the pool's own processes (a private attribute since Python 3.2; none if it changes)
        processes = list((getattr(self.executor, "_processes", None) or {}).values())
        self.executor.shutdown(wait=False, cancel_futures=True)
        for proc in processes:
            proc.terminate()
        for proc in processes:
            proc.join(5)
        self.executor = self._new()  # not started: closing it costs nothing

    def rebuild(self) -> None:
        """Replace a broken pool by a new one (probed again, so a start failure is raised)."""
        self.executor.shutdown(wait=False, cancel_futures=True)
        self.executor = self._new()
        if self._case_blob is not None:
            self._probe(self._case_blob)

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

    def start(self, case_fn: CaseFunction) -> None:
        """Do nothing: Dask workers import what a task needs and report their own errors."""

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
    WorkerError
        A local worker could not start or load ``case_fn``, or a task raised outside the case
        function (its error, in one line).
    """
    backend.start(case_fn)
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
            if not isinstance(backend, DaskBackend):
                raise  # a local pool that cannot start workers is no lost cluster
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
            except WorkerError:
                raise  # the worker's setup, not a case: the caller gets its error
            except Exception as exc:  # a dead Dask worker (KilledWorker), a lost connection...
                if isinstance(backend, LocalBackend):  # run_chunk catches what a case raises
                    raise WorkerError(f"a campaign worker failed outside the case function: "
                                      f"{type(exc).__name__}: {' '.join(str(exc).split())}"
                                      ) from exc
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
