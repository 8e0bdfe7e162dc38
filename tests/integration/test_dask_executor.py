"""A small real campaign through a real distributed.LocalCluster gives the same results."""

from __future__ import annotations

import pytest

from cotcal.config import load_case
from cotcal.executors import DaskExecutor
from cotcal.pipeline import LocalExecutor, run_points
from cotcal.runner import RunnerSettings
from cotcal.vtests import drop
from tests.conftest import ROOT

pytestmark = pytest.mark.liggghts


def test_dask_matches_local_and_resumes(tmp_path, liggghts_executable):
    distributed = pytest.importorskip("distributed")
    case = load_case(ROOT / "cases" / "cotton.toml")
    setup = case.tests.drop.setups[1]
    specs = [drop.make_point(case, setup, e, "sweep") for e in (0.28, 0.32, 0.36)]
    settings = RunnerSettings(liggghts_executable)
    local = run_points(specs, tmp_path / "local", settings, executor=LocalExecutor(2), progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        executor = DaskExecutor(client=client)
        assert executor.workers == 2
        remote = run_points(specs, tmp_path / "dask", settings, executor=executor, progress=False)
        again = run_points(specs, tmp_path / "dask", settings, executor=executor, progress=False)
    assert remote.n_failed == 0 and remote.n_run == 3
    for a, b in zip(local.results, remote.results, strict=True):
        assert a["point_id"] == b["point_id"]
        assert a["responses"]["rebound_height_mm"] == pytest.approx(b["responses"]["rebound_height_mm"])
    assert again.n_cached == 3 and again.n_run == 0
