"""Independent runs in parallel: one small interface over a local process pool and a Dask cluster.

The experiments' ``--jobs`` and ``predinav sweep`` both hand a function and its arguments to an
:class:`Executor` and take the outcomes as they finish. A run gives the same result wherever it
runs (everything random is seeded), so the choice of executor never changes a figure.

- :class:`InlineExecutor`: in this process, one after the other;
- :class:`ProcessExecutor`: ``concurrent.futures`` worker processes on this machine;
- :class:`DaskExecutor`: a Dask ``LocalCluster`` of worker processes, or an existing cluster
  named by its scheduler's address (``pip install "predinav[sweep]"``). A worker process that
  dies has its runs moved to the others by the scheduler.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

from predinav.errors import DependencyMissing, PredinavError


@dataclass(frozen=True)
class Outcome:
    """The result of ``fn(items[index])``, or the exception it raised."""

    index: int
    value: Any = None
    error: BaseException | None = None

    def result(self) -> Any:
        if self.error is not None:
            raise self.error
        return self.value


class Executor:
    """Runs ``fn`` over items; subclasses say where. A context manager (``close`` on exit)."""

    workers: int = 1

    def as_completed(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[Outcome]:
        """``fn(item)`` for every item, yielded as each finishes (in any order). Leaving the loop
        early (an exception, Ctrl-C) cancels the runs not started."""
        raise NotImplementedError

    def map(self, fn: Callable[[Any], Any], items: Sequence[Any], on_done=None) -> list[Any]:
        """``[fn(item) for item in items]`` in the items' order; the first error is raised.
        ``on_done(index, value)`` is called as each run finishes."""
        out: dict[int, Any] = {}
        for outcome in self.as_completed(fn, items):
            out[outcome.index] = outcome.result()
            if on_done is not None:
                on_done(outcome.index, out[outcome.index])
        return [out[i] for i in range(len(items))]

    def close(self) -> None:
        """Release the workers."""

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class InlineExecutor(Executor):
    """Every run in this process, in order."""

    def as_completed(self, fn, items):
        for i, item in enumerate(items):
            try:
                value = fn(item)
            except Exception as exc:  # handed to the caller with its run
                yield Outcome(i, error=exc)
            else:
                yield Outcome(i, value)


class ProcessExecutor(Executor):
    """``workers`` processes of this machine (``concurrent.futures.ProcessPoolExecutor``)."""

    def __init__(self, workers: int):
        from concurrent.futures import ProcessPoolExecutor

        self.workers = int(workers)
        self._pool = ProcessPoolExecutor(max_workers=self.workers)

    def as_completed(self, fn, items):
        from concurrent.futures import as_completed

        futures = {self._pool.submit(fn, item): i for i, item in enumerate(items)}
        try:
            for fut in as_completed(futures):
                exc = fut.exception()
                yield Outcome(futures[fut], None if exc else fut.result(), exc)
        finally:
            for fut in futures:
                fut.cancel()

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


def _distributed():
    try:
        import distributed
    except ImportError as exc:
        raise DependencyMissing(
            'running on Dask needs dask.distributed: pip install "predinav[sweep]"'
        ) from exc
    return distributed


class DaskExecutor(Executor):
    """Runs on a Dask cluster: a new ``LocalCluster`` of ``workers`` single-threaded worker
    processes, or the existing cluster whose scheduler is at ``scheduler``
    (``tcp://HOST:8786``). ``retries``: how often Dask runs again a run that raised; a worker
    that dies while running is not counted (the scheduler moves the run elsewhere, up to
    Dask's ``distributed.scheduler.allowed-failures`` deaths)."""

    def __init__(
        self,
        workers: int | None = None,
        scheduler: str | None = None,
        retries: int = 0,
        client: Any = None,
    ):
        distributed = _distributed()
        self.retries = int(retries)
        self._cluster = None
        self._own_client = client is None
        if client is not None:
            self.client = client
        elif scheduler is not None:
            try:
                self.client = distributed.Client(scheduler, timeout="20s")
            except (OSError, TimeoutError, ValueError) as exc:
                raise PredinavError(
                    f"cannot reach the Dask scheduler at {scheduler}: {exc}"
                ) from None
        else:
            import logging

            self._cluster = distributed.LocalCluster(
                n_workers=int(workers or 1),
                threads_per_worker=1,
                processes=True,
                dashboard_address=":0",  # a free port: never the fixed 8787 another cluster holds
                silence_logs=logging.ERROR,
            )
            self.client = distributed.Client(self._cluster)

    @property
    def workers(self) -> int:  # type: ignore[override]
        return len(self.client.scheduler_info(n_workers=-1)["workers"])

    def as_completed(self, fn, items):
        distributed = _distributed()
        if not items:
            return
        futures = self.client.map(fn, list(items), retries=self.retries, pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        try:
            for fut in distributed.as_completed(futures):
                i = index[fut.key]
                try:
                    value = fut.result()
                except Exception as exc:  # the run's error, or the worker died too often
                    yield Outcome(i, error=exc)
                else:
                    yield Outcome(i, value)
                fut.release()
        finally:
            self.client.cancel(futures)

    def close(self) -> None:
        if self._own_client:
            self.client.close()
        if self._cluster is not None:
            self._cluster.close()
