"""[calibration.<name>] in a case file: it loads, and every bad key is a ConfigError naming the
file, the key, the value found and what to write instead (no LIGGGHTS here)."""

from __future__ import annotations

import shutil

import pytest
from typer.testing import CliRunner

from cotcal.cli import app
from cotcal.config import calibrated_overrides, case_at, load_case
from cotcal.errors import ConfigError
from tests.conftest import DATA

SOURCE = DATA / "calibration"


@pytest.fixture
def case_dir(tmp_path):
    for name in ("bounce.toml", "bounce.liggghts.j2"):
        shutil.copy(SOURCE / name, tmp_path / name)
    return tmp_path


def _edit(case_dir, old: str, new: str):
    path = case_dir / "bounce.toml"
    text = path.read_text()
    assert old in text, old
    path.write_text(text.replace(old, new, 1))
    return path


def test_the_section_loads_with_its_bands():
    case = load_case(SOURCE / "bounce.toml")
    section = case.calibration["bounce"]
    assert section.factors["materials.grain.density"] == (900.0, 1600.0)
    assert section.targets["apex"].band == 0.0004
    assert section.targets["mass"].band == pytest.approx(0.03 * 0.003927)
    assert section.test_names() == ["bounce"] and section.initial_points == 4


@pytest.mark.parametrize(("old", "new", "expected"), [
    ('"materials.grain.density" = [900.0, 1600.0]', '"materials.grain.densty" = [900.0, 1600.0]',
     r"calibration\.bounce\.factors: 'materials\.grain\.densty' names no value of this case"),
    ('"materials.grain.density" = [900.0, 1600.0]', '"materials.grain.label" = [0.0, 1.0]',
     r"names no value|not a number"),
    ('"materials.grain.density" = [900.0, 1600.0]', '"materials.grain.density" = [1600.0, 900.0]',
     r"calibration\.bounce\.factors.*LOW < HIGH"),
    ('"materials.grain.density" = [900.0, 1600.0]', '"liggghts.timeout_s" = [1.0, 2.0]',
     r"\[liggghts\] holds no model input"),
    ('"pairs.grain-steel.restitution" = [0.35, 0.65]', '"pairs.grain-steel.restitution" = [0.35, 1.5]',
     r"calibration\.bounce\.factors\.'pairs\.grain-steel\.restitution' = \[0\.35, 1\.5\]: at 1\.5: "
     r"key `pairs\.grain-steel\.restitution`: found 1\.5; expected less than or equal to 1.*Narrow the range"),
    ('test = "bounce"\nresponse = "apex_m"', 'test = "drop"\nresponse = "apex_m"',
     r"calibration\.bounce\.targets\.apex\.test = 'drop': expected one of the case's own tests"),
    ('response = "apex_m"', 'response = "apex"',
     r"targets\.apex\.response = 'apex': test 'bounce' has no such response \(its responses: apex_m, mass_kg\)"),
    ("tolerance = 0.0004", "tolerance = 0.0004\ntolerance_pct = 3.0",
     r"calibration\.bounce\.targets\.apex.*give exactly one of `tolerance`"),
    ("tolerance = 0.0004", "tolerance = -0.0004",
     r"calibration\.bounce\.targets\.apex\.tolerance`: found -0\.0004; expected greater than 0"),
    ('source = "6 spheres', 'sorce = "6 spheres',
     r"calibration\.bounce\.targets\.mass\.sorce` is not known — did you mean `source`"),
    ("replicates = 2\nmax_runs", "replicates = 1\nmax_runs",
     r"calibration\.bounce\.replicates`: found 1; expected greater than or equal to 2"),
])
def test_bad_keys_name_file_key_value_and_fix(case_dir, old, new, expected):
    path = _edit(case_dir, old, new)
    with pytest.raises(ConfigError, match=expected) as err:
        load_case(path)
    assert str(path) in str(err.value)


def test_the_cli_names_a_missing_calibration_before_looking_for_liggghts(case_dir):
    result = CliRunner().invoke(app, ["calibrate", "case", str(case_dir / "bounce.toml"), "other",
                                      "--liggghts", "/nonexistent/liggghts"])
    assert result.exit_code == 2
    assert "no [calibration.other] section (this case's calibrations: bounce)" in result.output


def test_case_at_changes_the_value_like_set_does():
    case = load_case(SOURCE / "bounce.toml")
    variant = case_at(case, {"materials.grain.density": 1000.0, "pairs.steel-grain.restitution": 0.4},
                      source="test")
    assert variant.materials["grain"].density == 1000.0
    assert variant.pairs["grain-steel"].restitution == 0.4
    assert case.materials["grain"].density == 1250.0  # the loaded case is untouched


def test_use_applies_full_case_keys_and_pair_keys(tmp_path):
    (tmp_path / "summary.json").write_text(
        '{"calibrated": {"materials.grain.density": 1240.0, "grain-steel.restitution": 0.49}}')
    assert calibrated_overrides([tmp_path]) == ["materials.grain.density=1240.0",
                                                "pairs.grain-steel.restitution=0.49"]


def test_plan_and_run_know_the_case_defined_test(case_dir):
    case = str(case_dir / "bounce.toml")
    result = CliRunner().invoke(app, ["plan", case, "bounce", "--json"])
    assert result.exit_code == 0, result.output
    assert '"total_runs": 2' in result.stdout  # its replicates
    refused = CliRunner().invoke(app, ["run", "bounce", case])
    assert refused.exit_code == 2 and "cotcal calibrate case" in refused.output


def test_plan_prices_a_declared_calibration_at_its_budget(case_dir):
    import json

    case = str(case_dir / "bounce.toml")
    result = CliRunner().invoke(app, ["plan", case, "calibration.bounce", "--json"])
    assert result.exit_code == 0, result.output
    payload = json.loads(result.stdout)
    (row,) = payload["setups"]
    one_run = CliRunner().invoke(app, ["plan", case, "bounce", "--json"])
    alone = json.loads(one_run.stdout)["setups"][0]
    # max_runs evaluations of the one test, each at the test's own cost of a run
    assert row["setup"] == "bounce" and row["runs"] == payload["total_runs"] == 40
    assert row["est_wall_s_per_run"] == alone["est_wall_s_per_run"]
    assert payload["est_cpu_s"] == 40 * alone["est_wall_s_per_run"]
    assert "4 points × 2 replicates" in payload["notes"][0]
    missing = CliRunner().invoke(app, ["plan", case, "calibration.other"])
    assert missing.exit_code == 2 and "no [calibration.other] section" in missing.output
    strategy = CliRunner().invoke(app, ["plan", case, "calibration.bounce", "--strategy", "sequential"])
    assert strategy.exit_code == 2 and "leave --strategy out" in strategy.output


def test_the_repose_test_is_a_target_and_takes_its_factors_from_the_pair(tmp_path):
    from cotcal.calibrate.targets import CaseEvaluator, calibration_targets
    from tests.conftest import ROOT

    bench = tmp_path / "examples" / "sesbania-bench"  # the case's second test's template
    bench.mkdir(parents=True)
    shutil.copy(ROOT / "cases" / "examples" / "sesbania-bench" / "poured_density.liggghts.j2", bench)
    path = tmp_path / "sesbania.toml"
    path.write_text((ROOT / "cases" / "sesbania.toml").read_text() + '''
[calibration.angle]
[calibration.angle.factors]
"pairs.sesbania-sesbania.rolling_friction" = [0.02, 0.30]
[calibration.angle.targets.angle]
test = "repose"
response = "repose_angle_deg"
value = 34.5
tolerance_pct = 3.0
source = "Source 1"
''')
    case = load_case(path)
    _, _, space, targets = calibration_targets(case, "angle")
    evaluator = CaseEvaluator(case, targets, tmp_path, settings=None, executor=None)
    row = {"pairs.sesbania-sesbania.rolling_friction": 0.25, "stage": "initial", "point": "p", "replicate": 3}
    spec = evaluator._spec("repose", {"pairs.sesbania-sesbania.rolling_friction": 0.25}, row, "initial")
    assert spec.test == "repose" and spec.labels["rolling_friction"] == 0.25
    assert spec.labels["static_friction"] == case.pairs["sesbania-sesbania"].static_friction
    with pytest.raises(ConfigError, match=r"targets\.angle\.response = 'angle_deg'.*repose_angle_deg"):
        path.write_text(path.read_text().replace('response = "repose_angle_deg"', 'response = "angle_deg"'))
        load_case(path)


def test_failed_runs_are_recorded_and_the_campaign_says_why(tmp_path, fake_liggghts, monkeypatch):
    import csv

    monkeypatch.setenv("FAKE_LIGGGHTS_MODE", "error")
    out = tmp_path / "out"
    result = CliRunner().invoke(app, ["calibrate", "case", str(SOURCE / "bounce.toml"), "--out", str(out),
                                      "--max-runs", "8", "--jobs", "1", "--no-progress",
                                      "--liggghts", fake_liggghts])
    assert result.exit_code != 0
    assert "too few design points with successful runs for target(s) apex, mass" in result.output
    rows = list(csv.DictReader((out / "runs.csv").open()))
    assert len(rows) == 8 and all(r["status"] == "failed" for r in rows)
    assert all(r["reason"].startswith("bounce: ") and "Unknown command" in r["reason"] for r in rows)
    assert all((out / r["run_dir"] / "result.json").exists() for r in rows)


def test_a_test_value_as_factor_reaches_the_meshes_too():
    case = load_case(DATA / "custom" / "discharge.toml")
    variant = case_at(case, {"tests.custom.discharge.values.outlet_diameter": 0.03}, source="test")
    test = variant.tests.custom["discharge"]
    assert test.values["outlet_diameter"] == 0.03
    assert test.meshes["funnel.stl"]["outlet_diameter"] == 0.03  # a "values." reference, resolved again


def test_sesbania_declares_its_two_response_calibration_with_the_funnel_test():
    from cotcal.calibrate.multi_plan import plan_calibration
    from tests.conftest import ROOT

    case = load_case(ROOT / "cases" / "sesbania.toml")
    section = case.calibration["funnel_density"]
    assert section.test_names() == ["repose", "poured_density"]
    rows, notes = plan_calibration(case, "funnel_density")
    assert [r["setup"] for r in rows] == ["repose", "poured_density"]
    assert all(r["runs"] == section.max_runs and r["est_wall_s_per_run"] > 0 for r in rows)
