"""The design points the bench times: 8 drop points and 12 repose runs of the cotton case."""

from __future__ import annotations

from pathlib import Path

from cotcal.config import load_case
from cotcal.vtests import drop, repose

ROOT = Path(__file__).resolve().parents[2]
CASE = ROOT / "cases" / "cotton.toml"
DROP_RESTITUTIONS = (0.27, 0.28, 0.29, 0.30, 0.31, 0.32, 0.33, 0.34)
REPOSE_PARAMS = {"restitution": 0.4, "rolling_friction": 0.16, "static_friction": 0.88,
                 "cohesion_energy_density": 1000.0}


def drop_specs(case=None):
    """8 drop runs on the case's second setup (residue on steel), e = 0.27 … 0.34."""
    case = case or load_case(CASE)
    setup = case.tests.drop.setups[1]
    return [drop.make_point(case, setup, e, "bench") for e in DROP_RESTITUTIONS]


def repose_specs(audit: bool = True, n: int = 12):
    """``n`` repose replicates (funnel, 12 cohesive spheres, settle loop, heap silhouettes); with
    ``audit``, the case's own audit sampling (one run in ``audit_every`` draws its PNG)."""
    sets = [] if audit else ["tests.repose.audit_images=false"]
    case = load_case(CASE, sets)
    return [repose.make_point(case, REPOSE_PARAMS, phase="bench", replicate=r) for r in range(n)]
