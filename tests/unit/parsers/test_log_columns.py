"""Log and column parsers on small real LIGGGHTS fixtures (tests/data/liggghts)."""

from __future__ import annotations

import re

import numpy as np
import pytest

from cotcal.errors import ParseError
from cotcal.parsers.columns import parse_columns, read_columns
from cotcal.parsers.log import parse_log, read_log


def test_real_drop_log(data_dir):
    log = read_log(data_dir / "liggghts" / "log.3.8.drop.1")
    assert log.completed
    assert log.errors == ()
    assert len(log.runs) == 1
    run = log.runs[0]
    assert list(run) == ["Step", "Atoms", "KinEng"]
    assert run["Step"][-1] == 19325
    assert set(run["Atoms"]) == {1}


def test_real_error_log(data_dir):
    log = read_log(data_dir / "liggghts" / "log.3.8.unknown-command.1")
    assert not log.completed
    assert log.errors == ("ERROR: Unknown command: foo_bar 1 2 3 (./src/input.cpp:259)",)


def test_echoed_print_command_is_not_completion():
    assert not parse_log('print "COTCAL_RUN_COMPLETE"\n').completed
    assert parse_log('print "COTCAL_RUN_COMPLETE"\nCOTCAL_RUN_COMPLETE\n').completed


def test_truncated_run_keeps_rows():
    text = "Step Atoms\n0 1\n10 1\n20"
    log = parse_log(text)
    assert list(log.runs[0]["Step"]) == [0, 10]
    assert not log.completed


def test_error_overrides_marker():
    log = parse_log("COTCAL_RUN_COMPLETE\nERROR: boom\n")
    assert not log.completed


def test_real_trajectory(data_dir):
    traj = read_columns(data_dir / "liggghts" / "trajectory.3.8.drop.1")
    assert set(traj) == {"t", "gap", "vz"}
    assert traj["gap"][0] == pytest.approx(0.3, abs=1e-6)
    assert traj["gap"].min() < 0  # the impact is in the file


def test_columns_errors(tmp_path):
    with pytest.raises(ParseError, match="empty file"):
        parse_columns("", "x.txt")
    with pytest.raises(ParseError, match="no data rows"):
        parse_columns("t gap vz\n", "x.txt")
    with pytest.raises(ParseError, match="missing"):
        read_columns(tmp_path / "none.txt")
    with pytest.raises(ParseError, match="non-numeric"):
        parse_columns("a b\n1 x\n", "x.txt")


def test_columns_truncated_last_line():
    cols = parse_columns("a b\n1 2\n3 4\n5", "x.txt")
    assert list(cols["a"]) == [1, 3]


def test_lost_particles_and_nan_are_failures(tmp_path):
    from cotcal.runner import judge_run

    run_dir = tmp_path
    (run_dir / "stdout.txt").write_text("")
    (run_dir / "stderr.txt").write_text("")
    body = "Step Atoms KinEng\n0 19 0.1\n100 19 0.1\n200 {atoms} {ke}\nLoop time of 1\nCOTCAL_RUN_COMPLETE\n"
    (run_dir / "log.liggghts").write_text(body.format(atoms=12, ke=0.1))
    record = judge_run(run_dir, 0, 1.0, False, 10)
    assert not record.completed and record.reason.startswith("particles lost: 19 → 12")
    (run_dir / "log.liggghts").write_text(body.format(atoms=19, ke="nan"))
    record = judge_run(run_dir, 0, 1.0, False, 10)
    assert not record.completed and "diverged" in record.reason
    (run_dir / "log.liggghts").write_text(body.format(atoms=19, ke=0.2))
    assert judge_run(run_dir, 0, 1.0, False, 10).completed


def _slow_columns(text: str) -> dict:
    from cotcal.parsers import columns

    saved, columns._FAST_MIN_CHARS = columns._FAST_MIN_CHARS, float("inf")
    try:
        return parse_columns(text, "x.txt")
    finally:
        columns._FAST_MIN_CHARS = saved


@pytest.mark.parametrize("digits", ["repr", ".15g", ".8g"])
def test_large_bodies_read_through_pandas_give_the_same_arrays(digits):
    """A drop trajectory (~2000 rows) goes through pandas' C parser: the same bits as
    np.loadtxt, whatever the digits written."""
    from cotcal.parsers import columns

    rng = np.random.default_rng(len(digits))
    values = rng.random((3000, 3)) * 10.0 ** rng.integers(-9, 3, (3000, 3)) * rng.choice([-1, 1], (3000, 3))
    fmt = repr if digits == "repr" else (lambda v: format(v, digits))
    text = "t gap vz\n" + "\n".join(" ".join(fmt(float(v)) for v in row) for row in values) + "\n"
    assert columns._columns_fast(text, ["t", "gap", "vz"]) is not None  # the fast path is taken
    fast, slow = parse_columns(text, "x.txt"), _slow_columns(text)
    for name in ("t", "gap", "vz"):
        np.testing.assert_array_equal(fast[name], slow[name])
        assert fast[name].dtype == np.float64


@pytest.mark.parametrize("damage", ["truncated", "non-numeric", "blank", "comment", "extra", "nan"])
def test_large_bodies_that_are_not_plain_take_the_line_filter(damage):
    rows = [f"{i * 1e-4:.12g} {0.3 - i * 1e-5:.15g} {-i * 1e-3:.15g}" for i in range(4000)]
    if damage == "truncated":
        rows[-1] = rows[-1].rsplit(" ", 1)[0]
    elif damage == "non-numeric":
        rows[10] = "1 x 2"
    elif damage == "blank":
        rows.insert(5, "   ")
    elif damage == "comment":
        rows.insert(5, "# restart")
    elif damage == "extra":
        rows[7] += " 4"
    else:
        rows[3] = "nan 1 2"
    text = "t gap vz\n" + "\n".join(rows) + "\n"
    try:
        want = _slow_columns(text)
    except ParseError as err:
        with pytest.raises(ParseError, match=re.escape(str(err))):
            parse_columns(text, "x.txt")
        return
    got = parse_columns(text, "x.txt")
    for name in want:
        np.testing.assert_array_equal(got[name], want[name])
