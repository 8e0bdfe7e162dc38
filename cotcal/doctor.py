"""`cotcal doctor`: run one tiny deck per LIGGGHTS feature cotcal's templates rely on."""

from __future__ import annotations

import tempfile
from pathlib import Path

from cotcal import meshes
from cotcal.runner import RunnerSettings, run_liggghts

_HEADER = """atom_style granular
atom_modify map array
boundary f f f
newton off
communicate single vel yes
units si
region domain block -0.2 0.2 -0.2 0.2 -0.05 0.3 units box
create_box 2 domain
neighbor 0.01 bin
soft_particles yes
hard_particles yes
fix m1 all property/global youngsModulus peratomtype 1e4 2e11
fix m2 all property/global poissonsRatio peratomtype 0.36 0.3
fix m3 all property/global coefficientRestitution peratomtypepair 2 0.3 0.3 0.3 0.3
fix m4 all property/global coefficientFriction peratomtypepair 2 0.5 0.5 0.5 0.5
fix m5 all property/global coefficientRollingFriction peratomtypepair 2 0.1 0.1 0.1 0.1
fix m6 all property/global cohesionEnergyDensity peratomtypepair 2 300 0 0 0
timestep 1e-4
fix g all gravity 9.81 vector 0 0 -1
"""

FEATURES = {
    "hertz": "pair_style gran model hertz tangential history\npair_coeff * *\n"
             "fix w all wall/gran model hertz tangential history primitive type 2 zplane 0.0\n"
             "create_atoms 1 single 0 0 0.05 units box\nset atom 1 diameter 0.03 density 85\n"
             "fix i all nve/sphere\n",
    "sjkr cohesion": "pair_style gran model hertz tangential history cohesion sjkr\npair_coeff * *\n"
                     "create_atoms 1 single 0 0 0.05 units box\nset atom 1 diameter 0.03 density 85\n"
                     "fix i all nve/sphere\n",
    "rolling friction": "pair_style gran model hertz tangential history rolling_friction epsd2\n"
                        "pair_coeff * *\ncreate_atoms 1 single 0 0 0.05 units box\n"
                        "set atom 1 diameter 0.03 density 85\nfix i all nve/sphere\n",
    "mesh/surface": "pair_style gran model hertz tangential history\npair_coeff * *\n"
                    "fix p all mesh/surface file plate.stl type 2\n"
                    "fix w all wall/gran model hertz tangential history mesh n_meshes 1 meshes p\n"
                    "create_atoms 1 single 0 0 0.05 units box\nset atom 1 diameter 0.03 density 85\n"
                    "fix i all nve/sphere\n",
    "move/mesh": "pair_style gran model hertz tangential history\npair_coeff * *\n"
                 "fix p all mesh/surface file plate.stl type 2\n"
                 "fix w all wall/gran model hertz tangential history mesh n_meshes 1 meshes p\n"
                 "fix v all move/mesh mesh p wiggle amplitude 0 0 0.002 period 0.05\n"
                 "create_atoms 1 single 0 0 0.05 units box\nset atom 1 diameter 0.03 density 85\n"
                 "fix i all nve/sphere\n",
    "multisphere": "pair_style gran model hertz tangential history\npair_coeff * *\n"
                   "fix pt all particletemplate/multisphere 15485863 atom_type 1 density constant 1000 "
                   "nspheres 2 ntry 10000 spheres 0 0 0 0.01 0.015 0 0 0.01 type 1\n"
                   "fix pd all particledistribution/discrete 15485867 1 pt 1.0\n"
                   "region ins block -0.1 0.1 -0.1 0.1 0.05 0.15 units box\n"
                   "fix ins all insert/pack seed 86028121 distributiontemplate pd insert_every once "
                   "overlapcheck yes all_in yes region ins particles_in_region 2 ntry_mc 1000\n"
                   "fix ms all multisphere\n",
}


def check_features(executable: str) -> dict:
    """Run every feature deck; returns {'ok', 'executable', 'version', 'features': {...}}."""
    results = {}
    version = "unknown"
    plate = meshes.stl_text(meshes.rectangle((0, 0, 0), (0.3, 0.3)))
    with tempfile.TemporaryDirectory(prefix="cotcal-doctor-") as tmp:
        for name, body in FEATURES.items():
            run_dir = Path(tmp) / name.replace(" ", "_").replace("/", "_")
            run_dir.mkdir()
            (run_dir / "plate.stl").write_text(plate)
            (run_dir / "in.liggghts").write_text(
                _HEADER + body + "run 20\nprint \"COTCAL_RUN_COMPLETE\"\n")
            record = run_liggghts(run_dir, RunnerSettings(executable=executable, timeout_s=60))
            log = (run_dir / "log.liggghts")
            if log.exists() and version == "unknown":
                first = log.read_text(errors="replace").splitlines()[:1]
                version = first[0].strip() if first else version
            results[name] = {"ok": record.completed, "detail": record.reason or
                             f"{record.wall_s:.2f} s"}
    return {"ok": all(r["ok"] for r in results.values()), "executable": executable,
            "version": version, "features": results}
