"""The protocol's identification: line, inverse and Fieller's interval on arrays."""

import math

import numpy as np
import pytest
from scipy import stats

from cotcal.vtests.spread_identify import identify, inverse_line


def test_exact_line_inverts_exactly():
    x = np.repeat([0.10, 0.13, 0.16], 4)
    noise = np.tile([0.3, -0.3, 0.1, -0.1], 3)
    fit = inverse_line(x, 120 - 200 * x + noise, 92.87)
    assert fit["ok"] and fit["slope_resolved"]
    assert fit["value"] == pytest.approx((120 - 92.87) / 200, abs=2e-3)
    lo, hi = fit["ci95"]
    assert lo < fit["value"] < hi


def test_fieller_interval_is_where_the_band_holds_the_target():
    rng = np.random.default_rng(4)
    x = np.repeat([0.10, 0.13, 0.16], 4)
    y = 120 - 200 * x + rng.normal(0, 4.0, x.size)
    fit = inverse_line(x, y, 95.0)
    res = stats.linregress(x, y)
    n, xm = len(x), x.mean()
    s = fit["residual_sd"]
    sxx = ((x - xm) ** 2).sum()
    t = stats.t.ppf(0.975, n - 2)

    def inside(v):
        half = t * s * math.sqrt(1 / n + (v - xm) ** 2 / sxx)
        return abs(res.intercept + res.slope * v - 95.0) <= half

    lo, hi = fit["ci95"]
    grid = np.linspace(lo - 0.05, hi + 0.05, 2001)
    held = grid[[inside(v) for v in grid]]
    assert held.min() == pytest.approx(lo, abs=1e-4) and held.max() == pytest.approx(hi, abs=1e-4)


def test_unresolved_slope_is_not_identified():
    x = np.repeat([0.10, 0.13, 0.16], 3)
    y = np.array([95, 90, 99, 93, 97, 91, 96, 92, 94.0])
    fit = inverse_line(x, y, 92.87)
    assert not fit["ok"] and "not resolved" in fit["reason"]
    assert fit["ci95"] == [-math.inf, math.inf]


def test_too_few_runs():
    assert not inverse_line([0.1, 0.1], [90, 91], 92)["ok"]


def _runs(levels_eta: dict[float, list[float]]) -> list[dict]:
    return [{"status": "ok", "labels": {"check": "identification", "level": lv, "replicate": k},
             "responses": {"exposed_fraction_pct": eta, "discharge_rate_kg_s": 0.2,
                           "belt_layers_weighted": 0.7}}
            for lv, etas in levels_eta.items() for k, eta in enumerate(etas)]


def _case(when_flat: str = "stop"):
    """cases/cotton.toml with the identification's rule for an unresolved line set."""
    from cotcal.config import case_with, load_case
    from tests.conftest import ROOT

    case = load_case(ROOT / "cases" / "cotton.toml")
    return case_with(case, {"tests.spread.identification.when_flat": when_flat}, source="test")


def test_identify_on_the_case_inverts_at_test1_and_rounds():
    case = _case("stop")
    runs = _runs({0.2682: [99.0, 97.5, 100.0, 98.2], 0.2982: [94.1, 91.9, 93.5, 95.0],
                  0.3282: [88.0, 91.2, 89.5, 90.1]})
    out = identify(case, runs)
    assert out["identified"] and not out["extrapolated"]
    assert out["target_pct"] == 92.87 and out["runs_ok"] == 12
    assert 0.2982 < out["value"] < 0.3282
    assert out["value"] == pytest.approx(round(out["fit"]["value"], 4))
    lo, hi = out["fit"]["ci95"]
    assert lo < out["value"] < hi and "identified gate_hinge_height" in out["line"]
    # a line that reaches the bench only far outside the search range is not an identification
    flat = identify(case, _runs({0.2682: [99.9, 99.7], 0.2982: [99.5, 99.6],
                                 0.3282: [99.2, 99.4]}))
    assert not flat["identified"] and flat["line"].startswith("NOT IDENTIFIED")
    assert "outside the search range" in flat["line"]
    # a slope lost in the noise (the campaign's 12 test-1 runs of 2026-12-17): not identified,
    # and it says how many runs per level the measured slope would need to be resolved
    noisy = identify(case, _runs({0.2682: [100.0, 100.0, 82.30, 100.0],
                                  0.2982: [89.09, 97.13, 100.0, 97.13],
                                  0.3282: [90.32, 78.89, 100.0, 100.0]}))
    assert not noisy["identified"] and "not resolved" in noisy["line"]
    half = (noisy["fit"]["slope_ci95"][1] - noisy["fit"]["slope_ci95"][0]) / 2
    assert noisy["replicates_needed"] == math.ceil(4 * (half / abs(noisy["fit"]["slope"])) ** 2)
    assert f"~{noisy['replicates_needed']} runs per level" in noisy["line"]


def test_a_failed_identification_stops_the_campaign_with_a_clear_verdict(tmp_path):
    import json

    from cotcal.vtests import spread_campaign

    case = _case("stop")
    runs = _runs({0.2682: [100.0, 82.3], 0.2982: [89.1, 100.0], 0.3282: [90.3, 97.0]})
    for k, r in enumerate(runs):
        r.update(point_id=f"p{k}", wall_s=600.0)
    summary = {"out_dir": str(tmp_path), "identification": identify(case, runs)}
    out = spread_campaign._not_identified(summary, runs, tmp_path)
    assert out["status"] == "not_validated" and not out["validation"]["passed"]
    assert json.loads((tmp_path / "summary.json").read_text())["status"] == "not_validated"
    assert (tmp_path / "results.csv").exists() and (tmp_path / "spread_identification.png").exists()
    lines = []
    spread_campaign.print_summary(out, lines.append)
    assert lines[-1].startswith("  NOT VALIDATED: NOT IDENTIFIED: gate_hinge_height")
    assert "no condition was predicted" in lines[-1]


def test_a_level_whose_box_never_emptied_has_no_discharge_mean_and_no_warning():
    import warnings

    from cotcal.config import load_case
    from tests.conftest import ROOT

    case = load_case(ROOT / "cases" / "cotton.toml")
    runs = _runs({0.2682: [60.0, 70.0], 0.2982: [94.1, 91.9], 0.3282: [92.0, 93.0]})
    for run in runs[:2]:  # the narrowest level: vibration ran out, no discharge rate (None)
        run["responses"]["discharge_rate_kg_s"] = None
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # numpy's "Mean of empty slice" went to stderr
        level = identify(case, runs)["per_level"]
    assert math.isnan(level["0.2682"]["discharge_rate_kg_s_mean"])
    assert level["0.2982"]["discharge_rate_kg_s_mean"] == pytest.approx(0.2)
    assert level["0.2682"]["mean_pct"] == pytest.approx(65.0)


# the five test-1 levels of 2026-12-17/18 (openings 0.07 … 0.25 m): eta per seed 0-3
MEASURED_PLATEAU = {0.2382: [46.17, 88.72, 30.72, 66.59], 0.2682: [100.0, 100.0, 82.3, 100.0],
                    0.2982: [89.09, 97.13, 100.0, 97.13], 0.3282: [90.32, 78.89, 100.0, 100.0],
                    0.4182: [92.94, 95.42, 100.0, 88.23]}


def test_a_flat_line_gives_the_consistent_set_and_predicts_at_its_nearest_level():
    case = _case("consistent_set")
    out = identify(case, _runs(MEASURED_PLATEAU))
    assert not out["fit"]["ok"]  # the line alone cannot identify a point
    assert out["identified"] and out["set_valued"] and out["method"] == "consistent_set"
    # every level's interval holds the bench's 92.87 % (the narrowest's only by its spread,
    # 18-98 %): test 1 cannot tell any opening of the search range from another
    assert out["consistent_levels"] == sorted(MEASURED_PLATEAU)
    assert out["consistent_range"] == [0.2382, 0.4182]
    means = {lv: np.mean(v) for lv, v in MEASURED_PLATEAU.items()}
    assert out["value"] == min(means, key=lambda lv: abs(means[lv] - 92.87)) == 0.3282
    assert out["line"].startswith("SET-IDENTIFIED gate_hinge_height ∈ [0.2382, 0.4182]")
    assert "predicted at 0.3282" in out["line"]
    # the same runs under the rule "stop" identify nothing
    assert not identify(_case("stop"), _runs(MEASURED_PLATEAU))["identified"]


def test_a_consistent_set_with_a_gap_or_none_at_all_is_not_identified():
    case = _case("consistent_set")
    gap = identify(case, _runs({0.2682: [92.0, 94.0, 93.0], 0.2982: [70.0, 71.0, 69.0],
                                0.3282: [93.5, 92.0, 91.0]}))
    assert not gap["identified"] and "not adjacent" in gap["reason"] and "0.2982" in gap["reason"]
    assert gap["line"].startswith("NOT IDENTIFIED")
    none = identify(case, _runs({0.2682: [70.0, 71.0], 0.2982: [99.0, 99.5], 0.3282: [70.2, 70.1]}))
    assert not none["identified"] and "no level's 95 % interval" in none["reason"]


def test_when_flat_is_validated_with_the_key_named():
    from cotcal.errors import ConfigError

    with pytest.raises(ConfigError, match="when_flat"):
        _case("nearest")
