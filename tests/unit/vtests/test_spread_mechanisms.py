"""The two mechanism checks of the spread machine, on synthetic run records."""

import math

import pytest

from cotcal.config import load_case
from cotcal.vtests import spread_mechanisms


@pytest.fixture(scope="module")
def case():
    from tests.conftest import ROOT

    return load_case(ROOT / "cases" / "cotton.toml")


def _runs(rates: dict[str, list[float]]) -> list[dict]:
    return [{"status": "ok", "labels": {"condition": name, "replicate": k},
             "responses": {"discharge_rate_kg_s": r, "belt_layers_weighted": 3 * r}}
            for name, rs in rates.items() for k, r in enumerate(rs)]


def test_frequency_and_baffle_pairs_from_the_case(case):
    test = case.tests.spread
    runs = _runs({"test1": [0.20, 0.22], "test2": [0.26, 0.28], "test3": [0.25, 0.27],
                  "test4": [0.31, 0.33]})
    out = spread_mechanisms.mechanisms(test, runs, friction=0.37)
    freq = {m["baffle_deg"]: m for m in out["frequency"]}
    assert set(freq) == {15.0, 13.0}
    assert freq[15.0]["simulated_rate_ratio"] == pytest.approx(0.27 / 0.21)
    pm = freq[15.0]["conditions"]["test2"]["point_mass"]
    assert pm["throw_number"] == pytest.approx(7.245 * math.sin(math.radians(30)), rel=1e-3)
    assert pm["regime"] == "flight past the first flight-time resonance"
    baffle = {m["frequency_hz"]: m for m in out["baffle"]}
    b25 = baffle[25.0]
    gap13 = b25["conditions"]["test3"]["opening_m"]
    gap15 = b25["conditions"]["test1"]["opening_m"]
    # the angle convention: 15° narrows the opening by gate_length · (sin 15° − sin 13°)
    assert gap13 - gap15 == pytest.approx(
        test.gate_length * (math.sin(math.radians(15)) - math.sin(math.radians(13))))
    assert b25["opening_ratio"] == pytest.approx(gap15 / gap13)
    assert "opening" in b25["line"] and "kg/s" in b25["line"]
