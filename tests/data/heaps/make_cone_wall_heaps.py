"""Regenerate the LIGGGHTS cone-wall heaps of issue #22 (``dump.3.8.cone_wall_<angle>deg.<date>.1.gz``).

Each heap is a real LIGGGHTS packing whose angle is known by construction: spheres of radius
2.5-3.5 mm (five classes) are poured in waves into a fixed conical funnel whose wall stands at
the heap angle from the horizontal (rows of ``cotcal.meshes.funnel``, 256 facets round, on a
flat floor 10 mm across), settled under gravity and struck off at the height that keeps about
``N_KEEP`` spheres (deck: ``cone_wall.liggghts`` next to this file). The final frame, after the
strike-off, is the fixture; the unit tests turn it upside down, so the wall the outer spheres rest
against becomes the heap's flank. The wall is a 256-facet pyramid with its vertices on the cone: along a facet's
centre line it is steeper than the cone by 0.5·sin(2θ)·(1/cos(π/256) − 1) rad, at most 0.0022°.

Usage (one LIGGGHTS process at a time, a few minutes per angle on one core)::

    .venv/bin/python tests/data/heaps/make_cone_wall_heaps.py [ANGLE ...]

Writes ``tests/data/heaps/dump.3.8.cone_wall_<angle, p for the point>deg.<YYYYMMDD>.1.gz``
and prints, per heap, the spheres kept, the settling time and how far the spheres' surfaces lie
from the wall cone (negative: pressed into it).
"""

from __future__ import annotations

import datetime
import gzip
import math
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

from cotcal import meshes
from cotcal.parsers.dump import read_last_frame
from cotcal.runner import RunnerSettings, run_liggghts

HERE = Path(__file__).resolve().parent
DECK = HERE / "cone_wall.liggghts"
ANGLES = (28.0, 36.5, 47.46, 55.0)
R_MAX = 0.0035
RADII = (0.0025, 0.00275, 0.003, 0.00325, 0.0035)  # the deck's five classes, equal weights
V_MEAN = 4.0 / 3.0 * math.pi * float(np.mean(np.array(RADII) ** 3))
N_KEEP = 2000  # spheres below the strike-off
PACKING = 0.6  # assumed for sizing only
OUTLET = 0.010  # m: diameter of the funnel's bottom, closed by a flat floor (z = 0)
SEGMENTS = 256  # facets around the funnel
DT = 4e-5  # s: 0.19 T_R of the smallest sphere (E 1e7, rho 2500, nu 0.3)


def tag(angle_deg: float) -> str:
    """The angle as it appears in a fixture name: 36.5 -> '36p5', 28 -> '28'."""
    return f"{angle_deg:g}".replace(".", "p")


def geometry(angle_deg: float) -> dict[str, float]:
    """Funnel, insertion region and strike-off for one wall angle (m)."""
    tan_t = math.tan(math.radians(angle_deg))

    def rho(z):  # funnel radius at height z
        return OUTLET / 2 + z / tan_t

    def volume(h):  # funnel volume below h
        return math.pi / 3.0 * (rho(h) ** 2 * (h + OUTLET / 2 * tan_t) - (OUTLET / 2) ** 3 * tan_t)

    def height_for(v):
        lo, hi = 0.0, 1.0
        for _ in range(60):
            mid = (lo + hi) / 2
            lo, hi = (mid, hi) if volume(mid) < v else (lo, mid)
        return lo

    zcut = height_for(N_KEEP * V_MEAN / PACKING)
    zfill = zcut + 4 * R_MAX  # the settled surface at the wall must stay above the cut
    n_total = int(math.ceil(volume(zfill) * PACKING / V_MEAN))
    zins0 = zfill + 4 * R_MAX
    rins = rho(zins0) - 2 * R_MAX
    zins1 = zins0 + 0.05
    height = zins0 + 0.01  # funnel top; the spheres fall from up to 40 mm above it
    n_wave = int(0.25 * math.pi * rins**2 * 0.05 / V_MEAN)  # 25 % volume fraction
    waves = int(math.ceil(n_total / n_wave))
    n_wave = int(math.ceil(n_total / waves))
    fall = math.sqrt(2 * zins1 / 9.81)  # s: a wave clears the region well within this
    wave_steps = int(math.ceil(fall / DT))
    return {
        "zcut": zcut, "n_total": n_total, "zins0": zins0, "zins1": zins1, "rins": rins,
        "height": height, "ztop": zins0 + 0.05, "n_wave": n_wave, "waves": waves, "wave_steps": wave_steps,
        "box": rho(zins1) + 0.01,
    }


def funnel(angle_deg: float, height: float):
    """The funnel wall as rows of ``cotcal.meshes.funnel`` frusta, each row about as tall as 20
    facet widths (LIGGGHTS rejects triangles with an angle under 0.057 deg, and warns under 0.5)."""
    tan_t, cos_t = math.tan(math.radians(angle_deg)), math.cos(math.radians(angle_deg))
    rows, z = [], 0.0
    while z < height - 1e-9:
        rho = OUTLET / 2 + z / tan_t
        dz = min(20 * 2 * math.pi * rho / SEGMENTS * cos_t * tan_t, height - z)
        rows.append(meshes.funnel(2 * rho, 90.0 - angle_deg, dz, outlet_z=z, segments=SEGMENTS))
        z += dz
    return meshes.merge(*rows)


def run(angle_deg: float, out_dir: Path, stamp: str) -> Path:
    g = geometry(angle_deg)
    work = Path(tempfile.mkdtemp(prefix=f"cone_wall_{angle_deg:g}_"))
    (work / "funnel.stl").write_text(meshes.stl_text(funnel(angle_deg, g["height"])))
    shutil.copy(DECK, work / "in.liggghts")
    variables = {
        "BOX": g["box"], "ZTOP": g["ztop"] + 0.005, "DT": DT, "RINS": g["rins"],
        "ZINS0": g["zins0"], "ZINS1": g["zins1"], "NWAVE": g["n_wave"],
        "WAVE_STEPS": g["wave_steps"], "POUR_STEPS": (g["waves"] - 1) * g["wave_steps"] + 1,
        "VSETTLE": 0.002, "MAXCHUNKS": 200, "ZCUT": g["zcut"],
    }
    settings = RunnerSettings(
        executable=shutil.which("liggghts") or "liggghts", timeout_s=1800.0,
        variables=tuple((k, f"{v:.9g}" if isinstance(v, float) else str(v)) for k, v in variables.items()),
    )
    record = run_liggghts(work, settings)
    if not record.completed:
        raise SystemExit(f"{angle_deg} deg: LIGGGHTS failed ({record.reason}) in {work}:\n{record.log_tail}")
    log = (work / "log.liggghts").read_text()
    settled = [line for line in log.splitlines() if line.startswith(("COTCAL_INSERTED", "COTCAL_SETTLED"))]
    snap, _ = read_last_frame(work / "final.dump")
    x, y, z, r = (np.asarray(snap.data[c], float) for c in ("x", "y", "z", "radius"))
    t = math.radians(angle_deg)
    # distance from each sphere's surface to the wall cone (radius OUTLET/2 at z = 0), > 0 inside
    clearance = (OUTLET / 2 + z / math.tan(t) - np.hypot(x, y)) * math.sin(t) - r
    target = out_dir / f"dump.3.8.cone_wall_{angle_deg:g}deg.{stamp}.1.gz".replace(f"{angle_deg:g}", tag(angle_deg))
    with open(work / "final.dump", "rb") as src, gzip.GzipFile(target, "wb", 9, mtime=0) as dst:
        shutil.copyfileobj(src, dst)
    print(f"{angle_deg:g} deg: {x.size} spheres kept (cut at z = {g['zcut'] * 1e3:.1f} mm); "
          f"{' | '.join(settled)}; wall clearance min {clearance.min() * 1e6:.1f} um, "
          f"{int((clearance < 1e-4).sum())} spheres within 0.1 mm of the wall; "
          f"LIGGGHTS {record.wall_s:.0f} s -> {target.relative_to(HERE.parents[2])}")
    shutil.rmtree(work)
    return target


def main(argv: list[str]) -> None:
    angles = [float(a) for a in argv] or list(ANGLES)
    stamp = datetime.date.today().strftime("%Y%m%d")
    for angle in angles:
        run(angle, HERE, stamp)


if __name__ == "__main__":
    main(sys.argv[1:])
