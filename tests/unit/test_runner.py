"""Runner failure paths with a fake binary (the real one cannot be made to fail on demand)."""

from __future__ import annotations

import pytest

from cotcal.config import resolve_executable
from cotcal.errors import MissingExecutable
from cotcal.runner import RunnerSettings, run_liggghts


def _run(tmp_path, exe, mode, monkeypatch, timeout=30.0):
    monkeypatch.setenv("FAKE_LIGGGHTS_MODE", mode)
    run_dir = tmp_path / mode
    run_dir.mkdir()
    (run_dir / "in.liggghts").write_text("# fake\n")
    return run_liggghts(run_dir, RunnerSettings(executable=exe, timeout_s=timeout))


def test_ok(tmp_path, fake_liggghts, monkeypatch):
    record = _run(tmp_path, fake_liggghts, "ok", monkeypatch)
    assert record.completed and record.returncode == 0 and record.reason == ""


def test_liggghts_error_line(tmp_path, fake_liggghts, monkeypatch):
    record = _run(tmp_path, fake_liggghts, "error", monkeypatch)
    assert not record.completed
    assert record.reason.startswith("ERROR: Unknown command")
    assert "foo_bar" in record.log_tail


def test_nonzero_exit(tmp_path, fake_liggghts, monkeypatch):
    record = _run(tmp_path, fake_liggghts, "exit3", monkeypatch)
    assert not record.completed and record.reason == "exit code 3"


def test_missing_marker(tmp_path, fake_liggghts, monkeypatch):
    record = _run(tmp_path, fake_liggghts, "nomarker", monkeypatch)
    assert not record.completed and "completion marker" in record.reason


def test_segfault(tmp_path, fake_liggghts, monkeypatch):
    record = _run(tmp_path, fake_liggghts, "segfault", monkeypatch)
    assert not record.completed
    assert "signal" in record.reason or "exit code" in record.reason


def test_timeout_kills_the_process(tmp_path, fake_liggghts, monkeypatch):
    record = _run(tmp_path, fake_liggghts, "hang", monkeypatch, timeout=1.0)
    assert not record.completed
    assert record.reason == "timeout after 1 s"
    assert record.wall_s < 10


def test_missing_binary_at_run_time(tmp_path):
    run_dir = tmp_path / "r"
    run_dir.mkdir()
    (run_dir / "in.liggghts").write_text("")
    record = run_liggghts(run_dir, RunnerSettings(executable=str(tmp_path / "none")))
    assert not record.completed and "cannot start" in record.reason or "exit code" in record.reason


def test_missing_binary_is_found_before_running(tmp_path, monkeypatch):
    monkeypatch.delenv("COTCAL_LIGGGHTS", raising=False)
    with pytest.raises(MissingExecutable, match="from --liggghts"):
        resolve_executable(str(tmp_path / "nowhere"))
    monkeypatch.setenv("COTCAL_LIGGGHTS", "/no/such/liggghts")
    with pytest.raises(MissingExecutable, match="COTCAL_LIGGGHTS"):
        resolve_executable()


def test_mpi_startup_race_is_retried_once(tmp_path, fake_liggghts, monkeypatch):
    record = _run(tmp_path, fake_liggghts, "mpiflaky", monkeypatch)
    assert record.completed, record.reason
    dead = _run(tmp_path, fake_liggghts, "mpidead", monkeypatch)
    assert not dead.completed and "ompi_rte_init failed" in dead.log_tail


def test_each_run_gets_a_private_tmpdir(tmp_path):
    """Open MPI's session directory lives under TMPDIR: private per run, removed afterwards."""
    import os
    import sys

    run_dir = tmp_path / "r"
    run_dir.mkdir()
    probe = tmp_path / "probe.py"
    probe.write_text("import os; open('tmpdir.txt', 'w').write(os.environ['TMPDIR'])\n"
                     "open('log.liggghts', 'w').write('COTCAL_RUN_COMPLETE\\n')\n")
    exe = tmp_path / "probe"
    exe.write_text(f"#!{sys.executable}\nimport runpy; runpy.run_path({str(probe)!r})\n")
    exe.chmod(0o755)
    record = run_liggghts(run_dir, RunnerSettings(executable=str(exe)))
    assert record.completed, record.reason
    private = (run_dir / "tmpdir.txt").read_text()
    assert "cotcal-mpi-" in private and not os.path.exists(private)
    # in memory when the machine has /dev/shm and the user set no TMPDIR
    import tempfile

    from cotcal.runner import session_parent
    assert os.path.dirname(private) == (session_parent() or tempfile.gettempdir())


def test_single_rank_runs_get_the_fast_singleton_mpi_settings_unless_already_set():
    from cotcal.runner import SINGLETON_MPI_ENV, launch_env

    env = launch_env(RunnerSettings(executable="liggghts"), "/tmp/x", base={"PATH": "/bin"})
    assert env["TMPDIR"] == "/tmp/x" and all(env[k] == v for k, v in SINGLETON_MPI_ENV.items())
    mine = launch_env(RunnerSettings(executable="liggghts"), "/tmp/x", base={"OMPI_MCA_pml": "ucx"})
    assert mine["OMPI_MCA_pml"] == "ucx"  # a cluster's own choice wins
    ranks = launch_env(RunnerSettings(executable="liggghts", mpi_ranks=4), "/tmp/x", base={})
    assert not set(SINGLETON_MPI_ENV) & set(ranks)  # mpirun launches are left alone


def test_the_orphan_guard_refuses_to_start_when_cotcal_is_gone(tmp_path):
    # cotcal killed between the fork and setpriv: the child's parent is no longer cotcal
    import os
    import subprocess

    from cotcal.runner import ORPHAN_GUARD

    echo = ["/bin/echo", "started"]
    alive = subprocess.run(["sh", "-c", ORPHAN_GUARD, str(os.getpid()), *echo], capture_output=True, text=True)
    assert alive.returncode == 0 and alive.stdout == "started\n"
    orphan = subprocess.run(["sh", "-c", ORPHAN_GUARD, "1", *echo], capture_output=True, text=True)
    assert orphan.returncode == 97 and orphan.stdout == ""


def test_stdout_is_line_buffered_without_a_stdbuf_process():
    from cotcal.runner import _libstdbuf, build_argv, launch_env

    argv = build_argv(RunnerSettings(executable="liggghts"))
    env = launch_env(RunnerSettings(executable="liggghts"), "/tmp/x", base={"LD_PRELOAD": "/x.so"})
    if _libstdbuf() is not None:
        assert not any(a.endswith("stdbuf") for a in argv)
        assert env["LD_PRELOAD"] == f"{_libstdbuf()}:/x.so" and env["_STDBUF_O"] == "L"
    assert argv[-7:] == ["liggghts", "-in", "in.liggghts", "-log", "log.liggghts", "-echo", "log"]
