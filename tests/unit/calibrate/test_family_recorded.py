"""The family and credible ranges re-fitted on a REAL recorded twin (LIGGGHTS runs, tests/data/twins).

Cotton at truth k = 1100 J/m³ (issue #23): the surrogate refit on the calibration's 944 runs
predicts ~52.0 ± 0.7° at the truth, whose own 180 runs give 55.04° (95 % CI 54.0–56.1°). The old
family rule |μ − T| <= tol + 1.96 σ ruled the truth itself out; a family that excludes the truth
can print a confident range that misses it (as the issue's run did for restitution and rolling
friction). The family must keep the truth, and every identified range must hold it.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

from cotcal.calibrate.evaluator import FACTORS
from cotcal.calibrate.family import (
    IDENTIFIED_MAX_FRACTION,
    IMPLAUSIBILITY_CUTOFF,
    checked_fit,
    credible_family,
    implausibility,
    predict_at,
)
from cotcal.calibrate.surrogate import SequentialSettings, cohesion_ceiling
from tests.conftest import ROOT

DATA = ROOT / "tests" / "data" / "twins"


@pytest.fixture(scope="module")
def recorded():
    meta = json.loads((DATA / "cotton-k1100-s0.json").read_text())
    runs = pd.read_csv(DATA / "cotton-k1100-s0-calibration-runs.csv", keep_default_na=False,
                       na_values={"repose_angle_deg": [""]}).to_dict("records")
    truth_angles = pd.read_csv(DATA / "cotton-k1100-s0-truth-runs.csv")["repose_angle_deg"].dropna()
    target = meta["calibration"]["target_deg"]
    assert target == pytest.approx(truth_angles.mean(), abs=1e-3)  # the twin's target: their mean
    se = float(truth_angles.std(ddof=1) / math.sqrt(truth_angles.size))
    settings = SequentialSettings(target=target, bounds={f: tuple(meta["bounds"][f]) for f in FACTORS},
                                  tolerance_pct=meta["calibration"]["tolerance_pct"],
                                  seed=meta["settings"]["seed"], target_sd=se,
                                  n_candidates=meta["settings"]["n_candidates"])
    return meta, runs, settings, checked_fit(runs, settings)


def test_the_recorded_cotton_twin_keeps_its_truth_in_the_family_and_every_identified_range(recorded):
    meta, runs, settings, fit = recorded
    truth = meta["truth"]
    family = credible_family(runs, settings, cohesion_ceiling(runs, settings.bounds), fit)
    assert family["n_consistent"] >= 200
    # the truth is not ruled out: its implausibility (emulator sd scaled by the LOO check,
    # the target's standard error, the tolerance as a band) is within the cut-off
    at = predict_at(fit, settings, truth)
    i_truth = implausibility(at["mean_deg"], at["sd_deg"], settings.target, settings.tolerance_deg,
                             settings.target_sd)
    assert i_truth <= IMPLAUSIBILITY_CUTOFF, at
    identified = [f for f, ok in family["identified"].items() if ok]
    assert "cohesion_energy_density" in identified  # the angle does see k
    for f in identified:
        lo, hi = family["credible_range_5_95"][f]
        assert lo <= truth[f] <= hi, (f, truth[f], lo, hi)
    for f, fraction in family["range_fraction_of_box"].items():
        assert family["identified"][f] == (fraction <= IDENTIFIED_MAX_FRACTION)
    check = family["emulator_check"]
    assert check["n_points"] == 69 and check["variance_scale"] >= 1.0
    assert 0 < check["loo_z_rms"] < 3 and 0 <= check["loo_coverage_90"] <= 1


def test_the_old_rule_ruled_this_truth_out(recorded):
    """Why the data are a regression case: at the truth, |μ − T| exceeded tol + 1.96 σ (the rule
    of commit 5fd4cb9), so its family could not contain the truth's own parameter set."""
    meta, runs, settings, fit = recorded
    at = predict_at(fit, settings, meta["truth"])
    old_sd = at["sd_deg"] / at["variance_scale"]
    assert abs(at["mean_deg"] - settings.target) > settings.tolerance_deg + 1.96 * old_sd
    assert np.isfinite(at["mean_deg"])
