"""The roll test against physics, with the real LIGGGHTS binary.

(a) Flat floor: a sphere started rolling without slip at v0 (vx = v0, ωy = v0/R) must stop after
    0.7 v0² / (μr g) — a constant rolling-resistance torque μr R N. The notes measured −1.2 % for
    epsd2; this also proves the wall fix really applies the rolling model (without it the sphere
    would never stop). Every rolling model the deck can write is run once.
(b) Ramp: the simulated L' is well below the paper's Eq. (12), which ignores the corner impact;
    the sphere rolls (does not slide) down the ramp with the stalk plate's μs.
"""

from __future__ import annotations

import math

import pytest

from cotcal.analysis.rolling import eq12_distance, flat_stop_distance
from cotcal.config import load_case
from cotcal.pipeline import LocalExecutor, run_points
from cotcal.runner import RunnerSettings
from cotcal.vtests import roll
from tests.conftest import ROOT

pytestmark = pytest.mark.liggghts

V0 = 0.3  # m/s, about the speed the sphere reaches the floor with


@pytest.fixture(scope="module")
def case():
    return load_case(ROOT / "cases" / "cotton.toml")


def _run(specs, tmp_path, exe):
    batch = run_points(specs, tmp_path, RunnerSettings(exe), executor=LocalExecutor(1),
                       progress=False)
    assert batch.n_failed == 0, [r.get("reason") for r in batch.results]
    return batch.results


@pytest.mark.parametrize("model", ["epsd2", "cdt", "epsd", "epsd3"])
def test_flat_floor_stopping_distance(case, model, tmp_path, liggghts_executable):
    setup = case.tests.roll.setups[0]
    # epsd/epsd3 with zero viscous rolling damping reduce to the same constant torque
    values = (0.15, 0.2) if model == "epsd2" else (0.2,)
    specs = [roll.make_point(case, setup, mu, "check", flat_speed=V0, rolling_model=model,
                             max_time=1.0) for mu in values]
    for mu, result in zip(values, _run(specs, tmp_path, liggghts_executable), strict=True):
        expected = flat_stop_distance(V0, mu, case.tests.roll.gravity) * 1e3
        simulated = result["responses"]["rolling_distance_mm"]
        assert simulated == pytest.approx(expected, rel=0.03), (model, mu, simulated, expected)


def test_ramp_rolls_short_of_eq12(case, tmp_path, liggghts_executable):
    test = case.tests.roll
    setup = test.setups[0]  # residue on stalk: mu_s = 0.632, rolls without sliding
    mu = 0.2
    (result,) = _run([roll.make_point(case, setup, mu, "check")], tmp_path, liggghts_executable)
    simulated = result["responses"]["rolling_distance_mm"]
    closed_form = eq12_distance(test.release_distance, math.radians(test.slope_angle_deg), mu) * 1e3
    deviation = (simulated - closed_form) / closed_form
    # measured −37 % (the corner impact costs 31–39 % of the kinetic energy); Eq. (12) is a
    # reference, not a target
    assert -0.45 < deviation < -0.25, (simulated, closed_form)
    assert result["responses"]["ramp_rolling_ratio"] == pytest.approx(1.0, abs=0.03)
    assert not any("slid" in w for w in result["warnings"])
