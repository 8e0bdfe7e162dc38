"""Case-file loading and validation: every error names the file and the key."""

from __future__ import annotations

import re

import pytest

from cotcal.config import load_case, parse_overrides
from cotcal.errors import ConfigError


def _write(tmp_path, text: str, name: str = "case.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def _cotton_text(cotton_case_path) -> str:
    return cotton_case_path.read_text()


def test_shipped_case_loads(cotton_case_path):
    case = load_case(cotton_case_path)
    assert case.materials["residue"].youngs_modulus == pytest.approx(9.79e3)
    # paper Table 2 shear moduli: G = E / 2(1+nu)
    # (the paper prints 3.59e-6 GPa: 3.599 truncated, not rounded)
    assert case.materials["residue"].shear_modulus == pytest.approx(3.59e3, rel=3e-3)
    assert case.materials["stalk"].shear_modulus == pytest.approx(0.69e9, rel=2e-3)
    assert case.materials["steel"].shear_modulus == pytest.approx(79.4e9, rel=1e-3)
    assert case.pair("steel", "residue").restitution == pytest.approx(0.364)


def test_missing_file_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match=r"nope\.toml: case file not found"):
        load_case(tmp_path / "nope.toml")


def test_bad_toml_names_file_and_line(tmp_path):
    path = _write(tmp_path, "[case]\nname = \n")
    with pytest.raises(ConfigError, match=r"case\.toml: not valid TOML.*line 2"):
        load_case(path)


def test_non_utf8(tmp_path):
    path = tmp_path / "case.toml"
    path.write_bytes(b"[case]\nname = \"\xff\xfe\"\n")
    with pytest.raises(ConfigError, match="not UTF-8"):
        load_case(path)


def test_negative_modulus_names_the_key(tmp_path, cotton_case_path):
    text = _cotton_text(cotton_case_path).replace("youngs_modulus = 9.79e3", "youngs_modulus = -5")
    with pytest.raises(ConfigError, match=r"materials\.residue\.youngs_modulus.*found -5.*greater than 0"):
        load_case(_write(tmp_path, text))


def test_wrong_type_unit_string(tmp_path, cotton_case_path):
    text = _cotton_text(cotton_case_path).replace("density = 85.43", 'density = "85 kg/m3"')
    with pytest.raises(ConfigError, match=r"materials\.residue\.density.*'85 kg/m3'"):
        load_case(_write(tmp_path, text))


def test_millimetres_instead_of_metres(tmp_path, cotton_case_path):
    text = _cotton_text(cotton_case_path).replace("diameter = 0.030,", "diameter = 30,")
    with pytest.raises(ConfigError, match=r"sizes\.0\.diameter.*metres"):
        load_case(_write(tmp_path, text))


def test_unknown_key_suggests_the_right_one(tmp_path, cotton_case_path):
    text = _cotton_text(cotton_case_path).replace("poisson_ratio = 0.36", "poisson_ration = 0.36")
    with pytest.raises(ConfigError) as info:
        load_case(_write(tmp_path, text))
    message = str(info.value)
    assert "materials.residue.poisson_ration" in message
    assert "did you mean `poisson_ratio`" in message


def test_missing_key(tmp_path, cotton_case_path):
    text = _cotton_text(cotton_case_path).replace("poisson_ratio = 0.30\n", "")
    with pytest.raises(ConfigError, match=r"materials\.steel\.poisson_ratio` is missing"):
        load_case(_write(tmp_path, text))


@pytest.mark.parametrize("value", ["0.5", "-1.0", "0.7"])
def test_poisson_out_of_range(tmp_path, cotton_case_path, value):
    text = _cotton_text(cotton_case_path).replace("poisson_ratio = 0.36", f"poisson_ratio = {value}")
    with pytest.raises(ConfigError, match=r"materials\.residue\.poisson_ratio"):
        load_case(_write(tmp_path, text))


def test_restitution_out_of_range(tmp_path, cotton_case_path):
    text = _cotton_text(cotton_case_path).replace("restitution = 0.364", "restitution = 1.4")
    with pytest.raises(ConfigError, match=r"pairs\.residue-steel\.restitution.*less than or equal to 1"):
        load_case(_write(tmp_path, text))


def test_pair_with_unknown_material(tmp_path, cotton_case_path):
    text = _cotton_text(cotton_case_path).replace("[pairs.stalk-steel]", "[pairs.stalk-iron]")
    with pytest.raises(ConfigError, match=r"stalk-iron.*MATERIAL-MATERIAL"):
        load_case(_write(tmp_path, text))


def test_empty_sweep(tmp_path, cotton_case_path):
    text = re.sub(r"restitution_sweep = \[[^\]]*\]", "restitution_sweep = []",
                  _cotton_text(cotton_case_path), count=1)
    with pytest.raises(ConfigError, match=r"tests\.drop\.setups\.0\.restitution_sweep"):
        load_case(_write(tmp_path, text))


def test_set_overrides_nested_and_list_keys(cotton_case_path):
    case = load_case(cotton_case_path, ["tests.drop.duration=0.5",
                                        "tests.drop.setups.1.measured_rebound_mm=30.0"])
    assert case.tests.drop.duration == 0.5
    assert case.tests.drop.setups[1].measured_rebound_mm == 30.0


def test_set_none_drops_an_optional_table_only(cotton_case_path):
    case = load_case(cotton_case_path, ["tests.spread.identification=none"])
    assert case.tests.spread.identification is None
    with pytest.raises(ConfigError, match=r"tests\.drop\.duration"):  # a value stays a value
        load_case(cotton_case_path, ["tests.drop.duration=none"])


def test_spread_identification_is_validated(cotton_case_path):
    for override, pattern in (
            ("tests.spread.identification.condition=test9", "not a condition"),
            ("tests.spread.identification.parameter=stalk_classes", "not a numeric"),
            ("tests.spread.identification.levels=[0.30, 0.27]", "increasing"),
            ("tests.spread.identification.levels=[0.20, 0.30]", "inside search_range")):
        with pytest.raises(ConfigError, match=pattern):
            load_case(cotton_case_path, [override])


def test_set_is_validated_too(cotton_case_path):
    with pytest.raises(ConfigError, match=r"tests\.drop\.duration.*greater than 0"):
        load_case(cotton_case_path, ["tests.drop.duration=-1"])


def test_set_syntax_error():
    with pytest.raises(ConfigError, match="expected KEY=VALUE"):
        parse_overrides(["tests.drop.duration"])
    assert parse_overrides(["a.b=[1, 2]", "c=word"]) == [("a.b", [1, 2]), ("c", "word")]


@pytest.mark.parametrize(("override", "pattern"), [
    ('reference.drop.residue-stalk.verification="abc"',
     r"reference\.drop\.residue-stalk\.verification.*found 'abc'.*number"),
    ("reference.drop.residue-stalk.verification=-26.89",
     r"reference\.drop\.residue-stalk\.verification.*found -26\.89.*greater than 0"),
    ("reference.roll.residue-steel.calibrated=-0.1",
     r"reference\.roll\.residue-steel\.calibrated.*greater than or equal to 0"),
    ("reference.incline.residue-steel.verification_error_pct=nan",
     r"verification_error_pct.*finite"),
    ("reference.drop.residue-stalk.verifcation=3", r"did you mean `verification`"),
    ("reference.dorp.residue-stalk.verification=3", r"\[reference\.dorp\] names no virtual test"),
    ("reference.drop.residue-stalks.verification=3", r"no setup 'residue-stalks' in \[tests\.drop\]"),
])
def test_reference_values_are_validated(cotton_case_path, override, pattern):
    """[reference.*] holds published numbers: typed like every other key (held-out check #16.3)."""
    with pytest.raises(ConfigError, match=pattern):
        load_case(cotton_case_path, [override])


def test_reference_values_reach_the_report_as_numbers(cotton_case_path):
    case = load_case(cotton_case_path)
    ref = case.reference["drop"]["residue-stalk"]
    assert ref.calibrated == pytest.approx(0.228) and ref.source.startswith("paper")
