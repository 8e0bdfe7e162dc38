"""The point-mass conveying estimate against what is exact for it."""

import math

import pytest

from cotcal.analysis import conveying
from cotcal.analysis.conveying import FIRST_FLIGHT_RESONANCE

FAST = {"steps_per_cycle": 500, "cycles": 10, "settle_cycles": 6}


def conveying_estimate(*args, **kw):
    return conveying.conveying_estimate(*args, **{**FAST, **kw})


def test_no_motion_when_friction_holds_the_block():
    # Γ_h = A ω² cos β / g below μ (1 − Γ_v): the block sticks to the floor, never slides or flies
    est = conveying_estimate(5.0, 0.002, 20.0, 0.8)
    assert est.throw_number < 1 and est.rest_fraction == pytest.approx(1.0)
    assert est.velocity_m_s == pytest.approx(0.0, abs=1e-6)


def test_flight_starts_at_throw_number_one():
    below = conveying_estimate(25.0, 0.002, 10.0, 0.37)   # Γ_v 0.87
    above = conveying_estimate(25.0, 0.002, 15.0, 0.37)   # Γ_v 1.30
    assert below.flight_fraction == 0.0 and below.regime.startswith("rest-slide")
    assert above.flight_fraction > 0.2 and above.regime.startswith("flight, landing")


def test_frictionless_floor_conveys_nothing():
    # with μ = 0 no horizontal force ever acts: the block keeps its start velocity (0)
    est = conveying_estimate(25.0, 0.002, 30.0, 0.0)
    assert est.velocity_m_s == pytest.approx(0.0, abs=1e-9)


def test_speed_bounded_by_the_floor_speed_and_converged_in_dt():
    est = conveying_estimate(25.0, 0.002, 30.0, 0.37)
    peak = 0.002 * math.cos(math.radians(30)) * 2 * math.pi * 25
    assert 0 < est.velocity_m_s < peak
    fine = conveying_estimate(25.0, 0.002, 30.0, 0.37, steps_per_cycle=2000)
    assert fine.velocity_m_s == pytest.approx(est.velocity_m_s, rel=5e-3)


def test_regime_past_the_first_resonance():
    assert FIRST_FLIGHT_RESONANCE == pytest.approx(3.297, abs=1e-3)
    est = conveying_estimate(30.0, 0.002, 30.0, 0.37)     # Γ_v 3.62
    assert est.regime == "flight past the first flight-time resonance"


def test_bad_input():
    with pytest.raises(ValueError):
        conveying_estimate(0.0, 0.002, 30.0, 0.37)
