"""Interruptions never lose work: kill -9 / SIGTERM mid-campaign, rerun, every point once."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from cotcal.core_slots import SLOTS_DIR_ENV, SLOTS_ENV, core_slots
from tests.conftest import ROOT

pytestmark = pytest.mark.liggghts

SMALL = [
    "--set", "tests.drop.setups.0.restitution_sweep=[0.25, 0.27, 0.29, 0.31, 0.33]",
    "--set", "tests.drop.setups.1.restitution_sweep=[0.28, 0.30, 0.32, 0.34, 0.36]",
]


def _cotcal(out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "cotcal", "run", "drop", str(ROOT / "cases" / "cotton.toml"),
            "--out", str(out), "--jobs", "1", "--no-plots", "--no-progress", *SMALL, *extra]


def _results(out: Path) -> dict[str, float]:
    return {p.parent.name: p.stat().st_mtime_ns for p in (out / "runs").glob("*/result.json")}


def _wait_for_results(proc, out: Path, count: int, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while len(_results(out)) < count:
        assert proc.poll() is None, "campaign ended before it could be interrupted"
        assert time.monotonic() < deadline
        time.sleep(0.05)


def _liggghts_children(out: Path) -> list[int]:
    """PIDs of LIGGGHTS processes whose working directory is inside ``out``."""
    pids = []
    for proc_dir in Path("/proc").iterdir():
        if not proc_dir.name.isdigit():
            continue
        try:
            cwd = os.readlink(proc_dir / "cwd")
            comm = (proc_dir / "comm").read_text().strip()
        except OSError:
            continue
        if comm.startswith("liggghts") and cwd.startswith(str(out)):
            pids.append(int(proc_dir.name))
    return pids


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM], ids=["kill-9", "sigterm"])
def test_interrupted_campaign_resumes_without_rerunning(tmp_path, sig, liggghts_executable):
    out = tmp_path / "campaign"
    proc = subprocess.Popen(_cotcal(out), cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    _wait_for_results(proc, out, 3)
    proc.send_signal(sig)
    proc.wait(timeout=30)
    if sig == signal.SIGTERM:
        assert proc.returncode == 130, proc.stderr.read().decode()
        assert b"run the same command again" in proc.stderr.read()
    time.sleep(0.3)
    assert _liggghts_children(out) == [], "LIGGGHTS kept running after cotcal was stopped"
    before = _results(out)
    assert 3 <= len(before) < 12

    done = subprocess.run(_cotcal(out, "--json"), cwd=ROOT, capture_output=True, timeout=120)
    assert done.returncode == 0, done.stderr.decode()
    summary = json.loads(done.stdout)
    after = _results(out)
    # the finished points were reused, not re-run (result files untouched) ...
    assert all(after[pid] == mtime for pid, mtime in before.items())
    # ... and the campaign is complete: 10 sweep points + 2 verification runs, each run once
    assert len(after) == 12
    assert summary["runs"]["reused"] >= len(before)
    assert summary["runs"]["total"] == 12 and summary["runs"]["failed"] == 0
    for run_dir in (out / "runs").iterdir():
        log = (run_dir / "log.liggghts").read_text()
        assert log.count("Loop time of") == 1
    assert summary["status"] == "ok"


def test_second_cotcal_on_the_same_campaign_is_refused(tmp_path, liggghts_executable):
    out = tmp_path / "campaign"
    # the first campaign gets one core slot; holding it keeps that campaign running (waiting for
    # its next run, its lock held) for as long as the second needs to start: without it, the 12
    # runs could finish within the second's Python start-up and the second would rightly succeed
    env = {**os.environ, SLOTS_DIR_ENV: str(tmp_path / "slots"), SLOTS_ENV: "1"}
    first = subprocess.Popen(_cotcal(out), cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             env=env)
    try:
        _wait_for_results(first, out, 1)
        with core_slots(1, env):
            second = subprocess.run(_cotcal(out), cwd=ROOT, capture_output=True, timeout=60, env=env)
            assert first.poll() is None, "the first campaign ended while its core was held"
        assert second.returncode == 6
        assert b"is in use by cotcal (pid" in second.stderr and b"Traceback" not in second.stderr
    finally:
        first.wait(timeout=120)
    assert first.returncode == 0  # the first campaign was not disturbed
    assert len(_results(out)) == 12


def test_a_run_stopped_before_its_measurement_is_measured_on_resume_not_run_again(
        tmp_path, liggghts_executable):
    """A batch measures in the idle tail; a campaign stopped in between keeps each finished
    run's run.json, and the next one measures it from its files (no second LIGGGHTS)."""
    from cotcal.config import load_case
    from cotcal.pipeline import PendingMeasure, measure_point, run_point, run_points
    from cotcal.runner import RunnerSettings
    from cotcal.vtests import drop

    case = load_case(ROOT / "cases" / "cotton.toml")
    specs = [drop.make_point(case, case.tests.drop.setups[1], e, "check") for e in (0.28, 0.32)]
    pending = [run_point(s, str(tmp_path), RunnerSettings(liggghts_executable)) for s in specs]
    assert all(isinstance(p, PendingMeasure) for p in pending)
    assert all((p.run_dir / "run.json").exists() and not (p.run_dir / "result.json").exists()
               for p in pending)
    # no LIGGGHTS at that path: a point run again would fail
    batch = run_points(specs, tmp_path, RunnerSettings(str(tmp_path / "no-liggghts")),
                       progress=False)
    assert batch.n_failed == 0, [r.get("reason") for r in batch.results]
    direct = [measure_point(p) for p in pending]  # the same runs measured in this process
    for got, want in zip(batch.results, direct, strict=True):
        assert got["responses"] == want["responses"] and got["wall_s"] == want["wall_s"]
