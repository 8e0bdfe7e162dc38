"""The coverage harness (``cotcal coverage``): its statistics, and a small tier of real sequential
calibrations on the synthetic surfaces (the fast tier's full 200 twins run in ``make bench``).

The surfaces stand in for LIGGGHTS only in this harness: they test the strategy's statistics.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from cotcal.calibrate.coverage import (
    BOX,
    SMOKE,
    Surface,
    SyntheticEvaluator,
    binomial_interval,
    coverage_table,
    rank_in_family,
    run_coverage,
)
from cotcal.calibrate.evaluator import FACTORS


def test_clopper_pearson_matches_the_beta_quantiles():
    from scipy.stats import beta

    lo, hi = binomial_interval(180, 200)
    assert lo == pytest.approx(beta.ppf(0.025, 180, 21)) and hi == pytest.approx(beta.ppf(0.975, 181, 20))
    assert binomial_interval(8, 8)[1] == 1.0 and binomial_interval(0, 8)[0] == 0.0


def test_the_rank_of_a_truth_is_its_share_of_the_family_below_it():
    grid = list(np.linspace(0.0, 1.0, 21))  # a uniform family on 0 … 1
    assert rank_in_family(grid, 0.25) == pytest.approx(0.25)
    assert rank_in_family(grid, -1.0) == 0.0 and rank_in_family(grid, 2.0) == 1.0
    assert rank_in_family([0.3] * 21, 0.3) == pytest.approx(0.5)  # a fixed factor: the middle
    assert rank_in_family(None, 0.3) is None


def test_the_surfaces_carry_the_measured_pathologies():
    rng = np.random.default_rng(0)
    top = np.array([[0.5, 0.5, 0.5, 0.95]] * 400)
    low = np.array([[0.5, 0.5, 0.5, 0.40]] * 400)
    _, sank = Surface("cliff").runs(top, rng)
    assert sank.mean() > 0.9  # past the ceiling the heaps sink
    angle, _ = Surface("bimodal").runs(low, rng)
    assert 0.3 < np.mean(angle == 0.0) < 0.8 and np.std(angle) > 10  # no pile, or a heap
    flat = Surface("flat")
    a, b = np.array([0.1, 0.5, 0.1, 0.5]), np.array([0.9, 0.5, 0.9, 0.5])
    assert flat.mean(a) == pytest.approx(flat.mean(b))  # restitution and static friction inert
    ridge = Surface("ridge")
    assert all(abs(ridge.mean(np.eye(4)[i] * 0.5 + 0.25) - ridge.mean(np.full(4, 0.25))) > 0.5
               for i in range(4))  # every factor moves the angle
    rows = [{f: BOX[f][1] for f in FACTORS}]
    out = SyntheticEvaluator(Surface("cliff"), seed=1)("batch", rows)
    assert out[0]["status"] == "failed" and "sank" in out[0]["reason"]


def test_a_miss_counts_and_a_missing_range_is_a_miss():
    def twin(inside):
        return {"surface": "ridge", "factors": {f: {"inside": inside, "identified": True,
                                                     "fraction_of_box": 0.2} for f in FACTORS}}

    table = coverage_table([twin(True)] * 9 + [twin(False)])
    assert table["restitution"]["coverage"] == pytest.approx(0.9)
    assert table["restitution"]["inside"] == 9 and table["restitution"]["n"] == 10


def test_the_small_tier_runs_the_real_loop_and_writes_its_table_and_histogram(tmp_path):
    from dataclasses import replace

    result = run_coverage(replace(SMOKE, n_twins=4), out=tmp_path)
    assert result["n_twins"] == 4 and result["level"] == 0.90
    saved = json.loads((tmp_path / "coverage.json").read_text())
    assert saved["coverage"].keys() == set(FACTORS)
    assert (tmp_path / "rank_histogram.png").stat().st_size > 5000
    for twin in result["twins"]:
        assert twin["runs"] <= SMOKE.max_runs and twin["emulator_check"]["variance_scale"] >= 1
        for row in twin["factors"].values():
            assert row["range"] is not None and row["rank"] is not None
            # a range the data do not inform is labelled so, never passed off as narrow
            assert row["identified"] == (row["fraction_of_box"] <= 0.7)
    for f, row in result["coverage"].items():
        assert sum(result["rank_histogram"][f]) == 4
        # four twins cannot pin a rate; a family that excluded most truths would show here
        assert row["inside"] >= 2, (f, row)


def test_the_command_refuses_an_unknown_surface_and_teaches_in_its_help():
    from typer.testing import CliRunner

    from cotcal.cli import app

    bad = CliRunner().invoke(app, ["coverage", "--surface", "wavy"])
    assert bad.exit_code == 2 and "--surface wavy" in bad.output and "ridge" in bad.output
    helped = CliRunner().invoke(app, ["coverage", "--help"], env={"COLUMNS": "200"})
    assert helped.exit_code == 0 and "90 %" in helped.output and "Clopper" in helped.output
