"""`cotcal calibrate repose --strategy sequential` on real LIGGGHTS, with a tiny budget."""

from __future__ import annotations

import json

import pandas as pd
import pytest
from typer.testing import CliRunner

from cotcal.cli import app
from tests.conftest import ROOT

pytestmark = pytest.mark.liggghts

CASE = str(ROOT / "cases" / "cotton.toml")


def test_sequential_campaign_runs_resumes_and_reports(tmp_path, liggghts_executable):
    out = tmp_path / "seq"
    argv = ["calibrate", "repose", CASE, "--strategy", "sequential", "--out", str(out),
            "--max-runs", "8", "--jobs", "2", "--no-progress", "--json",
            "--set", "tests.repose.max_time=2.0"]
    first = CliRunner().invoke(app, argv)
    summary = json.loads(first.stdout)
    # 8 runs cannot confirm a mean within 2 % of 47.46° against a ~10° replicate scatter: the
    # campaign must end honestly (not "verified" by luck is possible, so accept both) and say why
    assert summary["status"] in {"verified", "noise_limited", "budget_exhausted", "target_unreachable"}
    assert first.exit_code == (0 if summary["status"] == "verified" else 1)
    assert summary["runs"]["total"] <= 8
    runs = pd.read_csv(out / "runs.csv")
    assert len(runs) == summary["runs"]["total"]
    assert {"restitution", "rolling_friction", "static_friction", "cohesion_energy_density",
            "repose_angle_deg", "status", "run_dir"} <= set(runs.columns)
    for f, (lo, hi) in summary["bounds"].items():  # never outside the physical box
        assert runs[f].between(lo, hi).all()
    assert summary["evidence"]["noise_sd_deg"] > 0
    if summary["status"] == "noise_limited":
        assert summary["replicates_needed_for_tolerance"] > 8 and "replicates" in summary["message"]
    assert (out / "sequential.png").exists()
    # rerun: every simulation is reused from the point store
    again = json.loads(CliRunner().invoke(app, argv).stdout)
    assert again["runs"]["reused"] == again["runs"]["total"] == summary["runs"]["total"]
