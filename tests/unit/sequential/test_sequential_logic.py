"""Logic of the sequential strategy with a known response surface in place of LIGGGHTS.

Only the loop is tested here (allowed: a fake response function for the strategy's control flow);
tests/integration/test_sequential_smoke.py runs it on real LIGGGHTS.
"""

from __future__ import annotations

import numpy as np
import pytest

from cotcal.calibrate_sequential import FACTORS, SequentialSettings, run_sequential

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


def test_reaches_and_verifies_target_within_budget(tmp_path):
    evaluate, calls = make_evaluator(scale=1.0, noise=1.0)
    settings = SequentialSettings(target=35.0, bounds=BOUNDS, n_initial=10, batch_size=2,
                                  verify_replicates=4, max_runs=40)
    summary = run_sequential(tmp_path, evaluate, settings)
    assert summary["status"] == "verified", summary
    assert summary["runs"]["total"] <= 40
    assert summary["verification"]["rel_error_pct"] <= 2.0
    fam = summary["family"]
    assert fam["n_consistent"] > 0
    for f in FACTORS:
        lo, hi = fam["credible_range_5_95"][f]
        assert BOUNDS[f][0] <= lo <= hi <= BOUNDS[f][1]
    assert (tmp_path / "runs.csv").exists() and (tmp_path / "sequential.png").exists()
    assert max(calls[1:]) <= 4  # batches of 2, verification of 4


def test_unreachable_target_is_reported_with_evidence(tmp_path):
    evaluate, _ = make_evaluator(scale=0.5, noise=0.5)  # peaks near 22°
    settings = SequentialSettings(target=47.46, bounds=BOUNDS, n_initial=10, max_runs=40)
    summary = run_sequential(tmp_path, evaluate, settings)
    assert summary["status"] == "target_unreachable"
    assert summary["evidence"]["max_upper_bound_deg"] < 47.46
    assert "out of reach" in summary["message"]
    assert summary["runs"]["total"] <= 40
    # never a parameter outside the box
    params = summary["solution"]["params"]
    for f in FACTORS:
        assert BOUNDS[f][0] <= params[f] <= BOUNDS[f][1]


def test_noise_is_estimated(tmp_path):
    evaluate, _ = make_evaluator(scale=1.0, noise=2.0, seed=3)
    settings = SequentialSettings(target=35.0, bounds=BOUNDS, n_initial=12, max_runs=24,
                                  tolerance_pct=0.1)
    summary = run_sequential(tmp_path, evaluate, settings)
    assert summary["evidence"]["noise_sd_deg"] == pytest.approx(2.0, rel=0.6)
