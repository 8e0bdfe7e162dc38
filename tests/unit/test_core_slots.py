"""Core slots: LIGGGHTS processes of several cotcal processes (or test workers) share the cores."""

from __future__ import annotations

import subprocess
import sys
import threading
import time

from cotcal.core_slots import SLOTS_DIR_ENV, SLOTS_ENV, core_slots


def _peak_concurrency(environ, requests: list[int], hold_s: float = 0.15) -> int:
    inside, peak, lock = [0], [0], threading.Lock()
    start = threading.Barrier(len(requests))

    def work(cores: int) -> None:
        start.wait()
        with core_slots(cores, environ):
            with lock:
                inside[0] += cores
                peak[0] = max(peak[0], inside[0])
            time.sleep(hold_s)
            with lock:
                inside[0] -= cores

    threads = [threading.Thread(target=work, args=(c,)) for c in requests]
    for t in threads:
        t.start()
    for t in threads:
        t.join(10)
    assert not any(t.is_alive() for t in threads), "a slot was never released"
    return peak[0]


def test_at_most_the_slot_count_run_at_once(tmp_path):
    environ = {SLOTS_DIR_ENV: str(tmp_path), SLOTS_ENV: "2"}
    assert _peak_concurrency(environ, [1, 1, 1, 1, 1]) == 2


def test_a_two_core_run_waits_for_both_slots_and_nothing_deadlocks(tmp_path):
    environ = {SLOTS_DIR_ENV: str(tmp_path), SLOTS_ENV: "2"}
    assert _peak_concurrency(environ, [2, 1, 2, 1, 1, 2]) == 2


def test_a_request_above_the_slot_count_takes_all_of_them(tmp_path):
    environ = {SLOTS_DIR_ENV: str(tmp_path), SLOTS_ENV: "1"}
    with core_slots(4, environ):
        pass


def test_without_the_variable_nothing_is_limited():
    assert _peak_concurrency({}, [1, 1, 1, 1], hold_s=0.2) == 4


def test_a_killed_holder_frees_its_slot(tmp_path):
    environ = {SLOTS_DIR_ENV: str(tmp_path), SLOTS_ENV: "1"}
    holder = subprocess.Popen(
        [sys.executable, "-c",
         "import sys, time; from cotcal.core_slots import core_slots\n"
         f"with core_slots(1, {environ!r}):\n    print('held', flush=True); time.sleep(60)"],
        stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        got = threading.Event()

        def take() -> None:
            with core_slots(1, environ):
                got.set()

        waiter = threading.Thread(target=take, daemon=True)
        waiter.start()
        assert not got.wait(0.3), "the slot was taken twice"
        holder.kill()
        assert got.wait(5), "a killed holder kept its slot"
    finally:
        holder.kill()
        holder.wait()
