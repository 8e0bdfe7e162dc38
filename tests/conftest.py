"""Shared fixtures: the real LIGGGHTS binary, the fake one for failure paths, data paths."""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
from pathlib import Path

import pytest

from cotcal.core_slots import SLOTS_DIR_ENV

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "tests" / "data"
FAKE = ROOT / "tests" / "fake_liggghts.py"


def pytest_configure(config) -> None:
    """Test workers (pytest-xdist) share the cores: every LIGGGHTS process of every worker takes a
    slot (cotcal.core_slots), so tests at ``--jobs 2`` on two workers never run four at once.
    Set here, in the controller, before the workers start; they and their children inherit it."""
    if hasattr(config, "workerinput") or os.environ.get(SLOTS_DIR_ENV):
        return
    config._cotcal_slots = tempfile.TemporaryDirectory(prefix="cotcal-test-slots-")
    os.environ[SLOTS_DIR_ENV] = config._cotcal_slots.name


def pytest_unconfigure(config) -> None:
    slots = getattr(config, "_cotcal_slots", None)
    if slots is not None:
        os.environ.pop(SLOTS_DIR_ENV, None)
        slots.cleanup()


@pytest.fixture(scope="session")
def liggghts_executable() -> str:
    """The real LIGGGHTS. In CI its absence is a failure, not a skip (a skip would hide it)."""
    found = shutil.which(os.environ.get("COTCAL_LIGGGHTS", "liggghts"))
    if found is None:
        if os.environ.get("CI"):
            pytest.fail("LIGGGHTS is not installed; `make setup` installs it")
        pytest.skip("Not installed: liggghts")
    return found


@pytest.fixture
def fake_liggghts(tmp_path, monkeypatch) -> str:
    """An executable that behaves like LIGGGHTS in the way FAKE_LIGGGHTS_MODE asks."""
    exe = tmp_path / "fake-liggghts"
    exe.write_text(f"#!{sys.executable}\nimport runpy; runpy.run_path({str(FAKE)!r}, run_name='__main__')\n")
    exe.chmod(0o755)
    return str(exe)


@pytest.fixture
def data_dir() -> Path:
    return DATA


@pytest.fixture
def cotton_case_path() -> Path:
    return ROOT / "cases" / "cotton.toml"
