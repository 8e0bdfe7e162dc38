"""`cotcal run roll` end to end on a reduced sweep, plus the deck/plan contract of the roll test."""

from __future__ import annotations

import json

import pandas as pd
import pytest
from typer.testing import CliRunner

from cotcal.cli import app
from cotcal.config import load_case
from cotcal.vtests import roll
from tests.conftest import ROOT

CASE = str(ROOT / "cases" / "cotton.toml")
# three points each that bracket the measured distances in LIGGGHTS (45.48 mm on stalk at
# mu_r ~ 0.15, 66.75 mm on steel at ~ 0.12), so the inversion needs no extrapolation
SMALL = ["--set", "tests.roll.setups.0.rolling_sweep=[0.14, 0.15, 0.16]",
         "--set", "tests.roll.setups.1.rolling_sweep=[0.11, 0.12, 0.13]"]


@pytest.mark.liggghts
def test_run_roll_output_contract(tmp_path, liggghts_executable):
    out = tmp_path / "roll"
    result = CliRunner().invoke(app, ["run", "roll", CASE, "--out", str(out), "--jobs", "1",
                                      "--no-progress", "--json", *SMALL])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    frame = pd.read_csv(out / "results.csv")
    for column in ("setup", "phase", "rolling_friction", "replicate", "seed",
                   "rolling_distance_mm", "status", "wall_s", "run_dir"):
        assert column in frame.columns
    assert len(frame) == 3 + 3 + 2 and set(frame.status) == {"ok"}
    assert all((out / rd / "result.json").exists() for rd in frame.run_dir)
    for name in ("residue-stalk", "residue-steel"):
        entry = summary["setups"][name]
        assert entry["response"] == "rolling_distance_mm"
        # L' falls as mu_r rises
        assert entry["fit"]["coefficients"]["rolling_friction"] < 0
        assert not entry["inversion"]["extrapolated"]
        assert entry["verification"]["status"] == "ok"
        assert entry["verification"]["rel_error_pct"] < 3.0
        # Eq. (12) ignores the corner impact: the simulation rolls well short of it
        assert -45 < entry["reference"]["deviation_pct_min"] <= entry["reference"][
            "deviation_pct_max"] < -20
        assert (out / summary["plots"][name]).stat().st_size > 10_000
    assert len(list(out.glob("*.png"))) == 2
    assert set(summary["calibrated"]) == {"residue-stalk.rolling_friction",
                                          "residue-steel.rolling_friction"}
    # every sweep point rolled down the ramp (no sliding with the case's mu_s)
    assert frame.ramp_rolling_ratio.between(0.97, 1.05).all()


def test_plan_roll():
    result = CliRunner().invoke(app, ["plan", CASE, "roll", "--json"])
    assert result.exit_code == 0, result.output
    plan = json.loads(result.stdout)
    assert plan["total_runs"] == 22
    row = plan["setups"][0]
    assert row["atoms"] == 1
    assert row["rayleigh_time_s"] == pytest.approx(7.762e-3, rel=1e-3)  # notes: R = 15 mm
    assert row["timestep_s"] == pytest.approx(0.01 * 7.762e-3, rel=1e-3)


def test_deck_names_the_rolling_model_on_the_wall():
    case = load_case(CASE)
    spec = roll.make_point(case, case.tests.roll.setups[1], 0.12, "check")
    deck = spec.files["in.liggghts"]
    assert "wall/gran model hertz tangential history rolling_friction epsd2 mesh n_meshes 2 " \
           "meshes ramp floor" in deck
    assert "coefficientRestitution peratomtypepair 2 0.364" in deck  # residue-steel pair
    assert "coefficientFriction peratomtypepair 2 0.266" in deck
    assert {"ramp.stl", "floor.stl"} <= set(spec.files)
    flat = roll.make_point(case, case.tests.roll.setups[1], 0.12, "check", flat_speed=0.3)
    assert "meshes floor" in flat.files["in.liggghts"] and "ramp.stl" not in flat.files
    assert "omegay 20" in flat.files["in.liggghts"]  # 0.3 m/s / 0.015 m


def test_epsd3_deck_uses_rolling_stiffness():
    case = load_case(CASE, ["tests.roll.rolling_model=epsd3", "tests.roll.rolling_damping=0.3"])
    deck = roll.make_point(case, case.tests.roll.setups[0], 0.2, "check").files["in.liggghts"]
    assert "property/global rollingStiffness scalar 2.25" in deck
    assert "coefficientRollingViscousDamping peratomtypepair 2 0.3" in deck
    assert "property/global coeffRollingStiffness" not in deck


def test_sliding_sweep_values_are_flagged():
    case = load_case(CASE, ["pairs.residue-steel.static_friction=0.2"])
    steel = next(s for s in roll.sweep_setups(case) if s.name == "residue-steel")
    # (0.2 - (2/7) tan 30°) / (5/7) = 0.049: the whole sweep slides
    assert any("slides down the ramp for μr > 0.049" in note for note in steel.notes)
