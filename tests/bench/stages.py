"""Where cotcal's per-run time goes: wall time per stage of ``execute_point`` on the worker threads.

Each stage is timed by wrapping the function that does it for the duration of one batch, so the
rows add up to the point's whole time on its thread. ``liggghts`` is the wait for the process
(its own run time plus its exit); every other row is cotcal's overhead on that run.
"""

from __future__ import annotations

import contextlib
import statistics
import subprocess
import tempfile
import threading
import time
from collections import defaultdict
from pathlib import Path

from cotcal import pipeline, runner
from cotcal.pipeline import run_points
from cotcal.runner import RunnerSettings
from cotcal.vtests import get_test


def _timed(store: dict, label, fn):
    def wrapper(*args, **kwargs):
        start = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            key = label(*args) if callable(label) else label
            store[key].append(time.perf_counter() - start)

    return wrapper


@contextlib.contextmanager
def _patched(target, name: str, value):
    original = getattr(target, name)
    setattr(target, name, value)
    try:
        yield
    finally:
        setattr(target, name, original)


class _InlineExecutor:
    """One run after another on this thread: no overlap, so the stages add up to the run."""

    workers = 1

    def map_unordered(self, fn, items):
        for item in items:
            yield fn(item)


def per_run_stages(specs, exe: str) -> dict[str, float]:
    """Mean milliseconds per run and stage over one batch of ``specs``, one run at a time.

    (:class:`~cotcal.pipeline.LocalExecutor` overlaps a run's measurement with the next run; here
    they are kept apart so that each stage's own cost shows.)"""
    times: dict[str, list[float]] = defaultdict(list)
    lock = threading.Lock()

    class TimedPopen(subprocess.Popen):
        def __init__(self, *args, **kwargs):
            start = time.perf_counter()
            super().__init__(*args, **kwargs)
            with lock:
                times["spawn (fork + exec chain)"].append(time.perf_counter() - start)

    vtest = get_test(specs[0].test)
    with contextlib.ExitStack() as stack, tempfile.TemporaryDirectory() as tmp:
        enter = stack.enter_context
        enter(_patched(runner.subprocess, "Popen", TimedPopen))
        enter(_patched(runner, "_wait_or_kill", _timed(times, "liggghts (wait for exit)", runner._wait_or_kill)))
        enter(_patched(runner, "judge_run", _timed(times, "judge + log parse", runner.judge_run)))
        enter(_patched(runner, "run_liggghts", _timed(times, "runner total", runner.run_liggghts)))
        enter(_patched(pipeline, "write_json_atomic", _timed(
            times, lambda path, *_: f"write {Path(path).name}", pipeline.write_json_atomic)))
        enter(_patched(vtest, "measure", _timed(times, "measure (dumps, analysis, images)", vtest.measure)))
        enter(_patched(pipeline, "execute_point", _timed(times, "point total", pipeline.execute_point)))
        run_points(specs, Path(tmp), RunnerSettings(exe), executor=_InlineExecutor(), progress=False)
    n = len(specs)
    mean_ms = {key: 1e3 * sum(values) / n for key, values in times.items()}
    inside = ("spawn (fork + exec chain)", "liggghts (wait for exit)", "judge + log parse")
    mean_ms["runner rest (files, MPI tmpdir, slots)"] = (
        mean_ms.pop("runner total") - sum(mean_ms.get(k, 0.0) for k in inside))
    accounted = ("runner rest (files, MPI tmpdir, slots)", *inside,
                 "measure (dumps, analysis, images)", "write params.json", "write result.json")
    mean_ms["inputs (run dir, deck files)"] = (
        mean_ms.pop("point total") - sum(mean_ms.get(k, 0.0) for k in accounted))
    mean_ms["cotcal overhead (all but liggghts)"] = sum(
        v for k, v in mean_ms.items() if not k.startswith("liggghts"))
    return {k: round(v, 2) for k, v in mean_ms.items()}


def median_of(rounds: list[dict[str, float]]) -> dict[str, float]:
    return {key: round(statistics.median(r[key] for r in rounds), 2) for key in rounds[0]}
