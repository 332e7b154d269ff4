"""Executors: where a study's points run. One interface, three engines.

* :class:`SerialExecutor`: in this process (``--jobs 1``, tiny studies, the benchmark's baseline);
* :class:`PoolExecutor`: a local process pool, the default (``--jobs N``, all cores);
* :class:`DaskExecutor`: a Dask distributed cluster (``--cluster tcp://HOST:PORT``), through
  ``distributed.Client``; its workers need whirl-rig installed.

A study is cut into :class:`Chunk` s of points. :meth:`Executor.run` yields ``(chunk, results)``
as chunks finish, in completion order, so that the caller can stream them (progress bar) and
keep what is done when interrupted. A worker that dies takes its chunks with it: the pool
re-runs them point by point in isolation (one at a time, so that a second death names its point
exactly) and gives a point up as :class:`Lost` after ``max_attempts`` runs that killed their
worker; Dask's scheduler re-runs tasks of dead workers itself (``allowed-failures``), and a chunk
it gives up on is re-run point by point the same way.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
from collections import Counter, deque
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Iterator

from ...base.errors import ConfigError, RigError

__all__ = ["Chunk", "Lost", "Executor", "SerialExecutor", "PoolExecutor", "DaskExecutor", "make_executor",
           "CONNECT_TIMEOUT_S"]

#: how long ``--cluster`` waits for the scheduler to answer [s] (the CLI promises an answer within 10 s)
CONNECT_TIMEOUT_S = 5.0


@dataclass(frozen=True)
class Chunk:
    """Some points of a study: what they share (the base rig, the options) and one item per point."""

    kind: str
    shared: tuple
    indices: tuple
    items: tuple

    def split(self) -> list["Chunk"]:
        return [Chunk(self.kind, self.shared, (i,), (item,)) for i, item in zip(self.indices, self.items)]


@dataclass(frozen=True)
class Lost:
    """The result of a point given up after its worker died on it ``attempts`` times."""

    attempts: int
    reason: str


class Executor:
    """Runs ``fn(chunk) -> list of results`` over chunks; yields ``(chunk, results or Lost)`` as they finish."""

    name = "executor"
    workers = 1

    def run(self, fn: Callable, chunks: Iterable[Chunk]) -> Iterator[tuple[Chunk, Any]]:
        raise NotImplementedError

    def describe(self) -> dict:
        return {"engine": self.name, "workers": self.workers}

    def close(self) -> None:
        """Stop the engine's workers (safe to call twice)."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class SerialExecutor(Executor):
    """Every chunk in this process, in order."""

    name = "serial"

    def run(self, fn, chunks):
        for chunk in chunks:
            yield chunk, fn(chunk)


def _ignore_sigint() -> None:
    """Pool workers leave Ctrl-C to the parent, which stops the study and keeps the points done."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class PoolExecutor(Executor):
    """A local process pool (forkserver: workers fork from a clean process with the engine imported, not
    from this one with its threads; spawn where there is no forkserver)."""

    name = "local-pool"

    def __init__(self, workers: int | None = None, max_attempts: int = 3):
        self.workers = max(1, int(workers or os.cpu_count() or 1))
        self.max_attempts = int(max_attempts)
        self.restarts = 0
        self._pool: ProcessPoolExecutor | None = None

    def _start(self) -> ProcessPoolExecutor:
        if "forkserver" not in mp.get_all_start_methods():     # e.g. Windows: a clean start by spawn
            return ProcessPoolExecutor(max_workers=self.workers, mp_context=mp.get_context("spawn"),
                                       initializer=_ignore_sigint)
        ctx = mp.get_context("forkserver")
        ctx.set_forkserver_preload(["whirlrig.rig.studies.points"])
        return ProcessPoolExecutor(max_workers=self.workers, mp_context=ctx, initializer=_ignore_sigint)

    def run(self, fn, chunks):
        queue, suspects = deque(chunks), deque()
        attempts: Counter = Counter()
        running: dict = {}
        self._pool = self._pool or self._start()
        while queue or suspects or running:
            if suspects:                      # isolation: one suspect at a time, nothing else
                if not running:
                    chunk = suspects.popleft()
                    running[self._pool.submit(fn, chunk)] = chunk
            else:
                while queue and len(running) < self.workers:
                    chunk = queue.popleft()
                    running[self._pool.submit(fn, chunk)] = chunk
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            for fut in done:
                try:
                    results = fut.result()
                except BrokenProcessPool:
                    broken = list(running.values())
                    running.clear()
                    self._restart()
                    for single in (s for chunk in broken for s in chunk.split()):
                        attempts[single.indices[0]] += 1
                        if attempts[single.indices[0]] >= self.max_attempts:
                            yield single, Lost(attempts[single.indices[0]], "its worker process died every time")
                        else:
                            suspects.append(single)
                    break
                yield running.pop(fut), results

    def _restart(self) -> None:
        self.restarts += 1
        self.close()
        self._pool = self._start()

    def close(self) -> None:
        pool, self._pool = self._pool, None
        if pool is None:
            return
        procs = list((getattr(pool, "_processes", None) or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for p in procs:                       # an interrupted study does not wait for running points
            if p.is_alive():
                p.terminate()


class DaskExecutor(Executor):
    """A Dask distributed cluster at ``address`` (``tcp://HOST:PORT``)."""

    name = "dask"

    def __init__(self, address: str, connect_timeout_s: float = CONNECT_TIMEOUT_S):
        try:
            from distributed import Client
        except ImportError as err:
            raise RigError("--cluster needs the 'distributed' package: pip install 'whirl-rig[cluster]'") from err
        self.address = str(address)
        try:
            self.client = Client(self.address, timeout=connect_timeout_s, set_as_default=False)
        except (OSError, TimeoutError) as err:
            raise ConfigError("--cluster", self.address, f"a Dask scheduler answering within {connect_timeout_s:g} s",
                              "no answer") from err
        except (ValueError, TypeError) as err:
            raise ConfigError("--cluster", self.address, "a scheduler address tcp://HOST:PORT", self.address) from err
        self.workers = max(1, sum(self.client.nthreads().values()))

    def describe(self) -> dict:
        return {"engine": self.name, "workers": self.workers, "address": self.address}

    def run(self, fn, chunks):
        from distributed import as_completed
        from distributed.scheduler import KilledWorker

        futures = {self.client.submit(fn, chunk, pure=False): chunk for chunk in chunks}
        pending = as_completed(list(futures), loop=self.client.loop)
        try:
            for fut in pending:
                chunk = futures.pop(fut)
                try:
                    results = fut.result()
                except KilledWorker as err:
                    if len(chunk.indices) == 1:
                        yield chunk, Lost(0, f"the cluster gave it up ({err})")
                        continue
                    for single in chunk.split():    # find the point that kills workers
                        f = self.client.submit(fn, single, pure=False)
                        futures[f] = single
                        pending.add(f)
                    continue
                yield chunk, results
        finally:
            if futures:
                self.client.cancel(list(futures))

    def close(self) -> None:
        client, self.client = getattr(self, "client", None), None
        if client is not None:
            client.close()


def make_executor(jobs: int | None = None, cluster: str | None = None, points: int | None = None) -> Executor:
    """The executor of ``--jobs``/``--cluster``: serial for one job or one point, else a local pool."""
    if cluster:
        return DaskExecutor(cluster)
    workers = max(1, int(jobs or os.cpu_count() or 1))
    if points is not None:
        workers = min(workers, max(1, int(points)))
    return SerialExecutor() if workers <= 1 else PoolExecutor(workers)
