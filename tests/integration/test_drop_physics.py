"""The drop test against physics, with the real LIGGGHTS binary.

(a) Gravity off: one impact's outgoing/incoming normal velocity ratio equals the input e (the
    model is honoured where the definition is exact).
(b) Gravity on: the rebound height is converged in the time step (halving dt changes h < 1 %).
"""

from __future__ import annotations

import pytest

from cotcal.config import load_case
from cotcal.pipeline import LocalExecutor, run_points
from cotcal.runner import RunnerSettings
from cotcal.vtests import drop

pytestmark = pytest.mark.liggghts

V_IN = 2.426  # m/s, free fall from 0.300 m


@pytest.fixture(scope="module")
def case(request):
    from tests.conftest import ROOT

    return load_case(ROOT / "cases" / "cotton.toml")


@pytest.mark.parametrize("setup_index", [0, 1], ids=["stalk-plate", "steel-plate"])
def test_zero_gravity_velocity_ratio_equals_e(case, setup_index, tmp_path, liggghts_executable):
    setup = case.tests.drop.setups[setup_index]
    values = (0.25, 0.30, 0.36)
    specs = []
    for e in values:
        spec = drop.make_point(case, setup, e, "check", gravity=0.0, initial_velocity=-V_IN,
                               start_gap=0.005, duration=0.03, timestep_fraction=0.005)
        specs.append(type(spec)(spec.test, spec.labels, spec.files, {"velocity_ratio": True}))
    batch = run_points(specs, tmp_path, RunnerSettings(liggghts_executable),
                       executor=LocalExecutor(2), progress=False)
    assert batch.n_failed == 0, [r["reason"] for r in batch.results]
    for e, result in zip(values, batch.results, strict=True):
        ratio = result["responses"]["velocity_ratio"]
        assert ratio == pytest.approx(e, rel=0.01), f"e={e}: v_out/v_in={ratio:.4f}"


def test_rebound_height_converged_in_time_step(case, tmp_path, liggghts_executable):
    setup = case.tests.drop.setups[1]
    fraction = case.tests.drop.timestep_fraction
    specs = [drop.make_point(case, setup, 0.30, "check", timestep_fraction=f)
             for f in (fraction, fraction / 2)]
    batch = run_points(specs, tmp_path, RunnerSettings(liggghts_executable),
                       executor=LocalExecutor(2), progress=False)
    assert batch.n_failed == 0
    h_dt, h_half = (r["responses"]["rebound_height_mm"] for r in batch.results)
    assert abs(h_dt - h_half) / h_half < 0.01, (h_dt, h_half)
    # the soft residue rebounds well below e²H (270 mm·0.09 = 27 mm): report, not a target
    assert h_half < 0.3**2 * 300.0
