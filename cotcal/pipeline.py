"""Run design points: write inputs → run LIGGGHTS → parse/measure → ``result.json``.

:func:`execute_point` is a module-level function of plain arguments, so any executor (threads here,
Dask workers elsewhere) can call it. :func:`run_points` drives a batch with progress reporting,
resumes finished points for free (they are read back, not re-run), and on Ctrl-C / SIGTERM stops
every LIGGGHTS child without writing results for the interrupted points.
"""

from __future__ import annotations

import os
import shutil
import signal
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from cotcal import runner
from cotcal.errors import CotcalError
from cotcal.progress import BatchProgress, campaign_log
from cotcal.workspace import (
    PARAMS_NAME,
    RESULT_NAME,
    RUN_RECORD_NAME,
    PointSpec,
    load_result,
    point_dir,
    read_json,
    write_json_atomic,
)

STOP = runner.STOP  # one flag: the runner checks it before it starts a process


class Interrupted(CotcalError):
    """The campaign was stopped by Ctrl-C or SIGTERM; finished points are kept."""

    exit_code = 130


@dataclass
class PendingMeasure:
    """A point whose LIGGGHTS run completed and whose measurement is still to come: the result
    so far (also on disk as ``run.json``, so that a campaign stopped before the measurement
    measures the run on resume instead of running it again) and the parsed log, if at hand."""

    spec: PointSpec
    run_dir: Path
    result: dict
    log: Any = None
    #: when the run was ready to be measured (time.monotonic)
    ready: float = field(default_factory=time.monotonic)


def execute_point(spec: PointSpec, out_dir: str, settings: runner.RunnerSettings,
                  retry_failed: bool = False) -> dict | None:
    """Run one point unless its result exists; returns the result dict (None if interrupted)."""
    ran = run_point(spec, out_dir, settings, retry_failed)
    return measure_point(ran) if isinstance(ran, PendingMeasure) else ran


def run_point(spec: PointSpec, out_dir: str, settings: runner.RunnerSettings,
              retry_failed: bool = False) -> dict | PendingMeasure | None:
    """The first half of :func:`execute_point`: the stored result, or None if interrupted, or a
    failed run's result, or the completed run waiting for :func:`measure_point`."""
    run_dir = point_dir(Path(out_dir), spec)
    previous = load_result(run_dir)
    if previous is not None and (previous.get("status") == "ok" or not retry_failed):
        previous["cached"] = True
        # same inputs, same run; the labels are this campaign's description of the point
        previous["labels"] = spec.labels
        return previous
    ran = _load_run_record(run_dir)
    if ran is not None:  # run, not measured when the campaign stopped: measure it now
        return PendingMeasure(spec, run_dir, {**ran, "labels": spec.labels})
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
    if not record.completed:
        result.update(status="failed", reason=record.reason, log_tail=record.log_tail)
        write_json_atomic(run_dir / RESULT_NAME, result)
        result["cached"] = False
        return result
    result["log_tail"] = record.log_tail  # kept for a failed measurement; not in an ok result
    write_json_atomic(run_dir / RUN_RECORD_NAME, result)
    return PendingMeasure(spec, run_dir, result, record.log)


def measure_point(pending: PendingMeasure) -> dict:
    """The second half of :func:`execute_point`: measure a completed run, write ``result.json``."""
    from cotcal.parsers.log import read_log
    from cotcal.vtests import get_test

    spec, run_dir, result = pending.spec, pending.run_dir, dict(pending.result)
    log_tail = result.pop("log_tail", "")
    log = pending.log
    if log is None:
        log_path = run_dir / runner.LOG_NAME
        log = read_log(log_path if log_path.exists() else run_dir / "stdout.txt")
    try:
        responses, warnings = get_test(spec.test).measure(
            run_dir, {**spec.measure_options, **spec.output_options}, log=log)
        result.update(status="ok", reason="", responses=responses)
        result["warnings"] = result["warnings"] + warnings
    except CotcalError as err:  # ParseError / MeasurementError: the run is unusable
        result.update(status="failed", reason=f"{type(err).__name__}: {err}",
                      log_tail=log_tail or "")
    write_json_atomic(run_dir / RESULT_NAME, result)
    result["cached"] = False
    return result


def _load_run_record(run_dir: Path) -> dict | None:
    path = run_dir / RUN_RECORD_NAME
    if not path.exists():
        return None
    try:
        return read_json(path)
    except (ValueError, OSError):
        return None  # unreadable: the run is redone


class Executor(Protocol):
    """Runs ``fn(item)`` for every item and yields results as they finish (any order)."""

    workers: int

    def map_unordered(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> Iterator[Any]: ...


#: A completed run waits at most this long for an idle core before it is measured anyway, s:
#: results of a long batch still come within seconds of their runs.
MEASURE_HORIZON_S = 10.0


def available_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


class LocalExecutor:
    """Thread pool: the work happens in LIGGGHTS child processes, threads only wait for them.

    ``workers`` LIGGGHTS processes run at once, on one thread more than that, so that a thread
    judging its finished run never holds up the next start. :meth:`map_points` measures finished
    runs (dumps, heap fits, audit images: 2-12 ms of CPU a run) on a thread of its own (each
    measurement counted on a core), and only while a core is idle: when the processes
    leave one free (fewer jobs than cores), or in the batch's tail, once every point has started,
    or after :data:`MEASURE_HORIZON_S`. With a LIGGGHTS on every core, a measurement would take
    its CPU from a run; in the tail, the cores bare LIGGGHTS would leave idle do it.
    """

    def __init__(self, workers: int, cores: int | None = None):
        self.workers = max(1, workers)
        self.cores = cores or available_cores()

    def map_points(self, run, measure, items, ranks: int = 1):
        """``run(item)`` → a result, None, or a :class:`PendingMeasure` that ``measure`` turns
        into a result (on the measuring thread, when a core is idle); yields every item's result
        or None, in the order they finish."""
        import queue

        items = list(items)
        gate = runner.ProcessGate(self.workers)
        done: queue.Queue = queue.Queue()
        to_measure: queue.Queue = queue.Queue()
        picked = [0]
        spare_core = self.cores - self.workers * max(1, ranks) >= 1

        def run_job(item):
            runner.PROCESS_GATE.set(gate)
            with gate._cond:
                picked[0] += 1
            gate.begin_point()
            try:
                out = run(item)
            except BaseException as err:  # noqa: BLE001 - handed to the caller's thread
                done.put((False, err))
                return
            finally:
                gate.end_point()
            (to_measure if isinstance(out, PendingMeasure) else done).put((True, out))

        def measure_loop():
            while True:
                ok, pending = to_measure.get()
                if pending is None:
                    return
                wait = pending.ready + MEASURE_HORIZON_S - time.monotonic()
                gate.begin_measure(self.cores, max(1, ranks), lambda: picked[0] == len(items),
                                   spare_core, max(0.0, wait))
                try:
                    if STOP.is_set():
                        done.put((True, None))  # measured on resume (its run.json is kept)
                        continue
                    done.put((True, measure(pending)))
                except BaseException as err:  # noqa: BLE001
                    done.put((False, err))
                finally:
                    gate.end_measure()

        pool = ThreadPoolExecutor(max_workers=self.workers + 1, thread_name_prefix="cotcal-run")
        # one measuring thread: a second, for the cores the last runs leave, contends for the
        # GIL (quiet A/B, 8 drop runs on 2 jobs, 33 pairs: 1.054 / 1.080 against 1.051 / 1.049)
        measurer = threading.Thread(target=measure_loop, name="cotcal-measure", daemon=True)
        measurer.start()
        try:
            for item in items:
                pool.submit(run_job, item)
            for _ in range(len(items)):
                while True:
                    try:
                        ok, value = done.get(timeout=0.2)
                        break
                    except queue.Empty:
                        continue
                if not ok:
                    raise value
                yield value
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)
            to_measure.put((True, None))
            raise
        pool.shutdown(wait=True)
        to_measure.put((True, None))
        measurer.join()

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

    def run_half(spec: PointSpec):
        out = run_point(spec, str(out_dir), settings, retry_failed)
        return out if isinstance(out, PendingMeasure) else (spec.point_id, out)

    def measure_half(pending: PendingMeasure):
        return pending.spec.point_id, measure_point(pending)

    if hasattr(executor, "map_points"):  # measures in idle time (LocalExecutor)
        outputs = executor.map_points(run_half, measure_half, list(unique.values()),
                                      ranks=settings.mpi_ranks)
    else:
        outputs = executor.map_unordered(job, list(unique.values()))

    with campaign_log(out_dir):  # the lines also go to out_dir/progress.log
        bar = BatchProgress(len(unique), description, enabled=progress, lines=progress_lines,
                            reused=_reused(unique.values(), out_dir, retry_failed))
        STOP.clear()
        restore = _install_sigterm()
        finished = False
        try:
            for output in outputs:
                if output is None:
                    continue
                point_id, result = output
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
