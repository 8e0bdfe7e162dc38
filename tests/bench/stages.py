"""Where cotcal's per-run time goes: wall and CPU time per stage of ``execute_point`` on the worker
thread.

Each stage is timed by wrapping the function that does it for the duration of one batch, so the
rows add up to the point's whole time on its thread. ``liggghts`` is the wait for the process
(its own run time plus its exit); every other row is cotcal's overhead on that run.

CPU rows (``time.thread_time`` of the worker thread) are what a stage costs whatever else the
machine runs: on a shared machine a wall-clock row also holds the time the thread waited for a
core. Beside them, per run: the CPU of the whole cotcal process (every thread) and of its child
processes (the exec chain and LIGGGHTS itself), to set against a bare run's children.
"""

from __future__ import annotations

import contextlib
import cProfile
import pstats
import resource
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

SPAWN = "spawn (fork + exec chain)"
WAIT = "liggghts (wait for exit)"
JUDGE = "judge + log parse"
MEASURE = "measure (dumps, analysis, images)"
RUNNER_REST = "runner rest (files, MPI tmpdir, slots)"
INPUTS = "inputs (run dir, deck files)"
OVERHEAD = "cotcal overhead (all but liggghts)"


def _timed(store: dict, label, fn):
    """``fn`` that appends its (wall, thread CPU) seconds to ``store[label]`` on each call."""

    def wrapper(*args, **kwargs):
        start, cpu = time.perf_counter(), time.thread_time()
        try:
            return fn(*args, **kwargs)
        finally:
            key = label(*args) if callable(label) else label
            store[key].append((time.perf_counter() - start, time.thread_time() - cpu))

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


def _cpu(who: int) -> float:
    usage = resource.getrusage(who)
    return usage.ru_utime + usage.ru_stime


def per_run_stages(specs, exe: str, profile: cProfile.Profile | None = None) -> dict[str, dict[str, float]]:
    """Mean milliseconds per run and stage over one batch of ``specs``, one run at a time:
    ``{"wall": {stage: ms}, "cpu": {stage: ms}, "process_cpu": {...}}``.

    (:class:`~cotcal.pipeline.LocalExecutor` overlaps a run's measurement with the next run; here
    they are kept apart so that each stage's own cost shows.) ``process_cpu``: the cotcal
    process's CPU per run (all threads) and its children's (exec chain + LIGGGHTS). With
    ``profile``, the batch runs under it (a profile of the worker thread).
    """
    times: dict[str, list[tuple[float, float]]] = defaultdict(list)
    lock = threading.Lock()

    class TimedPopen(subprocess.Popen):
        def __init__(self, *args, **kwargs):
            start, cpu = time.perf_counter(), time.thread_time()
            super().__init__(*args, **kwargs)
            with lock:
                times[SPAWN].append((time.perf_counter() - start, time.thread_time() - cpu))

    vtest = get_test(specs[0].test)
    with contextlib.ExitStack() as stack, tempfile.TemporaryDirectory() as tmp:
        enter = stack.enter_context
        enter(_patched(runner.subprocess, "Popen", TimedPopen))
        enter(_patched(runner, "_wait_or_kill", _timed(times, WAIT, runner._wait_or_kill)))
        enter(_patched(runner, "judge_run", _timed(times, JUDGE, runner.judge_run)))
        enter(_patched(runner, "run_liggghts", _timed(times, "runner total", runner.run_liggghts)))
        enter(_patched(pipeline, "write_json_atomic", _timed(
            times, lambda path, *_: f"write {Path(path).name}", pipeline.write_json_atomic)))
        enter(_patched(vtest, "measure", _timed(times, MEASURE, vtest.measure)))
        enter(_patched(pipeline, "execute_point", _timed(times, "point total", pipeline.execute_point)))
        self_cpu, child_cpu = _cpu(resource.RUSAGE_SELF), _cpu(resource.RUSAGE_CHILDREN)
        if profile is not None:
            profile.enable()
        try:
            run_points(specs, Path(tmp), RunnerSettings(exe), executor=_InlineExecutor(), progress=False)
        finally:
            if profile is not None:
                profile.disable()
        self_cpu, child_cpu = _cpu(resource.RUSAGE_SELF) - self_cpu, _cpu(resource.RUSAGE_CHILDREN) - child_cpu
    n = len(specs)
    out = {}
    for which, index in (("wall", 0), ("cpu", 1)):
        mean_ms = {key: 1e3 * sum(v[index] for v in values) / n for key, values in times.items()}
        inside = (SPAWN, WAIT, JUDGE)
        mean_ms[RUNNER_REST] = mean_ms.pop("runner total") - sum(mean_ms.get(k, 0.0) for k in inside)
        accounted = (RUNNER_REST, *inside, MEASURE, "write params.json", "write run.json",
                     "write result.json")
        mean_ms[INPUTS] = mean_ms.pop("point total") - sum(mean_ms.get(k, 0.0) for k in accounted)
        mean_ms[OVERHEAD] = sum(v for k, v in mean_ms.items() if k != WAIT)
        out[which] = {k: round(v, 2) for k, v in mean_ms.items()}
    out["process_cpu"] = {"cotcal_process": round(1e3 * self_cpu / n, 2),
                          "children (exec chain + liggghts)": round(1e3 * child_cpu / n, 2)}
    return out


def handoff_gaps(specs, exe: str, jobs: int = 1) -> dict[str, float]:
    """Milliseconds from one LIGGGHTS exit to the next LIGGGHTS spawn in a batch through
    :class:`~cotcal.pipeline.LocalExecutor` (``jobs`` 1: the time a core has no LIGGGHTS, the
    critical path between runs), and of the ``Popen`` call itself; medians over the batch.

    The next run is prepared while the last one runs: what remains is its thread's wake-up and
    start. A thread that must wait for the GIL while the previous run is measured shows here."""
    from cotcal.pipeline import LocalExecutor

    events: list[tuple[str, float]] = []
    lock = threading.Lock()

    class MarkedPopen(subprocess.Popen):
        def __init__(self, *args, **kwargs):
            start = time.perf_counter()
            super().__init__(*args, **kwargs)
            with lock:
                events.append(("spawn", start))
                events.append(("popen", time.perf_counter() - start))

    def wait_marked(proc, timeout_s):
        try:
            return wait(proc, timeout_s)
        finally:
            with lock:
                events.append(("exit", time.perf_counter()))

    wait = runner._wait_or_kill
    with contextlib.ExitStack() as stack, tempfile.TemporaryDirectory() as tmp:
        stack.enter_context(_patched(runner.subprocess, "Popen", MarkedPopen))
        stack.enter_context(_patched(runner, "_wait_or_kill", wait_marked))
        run_points(specs, Path(tmp), RunnerSettings(exe), executor=LocalExecutor(jobs), progress=False)
    exits = sorted(t for kind, t in events if kind == "exit")
    spawns = sorted(t for kind, t in events if kind == "spawn")
    gaps = [min(s for s in spawns if s > e) - e for e in exits if any(s > e for s in spawns)]
    popen = [t for kind, t in events if kind == "popen"]
    return {"exit_to_next_spawn_ms": round(1e3 * statistics.median(gaps), 2) if gaps else None,
            "popen_ms": round(1e3 * statistics.median(popen), 2)}


def bare_children_cpu_ms(deck_dirs: list[Path], run_bare) -> float:
    """CPU per run of the bare runs' processes (xargs, sh, LIGGGHTS): ``run_bare()`` runs them."""
    start = _cpu(resource.RUSAGE_CHILDREN)
    run_bare()
    return round(1e3 * (_cpu(resource.RUSAGE_CHILDREN) - start) / len(deck_dirs), 2)


def median_of(rounds: list[dict]) -> dict:
    """Median over rounds of each (possibly nested) row."""
    first = rounds[0]
    if isinstance(first, dict):
        return {key: median_of([r[key] for r in rounds]) for key in first}
    return round(statistics.median(rounds), 2)


def top_functions(profile: cProfile.Profile, n_runs: int, limit: int = 12) -> dict[str, float]:
    """The functions with the most own CPU (ms per run) in a profile of the worker thread."""
    stats = pstats.Stats(profile).stats
    rows = sorted(((tt, f"{Path(f).name}:{line}({name})") for (f, line, name), (_, _, tt, _, _)
                   in stats.items()), reverse=True)[:limit]
    return {label: round(1e3 * tt / n_runs, 2) for tt, label in rows}


def main() -> None:
    """``python tests/bench/stages.py [ROUNDS]``: the per-run stage profile alone (drop, repose,
    repose without audit PNGs), its median over ROUNDS batches (default 3), and the functions
    with the most own CPU per run (a profile of the worker thread)."""
    import json
    import sys

    from cotcal.config import resolve_executable
    from tests.bench.specs import drop_specs, repose_specs

    rounds = int(sys.argv[1]) if len(sys.argv) > 1 else 3
    exe = resolve_executable()
    report = {}
    for label, batch in (("drop", drop_specs()), ("repose", repose_specs()),
                         ("repose_no_audit", repose_specs(audit=False))):
        per_run_stages(batch[:1], exe)  # warm: imports, page cache
        report[label] = median_of([per_run_stages(batch, exe) for _ in range(rounds)])
        profile = cProfile.Profile()
        per_run_stages(batch, exe, profile)
        report[label]["top_own_cpu"] = top_functions(profile, len(batch))
        report[label]["handoff"] = handoff_gaps(batch, exe)
        print(label, json.dumps(report[label], indent=1), flush=True)


if __name__ == "__main__":
    sys_path = str(Path(__file__).resolve().parents[2])
    import sys

    if sys_path not in sys.path:
        sys.path.insert(0, sys_path)
    main()
