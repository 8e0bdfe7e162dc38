"""The real tier of `cotcal coverage`: reproducible truth draws, resuming, the table.

No LIGGGHTS here: the twins' records are written by hand, so what is tested is the bookkeeping
(the twins themselves are `cotcal twin repose`, tested on the real binary elsewhere)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from cotcal.calibrate.coverage_real import draw_box, draw_truths, run_real_coverage
from cotcal.errors import ConfigError

CASES = Path(__file__).resolve().parents[3] / "cases"
SESBANIA_BOX = {"restitution": (0.168, 0.168), "rolling_friction": (0.02, 0.30),
                "static_friction": (0.20, 0.80), "cohesion_energy_density": (0.0, 0.0)}
COTTON_BOX = {"restitution": (0.15, 0.75), "rolling_friction": (0.10, 0.20),
              "static_friction": (0.44, 1.16), "cohesion_energy_density": (0.0, 1400.0)}


def test_the_draws_are_the_readme_twins():
    """numpy seed 2318 (sesbania, the free frictions) and 2317 (cotton, k below 1150): the truths
    of the README's first real-tier twins, and a longer tier starts with the same ones."""
    ses = draw_truths(draw_box(SESBANIA_BOX), 10, 2318)
    assert ses[0] == {"rolling_friction": 0.2093, "static_friction": 0.4202}
    assert ses[3] == {"rolling_friction": 0.2107, "static_friction": 0.4668}
    assert draw_truths(draw_box(SESBANIA_BOX), 4, 2318) == ses[:4]
    cotton = draw_truths(draw_box(COTTON_BOX, 1150.0), 5, 2317)
    assert cotton[1]["cohesion_energy_density"] == 779.6362
    assert cotton[4]["cohesion_energy_density"] == 156.9004
    assert all(0 <= t["cohesion_energy_density"] <= 1150 for t in draw_truths(draw_box(COTTON_BOX, 1150.0), 50, 1))


def test_a_box_with_nothing_free_or_a_cap_below_it_is_refused():
    with pytest.raises(ConfigError, match="every factor is fixed"):
        draw_box({f: (v[0], v[0]) for f, v in SESBANIA_BOX.items()})
    with pytest.raises(ConfigError, match="--cohesion-max"):
        draw_box(COTTON_BOX, -5.0)


def _record(index: int, truth: dict, inside: bool, identified: bool, refused: bool = False) -> dict:
    if refused:
        return {"i": index, "truth": truth, "rc": 2, "refused": "no usable target", "wall_s": 5.0,
                "cpu_s": 4.0, "verdict": "refused"}
    factors = {f: {"truth": v, "range": [v - 0.01, v + 0.01] if inside else [v + 0.01, v + 0.02],
                   "range_fraction_of_box": 0.5 if identified else 0.9, "identified": identified,
                   "inside": inside, "verdict": "pass" if inside else "fail"} for f, v in truth.items()}
    summary = {"verdict": "pass" if inside and identified else "fail",
               "target": {"mean": 31.0, "replicates": 12},
               "calibration": {"status": "verified", "runs": {"total": 20}},
               "factors": factors, "warnings": []}
    return {"i": index, "truth": truth, "rc": 0, "summary": summary, "verdict": summary["verdict"],
            "wall_s": 300.0, "cpu_s": 280.0}


def test_finished_twins_are_skipped_and_tabled(tmp_path):
    truths = draw_truths(draw_box(SESBANIA_BOX), 3, 2318)
    for i, (truth, inside, refused) in enumerate(zip(truths, (True, False, True), (False, False, True), strict=True)):
        (tmp_path / f"twin{i}.json").write_text(json.dumps(_record(i, truth, inside, i == 0, refused)))
    seen = []
    result = run_real_coverage(CASES / "sesbania.toml", [], 3, 2318, tmp_path, None, None,
                               progress=lambda row, resumed: seen.append(resumed))
    assert seen == [True, True, True]  # nothing ran: no executor was needed
    cov = result["coverage"]["rolling_friction"]
    assert (cov["inside"], cov["n"], cov["identified"], cov["inside_identified"]) == (1, 2, 1, 1)
    assert cov["ci95"][0] < 0.5 < cov["ci95"][1]
    assert result["refused"] == 1 and result["wall_s"] == 605.0
    assert set(result["coverage"]) == {"rolling_friction", "static_friction"}
    rows = list(csv.DictReader((tmp_path / "coverage-real.csv").open()))
    assert len(rows) == 6 and rows[2]["inside"] == "False"
    md = (tmp_path / "coverage-real.md").read_text()
    assert "| rolling_friction | 1/2 = 50% (" in md and "**no**" in md


def test_a_directory_of_another_tier_is_refused(tmp_path):
    truth = draw_truths(draw_box(SESBANIA_BOX), 1, 2318)[0]
    (tmp_path / "twin0.json").write_text(json.dumps(_record(0, truth, True, True)))
    with pytest.raises(ConfigError, match="another tier"):
        run_real_coverage(CASES / "sesbania.toml", [], 1, 7, tmp_path, None, None)


def test_the_command_runs_the_real_tier_and_says_how_in_its_help(tmp_path):
    from typer.testing import CliRunner

    from cotcal.cli import app

    truths = draw_truths(draw_box(SESBANIA_BOX), 2, 2318)
    for i, truth in enumerate(truths):
        (tmp_path / f"twin{i}.json").write_text(json.dumps(_record(i, truth, True, True)))
    args = ["coverage", "--real", str(CASES / "sesbania.toml"), "--twins", "2", "--truth-seed",
            "2318", "--out", str(tmp_path), "--liggghts", "/bin/true"]
    done = CliRunner().invoke(app, args)
    assert done.exit_code == 0, done.output
    assert "2/2 = 100%" in done.output and "(done before)" in done.output
    (tmp_path / "twin1.json").write_text(json.dumps(_record(1, truths[1], False, True)))
    assert CliRunner().invoke(app, args).exit_code == 1  # a range missed its truth
    few = CliRunner().invoke(app, ["coverage", "--twins", "2"])
    assert few.exit_code == 2 and "at least 4" in few.output
    helped = CliRunner().invoke(app, ["coverage", "--help"], env={"COLUMNS": "200"})
    assert "--truth-seed" in helped.output and "resumable" in helped.output
