"""Case-defined tests, [tests.custom.<name>]: loading, the deck they render, and every bad input as
a ConfigError naming the file and the key (no LIGGGHTS here)."""

from __future__ import annotations

import json
import re
import shutil

import pytest
from typer.testing import CliRunner

from cotcal.cli import app
from cotcal.config import load_case
from cotcal.errors import ConfigError, MeasurementError
from cotcal.vtests import custom, get_test
from tests.conftest import DATA

SOURCE = DATA / "custom"


@pytest.fixture
def case_dir(tmp_path):
    """A copy of the discharge case, template and python extractor, to break."""
    for name in ("discharge.toml", "discharge.liggghts.j2", "discharge_extra.py"):
        shutil.copy(SOURCE / name, tmp_path / name)
    return tmp_path


def _edit(case_dir, old: str, new: str, name: str = "discharge.toml"):
    path = case_dir / name
    text = path.read_text()
    assert old in text, old
    path.write_text(text.replace(old, new, 1))
    return case_dir / "discharge.toml"


def test_the_case_loads_and_resolves_value_references():
    case = load_case(SOURCE / "discharge.toml")
    test = case.tests.custom["discharge"]
    assert test.meshes["funnel.stl"]["outlet_diameter"] == 0.025  # "values.outlet_diameter"
    assert test.responses["flow_kg_s"].settings()["plane"]["point"] == [0.0, 0.0, 0.04]


def test_a_set_override_changes_the_deck_and_the_mesh_together():
    base = custom.make_point(load_case(SOURCE / "discharge.toml"), "discharge", phase="simulate")
    wide = custom.make_point(load_case(SOURCE / "discharge.toml",
                                       ["tests.custom.discharge.values.outlet_diameter=0.03"]),
                             "discharge", phase="simulate")
    assert base.point_id != wide.point_id
    assert base.files["funnel.stl"] != wide.files["funnel.stl"]
    assert base.files["in.liggghts"] == wide.files["in.liggghts"]  # the deck does not use it


def test_the_deck_gets_the_case_materials_pairs_and_seeds():
    case = load_case(SOURCE / "discharge.toml")
    context = custom.deck_context(case, "discharge", replicate=7)
    assert context["type_names"] == ["grain", "steel"] and context["type_of"]["steel"] == 2
    # grain-grain, grain-steel, steel-grain, steel-steel (two walls: placeholder)
    assert context["friction"] == [0.5, 0.6, 0.6, 0.0]
    assert context["pairs"]["steel-grain"]["rolling_friction"] == 0.3
    assert len(set(context["seeds"])) == 4 and min(context["seeds"]) > 10000
    assert context["seeds"] != custom.deck_context(case, "discharge", replicate=8)["seeds"]
    assert context["dt"] == pytest.approx(0.2 * context["rayleigh_time"])
    spec = custom.make_point(case, "discharge", phase="simulate", replicate=7)
    assert spec.test == "custom.discharge"
    assert {"in.liggghts", "funnel.stl", "box.stl", "discharge_extra.py"} == set(spec.files)
    assert "particles_in_region 300" in spec.files["in.liggghts"]
    assert f"seed {context['seeds'][3]}" in spec.files["in.liggghts"]


def test_the_registry_finds_the_case_test_by_either_name():
    case = load_case(SOURCE / "discharge.toml")
    assert get_test("discharge", case).NAME == "custom.discharge"
    assert get_test("custom.discharge").NAME == "custom.discharge"  # measuring needs no case
    with pytest.raises(ConfigError, match="this case's own: discharge"):
        get_test("dischage", case)


# ----------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("old, new, expected", [
    ('extractor = "heap_angle"', 'extractor = "heap_angel"',
     r"tests\.custom\.discharge\.responses\.angle_deg.*unknown extractor 'heap_angel'.*did you "
     r"mean 'heap_angle'"),
    ('core_density = { extractor = "bulk_density", region', 'core_density = { extractor = '
     '"bulk_density", regoin', r"responses\.core_density.*no setting `regoin`.*did you mean `region`"),
    ('window = [0.15, 0.35]', 'window = "early"', r"responses\.flow_kg_s.*setting `window`.*"
     r"found 'early'"),
    ('column = "KinEng"', 'column = 3', r"responses\.final_ke.*setting `column`: expected a string"),
    ('radius = 0.008', 'radius = -0.008', r"responses\.core_density.*radius must be a number > 0"),
    ('{ shape = "cylinder", center = [0.0, 0.0], radius = 0.008',
     '{ shape = "cone", center = [0.0, 0.0], radius = 0.008', r"region shape must be"),
    ('plane = { point = [0.0, 0.0, "values.outlet_z"]', 'plane = { point = [0.0, 0.0, "values.outlet_h"]',
     r"responses\.flow_kg_s\.plane\.point\[2\] = 'values\.outlet_h'.*no key `outlet_h`"),
    ('generator = "funnel"', 'generator = "cone"', r"meshes.*unknown mesh generator 'cone'"),
    ('"box.stl" = {', '"box.vtk" = {', r"expected NAME\.stl"),
    ('wall_materials = ["steel"]', 'wall_materials = ["steal"]',
     r"tests\.custom\.discharge\.wall_materials: 'steal' is not a material"),
    ('[tests.custom.discharge]', '[tests.custom.repose]', r"must .*not be a built-in test"),
    ('seeds_per_run = 4 ', 'seeds_per_run = "four" ', r"seeds_per_run"),
])
def test_bad_sections_name_the_file_and_the_key(case_dir, old, new, expected):
    path = _edit(case_dir, old, new)
    if "[tests.custom.repose]" in new:  # the sub-tables follow the section's name
        text = path.read_text().replace("tests.custom.discharge.", "tests.custom.repose.")
        path.write_text(text)
    with pytest.raises(ConfigError, match=expected) as err:
        load_case(path)
    assert str(path) in str(err.value)


def test_a_missing_pair_is_named(case_dir):
    path = _edit(case_dir, "[pairs.grain-steel]", "[pairs.grain-grain2]")
    text = path.read_text().replace("[pairs.grain-grain2]", "[materials.unused]\nyoungs_modulus "
                                    "= 1e6\npoisson_ratio = 0.3\ndensity = 1000.0\n[pairs.x]", 1)
    path.write_text(text.replace("[pairs.x]", "[pairs.grain-unused]"))
    with pytest.raises(ConfigError, match=r'tests\.custom\.discharge: no \[pairs\."grain-steel"\]'):
        load_case(path)


def test_a_missing_template_names_the_key_and_the_file(case_dir):
    (case_dir / "discharge.liggghts.j2").unlink()
    with pytest.raises(ConfigError, match=r"tests\.custom\.discharge\.template = "
                                          r"'discharge\.liggghts\.j2': no such file"):
        load_case(case_dir / "discharge.toml")


def test_a_jinja_syntax_error_names_the_line(case_dir):
    _edit(case_dir, "{% for s in sizes %}", "{% for s in sizes %", "discharge.liggghts.j2")
    with pytest.raises(ConfigError, match=r"tests\.custom\.discharge\.template = "
                                          r"'discharge\.liggghts\.j2', line 39: Jinja syntax error"):
        load_case(case_dir / "discharge.toml")


def test_an_undefined_variable_names_the_key_and_the_line(case_dir):
    _edit(case_dir, "{{ values.n_particles }} ntry_mc", "{{ values.n_particls }} ntry_mc",
          "discharge.liggghts.j2")
    case = load_case(case_dir / "discharge.toml")  # found when the deck is rendered
    with pytest.raises(ConfigError, match=r"discharge\.toml: tests\.custom\.discharge\.template = "
                                          r"'discharge\.liggghts\.j2', line 45: .*n_particls"):
        custom.make_point(case, "discharge", phase="simulate")


def test_a_deck_without_the_completion_marker_is_refused(case_dir):
    _edit(case_dir, 'print "{{ COMPLETION_MARKER }}"', 'print "done"', "discharge.liggghts.j2")
    with pytest.raises(ConfigError, match="does not print COTCAL_RUN_COMPLETE"):
        custom.make_point(load_case(case_dir / "discharge.toml"), "discharge", phase="simulate")


def test_a_missing_stl_and_python_file_are_named(case_dir):
    path = _edit(case_dir, '"box.stl" = { generator = "box", center = [0.0, 0.0, 0.06], '
                 'size = [0.2, 0.2, 0.12] }', '"box.stl" = "walls/box.stl"')
    with pytest.raises(ConfigError, match=r"meshes\.box\.stl = 'walls/box\.stl': no such file"):
        load_case(path)
    shutil.copy(SOURCE / "discharge.toml", path)
    (case_dir / "discharge_extra.py").unlink()
    with pytest.raises(ConfigError, match=r"responses\.mean_radius_mm\.entry = "
                                          r"'discharge_extra\.py:mean_radius_mm': no such file"):
        load_case(path)


def test_the_cli_reports_a_bad_section_with_exit_2_and_no_traceback(case_dir):
    path = _edit(case_dir, 'extractor = "thermo"', 'extractor = "thermos"')
    for args in (["simulate", "discharge", str(path), "--out", str(case_dir / "o")],
                 ["plan", str(path), "discharge"]):
        result = CliRunner().invoke(app, args)
        assert result.exit_code == 2, result.output
        assert "unknown extractor 'thermos'" in result.output and "Traceback" not in result.output
    assert not (case_dir / "o").exists()


def test_plan_shows_the_runs_and_the_time_step():
    result = CliRunner().invoke(app, ["plan", str(SOURCE / "discharge.toml"), "discharge", "--json"])
    assert result.exit_code == 0, result.output
    (row,) = json.loads(result.stdout)["setups"]
    assert row["runs"] == 1 and row["atoms"] == 300 and row["steps_per_run"] > 1000


def test_run_refuses_a_case_defined_test(tmp_path):
    result = CliRunner().invoke(app, ["run", "discharge", str(SOURCE / "discharge.toml"),
                                      "--out", str(tmp_path / "o"),
                                      "--liggghts", str(tmp_path / "no-such-liggghts")])
    assert result.exit_code == 2 and "cotcal simulate discharge" in result.output


# ----------------------------------------------------------------------------- measurement
def test_lost_particles_fail_the_run(tmp_path):
    log = tmp_path / "log.liggghts"
    log.write_text("Step Atoms KinEng\n0 300 1.0\n100 297 0.5\nLoop time of 1\n")
    with pytest.raises(MeasurementError, match="3 of 300 particles were lost"):
        custom.measure(tmp_path, {"responses": {}, "lost_particles": "fail"})
    assert custom.measure(tmp_path, {"responses": {}, "lost_particles": "allow"}) == ({}, [])


def test_a_python_extractor_that_raises_fails_the_run_with_its_reason(tmp_path):
    (tmp_path / "log.liggghts").write_text("Step Atoms\n0 1\nLoop time of 1\n")
    (tmp_path / "bad.py").write_text("def f(run):\n    raise KeyError('radius')\n"
                                     "def g(run):\n    return 'three'\n")
    for entry, message in (("bad.py:f", "KeyError: 'radius'"), ("bad.py:g", "returned str"),
                           ("bad.py:h", "cannot be loaded")):
        options = {"responses": {"x": {"extractor": "python", "entry": entry}}}
        with pytest.raises(MeasurementError, match=f"response 'x' \\(python\\).*{message}"):
            custom.measure(tmp_path, options)


def test_an_importable_python_extractor(tmp_path, monkeypatch):
    (tmp_path / "log.liggghts").write_text("Step Atoms\n0 1\nLoop time of 1\ntimestep 0.001\n")
    (tmp_path / "my_extractors.py").write_text("def twice_dt(run, factor=2):\n"
                                               "    return factor * run.dt\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    options = {"responses": {"x": {"extractor": "python", "entry": "my_extractors:twice_dt",
                                   "factor": 3}}}
    responses, _ = custom.measure(tmp_path, options)
    assert responses == {"x": pytest.approx(0.003)}


def test_mesh_generators_make_what_they_say():
    import numpy as np

    from cotcal import meshes

    tube = meshes.generated_mesh({"generator": "cylinder", "radius": 0.015, "height": 0.1})
    cup = meshes.generated_mesh({"generator": "cylinder", "radius": 0.015, "height": 0.1,
                                 "closed_bottom": True, "bottom_z": 0.01})
    ring = np.hypot(tube.points[:, 0], tube.points[:, 1])
    assert np.allclose(ring, 0.015) and set(np.round(tube.points[:, 2], 9)) == {0.0, 0.1}
    assert len(cup.cells_dict["triangle"]) == len(tube.cells_dict["triangle"]) + 48
    assert cup.points[:, 2].min() == pytest.approx(0.01)
    with pytest.raises(ValueError, match="setting `radius`: expected a number > 0"):
        meshes.check_generator({"generator": "cylinder", "radius": 0, "height": 0.1})
    with pytest.raises(ValueError, match="needs setting `size`"):
        meshes.check_generator({"generator": "box"})
    with pytest.raises(ValueError, match="expected < 90"):
        meshes.check_generator({"generator": "funnel", "outlet_diameter": 0.02,
                                "cone_half_angle_deg": 95, "height": 0.04})


def test_the_sesbania_bench_tests_render_from_their_case_alone():
    from tests.conftest import ROOT

    case = load_case(ROOT / "cases" / "examples" / "sesbania-bench" / "sesbania-bench.toml")
    assert set(case.tests.custom) == {"poured_density", "lifting_cylinder"}
    for name, mesh in (("poured_density", "cup.stl"), ("lifting_cylinder", "tube.stl")):
        spec = custom.make_point(case, name, phase="simulate", replicate=3)
        deck = spec.files["in.liggghts"]
        assert mesh in spec.files and "COTCAL_RUN_COMPLETE" in deck and "{{" not in deck
        assert "particletemplate/sphere" in deck and deck.count("radius constant") == 3
        assert not re.search(r"residue|stalk|cotton", deck, re.IGNORECASE)
    lift = custom.make_point(case, "lifting_cylinder", phase="simulate").files["in.liggghts"]
    assert "move/mesh mesh tube linear 0.0 0.0 0.05" in lift


def test_measure_run_measures_the_committed_run_with_its_stored_settings(tmp_path):
    import gzip

    case = load_case(SOURCE / "discharge.toml")
    spec = custom.make_point(case, "discharge", phase="simulate")
    run = tmp_path / "run"
    run.mkdir()
    for name in ("log.liggghts", "final.dump"):
        shutil.copy(SOURCE / "run" / name, run / name)
    (run / "flow.dump").write_bytes(gzip.decompress((SOURCE / "run" / "flow.dump.gz").read_bytes()))
    (run / "discharge_extra.py").write_text(spec.files["discharge_extra.py"])
    (run / "params.json").write_text(json.dumps({"test": spec.test,
                                                 "measure_options": spec.measure_options}))
    result = CliRunner().invoke(app, ["measure", "run", str(run), "--json"])
    assert result.exit_code == 0, result.output
    payload = json.loads(result.stdout)
    assert payload["test"] == "custom.discharge"
    values = payload["responses"]
    assert set(values) == set(case.tests.custom["discharge"].responses)
    assert values["inserted"] == 300 and values["in_funnel"] == 0
    assert values["core_density"] == pytest.approx(1250 * values["core_packing"], rel=1e-5)


def test_a_case_variant_renders_its_changed_pair_and_values():
    # what a calibration does: case_with(case, {factor: value}) then make_point
    from cotcal.config import case_with

    case = load_case(SOURCE / "discharge.toml")
    variant = case_with(case, {"pairs.grain-grain.static_friction": 0.7,
                               "tests.custom.discharge.values.n_particles": 250}, source="test")
    spec = custom.make_point(variant, "discharge", phase="calibrate", replicate=2)
    deck = spec.files["in.liggghts"]
    assert "particles_in_region 250" in deck
    assert "coefficientFriction peratomtypepair 2 0.7 0.6 0.6 0" in deck
    assert spec.point_id != custom.make_point(case, "discharge", phase="calibrate",
                                              replicate=2).point_id


def test_a_generator_given_as_a_list_is_a_clear_error_not_a_type_error():
    # found by the mutation test (a list in place of the generator's name): unhashable, it
    # raised TypeError from the lookup
    from cotcal.meshes import check_generator

    with pytest.raises(ValueError, match="unknown mesh generator"):
        check_generator({"generator": ["box"], "center": [0, 0, 0], "size": [1, 1, 1]})
