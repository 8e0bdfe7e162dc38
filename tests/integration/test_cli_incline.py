"""`cotcal run incline` end to end on a reduced sweep: the output contract of every campaign."""

from __future__ import annotations

import json
import math

import pandas as pd
import pytest
from typer.testing import CliRunner

from cotcal.cli import app
from cotcal.config import calibrated_overrides, load_case
from cotcal.vtests import incline
from tests.conftest import ROOT

CASE = str(ROOT / "cases" / "cotton.toml")
SMALL = ["--set", "tests.incline.setups.0.friction_sweep=[0.58, 0.63, 0.67]",
         "--set", "tests.incline.setups.1.friction_sweep=[0.23, 0.27, 0.32]"]


@pytest.mark.liggghts
def test_run_incline_output_contract(tmp_path, liggghts_executable):
    out = tmp_path / "incline"
    result = CliRunner().invoke(app, ["run", "incline", CASE, "--out", str(out), "--jobs", "2",
                                      "--no-progress", "--json", *SMALL])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    frame = pd.read_csv(out / "results.csv")
    for column in ("setup", "phase", "static_friction", "replicate", "seed", "slide_angle_deg",
                   "status", "wall_s", "run_dir"):
        assert column in frame.columns
    assert len(frame) == 3 + 3 + 2 and set(frame.status) == {"ok"}
    assert all((out / rd / "result.json").exists() for rd in frame.run_dir)
    for name, measured in (("residue-stalk", 32.81), ("residue-steel", 15.64)):
        entry = summary["setups"][name]
        assert entry["measured"] == measured
        assert entry["fit"]["r2"] > 0.999
        # θ rises with μs; a rigid raft slides at atan(μs), so the inversion is tan(θ)
        assert entry["fit"]["coefficients"]["static_friction"] > 0
        assert entry["inversion"]["extrapolated"] is False
        assert entry["calibrated"] == pytest.approx(math.tan(math.radians(measured)), abs=0.01)
        assert entry["verification"]["status"] == "ok"
        assert entry["verification"]["rel_error_pct"] < 1.0
        assert abs(entry["reference"]["deviation_pct_max"]) < 1.0
        assert (out / summary["plots"][name]).stat().st_size > 10_000
    assert set(summary["calibrated"]) == {"residue-stalk.static_friction",
                                          "residue-steel.static_friction"}


def test_max_angle_below_the_sweep_is_exit_2(tmp_path):
    result = CliRunner().invoke(app, ["run", "incline", CASE, "--out", str(tmp_path / "o"),
                                      "--set", "tests.incline.max_angle_deg=30"])
    assert result.exit_code == 2
    assert "raise max_angle_deg" in result.output and "Traceback" not in result.output
    assert not (tmp_path / "o").exists()


def test_specimen_larger_than_plate_is_rejected(tmp_path):
    result = CliRunner().invoke(app, ["plan", CASE, "incline",
                                      "--set", "tests.incline.setups.1.specimen_size=[0.3, 0.05]"])
    assert result.exit_code == 2 and "does not fit on the plate" in result.output


def test_plan_incline_time_step_from_the_specimen_spheres():
    result = CliRunner().invoke(app, ["plan", CASE, "incline", "--json"])
    assert result.exit_code == 0, result.output
    plan = json.loads(result.stdout)
    assert plan["total_runs"] == 22
    row = plan["setups"][1]
    # notes: T_R = 7.762e-3 s at R = 15 mm, ∝ R: 2.587e-3 s for the raft's 5 mm spheres
    assert row["atoms"] == 50
    assert row["rayleigh_time_s"] == pytest.approx(7.762e-3 / 3, rel=1e-3)
    assert row["timestep_s"] == pytest.approx(0.1 * 7.762e-3 / 3, rel=1e-3)


def test_deck_takes_the_case_restitution_and_the_swept_friction():
    case = load_case(CASE, ["pairs.residue-steel.restitution=0.3125"])
    spec = incline.make_point(case, case.tests.incline.setups[1], 0.27, "sweep")
    deck = spec.files["in.liggghts"]
    assert "coefficientRestitution peratomtypepair 2 0.3125 0.3125 0.3125 0.3125" in deck
    assert "coefficientFriction peratomtypepair 2 0.27 0.27 0.27 0.27" in deck
    assert len(spec.files["raft.multisphere"].splitlines()) == 50


def test_use_takes_the_drop_calibrated_restitution(tmp_path):
    (tmp_path / "summary.json").write_text(json.dumps(
        {"calibrated": {"residue-steel.restitution": 0.3125}}))
    case = load_case(CASE, calibrated_overrides([tmp_path]))
    spec = incline.make_point(case, case.tests.incline.setups[1], 0.27, "sweep")
    assert "coefficientRestitution peratomtypepair 2 0.3125" in spec.files["in.liggghts"]
