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


def test_a_40_run_budget_stops_as_noise_limited_and_resumes(tmp_path, liggghts_executable):
    out = tmp_path / "seq"
    argv = ["calibrate", "repose", CASE, "--strategy", "sequential", "--out", str(out),
            "--max-runs", "40", "--replicates", "4", "--jobs", "2", "--no-progress", "--json",
            "--set", "tests.repose.max_time=2.0"]
    first = CliRunner().invoke(app, argv)
    summary = json.loads(first.stdout)
    # the replicated start measures the real scatter (~10° for a 12-sphere heap): confirming a mean
    # within ±2 % of 47.46° needs hundreds of runs, so the campaign stops after its start and says so
    assert summary["status"] == "noise_limited" and first.exit_code == 1
    assert summary["evidence"]["noise_sd_deg"] > 3.0
    assert summary["evidence"]["runs_to_confirm_min"] > 40 and "at least" in summary["message"]
    assert summary["runs"]["total"] == summary["runs"]["by_stage"]["initial"] <= 40
    runs = pd.read_csv(out / "runs.csv")
    assert len(runs) == summary["runs"]["total"]
    assert {"restitution", "rolling_friction", "static_friction", "cohesion_energy_density",
            "repose_angle_deg", "status", "run_dir", "point"} <= set(runs.columns)
    assert runs.groupby("point").size().eq(4).all()  # 4 seeds per design point
    for f, (lo, hi) in summary["bounds"].items():  # never outside the physical box
        assert runs[f].between(lo, hi).all()
    assert (out / "sequential.png").exists()
    # rerun: every simulation is reused from the point store
    again = json.loads(CliRunner().invoke(app, argv).stdout)
    assert again["runs"]["reused"] == again["runs"]["total"] == summary["runs"]["total"]


def test_a_loose_tolerance_is_confirmed_by_its_interval(tmp_path, liggghts_executable):
    # ±25 % of 47.46° is within reach of ~a dozen runs at the measured scatter: the whole loop
    # (start, surrogate, sequential verification) on real LIGGGHTS, confirmed by the CI itself
    out = tmp_path / "repose-sequential"
    argv = ["calibrate", "repose", CASE, "--strategy", "sequential", "--out", str(out),
            "--max-runs", "160", "--replicates", "4", "--tolerance", "25", "--jobs", "2",
            "--no-progress", "--json", "--set", "tests.repose.max_time=2.0"]
    result = CliRunner().invoke(app, argv)
    summary = json.loads(result.stdout)
    assert summary["status"] == "verified" and result.exit_code == 0, summary.get("message")
    ver = summary["verification"]
    lo, hi = ver["ci_deg"]
    assert ver["outcome"] == "confirmed" and 47.46 * 0.75 <= lo <= hi <= 47.46 * 1.25
    assert set(summary["calibrated"]) == {f"residue-residue.{f}" for f in summary["bounds"]}
    # the paper strategy's output contract: material card and a report section
    card = json.loads((out / "material-card.json").read_text())
    assert card["strategy"] == "sequential" and card["status"] == "calibrated"
    rr = card["pairs"]["residue-residue"]
    assert rr["cohesion_energy_density"]["value"] == summary["solution"]["params"]["cohesion_energy_density"]
    assert set(card["credible_range_5_95"]) == set(summary["bounds"])
    report = CliRunner().invoke(app, ["report", str(tmp_path), "--case", CASE])
    assert report.exit_code == 0, report.output
    md = (tmp_path / "report.md").read_text()
    assert "## repose test (sequential strategy)" in md and "verification outcome | confirmed" in md
    assert "repose-sequential/sequential.png" in md
