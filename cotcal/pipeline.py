"""Run design points: write inputs → run LIGGGHTS → parse/measure → ``result.json``.

:func:`execute_point` is a module-level function of plain arguments, so any executor (threads here,
Dask workers elsewhere) can call it. :func:`run_points` drives a batch with progress reporting,
resumes finished points for free (they are read back, not re-run), and on Ctrl-C / SIGTERM stops
every LIGGGHTS child without writing results for the interrupted points.
"""

from __future__ import annotations

import shutil
import signal
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from cotcal import runner
from cotcal.errors import CotcalError
from cotcal.progress import BatchProgress, campaign_log
from cotcal.workspace import (
    PARAMS_NAME,
    RESULT_NAME,
    PointSpec,
    load_result,
    point_dir,
    write_json_atomic,
)

STOP = runner.STOP  # one flag: the runner checks it before it starts a process


class Interrupted(CotcalError):
    """The campaign was stopped by Ctrl-C or SIGTERM; finished points are kept."""

    exit_code = 130


def execute_point(spec: PointSpec, out_dir: str, settings: runner.RunnerSettings,
                  retry_failed: bool = False) -> dict | None:
    """Run one point unless its result exists; returns the result dict (None if interrupted)."""
    from cotcal.vtests import get_test

    run_dir = point_dir(Path(out_dir), spec)
    previous = load_result(run_dir)
    if previous is not None and (previous.get("status") == "ok" or not retry_failed):
        previous["cached"] = True
        # same inputs, same run; the labels are this campaign's description of the point
        previous["labels"] = spec.labels
        return previous
    if STOP.is_set():
        return None
    if run_dir.exists():  # unfinished leftovers of an interrupted run: start clean
        shutil.rmtree(run_dir)
    run_dir.mkdir(parents=True)
    for name, text in spec.files.items():
        (run_dir / name).write_text(text)
    write_json_atomic(run_dir / PARAMS_NAME, {"test": spec.test, "point_id": spec.point_id,
                                              "labels": spec.labels,
                                              "measure_version": spec.measure_version,
                                              "measure_options": spec.measure_options})
    record = runner.run_liggghts(run_dir, settings)
    if STOP.is_set():
        return None  # interrupted mid-run: leave no result, the point is redone next time
    result: dict[str, Any] = {
        "point_id": spec.point_id,
        "test": spec.test,
        "measure_version": spec.measure_version,
        "labels": spec.labels,
        "wall_s": round(record.wall_s, 4),
        "returncode": record.returncode,
        "responses": {},
        "warnings": list(record.warnings[:10]),
    }
    if record.completed:
        try:
            responses, warnings = get_test(spec.test).measure(
                run_dir, {**spec.measure_options, **spec.output_options}, log=record.log)
            result.update(status="ok", reason="", responses=responses)
            result["warnings"] += warnings
        except CotcalError as err:  # ParseError / MeasurementError: the run is unusable
            result.update(status="failed", reason=f"{type(err).__name__}: {err}",
                          log_tail=record.log_tail)
    else:
        result.update(status="failed", reason=record.reason, log_tail=record.log_tail)
    write_json_atomic(run_dir / RESULT_NAME, result)
    result["cached"] = False
    return result


class Executor(Protocol):
    """Runs ``fn(item)`` for every item and yields results as they finish (any order)."""

    workers: int

    def map_unordered(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> Iterator[Any]: ...


class LocalExecutor:
    """Thread pool: the work happens in LIGGGHTS child processes, threads only wait for them.

    ``workers`` LIGGGHTS processes run at once, on one thread more than that: while a thread
    measures a finished run (dumps, heap fits, audit images: 10-35 ms a repose run), the spare
    thread has the next LIGGGHTS started, so the measurement does not hold up a core.
    """

    def __init__(self, workers: int):
        self.workers = max(1, workers)

    def map_unordered(self, fn, items):
        gate = runner.ProcessGate(self.workers)

        def gated(item):
            runner.PROCESS_GATE.set(gate)  # this thread's context: the runner waits on it
            return fn(item)

        pool = ThreadPoolExecutor(max_workers=self.workers + 1, thread_name_prefix="cotcal-run")
        try:
            pending = {pool.submit(gated, item) for item in items}
            while pending:
                done, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
                for future in done:
                    yield future.result()
        except BaseException:
            # Ctrl-C: don't wait here for running LIGGGHTS; the caller stops them.
            pool.shutdown(wait=False, cancel_futures=True)
            raise
        pool.shutdown(wait=True)


@dataclass
class BatchOutcome:
    results: list[dict]
    n_run: int
    n_cached: int
    n_failed: int
    wall_s: float


def _install_sigterm() -> Callable[[], None]:
    """Treat SIGTERM like Ctrl-C while a batch runs (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        return lambda: None

    def handler(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, handler)
    return lambda: signal.signal(signal.SIGTERM, previous)


def run_points(specs: list[PointSpec], out_dir: Path, settings: runner.RunnerSettings, *,
               executor: Executor | None = None, progress: bool = True,
               retry_failed: bool = False, description: str = "runs",
               progress_lines: bool = True) -> BatchOutcome:
    """Run a batch of points; results come back in the order of ``specs``.

    Progress (:mod:`cotcal.progress`): a rich bar when stderr is a terminal, otherwise a start
    line, throttled progress lines and a closing line; ``progress=False`` silences stderr. The
    lines also go to ``out_dir/progress.log``; ``progress_lines=False`` writes none (the caller
    reports a loop of small batches itself).
    """
    out_dir = Path(out_dir)
    executor = executor or LocalExecutor(1)
    unique: dict[str, PointSpec] = {}
    for spec in specs:
        unique.setdefault(spec.point_id, spec)
    by_id: dict[str, dict] = {}
    start = time.monotonic()

    def job(spec: PointSpec):
        return spec.point_id, execute_point(spec, str(out_dir), settings, retry_failed)

    with campaign_log(out_dir):  # the lines also go to out_dir/progress.log
        bar = BatchProgress(len(unique), description, enabled=progress, lines=progress_lines,
                            reused=_reused(unique.values(), out_dir, retry_failed))
        STOP.clear()
        restore = _install_sigterm()
        finished = False
        try:
            for point_id, result in executor.map_unordered(job, list(unique.values())):
                if result is None:
                    continue
                by_id[point_id] = result
                bar.update(result, running=min(executor.workers, len(unique) - len(by_id)))
            finished = True
        except KeyboardInterrupt:
            STOP.set()
            runner.terminate_all()
            raise Interrupted(
                f"interrupted: {len(by_id)} of {len(unique)} points finished and kept in "
                f"{out_dir}; run the same command again to continue"
            ) from None
        finally:
            bar.close(stopped=not finished)
            restore()
    ordered = [by_id[spec.point_id] for spec in specs if spec.point_id in by_id]
    n_cached = sum(1 for r in by_id.values() if r.get("cached"))
    n_failed = sum(1 for r in by_id.values() if r.get("status") != "ok")
    return BatchOutcome(ordered, len(by_id) - n_cached, n_cached, n_failed,
                        time.monotonic() - start)


def _reused(specs: Iterable[PointSpec], out_dir: Path, retry_failed: bool) -> int:
    """Points whose result is on disk already and will be read back, not run."""
    count = 0
    for spec in specs:
        run_dir = point_dir(out_dir, spec)
        if not retry_failed:
            count += (run_dir / RESULT_NAME).exists()
        else:
            previous = load_result(run_dir)
            count += previous is not None and previous.get("status") == "ok"
    return count
