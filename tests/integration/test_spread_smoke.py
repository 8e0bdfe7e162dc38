"""Spread test smoke run with the real LIGGGHTS: a few stalks + residues, ~2 s of physics.

A scaled-down machine (0.32 m box, 0.35 m belt running at 0.5 m/s so that material reaches the
belt end within the run), short stalks only, 10 % residues by mass (to have ~10 of them), and the
case's opt-in stalk stiffness reduction (E = 1e7 Pa). Checks:

- mass balance: every inserted atom is still there, in one of the zones; what left on the belt
  (past its end) is counted, not lost; LIGGGHTS's region counts agree with cotcal's zones;
- η: recomputed independently from final.dump with exposed_fraction equals the reported value;
- the campaign output contract on one condition × one replicate (CSV, JSON, PNG, VTU series).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from cotcal.analysis.surface import exposed_fraction
from cotcal.cli import app
from cotcal.config import load_case
from cotcal.parsers.dump import read_last_frame
from cotcal.pipeline import run_points
from cotcal.runner import RunnerSettings
from cotcal.vtests import spread, spread_machine, spread_measure

pytestmark = pytest.mark.liggghts

SMOKE = [
    "tests.spread.total_mass=0.25",
    "tests.spread.stalk_mass_fraction=0.9",
    "tests.spread.stalk_classes=[{length_range=[0.1,0.2],mass_fraction=1.0}]",
    "tests.spread.factory_size=[0.3,0.3,0.2]",
    "tests.spread.factory_gap=0.02",
    "tests.spread.box_size=[0.32,0.4,0.2]",
    "tests.spread.gate_gap=0",  # the open box: no metering gate in a 0.32 m box
    "tests.spread.trough_length=0",
    "tests.spread.gate_length=0",  # nor the material baffle, so no protocol to identify it by
    "tests.spread.identification=none",
    "tests.spread.second_value=none",
    "tests.spread.floor_height=0.10",
    "tests.spread.baffle_length=0.10",
    "tests.spread.baffle_side_height=0.05",
    "tests.spread.belt_length=0.35",
    "tests.spread.belt_speed=0.5",
    "tests.spread.skirt_height=0.08",
    "tests.spread.fill_time=0.3",
    "tests.spread.min_vibration_time=0.2",
    "tests.spread.max_vibration_time=1.6",
    "tests.spread.check_interval=0.2",
    "tests.spread.settle_time=0.2",
    "tests.spread.dump_interval=0.3",
    "tests.spread.series_interval=0.3",
    "tests.spread.stalk_youngs_modulus_scale=0.0053763",
]


@pytest.fixture(scope="module")
def smoke_case():
    from tests.conftest import ROOT

    return load_case(ROOT / "cases" / "cotton.toml", SMOKE)


@pytest.fixture(scope="module")
def smoke_run(smoke_case, liggghts_executable, tmp_path_factory):
    out = tmp_path_factory.mktemp("spread-smoke")
    cond = smoke_case.tests.spread.conditions[0]
    spec = spread.make_point(smoke_case, cond, 0, series=True)
    batch = run_points([spec], out, RunnerSettings(liggghts_executable, timeout_s=120),
                       progress=False)
    result = batch.results[0]
    assert result["status"] == "ok", (result.get("reason"), result.get("log_tail"))
    return spec, result, out / "runs" / spec.point_id


def test_mass_balance_nothing_lost_and_delivery_counted(smoke_case, smoke_run):
    spec, result, run_dir = smoke_run
    r = result["responses"]
    mix = spread.mixture(smoke_case, smoke_case.tests.spread)
    assert r["atoms_inserted"] == r["atoms_final"] == mix.atoms
    assert r["atoms_lost"] == 0
    for kind in ("stalk", "residue"):
        shares = [r[f"{kind}_{z}_pct"] for z in ("in_feeder", "on_belt", "left_belt", "spilled",
                                                 "elsewhere")]
        assert sum(shares) == pytest.approx(100.0, abs=1e-6)
        assert r[f"{kind}_elsewhere_pct"] == pytest.approx(0.0, abs=1.0)  # settled at the end
    # at 0.5 m/s most material reached the belt end: counted as delivered, never deleted
    assert r["stalk_left_belt_pct"] > 10
    assert r["residues_total"] == sum(r[f"residues_{z}"] for z in spread_machine.ZONES)
    # the deck's LIGGGHTS regions and cotcal's zones agree on the final frame
    assert r["zone_check_dev_g"] < 0.5
    assert r["stalk_mass_kg"] == pytest.approx(mix.stalk_mass, rel=0.01)  # MC clump volume
    assert r["residue_mass_g"] == pytest.approx(mix.residue_mass * 1e3, rel=1e-6)
    assert r["sim_time_s"] == pytest.approx(2.1, abs=0.3)


def test_exposed_fraction_recomputed_from_the_final_frame(smoke_run):
    spec, result, run_dir = smoke_run
    r = result["responses"]
    frame, _ = read_last_frame(run_dir / "final.dump")
    zone = spread_machine.classify(frame["x"], frame["y"], frame["z"], spec.measure_options["zones"])
    mass = spread_measure.sphere_masses(frame["mass"], frame["id_multisphere"])
    is_res = frame["type"] == 2
    belt = zone == spread_machine.ZONES.index("belt")
    total = mass[is_res].sum()
    if (is_res & belt).any():
        res = exposed_fraction(frame["x"][belt], frame["y"][belt], frame["z"][belt],
                               frame["radius"][belt], is_res[belt], mass[belt],
                               pixel=0.0025, visible_threshold=0.5)
        expected = 100 * res.exposed_mass / total
        assert r["exposed_on_belt_pct"] == pytest.approx(100 * res.fraction_by_mass)
        assert (run_dir / "top_view.png").stat().st_size > 1000
    else:
        expected = 0.0
    assert r["exposed_fraction_pct"] == pytest.approx(expected)
    assert 0.0 <= r["exposed_fraction_pct"] <= 100.0
    assert r["visible_threshold"] == 0.5


def test_series_is_paraview_readable(smoke_case, smoke_run, tmp_path):
    import meshio

    spec, _, run_dir = smoke_run
    pvd = spread_measure.write_series(run_dir, tmp_path / "series", dt=spec.measure_options["dt"])
    text = pvd.read_text()
    files = [line.split('file="')[1].split('"')[0] for line in text.splitlines()
             if "DataSet" in line]
    assert len(files) >= 5
    last = meshio.read(tmp_path / "series" / files[-1])
    assert len(last.points) == spread.mixture(smoke_case, smoke_case.tests.spread).atoms
    assert set(last.point_data) >= {"radius", "type", "mass", "clump", "velocity"}
    assert (tmp_path / "series" / "machine_belt.vtu").exists()


def _root_case():
    from tests.conftest import ROOT

    return ROOT / "cases" / "cotton.toml"


#: The contract needs six complete runs, not the smoke run's delivery: less material, less time
CONTRACT = ["tests.spread.total_mass=0.15", "tests.spread.max_vibration_time=0.8"]

CHECKS = [  # the test's checks on itself, at the one condition, 2 seeds each
    "tests.spread.sensitivity.condition=c25_15",
    "tests.spread.sensitivity.variants=[{name='no_cohesion',"
    "overrides={'pairs.residue-residue.cohesion_energy_density'=0.0}}]",
    "tests.spread.modulus_check.condition=c25_15",
    "tests.spread.modulus_check.replicates=2",
    # half as stiff as the case's check (E 3.7e7 instead of 1e8 Pa): the smaller time step costs
    # 1.9x the steps instead of 3.2x; the contract under test is the same
    "tests.spread.modulus_check.stalk_youngs_modulus_scale=0.02",
]


def test_campaign_output_contract(liggghts_executable, tmp_path):
    """`cotcal run spread` on one condition × two replicates, with the sensitivity variant and
    the stiff-stalk check on the same seeds: CSV, JSON, PNGs, series, the checks' statistics."""
    one = ("tests.spread.conditions=[{name='c25_15',frequency_hz=25.0,baffle_angle_deg=15.0,"
           "measured_exposed_pct=92.87,paper_simulated_pct=97.36}]")
    args = ["run", "spread", str(_root_case()), "--out", str(tmp_path), "--jobs", "2",
            "--liggghts", liggghts_executable, "--no-progress", "--set", one,
            "--set", "tests.spread.replicates=2"]
    for item in CHECKS:
        args += ["--set", item]
    for item in [*SMOKE, *CONTRACT]:
        args += ["--set", item]
    outcome = CliRunner().invoke(app, args)
    # every run succeeded, but one condition cannot validate (no effect of the bench): a miss,
    # status not_validated, exit 1
    assert outcome.exit_code == 1, outcome.output
    assert "c25_15 (25 Hz, 15°): η =" in outcome.output
    assert "NOT VALIDATED" in outcome.output
    assert "sensitivity: " in outcome.output and "modulus check: " in outcome.output
    frame = pd.read_csv(tmp_path / "results.csv")
    for col in ("freq_hz", "baffle_deg", "replicate", "seed", "exposed_fraction_pct", "status",
                "wall_s", "run_dir", "check", "variant"):
        assert col in frame.columns
    assert frame["status"].tolist() == ["ok"] * 6
    assert sorted(frame["check"].fillna("main")) == ["main"] * 2 + ["modulus"] * 2 + [
        "sensitivity"] * 2
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "not_validated" and summary["runs"]["failed"] == 0
    assert summary["effects"] == {} and not summary["validation"]["passed"]
    # the checks pair each variant run with the case's run of the same seed
    main = frame[frame["check"].isna()].set_index("seed")["exposed_fraction_pct"]
    sens = summary["sensitivity"]
    (variant,) = sens["variants"]
    assert variant["name"] == "no_cohesion" and variant["difference"]["n_pairs"] == 2
    mine = frame[frame["variant"] == "no_cohesion"].set_index("seed")["exposed_fraction_pct"]
    assert variant["difference"]["sim_mean"] == pytest.approx((mine - main).mean())
    assert sens["reference"]["n"] == 2 and sens["complete"]
    assert sens["discriminates"] == variant["moves"]
    mod = summary["modulus_check"]
    assert mod["complete"] and mod["stiff_scale"] == 0.02
    assert mod["eta_difference"]["n_pairs"] == 2 and mod["layers_difference"]["n_pairs"] == 2
    stiff = frame[frame["check"] == "modulus"]
    assert (stiff["stalk_E_scale"] == 0.02).all()
    assert summary["validation"]["discriminates"] == sens["discriminates"]
    assert all((tmp_path / p).exists() for p in summary["plots"].values())
    if summary["top_views"]:  # one per condition in the report
        assert summary["plots"]["top_view_c25_15"] == "top_views/c25_15_r0.png"
    entry = summary["conditions"]["c25_15"]
    assert entry["measured_pct"] == 92.87 and entry["n_ok"] == 2
    assert entry["rel_error_pct"] == pytest.approx(
        abs(entry["mean_pct"] - 92.87) / 92.87 * 100)
    assert summary["mean_relative_error_pct"] == pytest.approx(entry["rel_error_pct"])
    assert summary["settings"]["stalk_youngs_modulus_scale"] == 0.0053763
    assert any("Young's modulus reduced" in w for w in summary["warnings"])
    assert (tmp_path / "spread.png").exists()
    assert (tmp_path / summary["series"]).exists()
    assert math.isfinite(summary["runs"]["wall_s_per_simulated_s"])
    assert np.isfinite(frame["exposed_fraction_pct"]).all()
