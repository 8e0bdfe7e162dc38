"""Logic of the sequential strategy with a known response surface in place of LIGGGHTS.

Only the loop is tested here (allowed: a fake response function for the strategy's control flow);
tests/integration/test_sequential_smoke.py runs it on real LIGGGHTS.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from cotcal.calibrate.evaluator import FACTORS
from cotcal.calibrate.sequential import SequentialSettings, run_sequential

BOUNDS = {"restitution": (0.15, 0.75), "rolling_friction": (0.10, 0.20),
          "static_friction": (0.44, 1.16), "cohesion_energy_density": (0.0, 1500.0)}


def make_evaluator(scale: float, noise: float, seed: int = 0):
    """Angle rising with friction and cohesion, falling with restitution, plus replicate noise."""
    rng = np.random.default_rng(seed)
    calls = []

    def angle(p):
        u = [(p[f] - BOUNDS[f][0]) / (BOUNDS[f][1] - BOUNDS[f][0]) for f in FACTORS]
        return scale * (20 - 8 * u[0] + 6 * u[1] + 4 * u[2] + 25 * u[3] - 5 * u[3] ** 2)

    def evaluate(stage, rows):
        calls.append(len(rows))
        return [{**r, "repose_angle_deg": angle(r) + rng.normal(0, noise), "status": "ok"}
                for r in rows]

    return evaluate, calls


def test_reaches_and_confirms_the_target(tmp_path):
    evaluate, calls = make_evaluator(scale=1.0, noise=1.0)
    settings = SequentialSettings(target=35.0, bounds=BOUNDS, n_initial=8, replicates=4, batch_size=2,
                                  verify_chunk=8, max_runs=400)
    summary = run_sequential(tmp_path, evaluate, settings)
    assert summary["status"] == "verified", summary
    ver = summary["verification"]
    # confirmed = the whole confidence interval inside target ± 2 %
    lo, hi = ver["ci_deg"]
    assert ver["outcome"] == "confirmed" and 35 * 0.98 <= lo <= hi <= 35 * 1.02
    # a local line: three replicated levels along the surrogate's gradient, the first look half
    # what one point needs at the pooled scatter (at least 2 runs a level), later ones ≤ 3 chunks
    assert ver["method"] == "local line" and len(ver["levels"]) == 3
    first = max(2, math.ceil(summary["evidence"]["runs_to_confirm_min"] / 2 / 3))
    assert all(level["n"] >= first for level in ver["levels"]) and summary["runs"]["total"] <= 400
    assert ver["lack_of_fit"]["p"] >= 0.05
    assert summary["runs"]["by_stage"]["initial"] == 8 * 4
    fam = summary["family"]
    assert fam["n_consistent"] > 0
    for f in FACTORS:
        lo, hi = fam["credible_range_5_95"][f]
        assert BOUNDS[f][0] <= lo <= hi <= BOUNDS[f][1]
    assert (tmp_path / "runs.csv").exists() and (tmp_path / "sequential.png").exists()
    assert max(calls[1:]) <= 3 * 8  # batches of 2 points × 4 replicates, verification looks ≤ 3 × 8
    assert summary["evidence"]["noise_sd_deg"] == pytest.approx(1.0, rel=0.3)


def test_a_wrong_verification_is_rejected_and_its_runs_correct_the_surrogate(tmp_path):
    # the surface's corner: a sharp bend the smooth GP first misjudges; every verification that
    # is rejected must have its interval outside the band, and the campaign still confirms
    evaluate, _ = make_evaluator(scale=1.0, noise=3.0, seed=5)
    settings = SequentialSettings(target=35.0, bounds=BOUNDS, n_initial=6, replicates=3, batch_size=2,
                                  verify_chunk=20, max_runs=3000, seed=2)
    summary = run_sequential(tmp_path, evaluate, settings)
    assert summary["status"] == "verified"
    for ver in summary["verifications"][:-1]:
        lo, hi = ver["ci_deg"]
        assert ver["outcome"] == "rejected" and (hi < 35 * 0.99 or lo > 35 * 1.01)
    assert abs(summary["verification"]["mean"] - 35.0) <= 0.7


def test_unreachable_target_is_reported_with_evidence(tmp_path):
    evaluate, _ = make_evaluator(scale=0.5, noise=0.5)  # peaks near 22°
    settings = SequentialSettings(target=47.46, bounds=BOUNDS, n_initial=8, replicates=3, max_runs=200)
    summary = run_sequential(tmp_path, evaluate, settings)
    assert summary["status"] == "target_unreachable"
    assert summary["evidence"]["max_upper_bound_deg"] < 47.46
    assert "out of reach" in summary["message"]
    # the claim was checked by measuring where the surrogate saw the best chance, once
    assert summary["runs"]["by_stage"]["probe"] == 3
    # never a parameter outside the box
    params = summary["solution"]["params"]
    for f in FACTORS:
        assert BOUNDS[f][0] <= params[f] <= BOUNDS[f][1]


def test_a_budget_below_the_statistical_minimum_stops_as_noise_limited(tmp_path):
    # 10° scatter, ±2 % of 35° = ±0.7°: a confirmation needs ~800 runs; a 40-run budget cannot
    evaluate, calls = make_evaluator(scale=1.0, noise=10.0, seed=3)
    settings = SequentialSettings(target=35.0, bounds=BOUNDS, n_initial=4, replicates=4, max_runs=40)
    summary = run_sequential(tmp_path, evaluate, settings)
    assert summary["status"] == "noise_limited"
    assert summary["evidence"]["runs_to_confirm_min"] > 500
    assert summary["runs"]["total"] == 16  # stopped right after the start: no run wasted
    assert "at least" in summary["message"] and summary["solution"] is not None


def test_one_replicate_per_point_is_refused(tmp_path):
    from cotcal.errors import StatsError

    evaluate, _ = make_evaluator(scale=1.0, noise=1.0)
    with pytest.raises(StatsError, match="replicates"):
        run_sequential(tmp_path, evaluate, SequentialSettings(target=35.0, bounds=BOUNDS, replicates=1))


def test_a_verification_capped_before_its_interval_decides_is_never_a_result(tmp_path):
    # 20 runs at 3° scatter give a ±1.4° interval, wider than the ±0.7° band; the line's mean at its
    # crossing is the target by construction, so only the interval may count: no status, no values
    evaluate, _ = make_evaluator(scale=1.0, noise=3.0, seed=1)
    settings = SequentialSettings(target=35.0, bounds=BOUNDS, n_initial=6, replicates=3, verify_chunk=10,
                                  max_verify=20, max_runs=300, seed=1)
    summary = run_sequential(tmp_path, evaluate, settings)
    assert summary["status"] in ("budget_exhausted", "noise_limited") and "calibrated" not in summary
    for ver in summary["verifications"]:
        lo, hi = ver["ci_deg"]
        assert ver["runs"] <= 20 and (lo < 35 * 0.98 or hi > 35 * 1.02 or ver["outcome"] == "lack_of_fit")


def test_an_undecided_line_at_the_end_of_the_budget_says_what_it_would_need(tmp_path):
    evaluate, _ = make_evaluator(scale=1.0, noise=3.0, seed=1)
    settings = SequentialSettings(target=35.0, bounds=BOUNDS, n_initial=6, replicates=3, verify_chunk=10,
                                  max_runs=60, explore_runs=18, seed=1)
    summary = run_sequential(tmp_path, evaluate, settings)
    assert summary["status"] == "budget_exhausted" and "calibrated" not in summary
    assert summary["verification"]["outcome"] == "inconclusive"
    assert "runs in all" in summary["message"] and "interval was" in summary["message"]


def test_a_budget_too_small_for_one_verification_chunk_ends_instead_of_looping(tmp_path):
    evaluate, _ = make_evaluator(scale=1.0, noise=0.3, seed=2)
    settings = SequentialSettings(target=35.0, bounds=BOUNDS, n_initial=6, replicates=3, verify_chunk=8,
                                  min_verify_chunk=8, max_runs=6 * 3 + 5, explore_runs=0)
    summary = run_sequential(tmp_path, evaluate, settings)
    assert summary["status"] == "budget_exhausted" and summary["runs"]["total"] <= 23
    assert summary["verifications"][-1]["outcome"] == "no_budget"


def test_fixed_factors_are_held_and_a_quiet_heap_confirms_in_a_few_dozen_runs(tmp_path):
    """LOW = HIGH holds a factor (a dry seed: no cohesion; restitution from the source): every run
    is at its value, the start design covers only the searched factors, and at a ~0.6° scatter
    the target is confirmed within a 40-run budget, replicates included."""
    bounds = {"restitution": (0.168, 0.168), "rolling_friction": (0.02, 0.30),
              "static_friction": (0.20, 0.80), "cohesion_energy_density": (0.0, 0.0)}
    rng = np.random.default_rng(3)
    seen = []

    def evaluate(stage, rows):
        seen.extend(rows)
        return [{**r, "status": "ok", "repose_angle_deg": 18 + 40 * r["rolling_friction"]
                 + 10 * r["static_friction"] + rng.normal(0, 0.6)} for r in rows]

    settings = SequentialSettings(target=30.0, bounds=bounds, n_initial=4, replicates=2,
                                  verify_chunk=20, min_verify_chunk=4, max_runs=40)
    summary = run_sequential(tmp_path, evaluate, settings)
    assert summary["status"] == "verified", summary.get("message")
    assert summary["runs"]["total"] <= 40
    assert {r["restitution"] for r in seen} == {0.168}
    assert {r["cohesion_energy_density"] for r in seen} == {0.0}
    assert summary["fixed"] == {"restitution": 0.168, "cohesion_energy_density": 0.0}
    ranges = summary["family"]["credible_range_5_95"]
    assert ranges["restitution"] == [0.168, 0.168]
    assert ranges["rolling_friction"][1] > ranges["rolling_friction"][0]
    # the start design spreads over both searched factors (a Latin hypercube in 2-D)
    start = [r for r in seen if r["stage"] == "initial"]
    assert len({round(r["rolling_friction"], 6) for r in start}) == 4


def test_every_factor_fixed_is_refused(tmp_path):
    from cotcal.errors import StatsError

    bounds = {f: (0.5, 0.5) for f in FACTORS}
    with pytest.raises(StatsError, match="nothing to calibrate"):
        run_sequential(tmp_path, lambda stage, rows: [], SequentialSettings(target=30.0, bounds=bounds))


def test_a_candidate_off_target_is_confirmed_where_the_line_crosses_it(tmp_path):
    """The surrogate's candidate is a few tenths off (4 start points of 2 runs): one point would
    need (z·σ/(tol − |bias|))² runs, the line through it places its answer at the crossing and
    confirms within a 40-run budget, at a parameter set other than the candidate."""
    bounds = {"restitution": (0.168, 0.168), "rolling_friction": (0.02, 0.30),
              "static_friction": (0.20, 0.80), "cohesion_energy_density": (0.0, 0.0)}
    rng = np.random.default_rng(100)

    def angle(p):
        return (16 + 60 * p["rolling_friction"] - 60 * p["rolling_friction"] ** 2
                + 14 * p["static_friction"] - 5 * p["static_friction"] ** 2)

    def evaluate(stage, rows):
        return [{**r, "status": "ok", "repose_angle_deg": angle(r) + rng.normal(0, 0.6)} for r in rows]

    settings = SequentialSettings(target=34.5, bounds=bounds, n_initial=4, replicates=2,
                                  verify_chunk=20, min_verify_chunk=4, max_runs=40, seed=8)
    summary = run_sequential(tmp_path, evaluate, settings)
    assert summary["status"] == "verified" and summary["runs"]["total"] <= 40
    ver = summary["verification"]
    assert ver["outcome"] == "confirmed" and ver["s_star"] != 0.0
    lo, hi = ver["ci_deg"]
    assert lo <= angle(summary["solution"]["params"]) <= hi
    assert summary["calibrated"]["particle-particle.rolling_friction"] == summary["solution"]["params"][
        "rolling_friction"]


def test_a_proposed_point_on_the_box_edge_is_named_in_the_message():
    from cotcal.calibrate.sequential_output import edge_note

    bounds = {"restitution": (0.168, 0.168), "rolling_friction": (0.02, 0.30),
              "static_friction": (0.20, 0.80), "cohesion_energy_density": (0.0, 0.0)}
    on_edge = {"params": {"restitution": 0.168, "rolling_friction": 0.2997,
                          "static_friction": 0.46, "cohesion_energy_density": 0.0}}
    note = edge_note(on_edge, bounds, {"best_point_mean_deg": 33.46}, 34.5)
    assert "rolling_friction = 0.2997" in note and "33.46° against 34.5°" in note
    assert "restitution" not in note  # a fixed factor is not an edge
    inside = {"params": {**on_edge["params"], "rolling_friction": 0.2}}
    assert edge_note(inside, bounds, {}, 34.5) == ""


def test_one_unlucky_sinking_run_does_not_close_the_cohesion_range():
    """Sinking is chance near the ceiling (1 % of a twin's truth runs at k = 1100 sank): the ceiling
    is where at least a fifth of the runs at and above a sunk k sank."""
    from cotcal.calibrate.surrogate import cohesion_ceiling

    bounds = {"cohesion_energy_density": (0.0, 1500.0)}
    ok = [{"cohesion_energy_density": k, "status": "ok"} for k in range(900, 1200, 3)]
    sank = {"status": "failed", "reason": "MeasurementError: spheres sank into each other"}
    lucky = ok + [{"cohesion_energy_density": 1000.0, **sank}]
    assert cohesion_ceiling(lucky, bounds) == 1.0
    crowded = lucky + [{"cohesion_energy_density": 1250.0 + i, **sank} for i in range(5)] + [
        {"cohesion_energy_density": 1260.0, "status": "ok"}]
    assert cohesion_ceiling(crowded, bounds) == pytest.approx(0.98 * 1250.0 / 1500.0)
    assert cohesion_ceiling(crowded, {"cohesion_energy_density": (0.0, 0.0)}) == 1.0
