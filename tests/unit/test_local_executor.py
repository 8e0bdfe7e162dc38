"""LocalExecutor: ``workers`` LIGGGHTS processes at once, a finished run's measurement overlapping
the next run (the runner waits on the gate the executor sets on each of its threads)."""

from __future__ import annotations

import threading
import time

import pytest

from cotcal import runner
from cotcal.pipeline import LocalExecutor


@pytest.mark.parametrize("workers", [1, 2])
def test_processes_are_bounded_and_measurements_overlap_the_next_run(workers):
    lock = threading.Lock()
    running, measuring = [0], [0]
    peak_running, overlap = [0], [0]

    def point(item):
        gate = runner.PROCESS_GATE.get()
        assert gate is not None
        with gate:  # what the runner holds while LIGGGHTS runs
            with lock:
                running[0] += 1
                peak_running[0] = max(peak_running[0], running[0])
            gate.started()  # the runner's call once its LIGGGHTS runs
            time.sleep(0.04)
            with lock:
                running[0] -= 1
        with lock:
            measuring[0] += 1
            overlap[0] += running[0] > 0
        time.sleep(0.03)  # the measurement, after the core is given back
        with lock:
            measuring[0] -= 1
        return item

    items = list(range(4 * workers))
    assert sorted(LocalExecutor(workers).map_unordered(point, items)) == items
    assert peak_running[0] == workers
    assert overlap[0] >= 1, "no run was running while another point was being measured"


def test_the_next_run_starts_before_the_previous_one_is_measured():
    """A measurement bound to Python holds the GIL: the thread that gives its place on waits
    until the next run has started, instead of making it wait through (part of) the measurement."""
    starts, ended, measured = {}, {}, {}

    def point(item):
        gate = runner.PROCESS_GATE.get()
        with gate:
            starts[item] = time.perf_counter()
            gate.started()  # what the runner calls once LIGGGHTS runs
            time.sleep(0.04)  # the run (longer than its measurement, as LIGGGHTS runs are)
            ended[item] = time.perf_counter()
        begin = time.perf_counter()
        spins = 0
        while time.perf_counter() < begin + 0.02:  # the measurement, never releasing the GIL
            spins += 1
        measured[item] = begin
        return item

    assert sorted(LocalExecutor(1).map_unordered(point, range(3))) == [0, 1, 2]
    for k in (0, 1):
        assert ended[k] <= starts[k + 1] <= measured[k], (
            f"run {k + 1} started {1e3 * (starts[k + 1] - measured[k]):.2f} ms after run {k}'s "
            "measurement began")


def test_outside_an_executor_no_gate_is_set():
    assert runner.PROCESS_GATE.get() is None


def _two_phase(workers: int, cores: int, n: int, run_s: float = 0.03, measure_s: float = 0.005):
    """map_points on ``n`` points whose run holds the gate for ``run_s``: the run starts, ends
    and measurement starts (with the processes running then), per point."""
    from cotcal.pipeline import PendingMeasure

    lock = threading.Lock()
    running = [0]
    starts, ends, measured = {}, {}, {}

    def run(item):
        gate = runner.PROCESS_GATE.get()
        with gate:
            with lock:
                running[0] += 1
                starts[item] = time.perf_counter()
            gate.started()
            time.sleep(run_s + 0.01 * (item % 3))  # uneven run lengths, as heaps settle
            with lock:
                running[0] -= 1
                ends[item] = time.perf_counter()
        return PendingMeasure(None, None, {"item": item})

    measuring = [0]

    def measure(pending):
        item = pending.result["item"]
        with lock:
            measuring[0] += 1
            measured[item] = (time.perf_counter(), running[0] + measuring[0], measuring[0])
        time.sleep(measure_s)
        with lock:
            measuring[0] -= 1
        return item

    out = sorted(LocalExecutor(workers, cores=cores).map_points(run, measure, range(n)))
    assert out == list(range(n))
    return starts, ends, measured


def test_with_a_liggghts_on_every_core_runs_are_measured_only_when_a_core_is_idle():
    starts, ends, measured = _two_phase(workers=2, cores=2, n=8)
    last_start = max(starts.values())
    for item, (when, busy, _) in measured.items():
        # in the batch's tail only, and never more processes and measurements than cores
        assert when >= last_start and busy <= 2, (item, when - last_start, busy)
    assert max(m for _, _, m in measured.values()) == 1  # one measurement at a time


def test_with_a_spare_core_a_run_is_measured_at_once():
    starts, ends, measured = _two_phase(workers=1, cores=2, n=4)
    for item in range(3):  # measured while the next run runs, not at the end
        assert measured[item][0] < ends[item + 1], item
