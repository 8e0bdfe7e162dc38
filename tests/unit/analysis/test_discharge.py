"""The funnel's discharge from a count over time: crossings on arrays with known answers, and
the repose test's parse of a real LIGGGHTS log (tests/data/liggghts/log.3.8.repose-discharge.1:
a sesbania funnel run, 1158 spheres, discharge_interval 0.005 s)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cotcal.analysis.discharge import crossing_time, funnel_discharge
from cotcal.parsers.log import read_log
from tests.conftest import DATA


def test_a_linear_drain_crosses_where_the_line_does():
    t = np.linspace(0.0, 1.0, 11)
    left = 100.0 * (1.0 - t)  # 100 particles, out at a constant rate in 1 s
    assert crossing_time(t, left, 5.0) == pytest.approx(0.95)
    assert crossing_time(t, left, 100.0) == 0.0
    out = funnel_discharge(t, left, 100, mass_g=10.0)
    assert out["discharge_time_s"] == pytest.approx(0.95)
    assert out["discharge_rate_g_s"] == pytest.approx(10.0)  # 6 g in 0.6 s


def test_a_funnel_that_never_drains_has_no_discharge_time():
    t = np.linspace(0.0, 1.0, 11)
    out = funnel_discharge(t, np.full(11, 60.0), 100, mass_g=10.0)
    assert math.isnan(out["discharge_time_s"]) and math.isnan(out["discharge_rate_g_s"])


def test_the_repose_test_reads_the_discharge_from_a_real_log():
    from cotcal.vtests.repose_measure import _discharge

    log = read_log(DATA / "liggghts" / "log.3.8.repose-discharge.1")
    warnings: list[str] = []
    out = _discharge(log, 1158, {"dt": 4.64421476035794e-05, "sample_mass_g": 13.0097}, warnings)
    # the run's own result.json: 0.42513 s, 36.486 g/s
    assert out["discharge_time_s"] == pytest.approx(0.42513, abs=1e-5)
    assert out["discharge_rate_g_s"] == pytest.approx(36.486, abs=1e-3)
    assert warnings == []


def test_a_discharge_target_needs_the_count_in_the_deck():
    from cotcal.config import case_with, load_case
    from cotcal.errors import ConfigError
    from cotcal.vtests.repose import make_point
    from tests.conftest import ROOT

    case = load_case(ROOT / "cases" / "sesbania.toml")
    deck = make_point(
        case, {"restitution": 0.168, "static_friction": 0.339, "rolling_friction": 0.083,
               "cohesion_energy_density": 0.0}, phase="t").files["in.liggghts"]
    assert "variable        nfunnel equal count(all,above_outlet)" in deck
    with pytest.raises(ConfigError, match="discharge_interval"):
        case_with(case, {"tests.repose.discharge_interval": None}, source="test")
