"""Stage logic of `cotcal calibrate repose` with a FAKE response in place of LIGGGHTS.

The fake is a pure-python polynomial of the four factors plus seeded noise; it exercises the
screening bounds, the steepest-ascent choice, the Box–Behnken levels and seeds, the fit/inversion,
the unreachable-target path and the stage files. The real path is covered by
tests/integration/test_repose_smoke.py.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from cotcal.calibrate.bbd import bbd_levels, shared_seed_effect
from cotcal.calibrate.context import SEED_STRIDE, STAGES
from cotcal.calibrate.evaluator import FACTORS, RESPONSE
from cotcal.calibrate.paper import run_calibration, stage_run_counts
from cotcal.calibrate.screening import screen_bounds
from cotcal.calibrate.verification import replicates_needed
from cotcal.config import load_case
from cotcal.errors import ConfigError
from tests.conftest import ROOT

CASE = ROOT / "cases" / "cotton.toml"
SMALL = ["tests.repose.replicates=3", "tests.repose.verify_replicates=12",
         "tests.repose.screen_cohesion=[0.0, 300.0, 600.0, 900.0, 1200.0]"]
NOISE = 1.5


def fake(cap: float = math.inf, fail_above: float = 1100.0):
    """A response surface like the measured one: 0 without cohesion, rising with k."""
    calls: list[tuple[str, int]] = []

    def evaluate(stage, rows):
        calls.append((stage, len(rows)))
        out = []
        for row in rows:
            e, mur, mus, k = (row[f] for f in FACTORS)
            y = (60 * (k / 1000) - 25 * (e - 0.45) + 80 * (mur - 0.15) + 6 * (mus - 0.8)
                 - 12 * (k / 1000 - 0.8) ** 2 + 5 * (e - 0.45) * (k / 1000))
            rng = np.random.default_rng(int(row["replicate"]) * 104729 + int(k * 10)
                                        + int(e * 1e4))
            y = float(min(max(y + rng.normal(0, NOISE), 0.0), cap))
            failed = k > fail_above
            out.append({**row, RESPONSE: math.nan if failed else y,
                        "status": "failed" if failed else "ok",
                        "reason": "MeasurementError: spheres sank" if failed else "",
                        "wall_s": 0.5, "cached": False, "run_dir": "runs/fake",
                        "heap_formed": int(y > 0), "retained_in_funnel": 0,
                        "max_overlap_ratio": 0.1})
        return out

    evaluate.calls = calls
    return evaluate


@pytest.fixture
def case():
    return load_case(CASE, SMALL)


def test_full_campaign_with_a_reachable_target(case, tmp_path):
    summary = run_calibration(case, tmp_path, evaluate=fake())
    assert summary["status"] == "ok"
    for stage in ("screen", "ascent", "bbd", "verify"):
        for name in ("runs.csv", "points.csv", "summary.json", f"{stage}.png"):
            assert (tmp_path / stage / name).exists(), (stage, name)
    for name in ("summary.json", "anova.csv", "rsm.png", "pred_vs_actual.png"):
        assert (tmp_path / "fit" / name).exists(), name
    runs = pd.read_csv(tmp_path / "bbd" / "runs.csv")
    points = pd.read_csv(tmp_path / "bbd" / "points.csv")
    assert len(points) == 29 and len(runs) == 29 * 3
    assert {"gamma_eq_26mm", "gamma_eq_50mm", "sd_deg", "n_ok"} <= set(points.columns)
    # one row per simulation; the five centre points have 5 × 3 distinct seeds
    centre = runs[runs["kind"] == "centre"]
    assert len(centre) == 15 and centre["replicate"].nunique() == 15
    # every Box–Behnken point has its own seeds (a shared seed set would shift the whole surface)
    assert runs["replicate"].nunique() == len(runs)
    # ... and the ascent, with common seeds, measured how much a seed carries across settings
    shared = summary["noise_floor"]["shared_seed_effect"]
    assert 0.0 <= shared["icc"] <= 1.0 and shared["n_groups"] == 3 and shared["n_seeds"] == 3
    fit = json.loads((tmp_path / "fit" / "summary.json").read_text())
    assert fit["r2"] > 0.9
    params = fit["solution"]["params"]
    lows = {f: min(v) for f, v in fit["coding"].items()}
    highs = {f: max(v) for f, v in fit["coding"].items()}
    assert all(lows[f] - 1e-9 <= params[f] <= highs[f] + 1e-9 for f in FACTORS)
    ver = summary["verification"]
    assert ver["rel_error_pct"] < 3.0 and ver["within_tolerance"]
    assert not ver["best_reachable_only"]
    # verification sized for a ±1.5 % interval (half the tolerance) from the noise floor, at least
    # the case's 12 runs
    needed = summary["noise_floor"]["replicates_needed"]["1.5pct_of_target"]
    assert ver["n_ok"] == max(12, needed) and ver["sized_by"].startswith("noise floor" if needed > 12 else "case")
    # noise floor from 15 centre runs ~ the fake's 1.5°
    noise = summary["noise_floor"]
    assert noise["n_runs"] == 15 and noise["sd_deg"] == pytest.approx(NOISE, rel=0.5)
    card = json.loads((tmp_path / "material-card.json").read_text())
    assert card["status"] == "calibrated"
    rr = card["pairs"]["residue-residue"]
    assert rr["cohesion_energy_density"]["value"] == params["cohesion_energy_density"]
    gamma = rr["edem_equivalent_surface_energy"]["gamma_J_m2"]
    assert gamma["1.5pi"]["30mm"] == pytest.approx(2 * gamma["3pi"]["30mm"])
    assert card["pairs"]["residue-steel"]["restitution"] == 0.364
    assert summary["calibrated"]["residue-residue.cohesion_energy_density"] == \
        params["cohesion_energy_density"]


def test_screen_bounds_read_like_the_papers_table_6():
    """Table 6 (γ × 1000 as k): favourable 0/31.07/60.55 at 0/500/1000, unfavourable
    37.54/48.06/61.08 at 2000/2500/3000 → range 500–2500 (paper: 0.5–2.5 J/m²)."""
    rows = []
    for k, fav in ((0, 0.0), (500, 31.07), (1000, 60.55), (2000, 75.0), (2500, 78.0),
                   (3000, 80.0)):
        rows.append({"series": "favourable", "cohesion_energy_density": k,
                     RESPONSE: fav, "n_ok": 10, "n_failed": 0})
    for k, unf in ((0, 0.0), (500, 5.0), (1000, 15.0), (2000, 37.54), (2500, 48.06),
                   (3000, 61.08)):
        rows.append({"series": "unfavourable", "cohesion_energy_density": k,
                     RESPONSE: unf, "n_ok": 10, "n_failed": 0})
    bounds = screen_bounds(pd.DataFrame(rows), 47.46, (0, 3000))
    assert (bounds["low"], bounds["high"]) == (500.0, 2500.0)
    assert bounds["usable_max"] == 3000.0 and bounds["notes"] == []


def test_failed_runs_cap_the_usable_cohesion():
    rows = []
    for k, fav, unf, failed in ((0, 0, 0, 0), (400, 30, 10, 0), (800, 50, 40, 1),
                                (1200, 60, 45, 3), (1400, 0, 0, 10)):
        for series, y in (("favourable", fav), ("unfavourable", unf)):
            rows.append({"series": series, "cohesion_energy_density": k, RESPONSE: y,
                         "n_ok": 10 - failed, "n_failed": failed})
    bounds = screen_bounds(pd.DataFrame(rows), 47.46, (0, 1400))
    # 1200: 6 of 20 runs failed (> 20 %): past the usable range
    assert bounds["usable_max"] == 800.0
    assert (bounds["low"], bounds["high"]) == (400.0, 800.0)
    assert not bounds["unfavourable_reaches_target"]
    assert "usable ceiling" in bounds["notes"][0]


def test_ascent_keeps_the_step_nearest_the_target_like_table_8(case, tmp_path):
    """Played back Table 8's angles: the smallest relative error is step 6 (11.31 %)."""
    table8 = [0, 0, 20.35, 27.99, 37.17, 52.83, 60.96, 65.39, 68.68, 71.28, 75.94]
    base = fake()

    def evaluate(stage, rows):
        out = base(stage, rows)
        if stage == "ascent":
            for row in out:
                row[RESPONSE] = table8[row["point"] - 1]
                row["status"] = "ok"
        return out

    test_case = load_case(CASE, [*SMALL, "tests.repose.ascent_steps=10"])
    run_calibration(test_case, tmp_path, evaluate=evaluate, stage="screen", plots=False)
    summary = run_calibration(test_case, tmp_path, evaluate=evaluate, stage="ascent",
                                    plots=False)
    ascent = json.loads((tmp_path / "ascent" / "summary.json").read_text())
    assert ascent["best_step"] == 6
    assert ascent["best"]["rel_err_pct"] == pytest.approx(11.31, abs=0.01)
    assert summary["status"] == "incomplete"
    path = pd.read_csv(tmp_path / "ascent" / "points.csv")
    # from the unfavourable corner to the favourable one, evenly (paper: 0.75 → 0.15 etc.)
    assert path["restitution"].iloc[0] == 0.75 and path["restitution"].iloc[-1] == 0.15
    assert path["rolling_friction"].iloc[0] == 0.10 and path["rolling_friction"].iloc[-1] == 0.2
    assert np.allclose(np.diff(path["static_friction"]), 0.072)


def test_bbd_levels_are_the_neighbouring_steps_like_table_9():
    steps = [{"step": i + 1, "restitution": 0.75 - 0.06 * i, "rolling_friction": 0.10 + 0.01 * i,
              "static_friction": 0.44 + 0.075 * i, "cohesion_energy_density": 500 + 200 * i}
             for i in range(11)]
    levels, centre, note = bbd_levels(steps, 6)
    assert centre == 6 and note == ""
    assert levels["restitution"] == pytest.approx((0.51, 0.39))       # Table 9: −1 0.51, +1 0.39
    assert levels["rolling_friction"] == pytest.approx((0.14, 0.16))
    assert levels["static_friction"] == pytest.approx((0.74, 0.89))
    assert levels["cohesion_energy_density"] == pytest.approx((1300, 1700))
    levels, centre, note = bbd_levels(steps, 11)
    assert centre == 10 and "end of the path" in note
    assert levels["cohesion_energy_density"] == pytest.approx((2100, 2500))  # steps 9 and 11


def test_unreachable_target_is_reported_with_evidence_and_no_invented_solution(case, tmp_path):
    summary = run_calibration(case, tmp_path, evaluate=fake(cap=35.0), plots=False)
    assert summary["status"] == "target_unreachable"
    fit = summary["fit"]
    assert fit["solution"] is None and fit["best_reachable"] is not None
    low, high = fit["evidence"]["reachable_in_box_deg"]
    assert high < 47.46
    assert "outside what the response surface reaches" in fit["message"]
    assert fit["evidence"]["ascent_max_mean_deg"] <= 35.0
    assert summary["calibrated"] == {}
    assert summary["verification"]["best_reachable_only"] is True
    card = json.loads((tmp_path / "material-card.json").read_text())
    assert card["status"] == "best_reachable_not_calibrated"
    assert card["evidence"]["reachable_in_box_deg"][1] == pytest.approx(high)
    assert any("No solution is invented" in w for w in summary["warnings"])


def test_stages_need_their_predecessors(case, tmp_path):
    with pytest.raises(ConfigError, match="needs the screen stage"):
        run_calibration(case, tmp_path, evaluate=fake(), stage="ascent")
    with pytest.raises(ConfigError, match="--stage 'nope'"):
        run_calibration(case, tmp_path, evaluate=fake(), stage="nope")


def test_stage_by_stage_equals_all_and_flags_changed_settings(case, tmp_path):
    all_at_once = run_calibration(case, tmp_path / "a", evaluate=fake(), plots=False)
    for stage in STAGES:
        by_stage = run_calibration(case, tmp_path / "b", evaluate=fake(), stage=stage,
                                       plots=False)
    assert by_stage["status"] == all_at_once["status"] == "ok"
    assert by_stage["fit"]["solution"] == all_at_once["fit"]["solution"]
    changed = run_calibration(case, tmp_path / "b", evaluate=fake(), stage="ascent",
                                  replicates=4, plots=False)
    assert any("different settings" in w for w in changed["warnings"])


def test_replicates_needed_is_the_smallest_n():
    sd, half = 10.0, 0.03 * 47.46
    n = replicates_needed(sd, half, 0.95)
    assert stats.t.ppf(0.975, n - 1) * sd / math.sqrt(n) <= half
    assert stats.t.ppf(0.975, n - 2) * sd / math.sqrt(n - 1) > half
    assert 180 < n < 210   # ≈ (1.96 · 10 / 1.42)²
    assert replicates_needed(math.nan, 1.0, 0.95) is None
    assert replicates_needed(0.0, 1.0, 0.95) == 1


def test_stage_run_counts(case):
    counts = stage_run_counts(case)
    assert counts == {"screen": 2 * 5 * 3, "ascent": 11 * 3, "bbd": 29 * 3, "verify": 12}


def test_verification_is_sized_by_the_noise_floor(tmp_path):
    noisy = load_case(CASE, [*SMALL, "tests.repose.max_verify_replicates=30"])
    global NOISE
    saved, NOISE = NOISE, 6.0
    try:
        summary = run_calibration(noisy, tmp_path, evaluate=fake(), plots=False)
    finally:
        NOISE = saved
    verify = json.loads((tmp_path / "verify" / "summary.json").read_text())
    assert summary["noise_floor"]["replicates_needed"]["3pct_of_target"] > 30
    assert verify["n_requested"] == 30 and "noise floor" in verify["sized_by"]


def test_shared_seed_effect_recovers_a_known_intraclass_correlation():
    rng = np.random.default_rng(3)
    n_steps, n_seeds, seed_sd, noise_sd = 6, 400, 6.0, 8.0
    seed_effect = rng.normal(0, seed_sd, n_seeds)
    rows = [{"step": s, "replicate": r, "status": "ok",
             RESPONSE: 40 + 2 * s + seed_effect[r] + rng.normal(0, noise_sd)}
            for s in range(n_steps) for r in range(n_seeds)]
    out = shared_seed_effect(pd.DataFrame(rows), "step")
    assert out["icc"] == pytest.approx(36 / (36 + 64), abs=0.06)
    assert out["seed_sd_deg"] == pytest.approx(seed_sd, rel=0.12)
    # independent seeds: no shared part
    rows = [{**row, RESPONSE: 40 + rng.normal(0, noise_sd)} for row in rows]
    assert shared_seed_effect(pd.DataFrame(rows), "step")["icc"] < 0.03


def test_campaign_seed_selects_a_disjoint_set_of_insertion_seeds(case, tmp_path):
    run_calibration(case, tmp_path / "s0", evaluate=fake(), stage="screen", plots=False)
    run_calibration(case, tmp_path / "s1", evaluate=fake(), stage="screen", seed=1, plots=False)
    s0 = set(pd.read_csv(tmp_path / "s0" / "screen" / "runs.csv")["replicate"])
    s1 = set(pd.read_csv(tmp_path / "s1" / "screen" / "runs.csv")["replicate"])
    assert s0 == {0, 1, 2} and s1 == {SEED_STRIDE + r for r in (0, 1, 2)}
    with pytest.raises(ConfigError, match="--seed"):
        run_calibration(case, tmp_path / "s2", evaluate=fake(), stage="screen", seed=10)


def test_replicates_beyond_a_seed_block_are_refused(case, tmp_path):
    with pytest.raises(ConfigError, match="block of insertion seeds"):
        run_calibration(case, tmp_path, evaluate=fake(), replicates=2000)


def test_shared_seed_effect_drops_a_seed_with_a_failed_run_not_the_setting():
    rng = np.random.default_rng(4)
    rows = [{"step": s, "replicate": r, "status": "ok", RESPONSE: 40 + s + rng.normal(0, 5)}
            for s in range(3) for r in range(8)]
    rows[5] = {**rows[5], "status": "failed", RESPONSE: math.nan}
    out = shared_seed_effect(pd.DataFrame(rows), "step")
    assert out["n_groups"] == 3 and out["n_seeds"] == 7 and math.isfinite(out["icc"])


def _biased_verification(offset_deg: float):
    """The fake surface, but every verification run reads ``offset_deg`` off: the fit's solution
    is then wrong by that much, as a real campaign's can be."""
    inner = fake()

    def evaluate(stage, rows):
        out = inner(stage, rows)
        if stage == "verify":
            out = [{**r, RESPONSE: r[RESPONSE] + offset_deg} for r in out]
        return out

    return evaluate


def test_a_missed_verification_is_not_ok(case, tmp_path):
    """Held-out check #16.1: a verification outside tolerance must not report success."""
    summary = run_calibration(case, tmp_path, evaluate=_biased_verification(-3.0), plots=False)
    ver = summary["verification"]
    assert ver["rel_error_pct"] > ver["tolerance_pct"] and not ver["within_tolerance"]
    assert summary["status"] == "not_verified"
    assert summary["report_rows"]["status"] == "not_verified"
    card = json.loads((tmp_path / "material-card.json").read_text())
    assert card["status"] == "calibrated_not_verified"
    assert card["verification"]["verified"] is False
    # the (flagged) values are still handed on: they are the best estimate there is
    assert summary["calibrated"]


def test_a_hit_verification_is_ok_and_verified(case, tmp_path):
    summary = run_calibration(case, tmp_path, evaluate=fake(), plots=False)
    assert summary["status"] == "ok" and summary["verification"]["within_tolerance"]
    card = json.loads((tmp_path / "material-card.json").read_text())
    assert card["status"] == "calibrated" and card["verification"]["verified"] is True
