"""``cotcal measure`` through typer's CliRunner, on dumps and images written to tmp_path."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from cotcal.analysis.heap import synthetic_heap
from cotcal.analysis.photo import render_heap_photo
from cotcal.cli.measure import app, parse_flank
from cotcal.errors import ConfigError
from cotcal.parsers.dump_write import snapshot_from_arrays, write_dump

SETTLE = Path(__file__).resolve().parents[2] / "data" / "liggghts" / "dump.3.8.settle10.1"
R = 0.0025
runner = CliRunner()


def heap_columns(x, y, z, r, *, types=None, v=None, mass=True):
    n = x.size
    cols = {"id": np.arange(1, n + 1), "type": np.ones(n, int) if types is None else types, "x": x, "y": y, "z": z}
    if v is not None:
        cols.update(vx=v[0], vy=v[1], vz=v[2])
    cols["radius"] = r
    if mass:
        cols["mass"] = 85.43 * 4 / 3 * np.pi * r**3
    return cols


def write_heap(path: Path, cols: dict, *, frames=1) -> Path:
    snaps = [snapshot_from_arrays(1000 * (k + 1), cols) for k in range(frames)]
    return write_dump(path, snaps)


def invoke_json(args):
    result = runner.invoke(app, [*args, "--json"])
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout)


@pytest.mark.parametrize("angle", [25.0, 35.0, 45.0, 55.0])
@pytest.mark.parametrize("noise", [0.0, 0.2 * R])
def test_repose_recovers_known_angle(tmp_path, angle, noise):
    x, y, z, r = synthetic_heap(angle, height=0.1, radius=R, noise=noise, seed=11)
    dump = write_heap(tmp_path / "dump.heap", heap_columns(x, y, z, r, v=np.zeros((3, x.size))))
    out = invoke_json(["repose", str(dump)])
    assert {"angle_deg", "left_deg", "right_deg", "per_view", "n_particles", "warnings"} <= set(out)
    assert out["angle_deg"] == pytest.approx(angle, abs=0.3)
    assert out["n_particles"] == x.size
    assert len(out["per_view"]) == 8 and out["timestep"] == 1000
    assert out["warnings"] == []


def test_repose_asymmetric_heap(tmp_path):
    x, y, z, r = synthetic_heap(30.0, 45.0, height=0.1, radius=R)
    dump = write_heap(tmp_path / "dump.heap", heap_columns(x, y, z, r))
    out = invoke_json(["repose", str(dump), "--views", "1", "--flank", "0.2:0.8"])
    assert out["left_deg"] == pytest.approx(30.0, abs=0.3)
    assert out["right_deg"] == pytest.approx(45.0, abs=0.3)
    assert any("no vx vy vz" in w for w in out["warnings"])


def test_repose_excludes_moving_and_other_types(tmp_path):
    x, y, z, r = synthetic_heap(40.0, height=0.06, radius=R)
    n = x.size
    # 5 particles falling onto the apex, 3 of type 2 lying far away on the floor
    xs = np.r_[x, np.zeros(5), 0.5 + 0.01 * np.arange(3)]
    ys = np.r_[y, np.zeros(5), np.zeros(3)]
    zs = np.r_[z, 0.2 + 0.01 * np.arange(5), np.full(3, R)]
    rs = np.full(xs.size, R)
    vz = np.r_[np.zeros(n), np.full(5, -1.5), np.zeros(3)]
    v = np.vstack([np.zeros(xs.size), np.zeros(xs.size), vz])
    types = np.r_[np.ones(n + 5, int), np.full(3, 2)]
    dump = write_heap(tmp_path / "d", heap_columns(xs, ys, zs, rs, types=types, v=v))
    out = invoke_json(["repose", str(dump), "--type", "1"])
    assert out["n_excluded_moving"] == 5 and out["n_particles"] == n
    assert any("excluded 5 moving particles" in w for w in out["warnings"])
    assert out["angle_deg"] == pytest.approx(40.0, abs=0.4)
    # with a generous speed limit the falling particles count (and spoil the apex)
    loose = invoke_json(["repose", str(dump), "--type", "1", "--max-speed", "10"])
    assert loose["n_particles"] == n + 5


def test_repose_human_output_and_plot(tmp_path):
    x, y, z, r = synthetic_heap(40.0, height=0.05, radius=R)
    dump = write_heap(tmp_path / "d", heap_columns(x, y, z, r, v=np.zeros((3, x.size))))
    png = tmp_path / "audit.png"
    result = runner.invoke(app, ["repose", str(dump), "--plot", str(png), "--views", "2"])
    assert result.exit_code == 0, result.output
    assert "angle of repose" in result.stdout and "azimuth" in result.stdout
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_repose_truncated_last_frame_uses_previous(tmp_path):
    x, y, z, r = synthetic_heap(35.0, height=0.06, radius=R)
    dump = write_heap(tmp_path / "d", heap_columns(x, y, z, r), frames=2)
    text = dump.read_text()
    dump.write_text(text[: len(text) - 500])
    out = invoke_json(["repose", str(dump)])
    assert out["timestep"] == 1000
    assert any("incomplete" in w and "using timestep 1000" in w for w in out["warnings"])
    assert out["angle_deg"] == pytest.approx(35.0, abs=0.4)


def test_repose_errors(tmp_path):
    no_atoms = tmp_path / "no_atoms"
    no_atoms.write_text("ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n0\n")
    result = runner.invoke(app, ["repose", str(no_atoms)])
    assert result.exit_code == 5 and "no 'ITEM: ATOMS' section" in result.stderr

    x, y, z, r = synthetic_heap(35.0, height=0.03, radius=R)
    cols = heap_columns(x, y, z, r)
    del cols["radius"]
    missing = write_heap(tmp_path / "missing", cols)
    result = runner.invoke(app, ["repose", str(missing)])
    assert result.exit_code == 5
    assert "lacks column(s) radius; columns present: id type x y z mass" in result.stderr

    ok = write_heap(tmp_path / "ok", heap_columns(x, y, z, r, v=np.ones((3, x.size))))
    result = runner.invoke(app, ["repose", str(ok), "--type", "7"])
    assert result.exit_code == 5 and "no particle of type 7" in result.stderr
    result = runner.invoke(app, ["repose", str(ok)])
    assert result.exit_code == 5 and "has not settled" in result.stderr
    result = runner.invoke(app, ["repose", str(ok), "--flank", "0.8:0.2"])
    assert result.exit_code == 2 and "--flank" in result.stderr
    result = runner.invoke(app, ["repose", str(tmp_path / "nope")])
    assert result.exit_code == 5 and "not found" in result.stderr


def test_repose_on_the_real_liggghts_fixture():
    # nine spheres in one layer + one bouncing sphere: not a heap, and the CLI says why
    result = runner.invoke(app, ["repose", str(SETTLE), "--json"])
    assert result.exit_code == 5
    assert "particle diameters tall" in result.stderr


def test_exposure_on_the_real_liggghts_fixture():
    out = invoke_json(["exposure", str(SETTLE), "--target-type", "2"])
    assert (out["fraction"], out["n_target"], out["n_exposed"]) == (1.0, 1, 1)
    assert out["mass_source"] == "dump mass column" and out["timestep"] == 3000


def test_exposure_density_and_threshold(tmp_path):
    # residue (type 2) half covered by a type-1 sphere lying on it
    cols = heap_columns(
        np.array([0.0, 0.012]),
        np.zeros(2),
        np.array([0.015, 0.045]),
        np.array([0.015, 0.015]),
        types=np.array([2, 1]),
        mass=False,
    )
    dump = write_heap(tmp_path / "d", cols)
    result = runner.invoke(app, ["exposure", str(dump), "--target-type", "2"])
    assert result.exit_code == 2 and "--density" in result.stderr
    args = ["exposure", str(dump), "--target-type", "2", "--density", "85.43", "--pixel", "0.0005"]
    assert invoke_json([*args, "--visible", "0.25"])["fraction"] == 1.0
    assert invoke_json([*args, "--visible", "0.75"])["fraction"] == 0.0
    png = tmp_path / "top.png"
    result = runner.invoke(app, [*args, "--plot", str(png)])
    assert result.exit_code == 0 and "exposed fraction" in result.stdout
    assert png.exists()
    result = runner.invoke(app, ["exposure", str(dump), "--target-type", "3", "--density", "1"])
    assert result.exit_code == 5 and "types present: 1, 2" in result.stderr


def test_repose_photo(tmp_path):
    from skimage.io import imsave

    img = render_heap_photo(30.0, 45.0, noise=0.05, gradient=0.4, height_px=120)
    path = tmp_path / "heap.png"
    imsave(path, (img * 255).astype(np.uint8), check_contrast=False)
    out = invoke_json(["repose-photo", str(path)])
    assert out["left_deg"] == pytest.approx(30.0, abs=0.5)
    assert out["right_deg"] == pytest.approx(45.0, abs=0.5)
    assert {"angle_deg", "per_view", "n_particles", "warnings"} <= set(out)
    png = tmp_path / "audit.png"
    result = runner.invoke(app, ["repose-photo", str(path), "--plot", str(png)])
    assert result.exit_code == 0 and png.exists()
    bad = tmp_path / "bad.png"
    bad.write_text("not an image")
    result = runner.invoke(app, ["repose-photo", str(bad)])
    assert result.exit_code == 2 and "cannot be read as an image" in result.stderr


def test_parse_flank():
    assert parse_flank("0.25:0.75") == (0.25, 0.75)
    with pytest.raises(ConfigError, match="LO:HI"):
        parse_flank("a:b")
    with pytest.raises(ConfigError, match="0 <= LO < HI <= 1"):
        parse_flank("0.5:0.5")
