"""What a calibration declared in the case file (``[calibration.<name>]``) calibrates: its factor
box over any case keys, its targets, the replicate groups of each response, and the evaluator that
runs a design point as one run of every test the targets name.

Nothing here knows a test or a material: a design point is a set of dotted case keys, applied to
the case file as ``--set`` would (:func:`cotcal.config.case_at`), and each test builds its own
point from that variant of the case (:func:`cotcal.vtests.get_test`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cotcal.calibrate.surrogate import PointData
from cotcal.config import Case, case_path
from cotcal.errors import ConfigError


@dataclass(frozen=True)
class TargetSpec:
    """One target: the result column ``name`` (the table's key), its test and response, the
    measured ``value``, the accepted absolute error ``tolerance`` and the value's own sd."""

    name: str
    test: str
    response: str
    value: float
    tolerance: float
    value_sd: float = 0.0
    source: str = ""


@dataclass(frozen=True)
class FactorSpace:
    """The factor box: dotted case keys and their ranges; unit cube ↔ natural values."""

    keys: tuple[str, ...]
    bounds: dict[str, tuple[float, float]]

    @property
    def lo(self) -> np.ndarray:
        return np.array([self.bounds[k][0] for k in self.keys], float)

    @property
    def width(self) -> np.ndarray:
        return np.array([self.bounds[k][1] - self.bounds[k][0] for k in self.keys], float)

    def to_natural(self, u: np.ndarray) -> list[dict[str, float]]:
        """Unit-cube rows → ``{key: value}``, 7 significant digits (the run directory's hash sees
        the rendered value, so a value must print the same on every rerun)."""
        x = self.lo + np.atleast_2d(u) * self.width
        return [{k: float(f"{v:.7g}") for k, v in zip(self.keys, row, strict=True)} for row in x]

    def to_unit(self, rows: list[dict]) -> np.ndarray:
        if not rows:
            return np.empty((0, len(self.keys)))
        return (np.array([[r[k] for k in self.keys] for r in rows], float) - self.lo) / self.width


def calibration_targets(case: Case, name: str | None) -> tuple[str, object, FactorSpace, list[TargetSpec]]:
    """``(name, section, factor space, targets)`` of the case's ``[calibration.<name>]`` (the only
    one when ``name`` is None), or a ConfigError listing the case's calibrations."""
    known = list(case.calibration)
    if name is None:
        if len(known) != 1:
            raise ConfigError(f"{case_path(case)}: " + (
                f"the case declares {len(known)} calibrations ({', '.join(known)}); name one"
                if known else "the case declares no [calibration.<name>] section; add one "
                "(`cotcal calibrate case --help` shows how)"))
        name = known[0]
    if name not in case.calibration:
        raise ConfigError(f"{case_path(case)}: no [calibration.{name}] section (this case's "
                          f"calibrations: {', '.join(known) or 'none'})")
    section = case.calibration[name]
    space = FactorSpace(tuple(section.factors), {k: tuple(v) for k, v in section.factors.items()})
    targets = [TargetSpec(key, t.test_name, t.response, float(t.value), t.band, float(t.value_sd),
                          t.source) for key, t in section.targets.items()]
    return name, section, space, targets


def group_target(runs: list[dict], space: FactorSpace, target: str) -> PointData:
    """Runs grouped by design point for one target: unit-cube position, mean, n, variance. A run
    counts for the targets whose test succeeded in it (another test's failure does not hide it)."""
    groups: dict[str, list[dict]] = {}
    for r in runs:
        value = r.get(target)
        if isinstance(value, int | float) and math.isfinite(value):
            groups.setdefault(str(r["point"]), []).append(r)
    labels = list(groups)
    ys = [np.array([r[target] for r in groups[k]], float) for k in labels]
    return PointData(labels, space.to_unit([groups[k][0] for k in labels]),
                     np.array([y.mean() for y in ys]), np.array([y.size for y in ys]),
                     np.array([y.var(ddof=1) if y.size > 1 else np.nan for y in ys]))


class CaseEvaluator:
    """``evaluate(stage, rows)``: each row (factor keys, ``point``, ``replicate``) runs once in every
    test the targets name, through the resumable point store (OUT/runs/<hash>); the row comes back
    with every target's value (NaN where its test failed), ``status`` ok iff every test's run
    succeeded, the failures' reasons and run directories."""

    def __init__(self, case: Case, targets: list[TargetSpec], out_dir: Path, settings, executor, *,
                 progress: bool = True, retry_failed: bool = False):
        self.case, self.targets, self.out_dir, self.settings = case, targets, Path(out_dir), settings
        self.executor, self.progress, self.retry_failed = executor, progress, retry_failed
        self.tests = list(dict.fromkeys(t.test for t in targets))
        self._variants: dict[tuple, Case] = {}

    def variant(self, params: dict[str, float]) -> Case:
        from cotcal.config import case_at

        key = tuple(sorted(params.items()))
        if key not in self._variants:
            self._variants[key] = case_at(self.case, params, source=f"{case_path(self.case)}: "
                                          f"calibration point {params}")
        return self._variants[key]

    def _spec(self, test: str, params: dict, row: dict, stage: str):
        from cotcal.vtests import get_test

        case = self.variant(params)
        labels = {"stage": stage, "point": row["point"]}
        if test == "repose":  # the built-in test takes its four factors from the pair
            from cotcal.vtests import repose

            material = repose.test_config(case).material
            pair = case.pair(material, material)
            values = {f: float(getattr(pair, f)) for f in repose.FACTORS}
            return repose.make_point(case, values, phase=stage, replicate=int(row["replicate"]),
                                     labels=labels)
        return get_test(test, case).make_point(case, phase=stage, replicate=int(row["replicate"]),
                                               labels=labels)

    def __call__(self, stage: str, rows: list[dict]) -> list[dict]:
        from cotcal.pipeline import run_points

        keys = list(rows[0]) if rows else []
        factor_keys = [k for k in keys if k not in ("stage", "point", "replicate")]
        specs = [[self._spec(test, {k: row[k] for k in factor_keys}, row, stage) for test in self.tests]
                 for row in rows]
        batch = run_points([s for per_row in specs for s in per_row], self.out_dir, self.settings,
                           executor=self.executor, progress=self.progress,
                           retry_failed=self.retry_failed, description=f"calibration/{stage}")
        by_id = {r["point_id"]: r for r in batch.results}
        out = []
        for row, per_row in zip(rows, specs, strict=True):
            results = {test: by_id.get(spec.point_id, {"status": "failed", "reason": "not run"})
                       for test, spec in zip(self.tests, per_row, strict=True)}
            done = {**row}
            for target in self.targets:
                result = results[target.test]
                value = result.get("responses", {}).get(target.response) if result["status"] == "ok" else None
                done[target.name] = float(value) if isinstance(value, int | float) else math.nan
            bad = [f"{test}: {r.get('reason', '')}" for test, r in results.items() if r["status"] != "ok"]
            walls = [r.get("wall_s") for r in results.values() if isinstance(r.get("wall_s"), int | float)]
            done.update({"status": "failed" if bad else "ok", "reason": "; ".join(bad),
                         "wall_s": float(sum(walls)) if walls else None,
                         "cached": all(bool(r.get("cached")) for r in results.values()),
                         "run_dir": ";".join(f"runs/{s.point_id}" for s in per_row)})
            out.append(done)
        return out
