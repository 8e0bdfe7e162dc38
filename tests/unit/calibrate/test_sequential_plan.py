"""`cotcal plan CASE repose --strategy sequential`: the start, the exploration and N*."""

from __future__ import annotations

import json
import math

from typer.testing import CliRunner

from cotcal.calibrate.sequential_plan import stage_run_counts
from cotcal.cli import app
from cotcal.config import load_case
from tests.conftest import ROOT

CASE = ROOT / "cases" / "cotton.toml"


def test_the_plan_prices_the_verification_at_n_star():
    result = CliRunner().invoke(app, ["plan", str(CASE), "repose", "--strategy", "sequential",
                                      "--noise-sd", "14.5", "--max-runs", "2000", "--json"])
    assert result.exit_code == 0, result.output
    plan = json.loads(result.stdout)
    runs = {row["setup"]: row["runs"] for row in plan["setups"]}
    # 8 start points (2 × 4 searched factors) × 8 replicates; exploration up to a sixth of 2000
    assert runs["initial"] == 64 and runs["initial"] + runs["explore (at most)"] == 333
    # N* = smallest n with t·14.5/sqrt(n) <= 0.02·47.46: ~(1.96·14.5/0.949)² ≈ 897
    tol = 0.02 * 47.46
    assert plan["verification"]["runs_to_confirm_n_star"] == runs["verify (N*)"]
    assert abs(runs["verify (N*)"] - (1.96 * 14.5 / tol) ** 2) < 10
    assert plan["verification"]["fits_budget"] and plan["total_runs"] <= 2000
    assert "N* ≈" in plan["notes"][0]


def test_a_budget_below_the_noise_is_named_and_the_scatter_comes_from_the_campaign(tmp_path):
    (tmp_path / "summary.json").write_text(json.dumps({"evidence": {"noise_sd_deg": 14.4}}))
    counts, terms = stage_run_counts(load_case(CASE), max_runs=600, out=tmp_path)
    assert terms["noise_sd_deg"] == 14.4 and str(tmp_path) in terms["noise_sd_source"]
    assert counts["verify (N*)"] > 600 - counts["initial"] and terms["fits_budget"] is False
    # without any measured scatter, the verification is priced at what the budget leaves
    counts, terms = stage_run_counts(load_case(CASE), max_runs=600, out=tmp_path / "none")
    assert terms["runs_to_confirm_n_star"] is None and sum(counts.values()) == 600
    assert math.isnan(terms["noise_sd_deg"] or math.nan)


def test_the_sequential_plan_is_for_the_repose_test_only():
    result = CliRunner().invoke(app, ["plan", str(CASE), "drop", "--strategy", "sequential"])
    assert result.exit_code != 0 and "repose" in result.output
