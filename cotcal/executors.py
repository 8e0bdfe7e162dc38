"""Executors: where design points run. One method, ``map_unordered(fn, items)``.

- :class:`cotcal.pipeline.LocalExecutor` (default): a thread pool on this machine; every thread
  waits for one LIGGGHTS child process. It also has ``map_points(run, measure, items)``, which
  :func:`cotcal.pipeline.run_points` prefers: runs are measured on one more thread while a core is
  idle (a finished run keeps ``run.json`` until its ``result.json`` is written).
- :class:`DaskExecutor`: a Dask distributed cluster (``--executor dask --scheduler ADDRESS``);
  every worker must see the campaign directory (shared file system) and have LIGGGHTS installed.
  Results and resume behave identically because a point's state lives in its run directory.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from typing import Any

from cotcal.errors import ConfigError
from cotcal.pipeline import LocalExecutor


class DaskExecutor:
    """Submit points to an existing Dask scheduler (or to a ``distributed.Client`` given)."""

    def __init__(self, scheduler: str | None = None, client: Any = None):
        try:
            from dask.distributed import Client
        except ImportError:
            raise ConfigError(
                "--executor dask needs dask.distributed: pip install 'cotcal[dask]'"
            ) from None
        if client is None:
            if not scheduler:
                raise ConfigError("--executor dask needs --scheduler ADDRESS (e.g. tcp://host:8786)")
            try:
                client = Client(scheduler, timeout="10s")
            except OSError as err:
                raise ConfigError(f"--scheduler {scheduler}: cannot connect ({err})") from None
        self.client = client
        self.workers = max(1, sum(client.nthreads().values()))

    def map_unordered(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> Iterator[Any]:
        from dask.distributed import as_completed

        futures = self.client.map(fn, list(items), pure=False)
        try:
            for future in as_completed(futures):
                yield future.result()
        except BaseException:
            self.client.cancel(futures)
            raise


def make_executor(kind: str, jobs: int, scheduler: str | None = None):
    if kind == "local":
        return LocalExecutor(jobs)
    if kind == "dask":
        return DaskExecutor(scheduler)
    raise ConfigError(f"--executor {kind!r}: expected 'local' or 'dask'")
