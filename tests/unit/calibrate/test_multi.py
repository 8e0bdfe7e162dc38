"""Several responses at once: the joint family, identification per factor and the point
verification on synthetic arrays with known answers, and the loop's control flow with a known
two-response surface in place of LIGGGHTS (tests/integration/test_calibrate_case.py runs it on
real LIGGGHTS)."""

from __future__ import annotations

import numpy as np
import pytest

from cotcal.calibrate.multi import MultiSettings, run_multi
from cotcal.calibrate.multi_family import factor_ranges, joint_implausibility, verification_look
from cotcal.calibrate.targets import FactorSpace, TargetSpec

A, B = "pairs.a-a.static_friction", "tests.custom.t.values.height"
SPACE = FactorSpace((A, B), {A: (0.0, 1.0), B: (10.0, 20.0)})


def test_the_joint_implausibility_is_the_worst_target():
    means = np.array([[1.0, 1.0, 3.0], [5.0, 9.0, 5.0]])
    sds = np.ones((2, 3))
    # target 1: 1 ± 0.5, target 2: 5 ± 1 (exact emulator: I = excess over the band / sd)
    i = joint_implausibility(means, sds, [1.0, 5.0], [0.5, 1.0], [0.0, 0.0])
    assert i == pytest.approx([0.0, 3.0, 1.5], abs=1e-5)


def test_a_factor_spread_over_most_of_its_box_is_not_identified():
    rng = np.random.default_rng(0)
    members = np.column_stack([rng.uniform(0, 1, 2000), rng.uniform(14.0, 16.0, 2000)])
    out = factor_ranges(members, SPACE.keys, SPACE.bounds)
    assert out["identified"] == {A: False, B: True}
    assert out["range_fraction_of_box"][A] == pytest.approx(0.9, abs=0.03)
    assert out["credible_range_5_95"][B] == pytest.approx([14.1, 15.9], abs=0.05)


def _targets():
    return [TargetSpec("angle", "t", "angle_deg", 30.0, 1.0), TargetSpec("density", "u", "rho", 700.0, 7.0)]


def test_verification_confirms_only_when_every_interval_is_inside_its_band():
    angle_in = 30 + np.array([-0.2, 0.1, 0.0, 0.2, -0.1])
    density_in = 700 + np.array([1.0, -1.0, 0.5, -0.5, 0.0])
    look = verification_look([angle_in, density_in], _targets(), 0.95)
    assert look["outcome"] == "confirmed"
    assert look["targets"]["angle"]["inside"] and look["targets"]["density"]["inside"]
    # the density off by 20 kg/m³ (its band is ±7): rejected though the angle is perfect
    look = verification_look([angle_in, density_in + 20], _targets(), 0.95)
    assert look["outcome"] == "rejected" and look["targets"]["density"]["outside"]
    # scattered angles: undecided; the runs it needs follow from its sd and its margin
    wide = 30 + np.array([-2.0, 2.0, -1.0, 1.0])
    look = verification_look([wide, density_in[:4]], _targets(), 0.95)
    assert look["outcome"] == "continue" and look["runs_needed"] > 4
    # a mean outside its band cannot be confirmed by more runs: no count is given
    look = verification_look([wide + 1.5, density_in[:4]], _targets(), 0.95)
    assert look["outcome"] == "continue" and look["runs_needed"] is None


def make_evaluator(noise: float, seed: int = 0):
    """Angle set mostly by A, density by B (each response alone leaves the other factor free)."""
    rng = np.random.default_rng(seed)

    def evaluate(stage, rows):
        out = []
        for r in rows:
            a, b = r[A], (r[B] - 10) / 10
            out.append({**r, "angle": 20 + 20 * a + 2 * b + rng.normal(0, noise),
                        "density": 760 - 100 * b - 10 * a + rng.normal(0, noise), "status": "ok"})
        return out

    return evaluate


def test_the_loop_verifies_and_identifies_both_factors(tmp_path):
    # truth a = 0.5, b = 0.5: angle 31, density 705
    targets = (TargetSpec("angle", "t", "angle_deg", 31.0, 0.6), TargetSpec("density", "u", "rho", 705.0, 3.0))
    settings = MultiSettings(space=SPACE, targets=targets, replicates=2, max_runs=40, n_initial=6,
                             verify_chunk=4, max_verify=30, n_candidates=512)
    summary = run_multi(tmp_path, make_evaluator(noise=0.3), settings)
    assert summary["status"] == "verified", summary["message"]
    ver = summary["verification"]
    assert ver["outcome"] == "confirmed"
    assert all(v["inside"] for v in ver["targets"].values())
    fam = summary["family"]
    assert fam["identified"] == {A: True, B: True}
    lo, hi = fam["credible_range_5_95"][A]
    assert lo <= 0.5 <= hi
    lo, hi = fam["credible_range_5_95"][B]
    assert lo <= 15.0 <= hi
    # each response alone leaves one factor free: the second response is what identifies it
    assert not fam["by_target"]["angle"]["identified"][B]
    assert not fam["by_target"]["density"]["identified"][A]
    assert summary["calibrated"] == {"a-a.static_friction": ver["params"][A], B: ver["params"][B]}
    assert summary["runs"]["total"] <= 40 and (tmp_path / "runs.csv").exists()


def test_the_family_limit_says_when_more_runs_cannot_identify_a_factor(tmp_path):
    from cotcal.calibrate.multi_case import limit_rows

    # density ± 45 kg/m³ leaves |100 b + 10 a − 55| <= 45: b spans ~0.9 of its box whatever the
    # number of runs; the angle (± 0.6) still pins a once b is known to that band
    targets = (TargetSpec("angle", "t", "angle_deg", 31.0, 0.6),
               TargetSpec("density", "u", "rho", 705.0, 45.0))
    settings = MultiSettings(space=SPACE, targets=targets, replicates=2, max_runs=40, n_initial=6,
                             verify_chunk=4, max_verify=30, n_candidates=512)
    fam = run_multi(tmp_path, make_evaluator(noise=0.3), settings)["family"]
    limit = fam["limit"]
    assert set(limit) == {"rule", "more_runs", "exact_targets"}
    exact = limit["exact_targets"]
    assert not exact["identified"][B] and exact["range_fraction_of_box"][B] > 0.5
    assert exact["range_fraction_of_box"][B] == pytest.approx(0.81, abs=0.06)  # 5-95 % of 0.9
    assert exact["identified"][A] and limit["more_runs"]["identified"][A]
    # neither more runs nor exact targets can make the family larger than it is now
    for part in (limit["more_runs"], exact):
        for key in SPACE.keys:
            assert part["range_fraction_of_box"][key] <= fam["range_fraction_of_box"][key] + 1e-9
    rows = limit_rows(fam)
    assert rows["credible range with exact targets too (tolerances alone)"][B].startswith(
        "not identified")


def test_an_unreachable_combination_is_reported_with_its_evidence(tmp_path):
    # angle 40 needs a ≈ 1, density 750 needs b ≈ 0.2 with a ≈ 0: both at once are out of reach
    targets = (TargetSpec("angle", "t", "angle_deg", 40.0, 0.5), TargetSpec("density", "u", "rho", 760.0, 2.0))
    settings = MultiSettings(space=SPACE, targets=targets, replicates=2, max_runs=40, n_initial=6,
                             n_candidates=512)
    summary = run_multi(tmp_path, make_evaluator(noise=0.3), settings)
    assert summary["status"] == "target_unreachable"
    assert summary["evidence"]["min_worst_target_sd_distance"] > 2
    assert summary["runs"]["by_stage"].get("probe", 0) >= 1  # measured before it said so
    assert "no parameter set in the factor box" in summary["message"]


def test_a_twin_takes_its_targets_from_runs_at_the_truth():
    from cotcal.calibrate.multi_twin import truth_targets

    truth = {A: 0.5, B: 15.0}
    targets, stats = truth_targets(make_evaluator(noise=0.3), list(_targets()), truth, replicates=8, seed=1)
    angle, density = targets
    assert angle.value == pytest.approx(31.0, abs=0.5) and density.value == pytest.approx(705.0, abs=0.5)
    assert angle.value_sd == pytest.approx(stats["targets"]["angle"]["sd"] / 8**0.5)
    assert angle.tolerance == 1.0 and stats["targets"]["angle"]["precise"]
    assert stats["runs"] == 8


def test_a_truth_outside_the_box_or_not_a_factor_is_refused():
    from cotcal.calibrate.multi_twin import parse_truth
    from cotcal.config import load_case
    from cotcal.errors import ConfigError
    from tests.conftest import DATA

    case = load_case(DATA / "calibration" / "bounce.toml")
    space = FactorSpace(tuple(case.calibration["bounce"].factors),
                        {k: tuple(v) for k, v in case.calibration["bounce"].factors.items()})
    truth = parse_truth(space, ["materials.grain.density=1100"], case)
    assert truth == {"pairs.grain-steel.restitution": 0.5, "materials.grain.density": 1100.0}
    with pytest.raises(ConfigError, match=r"density = 2000 lies outside its range \[900, 1600\]"):
        parse_truth(space, ["materials.grain.density=2000"], case)
    with pytest.raises(ConfigError, match=r"--truth pairs.grain-grain.restitution: not a factor"):
        parse_truth(space, ["pairs.grain-grain.restitution=0.4"], case)
