"""`cotcal run drop` end to end on a reduced sweep: the output contract of every campaign."""

from __future__ import annotations

import json

import pandas as pd
import pytest
from typer.testing import CliRunner

from cotcal.cli import app
from tests.conftest import ROOT

pytestmark = pytest.mark.liggghts

CASE = str(ROOT / "cases" / "cotton.toml")
SMALL = ["--set", "tests.drop.setups.0.restitution_sweep=[0.27, 0.30, 0.33, 0.36]",
         "--set", "tests.drop.setups.1.restitution_sweep=[0.30, 0.33, 0.36]"]


def test_run_drop_output_contract(tmp_path, liggghts_executable):
    out = tmp_path / "drop"
    result = CliRunner().invoke(app, ["run", "drop", CASE, "--out", str(out), "--jobs", "2",
                                      "--no-progress", "--json", *SMALL])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    frame = pd.read_csv(out / "results.csv")
    for column in ("setup", "phase", "restitution", "replicate", "seed", "rebound_height_mm",
                   "status", "wall_s", "run_dir"):
        assert column in frame.columns
    assert len(frame) == 4 + 3 + 2 and set(frame.status) == {"ok"}
    assert all((out / rd / "result.json").exists() for rd in frame.run_dir)
    for name in ("residue-stalk", "residue-steel"):
        entry = summary["setups"][name]
        assert entry["fit"]["r2"] > 0.99
        # h rises with e; the calibrated e reproduces the measured rebound in LIGGGHTS
        assert entry["fit"]["coefficients"]["restitution^2"] > 0
        assert entry["verification"]["rel_error_pct"] < 2.0
        # soft residue: h below e²H (notes: −7 … −32 %), reported in the summary
        assert entry["reference"]["deviation_pct_max"] < 0
        assert (out / summary["plots"][name]).stat().st_size > 10_000
    assert set(summary["calibrated"]) == {"residue-stalk.restitution", "residue-steel.restitution"}
    # the second invocation reuses everything
    again = CliRunner().invoke(app, ["run", "drop", CASE, "--out", str(out), "--no-progress",
                                     "--json", *SMALL])
    assert json.loads(again.stdout)["runs"]["run_now"] == 0


def test_bad_case_is_exit_2_without_traceback(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text((ROOT / "cases" / "cotton.toml").read_text().replace("density = 85.43", "density = -1"))
    result = CliRunner().invoke(app, ["run", "drop", str(bad), "--out", str(tmp_path / "o")])
    assert result.exit_code == 2
    assert "materials.residue.density" in result.output and "Traceback" not in result.output
    assert not (tmp_path / "o").exists()  # nothing written


def test_plan_shows_cost(liggghts_executable):
    result = CliRunner().invoke(app, ["plan", CASE, "drop", "--json"])
    assert result.exit_code == 0, result.output
    plan = json.loads(result.stdout)
    assert plan["total_runs"] == 22
    row = plan["setups"][0]
    assert row["rayleigh_time_s"] == pytest.approx(7.762e-3, rel=1e-3)  # notes: R = 15 mm
    assert row["timestep_s"] == pytest.approx(0.005 * 7.762e-3, rel=1e-3)


def test_doctor(liggghts_executable):
    result = CliRunner().invoke(app, ["doctor", "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert report["ok"] and "3.8" in report["version"]


def test_doctor_missing_binary(tmp_path):
    result = CliRunner().invoke(app, ["doctor", "--liggghts", str(tmp_path / "none")])
    assert result.exit_code == 3 and "not found" in result.output


def test_failed_point_is_recorded_and_campaign_goes_on(tmp_path, fake_liggghts, monkeypatch):
    monkeypatch.setenv("FAKE_LIGGGHTS_MODE", "error")
    out = tmp_path / "drop"
    result = CliRunner().invoke(app, ["run", "drop", CASE, "--out", str(out), "--liggghts",
                                      fake_liggghts, "--no-progress", "--json", *SMALL])
    assert result.exit_code == 1
    summary = json.loads(result.stdout)
    assert summary["runs"]["failed"] == 7 and summary["status"] == "incomplete"
    frame = pd.read_csv(out / "results.csv")
    assert set(frame.status) == {"failed"}
    assert frame.reason.str.contains("Unknown command").all()
    assert "--drop-failed" in summary["setups"]["residue-steel"]["error"]
