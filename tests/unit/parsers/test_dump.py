"""Tests of the ``dump custom`` reader on a real LIGGGHTS 3.8 dump and on synthetic variants."""

from __future__ import annotations

import gzip
import re
from pathlib import Path

import numpy as np
import pytest

from cotcal.errors import ParseError
from cotcal.parsers import dump as dump_mod
from cotcal.parsers import dump_frames
from cotcal.parsers.dump import iter_dump, parse_dump, read_last_frame, require_columns
from cotcal.parsers.dump_write import format_dump, snapshot_from_arrays, write_dump

DATA = Path(__file__).resolve().parents[2] / "data" / "liggghts"
# 10 spheres (9 of type 1, r = 10 mm; one of type 2, r = 15 mm) settling on a primitive
# zplane, LIGGGHTS 3.8.0 (Debian), serial, `dump custom 1500 ... id type x y z vx vy vz
# radius mass`, 3000 steps of 1e-4 s: frames at steps 0, 1500, 3000.
SETTLE = DATA / "dump.3.8.settle10.1"


@pytest.fixture(autouse=True, params=["default", "pandas-everywhere"])
def atom_parser(request, monkeypatch):
    """Every test twice: atom blocks under 64 KiB read by np.loadtxt (the default), and every
    block offered to pandas' parser first, so that its fallbacks give the same errors."""
    if request.param == "pandas-everywhere":
        monkeypatch.setattr(dump_frames, "_FAST_MIN_BYTES", 0)
    return request.param


@pytest.fixture
def settle_text() -> str:
    return SETTLE.read_text()


@pytest.fixture
def lammpsdump():
    """Factory of dump text, in the spirit of ASE's ``lammpsdump`` fixture."""

    def factory(
        *,
        timesteps=(0, 100),
        n=3,
        columns="id type x y z radius",
        bounds="ff ff ff",
        rows=None,
        extra_items="",
    ) -> str:
        ncol = len(columns.split())
        out = []
        for ts in timesteps:
            out.append(f"{extra_items}ITEM: TIMESTEP\n{ts}\nITEM: NUMBER OF ATOMS\n{n}\n")
            out.append(f"ITEM: BOX BOUNDS {bounds}\n-1 1\n-2 2\n0 3\n")
            out.append(f"ITEM: ATOMS {columns}\n")
            if rows is not None:
                out.append(rows)
            else:
                for i in range(n):
                    vals = [str(i + 1), "1"] + [f"{0.1 * (i + k) + ts:g}" for k in range(ncol - 2)]
                    out.append(" ".join(vals) + " \n")
        return "".join(out)

    return factory


# ----------------------------------------------------------------------------- real fixture


def test_real_liggghts_dump_all_frames():
    frames = list(iter_dump(SETTLE))
    assert [f.timestep for f in frames] == [0, 1500, 3000]
    last = frames[-1]
    assert last.columns == ("id", "type", "x", "y", "z", "vx", "vy", "vz", "radius", "mass")
    assert last.n_atoms == 10
    assert last.boundary == ("ff", "ff", "ff")
    np.testing.assert_array_equal(last.box, [[-0.1, 0.1], [-0.1, 0.1], [0.0, 0.3]])
    assert last.data["id"].dtype == np.int64
    assert last.data["id"].tolist() == list(range(1, 11))
    assert last.data["type"].tolist() == [1] * 9 + [2]
    assert last.data["z"][9] == pytest.approx(0.051382)
    assert last.data["radius"][9] == pytest.approx(0.015)
    assert last.data["mass"][0] == pytest.approx(0.000357848)
    # the nine small spheres rest on the plane: centre at r minus a small overlap
    np.testing.assert_allclose(last.data["z"][:9], 0.00999562)
    with pytest.raises(ValueError):
        last.data["z"][0] = 1.0  # read-only arrays


def test_real_dump_parse_text_equals_stream(settle_text):
    a = parse_dump(settle_text)
    b = list(iter_dump(SETTLE))
    assert len(a) == len(b) == 3
    for fa, fb in zip(a, b, strict=True):
        assert fa.timestep == fb.timestep
        for col in fa.columns:
            np.testing.assert_array_equal(fa.data[col], fb.data[col])


def test_real_dump_last_frame():
    snap, warnings = read_last_frame(SETTLE)
    assert snap.timestep == 3000
    assert warnings == []
    require_columns(snap, ["x", "y", "z", "radius", "mass"])


def _last_frame_start(text: str) -> int:
    return text.rindex("ITEM: TIMESTEP")


def test_every_truncation_of_the_last_frame_falls_back(tmp_path, settle_text, atom_parser):
    """Cut the real dump at every byte inside its last frame: the frame of step 1500 is used."""
    start = _last_frame_start(settle_text)
    path = tmp_path / "dump.cut"
    stride = 1 if atom_parser == "default" else 7  # pandas costs ~1 ms a block
    for cut in range(start + 1, len(settle_text), stride):
        path.write_text(settle_text[:cut])
        snap, warnings = read_last_frame(path)
        assert snap.timestep == 1500, cut
        assert len(warnings) == 1, (cut, warnings)
        assert "incomplete" in warnings[0]
        seq_warnings: list[str] = []
        assert [f.timestep for f in iter_dump(path, warnings=seq_warnings)] == [0, 1500]
        assert len(seq_warnings) == 1 and "incomplete" in seq_warnings[0]


def test_truncated_atom_block_message(tmp_path, settle_text):
    path = tmp_path / "dump.cut"
    path.write_text(settle_text[: settle_text.rindex("7 1 -0.05")])
    snap, warnings = read_last_frame(path)
    assert snap.timestep == 1500
    assert re.search(
        r"timestep 3000\).*10 atom lines declared, 6 complete.*using timestep 1500", warnings[0]
    )
    with pytest.raises(ParseError, match="incomplete.*read_last_frame"):
        list(iter_dump(path))
    with pytest.raises(ParseError, match="incomplete"):
        parse_dump(path.read_text())


def test_clean_end_after_a_frame_has_no_warning(tmp_path, settle_text):
    path = tmp_path / "dump.two"
    path.write_text(settle_text[: _last_frame_start(settle_text)])
    snap, warnings = read_last_frame(path)
    assert (snap.timestep, warnings) == (1500, [])


def test_only_frame_truncated_is_an_error(tmp_path, settle_text):
    path = tmp_path / "dump.one"
    path.write_text(settle_text[: settle_text.index("5 1 0 0 0.06")])
    with pytest.raises(ParseError, match="no complete frame"):
        read_last_frame(path)
    with pytest.raises(ParseError, match="no complete frame"):
        list(iter_dump(path, warnings=[]))


def test_gzip_dump(tmp_path, settle_text):
    path = tmp_path / "dump.settle.gz"
    with gzip.open(path, "wt") as handle:
        handle.write(settle_text)
    assert [f.timestep for f in iter_dump(path)] == [0, 1500, 3000]
    snap, warnings = read_last_frame(path)
    assert (snap.timestep, warnings) == (3000, [])


# ----------------------------------------------------------------------------- backwards scan


@pytest.mark.parametrize("chunk", [3, 7, 13, 14, 15, 64, 1 << 20])
def test_backward_marker_scan_matches_forward(monkeypatch, tmp_path, lammpsdump, chunk):
    text = lammpsdump(timesteps=(0, 5, 10, 15), n=2)
    path = tmp_path / "d"
    path.write_text(text)
    monkeypatch.setattr(dump_mod, "_SCAN_CHUNK", chunk)
    expected = [m.start() for m in re.finditer(r"(?m)^ITEM: TIMESTEP", text)]
    with open(path, "rb") as stream:
        found = list(dump_mod._marker_offsets_backward(stream, path.stat().st_size))
    assert found == expected[::-1]
    snap, warnings = read_last_frame(path)
    assert (snap.timestep, warnings) == (15, [])


# ----------------------------------------------------------------------------- format variants


def test_synthetic_values_and_types(lammpsdump):
    frames = parse_dump(lammpsdump(timesteps=(0, 100), n=3))
    assert [f.timestep for f in frames] == [0, 100]
    f = frames[1]
    np.testing.assert_allclose(f.data["x"], [100.0, 100.1, 100.2])
    np.testing.assert_allclose(f.data["radius"], [100.3, 100.4, 100.5])
    np.testing.assert_array_equal(f.box, [[-1, 1], [-2, 2], [0, 3]])
    assert f.data["type"].dtype == np.int64 and f.data["x"].dtype == np.float64


def test_triclinic_box():
    text = (
        "ITEM: TIMESTEP\n7\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS xy xz yz pp pp ff\n"
        "0 1 0.1\n0 2 0.2\n0 3 0.3\nITEM: ATOMS id x y z\n1 0.5 0.5 0.5\n"
    )
    (snap,) = parse_dump(text)
    assert snap.boundary == ("pp", "pp", "ff")
    np.testing.assert_array_equal(snap.tilt, [0.1, 0.2, 0.3])
    np.testing.assert_array_equal(snap.box, [[0, 1], [0, 2], [0, 3]])


def test_units_and_time_items_are_accepted(lammpsdump):
    frames = parse_dump(lammpsdump(extra_items="ITEM: UNITS\nsi\nITEM: TIME\n0.25\n"))
    assert [f.timestep for f in frames] == [0, 100]


def test_zero_atoms():
    text = (
        "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n0\nITEM: BOX BOUNDS ff ff ff\n"
        "0 1\n0 1\n0 1\nITEM: ATOMS id type x y z radius\n"
    )
    (snap,) = parse_dump(text)
    assert snap.n_atoms == 0 and snap.data["x"].shape == (0,)


def test_select_and_getitem(lammpsdump):
    snap = parse_dump(lammpsdump(n=4))[0]
    sub = snap.select(snap["id"] % 2 == 0)
    assert sub["id"].tolist() == [2, 4] and sub.columns == snap.columns
    with pytest.raises(ParseError, match="lacks column"):
        snap["vx"]


def test_roundtrip_write_parse(tmp_path):
    rng = np.random.default_rng(0)
    snap = snapshot_from_arrays(
        42,
        {
            "id": np.arange(1, 6),
            "type": [1, 2, 1, 2, 1],
            "x": rng.random(5),
            "y": rng.random(5),
            "z": rng.random(5),
            "radius": rng.random(5),
        },
        box=[[-1, 1], [-1, 1], [0, 2]],
    )
    path = write_dump(tmp_path / "d", [snap, snap], float_format="%.17g")
    frames = list(iter_dump(path))
    assert [f.timestep for f in frames] == [42, 42]
    for col in snap.columns:
        np.testing.assert_array_equal(frames[1].data[col], snap.data[col])
    assert format_dump([snap, snap], float_format="%.17g") == path.read_text()


@pytest.mark.parametrize("layout", ["liggghts", "lammps", "padded", "nan", "gzip"])
def test_big_frames_equal_python_float(tmp_path, monkeypatch, layout):
    """Frames of 1500 atoms (~0.2 MB: the bulk parser's size, read in several chunks) hold the
    values Python's float() gives for each token, to the bit, whichever parser took the block.

    Rows get shorter down each block (17 digits, then %g), so a chunk sized from the mean line
    length runs past the block and the next frame starts from what was read ahead. Layouts:
    LIGGGHTS' trailing space, LAMMPS' bare lines, padded columns (the whitespace parser),
    a ``nan`` (pandas refuses it: np.loadtxt's path), and the LIGGGHTS layout gzipped.
    """
    rng = np.random.default_rng(7)
    n, columns = 1500, ("id", "type", "x", "y", "z", "vx", "vy", "vz", "radius")
    sep, lead, end = {"padded": ("   ", "  ", "\n"), "lammps": (" ", "", "\n")}.get(layout, (" ", "", " \n"))
    expected, chunks = {}, []
    for step in (0, 10, 20):
        values = rng.standard_normal((n, 7)) * 10.0 ** rng.integers(-300, 300, (n, 7))
        values[0, 0], values[1, 1], values[2, 2] = -0.0, 1e-320, np.inf  # sign, subnormal, inf
        rows = [[str(i + 1), str(1 + i % 3)] + [("{:.17g}" if i < n // 2 else "{:g}").format(v) for v in values[i]]
                for i in range(n)]
        if layout == "nan" and step == 10:
            rows[1234][4] = "nan"
        expected[step] = [[float(row[j]) for row in rows] for j in range(len(columns))]
        chunks.append(f"ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ATOMS\n{n}\n")
        chunks.append(f"ITEM: BOX BOUNDS ff ff ff\n0 1\n0 1\n0 1\nITEM: ATOMS {' '.join(columns)}\n")
        chunks.extend(lead + sep.join(row) + end for row in rows)
    text = "".join(chunks)
    path = tmp_path / ("dump.big.gz" if layout == "gzip" else "dump.big")
    with gzip.open(path, "wt") if layout == "gzip" else open(path, "w") as handle:
        handle.write(text)
    used = []  # what pandas' parser gave for each block (None: np.loadtxt's path)
    fast = dump_frames._columns_fast
    monkeypatch.setattr(dump_frames, "_columns_fast", lambda *a: used.append(fast(*a)) or used[-1])

    read = list(iter_dump(path))
    assert [u is not None for u in used] == [True, layout != "nan", True]
    last, warnings = read_last_frame(path)
    assert warnings == [] and last.timestep == 20
    for snap in [*read, *parse_dump(text), last]:
        assert snap.columns == columns and snap.n_atoms == n
        for name, want in zip(columns, expected[snap.timestep], strict=True):
            assert not snap[name].flags.writeable
            if name in ("id", "type"):
                assert snap[name].dtype == np.int64 and snap[name].tolist() == [int(v) for v in want]
            else:  # bit patterns: -0.0 and 0.0 differ, nan equals nan
                np.testing.assert_array_equal(snap[name].view(np.int64), np.array(want).view(np.int64))


def test_big_frame_errors_are_the_small_ones(tmp_path):
    """A malformed line deep in a big block is named as np.loadtxt's path names it."""
    n = 3000
    rows = [f"{i + 1} 1 {i * 1e-3:.9g} 0.25 0.5 0.001" for i in range(n)]
    head = f"ITEM: TIMESTEP\n5\nITEM: NUMBER OF ATOMS\n{n}\nITEM: BOX BOUNDS ff ff ff\n0 1\n0 1\n0 1\n"
    head += "ITEM: ATOMS id type x y z radius\n"
    bad = rows.copy()
    bad[2500] = "2501 1 0.1 0.2 0.3"
    with pytest.raises(ParseError, match=r"line 2510: expected 6 values .* found 5"):
        parse_dump(head + "\n".join(bad) + "\n")
    bad[2500] = "2501 1 0.1 0.2 0.3 0.001 7"
    with pytest.raises(ParseError, match=r"line 2510: expected 6 values .* found 7"):
        parse_dump(head + "\n".join(bad) + "\n")
    bad[2500] = "2501 1 0.1 0.2 abc 0.001"
    with pytest.raises(ParseError, match=r"line 2510: non-numeric value 'abc'"):
        parse_dump(head + "\n".join(bad) + "\n")
    path = tmp_path / "dump.cut"
    path.write_text(head + "\n".join(rows)[:-3])
    with pytest.raises(ParseError, match=rf"{n} atom lines declared, {n - 1} complete \(the last line"):
        list(iter_dump(path))


# ----------------------------------------------------------------------------- errors


def test_empty_file(tmp_path):
    path = tmp_path / "empty"
    path.write_text("")
    with pytest.raises(ParseError, match="empty dump"):
        read_last_frame(path)
    with pytest.raises(ParseError, match="empty dump"):
        list(iter_dump(path))
    with pytest.raises(ParseError, match="empty dump"):
        parse_dump("\n\n")


def test_missing_file(tmp_path):
    with pytest.raises(ParseError, match="not found"):
        read_last_frame(tmp_path / "nope")


def test_no_atoms_section():
    text = "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS ff ff ff\n0 1\n0 1\n0 1\n"
    with pytest.raises(ParseError, match=r"no 'ITEM: ATOMS' section.*TIMESTEP, NUMBER OF ATOMS"):
        parse_dump(text)


def test_dump_local_is_not_a_custom_dump(tmp_path):
    text = (
        "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ENTRIES\n1\nITEM: BOX BOUNDS ff ff ff\n0 1\n0 1\n0 1\n"
        "ITEM: ENTRIES c_pg[1] c_pg[2]\n0.1 0.2\n"
    )
    with pytest.raises(ParseError, match="no 'ITEM: ATOMS' section.*ENTRIES"):
        parse_dump(text)
    path = tmp_path / "local"
    path.write_text(text + text.replace("TIMESTEP\n0", "TIMESTEP\n5"))
    with pytest.raises(ParseError, match="timestep 0 has no 'ITEM: ATOMS' section"):
        read_last_frame(path)


def test_not_a_dump():
    with pytest.raises(ParseError, match="not a LAMMPS/LIGGGHTS dump"):
        parse_dump("LIGGGHTS (Version LIGGGHTS-PUBLIC 3.8.0)\n")


def test_non_numeric_value(lammpsdump):
    text = lammpsdump(timesteps=(0,), n=3).replace("2 1 0.1", "2 1 abc", 1)
    with pytest.raises(ParseError, match=r"line 11: non-numeric value 'abc'"):
        parse_dump(text)


def test_ragged_atom_line(lammpsdump):
    rows = "1 1 0 0 0 0.1\n2 1 0 0 0\n3 1 0 0 0 0.1\n"
    with pytest.raises(ParseError, match=r"line 11: expected 6 values .* found 5"):
        parse_dump(lammpsdump(timesteps=(0,), rows=rows))


def test_count_larger_than_block(lammpsdump):
    rows = "1 1 0 0 0 0.1\n2 1 0 0 0 0.1\n"  # NUMBER OF ATOMS says 3
    with pytest.raises(ParseError, match="declares 3 atoms but only 2 atom lines"):
        parse_dump(lammpsdump(timesteps=(0, 1), rows=rows))


def test_bad_timestep_value():
    with pytest.raises(ParseError, match="expected an integer after 'ITEM: TIMESTEP'"):
        parse_dump("ITEM: TIMESTEP\nabc\n")


def test_duplicate_columns(lammpsdump):
    with pytest.raises(ParseError, match="duplicate column"):
        parse_dump(lammpsdump(columns="id type x x z radius"))


def test_require_columns_names_what_is_there(lammpsdump):
    snap = parse_dump(lammpsdump(columns="id type x y z"))[0]
    message = r"lacks column\(s\) radius; columns present: id type x y z"
    with pytest.raises(ParseError, match=message):
        require_columns(snap, ["x", "y", "z", "radius"])
