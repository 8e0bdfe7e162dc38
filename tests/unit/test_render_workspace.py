"""Deck rendering, point hashing and the run-directory store."""

from __future__ import annotations

import json

import pytest

from cotcal.config import load_case
from cotcal.errors import CampaignLocked, RenderError
from cotcal.render import COMPLETION_MARKER, render_deck
from cotcal.vtests import drop
from cotcal.workspace import CampaignLock, PointSpec, write_json_atomic


def test_drop_deck_has_marker_switches_and_values(cotton_case_path):
    case = load_case(cotton_case_path)
    setup = case.tests.drop.setups[1]
    spec = drop.make_point(case, setup, 0.31, "sweep")
    deck = spec.files["in.liggghts"]
    assert deck.rstrip().endswith(f'print "{COMPLETION_MARKER}"')
    assert "soft_particles  yes" in deck and "hard_particles  yes" in deck
    assert "peratomtypepair 2 0.31 0.31 0.31 0.31" in deck
    assert "youngsModulus peratomtype 9790 2.0644e+11" in deck
    assert "facet normal" in spec.files["plate.stl"]


def test_gravity_off_removes_the_gravity_fix(cotton_case_path):
    case = load_case(cotton_case_path)
    spec = drop.make_point(case, case.tests.drop.setups[0], 0.3, "check", gravity=0.0,
                           initial_velocity=-2.4, start_gap=0.01, duration=0.05)
    assert "fix gravi" not in spec.files["in.liggghts"]
    assert "vz -2.4" in spec.files["in.liggghts"]


def test_missing_template_variable_is_a_render_error():
    with pytest.raises(RenderError, match="drop.liggghts.j2.*undefined"):
        render_deck("drop.liggghts.j2", {})


def test_point_id_depends_on_inputs_only(cotton_case_path):
    case = load_case(cotton_case_path)
    setup = case.tests.drop.setups[0]
    a = drop.make_point(case, setup, 0.3, "sweep")
    b = drop.make_point(case, setup, 0.3, "verify")  # same inputs, other label: same point
    c = drop.make_point(case, setup, 0.31, "sweep")
    assert a.point_id == b.point_id != c.point_id
    assert len(a.point_id) == 12


def test_point_id_includes_measure_options():
    a = PointSpec("drop", {}, {"in.liggghts": "x"})
    b = PointSpec("drop", {}, {"in.liggghts": "x"}, {"velocity_ratio": True})
    assert a.point_id != b.point_id


def test_atomic_json_leaves_no_temp(tmp_path):
    write_json_atomic(tmp_path / "r.json", {"x": float("nan"), "y": 1})
    assert json.loads((tmp_path / "r.json").read_text()) == {"x": None, "y": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["r.json"]


def test_lock_refuses_a_second_holder(tmp_path):
    with CampaignLock(tmp_path):
        # a second open file description on the same lock file conflicts, like another process
        with pytest.raises(CampaignLocked, match="in use by cotcal"):
            with CampaignLock(tmp_path):
                pass
    with CampaignLock(tmp_path):  # released
        pass


def test_a_reused_point_carries_the_labels_of_the_campaign_that_asks_for_it(tmp_path):
    """Labels are not part of the point hash: a run made by an earlier campaign (here labelled
    as a plain replicate) is reused by a later one that labels it as a sensitivity variant; the
    later campaign must see its own labels, or it would file the run under the wrong group."""
    from cotcal.pipeline import execute_point
    from cotcal.runner import RunnerSettings
    from cotcal.workspace import point_dir

    files = {"in.liggghts": "# deck\n"}
    earlier = PointSpec(test="spread", labels={"condition": "test1", "replicate": 0},
                        files=files)
    later = PointSpec(test="spread", labels={"condition": "test1", "replicate": 0,
                                             "check": "sensitivity", "variant": "wrong_low"},
                      files=files)
    assert earlier.point_id == later.point_id
    run_dir = point_dir(tmp_path, earlier)
    run_dir.mkdir(parents=True)
    write_json_atomic(run_dir / "result.json", {"point_id": earlier.point_id, "status": "ok",
                                                "labels": earlier.labels, "responses": {}})
    result = execute_point(later, str(tmp_path), RunnerSettings("/nonexistent/liggghts"))
    assert result["cached"] and result["labels"] == later.labels


def test_audit_images_are_drawn_for_one_run_in_audit_every_and_leave_the_point_id_alone(cotton_case_path):
    from cotcal.vtests import repose

    params = {"restitution": 0.4, "rolling_friction": 0.16, "static_friction": 0.88,
              "cohesion_energy_density": 1000.0}
    case = load_case(cotton_case_path)
    drawn = [repose.make_point(case, params, phase="p", replicate=r).output_options["audit"]
             for r in range(17)]
    assert [r for r, d in enumerate(drawn) if d] == [0, 8, 16]
    every = load_case(cotton_case_path, ["tests.repose.audit_every=1"])
    assert all(repose.make_point(every, params, phase="p", replicate=r).output_options["audit"]
               for r in range(3))
    # an audit image is an output, not an input: switching it off keeps the run's identity
    off = load_case(cotton_case_path, ["tests.repose.audit_images=false"])
    assert repose.make_point(off, params, phase="p", replicate=0).point_id == \
        repose.make_point(case, params, phase="p", replicate=0).point_id


def test_a_new_measure_version_gives_the_point_a_new_directory():
    base = dict(test="t", labels={}, files={"in.liggghts": "run 1\n"}, measure_options={"a": 1})
    assert PointSpec(**base).point_id == PointSpec(**base, measure_version=1).point_id
    assert PointSpec(**base).point_id != PointSpec(**base, measure_version=2).point_id
