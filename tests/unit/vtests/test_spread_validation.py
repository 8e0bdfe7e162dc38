"""The spread validation's statistics on synthetic results (issue #17.2): the bench's effects,
paired over common seeds, replicate sizing, the verdict and the status it gives, the report."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest
from scipy import stats

from cotcal.config import case_path, load_case
from cotcal.errors import ConfigError
from cotcal.report import build_report, headline
from cotcal.vtests import spread, spread_campaign

# replicate k's shared part (its seed's mixture and packing) and a small per-run part
COMMON = [2.0, -3.0, 0.5, 1.5]
OWN = {"test1": [0.3, -0.2, 0.1, -0.4], "test2": [-0.1, 0.4, -0.3, 0.2],
       "test3": [0.2, 0.1, -0.4, 0.3], "test4": [-0.3, -0.1, 0.2, 0.0]}


@pytest.fixture(scope="module")
def case():
    from tests.conftest import ROOT

    return load_case(ROOT / "cases" / "cotton.toml")


def run(name, k, eta, status="ok"):
    return {"labels": {"condition": name, "replicate": k, "seed": 20260 + k}, "status": status,
            "point_id": f"{name}-{k}", "responses": {} if status != "ok" else {
                "exposed_fraction_pct": eta, "exposed_on_belt_pct": 99.0, "residues_feeder": 0,
                "box_emptied": 1, "vibration_time_s": 7.0}}


def synthetic(test, *, shift=0.0, n=4, swap=None, skip=()):
    """η = bench + shift + COMMON[k] + OWN[k]; ``swap`` exchanges two conditions' bench values."""
    bench = {c.name: c.measured_exposed_pct for c in test.conditions}
    if swap:
        a, b = swap
        bench[a], bench[b] = bench[b], bench[a]
    return [run(c.name, k, bench[c.name] + shift + COMMON[k] + OWN[c.name][k])
            for c in test.conditions for k in range(n) if (c.name, k) not in skip]


def test_replicate_k_has_the_same_insertion_seeds_in_every_condition(case):
    """Common random numbers: the effects may be paired over replicates."""
    test = case.tests.spread

    def seeds(cond, k):
        spec = spread.make_point(case, cond, k)
        deck = spec.files["in.liggghts"]
        return spec.labels["seed"], re.findall(r"(?:particletemplate/\S+|discrete|seed) (\d{5,})",
                                               deck)

    for k in (0, 1):
        first = seeds(test.conditions[0], k)
        assert all(seeds(c, k) == first for c in test.conditions[1:])
    assert seeds(test.conditions[0], 0) != seeds(test.conditions[0], 1)
    specs = spread_campaign.campaign_points(case)
    by_rep = {}
    for s in specs:
        by_rep.setdefault(s.labels["replicate"], set()).add(s.labels["seed"])
    assert all(len(v) == 1 for v in by_rep.values()) and len(by_rep) == test.replicates


def test_effects_are_paired_over_common_seeds(case):
    test = case.tests.spread
    out = spread_campaign.summarise(test, synthetic(test))
    assert list(out["effects"]) == ["frequency_30-25Hz_at_15deg", "frequency_30-25Hz_at_13deg",
                                    "baffle_15-13deg_at_25Hz", "baffle_15-13deg_at_30Hz"]
    f15 = out["effects"]["frequency_30-25Hz_at_15deg"]
    t1, t2 = (out["conditions"][n]["replicates_pct"] for n in ("test1", "test2"))
    ref = stats.ttest_rel(t2, t1).confidence_interval(0.95)
    assert f15["ci95"] == pytest.approx([ref.low, ref.high])
    welch = stats.ttest_ind(t2, t1, equal_var=False).confidence_interval(0.95)
    assert f15["welch_ci95"] == pytest.approx([welch.low, welch.high])
    assert f15["n_pairs"] == 4 and f15["correlation"] > 0.9
    assert f15["bench"] == pytest.approx(88.18 - 92.87)
    assert f15["sim_mean"] == pytest.approx(88.18 - 92.87 + np.mean(
        np.subtract(OWN["test2"], OWN["test1"])))
    assert f15["resolved"] and f15["sign_matches_bench"] is True
    # the shared scatter cancels in the pairs, not in the unpaired interval
    assert np.ptp(f15["ci95"]) < np.ptp(f15["welch_ci95"]) / 3
    assert out["effects"]["baffle_15-13deg_at_30Hz"]["conditions"] == ["test2", "test4"]


def test_a_validation_pass_is_status_ok(case):
    test = case.tests.spread
    out = spread_campaign.summarise(test, synthetic(test, shift=1.0))
    val = out["validation"]
    assert val["mean_error_within_tolerance"] and val["effect_signs_match_bench"]
    assert val["passed"] and val["reasons"] == [] and out["status"] == "ok"
    assert val["tolerance_pct"] == 5.0 and val["effects_sign_matched"] == 4
    assert val["paper_mean_relative_error_pct"] == 4.91 and val["paper_source"] == "paper Table 12"
    assert out["paper_mean_relative_error_pct"] == 4.91
    met, line = headline("spread", out)
    assert met and "4 of 4 effects resolved with the bench's sign" in line


def test_a_mean_error_over_the_tolerance_is_not_validated(case):
    test = case.tests.spread
    out = spread_campaign.summarise(test, synthetic(test, shift=6.0))  # ~7 % high
    assert out["mean_relative_error_pct"] > 5
    assert out["validation"]["effect_signs_match_bench"]  # the effects are still right
    assert not out["validation"]["passed"] and out["status"] == "not_validated"
    # under the protocol the verdict is on the three predicted conditions, test 1 is fitted
    assert out["identification_condition"] == "test1"
    assert out["predicted_conditions"] == ["test2", "test3", "test4"]
    assert out["validation"]["on_predicted_only"]
    assert out["validation"]["mean_relative_error_pct"] == out["predicted_mean_relative_error_pct"]
    assert any(r.startswith("predicted conditions' mean relative error") and "> 5 %" in r
               for r in out["validation"]["reasons"])
    met, line = headline("spread", out)
    assert not met and line.startswith("spread: MISS (status not_validated)")
    assert "> 5 %" in line


def test_an_effect_of_the_wrong_sign_is_not_validated(case):
    test = case.tests.spread
    out = spread_campaign.summarise(test, synthetic(test, swap=("test1", "test2")))
    f15 = out["effects"]["frequency_30-25Hz_at_15deg"]
    assert f15["resolved"] and f15["sign_matches_bench"] is False
    assert out["validation"]["effects_sign_matched"] == 3  # the other three keep their sign
    assert out["status"] == "not_validated"
    assert any("opposite sign" in r for r in out["validation"]["reasons"])


def test_one_replicate_cannot_validate(case):
    """Quick mode (one run per condition): no interval, so no effect is resolved — a miss."""
    test = case.tests.spread
    out = spread_campaign.summarise(test, synthetic(test, n=1))
    for e in out["effects"].values():
        assert e["n_pairs"] == 1 and not e["resolved"] and e["sign_matches_bench"] is None
    assert out["status"] == "not_validated"
    assert "undefined (n = 1 pairs)" in out["validation"]["line"]
    assert out["power"]["replicates_needed"] is None
    assert "cannot be sized" in out["power"]["line"]


def test_failed_runs_make_the_campaign_incomplete(case):
    test = case.tests.spread
    results = synthetic(test, skip={("test4", 3)}) + [run("test4", 3, 0.0, status="failed")]
    out = spread_campaign.summarise(test, results)
    assert out["status"] == "incomplete" and out["message"] == "1 run failed"
    # the remaining pairs still give the effect (3 pairs)
    assert out["effects"]["frequency_30-25Hz_at_13deg"]["n_pairs"] == 3


def test_a_condition_without_results_is_incomplete_and_has_no_effects(case):
    test = case.tests.spread
    out = spread_campaign.summarise(test, [r for r in synthetic(test)
                                           if r["labels"]["condition"] != "test4"])
    assert out["status"] == "incomplete" and "no result for test4" in out["message"]
    assert out["effects"]["baffle_15-13deg_at_30Hz"]["n_pairs"] == 0


def test_effects_follow_the_conditions_the_case_has(case):
    """A case without test4: the two effects that need it do not exist; names do not matter."""
    kept = case.tests.spread.conditions[:3]
    test = case.tests.spread.model_copy(update={"conditions": tuple(
        c.model_copy(update={"name": f"c{i}"}) for i, c in enumerate(kept))})
    results = [run(f"c{i}", k, c.measured_exposed_pct + COMMON[k])
               for i, c in enumerate(kept) for k in range(3)]
    out = spread_campaign.summarise(test, results)
    assert set(out["effects"]) == {"frequency_30-25Hz_at_15deg", "baffle_15-13deg_at_25Hz"}
    assert out["effects"]["frequency_30-25Hz_at_15deg"]["conditions"] == ["c1", "c0"]
    one = test.model_copy(update={"conditions": test.conditions[:1]})
    alone = spread_campaign.summarise(one, results[:3])
    assert alone["effects"] == {} and alone["status"] == "not_validated"
    assert "no effect of the bench" in alone["validation"]["line"]


def test_replicate_sizing(case):
    test = case.tests.spread
    out = spread_campaign.summarise(test, synthetic(test))
    power = out["power"]
    assert power["target_half_width_pct"] == 3.0
    sd = out["conditions"]["test1"]["sd_pct"]
    p1 = power["conditions"]["test1"]
    # smallest n with t(0.975, n − 1)·sd/√n ≤ 3
    need = next(n for n in range(2, 1000) if stats.t.ppf(0.975, n - 1) * sd / math.sqrt(n) <= 3)
    assert p1["replicates_needed"] == need and need > 4
    assert p1["reached"] is False and p1["line"] == (
        f"n = 4: ±{p1['half_width_pct']:.2f} points; ±3 needs n = {need} ({need - 4} more)")
    eff = power["effects"]["frequency_30-25Hz_at_15deg"]
    assert eff["reached"] is True and eff["replicates_needed"] <= 4
    assert eff["replicates_needed_unpaired"] > eff["replicates_needed"]  # what CRN bought
    assert eff["line"].endswith("reached")
    assert power["replicates_needed"] == max(
        p["replicates_needed"] for g in ("conditions", "effects") for p in power[g].values())
    assert power["reached"] is False and "tests.spread.replicates =" in power["line"]
    loose = load_case(case_path(case), ["tests.spread.target_half_width_pct=20"])
    assert spread_campaign.summarise(loose.tests.spread, synthetic(test))["power"]["reached"]


@pytest.mark.parametrize("key", ["target_half_width_pct", "mean_error_tolerance_pct"])
def test_the_precision_and_tolerance_keys_must_be_positive(case, key):
    assert getattr(load_case(case_path(case), [f"tests.spread.{key}=2.5"]).tests.spread,
                   key) == 2.5
    with pytest.raises(ConfigError, match=key):
        load_case(case_path(case), [f"tests.spread.{key}=0"])


def test_the_papers_mean_error_comes_from_the_case(case):
    changed = load_case(case_path(case), ["tests.spread.paper_mean_relative_error_pct=5.5"])
    out = spread_campaign.summarise(changed.tests.spread, synthetic(changed.tests.spread))
    out["settings"] = spread_campaign.settings_report(changed, changed.tests.spread)
    rows = spread_campaign.report_rows(out)
    assert rows["paper mean relative error % (paper Table 12)"] == 5.5
    assert "4.91" not in json.dumps(rows)


def _summary(case, results):
    test = case.tests.spread
    out = {"test": "spread", **spread_campaign.summarise(test, results),
           "settings": spread_campaign.settings_report(case, test), "warnings": [],
           "runs": {"total": len(results), "failed": 0}}
    out["report_rows"] = spread_campaign.report_rows(out)
    return out


def test_report_rows_show_effects_power_and_the_verdict(case):
    rows = _summary(case, synthetic(case.tests.spread, shift=6.0))["report_rows"]
    assert rows["status"] == "not_validated"
    assert rows["validation"]["passed"] is False and "> 5 %" in rows["validation"]["why not"]
    f15 = rows["frequency effect at 15°: 30 − 25 Hz, points"]
    assert set(f15) == {"cotcal (paired)", "unpaired (Welch) CI", "pair correlation", "bench",
                        "resolved", "sign matches bench"}
    assert f15["bench"] == "-4.69" and "n = 4 pairs" in f15["cotcal (paired)"]
    sizing = rows["replicates for ±3 points (95 %)"]
    assert "test1" in sizing and "verdict" in sizing
    assert "(unpaired: n = " in sizing["baffle effect at 25 Hz: 15 − 13°"]
    test1 = rows["test1 (25 Hz, baffle 15°) η %"]
    assert "95 % CI" in test1["cotcal"] and test1["role"] == "identified on"
    assert test1["paper's EDEM"].startswith("97.36") and "discharge 5–95 %, s" in test1
    assert rows["test2 (30 Hz, baffle 15°) η %"]["role"] == "predicted"


def test_the_report_marks_a_miss_and_shows_one_top_view_per_condition(case, tmp_path):
    summary = _summary(case, synthetic(case.tests.spread, shift=6.0))
    summary["plots"] = {"bar_chart": "spread.png",
                        **{f"top_view_{n}": f"top_views/{n}_r0.png" for n in summary["conditions"]}}
    (tmp_path / "spread").mkdir()
    (tmp_path / "spread" / "summary.json").write_text(json.dumps(summary))
    paths = build_report(case, tmp_path)
    md = paths["md"].read_text()
    assert "1 of 1 stages MISSED their target" in md
    assert "spread: MISS (status not_validated)" in md
    page = paths["html"].read_text()
    assert "<li class=miss>spread: MISS" in page
    for name in ("test1", "test2", "test3", "test4"):
        assert f'<img src="spread/top_views/{name}_r0.png"' in page
    assert "<th>sign matches bench</th><td>yes</td>" in page


def test_plots_bar_errors_are_the_ci_and_list_one_top_view_per_condition(case, tmp_path):
    test = case.tests.spread
    results = synthetic(test, n=3)
    for r in results:
        run_dir = tmp_path / "runs" / r["point_id"]
        run_dir.mkdir(parents=True)
        (run_dir / "top_view.png").write_bytes(b"png")
    summary = spread_campaign.summarise(test, results)
    entries = [summary["conditions"][c.name] for c in test.conditions]
    means, err = spread_campaign._ci_errors(entries)
    for i, e in enumerate(entries):
        assert err[0, i] == pytest.approx(means[i] - e["ci95_pct"][0])
        assert err[1, i] == pytest.approx(e["ci95_pct"][1] - means[i])
        assert err[1, i] > e["sd_pct"]  # t(2)·sd/√3 = 2.48 sd: the interval, not ± sd
    paths = spread_campaign._plots(test, summary, results, tmp_path)
    assert paths["top_view_per_condition"] == {
        c.name: f"top_views/{c.name}_r0.png" for c in test.conditions}
    assert len(paths["top_views"]) == 12
    assert (tmp_path / paths["bar_chart"]).stat().st_size > 1000
    assert (tmp_path / paths["effects_chart"]).stat().st_size > 1000


def test_the_report_says_what_was_identified_and_what_was_predicted(case):
    from cotcal.vtests.spread_identify import identify
    from cotcal.vtests.spread_mechanisms import mechanisms
    from tests.unit.vtests.test_spread_identify import _runs

    test = case.tests.spread
    results = synthetic(test)
    for r in results:
        r["responses"].update(discharge_rate_kg_s=0.2, belt_layers_weighted=0.7)
    summary = {"settings": {"stalk_youngs_modulus_pa": 1e7, "stalk_youngs_modulus_scale": 0.005,
                            "visible_threshold": 0.5}, **spread_campaign.summarise(test, results)}
    summary["identification"] = identify(case, _runs({0.2682: [99.0, 97.5], 0.2982: [94.1, 91.9],
                                                      0.3282: [88.0, 91.2]}))
    summary["mechanisms"] = mechanisms(test, results, 0.37)
    rows = spread_campaign.report_rows(summary)
    ident = rows["identification (the protocol's one machine unknown)"]
    assert ident["result"].startswith("identified gate_hinge_height")
    assert set(k for k in ident if k.startswith("level")) == {
        "level 0.2682", "level 0.2982", "level 0.3282"}
    assert "predicted conditions' mean relative error %" in rows
    assert any(k.startswith("mechanism: frequency") for k in rows)
    assert any(k.startswith("mechanism: baffle") for k in rows)
    _, line = headline("spread", summary)
    assert "identified gate_hinge_height" in line
    assert "predicted (never refitted): test2, test3, test4" in line
