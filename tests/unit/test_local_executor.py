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
                overlap[0] += measuring[0] > 0
            time.sleep(0.04)
            with lock:
                running[0] -= 1
        with lock:
            measuring[0] += 1
        time.sleep(0.03)  # the measurement, after the core is given back
        with lock:
            measuring[0] -= 1
        return item

    items = list(range(4 * workers))
    assert sorted(LocalExecutor(workers).map_unordered(point, items)) == items
    assert peak_running[0] == workers
    assert overlap[0] >= 1, "no run started while another point was being measured"


def test_outside_an_executor_no_gate_is_set():
    assert runner.PROCESS_GATE.get() is None
