"""A case-defined test end to end on real LIGGGHTS: `cotcal simulate` of tests/data/custom/discharge.toml
(300 spheres drain from a funnel onto a box floor, ~3 CPU-s), every extractor on its output,
resume, and a failed run recorded with its reason and log tail."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from cotcal.cli import app
from tests.conftest import DATA

pytestmark = pytest.mark.liggghts

CASE = str(DATA / "custom" / "discharge.toml")


def test_simulate_a_case_defined_test(tmp_path, liggghts_executable):
    out = tmp_path / "discharge"
    args = ["simulate", "discharge", CASE, "--out", str(out), "--jobs", "1", "--no-progress",
            "--json", "--liggghts", liggghts_executable]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["test"] == "custom.discharge" and summary["status"] == "ok"
    assert summary["parameters"]["grain-steel.static_friction"] == 0.6
    assert summary["parameters"]["values.n_particles"] == 300
    responses = summary["responses"]
    assert set(responses) == {"angle_deg", "height_m", "flow_kg_s", "in_funnel", "mass_on_floor_kg",
                              "core_density", "core_packing", "final_ke", "peak_speed",
                              "inserted", "mean_radius_mm"}
    assert all(r["n"] == 1 for r in responses.values())
    value = {k: r["mean"] for k, r in responses.items()}
    assert value["inserted"] == 300 and value["in_funnel"] == 0  # the funnel drained
    # 300 spheres of 4 and 5 mm, equal mass fractions, 1250 kg/m³: 16-17 g, all on the floor
    assert 0.016 < value["mass_on_floor_kg"] < 0.017
    assert 2.0 < value["mean_radius_mm"] < 2.5
    assert 10 < value["angle_deg"] < 45 and 0.005 < value["height_m"] < 0.03
    assert value["core_density"] == pytest.approx(1250 * value["core_packing"], rel=1e-5)
    assert 0.0 < value["flow_kg_s"] < 0.2 and value["final_ke"] < 1e-3
    (run,) = summary["runs"]
    run_dir = out / run["run_dir"]
    assert (run_dir / "result.json").exists() and (run_dir / "funnel.stl").exists()
    # the same command again reads the finished point back
    again = json.loads(CliRunner().invoke(app, args).stdout)
    assert again["run_counts"]["run_now"] == 0 and again["responses"] == responses


def test_an_unmeasurable_run_is_recorded_as_failed(tmp_path, liggghts_executable):
    out = tmp_path / "short"
    # 0.05 s of simulated time: the particles are still falling, there is no heap yet
    result = CliRunner().invoke(app, [
        "simulate", "discharge", CASE, "--out", str(out), "--jobs", "1", "--no-progress",
        "--json", "--liggghts", liggghts_executable,
        "--set", "tests.custom.discharge.values.duration=0.05"])
    assert result.exit_code == 1, result.output
    (run,) = json.loads(result.stdout)["runs"]
    assert run["status"] == "failed"
    assert "response 'angle_deg' (heap_angle)" in run["reason"] and "no particle" in run["reason"]
    stored = json.loads((out / run["run_dir"] / "result.json").read_text())
    assert "COTCAL_RUN_COMPLETE" in stored["log_tail"]
