"""The incline test against physics, with the real LIGGGHTS binary.

A rigid flat specimen on a tilting plate with Coulomb friction starts to slide at
θ = atan(μs) (paper Eq. 9). The runs use the case's own settings (2 °/s, dt = 0.1 T_R), each
≈ 1 s of wall time. Measured by hand once (residue raft on steel, μs = 0.25 / 0.65): the onset
moves by < 0.05° between 0.5 and 4 °/s and by < 0.002° when dt is halved, and sits 0.01–0.04°
below atan(μs) (the elastic creep of the stuck contacts counts towards the detection levels).
"""

from __future__ import annotations

import math

import pytest

from cotcal.config import load_case
from cotcal.pipeline import LocalExecutor, run_points
from cotcal.runner import RunnerSettings
from cotcal.vtests import incline

pytestmark = pytest.mark.liggghts

FRICTIONS = (0.25, 0.45, 0.65)


@pytest.fixture(scope="module")
def case():
    from tests.conftest import ROOT

    return load_case(ROOT / "cases" / "cotton.toml")


@pytest.fixture(scope="module")
def steel_runs(case, tmp_path_factory, liggghts_executable):
    setup = case.tests.incline.setups[1]  # residue raft on steel
    specs = [incline.make_point(case, setup, mu, "check") for mu in FRICTIONS]
    batch = run_points(specs, tmp_path_factory.mktemp("incline"), RunnerSettings(liggghts_executable),
                       executor=LocalExecutor(2), progress=False)
    assert batch.n_failed == 0, [r.get("reason") for r in batch.results]
    return batch.results


@pytest.mark.parametrize("index", range(len(FRICTIONS)), ids=[f"mu={m}" for m in FRICTIONS])
def test_slide_angle_is_atan_mu(steel_runs, index):
    mu = FRICTIONS[index]
    responses = steel_runs[index]["responses"]
    expected = math.degrees(math.atan(mu))
    assert responses["slide_angle_deg"] == pytest.approx(expected, abs=1.0), responses
    # the plain 2 mm crossing lags the onset (detector lag ∝ tilt rate^(2/3)), never leads it
    assert responses["onset_angle_deg"] < responses["threshold_angle_deg"] < expected + 1.5
    assert responses["creep_mm"] < 0.1
    assert responses["settle_speed_mm_s"] < 1e-3


def test_no_slide_below_atan_mu_is_a_measurement_failure(case, tmp_path, liggghts_executable):
    setup = case.tests.incline.setups[1]
    spec = incline.make_point(case, setup, 0.65, "check", max_angle_deg=20.0, tilt_rate_deg_s=8.0)
    batch = run_points([spec], tmp_path, RunnerSettings(liggghts_executable), progress=False)
    (result,) = batch.results
    assert result["status"] == "failed"
    assert "did not slide up to 20" in result["reason"]
    assert "raise max_angle_deg" in result["reason"]
