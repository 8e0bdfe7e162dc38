"""The repose test and its calibration campaign with the real LIGGGHTS binary (small decks)."""

from __future__ import annotations

import json
import math
import time

import pandas as pd
import pytest
from typer.testing import CliRunner

from cotcal.cli import app
from cotcal.config import load_case
from cotcal.pipeline import LocalExecutor, run_points
from cotcal.runner import RunnerSettings
from cotcal.vtests import repose
from tests.conftest import ROOT

pytestmark = pytest.mark.liggghts

CASE = ROOT / "cases" / "cotton.toml"
FAVOURABLE = {"restitution": 0.15, "rolling_friction": 0.2, "static_friction": 1.16,
              "cohesion_energy_density": 900.0}
SMOKE_SET = ["--set", "tests.repose.screen_cohesion=[0.0, 900.0]",
             "--set", "tests.repose.ascent_steps=2",
             "--set", "tests.repose.center_points=1",
             "--set", "tests.repose.max_time=3.0",
             "--set", "tests.repose.verify_replicates=1"]
SMOKE = ["--replicates", "1", *SMOKE_SET]


def test_one_run_settles_with_every_particle_accounted_for(tmp_path, liggghts_executable):
    case = load_case(CASE)
    narrow = load_case(CASE, ["tests.repose.outlet_diameter=0.06"])
    specs = [repose.make_point(case, FAVOURABLE, phase="smoke", replicate=0),
             repose.make_point(narrow, {**FAVOURABLE, "cohesion_energy_density": 0.0},
                               phase="smoke-60mm", replicate=0)]
    batch = run_points(specs, tmp_path, RunnerSettings(liggghts_executable, timeout_s=120),
                       executor=LocalExecutor(2), progress=False)
    wide, paper = batch.results
    assert wide["status"] == "ok", wide.get("reason")
    resp = wide["responses"]
    expected = sum(c.count for c in repose.size_counts(case))
    assert resp["n_inserted"] == expected == 12
    # mass balance: plate + funnel = inserted, nothing lost
    assert resp["n_on_plate"] + resp["retained_in_funnel"] == expected
    assert resp["n_heap"] + resp["n_scattered"] == resp["n_on_plate"]
    assert resp["mass_g"] == pytest.approx(29.69, abs=0.05)
    assert math.isfinite(resp["repose_angle_deg"]) and 0 <= resp["repose_angle_deg"] < 90
    assert resp["retained_in_funnel"] == 0         # the 120 mm outlet lets everything through
    assert resp["settled"] == 1 and resp["settle_time_s"] < 10.0
    assert resp["max_overlap_ratio"] < 0.3
    run_dir = tmp_path / "runs" / wide["point_id"]
    assert (run_dir / "audit.png").stat().st_size > 10_000
    assert (run_dir / "final.dump").exists()
    # the paper's 60 mm outlet arches with rigid 26-50 mm spheres: detected and reported
    if paper["status"] == "ok":
        assert paper["responses"]["retained_in_funnel"] > 0
        assert any("stayed in the funnel" in w for w in paper["warnings"])
    else:
        assert "stayed in the funnel" in paper["reason"]


def test_smoke_campaign_runs_every_stage_and_resumes(tmp_path, liggghts_executable):
    out = tmp_path / "repose"
    start = time.monotonic()
    result = CliRunner().invoke(app, ["calibrate", "repose", str(CASE), "--out", str(out),
                                      "--jobs", "2", "--no-progress", "--json", *SMOKE])
    elapsed = time.monotonic() - start
    assert result.exit_code in (0, 1), result.output
    summary = json.loads(result.stdout)
    assert summary["status"] in ("ok", "not_verified", "target_unreachable")
    if summary["fit"]["status"] == "ok":  # a one-run verification: its miss must show as a miss
        hit = summary["verification"]["within_tolerance"]
        assert summary["status"] == ("ok" if hit else "not_verified")
    assert summary["runs"]["total"] == 4 + 3 + 25 + 1
    for stage in ("screen", "ascent", "bbd", "verify"):
        assert (out / stage / "runs.csv").exists() and (out / stage / "points.csv").exists()
        assert (out / stage / f"{stage}.png").exists()
        assert json.loads((out / stage / "summary.json").read_text())["stage"] == stage
    fit = json.loads((out / "fit" / "summary.json").read_text())
    assert fit["status"] in ("ok", "target_unreachable")
    assert (out / "fit" / "anova.csv").exists()
    runs = pd.read_csv(out / "bbd" / "runs.csv")
    assert len(runs) == 25 and runs["run_dir"].map(lambda d: (out / d / "result.json").exists()).all()
    card = json.loads((out / "material-card.json").read_text())
    assert card["status"] == {"ok": "calibrated", "not_verified": "calibrated_not_verified",
                              "target_unreachable": "best_reachable_not_calibrated"}[summary["status"]]
    assert "residue-residue" in card["pairs"] and "residue-steel" in card["pairs"]
    assert elapsed < 120, f"smoke campaign took {elapsed:.0f} s"
    # rerunning resumes from the point store: nothing is simulated again
    again = CliRunner().invoke(app, ["calibrate", "repose", str(CASE), "--out", str(out),
                                     "--no-progress", "--no-plots", "--json", *SMOKE])
    assert json.loads(again.stdout)["runs"]["run_now"] == 0
    # `cotcal run repose` is the same campaign (all stages) through the generic command (the
    # plots were checked above: not drawn a third time)
    run = CliRunner().invoke(app, ["run", "repose", str(CASE), "--out", str(out),
                                   "--no-progress", "--no-plots", "--json", *SMOKE_SET,
                                   "--set", "tests.repose.replicates=1"])
    assert json.loads(run.stdout)["runs"]["run_now"] == 0, run.output
    # ... and exits as `calibrate` does: by the campaign's status, not because screening runs past
    # the cohesion ceiling failed (they are meant to)
    assert run.exit_code == result.exit_code == (0 if summary["status"] == "ok" else 1)
