"""`cotcal reproduce` on the drop stage, then `cotcal report`: numbers come from campaign files."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from cotcal.cli import app
from tests.conftest import ROOT

pytestmark = pytest.mark.liggghts

CASE = str(ROOT / "cases" / "cotton.toml")
SMALL = ["--set", "tests.drop.setups.0.restitution_sweep=[0.27, 0.31, 0.35]",
         "--set", "tests.drop.setups.1.restitution_sweep=[0.30, 0.33, 0.36]"]


def test_reproduce_drop_stage_and_report(tmp_path, liggghts_executable):
    out = tmp_path / "campaign"
    result = CliRunner().invoke(app, ["reproduce", CASE, "--out", str(out), "--stage", "drop",
                                      "--no-progress", *SMALL])
    assert result.exit_code == 0, result.output
    summary = json.loads((out / "drop" / "summary.json").read_text())
    card = json.loads((out / "material-card.json").read_text())
    calibrated = summary["calibrated"]["residue-steel.restitution"]
    assert card["pairs"]["residue-steel"]["restitution"]["value"] == calibrated
    assert card["pairs"]["residue-steel"]["restitution"]["source"] == "cotcal drop calibration"
    assert card["case_hash"] and card["liggghts_version"].startswith("LIGGGHTS")
    html = (out / "report.html").read_text()
    assert f"{calibrated:.4g}" in html and "0.364" in html  # cotcal's value next to the paper's
    assert 'src="drop/residue-steel.png"' in html
    timeline = json.loads((out / "reproduce.json").read_text())
    assert timeline["stages"]["drop"]["status"] == "ok"

    (out / "report.html").unlink()
    again = CliRunner().invoke(app, ["report", str(out), "--case", CASE])
    assert again.exit_code == 0, again.output
    assert (out / "report.html").read_text() == html


def test_unknown_stage_is_a_clear_error(tmp_path):
    result = CliRunner().invoke(app, ["reproduce", CASE, "--out", str(tmp_path), "--stage", "dorp"])
    assert result.exit_code == 2 and "expected one of drop" in result.output
