"""A calibration declared in a case file, end to end on real LIGGGHTS: `cotcal calibrate case` of
tests/data/calibration/bounce.toml (a case-defined test nobody wrote for cotcal: six spheres
bounce on a plane, ~0.1 s of CPU a run; two factors, two responses), its resume and --use."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from cotcal.cli import app
from cotcal.config import calibrated_overrides, load_case
from cotcal.report import build_report
from tests.conftest import DATA

# ~1.5 s of LIGGGHTS CPU (14 runs) and ~4 s of Python (Gaussian-process fits, twice: the rerun
# replays the loop from the stored runs)
pytestmark = [pytest.mark.liggghts, pytest.mark.slow]

CASE = str(DATA / "calibration" / "bounce.toml")
E, RHO = "pairs.grain-steel.restitution", "materials.grain.density"


def test_a_two_response_calibration_of_a_case_defined_test(tmp_path, liggghts_executable):
    out = tmp_path / "bounce"
    args = ["calibrate", "case", CASE, "--out", str(out), "--jobs", "1", "--no-progress", "--json",
            "--liggghts", liggghts_executable]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["status"] == "verified" and summary["test"] == "calibration.bounce"
    ver = summary["verification"]
    assert ver["outcome"] == "confirmed"
    for name in ("apex", "mass"):  # every response's 95 % interval inside its band
        lo, hi = ver["targets"][name]["ci"]
        band = ver["targets"][name]["band"]
        assert band[0] <= lo <= hi <= band[1]
    # the truth (the case's own values, which made the targets) lies in both ranges; the
    # restitution is identified by the rebound alone, the density by the mass alone
    fam = summary["family"]
    assert fam["identified"] == {E: True, RHO: True}
    assert fam["credible_range_5_95"][E][0] <= 0.5 <= fam["credible_range_5_95"][E][1]
    assert fam["credible_range_5_95"][RHO][0] <= 1250 <= fam["credible_range_5_95"][RHO][1]
    assert not fam["by_target"]["mass"]["identified"][E]
    assert not fam["by_target"]["apex"]["identified"][RHO]
    assert summary["runs"]["failed"] == 0 and summary["runs"]["total"] <= 40
    card = json.loads((out / "material-card.json").read_text())
    assert card["status"] == "calibrated" and card["parameters"] == ver["params"]
    assert summary["calibrated"] == {"grain-steel.restitution": ver["params"][E], RHO: ver["params"][RHO]}
    # every evaluation is a hash-named run directory with its result: the rerun runs nothing
    again = CliRunner().invoke(app, args)
    assert again.exit_code == 0, again.output
    resumed = json.loads(again.stdout)
    assert resumed["runs"]["reused"] == resumed["runs"]["total"] == summary["runs"]["total"]
    assert resumed["calibrated"] == summary["calibrated"]
    # --use applies the calibrated case keys
    used = load_case(CASE, calibrated_overrides([out]))
    assert used.materials["grain"].density == summary["calibrated"][RHO]
    assert used.pairs["grain-steel"].restitution == ver["params"][E]
    # `cotcal report` on the case's campaign directory shows it as a stage that met its targets
    report = build_report(load_case(CASE), tmp_path)
    md = (tmp_path / "report.md").read_text()
    assert "calibration.bounce (declared in the case; bounce/)" in md and "bounce: met (status verified)" in md
    assert report is not None
    card = json.loads((tmp_path / "material-card.json").read_text())
    assert card["pairs"]["grain-steel"]["restitution"]["value"] == ver["params"][E]
    assert card["calibrated_case_keys"][RHO]["value"] == ver["params"][RHO]
